//! type_description_interfaces (REP 2011): the wire form of type descriptions and the
//! `~/get_type_description` service every Jazzy node serves.

use serde::{Deserialize, Serialize};

use crate::schema::{RosMsg, TypeInfo, ros_msg};
use crate::type_description::{FieldDesc, IndividualTypeDesc, TypeDesc};

/// type_description_interfaces/msg/FieldType.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct FieldType {
    /// `FIELD_TYPE_*` id.
    pub type_id: u8,
    /// Array size or sequence bound; 0 for none.
    pub capacity: u64,
    /// Bound of a bounded string; 0 for none.
    pub string_capacity: u64,
    /// Full name of a nested type, else empty.
    pub nested_type_name: String,
}
ros_msg!(
    FieldType,
    "type_description_interfaces",
    "FieldType",
    "uint8 type_id 0\nuint64 capacity\nuint64 string_capacity\nstring<=255 nested_type_name\n",
    []
);

/// type_description_interfaces/msg/Field.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct Field {
    /// Field name.
    pub name: String,
    /// Its type (the `.msg` field is named `type`).
    pub field_type: FieldType,
    /// Default value as text, else empty.
    pub default_value: String,
}
ros_msg!(
    Field,
    "type_description_interfaces",
    "Field",
    "string name\ntype_description_interfaces/FieldType type\nstring default_value\n",
    [FieldType]
);

/// type_description_interfaces/msg/IndividualTypeDescription.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct IndividualTypeDescription {
    /// Full type name.
    pub type_name: String,
    /// Fields in order.
    pub fields: Vec<Field>,
}
ros_msg!(
    IndividualTypeDescription,
    "type_description_interfaces",
    "IndividualTypeDescription",
    "string<=255 type_name\ntype_description_interfaces/Field[] fields\n",
    [Field]
);

/// type_description_interfaces/msg/TypeDescription.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct TypeDescription {
    /// The type.
    pub type_description: IndividualTypeDescription,
    /// Every type it reaches, sorted by name.
    pub referenced_type_descriptions: Vec<IndividualTypeDescription>,
}
ros_msg!(
    TypeDescription,
    "type_description_interfaces",
    "TypeDescription",
    "type_description_interfaces/IndividualTypeDescription type_description\ntype_description_interfaces/IndividualTypeDescription[] referenced_type_descriptions\n",
    [IndividualTypeDescription]
);

/// type_description_interfaces/msg/TypeSource.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct TypeSource {
    /// Full type name.
    pub type_name: String,
    /// `msg` (the source is the `.msg` text).
    pub encoding: String,
    /// The source text.
    pub raw_file_contents: String,
}
ros_msg!(
    TypeSource,
    "type_description_interfaces",
    "TypeSource",
    "string type_name\nstring encoding\nstring raw_file_contents\n",
    []
);

/// type_description_interfaces/msg/KeyValue.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}
ros_msg!(
    KeyValue,
    "type_description_interfaces",
    "KeyValue",
    "string key\nstring value\n",
    []
);

/// type_description_interfaces/srv/GetTypeDescription request.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct GetTypeDescriptionRequest {
    /// Full type name asked for.
    pub type_name: String,
    /// Its `RIHS01_…` hash: the key rcl looks the type up by.
    pub type_hash: String,
    /// Whether to send the source text too.
    pub include_type_sources: bool,
}

impl RosMsg for GetTypeDescriptionRequest {
    const INFO: &'static TypeInfo = &TypeInfo {
        package: "type_description_interfaces",
        kind: "srv",
        name: "GetTypeDescription_Request",
        definition: "string type_name\nstring type_hash\nbool include_type_sources true\n",
        deps: &[],
        frame_fields: &[],
    };
}

/// type_description_interfaces/srv/GetTypeDescription response.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct GetTypeDescriptionResponse {
    /// Whether the type was found.
    pub successful: bool,
    /// Why not, else empty.
    pub failure_reason: String,
    /// The description.
    pub type_description: TypeDescription,
    /// The sources, when asked for.
    pub type_sources: Vec<TypeSource>,
    /// Nothing here.
    pub extra_information: Vec<KeyValue>,
}

impl RosMsg for GetTypeDescriptionResponse {
    const INFO: &'static TypeInfo = &TypeInfo {
        package: "type_description_interfaces",
        kind: "srv",
        name: "GetTypeDescription_Response",
        definition: "bool successful\nstring failure_reason\ntype_description_interfaces/TypeDescription type_description\ntype_description_interfaces/TypeSource[] type_sources\ntype_description_interfaces/KeyValue[] extra_information\n",
        deps: &[TypeDescription::INFO, TypeSource::INFO, KeyValue::INFO],
        frame_fields: &[],
    };
}

impl From<&FieldDesc> for Field {
    fn from(f: &FieldDesc) -> Field {
        Field {
            name: f.name.clone(),
            field_type: FieldType {
                type_id: f.field_type.type_id,
                capacity: f.field_type.capacity,
                string_capacity: f.field_type.string_capacity,
                nested_type_name: f.field_type.nested_type_name.clone(),
            },
            default_value: f.default_value.clone(),
        }
    }
}

impl From<&IndividualTypeDesc> for IndividualTypeDescription {
    fn from(t: &IndividualTypeDesc) -> IndividualTypeDescription {
        IndividualTypeDescription {
            type_name: t.type_name.clone(),
            fields: t.fields.iter().map(Field::from).collect(),
        }
    }
}

impl From<&TypeDesc> for TypeDescription {
    fn from(t: &TypeDesc) -> TypeDescription {
        TypeDescription {
            type_description: (&t.type_description).into(),
            referenced_type_descriptions: t
                .referenced_type_descriptions
                .iter()
                .map(IndividualTypeDescription::from)
                .collect(),
        }
    }
}
