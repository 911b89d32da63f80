//! The physical loop of issue 3 in-process, from the node cores: sim ([`SimNode`]) →
//! `/wheel_states` → odometry ([`OdomNode`]) → `/odom` → velocity_controller ([`VelNode`],
//! `control_trigger: timer`) → `/motor_cmd` → sim, each node called through its contract
//! (`pioneer_node::NodeCore`) as the runtime's loop calls it (the sim stepped by its wakes,
//! one physics step each, unpaced on a wall clock that stands still; odometry fed with the
//! wheel states at each period's start, built by the function the sim's core publishes
//! with). Physics at 1 kHz, control at 100 Hz (the
//! controller's own timer, every 10th physics step). Every assertion is on simulated
//! values (no wall time).
//!
//! Run with `--nocapture` to see the measured figures.

use gridmap::GridMap;
use msgs::{Odometry, Time, Twist};
use odometry::Pose2;
use odometry::node::{Input as OdomInput, OdomNode, Output as OdomOutput};
use pioneer_node::{Log, NodeCore, Wake};
use sim::node_core::{Input as SimInput, Output as SimOutput, SimNode};
use sim::{World, ground_truth_msg, wheel_states_msg};
use sonar::node::{Input as SonarInput, Output as SonarOutput, SonarNode};
use velocity_controller::ControlTrigger;
use velocity_controller::node::{Input as CtrlInput, Output as CtrlOutput, VelNode};

/// Physics step [s].
const DT_S: f64 = 0.001;
/// Physics steps per control step: 100 Hz control (the controller's `control_rate_hz`).
const STEPS_PER_CONTROL: usize = 10;
const CONTROL_DT_S: f64 = DT_S * STEPS_PER_CONTROL as f64;
const CONTROL_RATE_HZ: f64 = 100.0;
/// The seed of every run below, fixed so each figure is reproducible.
const SEED: u64 = 7;

/// sim params for the loop: no slip unless asked, the default sonar noise.
fn sim_params(slip_std: f64) -> sim::Params {
    sim::Params {
        seed: SEED,
        wheel_slip_std: slip_std,
        ..sim::Params::default()
    }
}

struct Loop {
    sim: SimNode,
    odom: OdomNode,
    ctrl: VelNode,
    /// False simulates a dead odometry node: the controller gets no new `/odom`.
    odom_alive: bool,
}

impl Loop {
    fn new(sim: sim::Params, map: GridMap, ctrl: velocity_controller::Params) -> Loop {
        let ctrl = velocity_controller::Params {
            control_trigger: ControlTrigger::Timer,
            control_rate_hz: CONTROL_RATE_HZ,
            ..ctrl
        };
        let mut sim = SimNode::in_process(World::new(sim, map).expect("free start"), "map".into());
        assert_eq!(sim.world().params().step_dt_s(), DT_S, "1 kHz physics");
        let t0 = Time::from_nanos(sim.world().time_ns());
        sim.start(t0).expect("starts");
        let mut ctrl = VelNode::new(ctrl, "/cmd_vel").expect("valid");
        assert!(ctrl.start(t0).expect("starts").is_empty());
        Loop {
            sim,
            odom: OdomNode::new(odometry::Params::default(), "").expect("valid"),
            ctrl,
            odom_alive: true,
        }
    }

    /// A 60 × 60-cell (30 m) empty arena around the origin.
    fn open_field(sim: sim::Params, ctrl: velocity_controller::Params) -> Loop {
        Loop::new(sim, GridMap::empty(60, 60, 0.5), ctrl)
    }

    fn world(&self) -> &World {
        self.sim.world()
    }

    fn now_s(&self) -> f64 {
        self.world().time_s()
    }

