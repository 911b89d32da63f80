//! Unit tests of the core: zones at their boundaries, the motion controller, the decision
//! loop and every failure reason. The executor in the closed loop with the other nodes'
//! cores is tested in `pioneer_graph` (its in-process runner).

use grid_policy::encoding::{relative_index, task3_actions};
use grid_policy::{Policy, SonarZones, StateEncoding, Task};
use gridmap::{Cell, GridMap};

use crate::executor::{Executor, Outputs, RangeUse, Status, load};
use crate::motion::{MotionConfig, MotionController, MotionPhase};
use crate::params::Params;
use crate::sensing::{Echo, Pose2, Zone, echo_of, wrap_deg, zone_of, zones};
use crate::testing::{loaded, table_policy, task1_policy};

// ---------------------------------------------------------------- policies built by hand

/// A task-3 (report state) table: Manhattan distance left, −∞ into a sensed zone.
fn task3_policy(rows: usize, cols: usize) -> Policy {
    let enc = StateEncoding::RelativeCellSonar4 { rows, cols };
    let actions = task3_actions();
    let mut q = vec![f64::NEG_INFINITY; enc.n_states() * actions.len()];
    for mr in -(rows as i32 - 1)..rows as i32 {
        for nr in -(cols as i32 - 1)..cols as i32 {
            let r = relative_index(rows, cols, mr, nr).expect("in range");
            for bits in 0..16 {
                let z = SonarZones::from_bits(bits);
                for (a, act) in actions.iter().enumerate() {
                    let (m2, n2) = (mr - act.dm, nr - act.dn);
                    if !z.blocked(a) && relative_index(rows, cols, m2, n2).is_some() {
                        q[(r * 16 + bits) * 4 + a] = -(1.0 + f64::from(m2.abs() + n2.abs()));
                    }
                }
            }
        }
    }
    table_policy(Task::Task3, enc, rows, cols, actions, q)
}

fn pose(x_m: f64, y_m: f64, yaw_rad: f64) -> Pose2 {
    Pose2 { x_m, y_m, yaw_rad }
}

// ---------------------------------------------------------------- §4.8.2 zones

#[test]
fn zone_boundaries_follow_the_report() {
    // N [45, 135), W [135, 180) ∪ (−180, −135), E [−45, 45), S [−135, −45).
    assert_eq!(zone_of(45.0), Zone::North);
    assert_eq!(zone_of(44.999), Zone::East);
    assert_eq!(zone_of(134.999), Zone::North);
    assert_eq!(zone_of(135.0), Zone::West);
    // 180 is in none of the report's intervals; it borders only W.
    assert_eq!(zone_of(180.0), Zone::West);
    assert_eq!(zone_of(-180.0), Zone::West);
    assert_eq!(zone_of(-135.0), Zone::South);
    assert_eq!(zone_of(-135.001), Zone::West);
    assert_eq!(zone_of(-45.0), Zone::East);
    assert_eq!(zone_of(-45.001), Zone::South);
    assert_eq!(zone_of(0.0), Zone::East);
}

#[test]
fn angle_is_sonar_plus_heading_wrapped_as_the_report_does() {
    // Angle = ∠sonar + ∠head; ≥ 180 → −360, ≤ −180 → +360 (180 kept).
    assert_eq!(wrap_deg(170.0 + 20.0), -170.0);
    assert_eq!(wrap_deg(-170.0 - 20.0), 170.0);
    assert_eq!(wrap_deg(180.0), 180.0);
    assert_eq!(wrap_deg(-180.0), 180.0);
    assert_eq!(wrap_deg(360.0 + 45.0), 45.0);
    // An obstacle dead ahead of a robot facing +y (90°) is to the north.
    let ahead = Echo {
        sonar_angle_deg: 0.0,
        range_from_centre_m: 0.4,
    };
    let z = zones(&[Some(ahead)], 90f64.to_radians(), 0.5, true);
    assert_eq!(
        z,
        SonarZones {
            north: true,
            ..SonarZones::default()
        }
    );
    // Behind-left of a robot facing 20°: 170 + 20 = 190 → −170, west.
    let behind = Echo {
        sonar_angle_deg: 170.0,
        range_from_centre_m: 0.4,
    };
    let z = zones(&[Some(behind)], 20f64.to_radians(), 0.5, true);
    assert!(z.west && !z.north && !z.east && !z.south);
}

