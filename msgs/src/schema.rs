//! Type names, `.msg` definitions and the rosbag2 `ros2msg` schema text.

use serde::{Serialize, de::DeserializeOwned};

/// Static description of one ROS 2 interface type.
#[derive(Debug)]
pub struct TypeInfo {
    /// Package, e.g. `nav_msgs`.
    pub package: &'static str,
    /// Interface kind: `msg` or `srv`.
    pub kind: &'static str,
    /// Type name, e.g. `Odometry`.
    pub name: &'static str,
    /// The `.msg` field lines (constants included), nested types named `pkg/Type`.
    pub definition: &'static str,
    /// The message types this one's fields use directly.
    pub deps: &'static [&'static TypeInfo],
    /// The fields that hold a frame id or something holding one (`header`,
    /// `child_frame_id`, `transforms`, …): what [`RosMsg::visit_frame_ids`] visits.
    pub frame_fields: &'static [&'static str],
}

impl TypeInfo {
    /// Full ROS 2 name, e.g. `nav_msgs/msg/Odometry`.
    pub fn full_name(&self) -> String {
        format!("{}/{}/{}", self.package, self.kind, self.name)
    }

    /// The name used in `MSG:` headers of a concatenated schema, e.g. `nav_msgs/Odometry`
    /// (rosbag2 writes the short form without the `msg/` part).
    pub fn short_name(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }

    /// The schema text rosbag2 stores for a topic of this type (storage `mcap`, encoding
    /// `ros2msg`), built as rosbag2's LocalMessageDefinitionSource builds it: the type's own
    /// definition, then, depth first and each type once, every dependency in name order
    /// (rosbag2 keeps them in a sorted set), each after a newline, a line of 80 `=` and a
    /// `MSG: pkg/Type` line.
    pub fn schema_text(&self) -> String {
        let mut seen: Vec<String> = Vec::new();
        let mut text = String::new();
        append_with_deps(self, &mut seen, &mut text);
        text
    }
}

fn append_with_deps(info: &TypeInfo, seen: &mut Vec<String>, text: &mut String) {
    text.push_str(info.definition);
    let mut deps: Vec<&'static TypeInfo> = info.deps.to_vec();
    deps.sort_by_key(|d| d.short_name());
    for dep in deps {
        let name = dep.short_name();
        if seen.contains(&name) {
            continue;
        }
        seen.push(name.clone());
        text.push('\n');
        text.push_str(&"=".repeat(80));
        text.push_str("\nMSG: ");
        text.push_str(&name);
        text.push('\n');
        append_with_deps(dep, seen, text);
    }
}

/// A ROS 2 message type with a serde layout that matches its CDR layout.
pub trait RosMsg:
    Serialize + DeserializeOwned + Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static
{
    /// Static description: names, definition, dependencies.
    const INFO: &'static TypeInfo;

    /// Calls `f` on every frame id in the message (`header.frame_id`, `child_frame_id`,
    /// those of nested headers and transforms), so a node can prefix them all at one place
    /// (the runtime's `frame_prefix`). Types without frames visit nothing.
    fn visit_frame_ids(&mut self, _f: &mut dyn FnMut(&mut String)) {}
}

/// Something that is, or holds, frame ids: a frame id string, a message, a list of them.
pub trait FrameIds {
    /// Calls `f` on every frame id in `self`.
    fn frame_ids(&mut self, f: &mut dyn FnMut(&mut String));
}

impl FrameIds for String {
    fn frame_ids(&mut self, f: &mut dyn FnMut(&mut String)) {
        f(self);
    }
}

impl<T: FrameIds> FrameIds for Vec<T> {
    fn frame_ids(&mut self, f: &mut dyn FnMut(&mut String)) {
        for item in self {
            item.frame_ids(f);
        }
    }
}

impl<M: RosMsg> FrameIds for M {
    fn frame_ids(&mut self, f: &mut dyn FnMut(&mut String)) {
        self.visit_frame_ids(f);
    }
}

/// A CDR (de)serialisation failure.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// The payload is shorter than 4 bytes, or its encapsulation header is not CDR.
    #[error("bad CDR encapsulation header: {0}")]
    Header(String),
    /// The body does not decode as the named type.
    #[error("payload does not decode as {type_name}: {reason}")]
    Decode {
        /// Full ROS type name.
        type_name: String,
        /// What the decoder said.
        reason: String,
    },
}

