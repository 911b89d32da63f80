//! Unit tests of the sim node's core, on a test's own wall clock (no sleeping): the step
//! schedule, lockstep and its start hold, the services' timing, refusals, the arm.

use gridmap::GridMap;
use msgs::{Float64MultiArray, Quaternion, SetMapRequest, TriggerRequest};
use pioneer_node::TestWall;
use velocity_controller::MotorCommand;

use super::*;

/// The node clock's `now`: the sim runs on its own time and ignores it.
const T0: Time = Time { sec: 0, nanosec: 0 };

/// 1 kHz physics, 100 Hz `/wheel_states`, unpaced, noise-free, in a free 5 m × 5 m arena.
fn params() -> Params {
    Params {
        real_time_factor: 0.0,
        wheel_slip_std: 0.0,
        sonar_noise_std_m: 0.0,
        motor_watchdog_s: 0.0,
        ..Params::default()
    }
}

fn lockstep() -> Params {
    Params {
        lockstep: true,
        ..params()
    }
}

fn sim_with(p: Params, arm: Option<ArmConfig>, wall: &TestWall) -> SimNode {
    let world = World::new(p, GridMap::empty(10, 10, 0.5)).expect("free start");
    let mut sim =
        SimNode::with_wall_clock(world, arm, "map".to_owned(), wall.clock()).expect("default arm");
    sim.start(T0).expect("start");
    sim
}

fn sim(p: Params, wall: &TestWall) -> SimNode {
    sim_with(p, None, wall)
}

/// True if the core wants a wake at the test clock's now.
fn due(sim: &SimNode, wall: &TestWall) -> bool {
    match sim.wake() {
        Some(Wake::Wall(at)) => at <= wall.now(),
        other => panic!("the sim wakes on the wall clock, not {other:?}"),
    }
}

/// Wakes the core as long as it is due (the loop would); every output, in order.
fn run_while_due(sim: &mut SimNode, wall: &TestWall) -> Vec<Output> {
    let mut out = Vec::new();
    for _ in 0..100_000 {
        if !due(sim, wall) {
            return out;
        }
        out.extend(sim.on_wake(T0).expect("infallible"));
    }
    panic!("the sim never waited");
}

/// The velocity controller's command of `e_am_v` [V] (no differential).
fn command(e_am_v: f64) -> MotorCommand {
    MotorCommand {
        e_am_v,
        e_ad_v: 0.0,
        saturated: false,
    }
}

/// A lockstep answer to the period stamped `stamp`.
fn answer(stamp: Time, e_am_v: f64) -> Float64MultiArray {
    command(e_am_v).to_msg_answering(stamp)
}

/// An answer without a stamp (`control_trigger: odom`).
fn unstamped(e_am_v: f64) -> Float64MultiArray {
    command(e_am_v).to_msg()
}

fn stamp_of_wheel_states(out: &[Output]) -> Time {
    out.iter()
        .rev()
        .find_map(|o| match o {
            Output::WheelStates(m) => Some(m.header.stamp),
            _ => None,
        })
        .expect("a /wheel_states went out")
}

fn lines(out: &[Output]) -> Vec<String> {
    out.iter()
        .filter_map(|o| match o {
            Output::Log(l) => Some(l.text().to_owned()),
            _ => None,
        })
        .collect()
}

fn kinds(out: &[Output]) -> Vec<&'static str> {
    out.iter()
        .map(|o| match o {
            Output::Clock(_) => "clock",
            Output::WheelStates(_) => "wheel_states",
            Output::Echo(_) => "echo",
            Output::GroundTruth(_) => "ground_truth",
            Output::Bumper(_) => "bumper",
            Output::Map(_) => "map",
            Output::TfStatic(_) => "tf_static",
            Output::Reset(..) => "reset",
            Output::SetPose(..) => "set_pose",
            Output::ArmTarget(_) => "arm_target",
            Output::ArmContact(_) => "arm_contact",
            Output::ArmJointStates(_) => "arm_joint_states",
            Output::Log(_) => "log",
        })
        .collect()
}

fn set_pose_request(x_m: f64, y_m: f64) -> Box<SetMapRequest> {
    let mut r = SetMapRequest::default();
    r.initial_pose.header.frame_id = "map".to_owned();
    r.initial_pose.pose.pose.position.x = x_m;
    r.initial_pose.pose.pose.position.y = y_m;
    r.initial_pose.pose.pose.orientation = Quaternion::from_yaw(0.0);
    Box::new(r)
}

