//! The four nodes: each wraps one role of `sprl_core::roles` between DDS subscriptions and
//! publishers. The protocol, for iteration `i` (pre-fill iterations are negative):
//!
//! 1. the curriculum publishes the contexts of `i` on `contexts` once it has the context
//!    distribution of `i` (the initial one for `i <= 0`, else from `context_distribution`);
//! 2. the policy node, holding the policy of `i` (initial for `i <= 0`, else from `policy`),
//!    publishes one `EpisodeRequestBatch` with every episode on `episode_requests`;
//! 3. environment node `k` of `K` executes the episodes `e % K == k` of it (and every
//!    repeated request) and publishes them as one `EpisodeResultBatch` on `episode_results`;
//! 4. the update node collects the `N` requests and results of `i`, keyed by episode (duplicates
//!    ignored, malformed messages rejected), asks for missing episodes on `episode_retries`
//!    after `episode_timeout` seconds without a new one of `i`, runs the update (from `i = 0`
//!    on) and publishes `weights`, `policy` and `context_distribution` for `i + 1`, then
//!    evaluates the new policy (while the next iteration's episodes run) and publishes
//!    `summary` for `i`.
//!
//! Every node stops once `summary` reports the last iteration.
//!
//! Any node may die and be started again with the same command line: an environment node has
//! no state; a curriculum or policy node takes the iteration the run has reached from the
//! latched `summary` and the distribution or policy of that iteration from the latched
//! `context_distribution` or `policy`, and goes on from there (what it publishes again for
//! earlier iterations is the same bytes, and ignored); an update node given `-p resume:=BAG`
//! recomputes the bag the recorder is writing and goes on where it ends, publishing its latest
//! update again for nodes that start after it. A node whose peers have gone silent fails
//! after `peer_timeout` ([`crate::peers`]), naming them; the update node after its retries.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_yaml_ng::Value;
use sprl_core::bus::BusMessage;
use sprl_core::config::Setting;
use sprl_core::markers::MarkerBuilder;
use sprl_core::roles::{self, Curriculum, EnvironmentRole, PolicyRole};
use sprl_core::rundir::RunDir;
use sprl_core::sink::Sink;
use sprl_core::step::Learner;
use sprl_msgs::SprlMessage;
use sprl_msgs::foreign::definitions::MARKER_ARRAY_DDS;
use sprl_msgs::msg;

use crate::background::{BackgroundEvaluator, Priority};
use crate::bag::resume::Continuation;
use crate::convert::{self, Requested, Shapes, SummaryContext};
use crate::discovery::{SettleParamError, SettleParams, seconds_parameter};
use crate::hop::{self, Hop};
use crate::marker_msgs;
use crate::node_params::{ParamValue, RoleParams, ShellParams};
use crate::peers::{Publishers, Silence};
use crate::settle::{DiscoveryWatch, SettleOutcome, SettlingWriter};
use crate::shell::Startup;
use crate::transport::{self, Acknowledged, Hold, Pub, RawSample, Sub, Transport, TransportError};
use crate::validate::{Checker, Rejection};
use crate::wire::UpdateMessages;

