//! REP 2011 type descriptions and type hashes (`RIHS01_<sha256 hex>`), built from each
//! type's own `.msg` definition text ([`TypeInfo::definition`]), as Jazzy's
//! rosidl_generator_type_description builds them from the `.idl`:
//!
//! - a type description is the type's fields, each with a `type_id` from
//!   type_description_interfaces/msg/FieldType (base id, +48 fixed array, +96 bounded
//!   sequence, +144 unbounded sequence), `capacity`, `string_capacity` and the nested type's
//!   full name; constants are not fields;
//! - the hash is the SHA-256 of the JSON `{"type_description": …,
//!   "referenced_type_descriptions": […]}` (every type reached through fields, each once,
//!   sorted by name) without the `default_value`s, written with `", "` and `": "` separators
//!   and the keys in the order above.

use sha2::{Digest, Sha256};

use crate::schema::TypeInfo;

/// One field's type (type_description_interfaces/msg/FieldType).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldTypeDesc {
    /// `FIELD_TYPE_*` id.
    pub type_id: u8,
    /// Array size or sequence bound; 0 for none.
    pub capacity: u64,
    /// Bound of a bounded string; 0 for none.
    pub string_capacity: u64,
    /// Full name of a nested type (`pkg/msg/Type`), else empty.
    pub nested_type_name: String,
}

/// One field (type_description_interfaces/msg/Field).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldDesc {
    /// Field name.
    pub name: String,
    /// Field type.
    pub field_type: FieldTypeDesc,
    /// The default from the definition, as rosidl prints it (floats `0.0`), else empty.
    pub default_value: String,
}

/// One type (type_description_interfaces/msg/IndividualTypeDescription).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IndividualTypeDesc {
    /// Full name, e.g. `geometry_msgs/msg/Twist`.
    pub type_name: String,
    /// Fields in definition order.
    pub fields: Vec<FieldDesc>,
}

/// A type and every type its fields reach (type_description_interfaces/msg/TypeDescription).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TypeDesc {
    /// The type itself.
    pub type_description: IndividualTypeDesc,
    /// The nested types, each once, sorted by name.
    pub referenced_type_descriptions: Vec<IndividualTypeDesc>,
}

