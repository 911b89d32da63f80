//! Node parameters declared once, without DDS.
//!
//! A node's parameters are one [`declare_params!`] table: each row is a field with its type,
//! default, unit, range (and what goes wrong outside it) and what it does. From that one row
//! follow the struct field and its doc, the `Default`, the range check in `validate`, the
//! `(key, description)` table the runtime serves to `ros2 param describe`, and the
//! [`NodeParams`] impl the runtime loads params files and `-p` values into. Checks across
//! fields ("a < b") stay hand-written beside the table as short functions, named in its
//! `cross_checks:` line.
//!
//! The pure cores (sonar, odometry, the sim's model, ...) depend on this crate, not on the
//! DDS runtime; `node_runtime` re-exports everything here.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_yaml_ng::Value as Yaml;

pub mod files;
#[doc(hidden)]
pub mod macros;
pub mod table;

/// A value a `validate` method refuses: the key and what was expected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Invalid {
    /// Dotted parameter name.
    pub key: String,
    /// What a good value looks like, and what goes wrong otherwise.
    pub expected: String,
}

impl Invalid {
    /// A refusal of `key`.
    pub fn new(key: impl Into<String>, expected: impl Into<String>) -> Self {
        Invalid {
            key: key.into(),
            expected: expected.into(),
        }
    }
}

/// A value a node's core refuses, in the diff_drive_controller habit: the key, the value,
/// what is accepted and what would go wrong with the value given. [`declare_params!`]
/// returns it from `validate`; it converts into [`Invalid`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("parameter `{key}` = {value}: expected {expected}; {consequence}")]
pub struct Refusal {
    /// The parameter key as written in the params file.
    pub key: &'static str,
    /// The offending value, printed.
    pub value: String,
    /// The accepted range or form.
    pub expected: &'static str,
    /// What goes wrong if the value were used.
    pub consequence: &'static str,
}

impl Refusal {
    /// The refusal of a command-line flag that stands for this parameter (`--grid` for
    /// `grid`): `--grid: expected an integer in [2, 1000] (as the parameter `grid`);
    /// consequence`. Nodes whose flags are put over their parameters (q_trainer `train`,
    /// recorder `record`) check the merged set with `validate` and report it with this.
    pub fn as_flag(&self) -> FlagRefusal {
        FlagRefusal(self.clone())
    }
}

/// A [`Refusal`] worded as the command-line flag's that stands for the parameter
/// ([`Refusal::as_flag`]); the recorder exits 2 on it, as on any usage error.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "--{}: expected {} (as the parameter `{}`); {}",
    .0.key.replace('_', "-"),
    .0.expected,
    .0.key,
    .0.consequence
)]
pub struct FlagRefusal(pub Refusal);

impl From<Refusal> for Invalid {
    fn from(r: Refusal) -> Invalid {
        Invalid::new(r.key, format!("{}; {}", r.expected, r.consequence))
    }
}

/// A node's typed parameters.
pub trait NodeParams:
    Serialize + DeserializeOwned + Default + Clone + Send + Sync + 'static
{
    /// Checks cross-field and range constraints.
    fn validate(&self) -> Result<(), Invalid>;

    /// One line on a key (unit, meaning), for `ros2 param describe` and error messages.
    fn describe(_key: &str) -> Option<&'static str> {
        None
    }

    /// Whether the node applies a new value of `key` while it runs. Every other key is
    /// declared `read_only` in its descriptor and a `set_parameters` of it is refused, as
    /// rclcpp does, instead of being accepted and then ignored.
    fn applied_at_run_time(_key: &str) -> bool {
        false
    }
}

/// The description of `key` in a node's `(key, description)` table.
pub fn describe_from(
    table: &'static [(&'static str, &'static str)],
    key: &str,
) -> Option<&'static str> {
    table.iter().find(|(k, _)| *k == key).map(|(_, d)| *d)
}

/// Checks `lo ≤ value ≤ hi` (and finiteness) for `key`.
pub fn check_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), Invalid> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(Invalid::new(key, format!("a number in [{lo}, {hi}]")))
    }
}

/// Checks `value > 0` (and finiteness) for `key`.
pub fn check_positive(key: &str, value: f64) -> Result<(), Invalid> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(key, "a finite number > 0"))
    }
}

/// Implements [`NodeParams`] for a hand-written parameter struct `$ty` that has its own
/// `validate(&self) -> Result<(), E>` (with `E: Into<Invalid>`, e.g. a [`Refusal`]) and a
/// `(key, description)` table for `ros2 param describe`. A struct made by
/// [`declare_params!`] has its impl already.
#[macro_export]
macro_rules! node_params {
    ($ty:ty, $descriptions:expr) => {
        $crate::node_params!($ty, $descriptions, run_time: |_key: &str| false);
    };
    ($ty:ty, $descriptions:expr, run_time: $applied:expr) => {
        impl $crate::NodeParams for $ty {
            fn validate(&self) -> Result<(), $crate::Invalid> {
                <$ty>::validate(self).map_err(Into::into)
            }

            fn describe(key: &str) -> Option<&'static str> {
                $crate::describe_from($descriptions, key)
            }

            fn applied_at_run_time(key: &str) -> bool {
                let applied: fn(&str) -> bool = $applied;
                applied(key)
            }
        }
    };
}

/// The always-declared `use_sim_time` parameter.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// The always-declared `frame_prefix` parameter: prepended to every frame id the node
/// publishes (as robot_state_publisher's `frame_prefix`), e.g. `robot1/`.
pub const FRAME_PREFIX: &str = "frame_prefix";

