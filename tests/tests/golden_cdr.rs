//! Golden CDR vectors: our serde structs encode to exactly the bytes ROS 2 Jazzy's type
//! support produces (tests/golden/cdr_vectors.json, made by tests/peer/golden_cdr.py from
//! rclpy and cross-checked with rosbags), and decode rclpy's own bytes (with Fast CDR's
//! uninitialised padding) back to the same message. The samples here mirror the script's.

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use msgs::*;
use pioneer_tests::{peer_python, peer_script, root, run};

const NAN: f64 = f64::NAN;
const INF: f64 = f64::INFINITY;

fn stamp() -> Time {
    Time {
        sec: 1_700_000_000,
        nanosec: 123_456_789,
    }
}
fn header(frame: &str) -> Header {
    Header::new(stamp(), frame)
}
fn pose() -> Pose {
    Pose {
        position: Point {
            x: 1.25,
            y: -0.75,
            z: 0.5,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.247403959254522,
            w: 0.968912421710645,
        },
    }
}
fn twist() -> Twist {
    Twist {
        linear: Vector3 {
            x: 0.5,
            y: -0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: -0.25,
        },
    }
}
fn cov(k: f64) -> Covariance {
    let mut c = [0.0; 36];
    for (i, v) in c.iter_mut().enumerate() {
        *v = i as f64 * k;
    }
    Covariance(c)
}
fn transform() -> Transform {
    Transform {
        translation: Vector3 {
            x: 0.1,
            y: 0.2,
            z: 0.3,
        },
        rotation: pose().orientation,
    }
}
fn range(value: f32) -> Range {
    Range {
        header: header("sonar_03"),
        radiation_type: Range::ULTRASOUND,
        field_of_view: 0.2618,
        min_range: 0.1,
        max_range: 5.0,
        range: value,
        variance: 0.0004,
    }
}

/// One sample: its name in the golden file, its full type name, its CDR, and a function
fn map_meta_data() -> MapMetaData {
    MapMetaData {
        map_load_time: stamp(),
        resolution: 0.5,
        width: 3,
        height: 2,
        origin: Pose {
            position: Point {
                x: -0.75,
                y: -0.5,
                z: 0.0,
            },
            orientation: Quaternion::default(),
        },
    }
}
fn marker() -> Marker {
    let point = |x, y| Point { x, y, z: 0.0 };
    Marker {
        header: header("sonar_03"),
        ns: "sonar".into(),
        id: 3,
        type_: Marker::TRIANGLE_LIST,
        action: Marker::ADD,
        pose: pose(),
        scale: Vector3 {
            x: 1.0,
            y: 1.0,
            z: 1.0,
        },
        color: ColorRGBA {
            r: 0.0,
            g: 0.5,
            b: 1.0,
            a: 0.5,
        },
        lifetime: Duration {
            sec: 0,
            nanosec: 500_000_000,
        },
        frame_locked: true,
        points: vec![point(0.0, 0.0), point(1.5, 0.2), point(1.5, -0.2)],
        colors: vec![ColorRGBA {
            r: 1.0,
            g: 0.0,
            b: 0.0,
            a: 1.0,
        }],
        texture: CompressedImage {
            header: header(""),
            ..CompressedImage::default()
        },
        uv_coordinates: vec![UvCoordinate { u: 0.5, v: 0.5 }],
        text: "ß".into(),
        ..Marker::default()
    }
}

