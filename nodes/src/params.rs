//! ROS 2 parameter files and parameter trees.
//!
//! A parameter file maps node names to `ros__parameters` (ROS 2 "YAML parameter file" format):
//!
//! ```yaml
//! /**:                 # every node
//!   ros__parameters: {seed: 3}
//! update:              # the node called `update`, in any namespace
//!   ros__parameters:
//!     epsilon: 0.4
//!     alpha: {mode: steps}   # nested parameters are named `alpha.mode`
//! /sprl/policy:        # the node `/sprl/policy` only
//!   ros__parameters: {...}
//! ```
//!
//! Nested namespace keys (`sprl: {policy: {ros__parameters: ...}}`) and `/**/name` are accepted
//! too. Later files and later sections override earlier ones, key by key.

use serde_yaml_ng::{Mapping, Value};

/// The key under which a node's parameters sit.
pub const ROS_PARAMETERS: &str = "ros__parameters";

/// A parameter file that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// The file could not be read.
    #[error("parameter file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not YAML, or not a mapping of node names.
    #[error("parameter file {path}: {reason}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// Reads a parameter file as YAML.
pub fn read_file(path: &std::path::Path) -> Result<Mapping, ParamsError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ParamsError::Io {
        path: shown.clone(),
        source,
    })?;
    from_text(&text, shown)
}

/// Parses the text of a parameter file; errors name the file as `shown`.
pub fn from_text(text: &str, shown: String) -> Result<Mapping, ParamsError> {
    match serde_yaml_ng::from_str::<Value>(text) {
        Ok(Value::Mapping(m)) => Ok(m),
        Ok(Value::Null) => Ok(Mapping::new()),
        Ok(_) => Err(ParamsError::Format {
            path: shown,
            reason: "the top level is not a mapping of node names".into(),
        }),
        Err(e) => Err(ParamsError::Format {
            path: shown,
            reason: e.to_string(),
        }),
    }
}

/// Whether a top-level key of a parameter file names the node `name` in `namespace`.
fn key_matches(key: &str, namespace: &str, name: &str) -> bool {
    let fqn = if namespace == "/" {
        format!("/{name}")
    } else {
        format!("{namespace}/{name}")
    };
    key == "/**" || key == name || key == fqn || key == format!("/**/{name}")
}

