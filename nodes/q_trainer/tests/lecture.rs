//! The lecture's 2×3 grid and the report's mouse in the maze, by every exact solver.

#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on bad fixtures by design

use q_trainer::cli::{Method, SolveArgs, solve};
use q_trainer::model::FiniteMdp;
use q_trainer::spec::load_spec;

fn spec(name: &str) -> FiniteMdp {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../params")
        .join(name);
    load_spec(&p).unwrap()
}

fn q(mdp: &FiniteMdp, sol: &q_trainer::solvers::Solution, state: &str, action: &str) -> f64 {
    let s = mdp.states.iter().position(|x| x == state).unwrap();
    let a = mdp.actions.iter().position(|x| x == action).unwrap();
    sol.q.get(s, a)
}

/// Seed 000's Q-table with S1…S6 = r0c0 r0c1 r0c2 / r1c0 r1c1 r1c2 and γ = 0.5:
/// V(S3) = V(S5) = 100 (one step to S6), V(S2) = V(S4) = 0.5·100 = 50, V(S1) = 0.5·50 = 25,
/// so Q(S2, left) = 0.5·V(S1) = 12.5 and Q(S4, up) = 0.5·V(S1) = 12.5.
const LECTURE: [(&str, &str, f64); 12] = [
    ("r0c0", "E", 25.0),
    ("r0c0", "S", 25.0),
    ("r0c1", "E", 50.0),
    ("r0c1", "W", 12.5),
    ("r0c1", "S", 50.0),
    ("r0c2", "W", 25.0),
    ("r0c2", "S", 100.0),
    ("r1c0", "N", 12.5),
    ("r1c0", "E", 50.0),
    ("r1c1", "W", 25.0),
    ("r1c1", "N", 25.0),
    ("r1c1", "E", 100.0),
];

#[test]
fn lecture_2x3_exact_by_value_iteration_policy_iteration_and_q_learning() {
    let mdp = spec("lecture_2x3.yaml");
    for method in [
        Method::ValueIteration,
        Method::PolicyIteration,
        Method::QLearning,
    ] {
        let sol = solve(&mdp, &SolveArgs::new(method)).unwrap();
        for (s, a, want) in LECTURE {
            assert_eq!(q(&mdp, &sol, s, a), want, "{method:?} Q({s}, {a})");
        }
        // A move off the grid stays put: Q(S1, up) = 0 + 0.5·V(S1) = 12.5.
        assert_eq!(q(&mdp, &sol, "r0c0", "N"), 12.5, "{method:?}");
        assert_eq!(sol.v[0], 25.0);
    }
}

#[test]
fn lecture_2x3_json_has_design_keys_and_null_for_terminal() {
    let mdp = spec("lecture_2x3.yaml");
    let sol = solve(&mdp, &SolveArgs::new(Method::ValueIteration)).unwrap();
    let doc = serde_json::to_value(q_trainer::report::solution_json(&mdp, &sol)).unwrap();
    assert_eq!(doc["states"][5], "r1c2");
    assert_eq!(doc["actions"], serde_json::json!(["N", "S", "E", "W"]));
    assert_eq!(doc["q"][2][1], 100.0);
    assert!(
        doc["q"][5][0].is_null(),
        "terminal G has no available action"
    );
    assert!(doc["policy"][5].is_null());
    assert_eq!(doc["v"][3], 50.0);
}

/// Seed 002 §2.1.1: at state 4, left = −20 + γ·0 + γ²·100, right = 0 + γ·0 + γ²·20.
#[test]
fn mouse_turns_right_when_short_sighted_and_left_when_far_sighted() {
    let mdp = spec("lecture_mouse.yaml");
    for method in [
        Method::ValueIteration,
        Method::PolicyIteration,
        Method::QLearning,
    ] {
        for (gamma, left, right, turn) in [(0.1, -19.0, 0.2, "right"), (0.9, 61.0, 16.2, "left")] {
            let mut args = SolveArgs::new(method);
            args.gamma = Some(gamma);
            let sol = solve(&mdp, &args).unwrap();
            assert!(
                (q(&mdp, &sol, "s4", "left") - left).abs() < 1e-9,
                "{method:?} γ={gamma}"
            );
            assert!(
                (q(&mdp, &sol, "s4", "right") - right).abs() < 1e-9,
                "{method:?} γ={gamma}"
            );
            let s4 = mdp.states.iter().position(|s| s == "s4").unwrap();
            assert_eq!(
                mdp.actions[sol.policy[s4].unwrap()],
                turn,
                "{method:?} γ={gamma}"
            );
        }
    }
}

#[test]
fn planners_pick_the_lectures_best_actions() {
    // Rollout and MCTS estimate Q; in the 2×3 grid the best first moves are clear-cut:
    // S3 down (100 vs ≤ 50 otherwise) and S5 right (100).
    let mdp = spec("lecture_2x3.yaml");
    for method in [Method::Rollout, Method::Mcts] {
        let sol = solve(&mdp, &SolveArgs::new(method)).unwrap();
        assert_eq!(
            sol.policy[2].map(|a| mdp.actions[a].as_str()),
            Some("S"),
            "{method:?}"
        );
        assert_eq!(
            sol.policy[4].map(|a| mdp.actions[a].as_str()),
            Some("E"),
            "{method:?}"
        );
        // Taking the +100 move is worth exactly 100 in every simulation.
        assert_eq!(q(&mdp, &sol, "r0c2", "S"), 100.0, "{method:?}");
    }
}

#[test]
fn every_solver_is_deterministic_for_a_seed() {
    let mdp = spec("lecture_mouse.yaml");
    for method in [
        Method::ValueIteration,
        Method::PolicyIteration,
        Method::PolicyEvaluation,
        Method::QLearning,
        Method::Sarsa,
        Method::Rollout,
        Method::Mcts,
    ] {
        let mut args = SolveArgs::new(method);
        args.seed = 42;
        let a = solve(&mdp, &args).unwrap();
        let b = solve(&mdp, &args).unwrap();
        let bits = |s: &q_trainer::solvers::Solution| {
            s.q.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b), "{method:?}");
        assert_eq!(a.policy, b.policy);
    }
}

#[test]
fn policy_evaluation_of_the_random_policy_by_hand() {
    // Mouse, γ = 0.9, random policy: at s4 left/right each ½.
    // V(s6) = 100, V(s5) = 0.9·100 = 90, V(s9) = 20, V(s8) = 18;
    // V(s4) = ½(−20 + 0.9·90) + ½(0 + 0.9·18) = ½·61 + ½·16.2 = 38.6.
    let mdp = spec("lecture_mouse.yaml");
    let sol = solve(&mdp, &SolveArgs::new(Method::PolicyEvaluation)).unwrap();
    let s4 = mdp.states.iter().position(|s| s == "s4").unwrap();
    assert!((sol.v[s4] - 38.6).abs() < 1e-9, "{}", sol.v[s4]);
}
