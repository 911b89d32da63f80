//! Bad MDP specs are refused with a message that names the problem.

#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on bad fixtures by design

use q_trainer::spec::{SpecError, parse_spec};

#[test]
fn unknown_state_in_a_transition() {
    let e = parse_spec("t.yaml", "gamma: 0.9\nmdp:\n  states: [a, b]\n  terminal: [b]\n  transitions:\n    - {from: a, action: go, to: c}\n").unwrap_err();
    assert!(
        matches!(e, SpecError::UnknownState { ref place, .. } if place == "transition 0"),
        "{e}"
    );
    assert!(
        e.to_string().contains("unknown state `c`") && e.to_string().contains("t.yaml"),
        "{e}"
    );
}

#[test]
fn probabilities_not_summing_to_one() {
    let text = "gamma: 0.9\nmdp:\n  states: [a, b]\n  terminal: [b]\n  transitions:\n    - {from: a, action: go, to: b, p: 0.5}\n    - {from: a, action: go, to: a, p: 0.3}\n";
    let e = parse_spec("t.yaml", text).unwrap_err();
    assert!(matches!(e, SpecError::ProbabilitySum { .. }), "{e}");
    assert!(e.to_string().contains("(a, go) sum to 0.8"), "{e}");
}

#[test]
fn a_map_with_no_free_cell() {
    let e = parse_spec(
        "t.yaml",
        "gamma: 0.5\ngridworld:\n  rows: [\"##\"]\n  actions: [N]\n  walls: [\"#\"]\n",
    )
    .unwrap_err();
    assert!(matches!(e, SpecError::NoFreeCell { .. }), "{e}");
}

#[test]
fn an_unreachable_goal() {
    // G is walled off from the start.
    let text = "gamma: 0.5\nstart: [0, 0]\ngridworld:\n  rows: [\".#G\"]\n  actions: [E, W]\n  walls: [\"#\"]\n  terminal: [G]\n";
    let e = parse_spec("t.yaml", text).unwrap_err();
    assert!(matches!(e, SpecError::UnreachableGoal { .. }), "{e}");
    assert!(e.to_string().contains("r0c2"), "{e}");
}

#[test]
fn other_mistakes() {
    let cases = [
        (
            "gamma: 1.5\nmdp:\n  states: [a]\n  transitions: [{from: a, action: x, to: a}]\n",
            "gamma",
        ),
        (
            "gamma: 1.0\nmdp:\n  states: [a]\n  transitions: [{from: a, action: x, to: a}]\n",
            "continuing",
        ),
        ("gamma: 0.5\n", "needs a `gridworld` or an `mdp`"),
        (
            "gamma: 0.5\ngridworld:\n  rows: [\"..\", \".\"]\n  actions: [N]\n",
            "row 1",
        ),
        (
            "gamma: 0.5\ngridworld:\n  rows: [\"..\"]\n  actions: [UP]\n",
            "unknown action `UP`",
        ),
        ("gamma: 0.5\nbogus: 1\n", "bogus"),
        ("gamma: [\n", "not a valid MDP spec"),
    ];
    for (text, needle) in cases {
        let e = parse_spec("t.yaml", text).unwrap_err().to_string();
        assert!(e.contains(needle), "`{needle}` not in: {e}");
    }
}

#[test]
fn unknown_terminal_state_names_the_terminal_list() {
    // Issue 15, finding 9: this said `transition 18446744073709551615`.
    let e = parse_spec(
        "t.yaml",
        "gamma: 0.9\nmdp:\n  states: [a, b]\n  terminal: [zz]\n  transitions:\n    - {from: a, action: go, to: b}\n",
    )
    .unwrap_err()
    .to_string();
    assert_eq!(e, "t.yaml: terminal: unknown state `zz` (declared: a, b)");
}

#[test]
fn a_directory_or_an_endless_file_is_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let e = q_trainer::spec::load_spec(dir.path())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("cannot read: is a directory, not a file"),
        "{e}"
    );
    let e = q_trainer::spec::load_spec(std::path::Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("larger than"), "{e}");
}

proptest::proptest! {
    // Any text: a spec or one line of error, never a panic.
    #[test]
    fn arbitrary_text_gives_a_spec_or_one_line(text in "(?s).{0,300}") {
        if let Err(e) = parse_spec("t.yaml", &text) {
            proptest::prop_assert_eq!(e.to_string().lines().count(), 1, "{}", e);
        }
    }

    // Mutations of a valid spec: the same.
    #[test]
    fn mutated_specs_give_a_spec_or_an_error(
        rows in proptest::collection::vec("[.#GS]{0,6}", 0..5),
        gamma in proptest::num::f64::ANY,
    ) {
        let quoted: Vec<String> = rows.iter().map(|r| format!("\"{r}\"")).collect();
        let text = format!(
            "gamma: {gamma}\ngridworld:\n  rows: [{}]\n  actions: [N, S, E, W]\n  walls: [\"#\"]\n  terminal: [G]\n  enter_reward: {{G: 100}}\n",
            quoted.join(", ")
        );
        if let Err(e) = parse_spec("t.yaml", &text) {
            proptest::prop_assert_eq!(e.to_string().lines().count(), 1, "{}", e);
        }
    }
}