/// Why a node stopped before the run ended.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// A node parameter is invalid.
    #[error(transparent)]
    Startup(#[from] crate::shell::StartupError),
    /// A discovery parameter is out of range.
    #[error(transparent)]
    Settle(#[from] SettleParamError),
    /// DDS.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The setting and the environment do not fit, or a distribution is degenerate.
    #[error(transparent)]
    Math(#[from] sprl_core::error::MathError),
    /// The environment could not be built.
    #[error(transparent)]
    Config(#[from] sprl_core::config::ConfigError),
    /// An episode could not be executed.
    #[error("iteration {iteration} episode {episode}: {source}")]
    Env {
        /// Iteration.
        iteration: i64,
        /// Episode.
        episode: u32,
        /// The environment's error.
        source: sprl_core::env::EnvError,
    },
    /// The update failed.
    #[error(transparent)]
    Update(#[from] roles::UpdateError),
    /// The run directory could not be written.
    #[error(transparent)]
    RunDir(#[from] sprl_core::rundir::RunDirError),
    /// The learner could not be made or could not step.
    #[error(transparent)]
    Step(#[from] sprl_core::step::StepError),
    /// A sink of the update node (its run directory) failed.
    #[error(transparent)]
    Sink(#[from] sprl_core::sink::SinkError),
    /// The update node's evaluation thread could not be started.
    #[error("starting the evaluation thread: {0}")]
    EvaluationThread(std::io::Error),
    /// An iteration stayed incomplete after every retry.
    #[error(
        "iteration {iteration}: {missing} episodes still missing after {retries} retries of \
         {timeout:?}; waiting for {waiting_for}"
    )]
    Stalled {
        /// Iteration.
        iteration: i64,
        /// Episodes without request or result.
        missing: usize,
        /// Retries made.
        retries: u64,
        /// Wait per retry.
        timeout: Duration,
        /// What is missing, and the nodes that publish it.
        waiting_for: String,
    },
    /// Nothing arrived from the node's peers for `peer_timeout`.
    #[error(
        "received nothing for {waited:?} (peer_timeout) while waiting for {awaiting}; {publishers}"
    )]
    PeersSilent {
        /// The limit.
        waited: Duration,
        /// What the node waited for.
        awaiting: String,
        /// The nodes that publish it, and whether discovery still reports them.
        publishers: String,
    },
    /// The bag to resume from cannot be continued.
    #[error("resume: {0}")]
    Resume(#[from] crate::bag::resume::ResumeError),
    /// The node waited longer than `max_seconds` in total.
    #[error("gave up after {0:?} without seeing the run's last summary")]
    Timeout(Duration),
    /// A start-up of another role was handed to this role's node.
    #[error("the start-up of a {0:?} node")]
    WrongRole(crate::role::Role),
    /// [`Startup::stop`] was set before the run ended.
    #[error("stopped on request before the run's last summary")]
    Stopped,
}

/// The node parameter (seconds) bounding the wait, once the run is over, for every matched
/// reader to acknowledge everything the node published ([`Common::flush`]).
const FLUSH_TIMEOUT: &str = "flush_timeout";

/// The node parameter bounding the wait for anything from the node's peers ([`crate::peers`]).
const PEER_TIMEOUT: &str = "peer_timeout";

/// How often a node notes who publishes what ([`Common::check_peers`]), so that a node gone
/// from discovery before the wait runs out is still named.
const LOOK_EVERY: Duration = Duration::from_secs(1);

/// The node parameter naming the nodes that must read what a node publishes.
const WAIT_FOR_NODES: &str = "wait_for_nodes";

/// The `wait_for_nodes` parameter: node names, each qualified in `namespace`.
fn wanted_nodes(startup: &Startup) -> Result<Vec<String>, NodeError> {
    let wanted = &startup.params.common.wait_for_nodes;
    let mut names = Vec::new();
    for name in wanted {
        let base = name.rsplit('/').next().unwrap_or_default();
        if crate::names::check_node_name(base).is_err() {
            let e = ShellParams::bad(
                WAIT_FOR_NODES,
                &ParamValue::to_value(wanted),
                "every entry must be a valid node name",
            );
            return Err(NodeError::Startup(e.into()));
        }
        names.push(crate::discovery::qualify(name, &startup.node.namespace));
    }
    Ok(names)
}

/// A publisher's matched readers and whether that is a lower bound ([`Transport::matched`]).
type Matched<'a> = Box<dyn Fn(&Transport) -> (usize, bool) + 'a>;

/// What [`Common::settle`] needs of one of the node's publishers.
struct Output<'a> {
    topic: String,
    type_name: String,
    qos: ros2_client::QosProfile,
    matched: Matched<'a>,
}

fn output<'a, T: SprlMessage>(spec: &transport::TopicSpec<T>, publisher: &'a Pub<T>) -> Output<'a> {
    Output {
        topic: format!("rt{}", publisher.topic()),
        type_name: T::dds_type_name(),
        qos: spec.delivery.qos(),
        matched: Box::new(move |t: &Transport| t.matched(publisher)),
    }
}

/// What every node keeps: its transport, the run's shapes and id, and the stop signal.
struct Common {
    // Before `transport`: fields drop in order, and a subscription must go before its
    // participant (see `Transport`).
    summaries: Sub<msg::IterationSummary>,
    /// Wakes the node's loop when one of its subscriptions received a sample.
    wakeup: transport::Wakeup,
    watch: DiscoveryWatch,
    transport: Transport,
    settle: SettleParams,
    /// `flush_timeout`.
    flush: Duration,
    wanted: Vec<String>,
    shapes: Shapes,
    run_id: String,
    started: Instant,
    max: Option<Duration>,
    finished: bool,
    stop: Option<Arc<std::sync::atomic::AtomicBool>>,
    /// `peer_timeout`, 0 as `None`.
    peer_timeout: Option<Duration>,
    silence: Silence,
    publishers: Publishers,
    last_look: Option<Instant>,
    /// The latest iteration a valid summary reported: where the run is.
    latest_summary: Option<i64>,
}

impl Common {
    fn new(startup: &Startup) -> Result<Common, NodeError> {
        // Checked before the node joins the domain.
        let p = &startup.params.common;
        let settle = SettleParams::new(p.discovery_quiet, p.discovery_min, p.discovery_timeout)?;
        let flush = seconds_parameter(FLUSH_TIMEOUT, p.flush_timeout)?;
        let peer_timeout =
            Some(seconds_parameter(PEER_TIMEOUT, p.peer_timeout)?).filter(|d| !d.is_zero());
        let wanted = wanted_nodes(startup)?;
        let started = Instant::now();
        let mut transport = Transport::new(startup.node.clone())?;
        let watch = DiscoveryWatch::new(&transport)?;
        let mut summaries = transport.subscription(&transport::SUMMARY)?;
        let wakeup = transport::Wakeup::new()?;
        wakeup.watch(&mut summaries)?;
        let max = Some(startup.params.common.max_seconds)
            .filter(|s| *s > 0.0)
            .map(Duration::from_secs_f64);
        Ok(Common {
            transport,
            shapes: Shapes::of(&startup.setting),
            run_id: startup.run_id.clone(),
            summaries,
            wakeup,
            watch,
            settle,
            flush,
            wanted,
            started,
            max,
            finished: false,
            stop: startup.stop.clone(),
            peer_timeout,
            silence: Silence::new(peer_timeout, started),
            publishers: Publishers::default(),
            last_look: None,
            latest_summary: None,
        })
    }

    fn checker<'a, T: SprlMessage>(&'a self, sub: &'a Sub<T>) -> Checker<'a> {
        Checker {
            topic: sub.topic(),
            run_id: &self.run_id,
        }
    }

    /// Takes the summaries received; true once the run's last one has been seen.
    fn poll_finished(&mut self) -> Result<bool, NodeError> {
        for s in self.summaries.drain() {
            let check = Checker {
                topic: self.summaries.topic(),
                run_id: &self.run_id,
            };
            match check.common(&s, self.shapes.iterations.clone()) {
                Ok(()) => {
                    self.silence.heard(Instant::now());
                    self.latest_summary = self.latest_summary.max(Some(s.iteration));
                    if s.iteration + 1 >= self.shapes.iterations.end {
                        self.finished = true;
                    }
                }
                Err(r) => r.log(),
            }
        }
        if let Some(max) = self.max
            && self.started.elapsed() > max
        {
            return Err(NodeError::Timeout(max));
        }
        if !self.finished && self.stop_requested() {
            return Err(NodeError::Stopped);
        }
        Ok(self.finished)
    }

    /// Waits before the node's first sample until discovery has settled for its `outputs`
    /// ([`crate::discovery`]): each node of `wait_for_nodes` reads each output, every output
    /// has matched every compatible reader discovery reports (a tool that was there first
    /// gets every sample), every endpoint a ROS 2 participant announced is discovered, and
    /// the discovered endpoints stayed unchanged for `discovery_quiet`, at least
    /// `discovery_min` after joining. A volatile sample goes only to the readers matched when
    /// it is written (the update node asks again for missing episodes, a recorder or a user's
    /// tool cannot), a transient-local one to late readers only from the writer's history.
    /// After `discovery_timeout` (since joining) it warns, saying what still blocks and how
    /// gaps are filled (`fallback`), and goes on.
    ///
    /// Meanwhile it keeps taking what `inputs` and the summaries receive into the node's memory
    /// ([`Hold`]): a foreign participant publishing on the graph's topics during the wait could
    /// otherwise push the run's first samples out of the readers' keep-last histories.
    fn settle(
        &mut self,
        outputs: &[Output<'_>],
        inputs: &[&dyn Hold],
        fallback: &str,
    ) -> Result<(), NodeError> {
        let Common {
            watch,
            transport,
            settle,
            wanted,
            started,
            stop,
            summaries,
            ..
        } = self;
        let summaries: &Sub<msg::IterationSummary> = summaries;
        let transport: &Transport = transport;
        let writers: Vec<SettlingWriter<'_>> = outputs
            .iter()
            .map(|o| SettlingWriter {
                topic: o.topic.clone(),
                type_name: o.type_name.clone(),
                qos: o.qos.clone(),
                matched: Box::new(move || (o.matched)(transport)),
                wanted: wanted.clone(),
            })
            .collect();
        let between = || {
            for input in inputs {
                input.hold();
            }
            summaries.hold();
            stop.as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst))
        };
        let outcome = watch.settle(&writers, *settle, *started, &between);
        // The peers' silence counts from here: a node may take the whole discovery wait to join.
        self.silence = Silence::new(self.peer_timeout, Instant::now());
        match outcome {
            SettleOutcome::Settled(after) => {
                tracing::info!(
                    after_ms = after.as_millis() as u64,
                    nodes = ?wanted,
                    "discovery settled"
                );
                Ok(())
            }
            SettleOutcome::TimedOut(blockers) => {
                let what: Vec<String> = blockers.iter().map(ToString::to_string).collect();
                tracing::warn!(
                    "discovery did not settle within {:?} ({}); publishing anyway ({fallback})",
                    settle.timeout,
                    if what.is_empty() {
                        "the endpoints kept changing".to_string()
                    } else {
                        what.join("; ")
                    }
                );
                Ok(())
            }
            SettleOutcome::Stopped => Err(NodeError::Stopped),
        }
    }

    /// Once the run is over: waits until every matched reader has acknowledged everything
    /// `writers` published, at most `flush_timeout` for all of them together, so that a reader
    /// that is behind (a user's tool slower than the graph) still gets the last samples before
    /// the writers go away. A reliable writer holds what is not yet acknowledged; a reader
    /// that has not acknowledged in time is warned about, naming the topic, and the node
    /// exits anyway.
    fn flush(&self, writers: &[&dyn Acknowledged]) -> Result<(), NodeError> {
        let deadline = Instant::now() + self.flush;
        for w in writers {
            let left = deadline.saturating_duration_since(Instant::now());
            if !w.wait_for_acknowledgments(left)? {
                tracing::warn!(
                    topic = %w.topic(),
                    "not every sample acknowledged within flush_timeout ({:?}); exiting anyway",
                    self.flush
                );
            }
        }
        Ok(())
    }

    /// Waits until one of the node's watched subscriptions (the summaries and those given to
    /// [`Common::watch`]) has received a sample, at most `timeout` and at most
    /// [`transport::WAKEUP_CAP`], so that a stop request or `max_seconds` is noticed in time.
    fn wait(&self, timeout: Duration) {
        self.wakeup.wait(timeout);
    }

    /// Wakes [`Common::wait`] when `sub` receives a sample. Every watched subscription must be
    /// drained after each wait ([`transport::Wakeup`]).
    fn watch<T: SprlMessage>(&self, sub: &mut Sub<T>) -> Result<(), NodeError> {
        Ok(self.wakeup.watch(sub)?)
    }

    /// Something arrived from the node's peers.
    fn heard(&mut self) {
        self.silence.heard(Instant::now());
    }

    /// Notes who publishes what (every [`LOOK_EVERY`]) and fails once nothing has arrived for
    /// `peer_timeout`, with what the node waits for (`awaiting`: a description and the ROS
    /// topics it comes on) and who publishes it.
    fn check_peers(
        &mut self,
        awaiting: impl FnOnce(&Common) -> (String, Vec<String>),
    ) -> Result<(), NodeError> {
        self.look_at_publishers(false);
        let Some(waited) = self.silence.exceeded(Instant::now()) else {
            return Ok(());
        };
        let (awaiting, topics) = awaiting(self);
        let topics: Vec<String> = topics.iter().map(|t| format!("rt{t}")).collect();
        Err(NodeError::PeersSilent {
            waited,
            awaiting,
            publishers: self.publishers.describe(&topics),
        })
    }

    /// Notes which nodes publish what, as discovery reports it now: every [`LOOK_EVERY`], or
    /// `now` regardless.
    fn look_at_publishers(&mut self, now: bool) {
        if now || self.last_look.is_none_or(|t| t.elapsed() >= LOOK_EVERY) {
            self.publishers.observe(self.watch.publishing_nodes());
            self.last_look = Some(Instant::now());
        }
    }

    /// Where a restarted node goes on: moves `next` to the iteration after the latest summary
    /// if that is later, and says so.
    fn catch_up(&self, next: &mut i64) -> bool {
        match self.latest_summary.map(|s| s + 1).filter(|n| *n > *next) {
            Some(n) => {
                tracing::info!(
                    iteration = n,
                    "the run is past iteration {next}; going on from {n}"
                );
                *next = n;
                true
            }
            None => false,
        }
    }

    /// Whether whoever runs the node in its process asked it to stop ([`Startup::stop`]).
    fn stop_requested(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst))
    }
}

