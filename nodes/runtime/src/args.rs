//! The ROS 2 command line: `NODE [own args] --ros-args -p k:=v --params-file F -r a:=b …`.
//!
//! Follows the rcl argument grammar: everything between `--ros-args` and a lone `--` (or the
//! end) is a ROS argument; several `--ros-args` sections may appear. Values of `-p` are YAML,
//! so `-p kp:=1.5` is a double, `-p n:=3` an integer, `-p name:=abc` a string.

use std::path::PathBuf;

use crate::params::{ParamValue, ParamValueError};

/// One `-r from:=to` rule, optionally limited to one node (`node:from:=to`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Remap {
    /// Node name the rule is limited to, if any.
    pub node: Option<String>,
    /// Name to match (before expansion).
    pub from: String,
    /// Replacement name (before expansion).
    pub to: String,
}

/// The ROS arguments of a command line, and the node's own arguments around them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __node:=name`.
    pub node_name: Option<String>,
    /// `-r __ns:=/ns`.
    pub namespace: Option<String>,
    /// `-p name:=value` (and `--param`), in command-line order; a `node:` prefix limits one.
    pub params: Vec<(Option<String>, String, ParamValue)>,
    /// `--params-file FILE`, in command-line order.
    pub params_files: Vec<PathBuf>,
    /// `-r from:=to` (and `--remap`) rules other than `__node` and `__ns`.
    pub remaps: Vec<Remap>,
    /// `--log-level LEVEL` (`debug`, `info`, `warn`, `error`, `fatal`).
    pub log_level: Option<String>,
    /// `--enclave NAME` (`-e`): the SROS2 enclave (security.rs), the last one given.
    pub enclave: Option<String>,
    /// Arguments that are not ROS arguments, program name first.
    pub own: Vec<String>,
}

/// A command line the ROS argument grammar rejects.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ArgsError {
    /// A flag that needs a value is last.
    #[error("--ros-args: '{0}' needs a value")]
    MissingValue(String),
    /// `-p` / `-r` value without `:=`.
    #[error("--ros-args: '{flag} {value}' is not of the form name:=value")]
    NoAssign {
        /// The flag.
        flag: String,
        /// What followed it.
        value: String,
    },
    /// A ROS argument this runtime does not know.
    #[error(
        "--ros-args: unknown argument '{0}' (known: -p, --param, -r, --remap, --params-file, --log-level, --enclave)"
    )]
    Unknown(String),
    /// A `-p` value that is not YAML of a parameter type.
    #[error("--ros-args: -p {name}:={value}: {reason}")]
    BadValue {
        /// Parameter name.
        name: String,
        /// Raw value text.
        value: String,
        /// Why it was refused.
        reason: ParamValueError,
    },
    /// A bad log level.
    #[error("--ros-args: --log-level '{0}' is not one of debug, info, warn, error, fatal")]
    LogLevel(String),
}

fn split_assign(flag: &str, value: &str) -> Result<(String, String), ArgsError> {
    value
        .split_once(":=")
        .map(|(a, b)| (a.to_owned(), b.to_owned()))
        .ok_or_else(|| ArgsError::NoAssign {
            flag: flag.to_owned(),
            value: value.to_owned(),
        })
}

/// Splits `node:name` into (Some(node), name); a name alone into (None, name).
fn node_prefix(name: &str) -> (Option<String>, String) {
    // `__ns`/`__node` and absolute names never carry a node prefix before a `/`.
    match name.split_once(':') {
        Some((node, rest)) if !node.is_empty() && !node.contains('/') => {
            (Some(node.to_owned()), rest.to_owned())
        }
        _ => (None, name.to_owned()),
    }
}

