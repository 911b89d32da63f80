//! Odometry core: the kinematics block of seed 002, section 3.3.4. Wheel states → body
//! twist (eq. 3.3, 3.5) → pose by exact-arc integration, and the `/odom` + `/tf` messages.
//! No DDS and no clock here: time enters as `dt` seconds, or as the stamps of the
//! `JointState` messages (diff_drive_controller's `Odometry` class pattern).
//!
//! The node is [`node::OdomNode`] (the node contract, `pioneer_node::NodeCore`): per
//! `/wheel_states` message it calls [`OdometryNode::on_wheel_states`] and gives what it
//! returns (`/odom`, and `/tf` when `enable_odom_tf`).

mod kinematics;
pub mod node;
mod params;

pub use kinematics::{
    EXACT_ARC_MIN_DTHETA_RAD, Pose2, integrate_arc, twist_from_wheels, wheels_from_twist,
    wrap_angle,
};
pub use params::{DESCRIPTIONS, IntegrateFrom, ParamError, Params};

use msgs::{
    Covariance, Header, JointState, Odometry, Point, Pose, PoseWithCovariance, Quaternion,
    SetMapRequest, TfMessage, Time, Transform, TransformStamped, Twist, TwistWithCovariance,
    Vector3,
};

/// Errors of the odometry core. Each leaves the estimate unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdomError {
    /// A wheel reading is NaN or infinite.
    #[error("wheel reading is not finite (left {left}, right {right})")]
    NotFinite {
        /// Left reading.
        left: f64,
        /// Right reading.
        right: f64,
    },
    /// `dt` is not a positive finite number of seconds.
    #[error(
        "time step {dt_s} s is not a step (stamps going backwards, repeated or jumping ahead?)"
    )]
    BadTimeStep {
        /// The offending step [s].
        dt_s: f64,
    },
    /// A JointState without one of the configured wheel joints.
    #[error("JointState has no joint `{joint}` with a {field}")]
    MissingJoint {
        /// The joint name looked for.
        joint: String,
        /// `position` or `velocity`.
        field: &'static str,
    },
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// Differential-drive odometry state, in the `odom` frame.
#[derive(Clone, Debug)]
pub struct DiffDriveOdometry {
    wheel_radius_m: f64,
    wheel_separation_m: f64,
    pose: Pose2,
    /// Last estimated forward velocity [m/s].
    linear_mps: f64,
    /// Last estimated yaw rate [rad/s].
    angular_radps: f64,
    /// Wheel positions of the previous update [rad], `None` before the first.
    last_wheel_pos_rad: Option<(f64, f64)>,
}

impl DiffDriveOdometry {
    /// Odometry at the origin of `odom` for wheels of radius `wheel_radius_m`,
    /// `wheel_separation_m` apart.
    pub fn new(wheel_radius_m: f64, wheel_separation_m: f64) -> Result<Self, OdomError> {
        Params {
            wheel_radius_m,
            wheel_separation_m,
            ..Params::default()
        }
        .validate()?;
        Ok(DiffDriveOdometry {
            wheel_radius_m,
            wheel_separation_m,
            pose: Pose2::default(),
            linear_mps: 0.0,
            angular_radps: 0.0,
            last_wheel_pos_rad: None,
        })
    }

    /// Puts the estimate at `pose` with zero twist; the next position update re-initialises
    /// the encoder reference (so a jump of the encoders across a reset is not integrated).
    pub fn reset(&mut self, pose: Pose2) {
        self.pose = pose;
        self.linear_mps = 0.0;
        self.angular_radps = 0.0;
        self.last_wheel_pos_rad = None;
    }

    /// Estimated pose in `odom`.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Estimated body twist: (V_x [m/s], ω [rad/s]).
    pub fn twist(&self) -> (f64, f64) {
        (self.linear_mps, self.angular_radps)
    }