fn log_rejection<T>(r: Result<T, Rejection>) -> Option<T> {
    r.map_err(|e| e.log()).ok()
}

/// The curriculum node: samples the contexts of each iteration from the distribution it last
/// adopted.
pub fn run_curriculum(startup: Startup) -> Result<(), NodeError> {
    let mut c = Common::new(&startup)?;
    let mut role = Curriculum::new(&startup.setting, startup.seed);
    let contexts: Pub<msg::ContextBatch> = c.transport.publisher(&transport::CONTEXTS)?;
    let mut distributions = c.transport.subscription(&transport::CONTEXT_DISTRIBUTION)?;
    c.watch(&mut distributions)?;
    c.settle(
        &[output(&transport::CONTEXTS, &contexts)],
        &[&distributions],
        "late subscribers get the kept batches",
    )?;
    let mut next = c.shapes.iterations.start;
    let mut pending: BTreeMap<i64, sprl_core::gaussian::Gaussian> = BTreeMap::new();
    while !c.poll_finished()? {
        let mut busy = false;
        for m in distributions.drain() {
            busy = true;
            c.heard();
            let check = c.checker(&distributions);
            if let Some(g) = log_rejection(convert::distribution_from_msg(&check, &c.shapes, &m)) {
                hop::passed(Hop::DistributionReceived, m.iteration);
                pending.insert(m.iteration, g);
            }
        }
        c.catch_up(&mut next);
        while next < c.shapes.iterations.end {
            if next > 0 {
                let Some(g) = pending.remove(&next) else {
                    break;
                };
                role.adopt(g);
            }
            let batch = role.sample(next);
            contexts.publish(convert::contexts_to_msg(
                &c.run_id,
                &batch,
                c.shapes.context_dim,
            ))?;
            hop::passed(Hop::ContextsPublished, next);
            next += 1;
            busy = true;
        }
        pending.retain(|i, _| *i >= next);
        if !busy {
            c.check_peers(|c| {
                if next < c.shapes.iterations.end {
                    (
                        format!("the context distribution of iteration {next}"),
                        vec![distributions.topic().to_string()],
                    )
                } else {
                    (
                        "the run's last summary".to_string(),
                        vec![c.summaries.topic().to_string()],
                    )
                }
            })?;
            c.wait(transport::WAKEUP_CAP);
        }
    }
    c.flush(&[&contexts])?;
    tracing::info!("run finished");
    Ok(())
}