#[test]
fn start_sends_the_static_frame_the_arena_and_one_started_line() {
    let wall = TestWall::new();
    let world = World::new(params(), GridMap::empty(10, 10, 0.5)).expect("free start");
    let mut sim = SimNode::with_wall_clock(world, None, "map".to_owned(), wall.clock()).unwrap();
    let out = sim.start(T0).unwrap();
    assert_eq!(kinds(&out), ["tf_static", "map", "log"]);
    assert!(lines(&out)[0].starts_with("started: 1000 Hz physics, real_time_factor 0"));
}

#[test]
fn unpaced_without_lockstep_one_physics_step_per_wake_and_always_due() {
    let wall = TestWall::new();
    let mut sim = sim(params(), &wall);
    for k in 1..=25 {
        assert!(due(&sim, &wall), "step {k} due at once");
        sim.on_wake(T0).unwrap();
        assert_eq!(
            sim.world().time_ns(),
            k * 1_000_000,
            "one 1 ms step per wake"
        );
    }
}

#[test]
fn paced_steps_wait_for_the_wall_clock() {
    // real_time_factor 0.5: 1 ms of sim time per 2 ms of wall time.
    let wall = TestWall::new();
    let mut sim = sim(
        Params {
            real_time_factor: 0.5,
            ..params()
        },
        &wall,
    );
    sim.on_wake(T0).unwrap();
    assert_eq!(
        sim.wake(),
        Some(Wake::Wall(wall.now() + Duration::from_millis(2)))
    );
    assert!(!due(&sim, &wall));
    wall.pass(Duration::from_millis(2));
    assert!(due(&sim, &wall));
    sim.on_wake(T0).unwrap();
    assert_eq!(sim.world().time_ns(), 2_000_000);
}

#[test]
fn lockstep_sends_bumper_first_then_waits_for_the_periods_answer() {
    let wall = TestWall::new();
    let mut sim = sim(lockstep(), &wall);
    let out = run_while_due(&mut sim, &wall);
    assert_eq!(
        sim.world().time_ns(),
        10_000_000,
        "stopped at the first period"
    );
    let k = kinds(&out);
    let (b, w) = (
        k.iter().position(|x| *x == "bumper").unwrap(),
        k.iter().position(|x| *x == "wheel_states").unwrap(),
    );
    assert!(b < w, "/bumper before /wheel_states under lockstep: {k:?}");
    // Next: the resend (0.2 s) comes before the 0.5 s limit.
    assert_eq!(sim.wake(), Some(Wake::Wall(wall.now() + RESEND)));
    let stamp = stamp_of_wheel_states(&out);
    let out = sim.on(Input::MotorCmd(answer(stamp, 6.0)), T0).unwrap();
    assert!(lines(&out)[0].starts_with("lockstep: velocity controller answered at sim time 0.010"));
    assert_eq!(
        sim.world().motor_voltages().0,
        6.0,
        "the answer is in force"
    );
    assert_eq!(sim.world().time_ns(), 10_000_000, "an input does not step");
    run_while_due(&mut sim, &wall);
    assert_eq!(sim.world().time_ns(), 20_000_000, "on to the next period");
}

#[test]
fn a_stamped_answer_sent_again_is_not_taken_for_the_next_period() {
    let wall = TestWall::new();
    let mut sim = sim(lockstep(), &wall);
    let first = stamp_of_wheel_states(&run_while_due(&mut sim, &wall));
    sim.on(Input::MotorCmd(answer(first, 1.0)), T0).unwrap();
    run_while_due(&mut sim, &wall);
    // The copy comes while the second period waits: dropped, the wait goes on.
    sim.on(Input::MotorCmd(answer(first, 9.0)), T0).unwrap();
    assert!(!due(&sim, &wall));
    assert_eq!(sim.world().time_ns(), 20_000_000);
    assert_eq!(sim.world().motor_voltages().0, 1.0);
}