/// Serialises `msg` as a complete CDR payload: the 4-byte encapsulation header
/// (`00 01 00 00`, CDR little endian) followed by the body, as rclpy's
/// `serialize_message` and rosbag2 produce it.
pub fn to_cdr<M: RosMsg>(msg: &M) -> Vec<u8> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    // Serialising plain data structs into a Vec cannot fail.
    match cdr_encoding::to_vec::<M, byteorder_le::LE>(msg) {
        Ok(body) => out.extend_from_slice(&body),
        Err(e) => unreachable_serialise(M::INFO, &e),
    }
    out
}

#[cold]
fn unreachable_serialise(info: &TypeInfo, e: &dyn std::fmt::Display) -> ! {
    panic!("CDR serialisation of {} failed: {e}", info.full_name())
}

/// Deserialises a complete CDR payload (header + body), big or little endian.
pub fn from_cdr<M: RosMsg>(payload: &[u8]) -> Result<M, CdrError> {
    if payload.len() < 4 {
        return Err(CdrError::Header(format!("{} bytes", payload.len())));
    }
    let body = &payload[4..];
    let decoded = match (payload[0], payload[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<M, byteorder_le::LE>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<M, byteorder_le::BE>(body),
        (a, b) => return Err(CdrError::Header(format!("representation {a:02x}{b:02x}"))),
    };
    decoded.map(|(m, _)| m).map_err(|e| CdrError::Decode {
        type_name: M::INFO.full_name(),
        reason: e.to_string(),
    })
}

mod byteorder_le {
    pub use byteorder::{BigEndian as BE, LittleEndian as LE};
}

/// Every type this crate defines, for lookup by name (the recorder's schema source).
pub fn all_types() -> &'static [&'static TypeInfo] {
    use crate::*;
    static ALL: &[&TypeInfo] = &[
        Time::INFO,
        Duration::INFO,
        Header::INFO,
        StringMsg::INFO,
        Bool::INFO,
        MultiArrayDimension::INFO,
        MultiArrayLayout::INFO,
        Float64MultiArray::INFO,
        Vector3::INFO,
        Point::INFO,
        Quaternion::INFO,
        Pose::INFO,
        PoseStamped::INFO,
        PoseWithCovariance::INFO,
        Twist::INFO,
        TwistStamped::INFO,
        TwistWithCovariance::INFO,
        Transform::INFO,
        TransformStamped::INFO,
        PointStamped::INFO,
        Range::INFO,
        JointState::INFO,
        Odometry::INFO,
        Path::INFO,
        TfMessage::INFO,
        Clock::INFO,
        <Log as RosMsg>::INFO, // `Log::INFO` is the level constant
        TriggerRequest::INFO,
        TriggerResponse::INFO,
        ColorRGBA::INFO,
        MapMetaData::INFO,
        OccupancyGrid::INFO,
        CompressedImage::INFO,
        UvCoordinate::INFO,
        MeshFile::INFO,
        Marker::INFO,
        MarkerArray::INFO,
        FieldType::INFO,
        Field::INFO,
        IndividualTypeDescription::INFO,
        TypeDescription::INFO,
        TypeSource::INFO,
        KeyValue::INFO,
        GetTypeDescriptionRequest::INFO,
        GetTypeDescriptionResponse::INFO,
    ];
    ALL
}

/// Looks a type up by its full (`pkg/msg/Type`) or short (`pkg/Type`) name.
pub fn type_info(name: &str) -> Option<&'static TypeInfo> {
    all_types()
        .iter()
        .copied()
        .find(|t| t.full_name() == name || t.short_name() == name)
}

/// Implements [`RosMsg`] for a struct with a static [`TypeInfo`]; `frames [a, b]` names
/// the fields that are or hold frame ids (checked against the definition by a test).
macro_rules! ros_msg {
    ($ty:ty, $pkg:literal, $name:literal, $def:expr, [$($dep:ty),* $(,)?]) => {
        $crate::schema::ros_msg!($ty, $pkg, $name, $def, [$($dep),*], frames []);
    };
    ($ty:ty, $pkg:literal, $name:literal, $def:expr, [$($dep:ty),* $(,)?],
     frames [$($field:ident),* $(,)?]) => {
        impl $crate::schema::RosMsg for $ty {
            const INFO: &'static $crate::schema::TypeInfo = &$crate::schema::TypeInfo {
                package: $pkg,
                kind: "msg",
                name: $name,
                definition: $def,
                deps: &[$(<$dep as $crate::schema::RosMsg>::INFO),*],
                frame_fields: &[$(stringify!($field)),*],
            };

            fn visit_frame_ids(&mut self, _f: &mut dyn FnMut(&mut String)) {
                $($crate::schema::FrameIds::frame_ids(&mut self.$field, _f);)*
            }
        }
    };
}
pub(crate) use ros_msg;

