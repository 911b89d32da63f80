//! `q_trainer solve` output: DESIGN.md's JSON (`states`, `actions`, `q`, `v`, `policy`;
//! `null` for an unavailable action) and a plain table.

use serde::Serialize;

use crate::model::{FiniteMdp, Model};
use crate::solvers::Solution;

/// DESIGN.md's document, fields in its order. NaN and ±∞ print as `null` (JSON has none).
#[derive(Debug, Serialize)]
pub struct SolutionDoc {
    pub states: Vec<String>,
    pub actions: Vec<String>,
    pub q: Vec<Vec<Option<f64>>>,
    pub v: Vec<Option<f64>>,
    pub policy: Vec<Option<String>>,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The JSON document of DESIGN.md (`null` for an action not available in a state).
pub fn solution_json(mdp: &FiniteMdp, sol: &Solution) -> SolutionDoc {
    SolutionDoc {
        states: mdp.states.clone(),
        actions: mdp.actions.clone(),
        q: (0..mdp.n_states())
            .map(|s| {
                (0..mdp.n_actions())
                    .map(|a| {
                        if mdp.available(s, a) {
                            finite(sol.q.get(s, a))
                        } else {
                            None
                        }
                    })
                    .collect()
            })
            .collect(),
        v: sol.v.iter().map(|&v| finite(v)).collect(),
        policy: sol
            .policy
            .iter()
            .map(|p| p.map(|a| mdp.actions[a].clone()))
            .collect(),
    }
}

fn cell(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(x) if x.is_nan() => "-".into(),
        Some(x) => {
            let r = format!("{x:.4}");
            let r = r.trim_end_matches('0').trim_end_matches('.').to_string();
            if r == "-0" { "0".into() } else { r }
        }
    }
}

/// One row per state: Q per action, V, greedy action.
pub fn solution_table(mdp: &FiniteMdp, sol: &Solution) -> String {
    let mut header = vec!["state".to_string()];
    header.extend(mdp.actions.iter().cloned());
    header.push("V".into());
    header.push("policy".into());
    let mut rows = vec![header];
    for s in 0..mdp.n_states() {
        let mut row = vec![mdp.states[s].clone()];
        for a in 0..mdp.n_actions() {
            row.push(cell(mdp.available(s, a).then(|| sol.q.get(s, a))));
        }
        row.push(cell(Some(sol.v[s])));
        row.push(sol.policy[s].map_or("-".into(), |a| mdp.actions[a].clone()));
        rows.push(row);
    }
    let widths: Vec<usize> = (0..rows[0].len())
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for r in &rows {
        let line: Vec<String> = r
            .iter()
            .zip(&widths)
            .map(|(t, w)| format!("{t:>w$}"))
            .collect();
        out.push_str(line.join("  ").trim_end());
        out.push('\n');
    }
    out
}
