//! The simulated world: one P3-DX on a grid map, stepped at a fixed rate.

use gridmap::GridMap;
use odometry::{Pose2, integrate_arc, wheels_from_twist};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sonar::{P3DX_RING, SONAR_COUNT};

use crate::dynamics::Plant;
use crate::occupancy::Occupancy;
use crate::{Params, SimError, Ticker};

/// Random-number stream of the wheel slip (independent of the sonar's, so changing the
/// sonar rate does not change the slip sequence).
const SLIP_STREAM: u64 = 1;
/// Random-number stream of the sonar noise.
const SONAR_STREAM: u64 = 2;
/// Most a single collision-checked move may advance, as a fraction of the robot radius:
/// obstacles are at least one cell (≥ the robot's diameter) thick, so moves of r/4 cannot
/// jump through one.
const MAX_SUBSTEP_FRACTION_OF_RADIUS: f64 = 0.25;

/// What happened during one [`World::step`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct StepEvents {
    /// The sonar ring fired: new round-trip times are in [`World::echoes_s`].
    pub sonar_fired: bool,
    /// The move of this step was blocked by an obstacle.
    pub collided: bool,
    /// `/clock` is due (every 1 / `clock_rate_hz` of sim time).
    pub clock_due: bool,
    /// `/wheel_states`, `/ground_truth/odom` and `/bumper` are due (every
    /// 1 / `wheel_states_rate_hz`); [`World::bumper`] was just updated.
    pub wheel_states_due: bool,
}

/// Wheel encoder readings, as a P3-DX reports them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelStates {
    /// Left wheel angle, quantised to encoder ticks [rad].
    pub left_position_rad: f64,
    /// Right wheel angle, quantised to encoder ticks [rad].
    pub right_position_rad: f64,
    /// Left wheel angular velocity (including slip) [rad/s].
    pub left_velocity_radps: f64,
    /// Right wheel angular velocity (including slip) [rad/s].
    pub right_velocity_radps: f64,
}

/// One simulated P3-DX in a grid world.
#[derive(Clone, Debug)]
pub struct World {
    params: Params,
    plant: Plant,
    map: GridMap,
    occupancy: Occupancy,
    start: Pose2,
    /// True pose in `map`.
    pose: Pose2,
    /// True forward speed [m/s] and yaw rate [rad/s].
    v_mps: f64,
    w_radps: f64,
    /// Saturated (e_am, e_ad) in force [V].
    motor_v: (f64, f64),
    /// Sim time of the last motor command [ns].
    motor_cmd_ns: Option<i64>,
    /// Continuous wheel angles (what the encoder discs turned, slip included) [rad].
    wheel_rad: [f64; 2],
    /// Wheel angular velocities at the end of the last step [rad/s].
    wheel_radps: [f64; 2],
    /// Current slip fraction per wheel and time left until it is redrawn [s].
    slip: [f64; 2],
    slip_left_s: f64,
    /// Bumper as last published, and collisions since then.
    bumper: bool,
    bumper_window: bool,
    elapsed_ns: i64,
    sonar_ticker: Ticker,
    clock_ticker: Ticker,
    wheel_states_ticker: Ticker,
    echoes_s: [f64; SONAR_COUNT],
    /// Per transducer and ray: origin and unit direction in `base_link`.
    rays: Vec<[f64; 4]>,
    rng_slip: ChaCha8Rng,
    rng_sonar: ChaCha8Rng,
}

impl World {
    /// The world `params` describe, loading the map from `map_file` or `map_ascii`, or an
    /// empty `arena_rows × arena_cols` arena when neither is given.
    pub fn from_params(params: Params) -> Result<World, SimError> {
        params.validate()?;
        let map = if !params.map_file.is_empty() {
            GridMap::load(std::path::Path::new(&params.map_file))?
        } else if !params.map_ascii.is_empty() {
            let rows: Vec<&str> = params.map_ascii.iter().map(String::as_str).collect();
            GridMap::from_ascii(&rows, params.cell_size_m)?
        } else {
            GridMap::empty(
                params.arena_rows as usize,
                params.arena_cols as usize,
                params.cell_size_m,
            )
        };
        World::new(params, map)
    }

