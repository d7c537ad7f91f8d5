//! Reading a recorded run back ([`RecordedRun::read`]) and recomputing it
//! ([`RecordedRun::replay`]): the recorded episode requests and results go through a fresh
//! update role of the bag's setting and seed, iteration by iteration from the first pre-fill
//! batch (negative iterations), and each update's weights, policy, context distribution and
//! summary are compared bit for bit with the recorded ones. Replaying from the start also
//! rebuilds what is not recorded, the buffer and the dual solution each update warm-starts
//! from, so the replayed state is where a resumed run continues
//! ([`sprl_core::runner::train_from`]).

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use sprl_core::config::{ConfigError, Setting};
use sprl_core::roles::{self, EvalStats, IterationSummary, UpdateError, UpdateRole};
use sprl_core::runner::ResumeState;
use sprl_msgs::foreign::visualization_msgs::MarkerArray;
use sprl_msgs::{CdrError, SprlMessage, msg};
use sprl_rosbag::{BagError, BagInfo, MessageTimes, MetadataState};

use crate::bag::bus_recorder::{
    CUSTOM_RUN_ID, CUSTOM_SEED, CUSTOM_SETTING, CUSTOM_SETTING_NAME, known_definitions, topic_name,
};
use crate::convert::{self, Shapes, SummaryContext};
use crate::transport;
use crate::validate::{Checker, Rejection};
use crate::wire::UpdateMessages;

/// Why a bag could not be read back as a run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The bag could not be read.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The bag does not say which run it holds.
    #[error(
        "{path}: metadata.yaml has no `{key}` in custom_data (not a bag of `sprl train`, or \
         metadata.yaml is missing: run `sprl bag recover`)"
    )]
    MissingCustomData {
        /// The bag.
        path: PathBuf,
        /// The missing key.
        key: &'static str,
    },
    /// The recorded seed is not a number.
    #[error("{path}: custom_data {CUSTOM_SEED} = {value:?} is not a seed")]
    BadSeed {
        /// The bag.
        path: PathBuf,
        /// The value.
        value: String,
    },
    /// The recorded setting does not load.
    #[error("{path}: the recorded setting: {source}")]
    Setting {
        /// The bag.
        path: PathBuf,
        /// The cause.
        source: ConfigError,
    },
    /// A recorded message does not decode.
    #[error("{topic} message {index}: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// Its index on the topic (0-based).
        index: u64,
        /// The cause.
        source: CdrError,
    },
    /// A recorded message is malformed for this run.
    #[error(transparent)]
    Rejected(#[from] Rejection),
    /// The update role refused the recorded episodes.
    #[error(transparent)]
    Update(#[from] UpdateError),
    /// The update role could not be built.
    #[error("the update role: {0}")]
    Math(#[from] sprl_core::error::MathError),
    /// A topic of the run holds another message type than this version reads there (bags of
    /// the per-episode `EpisodeRequest` and `EpisodeResult`, recorded before 2026-12-25).
    #[error("{path}: {topic} holds {recorded}, where this version of sprl reads {expected}")]
    WrongType {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The recorded type name.
        recorded: String,
        /// The type name this version reads on the topic.
        expected: String,
    },
}

/// The topic of `spec` in `info` must have `T`'s type, if the bag has it.
fn check_type<T: SprlMessage>(
    info: &BagInfo,
    path: &Path,
    spec: &transport::TopicSpec<T>,
) -> Result<(), ReplayError> {
    let topic = topic_name(spec);
    match info.topic(&topic) {
        Some(t) if t.type_name != T::ros_type_name() => Err(ReplayError::WrongType {
            path: path.to_path_buf(),
            topic,
            recorded: t.type_name.clone(),
            expected: T::ros_type_name(),
        }),
        _ => Ok(()),
    }
}

/// A recorded message as stored, for copying into another bag.
#[derive(Debug, Clone)]
pub struct RawMessage {
    /// The topic.
    pub topic: String,
    /// Its times.
    pub times: MessageTimes,
    /// Its CDR bytes.
    pub data: Vec<u8>,
}

/// What the bag holds of one iteration.
#[derive(Debug, Clone, Default)]
pub struct RecordedIteration {
    /// Requests by episode.
    pub requests: BTreeMap<u32, roles::EpisodeRequest>,
    /// Results by episode.
    pub results: BTreeMap<u32, roles::EpisodeResult>,
    /// The update's weights.
    pub weights: Option<msg::Weights>,
    /// The policy the update produced (carrying iteration + 1).
    pub policy: Option<msg::Policy>,
    /// The context distribution the update produced (carrying iteration + 1).
    pub distribution: Option<msg::ContextDistribution>,
    /// The update's summary.
    pub summary: Option<msg::IterationSummary>,
    /// Index in [`RecordedRun::raw`] one past the last message of this iteration's update.
    pub update_end: Option<usize>,
}

impl RecordedIteration {
    /// All four messages of the update are there.
    pub fn update_complete(&self) -> bool {
        self.weights.is_some()
            && self.policy.is_some()
            && self.distribution.is_some()
            && self.summary.is_some()
    }

    /// The update's four messages, if all are there.
    pub fn update(&self) -> Option<UpdateMessages> {
        Some(UpdateMessages {
            weights: self.weights.clone()?,
            policy: self.policy.clone()?,
            distribution: self.distribution.clone()?,
            summary: self.summary.clone()?,
        })
    }
}

/// A recorded run: the bag's setting, seed and run id and its messages by iteration.
#[derive(Debug, Clone)]
pub struct RecordedRun {
    /// The bag directory.
    pub path: PathBuf,
    /// What the bag holds (damage, problems).
    pub info: BagInfo,
    /// The recorded setting.
    pub setting: Setting,
    /// The recorded seed.
    pub seed: u64,
    /// The recorded run id.
    pub run_id: String,
    /// Per iteration (pre-fill iterations negative).
    pub iterations: BTreeMap<i64, RecordedIteration>,
    /// Every verified message in bag order.
    pub raw: Vec<RawMessage>,
    /// The marker arrays on `markers` (each decoded as `visualization_msgs/msg/MarkerArray`;
    /// they are not recomputed: they depend on the evaluation, which replay takes as recorded).
    pub marker_arrays: u64,
}

fn custom<'a>(
    path: &Path,
    data: &'a BTreeMap<String, String>,
    key: &'static str,
) -> Result<&'a str, ReplayError> {
    data.get(key)
        .map(String::as_str)
        .ok_or_else(|| ReplayError::MissingCustomData {
            path: path.to_path_buf(),
            key,
        })
}

