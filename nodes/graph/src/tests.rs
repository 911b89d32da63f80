//! The executor in the closed loop with the other nodes' cores, through [`Chain`]: the
//! lockstep chain of the DDS node set in one process (the same calls in the same order),
//! with hand-built policies (`policy_executor::testing`), seeded, on sim time only.

use gridmap::GridMap;
use msgs::Odometry;
use policy_executor::testing::{loaded, options_policy, task1_policy};
use policy_executor::{Executor, Explore, OptionDecision, Params, Status};

use crate::inproc::{Chain, Client, Step};

/// One goal, sent at the first decision; every status kept (repeats dropped) and the
/// bumper's rising edges counted. It never says it is finished: the chain answers every
/// period, and the next goal of a test starts at the next decision, as goal_sender's does
/// after a goal that ended at `on_odom`.
#[derive(Default)]
struct OneGoal {
    goal: Option<(f64, f64)>,
    statuses: Vec<Status>,
    bumps: u32,
    bumper_was: bool,
    done: bool,
}

impl Client for OneGoal {
    fn on_period(&mut self, _t_s: f64, _truth: &Odometry, bumper: bool) {
        if bumper && !self.bumper_was {
            self.bumps += 1;
        }
        self.bumper_was = bumper;
    }

    fn on_status(&mut self, text: &str) {
        let s = Status::from_text(text).unwrap_or_else(|| panic!("not a status: {text}"));
        if self.statuses.last() != Some(&s) {
            self.statuses.push(s.clone());
        }
        self.done |= matches!(s, Status::Reached | Status::Failed(_));
    }

    fn next_goal(&mut self, _now_s: f64) -> Option<(f64, f64)> {
        self.goal.take()
    }

    fn finished(&self) -> bool {
        false
    }
}

/// The chain on `map` at wheel slip `slip`, the sim's noise seed `seed`, the 0.2 m disc.
struct Run {
    chain: Chain,
    /// A shove the odometry does not see: once the true x passes x₀ [m] the true pose
    /// moves by (dx, dy) [m] (once; the disc must fit there).
    push: Option<(f64, f64, f64)>,
    /// Largest distance between the executor's pose and the truth during the last goal [m].
    max_pose_error_m: f64,
}

impl Run {
    fn new(map: GridMap, exec: impl FnOnce(&Params) -> Executor, slip: f64, seed: u64) -> Run {
        let sim_p = sim::Params {
            seed,
            wheel_slip_std: slip,
            robot_radius_m: 0.2,
            lockstep: true,
            ..sim::Params::default()
        };
        let ctrl_p = velocity_controller::Params {
            control_trigger: velocity_controller::ControlTrigger::Lockstep,
            ..velocity_controller::Params::default()
        };
        let exec_p = Params {
            lockstep: true,
            ..Params::default()
        };
        let world = sim::World::new(sim_p, map).expect("a free start");
        let chain = Chain::new(
            world,
            sonar::Params::default(),
            odometry::Params::default(),
            ctrl_p,
            &exec_p,
            exec(&exec_p),
        )
        .expect("a lockstep chain");
        Run {
            chain,
            push: None,
            max_pose_error_m: 0.0,
        }
    }

    /// Drives to (x, y) until the goal ends or `max_s` of sim time pass.
    fn goal(&mut self, x_m: f64, y_m: f64, max_s: f64) -> OneGoal {
        let mut client = OneGoal {
            goal: Some((x_m, y_m)),
            ..OneGoal::default()
        };
        self.max_pose_error_m = 0.0;
        let t0 = self.chain.sim.world().time_s();
        while self.chain.sim.world().time_s() - t0 < max_s {
            let step = self.chain.period(&mut client).expect("the chain runs");
            assert_eq!(step, Step::Running);
            if client.done {
                return client;
            }
            let truth = self.chain.sim.world().pose();
            if let Some(p) = self.chain.exec().pose() {
                let e = (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m);
                self.max_pose_error_m = self.max_pose_error_m.max(e);
            }
            if let Some((x0, dx, dy)) = self.push
                && truth.x_m >= x0
            {
                self.push = None;
                let mut p = truth;
                p.x_m += dx;
                p.y_m += dy;
                self.chain
                    .sim
                    .world_mut()
                    .teleport(p)
                    .expect("the pushed disc fits");
            }
        }
        client.statuses.push(Status::Failed("test timeout".into()));
        client
    }

