//! visualization_msgs: Marker (Jazzy layout, with texture and mesh fields) and MarkerArray.

use serde::{Deserialize, Serialize};

use crate::schema::ros_msg;
use crate::{ColorRGBA, CompressedImage, Duration, Header, Point, Pose, Vector3};

/// visualization_msgs/msg/UVCoordinate: a texture coordinate of a [`Marker`] point.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct UvCoordinate {
    /// Horizontal texture coordinate (0…1).
    pub u: f32,
    /// Vertical texture coordinate (0…1).
    pub v: f32,
}
ros_msg!(
    UvCoordinate,
    "visualization_msgs",
    "UVCoordinate",
    "float32 u\nfloat32 v\n",
    []
);

/// visualization_msgs/msg/MeshFile: an embedded mesh of a [`Marker`].
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct MeshFile {
    /// File name (its extension names the format).
    pub filename: String,
    /// The file's bytes.
    pub data: Vec<u8>,
}
ros_msg!(
    MeshFile,
    "visualization_msgs",
    "MeshFile",
    "string filename\nuint8[] data\n",
    []
);

/// visualization_msgs/msg/Marker, Jazzy layout (texture, UV and mesh-file fields after
/// `colors`; a Humble-shaped struct breaks CDR).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Marker {
    /// Stamp and frame the pose and points are in.
    pub header: Header,
    /// Namespace: `(ns, id)` names the marker.
    pub ns: String,
    /// Id within `ns`.
    pub id: i32,
    /// One of the type constants ([`Marker::ARROW`], …).
    #[serde(rename = "type")]
    pub type_: i32,
    /// [`Marker::ADD`], [`Marker::DELETE`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// Pose of the marker in `header.frame_id`.
    pub pose: Pose,
    /// Size [m] (meaning depends on the type: line width in `x` for lines).
    pub scale: Vector3,
    /// Colour of the whole marker.
    pub color: ColorRGBA,
    /// How long the marker stays up; 0 = until replaced or deleted.
    pub lifetime: Duration,
    /// Re-transform into the frame at every draw.
    pub frame_locked: bool,
    /// Points of line, list and triangle types, in the marker's frame [m].
    pub points: Vec<Point>,
    /// Per-point colours (empty: `color` for all).
    pub colors: Vec<ColorRGBA>,
    /// Texture URI.
    pub texture_resource: String,
    /// Embedded texture.
    pub texture: CompressedImage,
    /// Texture coordinates per point.
    pub uv_coordinates: Vec<UvCoordinate>,
    /// Text of a TEXT_VIEW_FACING marker.
    pub text: String,
    /// Mesh URI of a MESH_RESOURCE marker.
    pub mesh_resource: String,
    /// Embedded mesh.
    pub mesh_file: MeshFile,
    /// Use the mesh's own materials.
    pub mesh_use_embedded_materials: bool,
}
ros_msg!(
    Marker,
    "visualization_msgs",
    "Marker",
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\nstd_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n",
    [
        Header,
        Pose,
        Vector3,
        ColorRGBA,
        Duration,
        Point,
        CompressedImage,
        UvCoordinate,
        MeshFile
    ],
    frames [header, texture]
);

impl Marker {
    /// An arrow from `points[0]` to `points[1]` (or along the pose's x).
    pub const ARROW: i32 = 0;
    /// Connected line through `points`.
    pub const LINE_STRIP: i32 = 4;
    /// One line per pair of `points`.
    pub const LINE_LIST: i32 = 5;
    /// One triangle per three `points`.
    pub const TRIANGLE_LIST: i32 = 11;
    /// Add or replace the marker `(ns, id)`.
    pub const ADD: i32 = 0;
    /// Remove the marker `(ns, id)`.
    pub const DELETE: i32 = 2;
    /// Remove every marker of the publisher.
    pub const DELETEALL: i32 = 3;
}

/// visualization_msgs/msg/MarkerArray.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct MarkerArray {
    /// The markers, drawn together.
    pub markers: Vec<Marker>,
}
ros_msg!(
    MarkerArray,
    "visualization_msgs",
    "MarkerArray",
    "visualization_msgs/Marker[] markers\n",
    [Marker],
    frames[markers]
);