/// A `.msg` field type that this module cannot describe.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{type_name}: field line `{line}`: {reason}")]
pub struct DescribeError {
    /// The type whose definition holds the line.
    pub type_name: String,
    /// The line.
    pub line: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

/// FieldType ids of the `.msg` primitive types (rosidl maps `char` to uint8, `byte` to octet).
fn primitive_id(name: &str) -> Option<u8> {
    Some(match name {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

const NESTED_TYPE: u8 = 1;
const ARRAY_OFFSET: u8 = 48;
const BOUNDED_SEQUENCE_OFFSET: u8 = 96;
const UNBOUNDED_SEQUENCE_OFFSET: u8 = 144;
/// `string<=N` is FIELD_TYPE_BOUNDED_STRING (`wstring<=N` one more): string id + 4.
const BOUNDED_STRING_OFFSET: u8 = 4;

fn is_float(name: &str) -> bool {
    matches!(name, "float32" | "float64")
}

impl IndividualTypeDesc {
    /// The description of `info` from its definition.
    pub fn of(info: &TypeInfo) -> Result<IndividualTypeDesc, DescribeError> {
        let mut fields = Vec::new();
        for line in info.definition.lines() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let bad = |reason| DescribeError {
                type_name: info.full_name(),
                line: line.to_owned(),
                reason,
            };
            let mut words = line.splitn(3, char::is_whitespace);
            let (Some(ty), Some(name)) = (words.next(), words.next()) else {
                return Err(bad("expected `TYPE NAME [DEFAULT]`"));
            };
            if name.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
                continue; // a constant: not a field of the description
            }
            let default = words.next().map(str::trim).unwrap_or("");
            let (base, array) = match ty.split_once('[') {
                Some((b, rest)) => (
                    b,
                    Some(rest.strip_suffix(']').ok_or_else(|| bad("no ']'"))?),
                ),
                None => (ty, None),
            };
            let (base, string_capacity) = match base.split_once("<=") {
                Some((b, n)) => (b, n.parse::<u64>().map_err(|_| bad("bad string bound"))?),
                None => (base, 0),
            };
            let (mut type_id, nested_type_name) = match primitive_id(base) {
                Some(id) => (id, String::new()),
                None => {
                    let (pkg, name) = base.split_once('/').ok_or_else(|| bad("unknown type"))?;
                    let dep = info
                        .deps
                        .iter()
                        .find(|d| d.package == pkg && d.name == name)
                        .ok_or_else(|| bad("nested type not among the deps"))?;
                    (NESTED_TYPE, dep.full_name())
                }
            };
            if string_capacity > 0 {
                type_id += BOUNDED_STRING_OFFSET;
            }
            let capacity = match array {
                None => 0,
                Some("") => {
                    type_id += UNBOUNDED_SEQUENCE_OFFSET;
                    0
                }
                Some(bound) => {
                    let (offset, n) = match bound.strip_prefix("<=") {
                        Some(n) => (BOUNDED_SEQUENCE_OFFSET, n),
                        None => (ARRAY_OFFSET, bound),
                    };
                    type_id += offset;
                    n.parse().map_err(|_| bad("bad array size"))?
                }
            };
            // rosidl prints defaults as Python does: `0.0` for a float, `True` for a bool.
            let default_value = match (default, array.is_none()) {
                ("", _) => String::new(),
                (d, true) if is_float(base) => d
                    .parse::<f64>()
                    .map(|v| format!("{v:?}"))
                    .map_err(|_| bad("bad float default"))?,
                ("true", true) if base == "bool" => "True".to_owned(),
                ("false", true) if base == "bool" => "False".to_owned(),
                (d, _) => d.to_owned(),
            };
            fields.push(FieldDesc {
                name: name.to_owned(),
                field_type: FieldTypeDesc {
                    type_id,
                    capacity,
                    string_capacity,
                    nested_type_name,
                },
                default_value,
            });
        }
        Ok(IndividualTypeDesc {
            type_name: info.full_name(),
            fields,
        })
    }
}

impl TypeDesc {
    /// `info` and every type reached through its fields.
    pub fn of(info: &TypeInfo) -> Result<TypeDesc, DescribeError> {
        let mut seen: Vec<&TypeInfo> = Vec::new();
        let mut queue: Vec<&TypeInfo> = info.deps.to_vec();
        while let Some(t) = queue.pop() {
            if seen.iter().any(|s| s.full_name() == t.full_name()) {
                continue;
            }
            seen.push(t);
            queue.extend(t.deps.iter().copied());
        }
        seen.sort_by_key(|t| t.full_name());
        Ok(TypeDesc {
            type_description: IndividualTypeDesc::of(info)?,
            referenced_type_descriptions: seen
                .into_iter()
                .map(IndividualTypeDesc::of)
                .collect::<Result<_, _>>()?,
        })
    }

    /// The REP 2011 hash, `RIHS01_` + 64 lowercase hex digits.
    pub fn hash(&self) -> String {
        let digest = Sha256::digest(self.hashable_json().as_bytes());
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        format!("RIHS01_{hex}")
    }

    /// The JSON the hash is taken over (no default values).
    pub fn hashable_json(&self) -> String {
        format!(
            "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
            individual_json(&self.type_description),
            self.referenced_type_descriptions
                .iter()
                .map(individual_json)
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

/// The hash of `info`'s type description.
pub fn type_hash(info: &TypeInfo) -> Result<String, DescribeError> {
    TypeDesc::of(info).map(|d| d.hash())
}

/// A JSON string literal with Python's `ensure_ascii` escapes.
fn json_str(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_ascii() && !c.is_ascii_control() => out.push(c),
            c => {
                let mut units = [0u16; 2];
                for u in c.encode_utf16(&mut units) {
                    out.push_str(&format!("\\u{u:04x}"));
                }
            }
        }
    }
    out.push('"');
    out
}

fn individual_json(t: &IndividualTypeDesc) -> String {
    let fields: Vec<String> = t
        .fields
        .iter()
        .map(|f| {
            format!(
                "{{\"name\": {}, \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": {}}}}}",
                json_str(&f.name),
                f.field_type.type_id,
                f.field_type.capacity,
                f.field_type.string_capacity,
                json_str(&f.field_type.nested_type_name)
            )
        })
        .collect();
    format!(
        "{{\"type_name\": {}, \"fields\": [{}]}}",
        json_str(&t.type_name),
        fields.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Odometry, Quaternion, Range, RosMsg, Twist};

    #[test]
    fn fields_constants_arrays_and_defaults() {
        let range = IndividualTypeDesc::of(Range::INFO).unwrap();
        let names: Vec<&str> = range.fields.iter().map(|f| f.name.as_str()).collect();
        // ULTRASOUND and INFRARED are constants, not fields.
        assert_eq!(
            names,
            [
                "header",
                "radiation_type",
                "field_of_view",
                "min_range",
                "max_range",
                "range",
                "variance"
            ]
        );
        assert_eq!(
            range.fields[0].field_type.nested_type_name,
            "std_msgs/msg/Header"
        );
        assert_eq!(range.fields[1].field_type.type_id, 3); // uint8
        assert_eq!(range.fields[2].field_type.type_id, 10); // float32 = FLOAT
        let odom = TypeDesc::of(Odometry::INFO).unwrap();
        let pose = odom
            .referenced_type_descriptions
            .iter()
            .find(|t| t.type_name == "geometry_msgs/msg/PoseWithCovariance")
            .unwrap();
        // float64[36]: DOUBLE (11) + 48 (fixed array), capacity 36.
        assert_eq!(
            pose.fields[1].field_type,
            FieldTypeDesc {
                type_id: 59,
                capacity: 36,
                string_capacity: 0,
                nested_type_name: String::new()
            }
        );
        let q = IndividualTypeDesc::of(Quaternion::INFO).unwrap();
        assert_eq!(q.fields[3].default_value, "1.0");
    }

    #[test]
    fn referenced_types_are_each_once_and_sorted() {
        let odom = TypeDesc::of(Odometry::INFO).unwrap();
        let names: Vec<&str> = odom
            .referenced_type_descriptions
            .iter()
            .map(|t| t.type_name.as_str())
            .collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(names, sorted);
        assert!(names.contains(&"builtin_interfaces/msg/Time"));
        assert!(!names.contains(&"nav_msgs/msg/Odometry"));
    }

    #[test]
    fn hashable_json_has_python_separators_and_no_defaults() {
        let t = TypeDesc::of(Twist::INFO).unwrap();
        let json = t.hashable_json();
        assert!(json.starts_with(
            "{\"type_description\": {\"type_name\": \"geometry_msgs/msg/Twist\", \"fields\": [{\"name\": \"linear\", \"type\": {\"type_id\": 1, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"geometry_msgs/msg/Vector3\"}}"
        ), "{json}");
        assert!(!json.contains("default_value"));
        let hash = t.hash();
        assert!(
            hash.starts_with("RIHS01_") && hash.len() == 7 + 64,
            "{hash}"
        );
    }
}
