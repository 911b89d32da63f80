//! ROS 2 parameters: values, `--params-file` YAML, precedence, and typed node `Params`.
//!
//! A node declares its parameters as one serde struct with defaults (`Default`) and a
//! `validate` method. The runtime flattens the defaults into dotted names (a nested struct
//! field `pid.kp` is the ROS parameter `pid.kp`), overlays the params files in command-line
//! order and then the `-p` values (ROS 2 precedence: file < command line), and rebuilds the
//! struct. Every key must be declared and of the declared type (an integer is accepted for
//! a double); anything else stops the node with one line naming the key, where it came from
//! and what was expected.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde_json::Value as Json;
use serde_yaml_ng::Value as Yaml;

use crate::{FRAME_PREFIX, NodeParams, USE_SIM_TIME, is_runtime_param};

/// A parameter value of one of the ROS 2 parameter types (byte arrays are not used here).
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// `bool`.
    Bool(bool),
    /// `integer` (int64).
    Int(i64),
    /// `double`.
    Double(f64),
    /// `string`.
    Str(String),
    /// `bool[]`.
    BoolArray(Vec<bool>),
    /// `integer[]`.
    IntArray(Vec<i64>),
    /// `double[]`.
    DoubleArray(Vec<f64>),
    /// `string[]`.
    StrArray(Vec<String>),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Int(i) => write!(f, "{i}"),
            ParamValue::Double(d) => write!(f, "{d:?}"),
            ParamValue::Str(s) => write!(f, "{s:?}"),
            ParamValue::BoolArray(v) => write!(f, "{v:?}"),
            ParamValue::IntArray(v) => write!(f, "{v:?}"),
            ParamValue::DoubleArray(v) => write!(f, "{v:?}"),
            ParamValue::StrArray(v) => write!(f, "{v:?}"),
        }
    }
}

/// Why a YAML value (a `-p` value or a params-file entry) is not a parameter value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParamValueError {
    /// The `-p` text does not parse as YAML.
    #[error("not YAML: {reason}")]
    NotYaml {
        /// The parser's message, with line and column.
        reason: String,
    },
    /// A number that converts to neither an int64 nor a double.
    #[error("number {number} is out of the int64 range")]
    OutOfRange {
        /// The number as YAML read it.
        number: serde_yaml_ng::Number,
    },
    /// A YAML null inside a params file or a sequence.
    #[error("a null value is not a parameter value")]
    Null,
    /// A YAML mapping where a value belongs.
    #[error("a mapping is not a parameter value")]
    Mapping,
    /// A sequence mixing element types (only integers and doubles mix, as doubles).
    #[error("array elements must all be of one type")]
    MixedArray,
}