fn decode<T: serde::de::DeserializeOwned>(
    topic: &str,
    index: u64,
    data: &[u8],
) -> Result<T, ReplayError> {
    sprl_msgs::decode(data).map_err(|source| ReplayError::Decode {
        topic: topic.to_string(),
        index,
        source,
    })
}

impl RecordedRun {
    /// Reads the bag at `path`: its custom data, then every verified message (damaged chunks
    /// are skipped and named in [`BagInfo`]). A bag of other message definitions is an error.
    pub fn read(path: &Path) -> Result<Self, ReplayError> {
        let mut raw = Vec::new();
        let info = BagInfo::read_with_messages(path, |m| {
            raw.push(RawMessage {
                topic: m.topic.to_string(),
                times: MessageTimes {
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                },
                data: m.data.to_vec(),
            });
        })?;
        let known = known_definitions();
        let known: Vec<(&str, &str)> = known
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        info.check_definitions(&known)?;
        check_type(&info, path, &transport::CONTEXTS)?;
        check_type(&info, path, &transport::EPISODE_REQUESTS)?;
        check_type(&info, path, &transport::EPISODE_RESULTS)?;
        check_type(&info, path, &transport::EPISODE_RETRIES)?;
        check_type(&info, path, &transport::WEIGHTS)?;
        check_type(&info, path, &transport::POLICY)?;
        check_type(&info, path, &transport::CONTEXT_DISTRIBUTION)?;
        check_type(&info, path, &transport::SUMMARY)?;
        let data = match &info.metadata {
            MetadataState::Present(m) => m.custom_data.clone().unwrap_or_default(),
            _ => BTreeMap::new(),
        };
        let yaml = custom(path, &data, CUSTOM_SETTING)?;
        let name = custom(path, &data, CUSTOM_SETTING_NAME)?;
        let seed_text = custom(path, &data, CUSTOM_SEED)?;
        let run_id = custom(path, &data, CUSTOM_RUN_ID)?.to_string();
        let seed = seed_text.parse().map_err(|_| ReplayError::BadSeed {
            path: path.to_path_buf(),
            value: seed_text.to_string(),
        })?;
        let source = format!("{} (custom_data)", path.display());
        let setting =
            Setting::from_yaml_str(yaml, name, &source).map_err(|source| ReplayError::Setting {
                path: path.to_path_buf(),
                source,
            })?;
        let shapes = Shapes::of(&setting);
        let contexts = topic_name(&transport::CONTEXTS);
        let requests = topic_name(&transport::EPISODE_REQUESTS);
        let results = topic_name(&transport::EPISODE_RESULTS);
        let weights = topic_name(&transport::WEIGHTS);
        let policy = topic_name(&transport::POLICY);
        let distribution = topic_name(&transport::CONTEXT_DISTRIBUTION);
        let summary = topic_name(&transport::SUMMARY);
        let markers = topic_name(&transport::MARKERS);
        let mut marker_arrays = 0;
        let mut iterations: BTreeMap<i64, RecordedIteration> = BTreeMap::new();
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        for (k, m) in raw.iter().enumerate() {
            let t = m.topic.as_str();
            let index = {
                let c = counts.entry(m.topic.clone()).or_default();
                *c += 1;
                *c - 1
            };
            let check = Checker {
                topic: t,
                run_id: &run_id,
            };
            if t == requests {
                let batch: msg::EpisodeRequestBatch = decode(t, index, &m.data)?;
                let slot = &mut iterations.entry(batch.iteration).or_default().requests;
                for r in convert::requests_from_msg(&check, &shapes, &batch)? {
                    slot.insert(r.request.episode, r.request);
                }
            } else if t == results {
                let batch: msg::EpisodeResultBatch = decode(t, index, &m.data)?;
                let slot = &mut iterations.entry(batch.iteration).or_default().results;
                for r in convert::results_from_msg(&check, &shapes, &batch)? {
                    slot.insert(r.episode, r);
                }
            } else if t == weights {
                let w: msg::Weights = decode(t, index, &m.data)?;
                let it = iterations.entry(w.iteration).or_default();
                it.weights = Some(w);
            } else if t == policy {
                let p: msg::Policy = decode(t, index, &m.data)?;
                let it = iterations.entry(p.iteration - 1).or_default();
                it.policy = Some(p);
            } else if t == distribution {
                let d: msg::ContextDistribution = decode(t, index, &m.data)?;
                let it = iterations.entry(d.iteration - 1).or_default();
                it.distribution = Some(d);
            } else if t == summary {
                let s: msg::IterationSummary = decode(t, index, &m.data)?;
                let it = iterations.entry(s.iteration).or_default();
                it.summary = Some(s);
                it.update_end = Some(k + 1);
            } else if t == contexts {
                // The contexts are in the requests as well; decoding checks the bag.
                let _: msg::ContextBatch = decode(t, index, &m.data)?;
            } else if t == markers {
                let _: MarkerArray = decode(t, index, &m.data)?;
                marker_arrays += 1;
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            info,
            setting,
            seed,
            run_id,
            iterations,
            raw,
            marker_arrays,
        })
    }

