//! The simulated arm: joint velocity control at a fixed step, joint limits, the object and
//! its placement, contacts, reset (seed 001, section 3), and the ROS message builders the
//! `sim` node publishes each tick.

use msgs::{Float64MultiArray, Header, JointState, Point, PointStamped, StringMsg, Time};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::contact::{Contact, ObjectCylinder, classify, link_object_gap_m};
use crate::kinematics::{ArmPose, Link, forward_kinematics};
use crate::params::JOINT_NAMES;
use crate::{ArmError, ArmParams};

/// Frame of `/arm/target` and of every arm position (DESIGN.md, frames).
pub const ARM_FRAME: &str = "arm_base";

/// The arm and its object. A contact stops the arm where it happened (no penetration is
/// simulated) and is held until [`ArmSim::reset`], as an episode of seed 001 ends there.
#[derive(Clone, Debug)]
pub struct ArmSim {
    params: ArmParams,
    joint_positions_rad: [f64; 3],
    joint_velocities_radps: [f64; 3],
    velocity_cmd_radps: [f64; 3],
    object: ObjectCylinder,
    contact: Contact,
    rng: ChaCha8Rng,
}

impl ArmSim {
    /// A validated arm at its reset pose; `seed` drives the object placement.
    pub fn new(params: ArmParams, seed: u64) -> Result<Self, ArmError> {
        params.validate().map_err(ArmError::Params)?;
        let object = ObjectCylinder::at(
            params.object_distance_m,
            params.object_bearing_rad,
            params.object_radius_m,
            params.object_height_m,
        );
        let mut sim = ArmSim {
            params,
            joint_positions_rad: [0.0; 3],
            joint_velocities_radps: [0.0; 3],
            velocity_cmd_radps: [0.0; 3],
            object,
            contact: Contact::None,
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        sim.reset();
        Ok(sim)
    }

    /// Arm back upright and still; the object re-placed at random (`object_randomise`) or
    /// back at its fixed place (`/sim/reset`; seed 001 §3: "re-initialises the joint angles so
    /// that the robot arm stretches upwards, and the object is repositioned").
    pub fn reset(&mut self) {
        self.joint_positions_rad = [0.0; 3];
        self.joint_velocities_radps = [0.0; 3];
        self.velocity_cmd_radps = [0.0; 3];
        let p = &self.params;
        let (distance_m, bearing_rad) = if p.object_randomise {
            (
                self.rng
                    .random_range(p.object_distance_min_m..=p.object_distance_max_m),
                self.rng
                    .random_range(p.object_bearing_min_rad..=p.object_bearing_max_rad),
            )
        } else {
            (p.object_distance_m, p.object_bearing_rad)
        };
        self.object = ObjectCylinder::at(
            distance_m,
            bearing_rad,
            p.object_radius_m,
            p.object_height_m,
        );
        self.contact = classify(&self.params, &self.pose(), &self.object);
    }

    /// Sets the joint velocity command [rad/s], clamped to ±`joint_velocity_limit_radps`; a
    /// non-finite entry commands zero for that joint (a NaN is never driven).
    pub fn set_velocity_command(&mut self, cmd_radps: [f64; 3]) {
        for (j, c) in cmd_radps.iter().enumerate() {
            let limit = self.params.joint_velocity_limit_radps[j];
            self.velocity_cmd_radps[j] = if c.is_finite() {
                c.clamp(-limit, limit)
            } else {
                0.0
            };
        }
    }

    /// Applies a `/arm/joint_velocity_cmd` message: exactly 3 velocities [rad/s].
    pub fn apply_velocity_msg(&mut self, msg: &Float64MultiArray) -> Result<(), ArmError> {
        let cmd = velocities_from_msg(msg)?;
        self.set_velocity_command(cmd);
        Ok(())
    }

    /// Stops all joints (e.g. on a stale command).
    pub fn stop(&mut self) {
        self.velocity_cmd_radps = [0.0; 3];
    }

    /// Integrates the commanded velocities over `dt_s` (exact for constant velocity), stops
    /// a joint at its limit, then checks contacts. Returns the contact after the step.
    pub fn step(&mut self, dt_s: f64) -> Contact {
        if self.contact != Contact::None || !(dt_s.is_finite() && dt_s > 0.0) {
            self.joint_velocities_radps = [0.0; 3];
            return self.contact;
        }
        for j in 0..3 {
            let (lo, hi) = (self.params.joint_min_rad[j], self.params.joint_max_rad[j]);
            let before = self.joint_positions_rad[j];
            let after = (before + self.velocity_cmd_radps[j] * dt_s).clamp(lo, hi);
            self.joint_positions_rad[j] = after;
            self.joint_velocities_radps[j] = (after - before) / dt_s;
        }
        self.contact = classify(&self.params, &self.pose(), &self.object);
        if self.contact != Contact::None {
            self.joint_velocities_radps = [0.0; 3];
        }
        self.contact
    }

    /// The parameters this arm was built with.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }

    /// Joint angles [rad], order base, shoulder, elbow.
    pub fn joint_positions_rad(&self) -> [f64; 3] {
        self.joint_positions_rad
    }

    /// Joint velocities of the last step [rad/s] (0 at a limit or after a contact).
    pub fn joint_velocities_radps(&self) -> [f64; 3] {
        self.joint_velocities_radps
    }

    /// The current (clamped) velocity command [rad/s].
    pub fn velocity_command_radps(&self) -> [f64; 3] {
        self.velocity_cmd_radps
    }

    /// The object.
    pub fn object(&self) -> &ObjectCylinder {
        &self.object
    }

    /// Places the object (e.g. a test or a `/sim/reset` with a chosen placement).
    pub fn set_object(&mut self, object: ObjectCylinder) {
        self.object = object;
        self.contact = classify(&self.params, &self.pose(), &self.object);
    }

    /// The contact held since the last step.
    pub fn contact(&self) -> Contact {
        self.contact
    }

    /// Forward kinematics of the current joint angles.
    pub fn pose(&self) -> ArmPose {
        forward_kinematics(&self.params, &self.joint_positions_rad)
    }

    /// Gap between the gripper box and the object [m] (the draft's
    /// `BoxDistance(gripBBox, propBBox)`; ≤ 0 when touching).
    pub fn gripper_object_distance_m(&self) -> f64 {
        gripper_object_gap_m(&self.params, &self.pose(), &self.object)
    }

    /// `/arm/joint_states` at `stamp`.
    pub fn joint_state_msg(&self, stamp: Time) -> JointState {
        JointState {
            header: Header::new(stamp, ""),
            name: JOINT_NAMES.iter().map(|s| (*s).to_owned()).collect(),
            position: self.joint_positions_rad.to_vec(),
            velocity: self.joint_velocities_radps.to_vec(),
            effort: Vec::new(),
        }
    }

    /// `/arm/target`: the object's centroid in `arm_base` at `stamp`.
    pub fn target_msg(&self, stamp: Time) -> PointStamped {
        let c = self.object.centroid_m();
        PointStamped {
            header: Header::new(stamp, ARM_FRAME),
            point: Point {
                x: c.x,
                y: c.y,
                z: c.z,
            },
        }
    }

    /// `/arm/contact`.
    pub fn contact_msg(&self) -> StringMsg {
        StringMsg {
            data: self.contact.as_str().to_owned(),
        }
    }
}

/// [`ArmSim::gripper_object_distance_m`] from what a node sees: the arm's `pose` (the
/// forward kinematics of `/arm/joint_states`) and `object` (see [`object_of_target`]) [m],
/// ≥ 0.
pub fn gripper_object_gap_m(params: &ArmParams, pose: &ArmPose, object: &ObjectCylinder) -> f64 {
    link_object_gap_m(params, pose, Link::Gripper, object).max(0.0)
}

/// The object whose centroid `/arm/target` carries [m], with the size of `params`.
pub fn object_of_target(params: &ArmParams, centroid_m: [f64; 3]) -> ObjectCylinder {
    ObjectCylinder {
        base_xy_m: nalgebra::Vector2::new(centroid_m[0], centroid_m[1]),
        radius_m: params.object_radius_m,
        height_m: params.object_height_m,
    }
}

/// The 3 joint velocities of a `/arm/joint_velocity_cmd` message [rad/s].
pub fn velocities_from_msg(msg: &Float64MultiArray) -> Result<[f64; 3], ArmError> {
    let start = usize::try_from(msg.layout.data_offset).unwrap_or(usize::MAX);
    let data = msg.data.get(start..).unwrap_or(&[]);
    match data {
        [b, s, e] => Ok([*b, *s, *e]),
        _ => Err(ArmError::Message {
            topic: "/arm/joint_velocity_cmd",
            reason: format!(
                "expected 3 joint velocities [base, shoulder, elbow] rad/s, got {}",
                data.len()
            ),
        }),
    }
}

/// The `/arm/joint_velocity_cmd` message for `cmd_radps`.
pub fn velocity_msg(cmd_radps: [f64; 3]) -> Float64MultiArray {
    Float64MultiArray::vector("joint_velocity_radps", cmd_radps.to_vec())
}

/// Joint angles [rad] from a `/arm/joint_states` message, matched by name (any order).
pub fn positions_from_joint_state(msg: &JointState) -> Result<[f64; 3], ArmError> {
    let mut out = [0.0; 3];
    for (j, name) in JOINT_NAMES.iter().enumerate() {
        let i = msg
            .name
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| ArmError::Message {
                topic: "/arm/joint_states",
                reason: format!("no joint named {name}"),
            })?;
        out[j] = *msg.position.get(i).ok_or_else(|| ArmError::Message {
            topic: "/arm/joint_states",
            reason: format!("no position for {name}"),
        })?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sim() -> ArmSim {
        ArmSim::new(ArmParams::default(), 1).unwrap()
    }

    #[test]
    fn velocity_command_is_clamped_to_the_limits() {
        let mut s = sim();
        s.set_velocity_command([5.0, -5.0, 0.7]);
        assert_eq!(s.velocity_command_radps(), [1.5, -1.5, 0.7]);
        s.set_velocity_command([f64::NAN, f64::INFINITY, -0.2]);
        assert_eq!(s.velocity_command_radps(), [0.0, 0.0, -0.2]);
    }

    #[test]
    fn integration_and_joint_limits() {
        let mut s = sim();
        s.set_object(ObjectCylinder::at(0.7, std::f64::consts::PI, 0.04, 0.15));
        // base: 1 rad/s for 0.1 s → 0.1 rad, exact for constant velocity
        s.set_velocity_command([1.0, 0.0, 0.0]);
        s.step(0.1);
        assert!((s.joint_positions_rad()[0] - 0.1).abs() < 1e-12);
        assert!((s.joint_velocities_radps()[0] - 1.0).abs() < 1e-12);
        // elbow against its 2.5 rad limit: 1.5 rad/s × 2 s would be 3 rad; stops at 2.5,
        // and the reported velocity drops to 0 once at the limit.
        s.set_velocity_command([0.0, 0.0, 1.5]);
        for _ in 0..20 {
            s.step(0.1);
        }
        assert_eq!(s.joint_positions_rad()[2], 2.5);
        assert_eq!(s.joint_velocities_radps()[2], 0.0);
    }

    #[test]
    fn contact_stops_the_arm_until_reset_puts_it_upright() {
        let mut s = sim();
        s.set_velocity_command([0.0, 1.5, 0.0]);
        let mut contact = Contact::None;
        for _ in 0..200 {
            contact = s.step(0.01);
            if contact != Contact::None {
                break;
            }
        }
        assert_ne!(
            contact,
            Contact::None,
            "swinging down must touch object or ground"
        );
        let held = s.joint_positions_rad();
        s.step(0.01);
        assert_eq!(s.joint_positions_rad(), held);
        assert_eq!(s.contact(), contact);
        s.reset();
        assert_eq!(s.joint_positions_rad(), [0.0; 3]);
        assert_eq!(s.velocity_command_radps(), [0.0; 3]);
        assert_eq!(s.contact(), Contact::None);
        assert_eq!(s.contact_msg().data, "none");
    }

    #[test]
    fn reset_replaces_the_object_within_the_range_or_back_to_fixed() {
        let mut s = sim();
        let p = ArmParams::default();
        let mut distances = Vec::new();
        for _ in 0..50 {
            s.reset();
            let d = s.object().base_xy_m.norm();
            assert!(d >= p.object_distance_min_m - 1e-12 && d <= p.object_distance_max_m + 1e-12);
            distances.push(d);
        }
        assert!(distances.windows(2).any(|w| w[0] != w[1]));
        let fixed = ArmParams {
            object_randomise: false,
            ..ArmParams::default()
        };
        let mut s = ArmSim::new(fixed.clone(), 1).unwrap();
        s.set_object(ObjectCylinder::at(0.33, 0.0, 0.04, 0.15));
        s.reset();
        assert!((s.object().base_xy_m.x - fixed.object_distance_m).abs() < 1e-12);
    }

    #[test]
    fn same_seed_same_placements() {
        let mut a = sim();
        let mut b = sim();
        for _ in 0..10 {
            a.reset();
            b.reset();
            assert_eq!(a.object(), b.object());
        }
    }

    #[test]
    fn messages_follow_design() {
        let s = sim();
        let js = s.joint_state_msg(Time::from_secs_f64(1.5));
        assert_eq!(js.name, ["base_joint", "shoulder_joint", "elbow_joint"]);
        assert_eq!(js.position.len(), 3);
        assert_eq!(positions_from_joint_state(&js).unwrap(), [0.0; 3]);
        let t = s.target_msg(Time::default());
        assert_eq!(t.header.frame_id, "arm_base");
        assert!((t.point.z - 0.075).abs() < 1e-12);
        assert_eq!(
            velocities_from_msg(&velocity_msg([1.0, 2.0, 3.0])).unwrap(),
            [1.0, 2.0, 3.0]
        );
        let bad = Float64MultiArray::vector("x", vec![1.0, 2.0]);
        assert!(
            velocities_from_msg(&bad)
                .unwrap_err()
                .to_string()
                .contains("got 2")
        );
    }
}
