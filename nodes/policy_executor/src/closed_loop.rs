//! The closed loop in one process, without DDS: the `sim`, `sonar`, `odometry` and
//! `velocity_controller` cores (the same functions their DDS wrappers call) around the
//! executor, 1 kHz physics, 100 Hz control, sonar at the sim's rate, all on sim time.
//! Deterministic: the same seed gives the same run on any machine. The unit tests and
//! the `nav_eval` example (feature `closed-loop`) drive it.

use gridmap::{Cell, GridMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::executor::{Executor, Status};
use crate::sensing::Pose2;

/// sim → sonar → odometry → executor → velocity_controller → sim.
pub struct Loop {
    pub world: sim::World,
    sonar: sonar::SonarDriver,
    odom: odometry::OdometryNode,
    ctrl: velocity_controller::VelocityController,
    pub exec: Executor,
    /// Ground-truth positions, one per control period.
    pub trace: Vec<(f64, f64)>,
    /// Rising edges of the bumper.
    pub bumps: u32,
    bumper_was: bool,
    /// Statuses seen during the last goal (in order, repeats dropped).
    pub statuses: Vec<Status>,
    /// Largest distance between the executor's pose and the truth during the last goal [m].
    pub max_pose_error_m: f64,
    /// A shove the odometry does not see: once the true x passes x₀ [m] the true pose
    /// moves by (dx, dy) [m] and stops (applied once; the disc must fit there).
    pub push: Option<(f64, f64, f64)>,
    /// When `Some`: every control period's (sim time [s], ground truth, the executor's
    /// estimate, bumper), for tracing where the two part (`nav_eval --trace`).
    pub pose_log: Option<Vec<(f64, Pose2, Pose2, bool)>>,
}

/// The disc radius the loop simulates: the P3-DX is 381 mm wide; 0.2 m as the scripts use.
pub const ROBOT_RADIUS_M: f64 = 0.2;

impl Loop {
    /// The loop on `map` with wheel slip `slip` (std of the sim's slip) and the sim's
    /// noise seed `seed`.
    pub fn new(map: GridMap, exec: Executor, slip: f64, seed: u64) -> Loop {
        let params = sim::Params {
            seed,
            wheel_slip_std: slip,
            robot_radius_m: ROBOT_RADIUS_M,
            ..sim::Params::default()
        };
        Loop {
            world: sim::World::new(params, map).expect("free start"),
            sonar: sonar::SonarDriver::new(sonar::Params::default()).expect("valid"),
            odom: odometry::OdometryNode::new(odometry::Params::default()).expect("valid"),
            ctrl: velocity_controller::VelocityController::new(
                velocity_controller::Params::default(),
            )
            .expect("valid"),
            exec,
            trace: Vec::new(),
            bumps: 0,
            bumper_was: false,
            statuses: Vec::new(),
            max_pose_error_m: 0.0,
            push: None,
            pose_log: None,
        }
    }

    fn note(&mut self, s: &Status) {
        if self.statuses.last() != Some(s) {
            self.statuses.push(s.clone());
        }
    }

    /// Runs until the executor's status is final or `max_s` passes; returns the status.
    pub fn run_goal(&mut self, x_m: f64, y_m: f64, max_s: f64) -> Status {
        self.statuses.clear();
        self.max_pose_error_m = 0.0;
        let t0 = self.world.time_s();
        let out = self.exec.on_goal(x_m, y_m, "map", t0, t0);
        if let Some(s) = &out.status {
            self.note(s);
            if matches!(s, Status::Failed(_) | Status::Reached) {
                return s.clone();
            }
        }
        let mut cmd = out.cmd_vel;
        while self.world.time_s() - t0 < max_s {
            let now = self.world.time_s();
            if let Some((v, w)) = cmd.take() {
                self.ctrl.set_command(v, w, now).expect("finite");
            }
            let (o, _) = self
                .odom
                .on_wheel_states(&sim::wheel_states_msg(&self.world))
                .expect("well formed");
            let tw = o.twist.twist;
            self.ctrl
                .set_measurement(tw.linear.x, tw.angular.z, o.header.stamp.to_secs_f64())
                .expect("finite");
            let m = self
                .ctrl
                .update_from_latest(now, 0.01)
                .unwrap_or(velocity_controller::MotorCommand::ZERO);
            let (am, ad) = sim::motor_command_from_msg(&m.to_msg()).expect("two values");
            self.world.set_motor_command(am, ad).expect("finite");
            for _ in 0..10 {
                let e = self.world.step(0.001);
                if e.sonar_fired {
                    let ranges = self
                        .sonar
                        .process(self.world.echoes_s())
                        .expect("16 echoes");
                    for (i, r) in ranges.iter().enumerate() {
                        self.exec.on_range(i, *r);
                    }
                }
            }
            if let Some((x0, dx, dy)) = self.push
                && self.world.pose().x_m >= x0
            {
                self.push = None;
                let mut p = self.world.pose();
                p.x_m += dx;
                p.y_m += dy;
                self.world.teleport(p).expect("the pushed disc fits");
            }
            let truth = self.world.pose();
            self.trace.push((truth.x_m, truth.y_m));
            let bump = self.world.bumper();
            if let Some(p) = self.exec.pose() {
                let e = (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m);
                self.max_pose_error_m = self.max_pose_error_m.max(e);
                if let Some(log) = &mut self.pose_log {
                    let t = Pose2 {
                        x_m: truth.x_m,
                        y_m: truth.y_m,
                        yaw_rad: truth.yaw_rad,
                    };
                    log.push((now, t, p, bump));
                }
            }
            if bump && !self.bumper_was {
                self.bumps += 1;
            }
            self.bumper_was = bump;
            let b = self.exec.on_bumper(bump);
            if let Some(s) = &b.status {
                self.note(s);
                if matches!(s, Status::Failed(_)) {
                    return s.clone();
                }
            }
            let p = o.pose.pose;
            let odom = Pose2 {
                x_m: p.position.x,
                y_m: p.position.y,
                yaw_rad: p.orientation.yaw(),
            };
            let out = self.exec.on_odom(odom, now, now);
            cmd = b.cmd_vel.or(out.cmd_vel);
            if let Some(s) = &out.status {
                self.note(s);
                if matches!(s, Status::Reached | Status::Failed(_)) {
                    return s.clone();
                }
            }
        }
        Status::Failed("test timeout".into())
    }

    /// Ground-truth distance to (x, y) [m].
    pub fn truth_error_m(&self, x_m: f64, y_m: f64) -> f64 {
        let p = self.world.pose();
        (p.x_m - x_m).hypot(p.y_m - y_m)
    }

    /// Ground-truth path length over `trace[from..]` [m].
    pub fn driven_m(&self, from: usize) -> f64 {
        self.trace[from.min(self.trace.len())..]
            .windows(2)
            .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
            .sum()
    }

    /// How many recoveries the last goal went through.
    pub fn recoveries(&self) -> usize {
        self.statuses
            .iter()
            .filter(|s| matches!(s, Status::Recovering(_)))
            .count()
    }
}

/// One random case as `executor_eval` makes it: the map (cells around the start (0, 0)
/// free) and a goal sequence of free cells, each reachable from the last and at least
/// two cells away.
pub struct Case {
    pub map: GridMap,
    pub goals: Vec<(f64, f64)>,
}

/// Case `index` of `seed` (the same rule and random stream as `executor_eval`'s).
pub fn make_case(seed: u64, index: usize, grid: usize, occupancy: f64, goals: usize) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(1_000_003) + index as u64);
    loop {
        let mut map = GridMap::random(grid, grid, 0.5, occupancy, rng.random());
        let starts: Vec<Cell> = [(-0.1, -0.1), (-0.1, 0.1), (0.1, -0.1), (0.1, 0.1)]
            .iter()
            .filter_map(|&(dx, dy)| map.cell_at(dx, dy))
            .collect();
        for &c in &starts {
            map.set_occupied(c, false);
        }
        let free = map.free_cells();
        let Some(&first) = starts.first() else {
            continue;
        };
        let mut at = first;
        let mut out = Vec::new();
        for _ in 0..50 * goals {
            if out.len() == goals {
                break;
            }
            let g = free[rng.random_range(0..free.len())];
            let far = (g.m - at.m).abs().max((g.n - at.n).abs()) >= 2;
            if far && map.shortest_path_8(at, g).is_some() {
                out.push(map.centre_of(g));
                at = g;
            }
        }
        if out.len() == goals {
            return Case { map, goals: out };
        }
    }
}