    /// One 10 ms control period: odometry's `/odom` of the wheel states, the controller's
    /// timer tick on it, its `/motor_cmd` applied, then 10 physics steps. `cmd` is sent to
    /// the controller first as a `/cmd_vel`, if given.
    fn control_period(&mut self, cmd: Option<(f64, f64)>) {
        let now = Time::from_nanos(self.world().time_ns());
        if let Some((v, w)) = cmd {
            // A refused (NaN) command is the controller's to handle: it keeps the last one
            // (and says so once per streak).
            let out = self
                .ctrl
                .on(CtrlInput::CmdVel(Twist::planar(v, w)), now)
                .expect("no error");
            assert!(
                out.iter().all(|o| matches!(o, CtrlOutput::Log(_))),
                "{out:?}"
            );
        }
        let odom_msg = odom_of(&mut self.odom, self.sim.world());
        if self.odom_alive {
            let out = self
                .ctrl
                .on(CtrlInput::Odom(Box::new(odom_msg)), now)
                .expect("no error");
            assert!(out.is_empty(), "odometry is finite: {out:?}");
        }
        // The controller's own timer: due now, every 10 ms.
        assert_eq!(self.ctrl.wake(), Some(Wake::At(now)));
        let out = self.ctrl.on_wake(now).expect("no error");
        let data = match &out[..] {
            [CtrlOutput::MotorCmd(m)]
            | [CtrlOutput::Log(Log::Warn(_)), CtrlOutput::MotorCmd(m)] => m.clone(),
            _ => panic!("one /motor_cmd per tick: {out:?}"),
        };
        let out = self
            .sim
            .on(SimInput::MotorCmd(data), now)
            .expect("no error");
        assert!(
            out.is_empty(),
            "the controller's command is well formed: {out:?}"
        );
        for _ in 0..STEPS_PER_CONTROL {
            self.sim.on_wake(now).expect("no error");
        }
    }

    /// Runs `seconds` with the command `cmd(t)` re-sent every control period.
    fn drive(&mut self, seconds: f64, mut cmd: impl FnMut(f64) -> Option<(f64, f64)>) {
        for _ in 0..(seconds / CONTROL_DT_S).round() as usize {
            let c = cmd(self.now_s());
            self.control_period(c);
        }
    }

    /// Mean true (V, ω) over the next `seconds` with a constant command.
    fn mean_true_twist(&mut self, seconds: f64, cmd: (f64, f64)) -> (f64, f64) {
        let n = (seconds / CONTROL_DT_S).round() as usize;
        let (mut v, mut w) = (0.0, 0.0);
        for _ in 0..n {
            self.control_period(Some(cmd));
            let t = ground_truth_msg(self.world()).twist.twist;
            v += t.linear.x;
            w += t.angular.z;
        }
        (v / n as f64, w / n as f64)
    }

    fn truth(&self) -> Pose2 {
        self.world().pose()
    }

    /// Odometry vs ground truth at the same instant: odometry last ran at the start of
    /// the period, so bring a copy up to the current wheel states first (otherwise the
    /// error includes 10 ms of travel, 3 mm at 0.3 m/s).
    fn odom_error_m(&self) -> f64 {
        let msg = odom_of(&mut self.odom.clone(), self.world());
        let p = msg.pose.pose.position;
        let b = self.world().pose();
        let a = Pose2 {
            x_m: p.x,
            y_m: p.y,
            yaw_rad: 0.0,
        };
        (a.x_m - b.x_m).hypot(a.y_m - b.y_m)
    }
}

/// The `/odom` odometry gives for the sim's wheel states now.
fn odom_of(odom: &mut OdomNode, world: &World) -> Odometry {
    let out = odom
        .on(
            OdomInput::WheelStates(wheel_states_msg(world)),
            Time::from_nanos(world.time_ns()),
        )
        .expect("no error");
    match out.into_iter().next() {
        Some(OdomOutput::Odom(o)) => *o,
        other => panic!("sim wheel states are well formed: {other:?}"),
    }
}

fn no_integral() -> velocity_controller::Params {
    velocity_controller::Params {
        ki_linear: 0.0,
        ki_angular: 0.0,
        ..velocity_controller::Params::default()
    }
}