    /// Integrates wheel angular velocities [rad/s] held for `dt_s` seconds
    /// (diff_drive_controller's `update_from_vel`).
    pub fn update_from_velocities(
        &mut self,
        left_radps: f64,
        right_radps: f64,
        dt_s: f64,
    ) -> Result<(), OdomError> {
        check(left_radps, right_radps, dt_s)?;
        // seed 002, eq. 3.3 and 3.5.
        let (v, w) = twist_from_wheels(
            left_radps,
            right_radps,
            self.wheel_radius_m,
            self.wheel_separation_m,
        );
        self.pose = integrate_arc(self.pose, v * dt_s, w * dt_s);
        self.linear_mps = v;
        self.angular_radps = w;
        Ok(())
    }

    /// Integrates the change of the wheel positions [rad] since the previous call, which was
    /// `dt_s` seconds earlier. The first call only stores the reference and reports zero
    /// twist. Encoder quantisation does not accumulate this way: the sum of the deltas is the
    /// total count, whatever the sampling.
    pub fn update_from_positions(
        &mut self,
        left_rad: f64,
        right_rad: f64,
        dt_s: f64,
    ) -> Result<(), OdomError> {
        check(left_rad, right_rad, dt_s)?;
        let Some((l0, r0)) = self.last_wheel_pos_rad.replace((left_rad, right_rad)) else {
            return Ok(());
        };
        let (dl, dr) = (left_rad - l0, right_rad - r0);
        // Same formulas as for velocities, on angles: ds = (Δφ_r + Δφ_l) R / 2,
        // Δθ = (Δφ_r − Δφ_l) R / L (eq. 3.3, 3.5 integrated over the step).
        let (ds, dtheta) = twist_from_wheels(dl, dr, self.wheel_radius_m, self.wheel_separation_m);
        self.pose = integrate_arc(self.pose, ds, dtheta);
        self.linear_mps = ds / dt_s;
        self.angular_radps = dtheta / dt_s;
        Ok(())
    }
}

fn check(left: f64, right: f64, dt_s: f64) -> Result<(), OdomError> {
    if !(left.is_finite() && right.is_finite()) {
        return Err(OdomError::NotFinite { left, right });
    }
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(OdomError::BadTimeStep { dt_s });
    }
    Ok(())
}

/// Left and right readings picked out of a `JointState` by joint name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelReadings {
    /// (left, right) [rad] or [rad/s].
    pub left: f64,
    /// Right wheel.
    pub right: f64,
}

/// The named joints' positions (`velocity = false`) or velocities (`true`).
pub fn wheel_readings(
    msg: &JointState,
    left_joint: &str,
    right_joint: &str,
    velocity: bool,
) -> Result<WheelReadings, OdomError> {
    let (values, field) = if velocity {
        (&msg.velocity, "velocity")
    } else {
        (&msg.position, "position")
    };
    let find = |joint: &str| {
        msg.name
            .iter()
            .position(|n| n == joint)
            .and_then(|i| values.get(i).copied())
            .ok_or_else(|| OdomError::MissingJoint {
                joint: joint.to_owned(),
                field,
            })
    };
    Ok(WheelReadings {
        left: find(left_joint)?,
        right: find(right_joint)?,
    })
}

/// Integrating wheel *velocities*, consecutive stamps further apart than this [s] are not one
/// step: a far-future stamp would otherwise move the robot by v·10⁶ s. (Positions are
/// absolute, so integrating them needs no such bound.)
pub const MAX_VELOCITY_STEP_S: f64 = 1.0;

/// The node's core: params, odometry state and the stamp of the last wheel state.
#[derive(Clone, Debug)]
pub struct OdometryNode {
    params: Params,
    odom: DiffDriveOdometry,
    last_stamp: Option<Time>,
    /// The stamp of the last refused wheel state: if the next one follows it as a step, the
    /// stamps have restarted (a far-future outlier was accepted before, or the publisher's
    /// clock jumped back) and odometry follows the new time line instead of refusing it for
    /// good.
    refused_stamp: Option<Time>,
}