/// Deep-merges `overlay` into `base`: mappings key by key, anything else replaced.
pub fn merge(base: &mut Mapping, overlay: &Mapping) {
    for (k, v) in overlay {
        match (base.get_mut(k), v) {
            (Some(Value::Mapping(b)), Value::Mapping(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Collects the `ros__parameters` of every section of `file` that names the node, in file order,
/// into `out`. `prefix` is the namespace path of nested keys walked so far.
fn collect(file: &Mapping, prefix: &str, namespace: &str, name: &str, out: &mut Mapping) {
    for (k, v) in file {
        let (Some(key), Value::Mapping(body)) = (k.as_str(), v) else {
            continue;
        };
        let full = if prefix.is_empty() || key.starts_with('/') {
            key.to_string()
        } else {
            format!("{prefix}/{key}")
        };
        match body.get(ROS_PARAMETERS) {
            Some(Value::Mapping(params)) => {
                if key_matches(&full, namespace, name) {
                    merge(out, params);
                }
            }
            _ => {
                let nested = if full.starts_with('/') {
                    full
                } else {
                    format!("/{full}")
                };
                collect(body, &nested, namespace, name, out);
            }
        }
    }
}

/// The parameters the files give the node `name` in `namespace`, later files winning.
pub fn node_parameters(files: &[Mapping], namespace: &str, name: &str) -> Mapping {
    let mut out = Mapping::new();
    for file in files {
        collect(file, "", namespace, name, &mut out);
    }
    out
}

/// Sets the dotted parameter `name` (`alpha.mode`) in a nested tree, creating mappings on the way.
pub fn set_dotted(tree: &mut Mapping, name: &str, value: Value) {
    match name.split_once('.') {
        None => {
            tree.insert(Value::from(name), value);
        }
        Some((head, rest)) => {
            let key = Value::from(head);
            if !matches!(tree.get(&key), Some(Value::Mapping(_))) {
                tree.insert(key.clone(), Value::Mapping(Mapping::new()));
            }
            if let Some(Value::Mapping(sub)) = tree.get_mut(&key) {
                set_dotted(sub, rest, value);
            }
        }
    }
}

/// Gets the dotted parameter `name` from a nested tree.
pub fn get_dotted<'a>(tree: &'a Mapping, name: &str) -> Option<&'a Value> {
    match name.split_once('.') {
        None => tree.get(name),
        Some((head, rest)) => match tree.get(head)? {
            Value::Mapping(sub) => get_dotted(sub, rest),
            _ => None,
        },
    }
}

/// The leaves of a nested tree with their dotted names, in tree order.
pub fn flatten(tree: &Mapping) -> Vec<(String, Value)> {
    fn walk(tree: &Mapping, prefix: &str, out: &mut Vec<(String, Value)>) {
        for (k, v) in tree {
            let key = match k {
                Value::String(s) => s.clone(),
                other => serde_yaml_ng::to_string(other)
                    .unwrap_or_default()
                    .trim()
                    .to_string(),
            };
            let name = if prefix.is_empty() {
                key
            } else {
                format!("{prefix}.{key}")
            };
            match v {
                Value::Mapping(sub) => walk(sub, &name, out),
                leaf => out.push((name, leaf.clone())),
            }
        }
    }
    let mut out = Vec::new();
    walk(tree, "", &mut out);
    out
}

/// A YAML value as a ROS 2 parameter value: scalars, and homogeneous sequences of them
/// (integers widen to doubles in a sequence that also holds doubles). `None` for anything
/// ROS 2 parameters cannot hold.
pub fn to_parameter_value(value: &Value) -> Option<ros2_client::ParameterValue> {
    use ros2_client::ParameterValue as P;
    Some(match value {
        Value::Bool(b) => P::Boolean(*b),
        Value::Number(n) if n.is_i64() || n.is_u64() => P::Integer(n.as_i64()?),
        Value::Number(n) => P::Double(n.as_f64()?),
        Value::String(s) => P::String(s.clone()),
        Value::Sequence(items) if items.is_empty() => P::StringArray(Vec::new()),
        Value::Sequence(items) => {
            if items.iter().all(Value::is_bool) {
                P::BooleanArray(items.iter().filter_map(Value::as_bool).collect())
            } else if items.iter().all(|v| v.is_i64() || v.is_u64()) {
                P::IntegerArray(items.iter().map(Value::as_i64).collect::<Option<_>>()?)
            } else if items.iter().all(Value::is_number) {
                P::DoubleArray(items.iter().map(Value::as_f64).collect::<Option<_>>()?)
            } else if items.iter().all(Value::is_string) {
                P::StringArray(
                    items
                        .iter()
                        .filter_map(|v| v.as_str().map(str::to_string))
                        .collect(),
                )
            } else {
                return None;
            }
        }
        _ => return None,
    })
}

/// A ROS 2 parameter value as YAML (the inverse of [`to_parameter_value`]).
pub fn from_parameter_value(value: &ros2_client::ParameterValue) -> Value {
    use ros2_client::ParameterValue as P;
    match value {
        P::NotSet => Value::Null,
        P::Boolean(b) => Value::from(*b),
        P::Integer(i) => Value::from(*i),
        P::Double(d) => Value::from(*d),
        P::String(s) => Value::from(s.clone()),
        P::ByteArray(v) => Value::Sequence(v.iter().map(|x| Value::from(*x)).collect()),
        P::BooleanArray(v) => Value::Sequence(v.iter().map(|x| Value::from(*x)).collect()),
        P::IntegerArray(v) => Value::Sequence(v.iter().map(|x| Value::from(*x)).collect()),
        P::DoubleArray(v) => Value::Sequence(v.iter().map(|x| Value::from(*x)).collect()),
        P::StringArray(v) => Value::Sequence(v.iter().map(|x| Value::from(x.clone())).collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yaml(text: &str) -> Mapping {
        serde_yaml_ng::from_str(text).unwrap()
    }

    #[test]
    fn sections_are_chosen_by_node_name_and_merged_in_order() {
        let a = yaml(
            "/**:\n  ros__parameters: {seed: 1, run_id: a}\n\
             update:\n  ros__parameters: {epsilon: 0.4, alpha: {mode: steps, values: [0.0, 1.0]}}\n\
             policy:\n  ros__parameters: {theta_dim: 14}\n",
        );
        let b = yaml(
            "/sprl/update:\n  ros__parameters: {alpha: {mode: auto}}\n\
             sprl:\n  update:\n    ros__parameters: {seed: 9}\n\
             /other/update:\n  ros__parameters: {epsilon: 9.0}\n",
        );
        let p = node_parameters(&[a, b], "/sprl", "update");
        assert_eq!(get_dotted(&p, "seed"), Some(&Value::from(9)));
        assert_eq!(get_dotted(&p, "run_id"), Some(&Value::from("a")));
        assert_eq!(get_dotted(&p, "epsilon"), Some(&Value::from(0.4)));
        assert_eq!(get_dotted(&p, "alpha.mode"), Some(&Value::from("auto")));
        assert!(get_dotted(&p, "alpha.values").is_some());
        assert_eq!(get_dotted(&p, "theta_dim"), None);
    }

    #[test]
    fn dotted_names_set_and_flatten() {
        let mut t = Mapping::new();
        set_dotted(&mut t, "alpha.mode", Value::from("steps"));
        set_dotted(&mut t, "alpha.offset", Value::from(140));
        set_dotted(&mut t, "epsilon", Value::from(0.4));
        set_dotted(&mut t, "epsilon.x", Value::from(1)); // a scalar becomes a mapping
        let flat = flatten(&t);
        let names: Vec<&str> = flat.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["alpha.mode", "alpha.offset", "epsilon.x"]);
    }

    #[test]
    fn yaml_values_map_to_ros2_parameter_types() {
        use ros2_client::ParameterValue as P;
        let v = |s: &str| to_parameter_value(&serde_yaml_ng::from_str(s).unwrap());
        assert_eq!(v("3"), Some(P::Integer(3)));
        assert_eq!(v("0.4"), Some(P::Double(0.4)));
        assert_eq!(v("[1, 2.5]"), Some(P::DoubleArray(vec![1.0, 2.5])));
        assert_eq!(v("[10, 5]"), Some(P::IntegerArray(vec![10, 5])));
        assert_eq!(
            v("[a, b]"),
            Some(P::StringArray(vec!["a".into(), "b".into()]))
        );
        assert_eq!(v("[a, 1]"), None);
        assert_eq!(v("{a: 1}"), None);
        for text in ["3", "0.4", "[1.0, 2.5]", "[10, 5]", "true", "x"] {
            let value: Value = serde_yaml_ng::from_str(text).unwrap();
            let back = from_parameter_value(&to_parameter_value(&value).unwrap());
            assert_eq!(back, value, "{text}");
        }
    }
}