    /// The world of `params` on `map` (the map params are ignored).
    pub fn new(params: Params, map: GridMap) -> Result<World, SimError> {
        params.validate()?;
        let plant = Plant {
            mass_kg: params.mass_kg,
            inertia_kgm2: params.inertia_kgm2,
            k_m: params.k_m_n_per_v,
            k_v: params.k_v_ns_per_m,
            k_d: params.k_d_nm_per_v,
            k_w: params.k_w_nms_per_rad,
            battery_voltage_v: params.battery_voltage_v,
        };
        let occupancy = Occupancy::from_map(&map);
        let start = Pose2 {
            x_m: params.start_x_m,
            y_m: params.start_y_m,
            yaw_rad: odometry::wrap_angle(params.start_yaw_rad),
        };
        let (x0, x1, y0, y1) = map.bounds_m();
        for (key, value, lo, hi) in [
            ("start_x_m", start.x_m, x0, x1),
            ("start_y_m", start.y_m, y0, y1),
        ] {
            if !(lo..=hi).contains(&value) {
                return Err(SimError::StartOffMap { key, value, lo, hi });
            }
        }
        if occupancy.disc_collides(start.x_m, start.y_m, params.robot_radius_m) {
            return Err(SimError::StartInObstacle {
                x_m: start.x_m,
                y_m: start.y_m,
                radius_m: params.robot_radius_m,
            });
        }
        let k = params.sonar_rays_per_cone as usize;
        let mut rays = Vec::with_capacity(SONAR_COUNT * k);
        for t in &P3DX_RING {
            for j in 0..k {
                let offset = if k == 1 {
                    0.0
                } else {
                    params.sonar_field_of_view_rad * (j as f64 / (k - 1) as f64 - 0.5)
                };
                let (s, c) = (t.yaw_rad + offset).sin_cos();
                rays.push([t.x_m, t.y_m, c, s]);
            }
        }
        let mut rng_slip = ChaCha8Rng::seed_from_u64(params.seed);
        rng_slip.set_stream(SLIP_STREAM);
        let mut rng_sonar = ChaCha8Rng::seed_from_u64(params.seed);
        rng_sonar.set_stream(SONAR_STREAM);
        let mut world = World {
            sonar_ticker: Ticker::new(params.sonar_rate_hz),
            clock_ticker: Ticker::new(params.clock_rate_hz),
            wheel_states_ticker: Ticker::new(params.wheel_states_rate_hz),
            plant,
            map,
            occupancy,
            start,
            pose: start,
            v_mps: 0.0,
            w_radps: 0.0,
            motor_v: (0.0, 0.0),
            motor_cmd_ns: None,
            wheel_rad: [0.0; 2],
            wheel_radps: [0.0; 2],
            slip: [0.0; 2],
            slip_left_s: 0.0,
            bumper: false,
            bumper_window: false,
            elapsed_ns: 0,
            echoes_s: [f64::NAN; SONAR_COUNT],
            rays,
            rng_slip,
            rng_sonar,
            params,
        };
        world.fire_sonar();
        Ok(world)
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The map the robot is in.
    pub fn map(&self) -> &GridMap {
        &self.map
    }

    /// `/sim/reset`: robot back at the start pose, at rest, motors off, bumper released.
    /// Sim time keeps running (`/clock` never goes backwards) and the encoders keep their
    /// counts (the robot was carried back): reset the odometry node as well.
    pub fn reset(&mut self) {
        self.pose = self.start;
        self.v_mps = 0.0;
        self.w_radps = 0.0;
        self.motor_v = (0.0, 0.0);
        self.motor_cmd_ns = None;
        self.wheel_radps = [0.0; 2];
        self.bumper = false;
        self.bumper_window = false;
        self.fire_sonar();
    }

    /// A `/motor_cmd` [e_am, e_ad] [V]: saturated per wheel at the battery voltage. NaN or
    /// ±inf is refused and the previous command stays in force (the watchdog still runs).
    pub fn set_motor_command(&mut self, e_am_v: f64, e_ad_v: f64) -> Result<(), SimError> {
        if !(e_am_v.is_finite() && e_ad_v.is_finite()) {
            return Err(SimError::NonFiniteMotorCommand { e_am_v, e_ad_v });
        }
        self.motor_v = self.plant.saturate(e_am_v, e_ad_v);
        self.motor_cmd_ns = Some(self.elapsed_ns);
        Ok(())
    }

    /// The (saturated) voltages the motors get now [V]: zero once the watchdog expired.
    pub fn motor_voltages(&self) -> (f64, f64) {
        let watchdog_ns = (self.params.motor_watchdog_s * 1e9) as i64;
        match self.motor_cmd_ns {
            Some(t) if watchdog_ns == 0 || self.elapsed_ns - t <= watchdog_ns => self.motor_v,
            _ => (0.0, 0.0),
        }
    }

    /// Advances the world by `dt_s` (normally [`Params::step_dt_s`]): dynamics
    /// (eq. 3.17–3.18), kinematics (eq. 3.8–3.10) with collisions, encoders, and the sonar
    /// ring when its rate is due. A non-positive or non-finite `dt_s` does nothing.
    pub fn step(&mut self, dt_s: f64) -> StepEvents {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return StepEvents::default();
        }
        let (e_am, e_ad) = self.motor_voltages();
        // seed 002, eq. 3.17 and 3.18, exact over the step.
        let lin = self.plant.linear(self.v_mps, e_am, dt_s);
        let ang = self.plant.angular(self.w_radps, e_ad, dt_s);
        self.update_slip(dt_s);
        let collided = self.move_robot(lin.integral, ang.integral);
        if collided {
            // The bumper stops the robot dead.
            self.v_mps = 0.0;
            self.w_radps = 0.0;
        } else {
            self.v_mps = lin.end;
            self.w_radps = ang.end;
        }
        self.bumper_window |= collided;
        let (wl, wr) = wheels_from_twist(
            self.v_mps,
            self.w_radps,
            self.params.wheel_radius_m,
            self.params.wheel_separation_m,
        );
        self.wheel_radps = [wl * (1.0 + self.slip[0]), wr * (1.0 + self.slip[1])];
        self.elapsed_ns += (dt_s * 1e9).round() as i64;
        let sonar_fired = self.sonar_ticker.tick(dt_s);
        if sonar_fired {
            self.fire_sonar();
        }
        let wheel_states_due = self.wheel_states_ticker.tick(dt_s);
        if wheel_states_due {
            // A collision lasts as long as the robot pushes, which may be a single physics
            // step: the bumper reports every collision of the publication period, so a
            // 100 Hz `/bumper` cannot miss a 1 ms contact.
            self.bumper = std::mem::take(&mut self.bumper_window);
        }
        StepEvents {
            sonar_fired,
            collided,
            clock_due: self.clock_ticker.tick(dt_s),
            wheel_states_due,
        }
    }