#[test]
fn a_missing_answer_is_sent_again_every_200_ms_then_given_up_on_with_one_line() {
    let wall = TestWall::new();
    let mut sim = sim(lockstep(), &wall);
    run_while_due(&mut sim, &wall);
    wall.pass(RESEND);
    let out = run_while_due(&mut sim, &wall);
    assert_eq!(
        kinds(&out),
        ["wheel_states", "clock", "ground_truth"],
        "the period again, without /bumper outside the start hold"
    );
    assert_eq!(sim.world().time_ns(), 10_000_000);
    wall.pass(Duration::from_millis(300));
    let out = run_while_due(&mut sim, &wall);
    assert_eq!(
        lines(&out),
        [
            "lockstep: waiting up to 0.500 s (wall) per control period for a /motor_cmd (no velocity_controller yet)"
        ]
    );
    assert_eq!(sim.world().time_ns(), 20_000_000, "stepped on without it");
    // The next miss is the same streak: no line.
    wall.pass(Duration::from_millis(500));
    let out = run_while_due(&mut sim, &wall);
    assert!(lines(&out).is_empty(), "{:?}", lines(&out));
    assert_eq!(sim.world().time_ns(), 30_000_000);
}

#[test]
fn the_start_hold_keeps_sim_time_and_sends_the_period_with_its_bumper() {
    let wall = TestWall::new();
    let mut sim = sim(
        Params {
            lockstep_start_timeout_s: 5.0,
            ..lockstep()
        },
        &wall,
    );
    let out = run_while_due(&mut sim, &wall);
    assert_eq!(
        lines(&out),
        ["lockstep: holding sim time at 0.010 s until the loop answers (up to 5.0 s wall)"]
    );
    let mut resends = 0;
    for _ in 0..24 {
        wall.pass(RESEND);
        let out = run_while_due(&mut sim, &wall);
        assert!(lines(&out).is_empty());
        assert_eq!(kinds(&out)[..2], ["bumper", "wheel_states"], "with /bumper");
        resends += 1;
    }
    assert_eq!(resends, 24);
    assert_eq!(sim.world().time_ns(), 10_000_000, "held for 4.8 s");
    wall.pass(RESEND);
    run_while_due(&mut sim, &wall);
    assert_eq!(sim.world().time_ns(), 20_000_000, "the hold ended at 5 s");
}

#[test]
fn reset_is_answered_at_the_next_wheel_states_with_its_request_id() {
    let wall = TestWall::new();
    let mut sim = sim(params(), &wall);
    sim.on(Input::MotorCmd(unstamped(6.0)), T0).unwrap();
    for _ in 0..3 {
        sim.on_wake(T0).unwrap();
    }
    let out = sim
        .on(Input::Reset(RequestId(7), TriggerRequest::default()), T0)
        .unwrap();
    assert!(out.is_empty(), "not answered between periods");
    let mut out = Vec::new();
    while sim.world().time_ns() < 10_000_000 {
        out.extend(sim.on_wake(T0).unwrap());
    }
    let k = kinds(&out);
    let (w, r) = (
        k.iter().position(|x| *x == "wheel_states").unwrap(),
        k.iter().position(|x| *x == "reset").unwrap(),
    );
    assert!(w < r, "{k:?}");
    let Some(Output::Reset(id, resp)) = out.iter().find(|o| matches!(o, Output::Reset(..))) else {
        unreachable!()
    };
    assert_eq!(*id, RequestId(7));
    assert!(
        resp.success
            && resp
                .message
                .starts_with("robot back at (0, 0) yaw 0 at sim time 0.010 s")
    );
    assert_eq!(sim.world().pose().x_m, 0.0);
}

#[test]
fn set_pose_is_served_at_once_during_a_lockstep_wait_and_a_retry_is_not_applied_twice() {
    let wall = TestWall::new();
    let mut sim = sim(lockstep(), &wall);
    run_while_due(&mut sim, &wall);
    let out = sim
        .on(
            Input::SetPose(RequestId(1), set_pose_request(1.0, -1.0)),
            T0,
        )
        .unwrap();
    assert_eq!(kinds(&out), ["log", "set_pose"]);
    assert_eq!(
        out[1],
        Output::SetPose(RequestId(1), SetMapResponse { success: true })
    );
    assert_eq!(
        (sim.world().pose().x_m, sim.world().pose().y_m),
        (1.0, -1.0)
    );
    let out = sim
        .on(
            Input::SetPose(RequestId(2), set_pose_request(1.0, -1.0)),
            T0,
        )
        .unwrap();
    assert!(lines(&out)[0].contains("the same request again at sim time 0.010 s"));
    assert_eq!(
        out[1],
        Output::SetPose(RequestId(2), SetMapResponse { success: true })
    );
    // Off the arena: refused with the reason, answered false.
    let out = sim
        .on(
            Input::SetPose(RequestId(3), set_pose_request(40.0, 0.0)),
            T0,
        )
        .unwrap();
    assert!(
        lines(&out)[0].starts_with("/sim/set_pose refused: "),
        "{:?}",
        lines(&out)
    );
    assert_eq!(
        out[1],
        Output::SetPose(RequestId(3), SetMapResponse { success: false })
    );
    assert_eq!(sim.world().pose().x_m, 1.0);
}

