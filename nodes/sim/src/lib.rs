//! Simulator core: a P3-DX on a grid map — dynamics (seed 002, eq. 3.17–3.18), unicycle
//! kinematics (eq. 3.8–3.10), wheel encoders with tick quantisation and seeded slip, the
//! 16-transducer sonar ring, disc collisions with a bumper. Fixed-step, deterministic for a
//! given `seed`, no DDS and no wall clock.
//!
//! The DDS wrapper, per physics step of [`Params::step_dt_s`] (paced to
//! [`Params::wall_time_per_step_s`] unless `real_time_factor` is 0):
//! 1. applies the newest `/motor_cmd` with [`motor_command_from_msg`] +
//!    [`World::set_motor_command`];
//! 2. calls [`World::step`], whose [`StepEvents`] say what to publish: `sonar_fired` →
//!    [`echo_msg`] on `/sonar/echo`; `clock_due` → [`clock_msg`] on `/clock`;
//!    `wheel_states_due` → [`wheel_states_msg`], [`ground_truth_msg`], [`bumper_msg`];
//! 3. on `/sim/reset` calls [`World::reset`], on `/sim/set_pose` [`World::set_pose`];
//! 4. with `lockstep`, waits for the `/motor_cmd` answering the `/wheel_states` just
//!    published, as [`LockstepQueue`] says.
//!
//! Once at start it publishes the identity `map → odom` on `/tf_static` ([`map_to_odom`]).

mod dynamics;
mod lockstep;
pub mod node_core;
mod occupancy;
mod params;
mod world;

pub use dynamics::{ChannelStep, Plant, first_order_step};
pub use lockstep::{Due, LockstepQueue};
pub use occupancy::Occupancy;
pub use params::{DESCRIPTIONS, MAX_ARENA_CELLS, ParamError, Params};
pub use world::{StepEvents, WheelStates, World};

use msgs::{
    Bool, Clock, Covariance, Float64MultiArray, Header, JointState, Odometry, Point, Pose,
    PoseWithCovariance, Quaternion, TfMessage, Time, Transform, TransformStamped, Twist,
    TwistWithCovariance, Vector3,
};

/// Errors of the sim core.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The map could not be loaded or parsed.
    #[error("map: {0}")]
    Map(#[from] gridmap::MapError),
    /// The start pose is not inside the map at all.
    #[error(
        "{key} {value} is outside the arena ({lo} to {hi} m on that axis of the map): choose a start in a free cell"
    )]
    StartOffMap {
        /// `start_x_m` or `start_y_m`.
        key: &'static str,
        /// Its value [m].
        value: f64,
        /// The map's extent on that axis [m].
        lo: f64,
        /// Upper end [m].
        hi: f64,
    },
    /// The robot's disc would overlap an obstacle or wall at its start pose.
    #[error(
        "start pose ({x_m}, {y_m}) puts the robot disc (radius {radius_m} m) into an obstacle or wall: choose start_x_m/start_y_m in a free cell"
    )]
    StartInObstacle {
        /// x [m].
        x_m: f64,
        /// y [m].
        y_m: f64,
        /// Robot radius [m].
        radius_m: f64,
    },
    /// A `/sim/set_pose` map whose cells are not the sim's `cell_size_m`.
    #[error(
        "the map's resolution is {got_m} m per cell, the sim's cell_size_m is {want_m} m: send a map of {want_m} m cells"
    )]
    MapCellSize {
        /// The map's resolution [m].
        got_m: f64,
        /// `cell_size_m` [m].
        want_m: f64,
    },
    /// A `/sim/set_pose` with NaN or ±inf in x, y or yaw.
    #[error("pose ({x_m}, {y_m}) yaw {yaw_rad} is not finite")]
    NonFinitePose {
        /// x [m].
        x_m: f64,
        /// y [m].
        y_m: f64,
        /// Yaw [rad].
        yaw_rad: f64,
    },
    /// A `/sim/set_pose` outside the arena.
    #[error(
        "pose ({x_m}, {y_m}) is outside the arena (x {x_min_m} .. {x_max_m} m, y {y_min_m} .. {y_max_m} m)"
    )]
    PoseOutsideArena {
        /// x [m].
        x_m: f64,
        /// y [m].
        y_m: f64,
        /// Arena bounds [m].
        x_min_m: f64,
        /// Arena bounds [m].
        x_max_m: f64,
        /// Arena bounds [m].
        y_min_m: f64,
        /// Arena bounds [m].
        y_max_m: f64,
    },
    /// A `/sim/set_pose` whose robot disc overlaps an obstacle or wall.
    #[error(
        "pose ({x_m}, {y_m}) puts the robot disc (radius {radius_m} m) into an obstacle or wall"
    )]
    PoseInObstacle {
        /// x [m].
        x_m: f64,
        /// y [m].
        y_m: f64,
        /// Robot radius [m].
        radius_m: f64,
    },
    /// A `/motor_cmd` with NaN or ±inf (refused; the previous command stays).
    #[error("motor command ({e_am_v}, {e_ad_v}) V is not finite: ignored")]
    NonFiniteMotorCommand {
        /// Mean voltage.
        e_am_v: f64,
        /// Differential voltage.
        e_ad_v: f64,
    },
    /// A `/motor_cmd` that is not `[e_am, e_ad]`.
    #[error("/motor_cmd carried {got} values, expected 2: [e_am, e_ad] in volts")]
    MotorCmdLength {
        /// Values received.
        got: usize,
    },
}

