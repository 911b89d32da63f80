//! Contacts of seed 001, section 4: a link or the gripper with the cylindrical object (the
//! good collision), any part of the arm with the ground (the bad one; the draft's listing
//! tests `gripBBox.min.z < groundContact`).
//!
//! Links are capsules (segment + radius); the object is a solid upright cylinder standing on
//! the ground. The distance from a point to a convex solid is convex along a segment, so a
//! golden-section search gives the segment–cylinder distance to well below a micrometre.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Point3, Vector2};

use crate::kinematics::{ArmPose, Link};
use crate::{ArmError, ArmParams};

/// The contact state as reported on `/arm/contact` (DESIGN.md, topics table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Contact {
    /// Touching nothing.
    None,
    /// Some part of the arm is below the ground threshold.
    Ground,
    /// The upper arm or the forearm touches the object (the gripper does not).
    ObjectLink,
    /// The gripper touches the object.
    ObjectGripper,
}

impl Contact {
    /// The `/arm/contact` string.
    pub fn as_str(self) -> &'static str {
        match self {
            Contact::None => "none",
            Contact::Ground => "ground",
            Contact::ObjectLink => "object:link",
            Contact::ObjectGripper => "object:gripper",
        }
    }

    /// True for either object contact.
    pub fn is_object(self) -> bool {
        matches!(self, Contact::ObjectLink | Contact::ObjectGripper)
    }
}

impl fmt::Display for Contact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Contact {
    type Err = ArmError;
    fn from_str(s: &str) -> Result<Self, ArmError> {
        match s {
            "none" => Ok(Contact::None),
            "ground" => Ok(Contact::Ground),
            "object:link" => Ok(Contact::ObjectLink),
            "object:gripper" => Ok(Contact::ObjectGripper),
            _ => Err(ArmError::Message {
                topic: "/arm/contact",
                reason: format!("expected none, ground, object:link or object:gripper, got {s:?}"),
            }),
        }
    }
}

/// The upright cylindrical object standing on the ground, in `arm_base`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectCylinder {
    /// Centre of the cylinder's axis on the ground (x, y) [m].
    pub base_xy_m: Vector2<f64>,
    /// Radius [m].
    pub radius_m: f64,
    /// Height above the ground [m].
    pub height_m: f64,
}

impl ObjectCylinder {
    /// Places the object at `distance_m` from the base axis on `bearing_rad` (from x, ccw).
    pub fn at(distance_m: f64, bearing_rad: f64, radius_m: f64, height_m: f64) -> Self {
        ObjectCylinder {
            base_xy_m: Vector2::new(
                distance_m * bearing_rad.cos(),
                distance_m * bearing_rad.sin(),
            ),
            radius_m,
            height_m,
        }
    }

    /// Centroid (published on `/arm/target`) [m].
    pub fn centroid_m(&self) -> Point3<f64> {
        Point3::new(self.base_xy_m.x, self.base_xy_m.y, self.height_m / 2.0)
    }

    /// Euclidean distance from `p` to the solid cylinder (0 inside) [m].
    pub fn point_distance_m(&self, p: &Point3<f64>) -> f64 {
        let radial = ((p.coords.xy() - self.base_xy_m).norm() - self.radius_m).max(0.0);
        let axial = (-p.z).max(p.z - self.height_m).max(0.0);
        radial.hypot(axial)
    }

    /// Distance from segment `a`–`b` to the solid cylinder [m] (golden-section search on the
    /// convex distance along the segment; exact to < 1e-7 of the segment length).
    pub fn segment_distance_m(&self, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
        const INV_PHI: f64 = 0.618_033_988_749_894_8;
        let at = |t: f64| self.point_distance_m(&(a + (b - a) * t));
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let mut best = at(0.0).min(at(1.0));
        let mut c = hi - (hi - lo) * INV_PHI;
        let mut d = lo + (hi - lo) * INV_PHI;
        let (mut fc, mut fd) = (at(c), at(d));
        for _ in 0..36 {
            if fc <= fd {
                hi = d;
                d = c;
                fd = fc;
                c = hi - (hi - lo) * INV_PHI;
                fc = at(c);
            } else {
                lo = c;
                c = d;
                fc = fd;
                d = lo + (hi - lo) * INV_PHI;
                fd = at(d);
            }
            best = best.min(fc).min(fd);
            if best == 0.0 {
                break;
            }
        }
        best
    }
}