#[test]
fn a_nan_or_short_motor_command_is_refused_and_not_driven() {
    let wall = TestWall::new();
    let mut sim = sim(params(), &wall);
    let nan = Float64MultiArray::vector("e_am_e_ad_volts", vec![f64::NAN, 0.0]);
    let out = sim.on(Input::MotorCmd(nan), T0).unwrap();
    assert_eq!(kinds(&out), ["log"]);
    let short = Float64MultiArray::vector("e_am_e_ad_volts", vec![3.0]);
    let out = sim.on(Input::MotorCmd(short), T0).unwrap();
    assert_eq!(kinds(&out), ["log"]);
    for _ in 0..100 {
        sim.on_wake(T0).unwrap();
    }
    assert_eq!(sim.world().motor_voltages(), (0.0, 0.0));
    assert_eq!(sim.world().pose().x_m, 0.0);
}

#[test]
fn new_parameters_apply_at_the_next_wheel_states() {
    let wall = TestWall::new();
    let mut sim = sim(params(), &wall);
    let paced = Params {
        real_time_factor: 1.0,
        ..params()
    };
    sim.on(Input::Params(Box::new(paced)), T0).unwrap();
    let mut out = Vec::new();
    while sim.world().time_ns() < 10_000_000 {
        assert!(due(&sim, &wall), "unpaced until the period's end");
        out.extend(sim.on_wake(T0).unwrap());
    }
    assert_eq!(lines(&out), ["real_time_factor 1 from sim time 0.010 s"]);
    // The new schedule starts at that step: the next is due 1 ms (wall) after it, less
    // than MIN_SLEEP ahead, so at once; the one after waits.
    assert!(due(&sim, &wall));
    sim.on_wake(T0).unwrap();
    assert!(!due(&sim, &wall), "paced from there on");
    wall.pass(Duration::from_millis(2));
    assert!(due(&sim, &wall));
}

#[test]
fn the_core_steps_the_world_as_a_plain_loop_does() {
    // Same seed, noise and slip on: the core's world and a world stepped by hand agree
    // to the bit after 2 s with a command at 0.5 s.
    let p = Params {
        real_time_factor: 0.0,
        ..Params::default()
    };
    let wall = TestWall::new();
    let mut core = sim(p.clone(), &wall);
    let mut plain = World::new(p, GridMap::empty(10, 10, 0.5)).unwrap();
    let mut echoes = (0, 0);
    for k in 1..=2000 {
        if k == 500 {
            core.on(
                Input::MotorCmd(Float64MultiArray::vector("v", vec![4.0, 1.0])),
                T0,
            )
            .unwrap();
            plain.set_motor_command(4.0, 1.0).unwrap();
        }
        let out = core.on_wake(T0).unwrap();
        echoes.0 += kinds(&out).iter().filter(|k| **k == "echo").count();
        echoes.1 += usize::from(plain.step(p_dt()).sonar_fired);
    }
    assert_eq!(core.world().pose(), plain.pose());
    assert_eq!(core.world().echoes_s(), plain.echoes_s());
    assert_eq!(echoes.0, echoes.1);
    assert!(echoes.0 > 0);
}

fn p_dt() -> f64 {
    Params::default().step_dt_s()
}

fn arm_config(lockstep: bool) -> ArmConfig {
    ArmConfig {
        params: ArmParams::default(),
        params_file: String::new(),
        lockstep,
        lockstep_timeout: Duration::from_millis(500),
        command_timeout_s: 0.5,
    }
}

