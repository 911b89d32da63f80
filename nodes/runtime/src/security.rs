//! DDS Security (SROS2) as rcl sets it up, for every node's one DDS participant.
//!
//! rcl's rules (rcl/src/rcl/security.c, Jazzy), followed here:
//! - security is on only when `ROS_SECURITY_ENABLE` is exactly `true`;
//! - `ROS_SECURITY_STRATEGY` exactly `Enforce` enforces; anything else (unset too) is
//!   permissive;
//! - the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE` when set and not empty, else the
//!   `--ros-args --enclave` name, else `/`;
//! - its files are in `$ROS_SECURITY_KEYSTORE/enclaves/<enclave>` (enclave `/`: the
//!   `enclaves` directory itself), with rmw_dds_common's names: `identity_ca.cert.pem`,
//!   `cert.pem`, `key.pem`, `permissions_ca.cert.pem`, `governance.p7s`, `permissions.p7s`;
//! - a missing keystore, enclave directory or file refuses to start under Enforce, and under
//!   Permissive runs unsecured with a warning.
//!
//! rustdds's builtin plugins read exactly those six names
//! (`DomainParticipantSecurityConfigFiles::with_ros_default_names`), so an SROS2 enclave
//! directory is handed to rustdds as it is. `launch_scripts/keystore.sh` makes one.

use std::path::{Path, PathBuf};

/// The files of an enclave, as rmw_dds_common names them (rmw_dds_common/src/security.cpp).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// How a node's participant is secured.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// Unsecured: security off, or Permissive with files missing (`warning` says which).
    Off {
        /// Why a requested security set-up was not used (Permissive), one line.
        warning: Option<String>,
    },
    /// Authenticated, access-controlled and encrypted with the files in `dir`.
    Enclave {
        /// The enclave name (`/`, `/sim`, …).
        enclave: String,
        /// Its directory in the keystore.
        dir: PathBuf,
    },
}

