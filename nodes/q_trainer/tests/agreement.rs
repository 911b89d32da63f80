//! Property tests: policy evaluation, value iteration, policy iteration and Q-learning
//! agree on random MDPs; every sampled solver is deterministic for a seed.

#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on bad fixtures by design

use proptest::prelude::*;
use q_trainer::model::{FiniteMdp, Outcome};
use q_trainer::solvers::{self, SamplingConfig};
use q_trainer::tabular::{Alpha, EpsilonSchedule};

/// A random MDP: `n` states, the last terminal; each (s, a) has 1–3 outcomes whose
/// weights are normalised to probability 1 (or one outcome if `deterministic`).
fn mdp_strategy(max_actions: usize, deterministic: bool) -> impl Strategy<Value = FiniteMdp> {
    (2usize..6, 1usize..=max_actions).prop_flat_map(move |(n, na)| {
        let outcome = (0..n, 1u32..10, -5i32..=5);
        let per_pair = proptest::collection::vec(outcome, if deterministic { 1..2 } else { 1..4 });
        proptest::collection::vec(per_pair, (n - 1) * na).prop_map(move |pairs| {
            let mut outcomes = Vec::new();
            for (k, outs) in pairs.iter().enumerate() {
                let _ = k;
                let total: u32 = outs.iter().map(|o| o.1).sum();
                outcomes.push(
                    outs.iter()
                        .map(|&(to, w, r)| Outcome {
                            p: f64::from(w) / f64::from(total),
                            next: to,
                            reward: f64::from(r),
                        })
                        .collect(),
                );
            }
            outcomes.extend((0..na).map(|_| Vec::new()));
            let mut terminal = vec![false; n];
            terminal[n - 1] = true;
            FiniteMdp {
                states: (0..n).map(|s| format!("s{s}")).collect(),
                actions: (0..na).map(|a| format!("a{a}")).collect(),
                terminal,
                outcomes,
                start: None,
                gamma: 0.8,
            }
        })
    })
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            if x.is_nan() && y.is_nan() {
                0.0
            } else {
                (x - y).abs()
            }
        })
        .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    /// With one action per state the random policy is the only policy: V^random = V*.
    #[test]
    fn policy_evaluation_equals_value_iteration_with_one_action(mdp in mdp_strategy(1, false)) {
        let vi = solvers::value_iteration(&mdp, 0.8, 1e-12, 100_000);
        let pe = solvers::policy_evaluation_random(&mdp, 0.8, 1e-12, 100_000);
        prop_assert!(max_diff(&vi.v, &pe.v) < 1e-8);
        prop_assert!(max_diff(&vi.q.values, &pe.q.values) < 1e-8);
    }

    /// Policy iteration and value iteration reach the same optimal values.
    #[test]
    fn policy_iteration_equals_value_iteration(mdp in mdp_strategy(3, false)) {
        let vi = solvers::value_iteration(&mdp, 0.8, 1e-12, 100_000);
        let pi = solvers::policy_iteration(&mdp, 0.8, 1e-12, 100_000);
        prop_assert!(max_diff(&vi.v, &pi.v) < 1e-6, "{:?} vs {:?}", vi.v, pi.v);
    }

    /// V* ≥ V^random state by state (the optimum is at least as good as any policy).
    #[test]
    fn optimal_values_dominate_the_random_policy(mdp in mdp_strategy(3, false)) {
        let vi = solvers::value_iteration(&mdp, 0.8, 1e-12, 100_000);
        let pe = solvers::policy_evaluation_random(&mdp, 0.8, 1e-12, 100_000);
        for (a, b) in vi.v.iter().zip(&pe.v) {
            prop_assert!(a + 1e-8 >= *b);
        }
    }

    /// On deterministic MDPs Q-learning with α = 1 and uniformly random behaviour from
    /// random starts is asynchronous value iteration: it reaches Q* (to γ^k, negligible).
    #[test]
    fn q_learning_equals_value_iteration_on_deterministic_mdps(mdp in mdp_strategy(3, true)) {
        let vi = solvers::value_iteration(&mdp, 0.8, 1e-12, 100_000);
        let cfg = SamplingConfig {
            gamma: 0.8,
            alpha: Alpha::Constant(1.0),
            epsilon: EpsilonSchedule::Constant(1.0),
            episodes: 3000,
            max_steps: 60,
            seed: 9,
        };
        let ql = solvers::q_learning(&mdp, &cfg, &mut |_| {});
        // States that random starts and moves never reach keep Q = 0: compare reached ones.
        for s in mdp.decision_states() {
            for a in 0..mdp.actions.len() {
                prop_assert!((vi.q.get(s, a) - ql.q.get(s, a)).abs() < 1e-6, "s{s} a{a}");
            }
        }
    }

    #[test]
    fn sampled_solvers_repeat_for_a_seed(mdp in mdp_strategy(3, false), seed in 0u64..1000) {
        let cfg = SamplingConfig {
            gamma: 0.8,
            alpha: Alpha::Constant(0.3),
            epsilon: EpsilonSchedule::Constant(0.2),
            episodes: 50,
            max_steps: 20,
            seed,
        };
        let bits = |s: &solvers::Solution| s.q.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(&solvers::q_learning(&mdp, &cfg, &mut |_| {})), bits(&solvers::q_learning(&mdp, &cfg, &mut |_| {})));
        prop_assert_eq!(bits(&solvers::sarsa(&mdp, &cfg, &mut |_| {})), bits(&solvers::sarsa(&mdp, &cfg, &mut |_| {})));
        let p = solvers::PlannerConfig { gamma: 0.8, simulations: 20, horizon: 5, exploration: 5.0, seed };
        prop_assert_eq!(bits(&solvers::policy_rollout(&mdp, &p)), bits(&solvers::policy_rollout(&mdp, &p)));
        prop_assert_eq!(bits(&solvers::mcts(&mdp, &p)), bits(&solvers::mcts(&mdp, &p)));
    }
}

