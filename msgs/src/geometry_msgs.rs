//! geometry_msgs: points, vectors, poses, twists and transforms.

use serde::{Deserialize, Serialize};

use crate::schema::ros_msg;
use crate::{Covariance, Header};

/// geometry_msgs/msg/Vector3.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Vector3 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}
ros_msg!(
    Vector3,
    "geometry_msgs",
    "Vector3",
    "float64 x\nfloat64 y\nfloat64 z\n",
    []
);

/// geometry_msgs/msg/Point [m].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Point {
    /// x [m].
    pub x: f64,
    /// y [m].
    pub y: f64,
    /// z [m].
    pub z: f64,
}
ros_msg!(
    Point,
    "geometry_msgs",
    "Point",
    "float64 x\nfloat64 y\nfloat64 z\n",
    []
);

/// geometry_msgs/msg/Quaternion; the default is the identity rotation (w = 1), as in Jazzy.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}
ros_msg!(
    Quaternion,
    "geometry_msgs",
    "Quaternion",
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    []
);

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl Quaternion {
    /// Rotation by `yaw_rad` about +z (REP 103: counter-clockwise).
    pub fn from_yaw(yaw_rad: f64) -> Self {
        let (s, c) = (yaw_rad * 0.5).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// Yaw about +z [rad] in (−π, π] of this rotation.
    pub fn yaw(&self) -> f64 {
        let siny = 2.0 * (self.w * self.z + self.x * self.y);
        let cosy = 1.0 - 2.0 * (self.y * self.y + self.z * self.z);
        siny.atan2(cosy)
    }
}

/// geometry_msgs/msg/Pose.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Position [m].
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}
ros_msg!(
    Pose,
    "geometry_msgs",
    "Pose",
    "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    [Point, Quaternion]
);

/// geometry_msgs/msg/PoseStamped.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}
ros_msg!(
    PoseStamped,
    "geometry_msgs",
    "PoseStamped",
    "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    [Header, Pose],
    frames[header]
);

/// geometry_msgs/msg/PoseWithCovariance.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6×6 covariance (x, y, z, rot x, rot y, rot z).
    pub covariance: Covariance,
}
ros_msg!(
    PoseWithCovariance,
    "geometry_msgs",
    "PoseWithCovariance",
    "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    [Pose]
);

/// geometry_msgs/msg/PoseWithCovarianceStamped (e.g. an initial pose, in `header.frame_id`).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PoseWithCovarianceStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose and its covariance.
    pub pose: PoseWithCovariance,
}
ros_msg!(
    PoseWithCovarianceStamped,
    "geometry_msgs",
    "PoseWithCovarianceStamped",
    "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
    [Header, PoseWithCovariance],
    frames[header]
);

/// geometry_msgs/msg/Twist: linear [m/s] and angular [rad/s] velocity.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear velocity [m/s].
    pub linear: Vector3,
    /// Angular velocity [rad/s].
    pub angular: Vector3,
}
ros_msg!(
    Twist,
    "geometry_msgs",
    "Twist",
    "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    [Vector3]
);

impl Twist {
    /// A planar twist: forward speed `v_mps` and yaw rate `w_radps`.
    pub fn planar(v_mps: f64, w_radps: f64) -> Self {
        Twist {
            linear: Vector3 {
                x: v_mps,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: w_radps,
            },
        }
    }
}

/// geometry_msgs/msg/TwistStamped: a twist with the stamp it answers (Jazzy's
/// diff_drive_controller takes this on `cmd_vel`; here the executor's `/cmd_vel_stamped`
/// in lockstep, stamped with the `/odom` instant it decided on).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TwistStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}
ros_msg!(
    TwistStamped,
    "geometry_msgs",
    "TwistStamped",
    "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
    [Header, Twist],
    frames[header]
);

/// geometry_msgs/msg/TwistWithCovariance.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Row-major 6×6 covariance.
    pub covariance: Covariance,
}
ros_msg!(
    TwistWithCovariance,
    "geometry_msgs",
    "TwistWithCovariance",
    "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    [Twist]
);

/// geometry_msgs/msg/Transform.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Transform {
    /// Translation [m].
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}
ros_msg!(
    Transform,
    "geometry_msgs",
    "Transform",
    "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    [Vector3, Quaternion]
);

/// geometry_msgs/msg/TransformStamped: `header.frame_id` → `child_frame_id`.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Pose of the child frame in the parent frame.
    pub transform: Transform,
}
ros_msg!(
    TransformStamped,
    "geometry_msgs",
    "TransformStamped",
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    [Header, Transform],
    frames [header, child_frame_id]
);

/// geometry_msgs/msg/PointStamped.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct PointStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The point [m].
    pub point: Point,
}
ros_msg!(
    PointStamped,
    "geometry_msgs",
    "PointStamped",
    "std_msgs/Header header\ngeometry_msgs/Point point\n",
    [Header, Point],
    frames[header]
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_round_trips_through_quaternion() {
        for yaw in [0.0, 0.5, -1.0, 3.0, -3.0] {
            assert!((Quaternion::from_yaw(yaw).yaw() - yaw).abs() < 1e-12);
        }
        assert_eq!(Quaternion::default().w, 1.0);
    }
}