#[test]
fn only_the_nearest_echo_within_the_threshold_sets_a_zone() {
    let east = Some(Echo {
        sonar_angle_deg: -10.0,
        range_from_centre_m: 0.30,
    });
    let north = Some(Echo {
        sonar_angle_deg: 90.0,
        range_from_centre_m: 0.35,
    });
    let far_south = Some(Echo {
        sonar_angle_deg: -90.0,
        range_from_centre_m: 0.9,
    });
    let all = [east, north, far_south, None];
    let nearest = zones(&all, 0.0, 0.5, true);
    assert_eq!(nearest.bits(), 0b0010, "only O_E: {nearest:?}");
    let every = zones(&all, 0.0, 0.5, false);
    assert_eq!(
        every.bits(),
        0b1010,
        "O_N and O_E, not the far south: {every:?}"
    );
    assert_eq!(zones(&all, 0.0, 0.2, false).bits(), 0, "all beyond 0.2 m");
}

#[test]
fn echo_is_taken_about_the_robot_centre() {
    // Transducer 3: (166, 27) mm, 10°. 1 m along its axis: x = 0.166 + cos 10°,
    // y = 0.027 + sin 10°.
    let e = echo_of(3, 1.0).expect("finite");
    let (x, y) = (
        0.166 + 10f64.to_radians().cos(),
        0.027 + 10f64.to_radians().sin(),
    );
    assert!((e.range_from_centre_m - x.hypot(y)).abs() < 1e-12);
    assert!((e.sonar_angle_deg - y.atan2(x).to_degrees()).abs() < 1e-9);
    assert!(echo_of(3, f64::INFINITY).is_none());
    assert!(echo_of(3, f64::NEG_INFINITY).is_none());
    assert!(echo_of(16, 1.0).is_none());
}

#[test]
fn sensed_map_message_starts_unknown() {
    // The executor's message: bottom row first, so cell (m, n) is at (9 − m)·10 + n.
    let exec = Executor::new(Params::default(), Err(crate::LoadError::NoPolicy));
    let g = exec.sensed_map(msgs::Time::default(), "map");
    assert_eq!(g.data.len(), 100);
    assert!(g.data.iter().all(|&v| v == -1));
    assert_eq!(
        (g.info.width, g.info.height, g.info.resolution),
        (10, 10, 0.5)
    );
}

// ---------------------------------------------------------------- §3.3.1 motion controller

fn config() -> MotionConfig {
    crate::executor::motion_config(&Params::default())
}

/// Ideal unicycle (eq. 3.8–3.10 with perfect velocity tracking), 10 ms steps.
fn integrate(p: &mut Pose2, v: f64, w: f64, dt: f64) {
    p.x_m += v * p.yaw_rad.cos() * dt;
    p.y_m += v * p.yaw_rad.sin() * dt;
    p.yaw_rad += w * dt;
}

#[test]
fn turn_to_then_move_to_next_converges_on_the_centre() {
    let mut c = MotionController::new(config());
    let mut p = pose(0.0, 0.0, 0.0);
    // Target behind-left: the controller must first turn on the spot (v = 0).
    c.start_leg(p, (-0.25, 0.75), true);
    assert_eq!(c.phase(), MotionPhase::Turn);
    let mut turned_without_moving = true;
    let mut arrived = false;
    for _ in 0..3000 {
        let s = c.step(p);
        if s.phase == MotionPhase::Turn && s.v_mps != 0.0 {
            turned_without_moving = false;
        }
        if s.arrived {
            arrived = true;
            break;
        }
        integrate(&mut p, s.v_mps, s.w_radps, 0.01);
    }
    assert!(turned_without_moving);
    assert!(arrived);
    let err = (p.x_m + 0.25).hypot(p.y_m - 0.75);
    assert!(err <= config().position_tolerance_m + 1e-3, "{err}");
}

