//! The ROS 2 command line, as `rcl` reads it and as ROS 2 users type it:
//!
//! ```text
//! node [user args] --ros-args -p name:=value --params-file FILE -r __ns:=/x -r __node:=y \
//!      -r from:=to --log-level debug [--]
//! ```
//!
//! Everything between `--ros-args` and `--` (or the end) is a ROS argument; there may be several
//! `--ros-args` sections. Parameter values are YAML (`-p epsilon:=0.4`, `-p grid:=[10, 5]`).
//! Any rule may be aimed at one node by a `node_name:` prefix (`-r update:__ns:=/a`,
//! `-p update:epsilon:=0.3`); rules aimed at other nodes are ignored. `ros2-client` reads none of
//! this, so the nodes do, through [`RosArgs::parse`].

use serde_yaml_ng::Value;

/// A parameter set on the command line with `-p name:=value`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamOverride {
    /// The node the rule is aimed at (`node:name:=value`), `None` for every node.
    pub node: Option<String>,
    /// The parameter name, dotted for nested parameters (`alpha.mode`).
    pub name: String,
    /// The value, parsed as YAML.
    pub value: Value,
}

/// A remapping rule `-r from:=to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// The node the rule is aimed at, `None` for every node.
    pub node: Option<String>,
    /// The name to replace (a topic or service name, relative or absolute).
    pub from: String,
    /// Its replacement.
    pub to: String,
}

/// The ROS arguments of a process, plus the arguments that were not ROS arguments.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-p` rules in command-line order (later rules win).
    pub params: Vec<ParamOverride>,
    /// `--params-file` files in command-line order (later files win).
    pub params_files: Vec<std::path::PathBuf>,
    /// `-r` rules other than `__ns`, `__node` and `__name`, in command-line order.
    pub remaps: Vec<Remap>,
    /// `-r __ns:=/x` rules (node-targeted or not).
    pub namespace: Vec<(Option<String>, String)>,
    /// `-r __node:=y` / `-r __name:=y` rules.
    pub node_name: Vec<(Option<String>, String)>,
    /// `--log-level` values (a level, or `logger:=level`), in order.
    pub log_levels: Vec<String>,
    /// Arguments outside `--ros-args ... --`.
    pub user_args: Vec<String>,
}

/// A malformed ROS argument.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArgsError {
    /// An option needs a value and none followed.
    #[error("`{0}` needs an argument")]
    MissingValue(String),
    /// A `-p` or `-r` rule without `:=`.
    #[error("`{option} {rule}`: expected `name:=value`")]
    NoAssignment {
        /// The option (`-p`, `-r`).
        option: String,
        /// The rule as given.
        rule: String,
    },
    /// A `-p` value that is not YAML.
    #[error("parameter `{name}`: value `{value}` is not YAML: {reason}")]
    BadValue {
        /// The parameter.
        name: String,
        /// The value as given.
        value: String,
        /// The YAML parser's message.
        reason: String,
    },
    /// A ROS option this implementation does not know.
    #[error("unknown ROS argument `{0}`")]
    Unknown(String),
}

/// Splits `[node:]lhs:=rhs` into its parts.
fn split_rule(option: &str, rule: &str) -> Result<(Option<String>, String, String), ArgsError> {
    let Some((lhs, rhs)) = rule.split_once(":=") else {
        return Err(ArgsError::NoAssignment {
            option: option.to_string(),
            rule: rule.to_string(),
        });
    };
    let (node, name) = match lhs.split_once(':') {
        Some((node, name)) => (Some(node.to_string()), name.to_string()),
        None => (None, lhs.to_string()),
    };
    Ok((node, name, rhs.to_string()))
}

