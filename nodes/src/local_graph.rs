//! The whole node graph inside one process, over DDS: one thread per node (update, `K`
//! environment nodes, policy, curriculum), each with its own DDS participant, exactly as the
//! node binaries run it ([`crate::graph`]), on loopback in the domain of `ROS_DOMAIN_ID` (or
//! [`LocalGraphOptions::domain_id`]).
//!
//! This module only wires: it resolves the setting once from what the user gave (setting,
//! overrides), gives every node its typed start-up ([`crate::shell::startup`], what the
//! binaries make of their command lines: the setting, the node's own parameters, its name)
//! and joins them. The first node that fails
//! stops the others ([`crate::shell::Startup::stop`]) and its error, naming the node, is the
//! outcome. The update node writes the run directory, as it does in the separate-process
//! graph, so the metrics are bit-identical to the in-process runner's with the same seed.
//!
//! [`LocalGraph::record_to`] adds the `recorder` node ([`crate::bag::recorder_node`]) as one more thread
//! (and participant), started before the others; every node then also waits for the
//! recorder's subscriptions to what it publishes (`wait_for_nodes`, [`crate::discovery`]), so
//! that no volatile message is published before the recorder subscribed. The recorder stops by itself after the run's last summary; when the
//! nodes stopped early (a failure, [`LocalGraph::stop_handle`]) it is stopped once they have
//! ended, so that the bag holds everything they published, and finishes the bag in every case.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use sprl_core::config::Setting;
use sprl_core::rundir::RunSummary;

use std::time::{Duration, Instant};

use crate::bag::recorder_node::{self as recorder, RecordReport, RecorderError, RecorderSpec};
use crate::graph::{self, NodeError};
use crate::node_params::{NodeParams, RecorderParams, RoleParams, RunParams};
use crate::role::Role;
use crate::shell::{self, Startup, StartupError};
use crate::transport::{self, DEFAULT_NAMESPACE, NodeSpec};

/// Participants that discover each other on loopback without multicast (ids 0 to 11).
const UNICAST_PARTICIPANTS: usize = 12;

/// Where the graph's setting comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum SettingSource {
    /// A built-in setting by name (`-p setting:=NAME` for every node).
    Builtin(String),
    /// A ROS 2 parameter file (`--params-file FILE` for every node).
    File(PathBuf),
    /// A setting already loaded (a recorded run's, to resume it).
    Loaded(Box<Setting>),
}

/// What a graph run is made of.
#[derive(Debug, Clone)]
pub struct LocalGraphOptions {
    /// The setting.
    pub setting: SettingSource,
    /// Setting overrides, `section.name` and the value as YAML text, applied in order by every
    /// node (`-p section.name:=value`), as `sprl train -p` applies them.
    pub overrides: Vec<(String, String)>,
    /// The run's seed.
    pub seed: u64,
    /// Environment nodes sharing the episodes (episode `e` goes to node `e % envs`), at least 1.
    pub envs: usize,
    /// The run directory the update node writes; `None` writes none.
    pub out: Option<PathBuf>,
    /// Threads of the update node's evaluation (results do not depend on it), at least 1.
    pub eval_workers: usize,
    /// The DDS domain; `None` reads `ROS_DOMAIN_ID` as the node binaries do.
    pub domain_id: Option<u16>,
    /// The run id every message carries; `None`: `<setting>-<algorithm>-seed<seed>`.
    pub run_id: Option<String>,
    /// A bag of this run to continue: the update node resumes from it (`-p resume:=BAG`) and
    /// the recorder, if any, writes its messages to the new bag first (`-p continue_from`).
    pub resume: Option<PathBuf>,
}