#[test]
fn the_arm_ticks_at_100_hz_and_with_lockstep_waits_for_each_ticks_answer() {
    let wall = TestWall::new();
    let mut sim = sim_with(params(), Some(arm_config(true)), &wall);
    let mut out = Vec::new();
    while sim.world().time_ns() < 10_000_000 {
        out.extend(sim.on_wake(T0).unwrap());
    }
    // The first tick owes no answer yet.
    let k = kinds(&out);
    assert_eq!(k.iter().filter(|x| **x == "arm_joint_states").count(), 1);
    while due(&sim, &wall) {
        sim.on_wake(T0).unwrap();
    }
    assert_eq!(sim.world().time_ns(), 20_000_000, "the second tick waits");
    let out = sim
        .on(
            Input::ArmCmd(Float64MultiArray::vector("v", vec![0.1, 0.0, 0.0])),
            T0,
        )
        .unwrap();
    assert_eq!(
        lines(&out),
        ["arm lockstep: executor answering at sim time 0.020 s"]
    );
    assert_eq!(kinds(&out)[1..], ["arm_contact", "arm_joint_states"]);
    assert!(due(&sim, &wall));
    // The third tick gets nothing: given up on after 0.5 s with one line.
    while due(&sim, &wall) {
        sim.on_wake(T0).unwrap();
    }
    assert_eq!(sim.world().time_ns(), 30_000_000);
    wall.pass(Duration::from_millis(500));
    let out = run_while_due(&mut sim, &wall);
    assert!(lines(&out)[0].starts_with(
        "arm lockstep: no /arm/joint_velocity_cmd within 0.500 s (wall) at sim time 0.030 s"
    ));
}

#[test]
fn the_arm_resets_at_its_next_tick_after_sim_reset_and_a_stale_command_stops_it() {
    let wall = TestWall::new();
    let mut sim = sim_with(params(), Some(arm_config(false)), &wall);
    sim.on(
        Input::ArmCmd(Float64MultiArray::vector("v", vec![0.5, 0.0, 0.0])),
        T0,
    )
    .unwrap();
    let mut out = Vec::new();
    while sim.world().time_ns() < 600_000_000 {
        out.extend(sim.on_wake(T0).unwrap());
    }
    let stops: Vec<String> = lines(&out)
        .into_iter()
        .filter(|l| l.contains("arm stopped"))
        .collect();
    assert_eq!(stops.len(), 1, "{stops:?}");
    assert!(
        stops[0].starts_with("no /arm/joint_velocity_cmd for 0.510 s"),
        "{stops:?}"
    );
    sim.on(Input::Reset(RequestId(0), TriggerRequest::default()), T0)
        .unwrap();
    let mut out = Vec::new();
    while sim.world().time_ns() < 620_000_000 {
        out.extend(sim.on_wake(T0).unwrap());
    }
    let k = kinds(&out);
    let reset = k.iter().position(|x| *x == "reset").unwrap();
    let target = k.iter().position(|x| *x == "arm_target").unwrap();
    assert!(
        reset < target,
        "the target after the reset's response: {k:?}"
    );
    assert!(
        lines(&out)
            .iter()
            .any(|l| l.starts_with("arm reset at sim time 0.610 s")),
        "{:?}",
        lines(&out)
    );
}

#[test]
fn without_a_start_hold_unstamped_answers_are_all_applied_at_a_delay_of_one_period() {
    // A controller with `control_trigger: odom` sends no stamp. With no hold nothing is
    // drained after the first answer: the answer in flight for the next period counts.
    let wall = TestWall::new();
    let mut sim = sim(
        Params {
            lockstep_delay_periods: 1,
            ..lockstep()
        },
        &wall,
    );
    run_while_due(&mut sim, &wall);
    assert_eq!(
        sim.world().time_ns(),
        20_000_000,
        "delay 1: the second period waits"
    );
    sim.on(Input::MotorCmd(unstamped(1.0)), T0).unwrap();
    sim.on(Input::MotorCmd(unstamped(2.0)), T0).unwrap();
    run_while_due(&mut sim, &wall);
    assert_eq!(
        sim.world().time_ns(),
        40_000_000,
        "both answers applied, one per period; the fourth waits"
    );
    assert_eq!(sim.world().motor_voltages().0, 2.0);
}

#[test]
fn with_a_start_hold_copies_of_an_unstamped_first_answer_are_dropped_for_100_ms() {
    let wall = TestWall::new();
    let mut sim = sim(
        Params {
            lockstep_start_timeout_s: 5.0,
            ..lockstep()
        },
        &wall,
    );
    run_while_due(&mut sim, &wall);
    sim.on(Input::MotorCmd(unstamped(1.0)), T0).unwrap();
    assert_eq!(sim.wake(), Some(Wake::Wall(wall.now() + RESEND / 2)));
    // A copy of the first answer, sent again for the held period: dropped.
    sim.on(Input::MotorCmd(unstamped(1.0)), T0).unwrap();
    assert!(!due(&sim, &wall));
    wall.pass(RESEND / 2);
    run_while_due(&mut sim, &wall);
    assert_eq!(
        sim.world().time_ns(),
        20_000_000,
        "the copy did not answer period 2"
    );
    sim.on(Input::MotorCmd(unstamped(3.0)), T0).unwrap();
    run_while_due(&mut sim, &wall);
    assert_eq!(sim.world().time_ns(), 30_000_000);
    assert_eq!(sim.world().motor_voltages().0, 3.0);
}

