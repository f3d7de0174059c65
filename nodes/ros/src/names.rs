//! Topic and service name expansion and remapping as rcl does it
//! (design.ros2.org "Topic and Service name mapping", rcl/src/rcl/expand_topic_name.c and
//! remap.c): relative names go under the node namespace, `~` is the node's own name, and the first
//! matching `-r from:=to` rule rewrites a fully expanded name.

use crate::args::Remap;

/// An error in a topic, service, node or namespace name.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum NameError {
    /// The name is empty.
    #[error("empty name")]
    Empty,
    /// The name has a character or shape ROS 2 does not allow.
    #[error("invalid ROS name '{name}': {reason}")]
    Invalid {
        /// The name.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
}

fn check_token(name: &str, tok: &str) -> Result<(), NameError> {
    if tok.is_empty() {
        return Err(NameError::Invalid {
            name: name.into(),
            reason: "empty token (repeated or trailing '/')",
        });
    }
    if tok.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(NameError::Invalid {
            name: name.into(),
            reason: "a token must not start with a digit",
        });
    }
    if !tok.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(NameError::Invalid {
            name: name.into(),
            reason: "only letters, digits, '_' and '/' are allowed",
        });
    }
    if tok.contains("__") {
        return Err(NameError::Invalid {
            name: name.into(),
            reason: "repeated '_' is not allowed",
        });
    }
    Ok(())
}

/// Validates an absolute name (`/a/b`); `/` alone is valid as a namespace.
pub fn validate_absolute(name: &str) -> Result<(), NameError> {
    if name.is_empty() {
        return Err(NameError::Empty);
    }
    if !name.starts_with('/') {
        return Err(NameError::Invalid {
            name: name.into(),
            reason: "must start with '/'",
        });
    }
    if name == "/" {
        return Ok(());
    }
    for tok in name[1..].split('/') {
        check_token(name, tok)?;
    }
    Ok(())
}

/// Expands `name` for a node `node_name` in namespace `namespace` (absolute, `/` for the root).
pub fn expand(name: &str, node_name: &str, namespace: &str) -> Result<String, NameError> {
    if name.is_empty() {
        return Err(NameError::Empty);
    }
    let ns = namespace.trim_end_matches('/');
    let name = name.replace("{node}", node_name).replace("{ns}", ns);
    let out = if name.starts_with('/') {
        name
    } else if name == "~" {
        format!("{ns}/{node_name}")
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{ns}/{node_name}/{rest}")
    } else if name.starts_with('~') {
        return Err(NameError::Invalid {
            name,
            reason: "'~' must be followed by '/'",
        });
    } else {
        format!("{ns}/{name}")
    };
    validate_absolute(&out)?;
    Ok(out)
}

/// Applies the first matching remapping rule to the expanded name `expanded`. Rules limited to
/// another node, and the special `__ns`/`__node`/`__name` rules, are skipped.
pub fn remap(
    expanded: &str,
    rules: &[Remap],
    node_name: &str,
    namespace: &str,
) -> Result<String, NameError> {
    for r in rules {
        if r.from.starts_with("__") {
            continue;
        }
        if r.node.as_deref().is_some_and(|n| n != node_name) {
            continue;
        }
        let from = expand(&r.from, node_name, namespace)?;
        if from == expanded {
            return expand(&r.to, node_name, namespace);
        }
    }
    Ok(expanded.to_string())
}

/// Resolves a topic or service name for a node: expansion, then remapping.
pub fn resolve(
    name: &str,
    rules: &[Remap],
    node_name: &str,
    namespace: &str,
) -> Result<String, NameError> {
    let e = expand(name, node_name, namespace)?;
    remap(&e, rules, node_name, namespace)
}

/// The node name and namespace after the `__node`/`__name` and `__ns` rules (the last matching
/// rule of each kind wins, as in rcl).
pub fn node_identity(
    default_name: &str,
    default_namespace: &str,
    rules: &[Remap],
) -> Result<(String, String), NameError> {
    let mut name = default_name.to_string();
    let mut ns = default_namespace.to_string();
    for r in rules {
        if r.node.as_deref().is_some_and(|n| n != default_name) {
            continue;
        }
        match r.from.as_str() {
            "__node" | "__name" => name = r.to.clone(),
            "__ns" => ns = r.to.clone(),
            _ => {}
        }
    }
    check_token(&name, &name)?;
    if !ns.starts_with('/') {
        ns = format!("/{ns}");
    }
    let ns = if ns.len() > 1 {
        ns.trim_end_matches('/').to_string()
    } else {
        ns
    };
    validate_absolute(&ns)?;
    Ok((name, ns))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(from: &str, to: &str) -> Remap {
        Remap {
            node: None,
            from: from.into(),
            to: to.into(),
        }
    }

    #[test]
    fn expansion() {
        assert_eq!(expand("span", "sim", "/wing").unwrap(), "/wing/span");
        assert_eq!(expand("span", "sim", "/").unwrap(), "/span");
        assert_eq!(expand("/clock", "sim", "/wing").unwrap(), "/clock");
        assert_eq!(
            expand("~/deploy", "sim", "/wing").unwrap(),
            "/wing/sim/deploy"
        );
        assert_eq!(expand("{node}/x", "sim", "/").unwrap(), "/sim/x");
        assert!(expand("a//b", "sim", "/").is_err());
        assert!(expand("1a", "sim", "/").is_err());
    }

    #[test]
    fn remapping_matches_expanded_names() {
        let rules = [r("span", "/other/span"), r("/wing/x", "y")];
        assert_eq!(
            resolve("span", &rules, "sim", "/wing").unwrap(),
            "/other/span"
        );
        assert_eq!(
            resolve("/wing/span", &rules, "sim", "/wing").unwrap(),
            "/other/span"
        );
        assert_eq!(resolve("x", &rules, "sim", "/wing").unwrap(), "/wing/y");
        assert_eq!(resolve("z", &rules, "sim", "/wing").unwrap(), "/wing/z");
    }

    #[test]
    fn identity_rules() {
        let rules = [r("__ns", "/flight"), r("__node", "deploy2")];
        assert_eq!(
            node_identity("wing_deploy_sim", "/", &rules).unwrap(),
            ("deploy2".into(), "/flight".into())
        );
        let other = [Remap {
            node: Some("someone_else".into()),
            from: "__ns".into(),
            to: "/x".into(),
        }];
        assert_eq!(
            node_identity("n", "/", &other).unwrap(),
            ("n".into(), "/".into())
        );
    }
}