/// that decodes a payload as the same type and encodes it again.
fn field_type(type_id: u8, capacity: u64, nested: &str) -> FieldType {
    FieldType {
        type_id,
        capacity,
        string_capacity: 0,
        nested_type_name: nested.into(),
    }
}
fn field(name: &str, field_type: FieldType, default_value: &str) -> Field {
    Field {
        name: name.into(),
        field_type,
        default_value: default_value.into(),
    }
}
/// Twist's description as `~/get_type_description` sends it (the peer builds the same).
fn twist_description() -> IndividualTypeDescription {
    let nested = || field_type(1, 0, "geometry_msgs/msg/Vector3");
    IndividualTypeDescription {
        type_name: "geometry_msgs/msg/Twist".into(),
        fields: vec![
            field("linear", nested(), ""),
            field("angular", nested(), ""),
        ],
    }
}
fn type_description() -> TypeDescription {
    TypeDescription {
        type_description: twist_description(),
        referenced_type_descriptions: vec![IndividualTypeDescription {
            type_name: "geometry_msgs/msg/Vector3".into(),
            fields: ["x", "y", "z"]
                .iter()
                .map(|n| field(n, field_type(11, 0, ""), "0.0"))
                .collect(),
        }],
    }
}
fn twist_source() -> TypeSource {
    TypeSource {
        type_name: "geometry_msgs/msg/Twist".into(),
        encoding: "msg".into(),
        raw_file_contents: "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n".into(),
    }
}
fn key_value() -> KeyValue {
    KeyValue {
        key: "k".into(),
        value: "v ✓".into(),
    }
}

struct Sample {
    name: &'static str,
    type_name: String,
    cdr: Vec<u8>,
    reencode: fn(&[u8]) -> Result<Vec<u8>, CdrError>,
}

fn sample<M: RosMsg>(name: &'static str, msg: M) -> Sample {
    Sample {
        name,
        type_name: M::INFO.full_name(),
        cdr: to_cdr(&msg),
        reencode: |bytes| from_cdr::<M>(bytes).map(|m| to_cdr(&m)),
    }
}