#[test]
fn step_to_half_a_metre_per_second_settles_within_one_percent() {
    // From rest, 0.5 m/s: ramp (1.5 m/s²) 0.33 s, PI poles −5 and −10 s⁻¹ → settled well
    // before 4 s. Steady-state error measured as the mean true speed over 4…6 s.
    let mut l = Loop::open_field(
        sim::Params {
            start_x_m: -10.0,
            ..sim_params(0.0)
        },
        velocity_controller::Params::default(),
    );
    // Settling: the last time the true speed entered the ±1 % band and stayed.
    let mut within_1pc_s = None;
    for _ in 0..400 {
        l.control_period(Some((0.5, 0.0)));
        if (l.world().twist().0 - 0.5).abs() > 0.005 {
            within_1pc_s = None;
        } else if within_1pc_s.is_none() {
            within_1pc_s = Some(l.now_s());
        }
    }
    let (v, _) = l.mean_true_twist(2.0, (0.5, 0.0));
    let err = (v - 0.5).abs() / 0.5;
    println!(
        "step 0.5 m/s: within 1 % from {:.2} s on; mean true V over 4-6 s = {v:.5} m/s, steady-state error {:.4} %",
        within_1pc_s.unwrap_or(f64::NAN),
        err * 100.0
    );
    assert!(within_1pc_s.is_some_and(|t| t < 2.0), "{within_1pc_s:?}");
    assert!(err < 0.01, "{v}");
}

#[test]
fn step_to_half_a_radian_per_second_settles_within_one_percent() {
    let mut l = Loop::open_field(sim_params(0.0), velocity_controller::Params::default());
    l.drive(4.0, |_| Some((0.0, 0.5)));
    let (v, w) = l.mean_true_twist(2.0, (0.0, 0.5));
    let err = (w - 0.5).abs() / 0.5;
    println!(
        "step 0.5 rad/s: mean true w over 4-6 s = {w:.5} rad/s, steady-state error {:.4} %",
        err * 100.0
    );
    assert!(err < 0.01, "{w}");
    assert!(v.abs() < 1e-3, "turning in place drifted at {v} m/s");
}

#[test]
fn with_slip_the_loop_tracks_the_measured_speed_within_one_percent() {
    // Slip is a measurement error: the PI regulates the encoder speed, so the *odometric*
    // speed settles on the command while the true one is off by about the slip (1 %).
    let mut l = Loop::open_field(
        sim::Params {
            start_x_m: -10.0,
            ..sim_params(0.01)
        },
        velocity_controller::Params::default(),
    );
    l.drive(4.0, |_| Some((0.5, 0.0)));
    let n = 200;
    let mut v_odom = 0.0;
    for _ in 0..n {
        l.control_period(Some((0.5, 0.0)));
        v_odom += l.odom.estimate().twist().0;
    }
    v_odom /= n as f64;
    println!("step 0.5 m/s with 1 % slip: mean odometric V = {v_odom:.5} m/s");
    assert!((v_odom - 0.5).abs() / 0.5 < 0.01, "{v_odom}");
}

#[test]
fn without_integral_gain_a_steady_state_speed_error_remains() {
    // P only: M V' = −K_v V + K_m K_P1 (v_d − V) settles at
    // V/v_d = K_m K_P1 / (K_v + K_m K_P1) = 4.5·20 / (45 + 90) = 2/3 → 0.3333 m/s, a 33 %
    // error, which the integral term removes (the seed's reason for PI, section 3.3.2).
    let mut l = Loop::open_field(
        sim::Params {
            start_x_m: -10.0,
            ..sim_params(0.0)
        },
        no_integral(),
    );
    l.drive(4.0, |_| Some((0.5, 0.0)));
    let (v, _) = l.mean_true_twist(2.0, (0.5, 0.0));
    println!(
        "P-only 0.5 m/s: V = {v:.5} m/s (predicted 0.33333), error {:.2} %",
        (0.5 - v) / 0.5 * 100.0
    );
    assert!((v - 0.5 * 2.0 / 3.0).abs() < 0.005, "{v}");
}

