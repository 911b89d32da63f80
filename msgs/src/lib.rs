//! ROS 2 Jazzy message types used by pioneer-rl, as serde structs that serialise to the same
//! CDR bytes as the C/Python type support, plus each type's ROS name and `.msg` schema text.
//!
//! Field order and widths follow the Jazzy `.msg` files field for field: CDR has no field
//! names, so a missing or reordered field breaks the wire (see DESIGN.md, "Known hazards":
//! Jazzy's `sensor_msgs/Range` carries `variance`).

mod builtin_interfaces;
mod covariance;
mod geometry_msgs;
mod nav_msgs;
mod rcl_interfaces;
mod rosgraph_msgs;
mod schema;
mod sensor_msgs;
mod std_msgs;
mod std_srvs;
mod tf2_msgs;
pub mod type_description;
mod type_description_interfaces;
mod visualization_msgs;

pub use builtin_interfaces::{Duration, Time};
pub use covariance::Covariance;
pub use geometry_msgs::{
    Point, PointStamped, Pose, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped,
    Quaternion, Transform, TransformStamped, Twist, TwistStamped, TwistWithCovariance, Vector3,
};
pub use nav_msgs::{MapMetaData, OccupancyGrid, Odometry, Path, SetMapRequest, SetMapResponse};
pub use rcl_interfaces::Log;
pub use rosgraph_msgs::Clock;
pub use schema::{CdrError, RosMsg, TypeInfo, all_types, from_cdr, to_cdr, type_info};
pub use sensor_msgs::{CompressedImage, JointState, Range};
pub use std_msgs::{
    Bool, ColorRGBA, Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout, StringMsg,
};
pub use std_srvs::{TriggerRequest, TriggerResponse};
pub use tf2_msgs::TfMessage;
pub use type_description_interfaces::{
    Field, FieldType, GetTypeDescriptionRequest, GetTypeDescriptionResponse,
    IndividualTypeDescription, KeyValue, TypeDescription, TypeSource,
};
pub use visualization_msgs::{Marker, MarkerArray, MeshFile, UvCoordinate};
