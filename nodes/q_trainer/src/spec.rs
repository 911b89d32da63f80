//! The MDP spec file of DESIGN.md (gridworld and explicit forms) → [`FiniteMdp`].

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::model::{FiniteMdp, Outcome};

#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    #[error("{file}: cannot read: {error}")]
    Io { file: String, error: std::io::Error },
    #[error("{file}: not a valid MDP spec: {reason}")]
    Syntax { file: String, reason: String },
    #[error("{file}: {reason}")]
    Invalid { file: String, reason: String },
    #[error("{file}: {place}: unknown state `{state}` (declared: {declared})")]
    UnknownState {
        file: String,
        /// Where the name was used: `transition 3`, `terminal`.
        place: String,
        state: String,
        declared: String,
    },
    #[error("{file}: probabilities of ({state}, {action}) sum to {sum}, not 1")]
    ProbabilitySum {
        file: String,
        state: String,
        action: String,
        sum: f64,
    },
    #[error("{file}: the map has no free cell")]
    NoFreeCell { file: String },
    #[error("{file}: goal `{goal}` cannot be reached from {from}")]
    UnreachableGoal {
        file: String,
        goal: String,
        from: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecYaml {
    gamma: f64,
    gridworld: Option<GridworldYaml>,
    mdp: Option<ExplicitYaml>,
    start: Option<StartYaml>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum StartYaml {
    Cell([usize; 2]),
    Name(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridworldYaml {
    rows: Vec<String>,
    actions: Vec<String>,
    #[serde(default)]
    walls: Vec<String>,
    #[serde(default)]
    terminal: Vec<String>,
    #[serde(default)]
    enter_reward: BTreeMap<String, f64>,
    #[serde(default)]
    step_reward: f64,
    #[serde(default)]
    bump_reward: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExplicitYaml {
    states: Vec<String>,
    #[serde(default)]
    terminal: Vec<String>,
    transitions: Vec<TransitionYaml>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TransitionYaml {
    from: String,
    action: String,
    to: String,
    #[serde(default)]
    reward: f64,
    #[serde(default = "one")]
    p: f64,
}

fn one() -> f64 {
    1.0
}

/// The largest MDP spec read [bytes].
pub const MAX_SPEC_BYTES: u64 = 16 << 20;

/// Reads a spec file (at most [`MAX_SPEC_BYTES`]).
pub fn load_spec(path: &Path) -> Result<FiniteMdp, SpecError> {
    let file = path.display().to_string();
    if path.is_dir() {
        return Err(SpecError::Io {
            file,
            error: std::io::Error::other("is a directory, not a file"),
        });
    }
    // A spec is a few kB; /dev/zero or a gigabyte of garbage is refused after the cap.
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(
        &mut std::io::Read::take(
            std::fs::File::open(path).map_err(|error| SpecError::Io {
                file: file.clone(),
                error,
            })?,
            MAX_SPEC_BYTES + 1,
        ),
        &mut bytes,
    )
    .map_err(|error| SpecError::Io {
        file: file.clone(),
        error,
    })?;
    if bytes.len() as u64 > MAX_SPEC_BYTES {
        return Err(SpecError::Io {
            file,
            error: std::io::Error::other(format!("larger than {MAX_SPEC_BYTES} bytes")),
        });
    }
    let text = String::from_utf8(bytes).map_err(|e| SpecError::Syntax {
        file: file.clone(),
        reason: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
    })?;
    parse_spec(&file, &text)
}

/// Parses spec text; `file` names it in errors.
pub fn parse_spec(file: &str, text: &str) -> Result<FiniteMdp, SpecError> {
    let invalid = |reason: String| SpecError::Invalid {
        file: file.into(),
        reason,
    };
    let y: SpecYaml = serde_yaml_ng::from_str(text).map_err(|e| SpecError::Syntax {
        file: file.into(),
        reason: e.to_string(),
    })?;
    if !(0.0..=1.0).contains(&y.gamma) {
        return Err(invalid(format!("gamma {} is outside [0, 1]", y.gamma)));
    }
    let mdp = match (y.gridworld, y.mdp) {
        (Some(g), None) => gridworld(file, &g, y.gamma, y.start.as_ref())?,
        (None, Some(m)) => explicit(file, &m, y.gamma, y.start.as_ref())?,
        (Some(_), Some(_)) => {
            return Err(invalid("has both `gridworld` and `mdp`; give one".into()));
        }
        (None, None) => return Err(invalid("needs a `gridworld` or an `mdp` section".into())),
    };
    if !mdp.terminal.iter().any(|&t| t) && y.gamma >= 1.0 {
        return Err(invalid(
            "no terminal state: a continuing task needs gamma < 1".into(),
        ));
    }
    check_reachable(file, &mdp)?;
    Ok(mdp)
}

fn move_of(file: &str, name: &str) -> Result<(i64, i64), SpecError> {
    Ok(match name {
        "N" => (-1, 0),
        "S" => (1, 0),
        "E" => (0, 1),
        "W" => (0, -1),
        "NE" => (-1, 1),
        "NW" => (-1, -1),
        "SE" => (1, 1),
        "SW" => (1, -1),
        _ => {
            return Err(SpecError::Invalid {
                file: file.into(),
                reason: format!("unknown action `{name}` (use N, S, E, W, NE, NW, SE, SW)"),
            });
        }
    })
}

fn single_char(file: &str, what: &str, s: &str) -> Result<char, SpecError> {
    let mut it = s.chars();
    match (it.next(), it.next()) {
        (Some(c), None) => Ok(c),
        _ => Err(SpecError::Invalid {
            file: file.into(),
            reason: format!("{what} `{s}` must be one character"),
        }),
    }
}

/// Gridworld: states `r<row>c<col>` for every non-wall cell (row-major); a move into a
/// wall or off the grid stays put with `bump_reward`; entering a cell whose character has
/// an `enter_reward` earns it, any other move earns `step_reward`.
fn gridworld(
    file: &str,
    g: &GridworldYaml,
    gamma: f64,
    start: Option<&StartYaml>,
) -> Result<FiniteMdp, SpecError> {
    let invalid = |reason: String| SpecError::Invalid {
        file: file.into(),
        reason,
    };
    let grid: Vec<Vec<char>> = g.rows.iter().map(|r| r.chars().collect()).collect();
    let cols = grid.first().map_or(0, Vec::len);
    if grid.is_empty() || cols == 0 {
        return Err(invalid("gridworld.rows is empty".into()));
    }
    if let Some((i, r)) = grid.iter().enumerate().find(|(_, r)| r.len() != cols) {
        return Err(invalid(format!(
            "gridworld row {i} has {} cells, row 0 has {cols}",
            r.len()
        )));
    }
    let walls: Vec<char> = g
        .walls
        .iter()
        .map(|w| single_char(file, "wall", w))
        .collect::<Result<_, _>>()?;
    let terminals: Vec<char> = g
        .terminal
        .iter()
        .map(|w| single_char(file, "terminal", w))
        .collect::<Result<_, _>>()?;
    let mut enter = BTreeMap::new();
    for (k, v) in &g.enter_reward {
        enter.insert(single_char(file, "enter_reward key", k)?, *v);
    }
    let moves: Vec<(i64, i64)> = g
        .actions
        .iter()
        .map(|a| move_of(file, a))
        .collect::<Result<_, _>>()?;
    if moves.is_empty() {
        return Err(invalid("gridworld.actions is empty".into()));
    }
    let rows = grid.len();
    let mut index = vec![usize::MAX; rows * cols];
    let mut states = Vec::new();
    let mut terminal = Vec::new();
    for (r, row) in grid.iter().enumerate() {
        for (c, ch) in row.iter().enumerate() {
            if !walls.contains(ch) {
                index[r * cols + c] = states.len();
                states.push(format!("r{r}c{c}"));
                terminal.push(terminals.contains(ch));
            }
        }
    }
    if states.is_empty() {
        return Err(SpecError::NoFreeCell { file: file.into() });
    }
    let mut outcomes = Vec::with_capacity(states.len() * moves.len());
    for (r, row) in grid.iter().enumerate() {
        for c in 0..row.len() {
            let s = index[r * cols + c];
            if s == usize::MAX {
                continue;
            }
            for &(dr, dc) in &moves {
                if terminal[s] {
                    outcomes.push(Vec::new());
                    continue;
                }
                let (nr, nc) = (r as i64 + dr, c as i64 + dc);
                let inside = nr >= 0 && nc >= 0 && (nr as usize) < rows && (nc as usize) < cols;
                let target = if inside {
                    index[nr as usize * cols + nc as usize]
                } else {
                    usize::MAX
                };
                let o = if target == usize::MAX {
                    Outcome {
                        p: 1.0,
                        next: s,
                        reward: g.bump_reward,
                    }
                } else {
                    let ch = grid[nr as usize][nc as usize];
                    Outcome {
                        p: 1.0,
                        next: target,
                        reward: enter.get(&ch).copied().unwrap_or(g.step_reward),
                    }
                };
                outcomes.push(vec![o]);
            }
        }
    }
    let start = match start {
        None => None,
        Some(StartYaml::Cell([r, c])) => {
            let s = (*r < rows && *c < cols)
                .then(|| index[r * cols + c])
                .filter(|&s| s != usize::MAX);
            Some(s.ok_or_else(|| invalid(format!("start [{r}, {c}] is a wall or off the grid")))?)
        }
        Some(StartYaml::Name(n)) => Some(
            states
                .iter()
                .position(|s| s == n)
                .ok_or_else(|| invalid(format!("start `{n}` is not a state")))?,
        ),
    };
    Ok(FiniteMdp {
        states,
        actions: g.actions.clone(),
        terminal,
        outcomes,
        start,
        gamma,
    })
}

fn explicit(
    file: &str,
    m: &ExplicitYaml,
    gamma: f64,
    start: Option<&StartYaml>,
) -> Result<FiniteMdp, SpecError> {
    let invalid = |reason: String| SpecError::Invalid {
        file: file.into(),
        reason,
    };
    if m.states.is_empty() {
        return Err(invalid("mdp.states is empty".into()));
    }
    let mut by_name = BTreeMap::new();
    for (i, s) in m.states.iter().enumerate() {
        if by_name.insert(s.as_str(), i).is_some() {
            return Err(invalid(format!("state `{s}` is declared twice")));
        }
    }
    let declared = m.states.join(", ");
    let lookup = |place: &dyn Fn() -> String, name: &str| {
        by_name
            .get(name)
            .copied()
            .ok_or_else(|| SpecError::UnknownState {
                file: file.into(),
                place: place(),
                state: name.into(),
                declared: declared.clone(),
            })
    };
    let mut terminal = vec![false; m.states.len()];
    for t in &m.terminal {
        terminal[lookup(&|| "terminal".into(), t)?] = true;
    }
    let mut actions: Vec<String> = Vec::new();
    for t in &m.transitions {
        if !actions.contains(&t.action) {
            actions.push(t.action.clone());
        }
    }
    if actions.is_empty() {
        return Err(invalid("mdp.transitions is empty".into()));
    }
    let na = actions.len();
    let mut outcomes = vec![Vec::new(); m.states.len() * na];
    for (i, t) in m.transitions.iter().enumerate() {
        let place = || format!("transition {i}");
        let from = lookup(&place, &t.from)?;
        let to = lookup(&place, &t.to)?;
        if terminal[from] {
            return Err(invalid(format!(
                "transition {i}: `{}` is terminal and cannot have transitions",
                t.from
            )));
        }
        if !(0.0..=1.0).contains(&t.p) {
            return Err(invalid(format!(
                "transition {i}: p = {} is outside [0, 1]",
                t.p
            )));
        }
        if !t.reward.is_finite() {
            return Err(invalid(format!(
                "transition {i}: reward {} is not finite",
                t.reward
            )));
        }
        let a = actions.iter().position(|x| *x == t.action).unwrap_or(0);
        outcomes[from * na + a].push(Outcome {
            p: t.p,
            next: to,
            reward: t.reward,
        });
    }
    for s in 0..m.states.len() {
        for a in 0..na {
            let outs = &outcomes[s * na + a];
            let sum: f64 = outs.iter().map(|o| o.p).sum();
            if !outs.is_empty() && (sum - 1.0).abs() > 1e-9 {
                return Err(SpecError::ProbabilitySum {
                    file: file.into(),
                    state: m.states[s].clone(),
                    action: actions[a].clone(),
                    sum,
                });
            }
        }
    }
    let start = match start {
        None => None,
        Some(StartYaml::Name(n)) => Some(lookup(&|| "start".into(), n)?),
        Some(StartYaml::Cell(_)) => {
            return Err(invalid(
                "start [row, col] is only for gridworld specs".into(),
            ));
        }
    };
    Ok(FiniteMdp {
        states: m.states.clone(),
        actions,
        terminal,
        outcomes,
        start,
        gamma,
    })
}

/// Every terminal state must be reachable: from `start` if given, else from some
/// non-terminal state (a backward search from each terminal over the transitions).
fn check_reachable(file: &str, mdp: &FiniteMdp) -> Result<(), SpecError> {
    let n = mdp.states.len();
    let na = mdp.actions.len();
    let mut preds = vec![Vec::new(); n];
    for s in 0..n {
        for a in 0..na {
            for o in mdp.outcomes(s, a) {
                if o.p > 0.0 && o.next != s {
                    preds[o.next].push(s);
                }
            }
        }
    }
    for t in (0..n).filter(|&t| mdp.terminal[t]) {
        let mut seen = vec![false; n];
        let mut stack = vec![t];
        seen[t] = true;
        while let Some(s) = stack.pop() {
            for &p in &preds[s] {
                if !seen[p] {
                    seen[p] = true;
                    stack.push(p);
                }
            }
        }
        let (ok, from) = match mdp.start {
            Some(s) => (seen[s], mdp.states[s].clone()),
            None => (
                (0..n).any(|s| !mdp.terminal[s] && seen[s]),
                "any state".to_string(),
            ),
        };
        if !ok {
            return Err(SpecError::UnreachableGoal {
                file: file.into(),
                goal: mdp.states[t].clone(),
                from,
            });
        }
    }
    Ok(())
}
