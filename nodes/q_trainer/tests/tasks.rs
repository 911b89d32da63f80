//! The report's tasks as models: rewards, the seed-faithful loop, and the policies.

#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on bad fixtures by design

use grid_policy::{Policy, Task};
use gridmap::{Cell, GridMap};
use q_trainer::detmodel::{BLOCKED, faithful_episode, report_reward};
use q_trainer::evaluate::{EvalConfig, evaluate, rollout};
use q_trainer::tasks::{self, TASK2_GOAL, TASK2_MAP};
use q_trainer::train::{LearnMode, TrainConfig, train};

#[test]
fn reward_is_eq_4_6_as_coded_in_figure_4_14() {
    // Goal offset (3, 1), move (1, 0): ‖rel‖ = √10, d1 = |3·0 − 1·1|/√10 = 1/√10,
    // d2 = √10 − |3·1 + 1·0|/√10 = 7/√10, R = −(1 + 1/√10)(1 + 7/√10).
    let r10 = 10f64.sqrt();
    let want = -(1.0 + 1.0 / r10) * (1.0 + 7.0 / r10);
    assert!((report_reward(3, 1, 1, 0) - want).abs() < 1e-12);
    // Straight at the goal two cells away: d1 = 0, d2 = 2 − 1 = 1, R = −2.
    assert_eq!(report_reward(0, 2, 0, 1), -2.0);
    // The absolute values make the reverse move cost the same (Figure 4.14's `abs`).
    assert_eq!(report_reward(0, 2, 0, -1), -2.0);
}

#[test]
fn seed_faithful_loop_by_hand_on_a_one_row_map() {
    // Map "...", goal (0, 2), start (0, 0). Report action order (1,1) (1,0) (1,−1) (0,1)…
    // From (0,0): actions 0, 1, 2 leave the map → Q = −∞ (3 updates, no move); action 3
    // (0,1) E: R = report_reward(0, 2, 0, 1) = −2, Q = −2 + 0.95·max Q((0,1)) = −2.
    // From (0,1): again 3 × −∞, then E: R = report_reward(0, 1, 0, 1) = −(1)(1 + 1 − 1) = −1,
    // the goal's Q row is 0, so Q = −1. 8 updates, 2 steps.
    let map = GridMap::from_ascii(&["..."], 0.5).unwrap();
    let t = tasks::task2(&map, Cell::new(0, 2)).unwrap();
    let mut q = vec![[0.0; 8]; 3];
    let st = faithful_episode(&mut q, &t, 0, 0.95, 100);
    assert_eq!((st.updates, st.steps, st.reached), (8, 2, true));
    assert_eq!(q[0][3], -2.0);
    assert_eq!(q[1][3], -1.0);
    assert_eq!(q[0][0], f64::NEG_INFINITY);
    assert_eq!(t.next[0][0], BLOCKED);
}

fn cfg(task: Task, mode: LearnMode) -> TrainConfig {
    let mut c = TrainConfig::report_defaults(task);
    c.mode = mode;
    c.episodes = 100_000;
    c.epsilon = q_trainer::tabular::EpsilonSchedule::Linear {
        start: 1.0,
        end: 0.05,
        episodes: 50_000,
    };
    c.step_max = 40;
    c
}

#[test]
fn task1_reaches_every_goal_from_every_start_near_the_optimum() {
    for mode in [LearnMode::SeedFaithful, LearnMode::EpsilonGreedy] {
        let out = train(&cfg(Task::Task1, mode), &mut |_, _, _, _| {}).unwrap();
        let map = GridMap::empty(10, 10, 0.5);
        let (mut ratio_sum, mut n) = (0.0, 0);
        for s in map.free_cells() {
            for g in map.free_cells() {
                if s == g {
                    continue;
                }
                let r = rollout(&out.policy, &map, s, g, 100);
                assert!(r.reached && !r.collided, "{mode:?}: {s:?} → {g:?}");
                // Optimum on the empty 8-connected grid: Dijkstra = octile distance.
                let opt = map.shortest_path_8(s, g).unwrap().1;
                ratio_sum += r.length_m / opt;
                n += 1;
            }
        }
        let mean = ratio_sum / f64::from(n);
        assert!(mean <= 1.05, "{mode:?}: mean path ratio {mean}");
    }
}

