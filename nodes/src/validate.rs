//! Checks every received message before it can touch a role's state: the run id, the
//! iteration, the sizes of its vectors and the finiteness of its floats. A rejected message is
//! logged with the topic and the field and then dropped.

use sprl_msgs::SprlMessage;

/// Why a message was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{topic}: rejected {message} (iteration {iteration}): field `{field}` {reason}")]
pub struct Rejection {
    /// The resolved topic name it came on.
    pub topic: String,
    /// The message type.
    pub message: &'static str,
    /// Its iteration, as it claims.
    pub iteration: i64,
    /// The offending field (with an index for a sequence element: `theta[3]`).
    pub field: String,
    /// What is wrong with it.
    pub reason: String,
}

impl Rejection {
    /// Logs the rejection as a warning with topic and field as structured fields.
    pub fn log(&self) {
        tracing::warn!(
            topic = %self.topic,
            field = %self.field,
            msg_type = self.message,
            iteration = self.iteration,
            "rejected: {}",
            self.reason
        );
    }
}

/// A checker bound to one topic and run.
#[derive(Debug, Clone)]
pub struct Checker<'a> {
    /// The resolved topic.
    pub topic: &'a str,
    /// The run id every message must carry.
    pub run_id: &'a str,
}

impl Checker<'_> {
    /// A rejection of `m` for `field`.
    pub fn invalid<T: SprlMessage>(
        &self,
        m: &T,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Rejection {
        Rejection {
            topic: self.topic.to_string(),
            message: T::NAME,
            iteration: m.iteration(),
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The checks every message gets: the run id, the iteration within `iterations` (pre-fill
    /// iterations are negative), finite floats.
    pub fn common<T: SprlMessage>(
        &self,
        m: &T,
        iterations: std::ops::Range<i64>,
    ) -> Result<(), Rejection> {
        if m.run_id() != self.run_id {
            return Err(self.invalid(
                m,
                "run_id",
                format!("is {:?}, not this run's {:?}", m.run_id(), self.run_id),
            ));
        }
        if !iterations.contains(&m.iteration()) {
            return Err(self.invalid(
                m,
                "iteration",
                format!(
                    "is {}, the run's iterations are {} to {}",
                    m.iteration(),
                    iterations.start,
                    iterations.end - 1
                ),
            ));
        }
        if let Some(bad) = m.first_non_finite() {
            let field = match bad.index {
                Some(i) => format!("{}[{i}]", bad.field),
                None => bad.field.to_string(),
            };
            return Err(self.invalid(m, field, format!("is {}, not a finite number", bad.value)));
        }
        Ok(())
    }

    /// Checks that a sequence field has `expected` values.
    pub fn len<T: SprlMessage>(
        &self,
        m: &T,
        field: &str,
        actual: usize,
        expected: usize,
    ) -> Result<(), Rejection> {
        if actual == expected {
            Ok(())
        } else {
            Err(self.invalid(
                m,
                field,
                format!("has {actual} values, expected {expected}"),
            ))
        }
    }

    /// Checks that an index field is below `bound`.
    pub fn below<T: SprlMessage>(
        &self,
        m: &T,
        field: &str,
        value: u64,
        bound: u64,
    ) -> Result<(), Rejection> {
        if value < bound {
            Ok(())
        } else {
            Err(self.invalid(m, field, format!("is {value}, must be below {bound}")))
        }
    }

    /// Checks that a scalar field has the expected value.
    pub fn equals<T: SprlMessage, V: PartialEq + std::fmt::Debug>(
        &self,
        m: &T,
        field: &str,
        actual: V,
        expected: V,
    ) -> Result<(), Rejection> {
        if actual == expected {
            Ok(())
        } else {
            Err(self.invalid(m, field, format!("is {actual:?}, expected {expected:?}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sprl_msgs::msg::{EpisodeRequestBatch, EpisodeResultBatch};

    const CHECK: Checker<'static> = Checker {
        topic: "/sprl/episode_results",
        run_id: "run",
    };

    fn result() -> EpisodeResultBatch {
        EpisodeResultBatch {
            run_id: "run".into(),
            iteration: 2,
            episodes: vec![5],
            rewards: vec![1.0],
            successes: vec![false],
            worker: "/sprl/environment".into(),
        }
    }

    #[test]
    fn a_good_message_passes() {
        assert_eq!(CHECK.common(&result(), -9..10), Ok(()));
    }

    #[test]
    fn each_fault_names_its_field_and_topic() {
        let r = EpisodeResultBatch {
            run_id: "other".into(),
            ..result()
        };
        let e = CHECK.common(&r, -9..10).unwrap_err();
        assert_eq!(
            (e.topic.as_str(), e.field.as_str()),
            ("/sprl/episode_results", "run_id")
        );

        let r = EpisodeResultBatch {
            rewards: vec![1.0, f64::NAN],
            ..result()
        };
        assert_eq!(CHECK.common(&r, -9..10).unwrap_err().field, "rewards[1]");

        let r = EpisodeResultBatch {
            iteration: 10,
            ..result()
        };
        assert_eq!(CHECK.common(&r, -9..10).unwrap_err().field, "iteration");

        let q = EpisodeRequestBatch {
            run_id: "run".into(),
            thetas: vec![0.0, f64::NEG_INFINITY],
            ..Default::default()
        };
        let e = CHECK.common(&q, -9..10).unwrap_err();
        assert_eq!(e.field, "thetas[1]");
        assert!(e.to_string().contains("/sprl/episode_results"), "{e}");
        let e = CHECK.len(&q, "thetas", q.thetas.len(), 14).unwrap_err();
        assert_eq!(e.reason, "has 2 values, expected 14");
        assert!(CHECK.below(&q, "episode", 100, 100).is_err());
        assert!(CHECK.below(&q, "episode", 99, 100).is_ok());
    }
}