/// The parameters the runtime declares on every node, read at start only (a set is
/// refused), with their `ros2 param describe` text.
pub const RUNTIME_PARAMS: &[(&str, &str)] = &[
    (
        USE_SIM_TIME,
        "Follow /clock (rosgraph_msgs/msg/Clock) instead of the wall clock; read at start",
    ),
    (
        FRAME_PREFIX,
        "Prefix of every frame id this node publishes, e.g. robot1/ (no leading '/'; empty = none); \
         wrong: two robots publish the same odom/base_link frames; read at start",
    ),
];

/// Whether `key` is one of [`RUNTIME_PARAMS`] (read at start, refused at run time).
pub fn is_runtime_param(key: &str) -> bool {
    RUNTIME_PARAMS.iter().any(|(k, _)| *k == key)
}

/// Why a node's parameter declaration or params file fails [`check_defaults_and_descriptions`]
/// or [`check_params_file`]: one line naming the first key at fault.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParamsCheckError {
    /// The defaults do not pass the node's own `validate`.
    #[error("defaults refused: {0:?}")]
    DefaultsRefused(Invalid),
    /// A key of the description table is not a field of the struct.
    #[error("'{key}' is described but is not a parameter: {reason}")]
    NotAParameter {
        /// The described key.
        key: String,
        /// serde's "unknown field" message, with the fields there are.
        reason: String,
    },
    /// The defaults do not serialize (so their keys cannot be listed).
    #[error("{reason}")]
    DefaultsNotSerializable {
        /// serde_json's message.
        reason: String,
    },
    /// The file's node section does not parse into the struct.
    #[error("{path}: {reason}")]
    NotParsed {
        /// The params file.
        path: String,
        /// serde's message, naming the key.
        reason: String,
    },
    /// The file's values do not pass the node's `validate`.
    #[error("{path}: '{}' refused: expected {}", refused.key, refused.expected)]
    Refused {
        /// The params file.
        path: String,
        /// The key and what was expected.
        refused: Invalid,
    },
    /// A declared key the file does not set.
    #[error("{path}: {key} missing from {node}: ros__parameters:")]
    Missing {
        /// The params file.
        path: String,
        /// The declared key.
        key: String,
        /// The node section's name.
        node: String,
    },
}

/// For a node's unit tests: the defaults of `P` pass its checks and every key of the
/// description `table` is a field of `P` (a described key that does not exist would only
/// show in `ros2 param describe`). The error names the offending key.
pub fn check_defaults_and_descriptions<P: NodeParams>(
    table: &[(&str, &str)],
) -> Result<(), ParamsCheckError> {
    P::default()
        .validate()
        .map_err(ParamsCheckError::DefaultsRefused)?;
    for (key, _) in table {
        let probe = serde_json::json!({ *key: serde_json::Value::Null });
        if let Err(e) = serde_json::from_value::<P>(probe)
            && e.to_string().contains("unknown field")
        {
            return Err(ParamsCheckError::NotAParameter {
                key: (*key).to_owned(),
                reason: e.to_string(),
            });
        }
    }
    Ok(())
}

/// For a node's unit tests: the `NODE: ros__parameters:` mapping of the params file at
/// `path`, without the keys the runtime declares on every node ([`RUNTIME_PARAMS`]: a file
/// may document them beside the node's own, but they are not fields of the node's struct).
/// Panics with the reason if the file is missing or not of that shape.
pub fn node_section_of_params_file(path: &str, node: &str) -> Yaml {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let doc: Yaml = serde_yaml_ng::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut section = doc[node]["ros__parameters"].clone();
    let Yaml::Mapping(map) = &mut section else {
        panic!("{path}: no mapping {node}: ros__parameters:");
    };
    for (key, _) in RUNTIME_PARAMS {
        map.remove(*key);
    }
    section
}

/// For a node's unit tests: the params file at `path` has a `NODE: ros__parameters:`
/// section that parses into `P` (every key declared, of its type), passes `P`'s checks and
/// sets every key `P` declares (so the file documents them all). The error names the first
/// key at fault.
pub fn check_params_file<P: NodeParams>(path: &str, node: &str) -> Result<P, ParamsCheckError> {
    let section = node_section_of_params_file(path, node);
    let p: P =
        serde_yaml_ng::from_value(section.clone()).map_err(|e| ParamsCheckError::NotParsed {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
    p.validate().map_err(|refused| ParamsCheckError::Refused {
        path: path.to_owned(),
        refused,
    })?;
    let declared = serde_json::to_value(P::default()).map_err(|e| {
        ParamsCheckError::DefaultsNotSerializable {
            reason: e.to_string(),
        }
    })?;
    if let serde_json::Value::Object(keys) = declared {
        for key in keys.keys() {
            if section.get(key.as_str()).is_none() {
                return Err(ParamsCheckError::Missing {
                    path: path.to_owned(),
                    key: key.clone(),
                    node: node.to_owned(),
                });
            }
        }
    }
    Ok(p)
}

/// Single-field checks [`declare_params!`] rows name (`frame_id`, `non_empty`).
pub mod checks {
    /// A tf2 frame id: not empty, no leading '/'.
    pub fn frame_id(v: &str) -> bool {
        !v.is_empty() && !v.starts_with('/')
    }

    /// Not empty.
    pub fn non_empty(v: &str) -> bool {
        !v.is_empty()
    }
}

/// A number a range row compares (every comparison is in f64, exact for the integer
/// ranges parameters use).
pub trait Num: Copy {
    /// The value as f64.
    fn to_f64(self) -> f64;
}

macro_rules! num {
    ($($t:ty),*) => {
        $(impl Num for $t {
            #[allow(clippy::cast_lossless)]
            fn to_f64(self) -> f64 {
                self as f64
            }
        })*
    };
}
num!(f64, f32, i32, i64, u8, u16, u32, u64, usize);

#[cfg(test)]
mod tests;