#[test]
fn task2_reaches_the_goal_from_every_free_cell_near_the_optimum() {
    let map = GridMap::from_ascii(&TASK2_MAP, 0.5).unwrap();
    for mode in [LearnMode::SeedFaithful, LearnMode::EpsilonGreedy] {
        let mut c = cfg(Task::Task2, mode);
        c.map = Some(map.clone());
        let out = train(&c, &mut |_, _, _, _| {}).unwrap();
        let dist = map.distances_to(TASK2_GOAL);
        let (mut ratio_sum, mut n) = (0.0, 0);
        for s in map.free_cells() {
            if s == TASK2_GOAL {
                continue;
            }
            let r = rollout(&out.policy, &map, s, TASK2_GOAL, 200);
            assert!(r.reached && !r.collided, "{mode:?}: from {s:?}");
            ratio_sum += r.length_m / dist[map.index(s).unwrap()];
            n += 1;
        }
        let mean = ratio_sum / f64::from(n);
        assert!(mean <= 1.05, "{mode:?}: mean path ratio {mean}");
        assert!(out.converged_at.is_some());
    }
}

#[test]
fn task2_refuses_a_goal_in_an_obstacle_and_a_walled_goal() {
    let map = GridMap::from_ascii(&TASK2_MAP, 0.5).unwrap();
    assert!(
        tasks::task2(&map, Cell::new(2, 3))
            .unwrap_err()
            .to_string()
            .contains("in an obstacle")
    );
    assert!(
        tasks::task2(&map, Cell::new(10, 0))
            .unwrap_err()
            .to_string()
            .contains("off the map")
    );
    let walled = GridMap::from_ascii(&["..#.", "..##"], 0.5).unwrap();
    assert!(
        tasks::task2(&walled, Cell::new(0, 3))
            .unwrap_err()
            .to_string()
            .contains("cannot be reached")
    );
    let full = GridMap::from_ascii(&["##"], 0.5).unwrap();
    assert!(
        tasks::task2(&full, Cell::new(0, 0))
            .unwrap_err()
            .to_string()
            .contains("no free cell")
    );
}

#[test]
fn same_seed_same_policy_for_every_task() {
    for task in [Task::Task1, Task::Task2, Task::Task3, Task::Task3Options] {
        let mut c = TrainConfig::report_defaults(task);
        c.episodes = if task == Task::Task3Options {
            600
        } else {
            3000
        };
        let a = train(&c, &mut |_, _, _, _| {}).unwrap();
        let b = train(&c, &mut |_, _, _, _| {}).unwrap();
        let bits = |p: &Policy| p.q().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.policy), bits(&b.policy), "{task:?}");
        c.seed = 2;
        let d = train(&c, &mut |_, _, _, _| {}).unwrap();
        assert_ne!(
            bits(&a.policy),
            bits(&d.policy),
            "{task:?}: another seed learns differently"
        );
    }
}

#[test]
fn task3_options_beat_the_report_state_on_unseen_random_maps() {
    // Training maps come from seed 1's generator; evaluation draws its maps from seed 7.
    let mut oc = TrainConfig::report_defaults(Task::Task3Options);
    oc.episodes = 10_000;
    let options = train(&oc, &mut |_, _, _, _| {}).unwrap().policy;
    for size in [10, 20] {
        let mut rc = TrainConfig::report_defaults(Task::Task3);
        rc.rows = size;
        rc.cols = size;
        rc.episodes = 100_000;
        let report = train(&rc, &mut |_, _, _, _| {}).unwrap().policy;
        let ecfg = EvalConfig {
            episodes: 400,
            seed: 7,
            grid: Some(size),
            map: None,
            occupied_fraction: 0.2,
        };
        let o = evaluate("options", &options, &ecfg).unwrap();
        let r = evaluate("report", &report, &ecfg).unwrap();
        assert!(
            o.success_rate >= 0.95,
            "{size}: options success {}",
            o.success_rate
        );
        assert!(
            o.path_length_ratio <= 1.3,
            "{size}: options ratio {}",
            o.path_length_ratio
        );
        assert_eq!(o.collision_rate, 0.0);
        assert!(
            r.success_rate < o.success_rate,
            "{size}: report {} vs options {}",
            r.success_rate,
            o.success_rate
        );
    }
}

#[test]
fn evaluate_refuses_a_task2_policy_on_another_map() {
    let map = GridMap::from_ascii(&TASK2_MAP, 0.5).unwrap();
    let mut c = cfg(Task::Task2, LearnMode::SeedFaithful);
    c.episodes = 1000;
    c.map = Some(map);
    let p = train(&c, &mut |_, _, _, _| {}).unwrap().policy;
    let other = GridMap::empty(10, 10, 0.5);
    let e = evaluate(
        "p",
        &p,
        &EvalConfig {
            episodes: 1,
            seed: 1,
            grid: None,
            map: Some(other),
            occupied_fraction: 0.2,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("trained on map"), "{e}");
}