#[test]
fn a_leg_straight_on_skips_the_turn_and_does_not_brake() {
    let mut c = MotionController::new(config());
    let p = pose(0.25, 0.25, 0.0);
    c.start_leg(p, (0.75, 0.25), false);
    assert_eq!(c.phase(), MotionPhase::Move);
    let s = c.step(pose(0.7, 0.25, 0.0));
    assert!((s.v_mps - config().max_linear_mps).abs() < 1e-9, "{s:?}");
    // With braking the speed near the centre is √(2 a d).
    c.start_leg(p, (0.75, 0.25), true);
    let s = c.step(pose(0.7, 0.25, 0.0));
    let expected = (2.0 * config().deceleration_mps2 * (0.05 - MotionConfig::BRAKE_LEAD_M)).sqrt();
    assert!((s.v_mps - expected).abs() < 1e-9, "{s:?}");
}

#[test]
fn slow_down_by_clearance_scales_the_top_speed_down_to_its_floor_and_is_off_at_zero() {
    let mut c = MotionController::new(config());
    let max = config().max_linear_mps;
    let p = pose(0.25, 0.25, 0.0);
    // A leg straight on (no braking), far from its end: the top speed decides.
    let speed = |c: &mut MotionController, clearance: f64| {
        c.start_leg(p, (2.25, 0.25), false);
        c.set_clearance_m(clearance);
        c.step(pose(0.3, 0.25, 0.0)).v_mps
    };
    assert!((speed(&mut c, 0.1) - max).abs() < 1e-9, "off by default");
    c.set_slow_clearance_m(0.5);
    assert!((speed(&mut c, f64::INFINITY) - max).abs() < 1e-9);
    assert!(
        (speed(&mut c, 0.6) - max).abs() < 1e-9,
        "clear beyond 0.5 m"
    );
    assert!(
        (speed(&mut c, 0.4) - 0.8 * max).abs() < 1e-9,
        "0.4 / 0.5 of it"
    );
    let floor = MotionConfig::CLEARANCE_SPEED_FLOOR * max;
    assert!(
        (speed(&mut c, 0.05) - floor).abs() < 1e-9,
        "never below the floor"
    );
    assert!(
        (speed(&mut c, f64::NAN) - max).abs() < 1e-9,
        "no reading: clear"
    );
    c.set_slow_clearance_m(0.0);
    assert!((speed(&mut c, 0.05) - max).abs() < 1e-9, "0 turns it off");
}

#[test]
fn the_executor_slows_down_by_its_front_sonars_when_slow_clearance_m_is_set() {
    let params = Params {
        slow_clearance_m: 0.5,
        ..Params::default()
    };
    let mut e = Executor::new(
        params,
        loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    );
    assert!(e.front_clearance_m().is_infinite());
    for i in 0..16 {
        e.on_range(i, if i == 3 { 0.3 } else { 4.0 });
    }
    assert!((e.front_clearance_m() - 0.3).abs() < 1e-12);
    e.on_range(3, f64::NAN);
    e.on_range(0, 0.1); // the left side: not ahead
    assert!((e.front_clearance_m() - 4.0).abs() < 1e-12);
}

#[test]
fn a_range_stamped_before_the_localisers_history_is_left_out_and_said_so() {
    let mut e = Executor::new(
        Params::default(),
        loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    );
    let p = Pose2 {
        x_m: 0.25,
        y_m: 0.25,
        yaw_rad: 0.0,
    };
    assert_eq!(e.on_range_at(3, 1.0, 9.9), RangeUse::NoPose);
    e.on_odom_at(p, 9.5, 9.5, 0.0);
    // Taken before the first odometry, which came later: not a fault.
    assert_eq!(e.on_range_at(3, 1.0, 9.45), RangeUse::NoPose);
    e.on_odom_at(p, 10.0, 10.0, 0.0);
    // Within the last second of odometry (less the filter's 0.04 s): placed.
    assert_eq!(e.on_range_at(3, 1.0, 9.9), RangeUse::Taken);
    assert_eq!(
        e.on_range_at(3, 1.0, 10.2),
        RangeUse::Taken,
        "newer: the newest pose"
    );
    // An unstamped driver's 0: ten seconds behind, left out.
    assert_eq!(e.on_range_at(3, 1.0, 0.0), RangeUse::TooOld { age_s: 10.0 });
    assert_eq!(e.on_range_at(16, 1.0, 10.0), RangeUse::NotOfTheRing);
}