/// True if the capsule `link` (radius `radius_m`) certainly does not touch the object: the
/// midpoint's distance minus half the segment length is a lower bound of the segment's
/// distance (the distance is 1-Lipschitz), so most far links skip the exact search.
fn clearly_apart(object: &ObjectCylinder, a: &Point3<f64>, b: &Point3<f64>, radius_m: f64) -> bool {
    let mid = nalgebra::center(a, b);
    object.point_distance_m(&mid) - (b - a).norm() / 2.0 > radius_m
}

fn touches(params: &ArmParams, pose: &ArmPose, link: Link, object: &ObjectCylinder) -> bool {
    let (a, b) = pose.segment(link);
    let radius = link_radius(params, link);
    !clearly_apart(object, &a, &b, radius) && object.segment_distance_m(&a, &b) <= radius
}

fn link_radius(params: &ArmParams, link: Link) -> f64 {
    match link {
        Link::Gripper => params.gripper_half_width_m,
        Link::UpperArm | Link::Forearm => params.link_radius_m,
    }
}

/// Surface gap between a capsule `link` of `pose` and the object [m] (≤ 0 = touching).
pub fn link_object_gap_m(
    params: &ArmParams,
    pose: &ArmPose,
    link: Link,
    object: &ObjectCylinder,
) -> f64 {
    let (a, b) = pose.segment(link);
    object.segment_distance_m(&a, &b) - link_radius(params, link)
}

/// Lowest point of any moving part of the arm (capsule bottoms; the gripper's is the draft's
/// `gripBBox.min.z`) [m].
pub fn lowest_point_z_m(params: &ArmParams, pose: &ArmPose) -> f64 {
    let links = (pose.elbow_m.z.min(pose.wrist_m.z)) - params.link_radius_m;
    let gripper = pose.wrist_m.z.min(pose.gripper_tip_m.z) - params.gripper_half_width_m;
    links.min(gripper)
}