#[test]
fn without_integral_gain_a_steady_state_turn_rate_error_remains() {
    // ω/ω_d = K_d K_P2 / (K_ω + K_d K_P2) = 3.7125 / (1.225125 + 3.7125) = 0.7519 →
    // 0.3759 rad/s for 0.5 rad/s, a 25 % error.
    let mut l = Loop::open_field(sim_params(0.0), no_integral());
    l.drive(4.0, |_| Some((0.0, 0.5)));
    let (_, w) = l.mean_true_twist(2.0, (0.0, 0.5));
    let predicted = 0.5 * 3.7125 / (1.225125 + 3.7125);
    println!("P-only 0.5 rad/s: w = {w:.5} rad/s (predicted {predicted:.5})");
    assert!((w - predicted).abs() < 0.005, "{w}");
}

/// Drives V = 0.3 m/s, ω = 0.3 rad/s (radius 1 m) for 3 s to settle, then exactly one
/// period 2π/0.3 = 20.94 s; returns the distance between the true poses at the start and
/// the end of the lap.
fn circle_closure_m(slip_std: f64) -> f64 {
    let mut l = Loop::open_field(sim_params(slip_std), velocity_controller::Params::default());
    l.drive(3.0, |_| Some((0.3, 0.3)));
    let p0 = l.truth();
    l.drive(2.0 * std::f64::consts::PI / 0.3, |_| Some((0.3, 0.3)));
    let p1 = l.truth();
    (p1.x_m - p0.x_m).hypot(p1.y_m - p0.y_m)
}

#[test]
fn a_one_metre_circle_closes_on_itself() {
    // Without slip the PI integrates the encoder speed error to zero, and encoder angles
    // are exact up to one tick (2π/19150 rad = 0.032 mm of travel), so the lap closes to
    // well under a centimetre (the last 10 ms period is not exactly 20.94 s: ≤ 0.3 m/s ·
    // 5 ms = 1.5 mm of that is timing). Tolerance 1 cm.
    let without = circle_closure_m(0.0);
    // With slip σ = 1 %, held 0.5 s: the ground travel of each wheel is off by
    // v_i ∫s dt, with std σ √(τ T) = 0.01 √(0.5 · 20.94) = 0.032 s times v_i (0.35 and
    // 0.25 m/s); the heading error is their difference over L: std ≈ 0.43 · 0.032 / 0.33
    // = 0.042 rad, which displaces the end of a 1 m lap by about R · 0.042 = 4 cm (1σ).
    // Tolerance 3σ = 15 cm.
    let with = circle_closure_m(0.01);
    println!(
        "circle r = 1 m: closure {:.2} mm without slip, {:.1} mm with 1 % slip",
        without * 1e3,
        with * 1e3
    );
    assert!(without < 0.01, "{without}");
    assert!(with < 0.15, "{with}");
}

/// 60 s of a figure-of-eight (V = 0.3 m/s, ω = 0.6 sin(2π t / 20) rad/s); returns the
/// odometry-vs-ground-truth position error [m] at 10 s, 30 s and 60 s.
fn odometry_drift_m(slip_std: f64) -> [f64; 3] {
    let mut l = Loop::open_field(sim_params(slip_std), velocity_controller::Params::default());
    let cmd = |t: f64| Some((0.3, 0.6 * (std::f64::consts::TAU * t / 20.0).sin()));
    let mut out = [0.0; 3];
    l.drive(10.0, cmd);
    out[0] = l.odom_error_m();
    l.drive(20.0, cmd);
    out[1] = l.odom_error_m();
    l.drive(30.0, cmd);
    out[2] = l.odom_error_m();
    out
}