/// The security environment of a process: the four `ROS_SECURITY_*` variables.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SecurityEnv {
    /// `ROS_SECURITY_ENABLE`.
    pub enable: Option<String>,
    /// `ROS_SECURITY_STRATEGY`.
    pub strategy: Option<String>,
    /// `ROS_SECURITY_KEYSTORE`.
    pub keystore: Option<String>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`.
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    /// The variables of this process.
    pub fn from_env() -> SecurityEnv {
        let var = |k: &str| std::env::var(k).ok();
        SecurityEnv {
            enable: var("ROS_SECURITY_ENABLE"),
            strategy: var("ROS_SECURITY_STRATEGY"),
            keystore: var("ROS_SECURITY_KEYSTORE"),
            enclave_override: var("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        }
    }
}

/// Why a secured start was refused (Enforce) or, under Permissive, the warning's text.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SecurityError {
    /// `ROS_SECURITY_KEYSTORE` unset or empty.
    #[error("ROS_SECURITY_KEYSTORE is not set (ROS_SECURITY_ENABLE=true needs a keystore)")]
    NoKeystore,
    /// The enclave name is not an absolute ROS name.
    #[error("enclave '{0}': expected an absolute name such as / or /sim")]
    BadEnclave(String),
    /// The enclave directory does not exist.
    #[error("enclave {enclave}: directory {} does not exist", dir.display())]
    NoEnclaveDir {
        /// The enclave.
        enclave: String,
        /// Where it was looked for.
        dir: PathBuf,
    },
    /// Files missing from the enclave directory.
    #[error("enclave {enclave}: {} missing in {}", missing.join(", "), dir.display())]
    MissingFiles {
        /// The enclave.
        enclave: String,
        /// Its directory.
        dir: PathBuf,
        /// The missing file names.
        missing: Vec<String>,
    },
}

/// Decides the security set-up from `env` and the `--enclave` argument, as rcl does.
/// Returns an error only under Enforce; under Permissive a failure becomes
/// [`Security::Off`] with its warning.
pub fn security_from(
    env: &SecurityEnv,
    enclave_arg: Option<&str>,
) -> Result<Security, SecurityError> {
    if env.enable.as_deref() != Some("true") {
        return Ok(Security::Off { warning: None });
    }
    let enforce = env.strategy.as_deref() == Some("Enforce");
    match locate(env, enclave_arg) {
        Ok((enclave, dir)) => Ok(Security::Enclave { enclave, dir }),
        Err(e) if enforce => Err(e),
        Err(e) => Ok(Security::Off {
            warning: Some(format!(
                "SECURITY: {e}; ROS_SECURITY_STRATEGY is not Enforce, so running UNSECURED"
            )),
        }),
    }
}

fn locate(
    env: &SecurityEnv,
    enclave_arg: Option<&str>,
) -> Result<(String, PathBuf), SecurityError> {
    let keystore = env
        .keystore
        .as_deref()
        .filter(|k| !k.is_empty())
        .ok_or(SecurityError::NoKeystore)?;
    let enclave = env
        .enclave_override
        .as_deref()
        .filter(|o| !o.is_empty())
        .or(enclave_arg)
        .unwrap_or("/");
    check_enclave(enclave)?;
    let dir = enclave_dir(Path::new(keystore), enclave);
    if !dir.is_dir() {
        return Err(SecurityError::NoEnclaveDir {
            enclave: enclave.to_owned(),
            dir,
        });
    }
    let missing: Vec<String> = ENCLAVE_FILES
        .iter()
        .filter(|f| !dir.join(f).is_file())
        .map(|f| (*f).to_owned())
        .collect();
    if !missing.is_empty() {
        return Err(SecurityError::MissingFiles {
            enclave: enclave.to_owned(),
            dir,
            missing,
        });
    }
    Ok((enclave.to_owned(), dir))
}

/// `<keystore>/enclaves/<enclave>`; the enclave `/` is the `enclaves` directory itself
/// (rcl's `exact_match_lookup`).
pub fn enclave_dir(keystore: &Path, enclave: &str) -> PathBuf {
    let mut dir = keystore.join("enclaves");
    for token in enclave.split('/').filter(|t| !t.is_empty()) {
        dir.push(token);
    }
    dir
}

/// An enclave name is an absolute ROS name: `/`, or `/`-separated tokens of letters, digits
/// and `_` not starting with a digit, without a trailing `/`.
fn check_enclave(enclave: &str) -> Result<(), SecurityError> {
    let bad = || SecurityError::BadEnclave(enclave.to_owned());
    if enclave == "/" {
        return Ok(());
    }
    let rest = enclave.strip_prefix('/').ok_or_else(bad)?;
    for token in rest.split('/') {
        let ok = !token.is_empty()
            && !token.starts_with(|c: char| c.is_ascii_digit())
            && token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return Err(bad());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(enable: &str, strategy: &str, keystore: &Path, over: &str) -> SecurityEnv {
        let opt = |s: &str| (!s.is_empty()).then(|| s.to_owned());
        SecurityEnv {
            enable: opt(enable),
            strategy: opt(strategy),
            keystore: Some(keystore.display().to_string()),
            enclave_override: opt(over),
        }
    }

    fn enclave(root: &Path, rel: &str) -> PathBuf {
        let dir = root.join("enclaves").join(rel);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ENCLAVE_FILES {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        dir
    }

    #[test]
    fn only_exactly_true_enables_security() {
        let t = tempfile::tempdir().unwrap();
        for v in ["", "1", "TRUE", "True", "yes"] {
            let s = security_from(&env(v, "Enforce", t.path(), ""), None).unwrap();
            assert_eq!(s, Security::Off { warning: None }, "{v}");
        }
    }

    #[test]
    fn override_wins_over_the_enclave_argument_which_wins_over_root() {
        let t = tempfile::tempdir().unwrap();
        let root = enclave(t.path(), "");
        let sim = enclave(t.path(), "sim");
        let deep = enclave(t.path(), "robot1/odometry");
        let e = env("true", "Enforce", t.path(), "");
        assert_eq!(
            security_from(&e, None).unwrap(),
            Security::Enclave {
                enclave: "/".into(),
                dir: root
            }
        );
        assert_eq!(
            security_from(&e, Some("/sim")).unwrap(),
            Security::Enclave {
                enclave: "/sim".into(),
                dir: sim
            }
        );
        let e = env("true", "Enforce", t.path(), "/robot1/odometry");
        assert_eq!(
            security_from(&e, Some("/sim")).unwrap(),
            Security::Enclave {
                enclave: "/robot1/odometry".into(),
                dir: deep
            }
        );
    }

    #[test]
    fn enforce_refuses_what_permissive_runs_unsecured_with_a_warning() {
        let t = tempfile::tempdir().unwrap();
        let dir = enclave(t.path(), "sim");
        std::fs::remove_file(dir.join("permissions.p7s")).unwrap();
        std::fs::remove_file(dir.join("key.pem")).unwrap();
        let e = env("true", "Enforce", t.path(), "");
        let err = security_from(&e, Some("/sim")).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "enclave /sim: key.pem, permissions.p7s missing in {}",
                dir.display()
            )
        );
        assert!(matches!(
            security_from(&e, Some("/sonar")),
            Err(SecurityError::NoEnclaveDir { .. })
        ));
        let none = SecurityEnv {
            keystore: None,
            ..e.clone()
        };
        assert_eq!(security_from(&none, None), Err(SecurityError::NoKeystore));
        for strategy in ["Permissive", "", "enforce"] {
            let e = env("true", strategy, t.path(), "");
            match security_from(&e, Some("/sim")).unwrap() {
                Security::Off { warning: Some(w) } => {
                    assert!(w.contains("key.pem, permissions.p7s missing"), "{w}");
                    assert!(w.contains("UNSECURED"), "{w}");
                }
                other => panic!("{strategy}: {other:?}"),
            }
        }
    }

    #[test]
    fn enclave_names_must_be_absolute_ros_names() {
        let t = tempfile::tempdir().unwrap();
        enclave(t.path(), "sim");
        let e = env("true", "Enforce", t.path(), "");
        for bad in ["sim", "/sim/", "//sim", "/1sim", "/si-m", "/../sim", ""] {
            assert_eq!(
                security_from(&e, Some(bad)),
                Err(SecurityError::BadEnclave(bad.to_owned())),
                "{bad}"
            );
        }
    }
}