impl ParamValue {
    /// The ROS 2 type name, as `ros2 param describe` prints it.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Int(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::Str(_) => "string",
            ParamValue::BoolArray(_) => "bool array",
            ParamValue::IntArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StrArray(_) => "string array",
        }
    }

    /// Parses a `-p name:=TEXT` value as YAML.
    pub fn from_yaml_text(text: &str) -> Result<ParamValue, ParamValueError> {
        let y: Yaml = serde_yaml_ng::from_str(text).map_err(|e| ParamValueError::NotYaml {
            reason: e.to_string(),
        })?;
        match y {
            // `-p name:=` is an empty string, as in rcl.
            Yaml::Null => Ok(ParamValue::Str(String::new())),
            other => ParamValue::from_yaml(&other),
        }
    }

    /// Converts a YAML scalar or homogeneous sequence.
    pub fn from_yaml(y: &Yaml) -> Result<ParamValue, ParamValueError> {
        Ok(match y {
            Yaml::Bool(b) => ParamValue::Bool(*b),
            Yaml::Number(n) => {
                if let Some(i) = n.as_i64() {
                    ParamValue::Int(i)
                } else if let Some(f) = n.as_f64() {
                    ParamValue::Double(f)
                } else {
                    return Err(ParamValueError::OutOfRange { number: n.clone() });
                }
            }
            Yaml::String(s) => ParamValue::Str(s.clone()),
            Yaml::Sequence(items) => Self::array_from(items)?,
            Yaml::Tagged(t) => return ParamValue::from_yaml(&t.value),
            Yaml::Null => return Err(ParamValueError::Null),
            Yaml::Mapping(_) => return Err(ParamValueError::Mapping),
        })
    }

    fn array_from(items: &[Yaml]) -> Result<ParamValue, ParamValueError> {
        let scalars: Vec<ParamValue> = items
            .iter()
            .map(ParamValue::from_yaml)
            .collect::<Result<_, _>>()?;
        let all = |pred: fn(&ParamValue) -> bool| scalars.iter().all(pred);
        if scalars.is_empty() {
            // An empty list fits any array type; the declared type decides (see `coerce`).
            return Ok(ParamValue::StrArray(Vec::new()));
        }
        if all(|v| matches!(v, ParamValue::Bool(_))) {
            Ok(ParamValue::BoolArray(
                scalars.iter().filter_map(ParamValue::as_bool).collect(),
            ))
        } else if all(|v| matches!(v, ParamValue::Int(_))) {
            Ok(ParamValue::IntArray(
                scalars.iter().filter_map(ParamValue::as_int).collect(),
            ))
        } else if all(|v| matches!(v, ParamValue::Int(_) | ParamValue::Double(_))) {
            Ok(ParamValue::DoubleArray(
                scalars.iter().filter_map(ParamValue::as_f64).collect(),
            ))
        } else if all(|v| matches!(v, ParamValue::Str(_))) {
            Ok(ParamValue::StrArray(
                scalars
                    .into_iter()
                    .filter_map(|v| v.as_str().map(str::to_owned))
                    .collect(),
            ))
        } else {
            Err(ParamValueError::MixedArray)
        }
    }

    fn as_bool(&self) -> Option<bool> {
        if let ParamValue::Bool(b) = self {
            Some(*b)
        } else {
            None
        }
    }
    fn as_int(&self) -> Option<i64> {
        if let ParamValue::Int(i) = self {
            Some(*i)
        } else {
            None
        }
    }
    fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Double(d) => Some(*d),
            ParamValue::Int(i) => Some(*i as f64),
            _ => None,
        }
    }
    fn as_str(&self) -> Option<&str> {
        if let ParamValue::Str(s) = self {
            Some(s)
        } else {
            None
        }
    }

    /// Converts `self` to the type of `declared`, if ROS 2 would accept it there: the same
    /// type, an integer for a double, integers for doubles, or an empty list for any array.
    pub fn coerce_to(&self, declared: &ParamValue) -> Option<ParamValue> {
        use ParamValue as P;
        match (declared, self) {
            (P::Bool(_), P::Bool(_))
            | (P::Int(_), P::Int(_))
            | (P::Double(_), P::Double(_))
            | (P::Str(_), P::Str(_))
            | (P::BoolArray(_), P::BoolArray(_))
            | (P::IntArray(_), P::IntArray(_))
            | (P::DoubleArray(_), P::DoubleArray(_))
            | (P::StrArray(_), P::StrArray(_)) => Some(self.clone()),
            (P::Double(_), P::Int(i)) => Some(P::Double(*i as f64)),
            (P::DoubleArray(_), P::IntArray(v)) => {
                Some(P::DoubleArray(v.iter().map(|i| *i as f64).collect()))
            }
            (P::BoolArray(_), P::StrArray(v)) if v.is_empty() => Some(P::BoolArray(vec![])),
            (P::IntArray(_), P::StrArray(v)) if v.is_empty() => Some(P::IntArray(vec![])),
            (P::DoubleArray(_), P::StrArray(v)) if v.is_empty() => Some(P::DoubleArray(vec![])),
            _ => None,
        }
    }

    fn to_json(&self) -> Json {
        match self {
            ParamValue::Bool(b) => Json::from(*b),
            ParamValue::Int(i) => Json::from(*i),
            ParamValue::Double(d) => float_json(*d),
            ParamValue::Str(s) => Json::from(s.clone()),
            ParamValue::BoolArray(v) => Json::from(v.clone()),
            ParamValue::IntArray(v) => Json::from(v.clone()),
            ParamValue::DoubleArray(v) => Json::Array(v.iter().map(|d| float_json(*d)).collect()),
            ParamValue::StrArray(v) => Json::from(v.clone()),
        }
    }

    fn from_json(j: &Json) -> Option<ParamValue> {
        Some(match j {
            Json::Bool(b) => ParamValue::Bool(*b),
            Json::Number(n) if n.is_i64() || n.is_u64() => ParamValue::Int(n.as_i64()?),
            Json::Number(n) => ParamValue::Double(n.as_f64()?),
            Json::String(s) => ParamValue::Str(s.clone()),
            Json::Array(items) => {
                let yaml: Vec<Yaml> = items
                    .iter()
                    .map(|i| serde_yaml_ng::to_value(i).ok())
                    .collect::<Option<_>>()?;
                ParamValue::array_from(&yaml).ok()?
            }
            Json::Null | Json::Object(_) => return None,
        })
    }
}

// JSON has no NaN or infinity; they are carried as strings through the struct round trip
// and rejected by `validate` where they make no sense (see `non_finite_json`).
fn float_json(d: f64) -> Json {
    serde_json::Number::from_f64(d).map_or_else(|| Json::from(format!("{d}")), Json::Number)
}

/// Where a parameter's value came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// The node's built-in default.
    Default,
    /// A `--params-file`.
    File(PathBuf),
    /// A `-p` on the command line.
    CommandLine,
    /// A parameter service call at run time.
    Service,
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::Default => f.write_str("default"),
            Source::File(p) => write!(f, "{}", p.display()),
            Source::CommandLine => f.write_str("command line (-p)"),
            Source::Service => f.write_str("set_parameters"),
        }
    }
}

