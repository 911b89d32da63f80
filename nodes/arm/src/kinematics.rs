//! Forward kinematics of the 3-DOF arm (seed 001, section 3: base, shoulder and elbow revolute
//! joints), in the `arm_base` frame: origin on the ground at the base axis, z up, x forward
//! (REP 103).
//!
//! Conventions (all angles 0 = arm stretched straight up, the reset pose of seed 001 §3):
//! - base joint q0: yaw about z, counter-clockwise positive;
//! - shoulder joint q1: pitch about the yawed y axis; positive tilts the arm forward (towards
//!   +x at q0 = 0) and down;
//! - elbow joint q2: pitch of the forearm relative to the upper arm, same sense as q1.
//!
//! The chain is `Rz(q0) · T(0,0,h) · Ry(q1) · T(0,0,l1) · Ry(q2) · T(0,0,l2) · T(0,0,lg)`; the
//! gripper continues the forearm's direction.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::ArmParams;

/// Positions of the joint axes and link ends in `arm_base` [m].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmPose {
    /// Shoulder axis (top of the base column).
    pub shoulder_m: Point3<f64>,
    /// Elbow axis (end of the upper arm).
    pub elbow_m: Point3<f64>,
    /// Wrist: end of the forearm, root of the gripper.
    pub wrist_m: Point3<f64>,
    /// Gripper tip.
    pub gripper_tip_m: Point3<f64>,
}

/// The arm's links as segments, for contact checks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Link {
    /// Shoulder → elbow.
    UpperArm,
    /// Elbow → wrist.
    Forearm,
    /// Wrist → tip (the gripper box).
    Gripper,
}

impl ArmPose {
    /// The two end points of `link`.
    pub fn segment(&self, link: Link) -> (Point3<f64>, Point3<f64>) {
        match link {
            Link::UpperArm => (self.shoulder_m, self.elbow_m),
            Link::Forearm => (self.elbow_m, self.wrist_m),
            Link::Gripper => (self.wrist_m, self.gripper_tip_m),
        }
    }
}

fn along_z(length_m: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, length_m),
        UnitQuaternion::identity(),
    )
}

fn pitch(angle_rad: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle_rad),
    )
}

/// Forward kinematics for joint angles `q_rad` = [base, shoulder, elbow].
pub fn forward_kinematics(params: &ArmParams, q_rad: &[f64; 3]) -> ArmPose {
    let yaw = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q_rad[0]),
    );
    let shoulder = yaw * along_z(params.base_height_m) * pitch(q_rad[1]);
    let elbow = shoulder * along_z(params.upper_arm_length_m) * pitch(q_rad[2]);
    let origin = Point3::origin();
    ArmPose {
        shoulder_m: shoulder * origin,
        elbow_m: elbow * origin,
        wrist_m: elbow * Point3::new(0.0, 0.0, params.forearm_length_m),
        gripper_tip_m: elbow
            * Point3::new(0.0, 0.0, params.forearm_length_m + params.gripper_length_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: Point3<f64>, b: [f64; 3]) {
        let d = (a - Point3::new(b[0], b[1], b[2])).norm();
        assert!(d < 1e-12, "{a:?} vs {b:?}");
    }

    #[test]
    fn upright_pose_stacks_the_links_on_z() {
        // h = 0.25, l1 = 0.35, l2 = 0.30, lg = 0.10 (defaults): every point on the z axis at the
        // cumulative heights 0.25, 0.60, 0.90, 1.00.
        let p = forward_kinematics(&ArmParams::default(), &[0.0, 0.0, 0.0]);
        close(p.shoulder_m, [0.0, 0.0, 0.25]);
        close(p.elbow_m, [0.0, 0.0, 0.60]);
        close(p.wrist_m, [0.0, 0.0, 0.90]);
        close(p.gripper_tip_m, [0.0, 0.0, 1.00]);
    }

    #[test]
    fn shoulder_horizontal_points_the_arm_along_x() {
        // q1 = π/2: Ry(π/2) maps z to +x, so the arm lies horizontally at the shoulder height
        // 0.25: elbow at x = 0.35, wrist at 0.65, tip at 0.75.
        let p = forward_kinematics(&ArmParams::default(), &[0.0, FRAC_PI_2, 0.0]);
        close(p.elbow_m, [0.35, 0.0, 0.25]);
        close(p.wrist_m, [0.65, 0.0, 0.25]);
        close(p.gripper_tip_m, [0.75, 0.0, 0.25]);
    }

    #[test]
    fn elbow_right_angle_points_forearm_down() {
        // q1 = π/2 (upper arm along +x), q2 = π/2 (forearm turned another quarter: along −z):
        // elbow (0.35, 0, 0.25), wrist 0.30 below it at z = −0.05, tip at z = −0.15.
        let p = forward_kinematics(&ArmParams::default(), &[0.0, FRAC_PI_2, FRAC_PI_2]);
        close(p.elbow_m, [0.35, 0.0, 0.25]);
        close(p.wrist_m, [0.35, 0.0, -0.05]);
        close(p.gripper_tip_m, [0.35, 0.0, -0.15]);
    }

    #[test]
    fn base_yaw_rotates_the_plane_of_the_arm() {
        // q0 = π/2 turns +x into +y; q1 = π/6: elbow = shoulder + 0.35 (sin 30°, cos 30°) in
        // the (y, z) plane = (0, 0.175, 0.25 + 0.30311); q2 = −π/6 straightens the forearm to
        // vertical: wrist = elbow + (0, 0, 0.30).
        let p = forward_kinematics(
            &ArmParams::default(),
            &[FRAC_PI_2, FRAC_PI_2 / 3.0, -FRAC_PI_2 / 3.0],
        );
        let c30 = 0.35 * (3.0_f64).sqrt() / 2.0;
        close(p.elbow_m, [0.0, 0.175, 0.25 + c30]);
        close(p.wrist_m, [0.0, 0.175, 0.55 + c30]);
        close(p.gripper_tip_m, [0.0, 0.175, 0.65 + c30]);
    }
}