fn samples() -> Vec<Sample> {
    let special = Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![
                MultiArrayDimension {
                    label: "rows".into(),
                    size: 2,
                    stride: 6,
                },
                MultiArrayDimension {
                    label: "cols".into(),
                    size: 3,
                    stride: 3,
                },
            ],
            data_offset: 1,
        },
        data: vec![NAN, INF, -INF, -0.0, 1e-300, 2.5],
    };
    let long = Float64MultiArray {
        layout: MultiArrayLayout::default(),
        data: (0..1000).map(|i| f64::from(i) * 0.25).collect(),
    };
    vec![
        sample(
            "time",
            Time {
                sec: -5,
                nanosec: 999_999_999,
            },
        ),
        sample("duration", Duration { sec: 3, nanosec: 7 }),
        sample("header_unicode", header("odom_ä_日本")),
        sample(
            "string_empty",
            StringMsg {
                data: String::new(),
            },
        ),
        sample(
            "string_long",
            StringMsg {
                data: "x".repeat(1000) + "ß",
            },
        ),
        sample("bool_true", Bool { data: true }),
        sample("f64array_special", special),
        sample(
            "multi_array_dimension",
            MultiArrayDimension {
                label: "rows".into(),
                size: 2,
                stride: 6,
            },
        ),
        sample(
            "multi_array_layout",
            MultiArrayLayout {
                dim: vec![MultiArrayDimension {
                    label: "cols".into(),
                    size: 3,
                    stride: 3,
                }],
                data_offset: 1,
            },
        ),
        sample("f64array_empty", Float64MultiArray::default()),
        sample("f64array_long", long),
        sample(
            "vector3",
            Vector3 {
                x: 1.0,
                y: -2.0,
                z: 3.5,
            },
        ),
        sample(
            "point",
            Point {
                x: 0.25,
                y: 0.75,
                z: -1.0,
            },
        ),
        sample("quaternion_default", Quaternion::default()),
        sample("pose", pose()),
        sample(
            "pose_stamped",
            PoseStamped {
                header: header("map"),
                pose: pose(),
            },
        ),
        sample(
            "pose_with_covariance",
            PoseWithCovariance {
                pose: pose(),
                covariance: cov(0.5),
            },
        ),
        sample("twist", twist()),
        sample(
            "twist_with_covariance",
            TwistWithCovariance {
                twist: twist(),
                covariance: cov(-1.0),
            },
        ),
        sample("transform", transform()),
        sample(
            "transform_stamped",
            TransformStamped {
                header: header("odom"),
                child_frame_id: "base_link".into(),
                transform: transform(),
            },
        ),
        sample(
            "twist_stamped",
            TwistStamped {
                header: header("base_link"),
                twist: twist(),
            },
        ),
        sample(
            "point_stamped",
            PointStamped {
                header: header("arm_base"),
                point: Point {
                    x: 0.3,
                    y: 0.0,
                    z: 0.05,
                },
            },
        ),
        sample("range_inf", range(f32::INFINITY)),
        sample("range_neg_inf", range(f32::NEG_INFINITY)),
        sample("range_nan", range(f32::NAN)),
        sample("range_value", range(1.5)),
        sample(
            "joint_state",
            JointState {
                header: header(""),
                name: vec![
                    "left_wheel_joint".into(),
                    "right_wheel_joint".into(),
                    "gelenk_ä_日本".into(),
                ],
                position: vec![1.5, -2.25, 0.0],
                velocity: vec![3.0, 3.5, NAN],
                effort: vec![],
            },
        ),
        sample("joint_state_empty", JointState::default()),
        sample(
            "odometry",
            Odometry {
                header: header("odom"),
                child_frame_id: "base_link".into(),
                pose: PoseWithCovariance {
                    pose: pose(),
                    covariance: cov(0.5),
                },
                twist: TwistWithCovariance {
                    twist: twist(),
                    covariance: cov(0.01),
                },
            },
        ),
        sample(
            "path",
            Path {
                header: header("map"),
                poses: vec![
                    PoseStamped {
                        header: header("map"),
                        pose: pose()
                    };
                    3
                ],
            },
        ),
        sample(
            "path_empty",
            Path {
                header: header("map"),
                poses: vec![],
            },
        ),
        sample(
            "clock",
            Clock {
                clock: Time {
                    sec: 42,
                    nanosec: 500_000_000,
                },
            },
        ),
        sample(
            "log",
            Log {
                stamp: stamp(),
                level: Log::WARN,
                name: "sim".into(),
                msg: "Kollision ✓".into(),
                file: "nodes/sim/src/main.rs".into(),
                function: "run".into(),
                line: 42,
            },
        ),
        sample("trigger_request", TriggerRequest::default()),
        sample(
            "trigger_response",
            TriggerResponse {
                success: true,
                message: "ok ✓".into(),
            },
        ),
        sample("field_type", field_type(59, 36, "")),
        sample(
            "field",
            Field {
                name: "linear".into(),
                field_type: field_type(1, 0, "geometry_msgs/msg/Vector3"),
                default_value: String::new(),
            },
        ),
        sample("individual_type_description", twist_description()),
        sample("type_description", type_description()),
        sample("type_source", twist_source()),
        sample("key_value", key_value()),
        sample(
            "get_type_description_request",
            GetTypeDescriptionRequest {
                type_name: "geometry_msgs/msg/Twist".into(),
                type_hash: "RIHS01_00".into(),
                include_type_sources: true,
            },
        ),
        sample(
            "get_type_description_response",
            GetTypeDescriptionResponse {
                successful: true,
                failure_reason: String::new(),
                type_description: type_description(),
                type_sources: vec![twist_source()],
                extra_information: vec![key_value()],
            },
        ),
        sample(
            "color_rgba",
            ColorRGBA {
                r: 1.0,
                g: 0.5,
                b: 0.25,
                a: 0.75,
            },
        ),
        sample("map_meta_data", map_meta_data()),
        sample(
            "occupancy_grid",
            OccupancyGrid {
                header: header("map"),
                info: map_meta_data(),
                data: vec![0, 100, -1, 0, 0, 100],
            },
        ),
        sample("occupancy_grid_empty", OccupancyGrid::default()),
        sample(
            "compressed_image",
            CompressedImage {
                header: header("camera"),
                format: "png".into(),
                data: vec![0, 1, 254, 255],
            },
        ),
        sample("uv_coordinate", UvCoordinate { u: 0.25, v: 0.75 }),
        sample(
            "mesh_file",
            MeshFile {
                filename: "robot.stl".into(),
                data: vec![7, 8, 9],
            },
        ),
        sample("marker", marker()),
        sample("marker_empty", Marker::default()),
        sample(
            "marker_array",
            MarkerArray {
                markers: vec![
                    marker(),
                    Marker {
                        header: header("map"),
                        ns: "plan".into(),
                        id: 1,
                        type_: Marker::DELETEALL,
                        action: Marker::DELETEALL,
                        ..Marker::default()
                    },
                ],
            },
        ),
        sample(
            "tf_message",
            TfMessage {
                transforms: vec![
                    TransformStamped {
                        header: header("odom"),
                        child_frame_id: "base_link".into(),
                        transform: transform(),
                    },
                    TransformStamped {
                        header: header("base_link"),
                        child_frame_id: "sonar_00".into(),
                        transform: Transform {
                            translation: Vector3 {
                                x: 0.069,
                                y: 0.136,
                                z: 0.2,
                            },
                            rotation: Quaternion {
                                x: 0.0,
                                y: 0.0,
                                z: std::f64::consts::FRAC_1_SQRT_2,
                                w: std::f64::consts::FRAC_1_SQRT_2,
                            },
                        },
                    },
                ],
            },
        ),
    ]
}