    /// Ground-truth distance to (x, y) [m].
    fn truth_error_m(&self, x_m: f64, y_m: f64) -> f64 {
        let p = self.chain.sim.world().pose();
        (p.x_m - x_m).hypot(p.y_m - y_m)
    }
}

impl OneGoal {
    fn status(&self) -> Status {
        self.statuses.last().cloned().unwrap_or(Status::Idle)
    }
}

fn task1_executor(p: &Params) -> Executor {
    Executor::new(
        p.clone(),
        loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    )
}

/// The options policy on a 10×10 arena it knows only the size of.
fn options_executor(p: &Params) -> Executor {
    Executor::new(
        p.clone(),
        loaded(options_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    )
}

#[test]
fn task1_closed_loop_reaches_the_reports_four_goals_within_half_a_cell() {
    // Seed 002 §4.6.2 (Figure 4.8): (0,0) → (1250,1250) → (−750,1250) → (−2250,750)
    // → (250,−250) mm, with the sim's default 1 % wheel slip.
    let mut r = Run::new(GridMap::empty(10, 10, 0.5), task1_executor, 0.01, 11);
    for &(x, y) in &[(1.25, 1.25), (-0.75, 1.25), (-2.25, 0.75), (0.25, -0.25)] {
        let g = r.goal(x, y, 120.0);
        let err = r.truth_error_m(x, y);
        println!(
            "goal ({x}, {y}): {} at t = {:.1} s, truth error {err:.3} m",
            g.status().text(),
            r.chain.sim.world().time_s()
        );
        assert_eq!(g.status(), Status::Reached, "goal ({x}, {y})");
        assert!(err < 0.25, "{err}");
        assert_eq!(g.bumps, 0);
    }
}

/// A wall of four cells at column `col` (rows 3…6), for the sim alone.
fn wall_map(col: usize) -> GridMap {
    let rows: Vec<String> = (0..10)
        .map(|m| {
            (0..10)
                .map(|n| {
                    if (3..=6).contains(&m) && n == col {
                        '#'
                    } else {
                        '.'
                    }
                })
                .collect()
        })
        .collect();
    let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
    GridMap::from_ascii(&rows, 0.5).expect("valid")
}

/// Around [`wall_map`]'s wall to (1.75, 0.25) with `exec`: the status, the decisions and the
/// committed path [m].
fn options_decisions(exec: fn(&Params) -> Executor) -> (Status, Vec<OptionDecision>, f64) {
    let mut r = Run::new(wall_map(6), exec, 0.01, 11);
    let g = r.goal(1.75, 0.25, 300.0);
    let e = r.chain.exec();
    (g.status(), e.option_decisions().to_vec(), e.option_path_m())
}

fn exploring_options_executor(p: &Params) -> Executor {
    options_executor(p).with_exploration(Explore::new(1.0, 9))
}

#[test]
fn the_executor_records_each_hit_point_choice_as_the_online_learner_needs_it() {
    // Greedy (the node's way): every recorded option is the policy's greedy one.
    let (status, greedy, path_m) = options_decisions(options_executor);
    println!("greedy: {status:?}, {greedy:?}, path {path_m:.3} m");
    assert_eq!(status, Status::Reached);
    assert!(
        !greedy.is_empty(),
        "the wall between start and goal is a hit point"
    );
    let policy = options_policy(10, 10);
    for d in &greedy {
        assert_eq!(Some(d.option), policy.greedy_action(d.state), "{d:?}");
        assert!(d.length_m >= 0.5 && d.to_goal_m > 0.0, "{d:?}");
    }
    // The decisions' legs are the path from the first decision on (here the start cell,
    // beside the wall, is the hit point: the whole path), at least the 1.75 m straight line.
    let legs_m: f64 = greedy.iter().map(|d| d.length_m).sum();
    assert!(
        legs_m <= path_m + 1e-9 && path_m >= 1.75,
        "{legs_m} {path_m}"
    );
    // ε = 1: the sides are the explorer's draws, the same for the same seed, and the goal
    // is reached either way (both sides go round a wall in an open arena).
    let (s1, explored, _) = options_decisions(exploring_options_executor);
    let (s2, again, _) = options_decisions(exploring_options_executor);
    println!("explored: {s1:?}, {explored:?}");
    assert_eq!((s1, s2), (Status::Reached, Status::Reached));
    assert!(!explored.is_empty());
    assert_eq!(explored, again);
    // Seed 9's first draw takes the side the greedy policy does not (seeds 7 and 8 draw the
    // greedy one): exploration reaches the choice.
    assert_ne!(
        Some(explored[0].option),
        policy.greedy_action(explored[0].state),
        "{explored:?}"
    );
}

#[test]
fn task3_options_closed_loop_goes_around_a_wall_it_only_sees_by_sonar() {
    let mut r = Run::new(wall_map(6), options_executor, 0.01, 11);
    let g = r.goal(1.75, 0.25, 300.0);
    let err = r.truth_error_m(1.75, 0.25);
    println!(
        "options around the wall: {} at t = {:.1} s, error {err:.3} m, sensed {:?}",
        g.status().text(),
        r.chain.sim.world().time_s(),
        r.chain.exec().sensed_obstacles()
    );
    assert_eq!(g.status(), Status::Reached);
    assert!(err < 0.25);
    assert_eq!(g.bumps, 0);
}

#[test]
fn pushed_into_a_wall_the_robot_backs_off_relocalises_and_reaches_the_goal() {
    // The wall at column 7 (x 1.0…1.5 m). The robot drives east from (0, 0) to the centre
    // of (4, 6), (0.75, 0.25), where the wall is 0.25 m ahead. Once past x = 0.55 it is
    // shoved 0.1 m east (beyond the 0.08 m gate of the drift correction, so driving does
    // not correct it): believing itself 0.1 m behind, it brakes for the centre into the
    // wall (disc front at 0.85 + 0.2 > 1.0). It must back off, relocalise standing still,
    // re-plan and still get there.
    let mut r = Run::new(wall_map(7), options_executor, 0.01, 11);
    r.push = Some((0.55, 0.1, 0.0));
    let g = r.goal(2.25, 0.25, 300.0);
    let texts: Vec<String> = g.statuses.iter().map(Status::text).collect();
    println!("statuses {texts:?}, contacts {}", g.bumps);
    assert!(r.push.is_none(), "the push happened");
    assert!(g.bumps >= 1, "the push caused a contact");
    assert!(
        texts
            .iter()
            .any(|t| t.starts_with("recovering: contact at")),
        "{texts:?}"
    );
    assert_eq!(g.status(), Status::Reached, "{texts:?}");
    assert!(r.truth_error_m(2.25, 0.25) < 0.25);
    // The recovery came before the arrival.
    let rec = texts.iter().position(|t| t.starts_with("recovering"));
    assert!(rec < texts.iter().position(|t| t == "reached"));
}

#[test]
fn localisation_holds_within_a_few_cm_over_a_map_at_three_percent_slip() {
    // Three goals around and behind the wall at 3 % wheel slip (three times the
    // default): the executor's pose stays within 5 cm of the ground truth throughout.
    let mut r = Run::new(wall_map(7), options_executor, 0.03, 5);
    let mut worst = 0.0f64;
    for &(x, y) in &[(2.25, 0.25), (1.75, 2.25), (-2.25, -1.75)] {
        let g = r.goal(x, y, 300.0);
        worst = worst.max(r.max_pose_error_m);
        println!(
            "goal ({x}, {y}): {}, pose error ≤ {:.3} m",
            g.status().text(),
            r.max_pose_error_m
        );
        assert_eq!(g.status(), Status::Reached, "goal ({x}, {y})");
        assert_eq!(g.bumps, 0);
    }
    assert!(worst < 0.05, "largest pose error {worst:.3} m");
}