    /// Moves along the arc (ds, dθ) in collision-checked sub-steps; the wheels turn only for
    /// the part actually travelled. Returns true if an obstacle blocked the move, in which
    /// case the robot stays at the last free pose (never inside an obstacle).
    fn move_robot(&mut self, ds_m: f64, dtheta_rad: f64) -> bool {
        let r = self.params.robot_radius_m;
        let n = (ds_m.abs() / (r * MAX_SUBSTEP_FRACTION_OF_RADIUS))
            .ceil()
            .max(1.0) as u32;
        let (ds, dth) = (ds_m / f64::from(n), dtheta_rad / f64::from(n));
        // seed 002, eq. 3.6–3.7 on the increments: wheel angles turned over the sub-step.
        let (dl, dr) = wheels_from_twist(
            ds,
            dth,
            self.params.wheel_radius_m,
            self.params.wheel_separation_m,
        );
        for _ in 0..n {
            // seed 002, eq. 3.8–3.10 integrated along the arc.
            let next = integrate_arc(self.pose, ds, dth);
            if self.occupancy.disc_collides(next.x_m, next.y_m, r) {
                return true;
            }
            self.pose = next;
            self.wheel_rad[0] += dl * (1.0 + self.slip[0]);
            self.wheel_rad[1] += dr * (1.0 + self.slip[1]);
        }
        false
    }