/// The policy node: one theta per episode from the policy of the batch's iteration; repeats
/// requests the update node asks for.
pub fn run_policy(startup: Startup) -> Result<(), NodeError> {
    let mut c = Common::new(&startup)?;
    let mut role = PolicyRole::new(&startup.setting, startup.seed)?;
    let requests: Pub<msg::EpisodeRequestBatch> =
        c.transport.publisher(&transport::EPISODE_REQUESTS)?;
    let mut batches = c.transport.subscription(&transport::CONTEXTS)?;
    let mut policies = c.transport.subscription(&transport::POLICY)?;
    let mut retries = c.transport.subscription(&transport::EPISODE_RETRIES)?;
    c.watch(&mut batches)?;
    c.watch(&mut policies)?;
    c.watch(&mut retries)?;
    c.settle(
        &[output(&transport::EPISODE_REQUESTS, &requests)],
        &[&batches, &policies, &retries],
        "retries fill gaps",
    )?;
    let mut pending_batches: BTreeMap<i64, roles::ContextBatch> = BTreeMap::new();
    let mut pending_policies = BTreeMap::new();
    let mut sent: BTreeMap<i64, Vec<roles::EpisodeRequest>> = BTreeMap::new();
    let mut attempts: HashMap<(i64, u32), u32> = HashMap::new();
    let mut policy_iteration = 0i64;
    let mut next = c.shapes.iterations.start;
    while !c.poll_finished()? {
        let mut busy = false;
        for m in batches.drain() {
            busy = true;
            c.heard();
            let check = c.checker(&batches);
            if let Some(b) = log_rejection(convert::contexts_from_msg(&check, &c.shapes, &m))
                && b.iteration >= next
            {
                hop::passed(Hop::ContextsReceived, b.iteration);
                pending_batches.insert(b.iteration, b);
            }
        }
        for m in policies.drain() {
            busy = true;
            c.heard();
            let check = c.checker(&policies);
            if let Some(p) = log_rejection(convert::policy_from_msg(&check, &c.shapes, &m))
                && m.iteration > policy_iteration
            {
                hop::passed(Hop::PolicyReceived, m.iteration);
                pending_policies.insert(m.iteration, p);
            }
        }
        if c.catch_up(&mut next) {
            pending_batches.retain(|i, _| *i >= next);
        }
        while let Some(batch) = pending_batches.remove(&next) {
            if next > policy_iteration {
                match pending_policies.remove(&next) {
                    Some(p) => {
                        role.adopt(p);
                        policy_iteration = next;
                    }
                    None => {
                        pending_batches.insert(next, batch);
                        break;
                    }
                }
            }
            let out = role.requests(&batch);
            requests.publish(convert::requests_to_msg(
                &c.run_id,
                next,
                out.iter().map(|r| (r, 0)),
            ))?;
            hop::passed(Hop::RequestsPublished, next);
            sent.insert(next, out);
            while sent.len() > transport::BATCH_BACKLOG {
                sent.pop_first();
            }
            next += 1;
            busy = true;
        }
        pending_policies.retain(|i, _| *i >= next);
        for m in retries.drain() {
            busy = true;
            c.heard();
            let check = c.checker(&retries);
            let Some(mut episodes) = log_rejection(convert::retry_from_msg(&check, &c.shapes, &m))
            else {
                continue;
            };
            // a batch lists its episodes ascending, once each
            episodes.sort_unstable();
            episodes.dedup();
            let Some(batch) = sent.get(&m.iteration) else {
                tracing::warn!(
                    topic = retries.topic(),
                    iteration = m.iteration,
                    "retry for an iteration whose requests are not (or no longer) here"
                );
                continue;
            };
            let again = episodes.iter().map(|&e| {
                let attempt = attempts.entry((m.iteration, e)).or_insert(0);
                *attempt += 1;
                (&batch[e as usize], *attempt)
            });
            requests.publish(convert::requests_to_msg(&c.run_id, m.iteration, again))?;
            tracing::info!(
                iteration = m.iteration,
                "repeated {} requests",
                m.episodes.len()
            );
        }
        if !busy {
            let have_batch = pending_batches.contains_key(&next);
            c.check_peers(|c| {
                if next >= c.shapes.iterations.end {
                    (
                        "the run's last summary".to_string(),
                        vec![c.summaries.topic().to_string()],
                    )
                } else if have_batch {
                    (
                        format!("the policy of iteration {next}"),
                        vec![policies.topic().to_string()],
                    )
                } else {
                    (
                        format!("the contexts of iteration {next}"),
                        vec![batches.topic().to_string()],
                    )
                }
            })?;
            c.wait(transport::WAKEUP_CAP);
        }
    }
    c.flush(&[&requests])?;
    tracing::info!("run finished");
    Ok(())
}