#[test]
fn odometry_follows_ground_truth_exactly_without_slip_and_drifts_with_it() {
    // No slip: odometry integrates the same wheel angles the sim turned, so the only
    // errors are the tick (heading resolution 3.28e-4 · 0.0975 / 0.33 = 9.7e-5 rad, i.e.
    // ≤ 1.7 mm over 18 m of path) and the constant-curvature assumption over 10 ms.
    // Tolerance 2 mm.
    let clean = odometry_drift_m(0.0);
    // 1 % slip: heading error random walk std ≈ √2 · 0.3 · 0.01 √(0.5 t) / 0.33; at 60 s
    // that is 0.07 rad, displacing the end of a path of 18 m by tens of centimetres. It
    // must be far above the no-slip error, grow with time (it drifts) and stay below
    // 1.5 m (bounded).
    let slip = odometry_drift_m(0.01);
    println!(
        "odometry error at 10/30/60 s: no slip {:.2}/{:.2}/{:.2} mm, 1 % slip {:.1}/{:.1}/{:.1} mm",
        clean[0] * 1e3,
        clean[1] * 1e3,
        clean[2] * 1e3,
        slip[0] * 1e3,
        slip[1] * 1e3,
        slip[2] * 1e3
    );
    assert!(clean.iter().all(|e| *e < 0.002), "{clean:?}");
    assert!(slip[2] > 10.0 * clean[2].max(1e-3), "{slip:?}");
    assert!(slip[2] > slip[0], "{slip:?}");
    assert!(slip[2] < 1.5, "{slip:?}");
}