    /// Wheel slip: each wheel turns (1 + s) times what the ground travel needs, s drawn
    /// from N(0, wheel_slip_std²) and held for `wheel_slip_correlation_s`.
    fn update_slip(&mut self, dt_s: f64) {
        let std = self.params.wheel_slip_std;
        if std == 0.0 {
            return;
        }
        self.slip_left_s -= dt_s;
        if self.slip_left_s <= 0.0 {
            self.slip_left_s += self.params.wheel_slip_correlation_s;
            self.slip = [
                std * standard_normal(&mut self.rng_slip),
                std * standard_normal(&mut self.rng_slip),
            ];
        }
    }

    /// Casts every transducer's cone and stores the round-trip times (NaN = no echo).
    fn fire_sonar(&mut self) {
        let k = self.params.sonar_rays_per_cone as usize;
        let max_m = self.params.sonar_max_range_m;
        let (s, c) = self.pose.yaw_rad.sin_cos();
        let (px, py) = (self.pose.x_m, self.pose.y_m);
        for (i, cone) in self.rays.chunks_exact(k).enumerate() {
            let mut nearest = f64::INFINITY;
            for &[ox, oy, dx, dy] in cone {
                let (wx, wy) = (px + c * ox - s * oy, py + s * ox + c * oy);
                let (wdx, wdy) = (c * dx - s * dy, s * dx + c * dy);
                // A ray need not look past the nearest echo of the cone so far.
                let reach = nearest.min(max_m);
                nearest = nearest.min(self.occupancy.cast_ray(wx, wy, wdx, wdy, reach));
            }
            let noisy =
                nearest + self.params.sonar_noise_std_m * standard_normal(&mut self.rng_sonar);
            self.echoes_s[i] = if nearest.is_finite() && noisy <= max_m {
                // Round trip: out and back at the speed of sound.
                2.0 * noisy.max(0.0) / self.params.speed_of_sound_mps
            } else {
                f64::NAN
            };
        }
    }

    /// Sim time since start [s].
    pub fn time_s(&self) -> f64 {
        self.elapsed_ns as f64 * 1e-9
    }

    /// Sim time since start [ns] (exact; use for stamps).
    pub fn time_ns(&self) -> i64 {
        self.elapsed_ns
    }

    /// True pose in `map`.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// True body twist (V [m/s], ω [rad/s]).
    pub fn twist(&self) -> (f64, f64) {
        (self.v_mps, self.w_radps)
    }

    /// True if the robot collided during the last `/bumper` publication period (updated
    /// when `wheel_states_due`), i.e. while it is pressed against an obstacle.
    pub fn bumper(&self) -> bool {
        self.bumper
    }

    /// The encoder readings.
    pub fn wheel_states(&self) -> WheelStates {
        let tick_rad = std::f64::consts::TAU / f64::from(self.params.encoder_ticks_per_rev);
        let quantise = |a: f64| (a / tick_rad).floor() * tick_rad;
        WheelStates {
            left_position_rad: quantise(self.wheel_rad[0]),
            right_position_rad: quantise(self.wheel_rad[1]),
            left_velocity_radps: self.wheel_radps[0],
            right_velocity_radps: self.wheel_radps[1],
        }
    }

    /// The latest round-trip times of the 16 transducers [s], NaN = no echo.
    pub fn echoes_s(&self) -> &[f64; SONAR_COUNT] {
        &self.echoes_s
    }

    /// Puts the robot at `pose` at rest (for tests and scenario set-up). Refused if the
    /// disc would overlap an obstacle.
    pub fn teleport(&mut self, pose: Pose2) -> Result<(), SimError> {
        if self
            .occupancy
            .disc_collides(pose.x_m, pose.y_m, self.params.robot_radius_m)
        {
            return Err(SimError::StartInObstacle {
                x_m: pose.x_m,
                y_m: pose.y_m,
                radius_m: self.params.robot_radius_m,
            });
        }
        self.pose = Pose2 {
            yaw_rad: odometry::wrap_angle(pose.yaw_rad),
            ..pose
        };
        self.v_mps = 0.0;
        self.w_radps = 0.0;
        self.wheel_radps = [0.0; 2];
        self.bumper = false;
        self.bumper_window = false;
        self.fire_sonar();
        Ok(())
    }