// ---------------------------------------------------------------- the decision loop

fn executor_task1() -> Executor {
    Executor::new(
        Params::default(),
        loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    )
}

#[test]
fn task1_first_decision_is_the_diagonal_towards_the_goal() {
    let mut e = executor_task1();
    // At the centre of cell (4, 5) = (0.25, 0.25), goal (1.25, 1.25) = cell (2, 7):
    // m_rel = −2, n_rel = 2 → NE.
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    let out = e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    assert_eq!(out.status, Some(Status::Driving));
    let path = out.path.expect("path published");
    assert_eq!(path[0], (0.25, 0.25));
    assert_eq!(path[1], (0.75, 0.75), "first move NE");
    assert_eq!(*path.last().expect("planned to the goal"), (1.25, 1.25));
}

#[test]
fn goal_off_the_map_fails_without_moving() {
    let mut e = executor_task1();
    e.on_odom(pose(0.0, 0.0, 0.0), 0.0, 0.0);
    let out = e.on_goal(3.0, 0.25, "map", 0.0, 0.0);
    assert_eq!(out.cmd_vel, Some((0.0, 0.0)));
    let Some(Status::Failed(why)) = out.status else {
        panic!("{out:?}")
    };
    assert!(why.contains("off the map"), "{why}");
    // No drive: odometry gives no command.
    assert_eq!(e.on_odom(pose(0.0, 0.0, 0.0), 0.1, 0.1).cmd_vel, None);
}

#[test]
fn a_state_without_admissible_action_fails_naming_state_cell_and_goal() {
    // Every Q value −∞: no action is admissible anywhere.
    let enc = StateEncoding::RelativeCell { rows: 10, cols: 10 };
    let actions = grid_policy::encoding::task1_actions();
    let q = vec![f64::NEG_INFINITY; enc.n_states() * actions.len()];
    let policy = table_policy(Task::Task1, enc, 10, 10, actions, q);
    let mut e = Executor::new(
        Params::default(),
        loaded(policy, GridMap::empty(10, 10, 0.5)),
    );
    // Cell (4, 5) to goal (2, 7), as in the diagonal test: m_rel = −2, n_rel = 2.
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    let out = e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    assert_eq!(out.cmd_vel, Some((0.0, 0.0)));
    let Some(Status::Failed(why)) = out.status else {
        panic!("{out:?}")
    };
    let state = relative_index(10, 10, -2, 2).expect("on the grid");
    assert_eq!(
        why,
        format!(
            "policy has no admissible action in state {state} at cell (m 4, n 5) (goal (m 2, n 7))"
        )
    );
}

#[test]
fn goal_in_an_obstacle_fails_without_moving() {
    let map = GridMap::from_ascii(
        &[
            "..........",
            "..........",
            ".......#..",
            "..........",
            "..........",
            "..........",
            "..........",
            "..........",
            "..........",
            "..........",
        ],
        0.5,
    )
    .expect("valid");
    let mut e = Executor::new(Params::default(), loaded(task1_policy(10, 10), map));
    e.on_odom(pose(0.0, 0.0, 0.0), 0.0, 0.0);
    let out = e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    let Some(Status::Failed(why)) = out.status else {
        panic!("{out:?}")
    };
    assert!(
        why.contains("in an obstacle") && why.contains("(m 2, n 7)"),
        "{why}"
    );
}

#[test]
fn goal_in_another_frame_fails() {
    let mut e = executor_task1();
    let out = e.on_goal(1.25, 1.25, "base_link", 0.0, 0.0);
    assert!(matches!(out.status, Some(Status::Failed(w)) if w.contains("frame")));
}