/// An environment node: executes its share of the episodes, and every repeated request.
pub fn run_environment(startup: Startup) -> Result<(), NodeError> {
    let mut c = Common::new(&startup)?;
    let env = sprl_envs::build_environment(&startup.setting)?;
    let role = EnvironmentRole::new(env, startup.seed);
    let RoleParams::Environment(share) = &startup.params.role else {
        return Err(NodeError::WrongRole(startup.role));
    };
    let (index, workers) = (share.worker_index, share.workers.max(1));
    let mut requests = c.transport.subscription(&transport::EPISODE_REQUESTS)?;
    c.watch(&mut requests)?;
    let results: Pub<msg::EpisodeResultBatch> =
        c.transport.publisher(&transport::EPISODE_RESULTS)?;
    c.settle(
        &[output(&transport::EPISODE_RESULTS, &results)],
        &[&requests],
        "retries fill gaps",
    )?;
    let worker = c.transport.fully_qualified_name();
    let mut served = 0u64;
    while !c.poll_finished()? {
        let batch = requests.drain();
        if batch.is_empty() {
            c.check_peers(|c| {
                (
                    "episode requests or the run's last summary".to_string(),
                    vec![
                        requests.topic().to_string(),
                        c.summaries.topic().to_string(),
                    ],
                )
            })?;
            c.wait(transport::WAKEUP_CAP);
            continue;
        }
        c.heard();
        for m in batch {
            let check = c.checker(&requests);
            let Some(requested) = log_rejection(convert::requests_from_msg(&check, &c.shapes, &m))
            else {
                continue;
            };
            hop::passed(Hop::RequestsReceived, m.iteration);
            // This node's share of the batch: its first requests, and every repeated one.
            let mut mine = requested
                .into_iter()
                .filter(|q| q.attempt > 0 || u64::from(q.request.episode) % workers == index)
                .peekable();
            let mut out = Vec::new();
            let mut since = Instant::now();
            while let Some(Requested { request: r, .. }) = mine.next() {
                out.push(role.execute(&r).map_err(|source| NodeError::Env {
                    iteration: r.iteration,
                    episode: r.episode,
                    source,
                })?);
                // The results go out when the share is done, and before, every
                // RESULT_INTERVAL, so that a slow environment shows progress.
                if mine.peek().is_none() || since.elapsed() >= transport::RESULT_INTERVAL {
                    results.publish(convert::results_to_msg(
                        &c.run_id,
                        m.iteration,
                        &out,
                        &worker,
                    ))?;
                    hop::passed(Hop::ResultsPublished, m.iteration);
                    served += out.len() as u64;
                    out.clear();
                    since = Instant::now();
                }
            }
        }
    }
    c.flush(&[&results])?;
    tracing::info!(served, "run finished");
    Ok(())
}

/// The requests and results of one iteration, keyed by episode.
#[derive(Debug, Default)]
struct Collect {
    requests: BTreeMap<u32, roles::EpisodeRequest>,
    results: BTreeMap<u32, roles::EpisodeResult>,
}

impl Collect {
    fn missing(&self, episodes: usize) -> Vec<u32> {
        (0..episodes as u32)
            .filter(|e| !self.requests.contains_key(e) || !self.results.contains_key(e))
            .collect()
    }
}

/// Adds `value` under `key` unless there is one already; a differing duplicate is logged.
fn insert_once<V: PartialEq + std::fmt::Debug>(
    map: &mut BTreeMap<u32, V>,
    key: u32,
    value: V,
    topic: &str,
    iteration: i64,
) -> bool {
    match map.get(&key) {
        None => {
            map.insert(key, value);
            return true;
        }
        Some(old) if *old == value => {}
        Some(old) => tracing::warn!(
            topic,
            iteration,
            episode = key,
            "ignored a duplicate that differs from the first ({old:?} vs {value:?})"
        ),
    }
    false
}

