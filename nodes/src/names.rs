//! ROS 2 name resolution and remapping (design article "Topic and Service name mapping"):
//! relative names resolve against the node's namespace, `~` against the node's fully qualified
//! name, and the first remapping rule whose `from` resolves to the same name replaces it.

use crate::args::Remap;

/// A name that breaks the ROS 2 naming rules.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{name}` is not a valid ROS 2 name: {reason}")]
pub struct NameError {
    /// The name as given.
    pub name: String,
    /// The rule it breaks.
    pub reason: &'static str,
}

fn check_token(name: &str, token: &str) -> Result<(), NameError> {
    let err = |reason| {
        Err(NameError {
            name: name.to_string(),
            reason,
        })
    };
    if token.is_empty() {
        return err("empty token (repeated or trailing slash)");
    }
    if token.starts_with(|c: char| c.is_ascii_digit()) {
        return err("a token starts with a digit");
    }
    if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return err("only letters, digits, underscores and slashes are allowed");
    }
    if token.contains("__") {
        return err("repeated underscores");
    }
    Ok(())
}

/// Checks a node base name (one token, no slashes).
pub fn check_node_name(name: &str) -> Result<(), NameError> {
    check_token(name, name)
}

/// Checks an absolute namespace (`/` or `/a/b`).
pub fn check_namespace(namespace: &str) -> Result<(), NameError> {
    if namespace == "/" {
        return Ok(());
    }
    let Some(rest) = namespace.strip_prefix('/') else {
        return Err(NameError {
            name: namespace.to_string(),
            reason: "a namespace must be absolute",
        });
    };
    rest.split('/').try_for_each(|t| check_token(namespace, t))
}

/// `namespace` joined with `rest` (no double slash at the root).
fn join(namespace: &str, rest: &str) -> String {
    if namespace == "/" {
        format!("/{rest}")
    } else {
        format!("{namespace}/{rest}")
    }
}

/// Resolves `name` for the node `node` in `namespace` to an absolute name.
///
/// ```
/// use sprl_nodes::names::resolve;
/// assert_eq!(resolve("episode_results", "/sprl", "update").unwrap(), "/sprl/episode_results");
/// assert_eq!(resolve("/tools/x", "/sprl", "update").unwrap(), "/tools/x");
/// assert_eq!(resolve("~/state", "/sprl", "update").unwrap(), "/sprl/update/state");
/// ```
pub fn resolve(name: &str, namespace: &str, node: &str) -> Result<String, NameError> {
    let absolute = if name == "~" {
        join(namespace, node)
    } else if let Some(rest) = name.strip_prefix("~/") {
        join(&join(namespace, node), rest)
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        join(namespace, name)
    };
    let Some(rest) = absolute.strip_prefix('/') else {
        unreachable!("resolved names are absolute");
    };
    rest.split('/').try_for_each(|t| check_token(name, t))?;
    Ok(absolute)
}

/// Resolves `name` and applies the first matching remapping rule.
pub fn resolve_remapped<'a>(
    name: &str,
    namespace: &str,
    node: &str,
    rules: impl IntoIterator<Item = &'a Remap>,
) -> Result<String, NameError> {
    let resolved = resolve(name, namespace, node)?;
    for rule in rules {
        if resolve(&rule.from, namespace, node)? == resolved {
            return resolve(&rule.to, namespace, node);
        }
    }
    Ok(resolved)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(from: &str, to: &str) -> Remap {
        Remap {
            node: None,
            from: from.into(),
            to: to.into(),
        }
    }

    #[test]
    fn relative_names_follow_the_namespace() {
        assert_eq!(resolve("a/b", "/", "n").unwrap(), "/a/b");
        assert_eq!(resolve("a", "/x/y", "n").unwrap(), "/x/y/a");
        assert_eq!(resolve("~", "/", "n").unwrap(), "/n");
    }

    #[test]
    fn remapping_matches_relative_or_absolute_forms() {
        let rules = [
            rule("episode_results", "results"),
            rule("/sprl/policy", "/other/policy"),
        ];
        let r = |name| resolve_remapped(name, "/sprl", "update", &rules).unwrap();
        assert_eq!(r("episode_results"), "/sprl/results");
        assert_eq!(r("/sprl/episode_results"), "/sprl/results");
        assert_eq!(r("policy"), "/other/policy");
        assert_eq!(r("summary"), "/sprl/summary");
        // The first matching rule wins.
        let rules = [rule("summary", "a"), rule("summary", "b")];
        assert_eq!(resolve_remapped("summary", "/", "n", &rules).unwrap(), "/a");
    }

    #[test]
    fn invalid_names_are_rejected() {
        assert!(resolve("a//b", "/", "n").is_err());
        assert!(resolve("a/", "/", "n").is_err());
        assert!(resolve("1a", "/", "n").is_err());
        assert!(resolve("a__b", "/", "n").is_err());
        assert!(resolve("a-b", "/", "n").is_err());
        assert!(check_namespace("sprl").is_err());
        assert!(check_namespace("/sprl/").is_err());
        assert!(check_namespace("/sprl/run_1").is_ok());
        assert!(check_node_name("environment_2").is_ok());
        assert!(check_node_name("env/2").is_err());
    }
}