#[test]
fn with_a_frame_prefix_goals_come_in_the_prefixed_map_frame() {
    let mut e = executor_task1().with_frame_prefix("robot1/");
    let out = e.on_goal(1.25, 1.25, "robot1/map", 0.0, 0.0);
    assert_eq!(out.status, Some(Status::Driving));
    // The bare `map` is another robot's (or nobody's) frame.
    let mut e = executor_task1().with_frame_prefix("robot1/");
    let out = e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    assert!(
        matches!(&out.status, Some(Status::Failed(w)) if w == "goal frame `map` is not `robot1/map`"),
        "{:?}",
        out.status
    );
}

#[test]
fn wrong_grid_policy_is_refused_with_the_reason() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("t1_12.policy");
    task1_policy(12, 12).save(&file).expect("write");
    let params = Params {
        policy_files: vec![file.display().to_string()],
        task: crate::params::ExpectedTask::Task1,
        ..Params::default()
    };
    let why = load(&params)
        .expect_err("12×12 policy on a 10×10 arena")
        .to_string();
    assert!(why.contains("grid 12×12, expected 10×10"), "{why}");
    let mut e = Executor::new(params.clone(), load(&params));
    assert!(matches!(e.status(), Status::Failed(w) if w.contains("policy refused")));
    let out = e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    assert!(matches!(out.status, Some(Status::Failed(w)) if w.contains("12×12")));
    assert_eq!(out.cmd_vel, Some((0.0, 0.0)));
}

#[test]
fn wrong_task_policy_is_refused_with_the_reason() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("t1.policy");
    task1_policy(10, 10).save(&file).expect("write");
    let params = Params {
        policy_files: vec![file.display().to_string()],
        task: crate::params::ExpectedTask::Task3,
        ..Params::default()
    };
    let why = load(&params)
        .expect_err("task-1 policy for task 3")
        .to_string();
    assert!(why.contains("task task1, expected task3"), "{why}");
    let ok = Params {
        task: crate::params::ExpectedTask::Task1,
        ..params
    };
    assert!(load(&ok).is_ok());
}

#[test]
fn lost_odometry_stops_and_waits_on_sim_time_and_on_wall_time_then_gives_up() {
    let mut e = executor_task1();
    e.on_odom(pose(0.25, 0.25, 0.0), 10.0, 100.0);
    e.on_goal(1.25, 1.25, "map", 10.0, 100.0);
    assert_eq!(e.on_timer(10.5, 100.5).status, None);
    let out = e.on_timer(11.2, 101.2);
    assert!(
        matches!(&out.status, Some(Status::Waiting(w)) if w.starts_with("lost odometry")),
        "{out:?}"
    );
    assert_eq!(out.cmd_vel, Some((0.0, 0.0)), "held with the robot stopped");
    // Said once, not on every tick.
    assert_eq!(e.on_timer(11.3, 101.3), Outputs::default());
    // Odometry is back: the drive goes on, and says so.
    let out = e.on_odom(pose(0.25, 0.25, 0.0), 11.4, 101.4);
    assert_eq!(out.status, Some(Status::Driving));
    assert!(out.cmd_vel.is_some(), "{out:?}");
    // Sim killed: sim time stands still, only the wall clock runs on.
    let mut e = executor_task1();
    e.on_odom(pose(0.25, 0.25, 0.0), 10.0, 100.0);
    e.on_goal(1.25, 1.25, "map", 10.0, 100.0);
    let out = e.on_timer(10.0, 103.5);
    let Some(Status::Waiting(why)) = out.status else {
        panic!("{out:?}")
    };
    assert!(why.contains("/clock stopped too"), "{why}");
    let give_up = 100.0 + Params::default().odom_give_up_wall_s + 0.1;
    let out = e.on_timer(10.0, give_up);
    let Some(Status::Failed(why)) = out.status else {
        panic!("{out:?}")
    };
    assert!(
        why.starts_with("lost odometry") && why.contains("/clock stopped too"),
        "{why}"
    );
}