/// The stochastic property's RNG seed: its 48 MDPs are the same on every run.
const STOCHASTIC_PROPERTY_SEED: u64 = 20_261_224;

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 48,
        rng_seed: proptest::test_runner::RngSeed::Fixed(STOCHASTIC_PROPERTY_SEED),
        .. ProptestConfig::default()
    })]

    /// On stochastic MDPs Q-learning with α = 1/n^0.8 approaches Q*, to within sampling
    /// noise. That noise is set by the values' range, not the rewards' (|V| ≤ 5 / (1 − γ)
    /// = 25, so one-step targets spread up to ±25), and by the rarest state-action, which
    /// may be reached only as an episode's start (1 in 3–8 episodes). With 4 000 episodes
    /// and a tolerance of 1.5 the property failed on a CI run (stop 29; the case is in
    /// `agreement.proptest-regressions` and re-runs first): s1 is only ever a start, its
    /// target is +9 or −21, and Q-learning gave V(s1) 0.52 for −1.00 (seeds 4 and 5: 0.11
    /// and −0.85). With 16 000 episodes the same case gives −1.18, −0.78, −0.96 (about 4×
    /// the samples, half the noise), and the MDPs are drawn from a fixed seed so CI does
    /// not sample new ones on every run.
    #[test]
    fn q_learning_approaches_value_iteration_on_stochastic_mdps(mdp in mdp_strategy(2, false)) {
        let vi = solvers::value_iteration(&mdp, 0.8, 1e-12, 100_000);
        let cfg = SamplingConfig {
            gamma: 0.8,
            alpha: Alpha::Visits { power: 0.8 },
            epsilon: EpsilonSchedule::Constant(1.0),
            episodes: 16_000,
            max_steps: 50,
            seed: 3,
        };
        let ql = solvers::q_learning(&mdp, &cfg, &mut |_| {});
        for s in mdp.decision_states() {
            prop_assert!((vi.v[s] - ql.v[s]).abs() < 1.5, "V(s{s}) {} vs {}", vi.v[s], ql.v[s]);
        }
    }
}