impl OdometryNode {
    /// A node with validated `params`, at the origin of `odom`.
    pub fn new(params: Params) -> Result<Self, OdomError> {
        params.validate()?;
        let odom = DiffDriveOdometry::new(params.wheel_radius_m, params.wheel_separation_m)?;
        Ok(OdometryNode {
            params,
            odom,
            last_stamp: None,
            refused_stamp: None,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The odometry state.
    pub fn odometry(&self) -> &DiffDriveOdometry {
        &self.odom
    }

    /// Back to the origin of `odom` (e.g. after `/sim/reset`).
    pub fn reset(&mut self) {
        self.reset_to(Pose2::default());
    }

    /// The estimate re-seeded at `pose` in `odom` (e.g. after `/sim/set_pose`: with the
    /// identity `map → odom`, the pose the sim was given). As [`OdometryNode::reset`], the
    /// next `/wheel_states` is the new encoder reference.
    pub fn reset_to(&mut self, pose: Pose2) {
        self.odom.reset(Pose2 {
            yaw_rad: wrap_angle(pose.yaw_rad),
            ..pose
        });
        self.last_stamp = None;
        self.refused_stamp = None;
    }

    /// Whether `dt_s` is one integration step (`dt > 0`, and at most
    /// [`MAX_VELOCITY_STEP_S`] when integrating velocities).
    fn is_step(&self, dt_s: f64) -> bool {
        let by_velocity = self.params.integrate_from == IntegrateFrom::Velocity;
        dt_s.is_finite() && dt_s > 0.0 && (!by_velocity || dt_s <= MAX_VELOCITY_STEP_S)
    }

    /// One `/wheel_states` message → the `/odom` message and, if `enable_odom_tf`, the
    /// `/tf` message, both stamped with the wheel states' stamp. `dt` is the difference of
    /// consecutive stamps. The first message only initialises (and is published at rest).
    pub fn on_wheel_states(
        &mut self,
        msg: &JointState,
    ) -> Result<(Odometry, Option<TfMessage>), OdomError> {
        let p = &self.params;
        let stamp = msg.header.stamp;
        let by_velocity = p.integrate_from == IntegrateFrom::Velocity;
        let w = wheel_readings(msg, &p.left_wheel_joint, &p.right_wheel_joint, by_velocity)?;
        match self.last_stamp {
            None => {
                if !by_velocity {
                    // Stores the encoder reference; dt is irrelevant on the first call.
                    self.odom.update_from_positions(w.left, w.right, 1.0)?;
                }
            }
            Some(prev) => {
                let since = |t: Time| (stamp.to_nanos() - t.to_nanos()) as f64 * 1e-9;
                let mut dt_s = since(prev);
                if !self.is_step(dt_s) {
                    // Not a step from the last accepted stamp. If it is one from the last
                    // refused stamp, the time line restarted there: follow it.
                    match self.refused_stamp.replace(stamp) {
                        Some(r) if self.is_step(since(r)) => dt_s = since(r),
                        _ => return Err(OdomError::BadTimeStep { dt_s }),
                    }
                }
                if by_velocity {
                    self.odom.update_from_velocities(w.left, w.right, dt_s)?;
                } else {
                    self.odom.update_from_positions(w.left, w.right, dt_s)?;
                }
            }
        }
        self.refused_stamp = None;
        self.last_stamp = Some(stamp);
        let tf = self.params.enable_odom_tf.then(|| TfMessage {
            transforms: vec![transform_msg(&self.odom, &self.params, stamp)],
        });
        Ok((odometry_msg(&self.odom, &self.params, stamp), tf))
    }
}

/// Why a set-pose request is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetPoseError {
    #[error(
        "the request carries a {width} x {height} map: odometry has no map, send an empty one with the pose"
    )]
    Map { width: u32, height: u32 },
    #[error("initial_pose is in frame '{got}': give it in '{want}'")]
    Frame { got: String, want: String },
    #[error("pose ({x_m}, {y_m}) yaw {yaw_rad} is not finite")]
    NotFinite { x_m: f64, y_m: f64, yaw_rad: f64 },
}