#[test]
fn a_missed_answer_after_answers_is_a_warning_and_the_next_answer_says_they_are_back() {
    let wall = TestWall::new();
    let mut sim = sim(lockstep(), &wall);
    let first = stamp_of_wheel_states(&run_while_due(&mut sim, &wall));
    sim.on(Input::MotorCmd(answer(first, 1.0)), T0).unwrap();
    run_while_due(&mut sim, &wall);
    // Period 2: sent again at 0.2 s and 0.4 s, given up on at 0.5 s.
    let mut resent = 0;
    for _ in 0..2 {
        wall.pass(RESEND);
        let out = run_while_due(&mut sim, &wall);
        resent += kinds(&out).iter().filter(|k| **k == "wheel_states").count();
    }
    assert_eq!(resent, 2);
    wall.pass(Duration::from_millis(100));
    let out = run_while_due(&mut sim, &wall);
    assert_eq!(
        lines(&out),
        [
            "lockstep: no /motor_cmd within 0.500 s (wall) of /wheel_states at sim time 0.020 s: stepping on without it"
        ]
    );
    let third = stamp_of_wheel_states(&out);
    let out = sim.on(Input::MotorCmd(answer(third, 2.0)), T0).unwrap();
    assert_eq!(
        lines(&out),
        ["lockstep: answers back after 1 missed control periods"]
    );
}

#[test]
fn a_reset_during_a_lockstep_wait_waits_for_the_next_wheel_states() {
    let wall = TestWall::new();
    let mut sim = sim(lockstep(), &wall);
    let first = stamp_of_wheel_states(&run_while_due(&mut sim, &wall));
    let out = sim
        .on(Input::Reset(RequestId(4), TriggerRequest::default()), T0)
        .unwrap();
    assert!(
        out.is_empty(),
        "not served in the wait, unlike /sim/set_pose"
    );
    sim.on(Input::MotorCmd(answer(first, 1.0)), T0).unwrap();
    let out = run_while_due(&mut sim, &wall);
    assert!(
        out.iter()
            .any(|o| matches!(o, Output::Reset(RequestId(4), r) if r.success)),
        "{:?}",
        kinds(&out)
    );
    assert_eq!(sim.world().time_ns(), 20_000_000);
}

#[test]
fn a_set_pose_sent_again_at_the_same_sim_time_does_not_place_the_robot_again() {
    // With sonar noise, a placement fires the ring with new noise draws: a second one
    // would change the echoes.
    let wall = TestWall::new();
    let mut sim = sim(
        Params {
            sonar_noise_std_m: 0.02,
            ..lockstep()
        },
        &wall,
    );
    run_while_due(&mut sim, &wall);
    sim.on(
        Input::SetPose(RequestId(1), set_pose_request(1.0, -1.0)),
        T0,
    )
    .unwrap();
    let echoes = *sim.world().echoes_s();
    sim.on(
        Input::SetPose(RequestId(2), set_pose_request(1.0, -1.0)),
        T0,
    )
    .unwrap();
    assert_eq!(*sim.world().echoes_s(), echoes, "not placed again");
    // A third, other pose is placed: the echoes change.
    sim.on(
        Input::SetPose(RequestId(3), set_pose_request(-1.0, 1.0)),
        T0,
    )
    .unwrap();
    assert_ne!(*sim.world().echoes_s(), echoes);
}

#[test]
fn in_process_the_sim_stays_unpaced_after_new_parameters() {
    let world = World::new(lockstep(), GridMap::empty(10, 10, 0.5)).expect("free start");
    let mut sim = SimNode::in_process(world, "map".to_owned());
    let paced = Params {
        real_time_factor: 1.0,
        ..lockstep()
    };
    sim.on(Input::Params(Box::new(paced)), T0).unwrap();
    for k in 1..=30 {
        if sim.waits_for_answer() {
            let stamp = Time::from_nanos(sim.world().time_ns());
            sim.on(Input::MotorCmd(answer(stamp, 0.0)), T0).unwrap();
        }
        sim.on_wake(T0).unwrap();
        assert_eq!(sim.world().time_ns(), k * 1_000_000, "a step per wake");
    }
}