/// The contact of `pose` with the ground and `object`.
///
/// Ground is checked first, as the draft's `OnUpdate` does (seed 001, section 4 listing):
/// an arm that touches the object while in ground contact has lost. The gripper wins over a
/// link that touches at the same time.
pub fn classify(params: &ArmParams, pose: &ArmPose, object: &ObjectCylinder) -> Contact {
    // seed 001 §4: `if (gripBBox.min.z < groundContact)` → ground contact, applied to every
    // part of the arm.
    if lowest_point_z_m(params, pose) < params.ground_contact_m {
        return Contact::Ground;
    }
    if touches(params, pose, Link::Gripper, object) {
        return Contact::ObjectGripper;
    }
    if touches(params, pose, Link::Forearm, object) || touches(params, pose, Link::UpperArm, object)
    {
        return Contact::ObjectLink;
    }
    Contact::None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::forward_kinematics;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn contact_strings_round_trip() {
        for c in [
            Contact::None,
            Contact::Ground,
            Contact::ObjectLink,
            Contact::ObjectGripper,
        ] {
            assert_eq!(c.as_str().parse::<Contact>().unwrap(), c);
        }
        assert!("object".parse::<Contact>().is_err());
    }

    #[test]
    fn point_distance_to_cylinder() {
        let o = ObjectCylinder::at(0.5, 0.0, 0.04, 0.15);
        // beside the wall at mid height: radial only
        assert!((o.point_distance_m(&Point3::new(0.4, 0.0, 0.1)) - 0.06).abs() < 1e-12);
        // above the top: axial only
        assert!((o.point_distance_m(&Point3::new(0.5, 0.0, 0.25)) - 0.10).abs() < 1e-12);
        // off the top edge: 3-4-5 triangle (0.03 radially, 0.04 up)
        assert!((o.point_distance_m(&Point3::new(0.57, 0.0, 0.19)) - 0.05).abs() < 1e-12);
        assert_eq!(o.point_distance_m(&Point3::new(0.5, 0.01, 0.1)), 0.0);
    }

    #[test]
    fn segment_distance_finds_the_interior_minimum() {
        let o = ObjectCylinder::at(0.5, 0.0, 0.04, 0.15);
        // a horizontal segment passing 0.1 above the top, ends far away on both sides
        let d = o.segment_distance_m(&Point3::new(0.0, 0.0, 0.25), &Point3::new(1.0, 0.0, 0.25));
        assert!((d - 0.10).abs() < 1e-9, "{d}");
    }

    /// The default arm on a base column of height `h` [m].
    fn params_with_base(h: f64) -> ArmParams {
        ArmParams {
            base_height_m: h,
            ..ArmParams::default()
        }
    }

    #[test]
    fn ground_contact_at_the_threshold() {
        // Shoulder horizontal: arm along x at z = h; lowest point = h − gripper_half_width
        // (gripper capsule, 0.03) and h − link_radius (0.03). Ground threshold 0.05: so
        // h = 0.08 is exactly at the threshold (not below: no contact); h = 0.08 − 1e-6 is in.
        let q = [0.0, FRAC_PI_2, 0.0];
        let object_far = ObjectCylinder::at(0.5, FRAC_PI_2, 0.04, 0.15); // off to the side
        let outside = params_with_base(0.08 + 1e-6);
        let pose = forward_kinematics(&outside, &q);
        assert_eq!(classify(&outside, &pose, &object_far), Contact::None);
        let inside = params_with_base(0.08 - 1e-6);
        let pose = forward_kinematics(&inside, &q);
        assert_eq!(classify(&inside, &pose, &object_far), Contact::Ground);
    }

    #[test]
    fn gripper_and_link_contact_at_the_boundary() {
        // Arm horizontal along x at z = 0.25 (q1 = π/2): gripper tip at x = 0.75. Object
        // radius 0.04 placed with its wall just beyond the tip capsule's end cap (radius 0.03):
        // touching when the axis is at 0.75 + 0.03 + 0.04 = 0.82 and the cylinder is tall
        // enough to reach z = 0.25. Height 0.3 so the side wall faces the tip.
        let p = ArmParams::default();
        let pose = forward_kinematics(&p, &[0.0, FRAC_PI_2, 0.0]);
        let touch = 0.75 + 0.03 + 0.04;
        let just_in = ObjectCylinder::at(touch - 1e-6, 0.0, 0.04, 0.3);
        let just_out = ObjectCylinder::at(touch + 1e-6, 0.0, 0.04, 0.3);
        assert_eq!(classify(&p, &pose, &just_in), Contact::ObjectGripper);
        assert_eq!(classify(&p, &pose, &just_out), Contact::None);

        // Object beneath the upper arm: arm at z = 0.25, link radius 0.03, so a cylinder under
        // the elbow (x = 0.2, away from the gripper) touches when its top is at 0.22.
        let under_in = ObjectCylinder::at(0.2, 0.0, 0.04, 0.22 + 1e-6);
        let under_out = ObjectCylinder::at(0.2, 0.0, 0.04, 0.22 - 1e-6);
        assert_eq!(classify(&p, &pose, &under_in), Contact::ObjectLink);
        assert_eq!(classify(&p, &pose, &under_out), Contact::None);
    }

    #[test]
    fn ground_is_checked_before_the_object() {
        let p = params_with_base(0.06);
        let pose = forward_kinematics(&p, &[0.0, FRAC_PI_2, 0.0]);
        let o = ObjectCylinder::at(0.5, 0.0, 0.04, 0.15);
        assert_eq!(classify(&p, &pose, &o), Contact::Ground);
    }
}