impl RosArgs {
    /// Parses the process arguments after the program name.
    pub fn parse<I, S>(args: I) -> Result<RosArgs, ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut in_ros = false;
        let mut it = args.into_iter().map(Into::into);
        while let Some(arg) = it.next() {
            if arg == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                out.user_args.push(arg);
                continue;
            }
            let mut value = |option: &str| {
                it.next()
                    .ok_or_else(|| ArgsError::MissingValue(option.to_string()))
            };
            match arg.as_str() {
                "--" => in_ros = false,
                "-p" | "--param" => {
                    let rule = value(&arg)?;
                    let (node, name, text) = split_rule(&arg, &rule)?;
                    let parsed: Value =
                        serde_yaml_ng::from_str(&text).map_err(|e| ArgsError::BadValue {
                            name: name.clone(),
                            value: text.clone(),
                            reason: e.to_string(),
                        })?;
                    // `-p name:=` sets the empty string, as rcl does.
                    let parsed = if text.is_empty() {
                        Value::String(String::new())
                    } else {
                        parsed
                    };
                    out.params.push(ParamOverride {
                        node,
                        name,
                        value: parsed,
                    });
                }
                "--params-file" => out.params_files.push(value(&arg)?.into()),
                "-r" | "--remap" => {
                    let rule = value(&arg)?;
                    let (node, from, to) = split_rule(&arg, &rule)?;
                    match from.as_str() {
                        "__ns" => out.namespace.push((node, to)),
                        "__node" | "__name" => out.node_name.push((node, to)),
                        _ => out.remaps.push(Remap { node, from, to }),
                    }
                }
                "--log-level" => out.log_levels.push(value(&arg)?),
                // Accepted and without effect here: security enclaves and log sinks.
                "-e" | "--enclave" | "--log-config-file" => {
                    value(&arg)?;
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                other => return Err(ArgsError::Unknown(other.to_string())),
            }
        }
        Ok(out)
    }

    /// Whether a rule aimed at `target` applies to the node called `node_name` (its name before
    /// `__node` remapping, as rcl matches it).
    fn applies(target: &Option<String>, node_name: &str) -> bool {
        target.as_deref().is_none_or(|t| t == node_name)
    }

    /// The node name after `__node` rules, starting from the name the program gives it.
    pub fn resolved_node_name(&self, default: &str) -> String {
        self.node_name
            .iter()
            .filter(|(t, _)| Self::applies(t, default))
            .map(|(_, n)| n.clone())
            .next_back()
            .unwrap_or_else(|| default.to_string())
    }

    /// The namespace after `__ns` rules; `default` otherwise. Always absolute, no trailing slash
    /// (except the root `/`).
    pub fn resolved_namespace(&self, node_default: &str, default: &str) -> String {
        let ns = self
            .namespace
            .iter()
            .filter(|(t, _)| Self::applies(t, node_default))
            .map(|(_, n)| n.clone())
            .next_back()
            .unwrap_or_else(|| default.to_string());
        let trimmed = ns.trim_end_matches('/');
        if trimmed.is_empty() {
            "/".to_string()
        } else if trimmed.starts_with('/') {
            trimmed.to_string()
        } else {
            format!("/{trimmed}")
        }
    }

    /// The `-p` rules that apply to the node called `node_name`, in order.
    pub fn params_for<'a>(&'a self, node_name: &'a str) -> impl Iterator<Item = &'a ParamOverride> {
        self.params
            .iter()
            .filter(move |p| Self::applies(&p.node, node_name))
    }

    /// The `-r` rules that apply to the node called `node_name`, in order.
    pub fn remaps_for<'a>(&'a self, node_name: &'a str) -> impl Iterator<Item = &'a Remap> {
        self.remaps
            .iter()
            .filter(move |r| Self::applies(&r.node, node_name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(line: &str) -> RosArgs {
        RosArgs::parse(line.split_whitespace()).unwrap()
    }

    #[test]
    fn reads_every_kind_of_rule() {
        let a = parse(
            "--ros-args -p epsilon:=0.25 --param grid:=[10,5] -p name:=gate --params-file a.yaml \
             -r __ns:=/x -r __node:=env_2 -r results:=/other/results --log-level debug",
        );
        assert_eq!(a.params.len(), 3);
        assert_eq!(a.params[0].name, "epsilon");
        assert_eq!(a.params[0].value, Value::from(0.25));
        assert_eq!(
            a.params[1].value,
            serde_yaml_ng::from_str::<Value>("[10, 5]").unwrap()
        );
        assert_eq!(a.params[2].value, Value::from("gate"));
        assert_eq!(a.params_files, vec![std::path::PathBuf::from("a.yaml")]);
        assert_eq!(a.resolved_namespace("environment", "/sprl"), "/x");
        assert_eq!(a.resolved_node_name("environment"), "env_2");
        assert_eq!(
            a.remaps,
            vec![Remap {
                node: None,
                from: "results".into(),
                to: "/other/results".into()
            }]
        );
        assert_eq!(a.log_levels, vec!["debug".to_string()]);
        assert!(a.user_args.is_empty());
    }

    #[test]
    fn defaults_apply_without_rules() {
        let a = parse("--ros-args");
        assert_eq!(a.resolved_namespace("update", "/sprl"), "/sprl");
        assert_eq!(a.resolved_node_name("update"), "update");
        let a = parse("--ros-args -r __ns:=relative/ns/");
        assert_eq!(a.resolved_namespace("update", "/sprl"), "/relative/ns");
        let a = parse("--ros-args -r __ns:=/");
        assert_eq!(a.resolved_namespace("update", "/sprl"), "/");
    }

    #[test]
    fn node_targeted_rules_apply_only_to_their_node() {
        let a = parse(
            "--ros-args -p update:epsilon:=0.3 -p seed:=4 -r policy:__ns:=/p -r update:__node:=u",
        );
        let update: Vec<_> = a.params_for("update").map(|p| p.name.as_str()).collect();
        assert_eq!(update, ["epsilon", "seed"]);
        let policy: Vec<_> = a.params_for("policy").map(|p| p.name.as_str()).collect();
        assert_eq!(policy, ["seed"]);
        assert_eq!(a.resolved_namespace("policy", "/sprl"), "/p");
        assert_eq!(a.resolved_namespace("update", "/sprl"), "/sprl");
        assert_eq!(a.resolved_node_name("update"), "u");
        assert_eq!(a.resolved_node_name("policy"), "policy");
    }

    #[test]
    fn later_rules_win_and_sections_end_at_double_dash() {
        let a = parse("mine --ros-args -r __node:=a -r __node:=b -- tail --ros-args -p x:=1");
        assert_eq!(a.resolved_node_name("n"), "b");
        assert_eq!(a.user_args, ["mine", "tail"]);
        assert_eq!(a.params.len(), 1);
    }

    #[test]
    fn yaml_values_keep_their_types() {
        let a = parse("--ros-args -p i:=3 -p f:=3.0 -p b:=true -p s:='3' -p e:=");
        let v: Vec<&Value> = a.params.iter().map(|p| &p.value).collect();
        assert!(v[0].is_u64());
        assert!(v[1].is_f64());
        assert!(v[2].is_bool());
        assert_eq!(v[3], &Value::from("3"));
        assert_eq!(v[4], &Value::from(""));
    }

    #[test]
    fn malformed_rules_are_errors() {
        let err = |line: &str| RosArgs::parse(line.split_whitespace()).unwrap_err();
        assert_eq!(err("--ros-args -p"), ArgsError::MissingValue("-p".into()));
        assert!(matches!(
            err("--ros-args -p epsilon=0.4"),
            ArgsError::NoAssignment { .. }
        ));
        assert!(matches!(
            err("--ros-args -p x:=[1,"),
            ArgsError::BadValue { .. }
        ));
        assert_eq!(
            err("--ros-args --bogus"),
            ArgsError::Unknown("--bogus".into())
        );
        assert_eq!(
            err("--ros-args --params-file"),
            ArgsError::MissingValue("--params-file".into())
        );
    }
}
