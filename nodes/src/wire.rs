//! An update on the wire: the four messages an update of iteration `i` becomes, built in one
//! place for the three that need them: the update node publishes them ([`crate::graph`]), the
//! recorder of `sprl train` writes them to its bag ([`crate::bag::bus_recorder`]) and replay compares the
//! recomputed ones with the recorded ones ([`crate::bag::replay`]).

use sprl_core::roles::UpdateResult;
use sprl_msgs::msg;

use crate::convert::{self, SummaryContext};
use crate::field_diff::{FieldDifference, first_difference};
use crate::transport::{CONTEXT_DISTRIBUTION, DEFAULT_NAMESPACE, POLICY, SUMMARY, WEIGHTS};

/// What an update publishes, in the order the update node publishes it: `weights` of `i`,
/// `policy` and `context_distribution` for `i + 1`, then `summary` of `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateMessages {
    /// The dual's sample weights.
    pub weights: msg::Weights,
    /// The next policy (carrying `i + 1`).
    pub policy: msg::Policy,
    /// The next context distribution (carrying `i + 1`).
    pub distribution: msg::ContextDistribution,
    /// The iteration's summary.
    pub summary: msg::IterationSummary,
}

/// The topic (absolute, in the default namespace) and field where two updates differ.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UpdateDifference {
    /// The topic of the differing message, e.g. `/sprl/weights`.
    pub topic: String,
    /// The field and values.
    pub difference: FieldDifference,
}

impl UpdateMessages {
    /// The messages of update `u` of the run `c` describes.
    pub fn of(c: SummaryContext<'_>, u: &UpdateResult) -> UpdateMessages {
        let next = u.iteration + 1;
        UpdateMessages {
            weights: convert::weights_to_msg(c.run_id, u),
            policy: convert::policy_to_msg(c.run_id, next, &u.policy),
            distribution: convert::distribution_to_msg(c.run_id, next, &u.context),
            summary: convert::summary_to_msg(c, &u.summary),
        }
    }

    /// The first field, in publishing order, in which these messages differ from the
    /// `recorded` ones (floats bit for bit); `None` if they are identical.
    pub fn first_difference(&self, recorded: &UpdateMessages) -> Option<UpdateDifference> {
        [
            (
                WEIGHTS.name,
                first_difference(&self.weights, &recorded.weights),
            ),
            (
                POLICY.name,
                first_difference(&self.policy, &recorded.policy),
            ),
            (
                CONTEXT_DISTRIBUTION.name,
                first_difference(&self.distribution, &recorded.distribution),
            ),
            (
                SUMMARY.name,
                first_difference(&self.summary, &recorded.summary),
            ),
        ]
        .into_iter()
        .find_map(|(topic, d)| {
            d.map(|difference| UpdateDifference {
                topic: format!("{DEFAULT_NAMESPACE}/{topic}"),
                difference,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_difference_names_the_topic_in_publishing_order() {
        let ours = UpdateMessages {
            weights: msg::Weights {
                policy_weights: vec![0.5, 0.5],
                ..msg::Weights::default()
            },
            policy: msg::Policy::default(),
            distribution: msg::ContextDistribution {
                mean: vec![-4.0, 0.2],
                ..msg::ContextDistribution::default()
            },
            summary: msg::IterationSummary::default(),
        };
        assert_eq!(ours.first_difference(&ours.clone()), None);
        let mut recorded = ours.clone();
        recorded.summary.alpha = 1.0;
        recorded.distribution.mean[1] = 0.25;
        let d = ours.first_difference(&recorded).unwrap();
        assert_eq!(d.topic, "/sprl/context_distribution");
        assert_eq!(d.difference.field, "mean[1]");
        recorded.distribution = ours.distribution.clone();
        let d = ours.first_difference(&recorded).unwrap();
        assert_eq!(
            (d.topic.as_str(), d.difference.field.as_str()),
            ("/sprl/summary", "alpha")
        );
    }
}