/// Why a graph run failed.
#[derive(Debug, thiserror::Error)]
pub enum LocalGraphError {
    /// An option is out of range.
    #[error("local DDS graph: {option} = {value}: {reason}")]
    Option {
        /// The option.
        option: &'static str,
        /// Its value.
        value: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// The setting could not be loaded, or an override is invalid.
    #[error("local DDS graph: {0}")]
    Setting(#[from] sprl_core::config::ConfigError),
    /// A node could not start (its DDS domain).
    #[error("{node} node: {source}")]
    Startup {
        /// The node.
        node: String,
        /// The cause.
        source: Box<StartupError>,
    },
    /// A node's thread could not be started.
    #[error("starting the thread of the {node} node: {source}")]
    Spawn {
        /// The node.
        node: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A node stopped with an error (the first one to fail).
    #[error("{node} node: {source}")]
    Node {
        /// The node.
        node: String,
        /// Its error.
        source: Box<NodeError>,
    },
    /// The recorder could not start or stopped with an error (the bag is finished where it
    /// could be).
    #[error("recorder node: {source}")]
    Recorder {
        /// Its error.
        source: Box<RecorderError>,
    },
    /// A node's thread panicked.
    #[error("{node} node panicked: {message}")]
    Panicked {
        /// The node.
        node: String,
        /// The panic message.
        message: String,
    },
    /// Every node stopped because [`LocalGraph::stop_handle`] was set.
    #[error("stopped on request before the run ended")]
    Stopped,
    /// The run ended but its `summary.json` could not be read back.
    #[error("reading {path} (written by the update node): {reason}")]
    Summary {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}

/// The graph, every node's start-up done and checked, ready to run.
#[derive(Debug)]
pub struct LocalGraph {
    startups: Vec<Startup>,
    stop: Arc<AtomicBool>,
    out: Option<PathBuf>,
    envs: usize,
    recorder: Option<RecorderSpec>,
    resume: Option<PathBuf>,
}

/// What [`LocalGraph::run_recorded`] leaves.
#[derive(Debug)]
pub struct GraphRun {
    /// The run's outcome, as [`LocalGraph::run`] returns it.
    pub outcome: Result<Option<RunSummary>, LocalGraphError>,
    /// What the recorder recorded, when it ran and finished its bag (also after the nodes
    /// failed or were stopped).
    pub recording: Option<RecordReport>,
}

/// How long the recorder may go on after every node ended (it stops by itself after the last
/// summary and its linger) before it is told to stop.
const RECORDER_GRACE: Duration = Duration::from_secs(10);

fn path_text(option: &'static str, path: &Path) -> Result<String, LocalGraphError> {
    path.to_str()
        .map(str::to_string)
        .ok_or_else(|| LocalGraphError::Option {
            option,
            value: path.display().to_string(),
            reason: "not valid UTF-8, so not a ROS 2 parameter",
        })
}

/// The setting of the graph: the built-in setting or the parameter file, with the overrides
/// applied in order (as `sprl train` applies them in process).
fn resolve_setting(options: &LocalGraphOptions) -> Result<Setting, LocalGraphError> {
    let mut setting = match &options.setting {
        SettingSource::Builtin(name) => Setting::builtin(name)?,
        SettingSource::File(path) => Setting::load(path)?,
        SettingSource::Loaded(setting) => (**setting).clone(),
    };
    for (name, value) in &options.overrides {
        if !sprl_core::config::SECTIONS
            .iter()
            .any(|s| name.starts_with(&format!("{s}.")))
        {
            return Err(LocalGraphError::Option {
                option: "override",
                value: format!("{name}:={value}"),
                reason: "the name must start with a node section (curriculum., policy., environment., update.)",
            });
        }
        setting.set(name, value)?;
    }
    Ok(setting)
}

/// Who the run is, for every node and the recorder: the seed, the run id if given, and the
/// built-in setting's name (as `-p setting:=NAME` would give it).
fn run_params(options: &LocalGraphOptions) -> RunParams {
    let mut run = RunParams {
        seed: options.seed,
        run_id: options.run_id.clone().unwrap_or_default(),
        ..RunParams::default()
    };
    if let SettingSource::Builtin(name) = &options.setting {
        run.setting = name.clone();
    }
    run
}

/// The node names (as `launch_scripts/graph.sh` names them) and roles of a graph with `envs`
/// environment nodes, in start order: update first (it must see every request), then the
/// environment nodes, policy, curriculum.
fn nodes(envs: usize) -> Vec<(String, Role)> {
    let mut v = vec![("update".to_string(), Role::Update)];
    v.extend((0..envs).map(|k| (format!("environment_{k}"), Role::Environment)));
    v.push(("policy".to_string(), Role::Policy));
    v.push(("curriculum".to_string(), Role::Curriculum));
    v
}

/// The own parameters of node `index` (among its role's) of `role`: the role's defaults
/// with the run's seed and run id, the update node's run directory and evaluation threads,
/// each environment node's share, and whom the policy node waits for.
fn node_params(
    options: &LocalGraphOptions,
    role: Role,
    index: usize,
    out: Option<&str>,
    resume: Option<&str>,
) -> NodeParams {
    let mut params = NodeParams::for_role(role);
    params.run = run_params(options);
    match &mut params.role {
        RoleParams::Update(p) => {
            p.eval_workers = options.eval_workers as u64;
            p.out = out.unwrap_or_default().to_string();
            p.resume = resume.unwrap_or_default().to_string();
        }
        RoleParams::Environment(p) => {
            p.worker_index = index as u64;
            p.workers = options.envs as u64;
        }
        RoleParams::None => {}
    }
    // Every environment node and the update node subscribe to the requests.
    if role == Role::Policy {
        params.common.wait_for_nodes = readers_of_requests(options.envs);
    }
    params
}

/// The nodes that read the policy node's episode requests in a graph of `envs` environment
/// nodes: the update node and every environment node.
fn readers_of_requests(envs: usize) -> Vec<String> {
    std::iter::once("update".to_string())
        .chain((0..envs).map(|k| format!("environment_{k}")))
        .collect()
}

/// The typed start-up of node `name` of `role` with its own parameters `params`, in the
/// graph's domain (`None`: `ROS_DOMAIN_ID`), with the graph's stop flag.
fn start_node(
    name: &str,
    role: Role,
    setting: &Setting,
    params: NodeParams,
    domain_id: Option<u16>,
    stop: &Arc<AtomicBool>,
) -> Result<Startup, LocalGraphError> {
    let node = node_spec(name, domain_id).map_err(|source| LocalGraphError::Startup {
        node: name.to_string(),
        source: Box::new(source),
    })?;
    let mut startup = shell::startup(role, setting.clone(), params, node);
    startup.stop = Some(Arc::clone(stop));
    Ok(startup)
}

/// Node `name` in the default namespace, without remaps, in domain `domain_id` (`None`:
/// `ROS_DOMAIN_ID`, as the node binaries read it).
fn node_spec(name: &str, domain_id: Option<u16>) -> Result<NodeSpec, StartupError> {
    Ok(NodeSpec {
        name: name.to_string(),
        namespace: DEFAULT_NAMESPACE.to_string(),
        remaps: Vec::new(),
        domain_id: match domain_id {
            Some(d) => d,
            None => transport::domain_id_from_env()?,
        },
        parameters: Vec::new(),
        parameter_check: None,
    })
}

fn run_node(startup: Startup) -> Result<(), NodeError> {
    match startup.role {
        Role::Curriculum => graph::run_curriculum(startup),
        Role::Policy => graph::run_policy(startup),
        Role::Environment => graph::run_environment(startup),
        Role::Update => graph::run_update(startup),
    }
}

/// Sets the stop flag when a node's thread unwinds, so that a panic stops the whole graph.
struct StopOnPanic(Arc<AtomicBool>);

impl Drop for StopOnPanic {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::SeqCst);
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".to_string())
}

impl LocalGraph {
    /// Builds every node's command line and runs its start-up (setting, overrides, node
    /// parameters), so that a bad value is reported before any node joins the graph.
    pub fn prepare(options: &LocalGraphOptions) -> Result<LocalGraph, LocalGraphError> {
        if options.envs == 0 {
            return Err(LocalGraphError::Option {
                option: "envs",
                value: "0".into(),
                reason: "at least one environment node is needed",
            });
        }
        if options.eval_workers == 0 {
            return Err(LocalGraphError::Option {
                option: "eval_workers",
                value: "0".into(),
                reason: "at least one evaluation thread is needed",
            });
        }
        // With the recorder ([`LocalGraph::record_to`]) one more.
        let participants = options.envs + 4;
        if participants > UNICAST_PARTICIPANTS {
            tracing::warn!(
                participants,
                "more than {UNICAST_PARTICIPANTS} DDS participants: without loopback multicast \
                 the later ones may not discover the others"
            );
        }
        let setting = resolve_setting(options)?;
        let out = options
            .out
            .as_deref()
            .map(|p| path_text("out", p))
            .transpose()?;
        let resume = options
            .resume
            .as_deref()
            .map(|p| path_text("resume", p))
            .transpose()?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut startups = Vec::new();
        let mut env_index = 0;
        for (name, role) in nodes(options.envs) {
            let params = node_params(options, role, env_index, out.as_deref(), resume.as_deref());
            if role == Role::Environment {
                env_index += 1;
            }
            startups.push(start_node(
                &name,
                role,
                &setting,
                params,
                options.domain_id,
                &stop,
            )?);
        }
        Ok(LocalGraph {
            startups,
            stop,
            out: options.out.clone(),
            envs: options.envs,
            recorder: None,
            resume: options.resume.clone(),
        })
    }

    /// Adds the `recorder` node, recording the graph to the bag directory `bag` (which must
    /// not hold files), with the nodes' setting, seed and run id as the bag's custom data (so
    /// that `sprl bag verify` recomputes it); every node then waits for its subscriptions too
    /// (`wait_for_nodes`). The recorder's command line is checked here, like the nodes'.
    pub fn record_to(&mut self, bag: &Path) -> Result<(), LocalGraphError> {
        self.record_split(bag, None)
    }

    /// [`LocalGraph::record_to`], the bag split into files of at most about `max_file_size`
    /// bytes (the recorder's `-p max_file_size`).
    pub fn record_split(
        &mut self,
        bag: &Path,
        max_file_size: Option<u64>,
    ) -> Result<(), LocalGraphError> {
        if std::fs::read_dir(bag).is_ok_and(|mut entries| entries.next().is_some()) {
            return Err(LocalGraphError::Recorder {
                source: Box::new(RecorderError::BagExists(bag.to_path_buf())),
            });
        }
        let first = &self.startups[0];
        let params = RecorderParams {
            bag: path_text("bag", bag)?,
            max_file_size: max_file_size.unwrap_or(0),
            continue_from: match &self.resume {
                Some(p) => path_text("resume", p)?,
                None => String::new(),
            },
            seed: first.seed,
            run_id: first.run_id.clone(),
            ..RecorderParams::default()
        };
        let node = node_spec(recorder::NODE_NAME, Some(self.domain_id())).map_err(|source| {
            LocalGraphError::Startup {
                node: recorder::NODE_NAME.to_string(),
                source: Box::new(source),
            }
        })?;
        let spec = RecorderSpec::new(&params, Some(self.setting()), node).map_err(|source| {
            LocalGraphError::Recorder {
                source: Box::new(source),
            }
        })?;
        // Every node waits for the recorder too, besides the nodes that read its output.
        let domain = Some(self.domain_id());
        let stop = Arc::clone(&self.stop);
        let recorder = recorder::NODE_NAME.to_string();
        for startup in self.startups.iter_mut() {
            let mut params = startup.params.clone();
            params.common.wait_for_nodes = match startup.role {
                Role::Policy => readers_of_requests(self.envs),
                Role::Environment => vec!["update".to_string()],
                Role::Curriculum => vec!["policy".to_string()],
                Role::Update => Vec::new(),
            };
            params.common.wait_for_nodes.push(recorder.clone());
            let name = startup.node.name.clone();
            let setting = startup.setting.clone();
            *startup = start_node(&name, startup.role, &setting, params, domain, &stop)?;
        }
        self.recorder = Some(spec);
        Ok(())
    }

    /// The setting every node runs (after the overrides).
    pub fn setting(&self) -> &Setting {
        &self.startups[0].setting
    }

    /// The run id every message carries.
    pub fn run_id(&self) -> &str {
        &self.startups[0].run_id
    }

    /// The DDS domain of the graph.
    pub fn domain_id(&self) -> u16 {
        self.startups[0].node.domain_id
    }

    /// Each node's name, in start order (the recorder first, if any).
    pub fn node_names(&self) -> impl Iterator<Item = &str> {
        self.recorder
            .iter()
            .map(|s| s.node.name.as_str())
            .chain(self.startups.iter().map(|s| s.node.name.as_str()))
    }

    /// Each graph node's name and own parameters, in start order.
    pub fn node_params(&self) -> impl Iterator<Item = (&str, &NodeParams)> {
        self.startups
            .iter()
            .map(|s| (s.node.name.as_str(), &s.params))
    }

    /// Setting this flag stops every node at its next poll (for SIGINT handlers); the run
    /// then fails with [`LocalGraphError::Stopped`].
    pub fn stop_handle(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    /// Runs every node on a thread of its own until the run ends, and returns the run's
    /// `summary.json` when there is a run directory. On failure, the error of the first node
    /// that failed (the others are stopped and their `Stopped` outcomes dropped).
    pub fn run(self) -> Result<Option<RunSummary>, LocalGraphError> {
        self.run_recorded().outcome
    }

    /// [`LocalGraph::run`], and what the recorder ([`LocalGraph::record_to`]) recorded.
    pub fn run_recorded(self) -> GraphRun {
        let failures: Mutex<Vec<LocalGraphError>> = Mutex::new(Vec::new());
        let fail = |e: LocalGraphError| {
            failures.lock().unwrap_or_else(|p| p.into_inner()).push(e);
        };
        let domain = self.domain_id();
        tracing::info!(
            domain,
            nodes = self.startups.len() + usize::from(self.recorder.is_some()),
            run_id = self.run_id(),
            "starting the graph in this process"
        );
        let recorder_stop = AtomicBool::new(false);
        let mut recording = None;
        std::thread::scope(|scope| {
            let mut recorder_handle = None;
            if let Some(spec) = &self.recorder {
                let stop = Arc::clone(&self.stop);
                let fail = &fail;
                let recorder_stop = &recorder_stop;
                let spawned = std::thread::Builder::new()
                    .name(spec.node.name.clone())
                    .spawn_scoped(scope, move || {
                        let _guard = StopOnPanic(Arc::clone(&stop));
                        tracing::info!(
                            node = %format!("{}/{}", spec.node.namespace, spec.node.name),
                            bag = ?spec.bag,
                            "recording"
                        );
                        match recorder::record(spec, recorder_stop) {
                            Ok(report) => {
                                recorder::log_report(&report);
                                Some(report)
                            }
                            Err(source) => {
                                tracing::error!(node = recorder::NODE_NAME, "{source}");
                                fail(LocalGraphError::Recorder {
                                    source: Box::new(source),
                                });
                                stop.store(true, Ordering::SeqCst);
                                None
                            }
                        }
                    });
                match spawned {
                    Ok(h) => recorder_handle = Some(h),
                    Err(source) => {
                        self.stop.store(true, Ordering::SeqCst);
                        fail(LocalGraphError::Spawn {
                            node: recorder::NODE_NAME.to_string(),
                            source,
                        });
                    }
                }
            }
            let mut handles = Vec::new();
            for startup in self.startups {
                if self.stop.load(Ordering::SeqCst) {
                    break;
                }
                let node = startup.node.name.clone();
                let stop = Arc::clone(&self.stop);
                let fail = &fail;
                let thread_node = node.clone();
                let spawned =
                    std::thread::Builder::new()
                        .name(node.clone())
                        .spawn_scoped(scope, move || {
                            let _guard = StopOnPanic(Arc::clone(&stop));
                            match run_node(startup) {
                                Ok(()) => {}
                                Err(NodeError::Stopped) => {}
                                Err(source) => {
                                    tracing::error!(node = %thread_node, "{source}");
                                    fail(LocalGraphError::Node {
                                        node: thread_node,
                                        source: Box::new(source),
                                    });
                                    stop.store(true, Ordering::SeqCst);
                                }
                            }
                        });
                match spawned {
                    Ok(h) => handles.push((node, h)),
                    Err(source) => {
                        self.stop.store(true, Ordering::SeqCst);
                        fail(LocalGraphError::Spawn { node, source });
                        break;
                    }
                }
            }
            for (node, h) in handles {
                if let Err(payload) = h.join() {
                    fail(LocalGraphError::Panicked {
                        node,
                        message: panic_message(payload.as_ref()),
                    });
                }
            }
            let Some(h) = recorder_handle else {
                return;
            };
            // Every node has ended: what they published is on its way or recorded.
            if self.stop.load(Ordering::SeqCst) {
                recorder_stop.store(true, Ordering::SeqCst);
            }
            let ended = Instant::now();
            while !h.is_finished() && !recorder_stop.load(Ordering::SeqCst) {
                if ended.elapsed() > RECORDER_GRACE {
                    tracing::warn!(
                        "the recorder did not stop {RECORDER_GRACE:?} after the nodes ended \
                         (no last summary recorded?); stopping it"
                    );
                    recorder_stop.store(true, Ordering::SeqCst);
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            match h.join() {
                Ok(report) => recording = report,
                Err(payload) => fail(LocalGraphError::Panicked {
                    node: recorder::NODE_NAME.to_string(),
                    message: panic_message(payload.as_ref()),
                }),
            }
        });
        let outcome = outcome(
            &self.stop,
            self.out.as_deref(),
            failures.into_inner().unwrap_or_else(|p| p.into_inner()),
        );
        GraphRun { outcome, recording }
    }
}

/// The run's outcome after every thread ended with `failures`.
fn outcome(
    stop: &AtomicBool,
    out: Option<&Path>,
    mut failures: Vec<LocalGraphError>,
) -> Result<Option<RunSummary>, LocalGraphError> {
    if !failures.is_empty() {
        return Err(failures.swap_remove(0));
    }
    if stop.load(Ordering::SeqCst) {
        // Set from outside; a node that finished before it still left a complete run.
        let path = out.map(|o| o.join("summary.json"));
        if !path.is_some_and(|p| p.exists()) {
            return Err(LocalGraphError::Stopped);
        }
    }
    let Some(out) = out else {
        return Ok(None);
    };
    let path = out.join("summary.json");
    let text = std::fs::read_to_string(&path).map_err(|e| LocalGraphError::Summary {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    let summary = serde_json::from_str(&text).map_err(|e| LocalGraphError::Summary {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    Ok(Some(summary))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node_params::RoleParams;

    fn options(envs: usize) -> LocalGraphOptions {
        LocalGraphOptions {
            setting: SettingSource::Builtin("gate-precision".into()),
            overrides: vec![
                ("update.iterations".into(), "5".into()),
                ("update.epsilon".into(), "0.3".into()),
            ],
            seed: 7,
            envs,
            out: Some(PathBuf::from("runs/123")),
            eval_workers: 2,
            domain_id: Some(120),
            run_id: None,
            resume: None,
        }
    }

    /// A node's `wait_for_nodes`.
    fn wanted(s: &Startup) -> Vec<String> {
        s.params.common.wait_for_nodes.clone()
    }

    #[test]
    fn every_node_gets_the_setting_seed_and_its_own_share() {
        let g = LocalGraph::prepare(&options(3)).unwrap();
        let names: Vec<&str> = g.node_names().collect();
        assert_eq!(
            names,
            [
                "update",
                "environment_0",
                "environment_1",
                "environment_2",
                "policy",
                "curriculum"
            ]
        );
        assert_eq!(g.setting().update().iterations, 5);
        assert_eq!(g.setting().update().epsilon, 0.3);
        assert_eq!(g.run_id(), "gate-precision-sprl-seed7");
        assert_eq!(g.domain_id(), 120);
        for s in &g.startups {
            assert_eq!(s.seed, 7);
            assert_eq!(s.node.domain_id, 120);
            assert!(s.stop.is_some());
        }
        let RoleParams::Update(update) = &g.startups[0].params.role else {
            panic!("the update node first");
        };
        // A path that YAML would read as a number stays a string.
        assert_eq!(update.out, "runs/123");
        assert_eq!(update.eval_workers, 2);
        let shares: Vec<(u64, u64)> = g.startups[1..4]
            .iter()
            .map(|s| match &s.params.role {
                RoleParams::Environment(p) => (p.worker_index, p.workers),
                other => panic!("not an environment node: {other:?}"),
            })
            .collect();
        assert_eq!(shares, [(0, 3), (1, 3), (2, 3)]);
        // Without a recorder each environment node waits for the update node only.
        for env in &g.startups[1..4] {
            assert_eq!(wanted(env), ["update"]);
        }
        assert_eq!(
            wanted(&g.startups[4]),
            ["update", "environment_0", "environment_1", "environment_2"]
        );
        assert_eq!(wanted(&g.startups[5]), ["policy"]);
        assert!(wanted(&g.startups[0]).is_empty());
    }

    #[test]
    fn bad_options_are_refused_naming_the_value() {
        let e = LocalGraph::prepare(&options(0)).unwrap_err();
        assert!(e.to_string().contains("envs = 0"), "{e}");
        let mut o = options(1);
        o.overrides.push(("epsilon".into(), "0.3".into()));
        let e = LocalGraph::prepare(&o).unwrap_err();
        assert!(e.to_string().contains("epsilon:=0.3"), "{e}");
        let mut o = options(1);
        o.overrides.push(("update.epsilon".into(), "-1".into()));
        let e = LocalGraph::prepare(&o).unwrap_err();
        assert!(matches!(&e, LocalGraphError::Setting(_)), "{e}");
        assert!(e.to_string().contains("epsilon"), "{e}");
    }

    #[test]
    fn the_recorder_gets_the_graphs_run_and_the_policy_node_waits_for_it() {
        let mut g = LocalGraph::prepare(&options(2)).unwrap();
        let bag = std::env::temp_dir().join("sprl-local-graph-no-such-bag");
        g.record_to(&bag).unwrap();
        let names: Vec<&str> = g.node_names().collect();
        assert_eq!(names[0], "recorder", "{names:?}");
        let spec = g.recorder.as_ref().unwrap();
        assert_eq!(spec.bag.as_deref(), Some(bag.as_path()));
        assert_eq!(spec.run_id.as_deref(), Some("gate-precision-sprl-seed7"));
        assert_eq!(spec.node.domain_id, 120);
        assert!(
            spec.custom_data[crate::bag::bus_recorder::CUSTOM_SETTING].contains("epsilon: 0.3"),
            "the overrides reach the bag's setting"
        );
        let policy = &g.startups[3];
        assert_eq!(policy.role, Role::Policy);
        // Two environment nodes, the update node and the recorder.
        assert_eq!(
            wanted(policy),
            ["update", "environment_0", "environment_1", "recorder"]
        );
        assert!(policy.stop.is_some());
        // Each environment node waits for the update node and the recorder, the curriculum
        // node for the policy node and the recorder, the update node for the recorder.
        let curriculum = &g.startups[4];
        assert_eq!(wanted(curriculum), ["policy", "recorder"]);
        assert_eq!(wanted(&g.startups[0]), ["recorder"]);
        for env in g.startups.iter().filter(|s| s.role == Role::Environment) {
            assert_eq!(wanted(env), ["update", "recorder"]);
            assert!(env.stop.is_some());
        }

        let full =
            std::env::temp_dir().join(format!("sprl-local-graph-full-{}", std::process::id()));
        std::fs::create_dir_all(&full).unwrap();
        std::fs::write(full.join("x"), "").unwrap();
        let mut g = LocalGraph::prepare(&options(1)).unwrap();
        let e = g.record_to(&full).unwrap_err();
        assert!(e.to_string().contains(&full.display().to_string()), "{e}");
        let _ = std::fs::remove_dir_all(&full);
    }

    /// The update node fails at once (its run directory exists); the policy node, waiting for
    /// the update node's subscription for up to 10 s, stops at once too, and the recorder
    /// finishes its bag. DDS domain 129.
    #[test]
    fn a_node_failing_at_start_stops_the_graph_at_once_and_the_bag_is_finished() {
        let dir =
            std::env::temp_dir().join(format!("sprl-local-graph-fail-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = dir.join("run");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("metrics.csv"), "taken\n").unwrap();
        let mut o = options(1);
        o.out = Some(out);
        o.domain_id = Some(129);
        let mut g = LocalGraph::prepare(&o).unwrap();
        let bag = dir.join("bag");
        g.record_to(&bag).unwrap();
        let start = std::time::Instant::now();
        let (done, finished) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = done.send(g.run_recorded());
        });
        let run = finished
            .recv_timeout(Duration::from_secs(60))
            .expect("the graph did not stop within 60 s");
        let took = start.elapsed();
        assert!(
            matches!(&run.outcome, Err(LocalGraphError::Node { node, .. }) if node == "update"),
            "{:?}",
            run.outcome
        );
        assert!(
            took < Duration::from_secs(8),
            "took {took:?}: the policy node waited out its discovery timeout (10 s)"
        );
        let report = run.recording.expect("the recorder finished");
        assert_eq!(report.bag.as_deref(), Some(bag.as_path()));
        assert!(bag.join("metadata.yaml").exists(), "the bag is finished");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