/// What an iteration that stays incomplete waits for: the requests (from the policy node)
/// and the results (from the environment nodes that served those episodes before, or any
/// publisher of results), with what discovery says of each node.
fn stalled_on(
    collected: Option<&Collect>,
    missing: &[u32],
    served_by: &BTreeMap<u32, String>,
    publishers: &Publishers,
    (requests, results): (&str, &str),
) -> String {
    let without_request = missing
        .iter()
        .filter(|e| !collected.is_some_and(|k| k.requests.contains_key(e)))
        .count();
    let without_result: Vec<u32> = missing
        .iter()
        .copied()
        .filter(|e| !collected.is_some_and(|k| k.results.contains_key(e)))
        .collect();
    let mut parts = Vec::new();
    if without_request > 0 {
        parts.push(format!(
            "the requests of {without_request} episodes ({})",
            publishers.describe(&[format!("rt{requests}")])
        ));
    }
    if !without_result.is_empty() {
        let servers: std::collections::BTreeSet<&String> = without_result
            .iter()
            .filter_map(|e| served_by.get(e))
            .collect();
        let topic = format!("rt{results}");
        let who = if servers.is_empty() {
            publishers.describe(&[topic])
        } else {
            let all = publishers.of(&topic);
            let named: Vec<String> = servers
                .iter()
                .map(|n| match all.iter().find(|p| &&p.node == n) {
                    Some(p) => p.to_string(),
                    None => format!("{n} (never seen in discovery)"),
                })
                .collect();
            format!("last served by {}", named.join(", "))
        };
        parts.push(format!(
            "the results of {} episodes ({who})",
            without_result.len()
        ));
    }
    parts.join(" and ")
}

/// Whether `name` may change while the update node runs: the KL bound and the alpha schedule.
fn changeable_at_run_time(name: &str) -> bool {
    name == "epsilon" || name.starts_with("alpha.")
}

/// The check behind the update node's `set_parameters` service: only [`changeable_at_run_time`]
/// parameters, and only values the setting accepts; the others keep their declared values.
fn runtime_parameter_check(
    setting: &Setting,
    declared: &[(String, ros2_client::ParameterValue)],
) -> crate::transport::ParameterCheck {
    let setting = setting.clone();
    let declared: HashMap<String, ros2_client::ParameterValue> = declared.iter().cloned().collect();
    crate::transport::ParameterCheck(Arc::new(move |name, value| {
        if !changeable_at_run_time(name) {
            if declared.get(name) == Some(value) {
                return Ok(());
            }
            return Err(format!(
                "`{name}` is fixed for the run; epsilon and alpha.* can change at run time"
            ));
        }
        let text = serde_yaml_ng::to_string(&crate::params::from_parameter_value(value))
            .unwrap_or_default();
        let mut s = setting.clone();
        s.set(&format!("update.{name}"), text.trim())
            .map_err(|e| e.to_string())
    }))
}

/// The update node's run-time changeable parameters (`epsilon`, `alpha.*`) with the values
/// the setting has for them, listed once at start, so that looking for changes before each
/// update costs a parameter lookup per name (re-reading them from the setting's tree took
/// about 37 us per iteration, on the path the next iteration waits for).
struct RuntimeParameters {
    current: Vec<(String, Value)>,
}

impl RuntimeParameters {
    /// The changeable parameters of `setting`'s update section.
    fn of(setting: &Setting) -> RuntimeParameters {
        let section = setting
            .raw()
            .get("update")
            .and_then(|s| s.get(crate::params::ROS_PARAMETERS))
            .and_then(Value::as_mapping)
            .cloned()
            .unwrap_or_default();
        RuntimeParameters {
            current: crate::params::flatten(&section)
                .into_iter()
                .filter(|(name, _)| changeable_at_run_time(name))
                .collect(),
        }
    }

    /// Reads runtime changes from the node's parameters (set through the parameter services)
    /// into `setting`; returns whether anything changed. A value the setting refuses (possible
    /// only for combinations of alpha parameters) is logged and ignored, and tried again at the
    /// next update.
    fn apply(&mut self, transport: &Transport, setting: &mut Setting) -> bool {
        let mut changed = false;
        for (name, current) in &mut self.current {
            let Some(value) = transport.parameter(name) else {
                continue;
            };
            let value = crate::params::from_parameter_value(&value);
            let same = match (&value, &*current) {
                (Value::Number(a), Value::Number(b)) => a.as_f64() == b.as_f64(),
                (a, b) => a == b,
            };
            if !same {
                let text = serde_yaml_ng::to_string(&value).unwrap_or_default();
                match setting.set(&format!("update.{name}"), text.trim()) {
                    Ok(()) => {
                        tracing::info!(parameter = %name, "changed at run time to {}", text.trim());
                        *current = value;
                        changed = true;
                    }
                    Err(e) => tracing::warn!(parameter = %name, "run-time change refused: {e}"),
                }
            }
        }
        changed
    }
}

