//! nav_msgs: Odometry, Path, OccupancyGrid and its MapMetaData; the SetMap service.

use serde::{Deserialize, Serialize};

use crate::schema::{RosMsg, TypeInfo, ros_msg};
use crate::{
    Header, Pose, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Time,
    TwistWithCovariance,
};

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

/// nav_msgs/msg/MapMetaData: the geometry of an [`OccupancyGrid`].
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Edge of one cell [m/cell].
    pub resolution: f32,
    /// Cells per row (along x) [cells].
    pub width: u32,
    /// Rows (along y) [cells].
    pub height: u32,
    /// Pose of cell (0, 0)'s outer corner (the lower-left corner of the map) in the
    /// header's frame; x along a row, y from row to row.
    pub origin: Pose,
}
ros_msg!(
    MapMetaData,
    "nav_msgs",
    "MapMetaData",
    "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
    [Time, Pose]
);

/// nav_msgs/msg/OccupancyGrid: row-major cells starting at `info.origin`, bottom row first;
/// each cell 0 (free) … 100 (occupied), −1 unknown.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct OccupancyGrid {
    /// Stamp and frame (`map`).
    pub header: Header,
    /// Geometry of the grid.
    pub info: MapMetaData,
    /// Occupancy probabilities [0, 100], −1 unknown.
    pub data: Vec<i8>,
}
ros_msg!(
    OccupancyGrid,
    "nav_msgs",
    "OccupancyGrid",
    "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
    [Header, MapMetaData],
    frames[header]
);

impl OccupancyGrid {
    /// Value of an occupied cell.
    pub const OCCUPIED: i8 = 100;
    /// Value of a free cell.
    pub const FREE: i8 = 0;
    /// Value of a cell of unknown state.
    pub const UNKNOWN: i8 = -1;
}

/// nav_msgs/srv/SetMap request: "set a new map together with an initial pose". The sim's
/// `/sim/set_pose` takes both (or the pose alone, with an empty `map`); the odometry's
/// `~/set_pose` the pose alone.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct SetMapRequest {
    /// The map to set (empty: keep the current one).
    pub map: OccupancyGrid,
    /// The pose, in `initial_pose.header.frame_id`.
    pub initial_pose: PoseWithCovarianceStamped,
}

/// nav_msgs/srv/SetMap response.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SetMapResponse {
    /// True if the request was carried out.
    pub success: bool,
}

impl RosMsg for SetMapRequest {
    const INFO: &'static TypeInfo = &TypeInfo {
        package: "nav_msgs",
        kind: "srv",
        name: "SetMap_Request",
        definition: "nav_msgs/OccupancyGrid map\ngeometry_msgs/PoseWithCovarianceStamped initial_pose\n",
        deps: &[OccupancyGrid::INFO, PoseWithCovarianceStamped::INFO],
        frame_fields: &[],
    };
}

impl RosMsg for SetMapResponse {
    const INFO: &'static TypeInfo = &TypeInfo {
        package: "nav_msgs",
        kind: "srv",
        name: "SetMap_Response",
        definition: "bool success\n",
        deps: &[],
        frame_fields: &[],
    };
}