/// The planar pose a set-pose call (nav_msgs/srv/SetMap: the sim's `/sim/set_pose`, this
/// node's `~/set_pose`) asks for: `initial_pose` in `frame_id` (an empty frame id is taken
/// as it), x, y and the yaw of the orientation; the covariance is ignored. Odometry has no
/// map, so here `map` must be empty (rclpy's default `SetMap.Request()` is); the sim takes
/// a map ([`pose_of_set_pose`] is the pose part alone). NaN or ±inf is refused here; the
/// sim also refuses poses outside or in a wall.
pub fn pose_from_set_pose(req: &SetMapRequest, frame_id: &str) -> Result<Pose2, SetPoseError> {
    let m = &req.map;
    if m.info.width != 0 || m.info.height != 0 || !m.data.is_empty() {
        return Err(SetPoseError::Map {
            width: m.info.width,
            height: m.info.height,
        });
    }
    pose_of_set_pose(req, frame_id)
}

/// The pose of a set-pose request, whatever its `map` (see [`pose_from_set_pose`]).
pub fn pose_of_set_pose(req: &SetMapRequest, frame_id: &str) -> Result<Pose2, SetPoseError> {
    let got = &req.initial_pose.header.frame_id;
    if !got.is_empty() && got != frame_id {
        return Err(SetPoseError::Frame {
            got: got.clone(),
            want: frame_id.to_owned(),
        });
    }
    let p = &req.initial_pose.pose.pose;
    let pose = Pose2 {
        x_m: p.position.x,
        y_m: p.position.y,
        yaw_rad: p.orientation.yaw(),
    };
    if !(pose.x_m.is_finite() && pose.y_m.is_finite() && pose.yaw_rad.is_finite()) {
        return Err(SetPoseError::NotFinite {
            x_m: pose.x_m,
            y_m: pose.y_m,
            yaw_rad: pose.yaw_rad,
        });
    }
    Ok(pose)
}

/// nav_msgs/Odometry: pose in `odom_frame_id`, twist in `base_frame_id`, covariances from
/// params.
pub fn odometry_msg(odom: &DiffDriveOdometry, params: &Params, stamp: Time) -> Odometry {
    let pose = odom.pose();
    let (v, w) = odom.twist();
    Odometry {
        header: Header::new(stamp, &params.odom_frame_id),
        child_frame_id: params.base_frame_id.clone(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: pose.x_m,
                    y: pose.y_m,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(pose.yaw_rad),
            },
            covariance: Covariance::diagonal(params.pose_covariance_diagonal),
        },
        twist: TwistWithCovariance {
            twist: Twist::planar(v, w),
            covariance: Covariance::diagonal(params.twist_covariance_diagonal),
        },
    }
}

