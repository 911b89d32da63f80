//! sensor_msgs: Range (Jazzy layout, with `variance`), JointState and CompressedImage.

use serde::{Deserialize, Serialize};

use crate::Header;
use crate::schema::ros_msg;

/// sensor_msgs/msg/Range, Jazzy layout: `variance` follows `range`.
///
/// Out-of-range readings follow the message's documentation: `+inf` when nothing is
/// detected within `max_range`, `-inf` when an object is closer than `min_range`.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Range {
    /// Stamp of the reading; frame of the transducer (`sonar_NN`).
    pub header: Header,
    /// [`Range::ULTRASOUND`] or [`Range::INFRARED`].
    pub radiation_type: u8,
    /// Full opening angle of the cone [rad].
    pub field_of_view: f32,
    /// Minimum measurable range [m].
    pub min_range: f32,
    /// Maximum measurable range [m].
    pub max_range: f32,
    /// The reading [m].
    pub range: f32,
    /// Variance of the reading [m²]; 0 when unknown.
    pub variance: f32,
}
ros_msg!(
    Range,
    "sensor_msgs",
    "Range",
    "std_msgs/Header header\nuint8 ULTRASOUND=0\nuint8 INFRARED=1\nuint8 radiation_type\nfloat32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range\nfloat32 variance\n",
    [Header],
    frames[header]
);

impl Range {
    /// `radiation_type` of a sonar.
    pub const ULTRASOUND: u8 = 0;
    /// `radiation_type` of an infrared ranger.
    pub const INFRARED: u8 = 1;
}

/// sensor_msgs/msg/JointState: parallel arrays indexed like `name`.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Stamp of the readings.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions [rad] (revolute) or [m] (prismatic).
    pub position: Vec<f64>,
    /// Velocities [rad/s] or [m/s].
    pub velocity: Vec<f64>,
    /// Efforts [N·m] or [N].
    pub effort: Vec<f64>,
}
ros_msg!(
    JointState,
    "sensor_msgs",
    "JointState",
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
    [Header],
    frames[header]
);

/// sensor_msgs/msg/CompressedImage (here only as a [`crate::Marker`]'s texture).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct CompressedImage {
    /// Acquisition time and optical frame.
    pub header: Header,
    /// `jpeg`, `png`, …
    pub format: String,
    /// The compressed image.
    pub data: Vec<u8>,
}
ros_msg!(
    CompressedImage,
    "sensor_msgs",
    "CompressedImage",
    "std_msgs/Header header\nstring format\nuint8[] data\n",
    [Header],
    frames[header]
);