    /// The first iteration of the run (the first pre-fill batch).
    pub fn first_iteration(&self) -> i64 {
        sprl_core::step::iterations(&self.setting).start
    }

    /// Recomputes the run from the recorded episodes, from the first pre-fill batch up to the
    /// first iteration whose episodes or update messages are not all in the bag, and compares
    /// every update with the recorded one; stops at the first difference.
    pub fn replay(&self) -> Result<Replay, ReplayError> {
        let s = &self.setting;
        let episodes = s.curriculum().episodes_per_iteration;
        let mut role = UpdateRole::new(s, self.seed)?;
        let mut out = Replay {
            checked: 0,
            mismatch: None,
            incomplete: None,
            summaries: Vec::new(),
            state: None,
        };
        let algorithm = s.update().algorithm.to_string();
        let context = SummaryContext {
            run_id: &self.run_id,
            iterations: s.update().iterations as u32,
            algorithm: &algorithm,
            epsilon: s.update().epsilon,
        };
        for iteration in sprl_core::step::iterations(s) {
            let Some(rec) = self
                .iterations
                .get(&iteration)
                .filter(|r| r.requests.len() == episodes && r.results.len() == episodes)
                .filter(|r| iteration < 0 || r.update_complete())
            else {
                out.incomplete = Some(iteration);
                break;
            };
            let requests: Vec<_> = rec.requests.values().cloned().collect();
            let results: Vec<_> = rec.results.values().copied().collect();
            let Some(mut u) = role.ingest(iteration, &requests, &results)? else {
                continue;
            };
            let recorded = rec.update().expect("update_complete");
            let summary = &recorded.summary;
            u.summary.eval = summary.evaluated.then_some(EvalStats {
                reward: summary.eval_reward,
                success: summary.eval_success,
                greedy_success: summary.greedy_success,
            });
            if let Some(d) = UpdateMessages::of(context, &u).first_difference(&recorded) {
                out.mismatch = Some(Mismatch {
                    iteration,
                    topic: d.topic,
                    field: d.difference.field,
                    detail: d.difference.detail,
                });
                break;
            }
            out.checked += 1;
            out.summaries.push(u.summary.clone());
            out.state = Some(ResumeState {
                update: role.clone(),
                last: u,
            });
        }
        Ok(out)
    }

    /// The recorded messages up to the end of iteration `iteration`'s update, in bag order.
    pub fn messages_through(&self, iteration: i64) -> &[RawMessage] {
        let end = self
            .iterations
            .get(&iteration)
            .and_then(|r| r.update_end)
            .unwrap_or(0);
        &self.raw[..end]
    }
}

/// Where a replayed update differs from the recorded one.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    /// The iteration.
    pub iteration: i64,
    /// The topic of the differing message.
    pub topic: String,
    /// The field (with an index for a sequence element).
    pub field: String,
    /// Recorded and recomputed values.
    pub detail: String,
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "iteration {}: {} field `{}` differs: {}",
            self.iteration, self.topic, self.field, self.detail
        )
    }
}

/// The outcome of a replay.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Updates recomputed and found identical to the recorded ones.
    pub checked: usize,
    /// The first update that differs (the replay stops there).
    pub mismatch: Option<Mismatch>,
    /// The first iteration whose episodes or update are not all in the bag.
    pub incomplete: Option<i64>,
    /// The replayed summaries of the identical updates, with the recorded evaluations: the
    /// metrics rows of the run so far.
    pub summaries: Vec<IterationSummary>,
    /// The state after the last identical update, where a resumed run continues.
    pub state: Option<ResumeState>,
}