#[cfg(test)]
mod tests {
    use crate::{Odometry, PoseStamped, RosMsg, Time, type_info};

    #[test]
    fn schema_text_is_built_as_rosbag2_builds_it() {
        // PoseStamped's deps in name order: geometry_msgs/Pose (→ Point, Quaternion), then
        // std_msgs/Header (→ builtin_interfaces/Time); each after "\n" + 80 '=' + "MSG: ".
        let bar = "=".repeat(80);
        let expected = [
            "std_msgs/Header header\ngeometry_msgs/Pose pose\n".to_owned(),
            format!("\n{bar}\nMSG: geometry_msgs/Pose\n"),
            "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n".to_owned(),
            format!("\n{bar}\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"),
            format!("\n{bar}\nMSG: geometry_msgs/Quaternion\n"),
            "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n".to_owned(),
            format!(
                "\n{bar}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
            ),
            format!("\n{bar}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"),
        ]
        .concat();
        assert_eq!(PoseStamped::INFO.schema_text(), expected);
    }

    #[test]
    fn each_dependency_appears_once() {
        let text = Odometry::INFO.schema_text();
        assert_eq!(text.matches("MSG: std_msgs/Header\n").count(), 1);
        assert_eq!(text.matches("MSG: geometry_msgs/Vector3\n").count(), 1);
        assert_eq!(text.matches("MSG: builtin_interfaces/Time\n").count(), 1);
        assert_eq!(Time::INFO.schema_text(), "int32 sec\nuint32 nanosec\n");
    }

    /// The fields of `info` that are or hold frame ids, read from its definition: a string
    /// named `*frame_id`, or a field (or array) of a type that has frame fields itself.
    fn frame_fields_from_definition(info: &crate::TypeInfo) -> Vec<String> {
        let mut out = Vec::new();
        for line in info.definition.lines() {
            let mut words = line.split_whitespace();
            let (Some(ty), Some(name)) = (words.next(), words.next()) else {
                continue;
            };
            if name.contains('=') {
                continue; // a constant
            }
            let base = ty.split('[').next().unwrap_or(ty);
            let nested = info
                .deps
                .iter()
                .find(|d| d.short_name() == base)
                .is_some_and(|d| !d.frame_fields.is_empty());
            if (base == "string" && name.ends_with("frame_id")) || nested {
                out.push(name.to_owned());
            }
        }
        out
    }

    #[test]
    fn every_field_holding_a_frame_id_is_declared_for_frame_prefix() {
        for info in crate::all_types() {
            let declared: Vec<String> = info.frame_fields.iter().map(|f| f.to_string()).collect();
            assert_eq!(
                declared,
                frame_fields_from_definition(info),
                "{}: `frames [...]` in ros_msg! must list these fields",
                info.full_name()
            );
        }
    }

    #[test]
    fn visit_frame_ids_reaches_nested_headers_and_transforms() {
        use crate::{Header, Path, TfMessage, TransformStamped};
        let mut prefix = |f: &mut String| f.insert_str(0, "r1/");
        let mut tf = TfMessage {
            transforms: vec![
                TransformStamped {
                    header: Header::new(Time::default(), "odom"),
                    child_frame_id: "base_link".into(),
                    ..Default::default()
                };
                2
            ],
        };
        tf.visit_frame_ids(&mut prefix);
        for t in &tf.transforms {
            assert_eq!(
                (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
                ("r1/odom", "r1/base_link")
            );
        }
        let mut path = Path {
            header: Header::new(Time::default(), "map"),
            poses: vec![PoseStamped {
                header: Header::new(Time::default(), "map"),
                ..Default::default()
            }],
        };
        path.visit_frame_ids(&mut prefix);
        assert_eq!(path.header.frame_id, "r1/map");
        assert_eq!(path.poses[0].header.frame_id, "r1/map");
        let mut odom = Odometry {
            header: Header::new(Time::default(), "odom"),
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        odom.visit_frame_ids(&mut prefix);
        assert_eq!(
            (odom.header.frame_id.as_str(), odom.child_frame_id.as_str()),
            ("r1/odom", "r1/base_link")
        );
        // A message without frames is left alone.
        let mut t = Time { sec: 1, nanosec: 2 };
        t.visit_frame_ids(&mut |_| panic!("Time has no frame"));
    }

    #[test]
    fn lookup_by_full_or_short_name() {
        assert_eq!(
            type_info("nav_msgs/msg/Odometry").map(|t| t.name),
            Some("Odometry")
        );
        assert_eq!(
            type_info("nav_msgs/Odometry").map(|t| t.name),
            Some("Odometry")
        );
        assert!(type_info("nav_msgs/msg/Nope").is_none());
    }
}