#[test]
fn sonar_facing_a_wall_reports_its_distance_within_the_noise() {
    // Robot at rest at (0, 0) facing +x in the 10 × 10 arena (walls at ±2.5 m). Sonar 00
    // sits at y = +0.136 m facing +90°: the wall is 2.5 − 0.136 = 2.364 m away along its
    // axis (the nearest point of the cone). The sim adds N(0, 1 cm²); over 200 firings
    // (8 s at 25 Hz) the mean is within 3σ/√200 = 2.1 mm and the spread near 1 cm.
    let world = World::new(sim_params(0.0), GridMap::empty(10, 10, 0.5)).expect("free");
    let mut sim = SimNode::in_process(world, "map".into());
    let mut sonar = SonarNode::new(sonar::Params {
        filter: sonar::Filter::None,
        ..sonar::Params::default()
    })
    .expect("valid");
    let mut readings = Vec::new();
    // The 16 ranges of the last firing.
    let mut last = Vec::new();
    while readings.len() < 200 {
        let t = Time::from_nanos(sim.world().time_ns());
        let echo = sim
            .on_wake(t)
            .expect("no error")
            .into_iter()
            .find_map(|o| match o {
                SimOutput::Echo(m) => Some(m),
                _ => None,
            });
        if let Some(echo) = echo {
            let now = Time::from_nanos(sim.world().time_ns());
            let out = sonar.on(SonarInput::Echo(echo), now).expect("no error");
            last = out
                .into_iter()
                .map(|o| match o {
                    SonarOutput::Range(_, r) => r,
                    other => panic!("16 echoes, 16 ranges: {other:?}"),
                })
                .collect();
            assert_eq!(last.len(), 16);
            assert_eq!(last[0].header.frame_id, "sonar_00");
            assert_eq!(last[0].header.stamp, now);
            readings.push(f64::from(last[0].range));
        }
    }
    let n = readings.len() as f64;
    let mean = readings.iter().sum::<f64>() / n;
    let std = (readings.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    println!(
        "sonar_00 at 2.364 m from the wall: mean {mean:.4} m, std {:.2} mm",
        std * 1e3
    );
    assert!((mean - 2.364).abs() < 0.0021, "{mean}");
    assert!((0.007..0.013).contains(&std), "{std}");
    // The rear-facing 11/12 (±170°) see the wall behind: never +inf in a 5 m arena.
    assert!(last.iter().all(|r| r.range.is_finite()), "{last:?}");
}

#[test]
fn a_stale_command_stops_the_robot() {
    // One 0.5 m/s command at t = 0, then silence. The reference ramps up at 1.5 m/s² for
    // 0.33 s, holds to the 0.5 s timeout, ramps down for 0.33 s: it covers
    // 0.0833 + 0.0833 + 0.0833 = 0.25 m, and the PI's integral makes the robot's travel
    // converge on the reference's. After 3 s the robot is at rest near x = 0.25 m.
    let mut l = Loop::open_field(sim_params(0.0), velocity_controller::Params::default());
    l.control_period(Some((0.5, 0.0)));
    l.drive(3.0, |_| None);
    let (v, w) = l.world().twist();
    let x = l.truth().x_m;
    println!("stale command: stopped at x = {x:.4} m, V = {v:.2e} m/s");
    assert!(v.abs() < 1e-3 && w.abs() < 1e-3, "{v} {w}");
    assert!((x - 0.25).abs() < 0.02, "{x}");
}

#[test]
fn a_nan_command_is_not_driven() {
    // From rest, only NaN commands: each is refused, the last valid command (none, i.e.
    // zero) stays, so the robot does not move at all.
    let mut l = Loop::open_field(sim_params(0.0), velocity_controller::Params::default());
    l.drive(2.0, |_| Some((f64::NAN, 0.0)));
    assert_eq!(l.truth(), Pose2::default());
    // Driving at 0.3 m/s, then NaN: the last valid command goes on for the 0.5 s timeout
    // and the robot then brakes to rest.
    l.drive(2.0, |_| Some((0.3, 0.0)));
    l.drive(3.0, |_| Some((f64::INFINITY, f64::NAN)));
    let (v, _) = l.world().twist();
    assert!(v.abs() < 1e-3, "{v}");
}

#[test]
fn a_collision_sets_the_bumper_and_the_robot_does_not_pass_through() {
    // Row 4, column 7 of the 10 × 10 arena is occupied: x ∈ [1.0, 1.5], y ∈ [0, 0.5]. The
    // robot starts at (0, 0.25) and is told to drive 0.5 m/s at it for 6 s (3 m).
    let rows = [
        "..........",
        "..........",
        "..........",
        "..........",
        ".......#..",
        "..........",
        "..........",
        "..........",
        "..........",
        "..........",
    ];
    let map = GridMap::from_ascii(&rows, 0.5).expect("valid");
    let mut l = Loop::new(
        sim::Params {
            start_y_m: 0.25,
            robot_radius_m: 0.25,
            ..sim_params(0.0)
        },
        map,
        velocity_controller::Params::default(),
    );
    let mut bumped = false;
    for _ in 0..600 {
        l.control_period(Some((0.5, 0.0)));
        bumped |= sim::bumper_msg(l.world()).data;
        // Never inside: centre at least r = 0.25 m before the face at x = 1.0.
        assert!(l.truth().x_m <= 0.75, "{:?}", l.truth());
    }
    assert!(bumped && l.world().bumper());
    assert!(l.truth().x_m > 0.74, "stopped early at {:?}", l.truth());
    assert_eq!(l.world().twist(), (0.0, 0.0));
}

#[test]
fn dead_odometry_stops_the_robot_instead_of_winding_up() {
    // Driving 0.4 m/s, then /odom stops. Without odom_timeout_s the integrator would see a
    // frozen error forever and drive the motors to 12 V; with it (0.5 s) the output drops
    // to 0 V and the robot coasts to rest (τ = 0.2 s). The frozen measurement equals the
    // command, so until the timeout the output holds 0.4 m/s: at most
    // (0.5 + 0.01 control period) · 0.4 + 0.4 · τ = 0.204 + 0.08 = 0.284 m after the last
    // /odom.
    let mut l = Loop::open_field(
        sim::Params {
            start_x_m: -10.0,
            ..sim_params(0.0)
        },
        velocity_controller::Params::default(),
    );
    l.drive(3.0, |_| Some((0.4, 0.0)));
    let x0 = l.truth().x_m;
    l.odom_alive = false;
    l.drive(3.0, |_| Some((0.4, 0.0)));
    let (v, _) = l.world().twist();
    let coast = l.truth().x_m - x0;
    println!("dead odometry: coasted {coast:.3} m, V = {v:.2e} m/s");
    assert!(v.abs() < 1e-3, "{v}");
    assert!(coast < 0.285, "{coast}");
}
