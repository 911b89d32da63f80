//! nav_msgs: Odometry and Path.

use serde::{Deserialize, Serialize};

use crate::schema::ros_msg;
use crate::{Header, PoseStamped, PoseWithCovariance, TwistWithCovariance};

/// nav_msgs/msg/Odometry: pose in `header.frame_id`, twist in `child_frame_id`.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Odometry {
    /// Stamp and pose frame (`odom`).
    pub header: Header,
    /// Twist frame (`base_link`).
    pub child_frame_id: String,
    /// Pose estimate in `header.frame_id`.
    pub pose: PoseWithCovariance,
    /// Velocity estimate in `child_frame_id`.
    pub twist: TwistWithCovariance,
}
ros_msg!(
    Odometry,
    "nav_msgs",
    "Odometry",
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    [Header, PoseWithCovariance, TwistWithCovariance],
    frames [header, child_frame_id]
);

/// nav_msgs/msg/Path.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Path {
    /// Stamp and frame of the path.
    pub header: Header,
    /// Poses along the path.
    pub poses: Vec<PoseStamped>,
}
ros_msg!(
    Path,
    "nav_msgs",
    "Path",
    "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    [Header, PoseStamped],
    frames [header, poses]
);