/// A rate divider on sim time: `tick(dt)` is true once every `1 / rate_hz` seconds.
#[derive(Clone, Debug)]
pub struct Ticker {
    period_s: f64,
    accum_s: f64,
}

impl Ticker {
    /// A ticker at `rate_hz` (> 0).
    pub fn new(rate_hz: f64) -> Ticker {
        Ticker {
            period_s: 1.0 / rate_hz,
            accum_s: 0.0,
        }
    }

    /// Advances by `dt_s`; true if a period completed. The tolerance of 1e-9 periods keeps
    /// e.g. 40 steps of 1 ms exactly one 25 Hz period despite rounding in the sum.
    pub fn tick(&mut self, dt_s: f64) -> bool {
        self.accum_s += dt_s;
        if self.accum_s + 1e-9 * self.period_s >= self.period_s {
            self.accum_s -= self.period_s;
            true
        } else {
            false
        }
    }
}

fn stamp(world: &World) -> Time {
    Time::from_nanos(world.time_ns())
}

/// Why the map of a `/sim/set_pose` request is not an arena the sim can take (the request
/// is refused with this reason).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetPoseMapError {
    /// A frame id other than the sim's map frame.
    #[error("the map is in frame '{frame}': give it in '{map_frame}'")]
    OtherFrame {
        /// The map's `header.frame_id`.
        frame: String,
        /// The sim's `map_frame_id`.
        map_frame: String,
    },
    /// A side longer than [`MAX_ARENA_CELLS`].
    #[error("the map is {width} x {height} cells, a side longer than the sim's {max}", max = MAX_ARENA_CELLS)]
    TooLarge {
        /// Cells per row.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// An origin with NaN or ±inf in x or y.
    #[error("the map's origin ({x_m}, {y_m}) is not finite")]
    OriginNotFinite {
        /// x [m].
        x_m: f64,
        /// y [m].
        y_m: f64,
    },
    /// An origin whose yaw is not zero (or not finite).
    #[error("the map's origin is rotated by {yaw_rad} rad: the sim's arena is axis-aligned")]
    OriginRotated {
        /// The origin's yaw [rad].
        yaw_rad: f64,
    },
    /// Data that does not hold one value per cell.
    #[error("the map's data has {values} values for {width} x {height} cells")]
    DataLength {
        /// Values in `data`.
        values: usize,
        /// Cells per row.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// A resolution that is zero, negative or not finite.
    #[error("the map's resolution {resolution_m} m is not a positive cell size")]
    Resolution {
        /// The map's resolution [m per cell].
        resolution_m: f32,
    },
}

/// The arena a `/sim/set_pose` request carries in its `map` (nav_msgs/OccupancyGrid, as the
/// sim publishes `/map`: a cell is occupied at 50 or more, unknown counts as free): `None`
/// for an empty map (the pose alone, rclpy's default request). Refused, with the reason,
/// for a map in another frame than `map_frame` (an empty frame id is taken as it), with a
/// side longer than [`MAX_ARENA_CELLS`] cells (as `arena_rows` / `arena_cols`), an origin
/// that is not finite or is rotated, data that does not fill `width × height`, or a
/// resolution that is not positive.
pub fn map_of_set_pose(
    map: &msgs::OccupancyGrid,
    map_frame: &str,
) -> Result<Option<gridmap::GridMap>, SetPoseMapError> {
    let (width, height) = (map.info.width, map.info.height);
    if width == 0 && height == 0 && map.data.is_empty() {
        return Ok(None);
    }
    let frame = &map.header.frame_id;
    if !frame.is_empty() && frame != map_frame {
        return Err(SetPoseMapError::OtherFrame {
            frame: frame.clone(),
            map_frame: map_frame.to_owned(),
        });
    }
    if width > MAX_ARENA_CELLS || height > MAX_ARENA_CELLS {
        return Err(SetPoseMapError::TooLarge { width, height });
    }
    let o = &map.info.origin;
    if !(o.position.x.is_finite() && o.position.y.is_finite()) {
        return Err(SetPoseMapError::OriginNotFinite {
            x_m: o.position.x,
            y_m: o.position.y,
        });
    }
    let yaw_rad = o.orientation.yaw();
    if !(yaw_rad.is_finite() && yaw_rad.abs() < 1e-9) {
        return Err(SetPoseMapError::OriginRotated { yaw_rad });
    }
    let cells = u64::from(width) * u64::from(height);
    if map.data.len() as u64 != cells {
        return Err(SetPoseMapError::DataLength {
            values: map.data.len(),
            width,
            height,
        });
    }
    gridmap::ros::grid_of(map)
        .map(Some)
        .ok_or(SetPoseMapError::Resolution {
            resolution_m: map.info.resolution,
        })
}

/// `[e_am, e_ad]` out of a `/motor_cmd` message.
pub fn motor_command_from_msg(msg: &Float64MultiArray) -> Result<(f64, f64), SimError> {
    match msg.data.as_slice() {
        [am, ad] => Ok((*am, *ad)),
        other => Err(SimError::MotorCmdLength { got: other.len() }),
    }
}

/// `/clock` at the world's sim time.
pub fn clock_msg(world: &World) -> Clock {
    Clock {
        clock: stamp(world),
    }
}

/// `/wheel_states`: both wheels' quantised positions [rad] and velocities [rad/s].
pub fn wheel_states_msg(world: &World) -> JointState {
    let w = world.wheel_states();
    let p = world.params();
    JointState {
        header: Header::new(stamp(world), ""),
        name: vec![p.left_wheel_joint.clone(), p.right_wheel_joint.clone()],
        position: vec![w.left_position_rad, w.right_position_rad],
        velocity: vec![w.left_velocity_radps, w.right_velocity_radps],
        effort: vec![],
    }
}

/// `/ground_truth/odom`: the true pose in `map_frame_id`, true twist in `base_frame_id`,
/// zero covariance (it is exact).
pub fn ground_truth_msg(world: &World) -> Odometry {
    let pose = world.pose();
    let (v, w) = world.twist();
    let p = world.params();
    Odometry {
        header: Header::new(stamp(world), &p.map_frame_id),
        child_frame_id: p.base_frame_id.clone(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: pose.x_m,
                    y: pose.y_m,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(pose.yaw_rad),
            },
            covariance: Covariance::default(),
        },
        twist: TwistWithCovariance {
            twist: Twist::planar(v, w),
            covariance: Covariance::default(),
        },
    }
}

/// `/sonar/echo`: the 16 round-trip times [s], NaN = no echo.
pub fn echo_msg(world: &World) -> Float64MultiArray {
    sonar::echo_msg(world.echoes_s().to_vec(), stamp(world))
}

/// `/bumper`: true while in collision.
pub fn bumper_msg(world: &World) -> Bool {
    Bool {
        data: world.bumper(),
    }
}

/// The identity `map → odom` for `/tf_static` (DESIGN.md: with no localisation node the
/// two coincide at the start).
pub fn map_to_odom(world: &World, odom_frame_id: &str) -> TfMessage {
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header::new(stamp(world), &world.params().map_frame_id),
            child_frame_id: odom_frame_id.to_owned(),
            transform: Transform {
                translation: Vector3::default(),
                rotation: Quaternion::default(),
            },
        }],
    }
}

#[cfg(test)]
mod tests;