#[test]
fn bumper_hit_starts_a_recovery_and_the_limit_fails_the_goal() {
    let mut e = executor_task1();
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    assert_eq!(e.on_bumper(false).status, None);
    // Driving NE at (0.25, 0.25): the contact is ahead, the cell 0.3 m ahead along the
    // heading (yaw 0 → (0.55, 0.25), cell (4, 6)) is marked; the robot reverses.
    let out = e.on_bumper(true);
    let Some(Status::Recovering(what)) = &out.status else {
        panic!("{out:?}")
    };
    assert!(
        what.starts_with("contact at (0.250, 0.250) m, cell (m 4, n 6) marked occupied"),
        "{what}"
    );
    assert!(e.occupancy().occupied(Cell::new(4, 6)));
    assert_eq!(
        out.cmd_vel,
        Some((-Params::default().backoff_speed_mps, 0.0))
    );
    assert_eq!(e.status().text(), format!("recovering: {what}"));
    // With no recoveries allowed a contact fails the goal at once.
    let mut e = Executor::new(
        Params {
            recovery_limit: 0,
            ..Params::default()
        },
        loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    );
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    let out = e.on_bumper(true);
    assert!(
        matches!(&out.status, Some(Status::Failed(w)) if w.starts_with("bumper hit at (0.250, 0.250) m, after 0 recoveries")),
        "{out:?}"
    );
    assert_eq!(out.cmd_vel, Some((0.0, 0.0)));
}

#[test]
fn a_contact_after_backing_off_is_behind_and_is_backed_off_from_forwards() {
    // Found by executor_eval at 3 % slip (map 50): after a back-off the command is a stop,
    // and a contact then (the robot still rolling back, or a new goal started where it
    // stopped) was taken for one ahead, so the robot reversed into what it had touched,
    // four times a goal, and every later goal of the map failed where it stood.
    let mut e = executor_task1();
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    e.on_goal(1.25, 1.25, "map", 0.0, 0.0);
    let back = Params::default().backoff_speed_mps;
    assert_eq!(e.on_bumper(true).cmd_vel, Some((-back, 0.0)));
    // Reversing 0.12 m west ends the back-off in a stop (settle).
    let mut t = 0.0;
    let mut x = 0.25;
    let mut last = None;
    while x > 0.25 - Params::default().backoff_distance_m - 0.01 {
        t += 0.01;
        x -= back * 0.01;
        last = e.on_odom(pose(x, 0.25, 0.0), t, t).cmd_vel;
    }
    assert_eq!(last, Some((0.0, 0.0)), "settling");
    let settled = e.clone();
    // Touched now, the robot touched it behind: the cell west of it (x − 0.3 m = −0.17,
    // cell (4, 4)) is marked and it moves off forwards.
    let out = e.on_bumper(true);
    let Some(Status::Recovering(what)) = &out.status else {
        panic!("{out:?}")
    };
    assert!(what.contains("cell (m 4, n 4) marked occupied"), "{what}");
    assert!(e.occupancy().occupied(Cell::new(4, 4)));
    assert_eq!(out.cmd_vel, Some((back, 0.0)));
    // A new goal started where the back-off stopped: a contact is still behind.
    let mut e = settled;
    e.on_goal(-1.25, -1.25, "map", t, t);
    let out = e.on_bumper(true);
    assert_eq!(out.cmd_vel, Some((back, 0.0)), "{out:?}");
}

#[test]
fn step_limit_fails_the_goal() {
    let params = Params {
        step_limit: 2,
        ..Params::default()
    };
    let mut e = Executor::new(
        params,
        loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    );
    let mut p = pose(0.25, 0.25, 0.0);
    e.on_odom(p, 0.0, 0.0);
    e.on_goal(2.25, 0.25, "map", 0.0, 0.0);
    let mut failed = None;
    for i in 0..5000 {
        let t = f64::from(i) * 0.01;
        let out = e.on_odom(p, t, t);
        if let Some(Status::Failed(w)) = out.status {
            failed = Some(w);
            break;
        }
        let (v, w) = out.cmd_vel.unwrap_or((0.0, 0.0));
        integrate(&mut p, v, w, 0.01);
    }
    let why = failed.expect("fails");
    assert!(why.starts_with("step limit of 2 cells"), "{why}");
}

