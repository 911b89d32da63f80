//! std_msgs: Header, String, Bool, ColorRGBA, Float64MultiArray and its layout types.

use serde::{Deserialize, Serialize};

use crate::Time;
use crate::schema::ros_msg;

/// std_msgs/msg/Header: stamp and coordinate frame of the data.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// Frame the data is in, e.g. `odom` (never starts with `/`).
    pub frame_id: String,
}
ros_msg!(
    Header,
    "std_msgs",
    "Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
    [Time],
    frames[frame_id]
);

impl Header {
    /// A header for `frame_id` at `stamp`.
    pub fn new(stamp: Time, frame_id: impl Into<String>) -> Self {
        Header {
            stamp,
            frame_id: frame_id.into(),
        }
    }
}

/// std_msgs/msg/String (named `StringMsg` here so it does not shadow Rust's `String`).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct StringMsg {
    /// The text (UTF-8).
    pub data: String,
}
ros_msg!(StringMsg, "std_msgs", "String", "string data\n", []);

/// std_msgs/msg/Bool.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Bool {
    /// The value.
    pub data: bool,
}
ros_msg!(Bool, "std_msgs", "Bool", "bool data\n", []);

/// std_msgs/msg/MultiArrayDimension.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Size of the dimension.
    pub size: u32,
    /// Stride of the dimension.
    pub stride: u32,
}
ros_msg!(
    MultiArrayDimension,
    "std_msgs",
    "MultiArrayDimension",
    "string label\nuint32 size\nuint32 stride\n",
    []
);

/// std_msgs/msg/MultiArrayLayout.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct MultiArrayLayout {
    /// Array of dimension properties.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of data.
    pub data_offset: u32,
}
ros_msg!(
    MultiArrayLayout,
    "std_msgs",
    "MultiArrayLayout",
    "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n",
    [MultiArrayDimension]
);

/// std_msgs/msg/Float64MultiArray.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Float64MultiArray {
    /// Specification of data layout.
    pub layout: MultiArrayLayout,
    /// The data.
    pub data: Vec<f64>,
}
ros_msg!(
    Float64MultiArray,
    "std_msgs",
    "Float64MultiArray",
    "std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
    [MultiArrayLayout]
);

impl Float64MultiArray {
    /// A one-dimensional array labelled `label` holding `data`.
    pub fn vector(label: &str, data: Vec<f64>) -> Self {
        let n = u32::try_from(data.len()).unwrap_or(u32::MAX);
        Float64MultiArray {
            layout: MultiArrayLayout {
                dim: vec![MultiArrayDimension {
                    label: label.to_owned(),
                    size: n,
                    stride: n,
                }],
                data_offset: 0,
            },
            data,
        }
    }
}

/// std_msgs/msg/ColorRGBA: each channel 0…1.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct ColorRGBA {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity (0 transparent, 1 opaque).
    pub a: f32,
}
ros_msg!(
    ColorRGBA,
    "std_msgs",
    "ColorRGBA",
    "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    []
);