/// The update node: collects each iteration, updates, evaluates and publishes.
pub fn run_update(mut startup: Startup) -> Result<(), NodeError> {
    startup.node.parameter_check = Some(runtime_parameter_check(
        &startup.setting,
        &startup.node.parameters,
    ));
    let mut c = Common::new(&startup)?;
    let mut setting = startup.setting.clone();
    let mut runtime = RuntimeParameters::of(&setting);
    let env = sprl_envs::build_environment(&setting)?;
    let RoleParams::Update(p) = &startup.params.role else {
        return Err(NodeError::WrongRole(startup.role));
    };
    let eval_workers = p.eval_workers as usize;
    let with_markers = |mut learner: Learner| -> Result<Learner, NodeError> {
        if setting.update().markers {
            learner.draw_markers(MarkerBuilder::new(
                &setting,
                sprl_envs::build_scenery(&setting)?,
            ));
        }
        Ok(learner)
    };
    let mut learner = with_markers(Learner::new(
        &setting,
        env.clone(),
        startup.seed,
        eval_workers,
    )?)?;
    let (background, priority) =
        BackgroundEvaluator::start().map_err(NodeError::EvaluationThread)?;
    match priority {
        Priority::Lowered => tracing::debug!("the evaluation thread runs at nice 19"),
        Priority::Unchanged(e) => tracing::warn!(
            "the evaluation thread runs at the node's priority (lowering it failed: {e})"
        ),
    }
    let resume = p.resume.clone();
    let timeout = Duration::from_secs_f64(p.episode_timeout);
    let max_retries = p.max_retries;
    let linger = Duration::from_secs_f64(p.linger);
    let out = p.out.clone();
    let mut dir = if out.is_empty() {
        None
    } else {
        Some(RunDir::create(
            std::path::Path::new(&out),
            &setting,
            startup.seed,
        )?)
    };

    let mut requests = c.transport.subscription(&transport::EPISODE_REQUESTS)?;
    let mut results = c.transport.subscription(&transport::EPISODE_RESULTS)?;
    c.watch(&mut requests)?;
    c.watch(&mut results)?;
    let retries: Pub<msg::EpisodeRetry> = c.transport.publisher(&transport::EPISODE_RETRIES)?;
    let policy_pub: Pub<msg::Policy> = c.transport.publisher(&transport::POLICY)?;
    let distribution_pub: Pub<msg::ContextDistribution> =
        c.transport.publisher(&transport::CONTEXT_DISTRIBUTION)?;
    let summary_pub: Pub<msg::IterationSummary> = c.transport.publisher(&transport::SUMMARY)?;
    let weights_pub: Pub<msg::Weights> = c.transport.publisher(&transport::WEIGHTS)?;
    let markers_pub = if setting.update().markers {
        Some(c.transport.markers_publisher()?)
    } else {
        None
    };
    let mut outputs = vec![
        output(&transport::EPISODE_RETRIES, &retries),
        output(&transport::POLICY, &policy_pub),
        output(&transport::CONTEXT_DISTRIBUTION, &distribution_pub),
        output(&transport::SUMMARY, &summary_pub),
        output(&transport::WEIGHTS, &weights_pub),
    ];
    if let Some(m) = &markers_pub {
        outputs.push(Output {
            topic: format!("rt{}", m.topic()),
            type_name: MARKER_ARRAY_DDS.to_string(),
            qos: transport::MARKERS.delivery.qos(),
            matched: Box::new(move |_: &Transport| m.matched()),
        });
    }
    c.settle(
        &outputs,
        &[&requests, &results],
        "late subscribers get the latest state",
    )?;
    drop(outputs);

    let episodes = c.shapes.episodes;
    let iterations = c.shapes.iterations.end;
    let algorithm = setting.update().algorithm.to_string();
    let run_id = c.run_id.clone();
    // The summary's context; epsilon may change at run time.
    let context_of = |setting: &Setting| SummaryContext {
        run_id: &run_id,
        iterations: iterations as u32,
        algorithm: &algorithm,
        epsilon: setting.update().epsilon,
    };
    let mut collect: BTreeMap<i64, Collect> = BTreeMap::new();
    let mut current = c.shapes.iterations.start;
    let mut last: Option<roles::UpdateResult> = None;
    // After the discovery wait, so that what the recorder received from the node before this
    // one has been flushed to the bag (it flushes every second).
    if !resume.is_empty() {
        let from = Continuation::read(std::path::Path::new(&resume))?;
        from.check_run(&startup.setting, startup.seed, &c.run_id)?;
        current = from.next_iteration();
        for (i, rec) in from.pending() {
            let k = collect.entry(i).or_default();
            k.requests = rec.requests.clone();
            k.results = rec.results.clone();
        }
        if let Some(d) = dir.as_mut() {
            for row in &from.rows {
                d.record(row)?;
            }
        }
        if let Some(state) = from.state {
            learner = with_markers(Learner::resumed(
                &setting,
                env.clone(),
                state.update,
                eval_workers,
            )?)?;
            // The latched topics' history died with the node before: nodes that start after
            // this one get the latest update from here (the same bytes again).
            let m = UpdateMessages::of(context_of(&setting), &state.last);
            weights_pub.publish(m.weights)?;
            policy_pub.publish(m.policy)?;
            distribution_pub.publish(m.distribution)?;
            summary_pub.publish(m.summary)?;
            last = Some(state.last);
        }
        tracing::info!(
            bag = %resume,
            iteration = current,
            updates = from.rows.len(),
            "resumed from the bag"
        );
    }
    // The environment node that last served each episode index, to name it if its results
    // go missing.
    let mut served_by: BTreeMap<u32, String> = BTreeMap::new();
    let mut deadline = Instant::now() + timeout;
    let mut retried = 0u64;
    let started = Instant::now();
    while current < iterations {
        let mut busy = false;
        // A new request or result of the current iteration: the wait for the rest starts
        // again, so that a slow machine is not taken for a lost episode.
        let mut progressed = false;
        for m in requests.drain() {
            busy = true;
            let check = c.checker(&requests);
            let Some(requested) = log_rejection(convert::requests_from_msg(&check, &c.shapes, &m))
            else {
                continue;
            };
            if m.iteration < current {
                continue;
            }
            let slot = &mut collect.entry(m.iteration).or_default().requests;
            for Requested { request: r, .. } in requested {
                progressed |= insert_once(slot, r.episode, r, requests.topic(), m.iteration)
                    && m.iteration == current;
            }
        }
        for m in results.drain() {
            busy = true;
            let check = c.checker(&results);
            let Some(got) = log_rejection(convert::results_from_msg(&check, &c.shapes, &m)) else {
                continue;
            };
            hop::passed(Hop::ResultsReceived, m.iteration);
            if m.iteration < current {
                continue;
            }
            let slot = &mut collect.entry(m.iteration).or_default().results;
            for r in got {
                if served_by.get(&r.episode) != Some(&m.worker) {
                    served_by.insert(r.episode, m.worker.clone());
                }
                progressed |= insert_once(slot, r.episode, r, results.topic(), m.iteration)
                    && m.iteration == current;
            }
        }
        if progressed {
            deadline = Instant::now() + timeout;
        }
        let missing = collect
            .get(&current)
            .map_or_else(|| (0..episodes as u32).collect(), |k| k.missing(episodes));
        if missing.is_empty() {
            let k = collect.remove(&current).unwrap_or_default();
            let reqs: Vec<_> = k.requests.into_values().collect();
            let ress: Vec<_> = k.results.into_values().collect();
            if current >= 0 && runtime.apply(&c.transport, &mut setting) {
                learner.retune(setting.update());
            }
            hop::passed(Hop::UpdateStarted, current);
            if let Some(mut u) = learner.update(current, &reqs, &ress)? {
                let i = u.iteration;
                let context = context_of(&setting);
                // The next iteration needs only the policy and the context distribution: they
                // go out before the evaluation, which then runs while the next episodes do.
                let m = UpdateMessages::of(context, &u);
                weights_pub.publish(m.weights)?;
                policy_pub.publish(m.policy)?;
                distribution_pub.publish(m.distribution)?;
                hop::passed(Hop::UpdatePublished, i);
                if let Some(evaluation) = learner.evaluation(&u, eval_workers) {
                    let evaluated = background.run(evaluation)?;
                    learner.take_evaluation(&mut u, evaluated);
                }
                if let (Some(shapes), Some(publisher)) = (learner.markers(&u, &reqs), &markers_pub)
                {
                    let bytes =
                        sprl_msgs::encode(&marker_msgs::markers_to_msg(&shapes)).map_err(|e| {
                            TransportError::Publish {
                                topic: publisher.topic().to_string(),
                                reason: format!("encoding the message: {e}"),
                            }
                        })?;
                    publisher.publish(RawSample(bytes))?;
                }
                dir.accept(BusMessage::Update(&u))?;
                summary_pub.publish(convert::summary_to_msg(context, &u.summary))?;
                tracing::info!(
                    iteration = i,
                    mean_reward = u.summary.mean_reward,
                    success = u.summary.success_rate,
                    alpha = u.summary.alpha,
                    "updated"
                );
                last = Some(u);
            }
            current += 1;
            retried = 0;
            deadline = Instant::now() + timeout;
            continue;
        }
        if Instant::now() > deadline {
            if retried >= max_retries {
                c.look_at_publishers(true);
                let waiting_for = stalled_on(
                    collect.get(&current),
                    &missing,
                    &served_by,
                    &c.publishers,
                    (requests.topic(), results.topic()),
                );
                return Err(NodeError::Stalled {
                    iteration: current,
                    missing: missing.len(),
                    retries: retried,
                    timeout,
                    waiting_for,
                });
            }
            tracing::warn!(
                iteration = current,
                missing = missing.len(),
                "episodes missing after {timeout:?}; asking again"
            );
            retries.publish(msg::EpisodeRetry {
                run_id: c.run_id.clone(),
                iteration: current,
                episodes: missing,
            })?;
            retried += 1;
            deadline = Instant::now() + timeout;
        }
        c.poll_finished()?;
        if !busy {
            // Who publishes what, noted while the nodes are there, for `stalled_on`.
            c.look_at_publishers(false);
            c.wait(deadline.saturating_duration_since(Instant::now()));
        }
    }
    if let (Some(d), Some(last)) = (dir, last.as_ref()) {
        d.finish_run(last, started.elapsed().as_secs_f64())?;
    }
    // Let reliable delivery of the last samples finish before the writers go away.
    let mut flushed: Vec<&dyn Acknowledged> = vec![
        &summary_pub,
        &weights_pub,
        &policy_pub,
        &distribution_pub,
        &retries,
    ];
    if let Some(m) = &markers_pub {
        flushed.push(m);
    }
    c.flush(&flushed)?;
    std::thread::sleep(linger);
    tracing::info!("run finished");
    Ok(())
}

/// The whole of a node binary: reads the command line, starts logging, runs the role's node
/// until the run ends, and reports failure through the exit code.
pub fn main_for(role: crate::role::Role) -> std::process::ExitCode {
    use crate::role::Role;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let levels = crate::args::RosArgs::parse(args.clone())
        .map(|a| a.log_levels)
        .unwrap_or_default();
    crate::shell::init_logging(&levels);
    let startup = match crate::shell::start(role, args) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("{}: {e}", role.section());
            return std::process::ExitCode::from(2);
        }
    };
    tracing::info!(
        node = %format!("{}/{}", startup.node.namespace, startup.node.name),
        run_id = %startup.run_id,
        setting = %startup.setting.source(),
        "starting"
    );
    let outcome = match role {
        Role::Curriculum => run_curriculum(startup),
        Role::Policy => run_policy(startup),
        Role::Environment => run_environment(startup),
        Role::Update => run_update(startup),
    };
    match outcome {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{}: {e}", role.section());
            std::process::ExitCode::FAILURE
        }
    }
}