/// The `/tf` transform `odom_frame_id` → `base_frame_id` of the current estimate.
pub fn transform_msg(odom: &DiffDriveOdometry, params: &Params, stamp: Time) -> TransformStamped {
    let pose = odom.pose();
    TransformStamped {
        header: Header::new(stamp, &params.odom_frame_id),
        child_frame_id: params.base_frame_id.clone(),
        transform: Transform {
            translation: Vector3 {
                x: pose.x_m,
                y: pose.y_m,
                z: 0.0,
            },
            rotation: Quaternion::from_yaw(pose.yaw_rad),
        },
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::f64::consts::PI;

    const R: f64 = 0.0975;
    const L: f64 = 0.33;

    /// Wheel states at `t_s` [s], the readings both positions [rad] and velocities [rad/s].
    pub(crate) fn joint_state(t_s: f64, left: f64, right: f64) -> JointState {
        JointState {
            header: Header::new(Time::from_secs_f64(t_s), ""),
            name: vec!["left_wheel_joint".into(), "right_wheel_joint".into()],
            position: vec![left, right],
            velocity: vec![left, right],
            effort: vec![],
        }
    }

    #[test]
    fn left_one_right_two_takes_the_exact_arc_branch() {
        // Left = 1.0, Right = 2.0 rad/s for 1 s: V = 3 · R / 2 = 0.14625 m/s,
        // ω = R / L = 0.295 454 rad/s. Exact arc: radius V/ω = 1.5 L = 0.495 m,
        // x = 0.495 sin ω, y = 0.495 (1 − cos ω).
        let mut o = DiffDriveOdometry::new(R, L).expect("valid");
        o.update_from_velocities(1.0, 2.0, 1.0).expect("ok");
        let w = R / L;
        let p = o.pose();
        assert!((p.x_m - 1.5 * L * w.sin()).abs() < 1e-12);
        assert!((p.y_m - 1.5 * L * (1.0 - w.cos())).abs() < 1e-12);
        assert!((p.yaw_rad - w).abs() < 1e-12);
        let (v, wz) = o.twist();
        assert!((v - 0.14625).abs() < 1e-12 && (wz - w).abs() < 1e-12);
    }

    #[test]
    fn full_circle_from_velocities_closes_exactly() {
        // Any constant wheel speeds integrate along one arc: 1000 steps covering 2π of
        // heading come back to the start up to rounding.
        let mut o = DiffDriveOdometry::new(R, L).expect("valid");
        let w = R / L; // with (1, 2) rad/s
        let dt = 2.0 * PI / w / 1000.0;
        for _ in 0..1000 {
            o.update_from_velocities(1.0, 2.0, dt).expect("ok");
        }
        let p = o.pose();
        assert!(p.x_m.abs() < 1e-9 && p.y_m.abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn positions_and_velocities_agree_for_constant_wheel_speeds() {
        let mut by_pos = DiffDriveOdometry::new(R, L).expect("valid");
        let mut by_vel = DiffDriveOdometry::new(R, L).expect("valid");
        let (wl, wr, dt) = (3.0, 5.0, 0.01);
        by_pos.update_from_positions(0.0, 0.0, dt).expect("ok");
        for k in 1..=200 {
            let t = k as f64 * dt;
            by_pos
                .update_from_positions(wl * t, wr * t, dt)
                .expect("ok");
            by_vel.update_from_velocities(wl, wr, dt).expect("ok");
        }
        let (a, b) = (by_pos.pose(), by_vel.pose());
        assert!((a.x_m - b.x_m).abs() < 1e-12 && (a.y_m - b.y_m).abs() < 1e-12);
        let (va, wa) = by_pos.twist();
        let (vb, wb) = by_vel.twist();
        assert!((va - vb).abs() < 1e-9 && (wa - wb).abs() < 1e-9);
    }

    #[test]
    fn first_position_update_only_sets_the_reference() {
        // Encoders already at 100 rad when odometry starts: no jump to 9.75 m.
        let mut o = DiffDriveOdometry::new(R, L).expect("valid");
        o.update_from_positions(100.0, 100.0, 0.01).expect("ok");
        assert_eq!(o.pose(), Pose2::default());
        o.update_from_positions(101.0, 101.0, 0.01).expect("ok");
        // One radian on both wheels: ds = R = 0.0975 m straight ahead, V = 9.75 m/s.
        assert!((o.pose().x_m - R).abs() < 1e-12);
        assert!((o.twist().0 - R / 0.01).abs() < 1e-9);
    }

    #[test]
    fn nan_reading_and_nonpositive_dt_are_refused_and_change_nothing() {
        let mut o = DiffDriveOdometry::new(R, L).expect("valid");
        o.update_from_velocities(1.0, 1.0, 1.0).expect("ok");
        let before = o.pose();
        assert!(matches!(
            o.update_from_velocities(f64::NAN, 1.0, 0.1),
            Err(OdomError::NotFinite { .. })
        ));
        assert_eq!(
            o.update_from_positions(1.0, 1.0, 0.0),
            Err(OdomError::BadTimeStep { dt_s: 0.0 })
        );
        assert_eq!(o.pose(), before);
    }

    #[test]
    fn node_uses_stamps_for_dt_and_builds_odom_and_tf() {
        let mut node = OdometryNode::new(Params::default()).expect("valid");
        node.on_wheel_states(&joint_state(1.0, 0.0, 0.0))
            .expect("ok");
        // 0.5 s later both wheels turned 2 rad: ds = 2 R = 0.195 m, V = 0.39 m/s.
        let (odom, tf) = node
            .on_wheel_states(&joint_state(1.5, 2.0, 2.0))
            .expect("ok");
        assert!((odom.pose.pose.position.x - 0.195).abs() < 1e-12);
        assert!((odom.twist.twist.linear.x - 0.39).abs() < 1e-9);
        assert_eq!(odom.header.frame_id, "odom");
        assert_eq!(odom.child_frame_id, "base_link");
        assert_eq!(odom.header.stamp, Time::from_secs_f64(1.5));
        assert_eq!(odom.pose.covariance.0[35], 0.01);
        let tf = tf.expect("enable_odom_tf defaults to true");
        assert_eq!(tf.transforms[0].child_frame_id, "base_link");
        assert!((tf.transforms[0].transform.translation.x - 0.195).abs() < 1e-12);
    }

    #[test]
    fn node_refuses_a_state_without_its_wheels() {
        let mut node = OdometryNode::new(Params::default()).expect("valid");
        let mut msg = joint_state(0.0, 0.0, 0.0);
        msg.name[1] = "caster".into();
        assert_eq!(
            node.on_wheel_states(&msg).map(|_| ()),
            Err(OdomError::MissingJoint {
                joint: "right_wheel_joint".into(),
                field: "position"
            })
        );
    }

    #[test]
    fn one_far_future_stamp_is_refused_and_the_next_good_sample_goes_on() {
        // Integrating velocities: 1 rad/s on both wheels = R m/s forward. Samples at
        // 1.00, 1.01 s; then one stamped 10⁶ s (an rclpy wall-clock stamp, say); then
        // 1.02 s. The outlier is refused, 1.02 integrates from 1.01: x = 2 · 0.01 · R.
        let mut node = OdometryNode::new(Params {
            integrate_from: IntegrateFrom::Velocity,
            ..Params::default()
        })
        .expect("valid");
        node.on_wheel_states(&joint_state(1.0, 1.0, 1.0))
            .expect("ok");
        node.on_wheel_states(&joint_state(1.01, 1.0, 1.0))
            .expect("ok");
        assert!(matches!(
            node.on_wheel_states(&joint_state(1.0e6, 1.0, 1.0)),
            Err(OdomError::BadTimeStep { .. })
        ));
        let (o, _) = node
            .on_wheel_states(&joint_state(1.02, 1.0, 1.0))
            .expect("recovered");
        assert!((o.pose.pose.position.x - 2.0 * 0.01 * R).abs() < 1e-12);
    }

    #[test]
    fn stamps_that_restart_earlier_are_followed_after_one_refused_sample() {
        // Integrating positions (the default): the far-future stamp is a valid (long) step,
        // its positions are absolute. Then the stamps restart at 1.02 s: refused once, and
        // 1.03 s, a step from 1.02 s, is followed; no encoder motion is lost: x = 3 rad · R.
        let mut node = OdometryNode::new(Params::default()).expect("valid");
        node.on_wheel_states(&joint_state(1.0, 0.0, 0.0))
            .expect("ok");
        node.on_wheel_states(&joint_state(1.0e6, 1.0, 1.0))
            .expect("ok");
        assert!(node.on_wheel_states(&joint_state(1.02, 2.0, 2.0)).is_err());
        let (o, _) = node
            .on_wheel_states(&joint_state(1.03, 3.0, 3.0))
            .expect("followed");
        assert!((o.pose.pose.position.x - 3.0 * R).abs() < 1e-12);
        // ... and the stamps go on from there.
        let (o, _) = node
            .on_wheel_states(&joint_state(1.04, 4.0, 4.0))
            .expect("ok");
        assert!((o.pose.pose.position.x - 4.0 * R).abs() < 1e-12);
        assert!((o.twist.twist.linear.x - R / 0.01).abs() < 1e-9);
    }

    #[test]
    fn repeated_stamp_is_refused() {
        let mut node = OdometryNode::new(Params::default()).expect("valid");
        node.on_wheel_states(&joint_state(1.0, 0.0, 0.0))
            .expect("ok");
        assert!(matches!(
            node.on_wheel_states(&joint_state(1.0, 1.0, 1.0)),
            Err(OdomError::BadTimeStep { .. })
        ));
    }
}