#[test]
fn a_goal_not_reached_in_goal_timeout_s_of_sim_time_fails_at_that_time() {
    // A robot that does not move (its /odom stays put) never gets there: the goal fails on
    // the first /odom past the limit, by sim time alone (the wall clock stands still here).
    let mut e = Executor::new(
        Params {
            goal_timeout_s: 2.0,
            ..Params::default()
        },
        loaded(task1_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    );
    let p = pose(0.25, 0.25, 0.0);
    e.on_odom(p, 1.0, 0.0);
    e.on_goal(2.25, 0.25, "map", 1.0, 0.0);
    let mut failed = None;
    for i in 1..=400 {
        let t = 1.0 + f64::from(i) * 0.01;
        if let Some(Status::Failed(w)) = e.on_odom(p, t, 0.0).status {
            failed = Some((t, w));
            break;
        }
    }
    let (t, why) = failed.expect("fails");
    assert!(
        (t - 3.01).abs() < 1e-9,
        "failed at {t} s, not on the first /odom past 3 s"
    );
    assert_eq!(
        why,
        "timeout: goal cell (m 4, n 9) not reached in 2 s of sim time"
    );
    assert_eq!(e.status().text(), format!("failed: {why}"));
    // The default has no limit.
    let mut e = executor_task1();
    e.on_odom(p, 0.0, 0.0);
    e.on_goal(2.25, 0.25, "map", 0.0, 0.0);
    let out = e.on_odom(p, 1e6, 0.0);
    assert!(!matches!(out.status, Some(Status::Failed(_))), "{out:?}");
}

#[test]
fn task3_report_state_turns_away_from_a_sensed_obstacle() {
    let mut e = Executor::new(
        Params {
            zone_mode: crate::params::ZoneMode::Nearest,
            ..Params::default()
        },
        loaded(task3_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    );
    // Facing +x at (0.25, 0.25), goal straight east; transducer 3 (10°) sees 0.2 m:
    // centre range ≈ 0.36 m < 0.55 m at ≈ 7° → O_E, so the move is not E.
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    e.on_range(3, 0.2);
    let out = e.on_goal(2.25, 0.25, "map", 0.0, 0.0);
    let path = out.path.expect("decided");
    assert_ne!(path[1], (0.75, 0.25), "east is blocked: {path:?}");
    // Without the echo it goes east.
    let mut e = Executor::new(
        Params::default(),
        loaded(task3_policy(10, 10), GridMap::empty(10, 10, 0.5)),
    );
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    let path = e
        .on_goal(2.25, 0.25, "map", 0.0, 0.0)
        .path
        .expect("decided");
    assert_eq!(path[1], (0.75, 0.25));
}

#[test]
fn a_new_goal_replaces_the_old_and_the_same_goal_is_ignored() {
    let mut e = executor_task1();
    e.on_odom(pose(0.25, 0.25, 0.0), 0.0, 0.0);
    assert_eq!(
        e.on_goal(1.25, 1.25, "map", 0.0, 0.0).status,
        Some(Status::Driving)
    );
    assert_eq!(
        e.on_goal(1.3, 1.2, "map", 0.1, 0.1).status,
        None,
        "same cell"
    );
    assert_eq!(
        e.on_goal(-1.25, -1.25, "map", 0.2, 0.2).status,
        Some(Status::Driving)
    );
}

#[test]
fn every_status_reads_back_from_its_wire_text_and_other_text_is_none() {
    let all = [
        Status::Idle,
        Status::Driving,
        Status::Waiting("no /odom for 0.5 s".into()),
        Status::Recovering("backing off: bumper".into()),
        Status::Reached,
        Status::Failed("goal timeout after 120.0 s".into()),
    ];
    for s in all {
        assert_eq!(
            Status::from_text(&s.text()),
            Some(s.clone()),
            "{}",
            s.text()
        );
    }
    for bad in [
        "",
        "Reached",
        "failed",
        "going: somewhere",
        "reached: twice",
    ] {
        assert_eq!(Status::from_text(bad), None, "{bad:?}");
    }
}