/// Why parameters could not be loaded or set. Each message is one line naming the key,
/// the source and the expectation.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamError {
    /// The params file cannot be read.
    #[error("{}: cannot read params file: {reason}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// The params file is not YAML.
    #[error("{}: not valid YAML: {reason}", path.display())]
    Yaml {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        reason: String,
    },
    /// The params file is YAML but not of the ROS 2 shape.
    #[error("{}: {reason}", path.display())]
    Shape {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An undeclared parameter.
    #[error("{origin}: unknown parameter '{key}' for node {node} (declared: {known})")]
    Unknown {
        /// Where it was given.
        origin: Source,
        /// Its name.
        key: String,
        /// Fully qualified node name.
        node: String,
        /// The declared names.
        known: String,
    },
    /// A value of the wrong type.
    #[error("{origin}: parameter '{key}' = {value}: expected {expected}, got {got}")]
    Type {
        /// Where it was given.
        origin: Source,
        /// Its name.
        key: String,
        /// The value given.
        value: String,
        /// The declared type.
        expected: &'static str,
        /// The given type.
        got: &'static str,
    },
    /// A `set_parameters` that would change a parameter's type (refused as in rclcpp).
    #[error(
        "set_parameters: parameter '{key}' is of type {declared}; setting it to {got} is not allowed"
    )]
    TypeChange {
        /// Its name.
        key: String,
        /// The declared type.
        declared: &'static str,
        /// The type of the value sent.
        got: &'static str,
    },
    /// A value `validate` refused.
    #[error("{origin}: parameter '{key}' = {value}: expected {expected}")]
    Invalid {
        /// Where the offending value came from.
        origin: Source,
        /// Its name.
        key: String,
        /// The value.
        value: String,
        /// What was expected.
        expected: String,
    },
}

/// Flattened parameters: dotted name → value, with where each value came from.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamTable {
    values: BTreeMap<String, (ParamValue, Source)>,
}

/// Why a `frame_prefix` is refused. The text is what a prefix should be: it follows
/// "expected" in [`ParamError::Invalid`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FramePrefixError {
    /// A leading `/`.
    #[error("a prefix without a leading '/' (tf2 frame ids never start with '/'), e.g. robot1/")]
    LeadingSlash,
    /// An empty path segment.
    #[error("a prefix without '//', e.g. robot1/")]
    DoubleSlash,
    /// A character a tf2 frame id does not take (a space, say).
    #[error("a prefix of letters, digits, '_', '-', '.' and '/', e.g. robot1/")]
    Character,
}

/// Checks a `frame_prefix`: empty, or a tf2 frame id start (letters, digits, `_`, `-`, `.`,
/// `/`) that does not start with `/` (tf2 frame ids never do) and has no `//`.
pub fn check_frame_prefix(prefix: &str) -> Result<(), FramePrefixError> {
    if prefix.starts_with('/') {
        return Err(FramePrefixError::LeadingSlash);
    }
    if prefix.contains("//") {
        return Err(FramePrefixError::DoubleSlash);
    }
    if !prefix
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
    {
        return Err(FramePrefixError::Character);
    }
    Ok(())
}

impl ParamTable {
    /// The defaults of `P`, plus `use_sim_time = false` and `frame_prefix = ""`.
    pub fn defaults<P: NodeParams>() -> ParamTable {
        let mut values = BTreeMap::new();
        if let Ok(json) = serde_json::to_value(P::default()) {
            flatten_json("", &json, &mut values);
        }
        values.insert(
            USE_SIM_TIME.to_owned(),
            (ParamValue::Bool(false), Source::Default),
        );
        values.insert(
            FRAME_PREFIX.to_owned(),
            (ParamValue::Str(String::new()), Source::Default),
        );
        ParamTable { values }
    }

    /// `frame_prefix`, checked by [`check_frame_prefix`]; the error names where it came from.
    pub fn frame_prefix(&self) -> Result<String, ParamError> {
        match self.values.get(FRAME_PREFIX) {
            Some((ParamValue::Str(p), source)) => match check_frame_prefix(p) {
                Ok(()) => Ok(p.clone()),
                Err(expected) => Err(ParamError::Invalid {
                    origin: source.clone(),
                    key: FRAME_PREFIX.to_owned(),
                    value: format!("{p:?}"),
                    expected: expected.to_string(),
                }),
            },
            _ => Ok(String::new()),
        }
    }

