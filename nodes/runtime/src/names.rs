//! Topic and service name resolution: namespace expansion and `-r from:=to` remapping,
//! as in the ROS 2 design article "Topic and Service names".

use crate::args::Remap;

/// A name that cannot be a ROS 2 topic or namespace name.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("bad ROS name '{name}': {reason}")]
pub struct NameError {
    /// The name.
    pub name: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

/// Checks a namespace (`/` or `/a/b`) and returns it without a trailing `/`, or `/`.
pub fn normalise_namespace(ns: &str) -> Result<String, NameError> {
    let ns = if ns.starts_with('/') {
        ns.to_owned()
    } else {
        format!("/{ns}")
    };
    let trimmed = if ns.len() > 1 {
        ns.trim_end_matches('/').to_owned()
    } else {
        ns
    };
    check_tokens(&trimmed)?;
    Ok(trimmed)
}

fn check_tokens(name: &str) -> Result<(), NameError> {
    let bad = |reason| {
        Err(NameError {
            name: name.to_owned(),
            reason,
        })
    };
    if name.contains("//") {
        return bad("contains '//'");
    }
    for token in name.split('/').filter(|t| !t.is_empty()) {
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return bad("a token starts with a digit");
        }
        if !token
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '~')
        {
            return bad("only letters, digits and '_' are allowed");
        }
    }
    Ok(())
}

/// Expands `name` against namespace `ns` and node `node`: absolute names stay, `~/x` is
/// `ns/node/x`, relative names are put under `ns`.
pub fn expand(name: &str, ns: &str, node: &str) -> Result<String, NameError> {
    if name.is_empty() {
        return Err(NameError {
            name: name.to_owned(),
            reason: "empty",
        });
    }
    let base = ns.trim_end_matches('/');
    let full = if name.starts_with('/') {
        name.to_owned()
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{base}/{node}/{rest}")
    } else if name == "~" {
        format!("{base}/{node}")
    } else {
        format!("{base}/{name}")
    };
    check_tokens(&full)?;
    if full.ends_with('/') {
        return Err(NameError {
            name: name.to_owned(),
            reason: "ends with '/'",
        });
    }
    Ok(full)
}

/// Resolves a topic/service name for node `node` in namespace `ns`: expansion, then the
/// first remap rule (for this node or all nodes) whose expanded `from` equals it.
pub fn resolve(name: &str, ns: &str, node: &str, remaps: &[Remap]) -> Result<String, NameError> {
    let full = expand(name, ns, node)?;
    for rule in remaps {
        if rule.node.as_deref().is_some_and(|n| n != node) {
            continue;
        }
        if expand(&rule.from, ns, node)? == full {
            return expand(&rule.to, ns, node);
        }
    }
    Ok(full)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn remap(from: &str, to: &str) -> Remap {
        Remap {
            node: None,
            from: from.into(),
            to: to.into(),
        }
    }

    #[test]
    fn relative_names_go_under_the_namespace() {
        assert_eq!(expand("cmd_vel", "/", "ctl").unwrap(), "/cmd_vel");
        assert_eq!(
            expand("cmd_vel", "/robot1", "ctl").unwrap(),
            "/robot1/cmd_vel"
        );
        assert_eq!(expand("/clock", "/robot1", "ctl").unwrap(), "/clock");
        assert_eq!(
            expand("~/status", "/robot1", "ctl").unwrap(),
            "/robot1/ctl/status"
        );
        assert_eq!(
            expand("sonar/range_00", "/", "sonar").unwrap(),
            "/sonar/range_00"
        );
    }

    #[test]
    fn remap_matches_the_expanded_name() {
        let rules = [
            remap("cmd_vel", "/teleop/cmd"),
            remap("/odom", "odom_filtered"),
        ];
        assert_eq!(resolve("cmd_vel", "/", "n", &rules).unwrap(), "/teleop/cmd");
        // `/odom` remaps to a relative name, expanded in the node's namespace.
        assert_eq!(resolve("odom", "/r1", "n", &rules).unwrap(), "/r1/odom");
        assert_eq!(
            resolve("/odom", "/r1", "n", &rules).unwrap(),
            "/r1/odom_filtered"
        );
    }

    #[test]
    fn node_limited_remap() {
        let rules = [Remap {
            node: Some("other".into()),
            from: "a".into(),
            to: "b".into(),
        }];
        assert_eq!(resolve("a", "/", "me", &rules).unwrap(), "/a");
        assert_eq!(resolve("a", "/", "other", &rules).unwrap(), "/b");
    }

    #[test]
    fn bad_names_are_refused() {
        assert!(expand("9lives", "/", "n").is_err());
        assert!(expand("a b", "/", "n").is_err());
        assert!(normalise_namespace("/r1/").is_ok_and(|n| n == "/r1"));
        assert!(normalise_namespace("robot1").is_ok_and(|n| n == "/robot1"));
        assert!(normalise_namespace("/a//b").is_err());
    }
}