impl RosArgs {
    /// Parses a whole command line, program name first.
    pub fn parse<I, S>(argv: I) -> Result<RosArgs, ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = argv.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if arg == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                out.own.push(arg);
                continue;
            }
            let mut value_of = |flag: &str| {
                it.next()
                    .ok_or_else(|| ArgsError::MissingValue(flag.to_owned()))
            };
            match arg.as_str() {
                "--" => in_ros = false,
                "-p" | "--param" => {
                    let v = value_of(&arg)?;
                    let (name, raw) = split_assign(&arg, &v)?;
                    let (node, name) = node_prefix(&name);
                    let value =
                        ParamValue::from_yaml_text(&raw).map_err(|reason| ArgsError::BadValue {
                            name: name.clone(),
                            value: raw.clone(),
                            reason,
                        })?;
                    out.params.push((node, name, value));
                }
                "-r" | "--remap" => {
                    let v = value_of(&arg)?;
                    let (from, to) = split_assign(&arg, &v)?;
                    let (node, from) = node_prefix(&from);
                    match from.as_str() {
                        "__node" | "__name" => out.node_name = Some(to),
                        "__ns" => out.namespace = Some(to),
                        _ => out.remaps.push(Remap { node, from, to }),
                    }
                }
                "--params-file" => out.params_files.push(PathBuf::from(value_of(&arg)?)),
                "--log-level" => {
                    let level = value_of(&arg)?;
                    let bare = level
                        .rsplit(':')
                        .next()
                        .unwrap_or(&level)
                        .to_ascii_lowercase();
                    if !["debug", "info", "warn", "error", "fatal"].contains(&bare.as_str()) {
                        return Err(ArgsError::LogLevel(level));
                    }
                    out.log_level = Some(bare);
                }
                "--enclave" | "-e" => out.enclave = Some(value_of(&arg)?),
                "--disable-rosout-logs"
                | "--enable-rosout-logs"
                | "--disable-stdout-logs"
                | "--enable-stdout-logs"
                | "--disable-external-lib-logs" => {}
                other => return Err(ArgsError::Unknown(other.to_owned())),
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enclave_is_kept_the_last_one_winning() {
        let a = RosArgs::parse(["n", "--ros-args", "--enclave", "/a", "-e", "/sim"]).unwrap();
        assert_eq!(a.enclave.as_deref(), Some("/sim"));
        assert_eq!(
            RosArgs::parse(["n", "--ros-args", "--enclave"]),
            Err(ArgsError::MissingValue("--enclave".into()))
        );
    }

    #[test]
    fn own_arguments_stay_around_ros_section() {
        let a =
            RosArgs::parse(["sim", "--fast", "--ros-args", "-p", "a:=1", "--", "extra"]).unwrap();
        assert_eq!(a.own, vec!["sim", "--fast", "extra"]);
        assert_eq!(a.params, vec![(None, "a".to_owned(), ParamValue::Int(1))]);
    }

    #[test]
    fn param_values_are_yaml_typed() {
        let a = RosArgs::parse([
            "n",
            "--ros-args",
            "-p",
            "d:=1.5",
            "-p",
            "i:=3",
            "-p",
            "s:=abc",
            "-p",
            "b:=true",
            "-p",
            "l:=[1.0, 2.0]",
            "-p",
            "q:='7'",
        ])
        .unwrap();
        let vals: Vec<_> = a.params.into_iter().map(|(_, n, v)| (n, v)).collect();
        assert_eq!(
            vals,
            vec![
                ("d".into(), ParamValue::Double(1.5)),
                ("i".into(), ParamValue::Int(3)),
                ("s".into(), ParamValue::Str("abc".into())),
                ("b".into(), ParamValue::Bool(true)),
                ("l".into(), ParamValue::DoubleArray(vec![1.0, 2.0])),
                ("q".into(), ParamValue::Str("7".into())),
            ]
        );
    }

    #[test]
    fn remaps_node_and_namespace() {
        let a = RosArgs::parse([
            "n",
            "--ros-args",
            "-r",
            "cmd_vel:=/robot/cmd",
            "-r",
            "__ns:=/robot1",
            "-r",
            "__node:=ctl",
            "--remap",
            "ctl:odom:=odom2",
        ])
        .unwrap();
        assert_eq!(a.namespace.as_deref(), Some("/robot1"));
        assert_eq!(a.node_name.as_deref(), Some("ctl"));
        assert_eq!(
            a.remaps,
            vec![
                Remap {
                    node: None,
                    from: "cmd_vel".into(),
                    to: "/robot/cmd".into()
                },
                Remap {
                    node: Some("ctl".into()),
                    from: "odom".into(),
                    to: "odom2".into()
                },
            ]
        );
    }

    #[test]
    fn several_ros_args_sections_and_params_files() {
        let a = RosArgs::parse([
            "n",
            "--ros-args",
            "--params-file",
            "a.yaml",
            "--",
            "x",
            "--ros-args",
            "--params-file",
            "b.yaml",
        ])
        .unwrap();
        assert_eq!(
            a.params_files,
            vec![PathBuf::from("a.yaml"), PathBuf::from("b.yaml")]
        );
        assert_eq!(a.own, vec!["n", "x"]);
    }

    #[test]
    fn malformed_ros_args_are_refused_with_the_argument() {
        assert_eq!(
            RosArgs::parse(["n", "--ros-args", "-p"]),
            Err(ArgsError::MissingValue("-p".into()))
        );
        assert!(matches!(
            RosArgs::parse(["n", "--ros-args", "-p", "kp=1"]),
            Err(ArgsError::NoAssign { .. })
        ));
        assert_eq!(
            RosArgs::parse(["n", "--ros-args", "--bogus"]),
            Err(ArgsError::Unknown("--bogus".into()))
        );
        assert!(matches!(
            RosArgs::parse(["n", "--ros-args", "-p", "x:={a: 1}"]),
            Err(ArgsError::BadValue { .. })
        ));
    }
}