    /// All (name, value) pairs in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &ParamValue)> {
        self.values.iter().map(|(k, (v, _))| (k.as_str(), v))
    }

    /// One value.
    pub fn get(&self, key: &str) -> Option<&ParamValue> {
        self.values.get(key).map(|(v, _)| v)
    }

    /// `use_sim_time`.
    pub fn use_sim_time(&self) -> bool {
        matches!(self.get(USE_SIM_TIME), Some(ParamValue::Bool(true)))
    }

    /// Sets one declared parameter, type-checked; `strict = false` skips undeclared keys
    /// (for `/**` wildcard sections shared by nodes with different parameters).
    pub fn set(
        &mut self,
        key: &str,
        value: &ParamValue,
        source: Source,
        node: &str,
        strict: bool,
    ) -> Result<(), ParamError> {
        let Some((declared, _)) = self.values.get(key) else {
            if !strict {
                return Ok(());
            }
            return Err(ParamError::Unknown {
                origin: source,
                key: key.to_owned(),
                node: node.to_owned(),
                known: self.values.keys().cloned().collect::<Vec<_>>().join(", "),
            });
        };
        // rclcpp refuses a set_parameters that changes a parameter's type (an integer for a
        // double included); from a params file or `-p`, a whole number for a double is fine.
        if source == Source::Service
            && std::mem::discriminant(declared) != std::mem::discriminant(value)
        {
            return Err(ParamError::TypeChange {
                key: key.to_owned(),
                declared: declared.type_name(),
                got: value.type_name(),
            });
        }
        let coerced = value.coerce_to(declared).ok_or_else(|| ParamError::Type {
            origin: source.clone(),
            key: key.to_owned(),
            value: value.to_string(),
            expected: declared.type_name(),
            got: value.type_name(),
        })?;
        self.values.insert(key.to_owned(), (coerced, source));
        Ok(())
    }

    /// Rebuilds the typed struct and validates it.
    pub fn to_params<P: NodeParams>(&self) -> Result<P, ParamError> {
        let mut root = Json::Object(Default::default());
        for (key, (value, _)) in &self.values {
            if is_runtime_param(key) && !declares::<P>(key) {
                continue;
            }
            insert_dotted(&mut root, key, value.to_json());
        }
        // serde_path_to_error names the field a value did not fit (an enum variant that
        // does not exist, a NaN where a number is needed), so the message can name the key,
        // its value and where it came from.
        let params: P = serde_path_to_error::deserialize(root).map_err(|e| {
            let key = e.path().to_string();
            let entry = self.values.get(&key);
            let (value, origin) = entry
                .map(|(v, s)| (v.to_string(), s.clone()))
                .unwrap_or_else(|| ("?".into(), Source::Default));
            let inner = e.into_inner().to_string();
            // serde's text is "unknown variant `x`, expected one of `a`, `b`": keep the list
            // (an empty variant, policy_executor's `task: ""`, is written as `""`).
            // A NaN or infinity reaches serde as text (see `float_json`), so its "expected
            // f64" would read as if the value were not a number at all.
            let non_finite = matches!(entry, Some((ParamValue::Double(d), _)) if !d.is_finite());
            let expected = if non_finite {
                "a finite number (NaN and infinity are not accepted here)".to_owned()
            } else {
                inner
                    .split_once("expected ")
                    .map_or(inner.clone(), |(_, rest)| {
                        rest.replace("``", "\"\"").replace('`', "")
                    })
            };
            ParamError::Invalid {
                origin,
                key,
                value,
                expected,
            }
        })?;
        params.validate().map_err(|bad| {
            let (value, source) = self
                .values
                .get(&bad.key)
                .map(|(v, s)| (v.to_string(), s.clone()))
                .unwrap_or_else(|| ("?".into(), Source::Default));
            ParamError::Invalid {
                origin: source,
                key: bad.key,
                value,
                expected: bad.expected,
            }
        })?;
        Ok(params)
    }

    /// Applies every params file, then the command-line values (ROS 2 precedence), for the
    /// node with fully qualified name `fqn` (e.g. `/robot1/sim`).
    pub fn load(
        &mut self,
        fqn: &str,
        files: &[PathBuf],
        cli: &[(Option<String>, String, ParamValue)],
    ) -> Result<(), ParamError> {
        for path in files {
            for (key, value, strict) in read_params_file(path, fqn)? {
                self.set(&key, &value, Source::File(path.clone()), fqn, strict)?;
            }
        }
        let base = fqn.rsplit('/').next().unwrap_or(fqn);
        for (node, key, value) in cli {
            if node.as_deref().is_none_or(|n| n == base) {
                self.set(key, value, Source::CommandLine, fqn, true)?;
            }
        }
        Ok(())
    }
}

/// Whether `P` has a field `key` of its own (a node may read `use_sim_time` itself).
fn declares<P: NodeParams>(key: &str) -> bool {
    serde_json::to_value(P::default())
        .ok()
        .and_then(|j| j.get(key).cloned())
        .is_some()
}

fn flatten_json(prefix: &str, j: &Json, out: &mut BTreeMap<String, (ParamValue, Source)>) {
    match j {
        Json::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten_json(&key, v, out);
            }
        }
        other => {
            if let Some(v) = ParamValue::from_json(other) {
                out.insert(prefix.to_owned(), (v, Source::Default));
            }
        }
    }
}