    /// `/sim/set_pose`: the robot at `pose` (map frame) at rest, motors off (as
    /// [`World::reset`] leaves it); the encoders keep their counts. Refused, with the
    /// reason, for a non-finite pose, one outside the arena or one whose disc overlaps an
    /// obstacle or wall; the world is then unchanged.
    pub fn set_pose(&mut self, pose: Pose2) -> Result<(), SimError> {
        self.check_pose(&self.map, &self.occupancy, pose)?;
        self.place_at_rest(pose)
    }

    /// `/sim/set_pose` with a map (nav_msgs/srv/SetMap's "a new map together with an
    /// initial pose"): the arena becomes `map` and the robot is at rest at `pose` in it, as
    /// [`World::set_pose`]; `pose` is also the new start (`/sim/reset` comes back to it, the
    /// old start may be in an obstacle of the new map). Sim time, the encoders and the noise
    /// streams go on. Refused, the world unchanged, for a map of another cell size than
    /// `cell_size_m` (the sonar and the controller's geometry are set for it) and for a pose
    /// [`World::set_pose`] would refuse in the new map.
    pub fn set_map_and_pose(&mut self, map: GridMap, pose: Pose2) -> Result<(), SimError> {
        let want_m = self.params.cell_size_m;
        if (map.cell_size_m() - want_m).abs() > 1e-6 {
            return Err(SimError::MapCellSize {
                got_m: map.cell_size_m(),
                want_m,
            });
        }
        let occupancy = Occupancy::from_map(&map);
        self.check_pose(&map, &occupancy, pose)?;
        self.map = map;
        self.occupancy = occupancy;
        self.start = Pose2 {
            yaw_rad: odometry::wrap_angle(pose.yaw_rad),
            ..pose
        };
        self.place_at_rest(pose)
    }

    fn check_pose(
        &self,
        map: &GridMap,
        occupancy: &Occupancy,
        pose: Pose2,
    ) -> Result<(), SimError> {
        let Pose2 { x_m, y_m, yaw_rad } = pose;
        if !(x_m.is_finite() && y_m.is_finite() && yaw_rad.is_finite()) {
            return Err(SimError::NonFinitePose { x_m, y_m, yaw_rad });
        }
        let (x_min_m, x_max_m, y_min_m, y_max_m) = map.bounds_m();
        if !(x_min_m..=x_max_m).contains(&x_m) || !(y_min_m..=y_max_m).contains(&y_m) {
            return Err(SimError::PoseOutsideArena {
                x_m,
                y_m,
                x_min_m,
                x_max_m,
                y_min_m,
                y_max_m,
            });
        }
        let radius_m = self.params.robot_radius_m;
        if occupancy.disc_collides(x_m, y_m, radius_m) {
            return Err(SimError::PoseInObstacle { x_m, y_m, radius_m });
        }
        Ok(())
    }

    fn place_at_rest(&mut self, pose: Pose2) -> Result<(), SimError> {
        self.teleport(pose)?;
        self.motor_v = (0.0, 0.0);
        self.motor_cmd_ns = None;
        Ok(())
    }

    /// True if the robot disc at (x, y) would overlap an obstacle or wall.
    pub fn collides_at(&self, x_m: f64, y_m: f64) -> bool {
        self.occupancy
            .disc_collides(x_m, y_m, self.params.robot_radius_m)
    }

    /// Distance from (x, y) along `heading_rad` to the first obstacle or wall, INFINITY if
    /// none within `max_m` (the sonar's ray caster, for tests and tools).
    pub fn ray_distance_m(&self, x_m: f64, y_m: f64, heading_rad: f64, max_m: f64) -> f64 {
        let (s, c) = heading_rad.sin_cos();
        self.occupancy.cast_ray(x_m, y_m, c, s, max_m)
    }
}

/// A standard normal draw by the Box–Muller transform (rand 0.9 has no normal
/// distribution without `rand_distr`).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // 1 − U ∈ (0, 1], so the logarithm is finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
