//! The first field in which two messages differ, found from the messages' own definitions:
//! both are serialised field by field (the `serde` derive of the types generated from the
//! `.msg` files) and walked side by side, so that a new field is compared without a list to
//! keep in step. Floats compare bit for bit (`-0.0` differs from `0.0`, a NaN payload counts);
//! everything else by value.

use serde::Serialize;
use serde_yaml_ng::Value;

/// Where two messages differ.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDifference {
    /// The field, with an index for a sequence element (`policy_weights[2]`).
    pub field: String,
    /// Recorded and recomputed values.
    pub detail: String,
}

/// The first field, in declaration order, in which `ours` differs from `recorded`; `None` if
/// they are identical.
pub fn first_difference<T: Serialize>(ours: &T, recorded: &T) -> Option<FieldDifference> {
    match (
        serde_yaml_ng::to_value(ours),
        serde_yaml_ng::to_value(recorded),
    ) {
        (Ok(a), Ok(b)) => walk("", &a, &b),
        (Err(e), _) | (_, Err(e)) => Some(FieldDifference {
            field: String::new(),
            detail: format!("not comparable: {e}"),
        }),
    }
}

fn walk(path: &str, ours: &Value, recorded: &Value) -> Option<FieldDifference> {
    let differs = |detail: String| {
        Some(FieldDifference {
            field: path.to_string(),
            detail,
        })
    };
    match (ours, recorded) {
        (Value::Mapping(a), Value::Mapping(b)) => a.iter().find_map(|(key, value)| {
            let name = key.as_str().map_or_else(|| text(key), str::to_string);
            let field = if path.is_empty() {
                name
            } else {
                format!("{path}.{name}")
            };
            match b.get(key) {
                Some(other) => walk(&field, value, other),
                None => Some(FieldDifference {
                    field,
                    detail: "not in the recorded message".to_string(),
                }),
            }
        }),
        (Value::Sequence(a), Value::Sequence(b)) if a.len() != b.len() => differs(format!(
            "recorded {} values, recomputed {}",
            b.len(),
            a.len()
        )),
        (Value::Sequence(a), Value::Sequence(b)) => a
            .iter()
            .zip(b)
            .enumerate()
            .find_map(|(k, (x, y))| walk(&format!("{path}[{k}]"), x, y)),
        (a, b) => match (float(a), float(b)) {
            (Some(x), Some(y)) => (x.to_bits() != y.to_bits())
                .then(|| format!("recorded {y:e}, recomputed {x:e}"))
                .and_then(differs),
            _ => (a != b)
                .then(|| format!("recorded {}, recomputed {}", text(b), text(a)))
                .and_then(differs),
        },
    }
}

fn float(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) if n.is_f64() => n.as_f64(),
        _ => None,
    }
}

/// A value as its debug text (`"abc"` quoted, numbers and booleans bare).
fn text(v: &Value) -> String {
    match v {
        Value::String(s) => format!("{s:?}"),
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => b.to_string(),
        other => serde_yaml_ng::to_string(other)
            .unwrap_or_default()
            .trim()
            .to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sprl_msgs::msg;

    fn weights() -> msg::Weights {
        msg::Weights {
            run_id: "r".into(),
            iteration: 4,
            policy_weights: vec![0.25, 0.5, 0.25],
            context_weights: vec![1.0],
        }
    }

    #[test]
    fn the_first_differing_field_is_named_with_its_index() {
        let recorded = weights();
        assert_eq!(first_difference(&recorded.clone(), &recorded), None);
        let mut ours = recorded.clone();
        ours.policy_weights[2] = 0.25f64.next_up();
        ours.context_weights[0] = 2.0;
        let d = first_difference(&ours, &recorded).unwrap();
        assert_eq!(d.field, "policy_weights[2]");
        assert!(
            d.detail.starts_with("recorded 2.5e-1, recomputed"),
            "{}",
            d.detail
        );
    }

    #[test]
    fn floats_compare_as_bits_and_other_fields_by_value() {
        let recorded = weights();
        // -0.0 and 0.0 compare equal as numbers but not as bits.
        let mut a = recorded.clone();
        a.context_weights[0] = 0.0;
        let mut b = recorded.clone();
        b.context_weights[0] = -0.0;
        assert_eq!(
            first_difference(&a, &b).map(|d| d.field).as_deref(),
            Some("context_weights[0]")
        );
        let mut longer = recorded.clone();
        longer.context_weights.push(2.0);
        let d = first_difference(&recorded, &longer).unwrap();
        assert_eq!(
            (d.field.as_str(), d.detail.as_str()),
            ("context_weights", "recorded 2 values, recomputed 1")
        );
        let mut other = recorded.clone();
        other.run_id = "s".into();
        other.iteration = 5;
        let d = first_difference(&other, &recorded).unwrap();
        assert_eq!(
            (d.field.as_str(), d.detail.as_str()),
            ("run_id", r#"recorded "r", recomputed "s""#)
        );
    }
}