fn insert_dotted(root: &mut Json, key: &str, value: Json) {
    let mut node = root;
    let mut parts = key.split('.').peekable();
    while let Some(part) = parts.next() {
        let Json::Object(map) = node else { return };
        if parts.peek().is_none() {
            map.insert(part.to_owned(), value);
            return;
        }
        node = map
            .entry(part.to_owned())
            .or_insert_with(|| Json::Object(Default::default()));
    }
}

/// The largest params file read [bytes]: ours are a few kB; `/dev/zero` is refused after
/// this much instead of growing without end.
pub const MAX_PARAMS_FILE_BYTES: u64 = 4 << 20;

/// Reads the `(key, value, strict)` entries of `path` that apply to node `fqn`, in file order.
/// `strict` is false for entries from wildcard sections (`/**`, `/*/x`).
pub fn read_params_file(
    path: &Path,
    fqn: &str,
) -> Result<Vec<(String, ParamValue, bool)>, ParamError> {
    let text = crate::files::read_text_capped(path, MAX_PARAMS_FILE_BYTES).map_err(|e| {
        ParamError::Read {
            path: path.to_owned(),
            reason: e.to_string(),
        }
    })?;
    let doc: Yaml = serde_yaml_ng::from_str(&text).map_err(|e| ParamError::Yaml {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    let shape = |reason: String| ParamError::Shape {
        path: path.to_owned(),
        reason,
    };
    let Yaml::Mapping(top) = doc else {
        return Err(shape(
            "expected a mapping of node names to 'ros__parameters'".into(),
        ));
    };
    let mut out = Vec::new();
    walk_sections(&top, "", &mut |pattern, params| {
        let wildcard = pattern.contains('*');
        if !node_pattern_matches(pattern, fqn) {
            return Ok(());
        }
        let Yaml::Mapping(map) = params else {
            return Err(shape(format!(
                "'{pattern}: ros__parameters' must be a mapping"
            )));
        };
        flatten_yaml("", map, &mut |key, y| {
            let value = ParamValue::from_yaml(y).map_err(|reason| {
                shape(format!("parameter '{key}' under '{pattern}': {reason}"))
            })?;
            out.push((key, value, !wildcard));
            Ok(())
        })
    })
    .map_err(|e| match e {
        WalkError::Param(p) => p,
        WalkError::Shape(reason) => shape(reason),
    })?;
    Ok(out)
}

enum WalkError {
    Param(ParamError),
    Shape(String),
}

impl From<ParamError> for WalkError {
    fn from(e: ParamError) -> Self {
        WalkError::Param(e)
    }
}

fn yaml_key(k: &Yaml) -> Option<String> {
    match k {
        Yaml::String(s) => Some(s.clone()),
        Yaml::Number(n) => Some(n.to_string()),
        Yaml::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

/// Walks node sections: `name:` or `/ns/name:` or nested `/ns: name:`, down to
/// `ros__parameters`, calling `f(pattern, params)` with the joined node pattern.
fn walk_sections(
    map: &serde_yaml_ng::Mapping,
    prefix: &str,
    f: &mut dyn FnMut(&str, &Yaml) -> Result<(), ParamError>,
) -> Result<(), WalkError> {
    for (k, v) in map {
        let key = yaml_key(k).ok_or_else(|| WalkError::Shape(format!("bad key {k:?}")))?;
        if key == "ros__parameters" {
            if prefix.is_empty() {
                return Err(WalkError::Shape(
                    "'ros__parameters' needs a node name above it".into(),
                ));
            }
            f(prefix, v)?;
            continue;
        }
        let joined = if prefix.is_empty() {
            key.clone()
        } else {
            format!(
                "{}/{}",
                prefix.trim_end_matches('/'),
                key.trim_start_matches('/')
            )
        };
        match v {
            Yaml::Mapping(inner) => walk_sections(inner, &joined, f)?,
            _ => {
                return Err(WalkError::Shape(format!(
                    "'{joined}' must hold 'ros__parameters:' (node sections are mappings)"
                )));
            }
        }
    }
    Ok(())
}

fn flatten_yaml(
    prefix: &str,
    map: &serde_yaml_ng::Mapping,
    f: &mut dyn FnMut(String, &Yaml) -> Result<(), ParamError>,
) -> Result<(), ParamError> {
    for (k, v) in map {
        let name = yaml_key(k).unwrap_or_default();
        let key = if prefix.is_empty() {
            name
        } else {
            format!("{prefix}.{name}")
        };
        match v {
            Yaml::Mapping(inner) => flatten_yaml(&key, inner, f)?,
            other => f(key, other)?,
        }
    }
    Ok(())
}

/// Matches a params-file node key against a fully qualified node name, as rcl does:
/// a key without a leading `/` is taken from the root; `*` matches one name token and
/// `**` any number of them (`/**` matches every node).
pub fn node_pattern_matches(pattern: &str, fqn: &str) -> bool {
    let pat: Vec<&str> = pattern
        .trim_start_matches('/')
        .split('/')
        .filter(|s| !s.is_empty())
        .collect();
    let name: Vec<&str> = fqn
        .trim_start_matches('/')
        .split('/')
        .filter(|s| !s.is_empty())
        .collect();
    fn go(p: &[&str], n: &[&str]) -> bool {
        match p.first() {
            None => n.is_empty(),
            Some(&"**") => (0..=n.len()).any(|skip| go(&p[1..], &n[skip..])),
            Some(&"*") => !n.is_empty() && go(&p[1..], &n[1..]),
            Some(tok) => n.first() == Some(tok) && go(&p[1..], &n[1..]),
        }
    }
    go(&pat, &name)
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    use super::*;
    use crate::{Invalid, check_defaults_and_descriptions, check_positive, check_range};

    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        kp: f64,
        rate_hz: i64,
        frame: String,
        gains: Vec<f64>,
        pid: Pid,
    }
    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Pid {
        ki: f64,
    }
    impl Default for Demo {
        fn default() -> Self {
            Demo {
                kp: 1.0,
                rate_hz: 10,
                frame: "odom".into(),
                gains: vec![1.0],
                pid: Pid { ki: 0.5 },
            }
        }
    }
    impl NodeParams for Demo {
        fn validate(&self) -> Result<(), Invalid> {
            check_positive("rate_hz", self.rate_hz as f64)?;
            check_range("kp", self.kp, 0.0, 100.0)
        }
    }

    #[test]
    fn descriptions_are_checked_against_the_fields() {
        let good = [("kp", "[-] gain"), ("pid", "[-] nested")];
        assert_eq!(check_defaults_and_descriptions::<Demo>(&good), Ok(()));
        let bad = [("kp", "[-] gain"), ("kd", "[-] no such field")];
        let e = check_defaults_and_descriptions::<Demo>(&bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("'kd' is described but is not a parameter"),
            "{e}"
        );
    }

    fn write(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.yaml");
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    #[test]
    fn defaults_flatten_to_dotted_names_with_use_sim_time_and_frame_prefix() {
        let t = ParamTable::defaults::<Demo>();
        let names: Vec<_> = t.iter().map(|(k, _)| k.to_owned()).collect();
        assert_eq!(
            names,
            [
                "frame",
                "frame_prefix",
                "gains",
                "kp",
                "pid.ki",
                "rate_hz",
                "use_sim_time"
            ]
        );
        assert_eq!(t.to_params::<Demo>().unwrap(), Demo::default());
    }

    #[test]
    fn file_then_command_line_precedence() {
        let (_d, path) = write(
            "demo:\n  ros__parameters:\n    kp: 2.0\n    rate_hz: 20\n    pid:\n      ki: 0.1\n",
        );
        let mut t = ParamTable::defaults::<Demo>();
        t.load(
            "/demo",
            &[path],
            &[(None, "kp".into(), ParamValue::Double(3.0))],
        )
        .unwrap();
        let p: Demo = t.to_params().unwrap();
        assert_eq!((p.kp, p.rate_hz, p.pid.ki), (3.0, 20, 0.1));
    }

    #[test]
    fn wildcard_namespaced_and_other_node_sections() {
        let (_d, path) = write(
            "/**:\n  ros__parameters:\n    use_sim_time: true\n    other_nodes_key: 1\n\
             /robot1/demo:\n  ros__parameters:\n    kp: 4.0\n\
             /robot2:\n  demo:\n    ros__parameters:\n      kp: 9.0\n\
             sim:\n  ros__parameters:\n    wheel: 1.0\n",
        );
        let mut t = ParamTable::defaults::<Demo>();
        t.load("/robot1/demo", std::slice::from_ref(&path), &[])
            .unwrap();
        assert!(t.use_sim_time());
        assert_eq!(t.get("kp"), Some(&ParamValue::Double(4.0)));
        let mut t2 = ParamTable::defaults::<Demo>();
        t2.load("/robot2/demo", &[path], &[]).unwrap();
        assert_eq!(t2.get("kp"), Some(&ParamValue::Double(9.0)));
    }

    #[test]
    fn a_service_set_may_not_change_a_type_as_in_rclcpp() {
        let mut t = ParamTable::defaults::<Demo>();
        // `ros2 param set /demo kp 20` sends an integer for the double kp: refused, named.
        let e = t
            .set("kp", &ParamValue::Int(20), Source::Service, "/demo", true)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "set_parameters: parameter 'kp' is of type double; setting it to integer is not allowed"
        );
        assert_eq!(t.get("kp"), Some(&ParamValue::Double(1.0)));
        // The same whole number from the command line is a double, as before.
        t.set(
            "kp",
            &ParamValue::Int(20),
            Source::CommandLine,
            "/demo",
            true,
        )
        .unwrap();
        assert_eq!(t.get("kp"), Some(&ParamValue::Double(20.0)));
        t.set(
            "kp",
            &ParamValue::Double(2.5),
            Source::Service,
            "/demo",
            true,
        )
        .unwrap();
        assert_eq!(t.get("kp"), Some(&ParamValue::Double(2.5)));
    }

    #[test]
    fn integer_accepted_for_double_but_string_refused() {
        let (_d, path) = write("demo:\n  ros__parameters:\n    kp: 2\n");
        let mut t = ParamTable::defaults::<Demo>();
        t.load("/demo", std::slice::from_ref(&path), &[]).unwrap();
        assert_eq!(t.get("kp"), Some(&ParamValue::Double(2.0)));

        let (_d2, bad) = write("demo:\n  ros__parameters:\n    kp: fast\n");
        let err = ParamTable::defaults::<Demo>()
            .load("/demo", std::slice::from_ref(&bad), &[])
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "{}: parameter 'kp' = \"fast\": expected double, got string",
                bad.display()
            )
        );
    }

    #[test]
    fn unknown_key_names_key_file_and_node() {
        let (_d, path) = write("demo:\n  ros__parameters:\n    kpp: 2.0\n");
        let err = ParamTable::defaults::<Demo>()
            .load("/demo", std::slice::from_ref(&path), &[])
            .unwrap_err();
        let line = err.to_string();
        assert!(
            line.starts_with(&format!(
                "{}: unknown parameter 'kpp' for node /demo",
                path.display()
            )),
            "{line}"
        );
        assert!(!line.contains('\n'));
    }

    #[test]
    fn missing_file_and_broken_yaml_and_bad_shape() {
        let err = ParamTable::defaults::<Demo>()
            .load("/demo", &[PathBuf::from("/nonexistent/p.yaml")], &[])
            .unwrap_err();
        assert!(matches!(err, ParamError::Read { .. }));
        assert!(
            err.to_string()
                .starts_with("/nonexistent/p.yaml: cannot read params file")
        );

        let (_d, broken) = write("demo:\n  ros__parameters:\n    kp: [1, 2\n");
        let err = ParamTable::defaults::<Demo>()
            .load("/demo", &[broken], &[])
            .unwrap_err();
        assert!(matches!(err, ParamError::Yaml { .. }), "{err}");

        let (_d2, shape) = write("demo: 3\n");
        let err = ParamTable::defaults::<Demo>()
            .load("/demo", &[shape], &[])
            .unwrap_err();
        assert!(matches!(err, ParamError::Shape { .. }), "{err}");
    }

    #[test]
    fn validate_failure_names_the_source_of_the_bad_value() {
        let mut t = ParamTable::defaults::<Demo>();
        t.load(
            "/demo",
            &[],
            &[(None, "rate_hz".into(), ParamValue::Int(0))],
        )
        .unwrap();
        let err = t.to_params::<Demo>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "command line (-p): parameter 'rate_hz' = 0: expected a finite number > 0"
        );
    }

    #[test]
    fn a_nan_is_refused_as_not_finite_not_as_not_a_number() {
        // Issue 15, finding 9: `-p kp:=.nan` said `= NaN: expected f64`.
        let mut t = ParamTable::defaults::<Demo>();
        t.load(
            "/demo",
            &[],
            &[(None, "kp".into(), ParamValue::Double(f64::NAN))],
        )
        .unwrap();
        let err = t.to_params::<Demo>().unwrap_err().to_string();
        assert!(
            err.starts_with("command line (-p): parameter 'kp' = ")
                && err
                    .ends_with("expected a finite number (NaN and infinity are not accepted here)"),
            "{err}"
        );
    }

    #[test]
    fn an_endless_params_file_is_refused_after_the_cap() {
        // Issue 15, finding 5: `--params-file /dev/zero` grew 400 MB/s and never returned.
        let err = ParamTable::defaults::<Demo>()
            .load("/demo", &[PathBuf::from("/dev/zero")], &[])
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            format!(
                "/dev/zero: cannot read params file: larger than {MAX_PARAMS_FILE_BYTES} bytes: \
                 not a file of this kind"
            )
        );
        let dir = tempfile::tempdir().unwrap();
        let err = ParamTable::defaults::<Demo>()
            .load("/demo", &[dir.path().to_owned()], &[])
            .unwrap_err()
            .to_string();
        assert!(
            err.ends_with("cannot read params file: is a directory, not a file"),
            "{err}"
        );
    }

    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
    #[serde(rename_all = "snake_case")]
    enum Trigger {
        #[default]
        Odom,
        Timer,
    }

    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
    struct WithEnum {
        control_trigger: Trigger,
    }
    impl NodeParams for WithEnum {
        fn validate(&self) -> Result<(), Invalid> {
            Ok(())
        }
    }

    #[test]
    fn a_bad_enum_value_names_key_value_source_and_choices() {
        let mut t = ParamTable::defaults::<WithEnum>();
        t.load(
            "/c",
            &[],
            &[(
                None,
                "control_trigger".into(),
                ParamValue::Str("fast".into()),
            )],
        )
        .unwrap();
        let err = t.to_params::<WithEnum>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "command line (-p): parameter 'control_trigger' = \"fast\": expected odom or timer"
        );
    }

    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
    enum Expected {
        #[default]
        #[serde(rename = "")]
        Any,
        #[serde(rename = "task1")]
        Task1,
    }

    #[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
    struct WithEmptyVariant {
        task: Expected,
    }
    impl NodeParams for WithEmptyVariant {
        fn validate(&self) -> Result<(), Invalid> {
            Ok(())
        }
    }

    #[test]
    fn an_empty_enum_variant_is_named_as_two_quotes_among_the_choices() {
        let mut t = ParamTable::defaults::<WithEmptyVariant>();
        t.load(
            "/e",
            &[],
            &[(None, "task".into(), ParamValue::Str("task4".into()))],
        )
        .unwrap();
        let err = t.to_params::<WithEmptyVariant>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "command line (-p): parameter 'task' = \"task4\": expected \"\" or task1"
        );
        // The empty value itself is the default variant.
        let mut t = ParamTable::defaults::<WithEmptyVariant>();
        t.load(
            "/e",
            &[],
            &[(None, "task".into(), ParamValue::Str(String::new()))],
        )
        .unwrap();
        assert_eq!(
            t.to_params::<WithEmptyVariant>().unwrap().task,
            Expected::Any
        );
    }

    #[test]
    fn node_prefixed_cli_param_applies_to_that_node_only() {
        let mut t = ParamTable::defaults::<Demo>();
        t.load(
            "/demo",
            &[],
            &[
                (Some("other".into()), "kp".into(), ParamValue::Double(7.0)),
                (Some("demo".into()), "rate_hz".into(), ParamValue::Int(5)),
            ],
        )
        .unwrap();
        assert_eq!(t.get("kp"), Some(&ParamValue::Double(1.0)));
        assert_eq!(t.get("rate_hz"), Some(&ParamValue::Int(5)));
    }

    #[test]
    fn frame_prefix_is_checked_and_names_its_source() {
        let with_prefix = |prefix: &str| {
            let mut t = ParamTable::defaults::<Demo>();
            let cli = [(None, "frame_prefix".into(), ParamValue::Str(prefix.into()))];
            t.load("/robot1/demo", &[], &cli).unwrap();
            t
        };
        assert_eq!(
            ParamTable::defaults::<Demo>().frame_prefix(),
            Ok(String::new())
        );
        assert_eq!(
            with_prefix("robot1/").frame_prefix(),
            Ok("robot1/".to_owned())
        );
        // tf2 frame ids never start with '/': the prefix is refused with one line.
        let t = with_prefix("/robot1/");
        let e = t.frame_prefix().unwrap_err().to_string();
        assert_eq!(
            e,
            "command line (-p): parameter 'frame_prefix' = \"/robot1/\": expected a prefix \
             without a leading '/' (tf2 frame ids never start with '/'), e.g. robot1/"
        );
        assert_eq!(check_frame_prefix("robot1_"), Ok(()));
        assert_eq!(
            check_frame_prefix("a//b"),
            Err(FramePrefixError::DoubleSlash)
        );
        assert_eq!(
            check_frame_prefix("robot 1/"),
            Err(FramePrefixError::Character)
        );
        assert_eq!(
            FramePrefixError::Character.to_string(),
            "a prefix of letters, digits, '_', '-', '.' and '/', e.g. robot1/"
        );
        // The typed struct does not see the runtime's keys unless it declares them.
        assert_eq!(t.to_params::<Demo>().unwrap(), Demo::default());
    }

    #[test]
    fn a_yaml_value_that_is_no_parameter_value_says_why() {
        let why = |text: &str| ParamValue::from_yaml_text(text).unwrap_err();
        assert_eq!(why("{a: 1}"), ParamValueError::Mapping);
        assert_eq!(
            why("{a: 1}").to_string(),
            "a mapping is not a parameter value"
        );
        assert_eq!(
            why("[1, ~]").to_string(),
            "a null value is not a parameter value"
        );
        assert_eq!(
            why("[1, a]").to_string(),
            "array elements must all be of one type"
        );
        assert!(why("[1, 2").to_string().starts_with("not YAML: "));
        // `-p name:=` is the empty string, as in rcl; integers and doubles mix as doubles.
        assert_eq!(
            ParamValue::from_yaml_text(""),
            Ok(ParamValue::Str(String::new()))
        );
        assert_eq!(
            ParamValue::from_yaml_text("[1, 2.5]"),
            Ok(ParamValue::DoubleArray(vec![1.0, 2.5]))
        );
    }

    #[test]
    fn pattern_matching_follows_rcl() {
        assert!(node_pattern_matches("/**", "/a/b/sim"));
        assert!(node_pattern_matches("sim", "/sim"));
        assert!(!node_pattern_matches("sim", "/robot1/sim"));
        assert!(node_pattern_matches("/**/sim", "/robot1/sim"));
        assert!(node_pattern_matches("/*/sim", "/robot1/sim"));
        assert!(!node_pattern_matches("/*/sim", "/sim"));
        assert!(node_pattern_matches("/robot1/sim", "/robot1/sim"));
    }
}