#[derive(serde::Deserialize)]
struct Golden {
    #[serde(rename = "type")]
    type_name: String,
    cdr: String,
    rclpy: String,
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

fn load(text: &str) -> BTreeMap<String, Golden> {
    serde_json::from_str(text).expect("golden JSON")
}

fn committed() -> BTreeMap<String, Golden> {
    load(
        &std::fs::read_to_string(root().join("tests/golden/cdr_vectors.json"))
            .expect("golden file"),
    )
}

#[test]
fn every_sample_encodes_to_the_golden_bytes() {
    let golden = committed();
    for s in samples() {
        let g = golden
            .get(s.name)
            .unwrap_or_else(|| panic!("{} missing from the golden file", s.name));
        assert_eq!(g.type_name, s.type_name, "{}: type", s.name);
        assert_eq!(
            hex(&g.cdr),
            s.cdr,
            "{}: our CDR differs from ROS 2's",
            s.name
        );
    }
    assert_eq!(
        golden.len(),
        samples().len(),
        "golden file and Rust samples list different samples"
    );
}

#[test]
fn rclpy_bytes_decode_to_the_same_message() {
    let golden = committed();
    for s in samples() {
        let g = &golden[s.name];
        let again = (s.reencode)(&hex(&g.rclpy)).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        assert_eq!(
            again, s.cdr,
            "{}: rclpy's bytes decode to a different message",
            s.name
        );
    }
}

#[test]
fn every_message_type_has_a_golden_sample() {
    let covered: Vec<String> = samples().iter().map(|s| s.type_name.clone()).collect();
    for t in all_types() {
        assert!(
            covered.contains(&t.full_name()),
            "no golden sample for {}",
            t.full_name()
        );
    }
}

#[test]
fn truncated_payloads_are_refused_not_half_read() {
    for s in samples() {
        if s.cdr.len() <= 4 {
            continue;
        }
        let cut = &s.cdr[..s.cdr.len() - 1];
        // A payload one byte short must fail to decode, unless the last byte was padding
        // the type never reads (none of our samples ends in padding).
        assert!(
            (s.reencode)(cut).is_err(),
            "{}: a truncated payload decoded",
            s.name
        );
    }
    assert!(from_cdr::<Clock>(&[0, 1]).is_err());
    assert!(from_cdr::<Clock>(&[9, 9, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]).is_err());
}

/// The committed vectors are checked again against the live peer: the same script, run
/// now with the installed rclpy, must produce the same golden bytes.
#[test]
fn golden_file_matches_live_rclpy() {
    let script = peer_script("golden_cdr.py");
    let out = run(
        &peer_python(),
        &[script.to_str().expect("path")],
        0,
        &[],
        std::time::Duration::from_secs(120),
    );
    assert!(out.success(), "golden_cdr.py failed:\n{}", out.stderr);
    let live = load(&out.stdout);
    let committed = committed();
    assert_eq!(
        live.keys().collect::<Vec<_>>(),
        committed.keys().collect::<Vec<_>>()
    );
    for (name, g) in &committed {
        assert_eq!(
            live[name].cdr, g.cdr,
            "{name}: live rclpy disagrees with the committed vector"
        );
        assert_eq!(live[name].type_name, g.type_name);
    }
}
