//! What every node binary does before its role runs: read the ROS 2 command line, load the
//! setting, apply `-p` overrides, choose name, namespace, domain and run id, and start logging.
//!
//! # Where a node's parameters come from
//! - The setting: `--params-file FILE` (a setting file such as
//!   `launch_scripts/params/gate-precision.yaml`, with `curriculum`, `policy`, `environment` and
//!   `update` sections), else the built-in setting named by `-p setting:=NAME`, else
//!   `gate-precision`. Every node loads the whole setting (the update node evaluates, so it
//!   needs the environment's section too).
//! - `-p name:=value` sets `name` in the node's own section (`-p epsilon:=0.3` on the update
//!   node sets `update.epsilon`); a name that starts with a section (`-p policy.theta_dim:=14`)
//!   sets that section, so the same rule can be given to every node of a graph.
//! - The node's own parameters ([`ShellParams`]: `seed`, `run_id`, and per role a few more) are
//!   set with `-p` too, or in a further `--params-file` whose sections name the node (`/**`,
//!   `update`, `/sprl/update`).

use serde_yaml_ng::{Mapping, Value};
use sprl_core::config::{SECTIONS, Setting};

use crate::args::{ArgsError, RosArgs};
use crate::node_params::{NodeParams, ParamError, ShellParams, yaml_text};
use crate::params::{self, ParamsError};
use crate::role::Role;
use crate::transport::{self, DEFAULT_NAMESPACE, NodeSpec, TransportError};

/// Why a node could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    /// The ROS command line is malformed.
    #[error(transparent)]
    Args(#[from] ArgsError),
    /// A further parameter file could not be read.
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// The setting could not be loaded or an override is invalid.
    #[error(transparent)]
    Setting(#[from] sprl_core::config::ConfigError),
    /// Domain or names.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A node parameter has the wrong type or is not the node's.
    #[error(transparent)]
    Parameter(#[from] ParamError),
    /// Arguments that are neither ROS arguments nor understood by the node.
    #[error("unexpected arguments {0:?} (node options go after --ros-args as -p name:=value)")]
    UserArgs(Vec<String>),
}

/// Everything a node needs from its start-up.
#[derive(Debug, Clone)]
pub struct Startup {
    /// The role.
    pub role: Role,
    /// The setting after overrides.
    pub setting: Setting,
    /// Node name, namespace, remaps, domain and parameters to declare.
    pub node: NodeSpec,
    /// The run's seed.
    pub seed: u64,
    /// The run id every message carries.
    pub run_id: String,
    /// The node's own parameters.
    pub params: NodeParams,
    /// A stop request from whoever runs the node inside its own process
    /// ([`crate::local_graph`]): once set, the node returns
    /// [`crate::graph::NodeError::Stopped`] at its next poll. `None` for the node binaries.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// The default run id: setting, algorithm and seed.
pub fn default_run_id(setting: &Setting, seed: u64) -> String {
    format!(
        "{}-{}-seed{seed}",
        setting.name(),
        setting.update().algorithm
    )
}

/// Whether `name` starts with a section of the setting (`policy.theta_dim`).
fn names_a_section(name: &str) -> bool {
    SECTIONS.iter().any(|s| name.starts_with(&format!("{s}.")))
}

/// A node's ROS 2 command line read against its own parameters: the start-up every node of
/// the graph ([`start`]) and the recorder node ([`crate::bag::recorder_node::RecorderSpec`]) share.
#[derive(Debug, Clone)]
pub struct CommandLine {
    /// The parsed ROS arguments.
    pub args: RosArgs,
    /// The node's default name, which selects its `-p` and `-r` rules (`update`, `recorder`).
    pub default_name: String,
    /// The node's base name (after `__node`).
    pub name: String,
    /// The node's absolute namespace (after `__ns`).
    pub namespace: String,
    /// The node's own parameters after further parameter files and `-p`.
    pub own: ShellParams,
    /// Setting overrides (`section.name`, value), in the order given.
    pub overrides: Vec<(String, Value)>,
}

impl CommandLine {
    /// Reads `args` (without the program name) for a node named `default_name` by default,
    /// whose own parameters and their defaults are `own`. The first `--params-file` is the
    /// setting; further files may set the node's parameters (sections `/**`, `name`,
    /// `/ns/name`). A `-p` rule that is not an own parameter overrides the setting: as given
    /// when it starts with a section (`-p policy.theta_dim:=14`), else in the node's `section`
    /// (as does a further file's entry); a node without a section (`None`) refuses it.
    pub fn read<I, S>(
        args: I,
        default_name: &str,
        section: Option<&str>,
        own: Mapping,
    ) -> Result<CommandLine, StartupError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let args = RosArgs::parse(args)?;
        if !args.user_args.is_empty() {
            return Err(StartupError::UserArgs(args.user_args));
        }
        let name = args.resolved_node_name(default_name);
        let namespace = args.resolved_namespace(default_name, DEFAULT_NAMESPACE);
        let mut extra_files = Vec::new();
        for path in args.params_files.iter().skip(1) {
            extra_files.push(params::read_file(path)?);
        }
        let from_files = params::node_parameters(&extra_files, &namespace, &name);
        let rules = params::flatten(&from_files)
            .into_iter()
            .map(|(k, v)| (k, v, true))
            .chain(
                args.params_for(default_name)
                    .map(|p| (p.name.clone(), p.value.clone(), false)),
            );
        let mut own = own;
        let mut overrides = Vec::new();
        for (k, v, from_file) in rules {
            if own.contains_key(k.as_str()) {
                own.insert(Value::from(k), v);
            } else if let Some(section) = section {
                if !from_file && names_a_section(&k) {
                    overrides.push((k, v));
                } else {
                    overrides.push((format!("{section}.{k}"), v));
                }
            } else if names_a_section(&k) {
                overrides.push((k, v));
            } else {
                let known: Vec<&str> = own.keys().filter_map(Value::as_str).collect();
                let reason = format!(
                    "not a parameter of the {default_name} ({})",
                    known.join(", ")
                );
                return Err(ShellParams::bad(&k, &v, &reason).into());
            }
        }
        Ok(CommandLine {
            default_name: default_name.to_string(),
            name,
            namespace,
            own: ShellParams(own),
            overrides,
            args,
        })
    }

    /// The setting: the first `--params-file`, else the built-in setting named by the own
    /// parameter `setting` (`None` when that is empty), with the overrides applied.
    pub fn setting(&self) -> Result<Option<Setting>, StartupError> {
        let mut setting = match self.args.params_files.first() {
            Some(path) => Setting::load(path)?,
            None => match self.own.string("setting")?.as_str() {
                "" => return Ok(None),
                name => Setting::builtin(name)?,
            },
        };
        for (name, value) in &self.overrides {
            setting.set(name, &yaml_text(value))?;
        }
        Ok(Some(setting))
    }

    /// The node's name, namespace, remaps and domain, declaring `parameters`.
    pub fn node_spec(
        &self,
        parameters: Vec<(String, ros2_client::ParameterValue)>,
    ) -> Result<NodeSpec, StartupError> {
        Ok(NodeSpec {
            remaps: self.args.remaps_for(&self.default_name).cloned().collect(),
            domain_id: transport::domain_id_from_env()?,
            name: self.name.clone(),
            namespace: self.namespace.clone(),
            parameters,
            parameter_check: None,
        })
    }
}

/// Reads the command line `args` (without the program name) for a node of `role`, whose own
/// parameters are [`NodeParams::for_role`].
pub fn start<I, S>(role: Role, args: I) -> Result<Startup, StartupError>
where
    I: IntoIterator<Item = S>,
    S: Into<String>,
{
    let default_name = role.section();
    let defaults = NodeParams::for_role(role);
    let table: Mapping = defaults
        .table()
        .into_iter()
        .map(|(k, v)| (Value::from(k), v))
        .collect();
    let line = CommandLine::read(args, default_name, Some(default_name), table)?;
    let params = defaults.read_like(&line.own)?;
    // Never `None`: an empty `setting` is no built-in setting's name.
    let setting = match line.setting()? {
        Some(s) => s,
        None => Setting::builtin("")?,
    };
    Ok(startup(role, setting, params, line.node_spec(Vec::new())?))
}

/// The start-up of a node of `role` from typed parts, without a command line: the setting
/// after overrides, the node's own parameters, and its name, namespace, remaps and domain
/// (`node`; its declared parameters are made here). What [`start`] makes of a command line,
/// and what an in-process launcher ([`crate::local_graph`]) gives directly.
pub fn startup(role: Role, setting: Setting, params: NodeParams, mut node: NodeSpec) -> Startup {
    let default_name = role.section();
    let seed = params.run.seed;
    let run_id = match params.run.run_id.as_str() {
        "" => default_run_id(&setting, seed),
        id => id.to_string(),
    };

    // Declared parameters: the node's section of the setting, then its own parameters.
    let mut declared = Vec::new();
    if let Some(Value::Mapping(section)) = setting
        .raw()
        .get(default_name)
        .and_then(|s| s.get(params::ROS_PARAMETERS))
    {
        for (k, v) in params::flatten(section) {
            if let Some(p) = params::to_parameter_value(&v) {
                declared.push((k, p));
            }
        }
    }
    for (k, v) in params.table() {
        let v = if k == "run_id" {
            Value::from(run_id.clone())
        } else {
            v
        };
        if let Some(p) = params::to_parameter_value(&v) {
            declared.push((k.to_string(), p));
        }
    }

    node.parameters = declared;
    Startup {
        role,
        setting,
        node,
        seed,
        run_id,
        params,
        stop: None,
    }
}

/// Starts logging to stderr and `/rosout` ([`install_logging`]): `RUST_LOG` if set, else the
/// `--log-level` of the command line (ROS 2 levels: debug, info, warn, error, fatal) for the
/// sprl crates, else `info` for them; the DDS crates log warnings and errors only.
pub fn init_logging(args: &[String]) {
    let level = args
        .iter()
        .rev()
        .find(|l| !l.contains(":="))
        .map(|l| match l.to_ascii_lowercase().as_str() {
            "fatal" => "error".to_string(),
            other => other.to_string(),
        })
        .unwrap_or_else(|| "info".to_string());
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(format!(
            "warn,sprl_nodes={level},sprl_core={level},sprl_envs={level},ros2_client::distributions=error"
        ))
    });
    install_logging(filter);
}

/// Installs the process's logging: records that pass `filter` go to stderr and, on threads
/// that work for a node, to that node's `/rosout` ([`crate::rosout`]). Does nothing if logging
/// is installed already.
pub fn install_logging(filter: tracing_subscriber::EnvFilter) {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(tracing_subscriber::fmt::layer().with_writer(std::io::stderr))
        .with(crate::rosout::RosoutLayer)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start_with(role: Role, line: &str) -> Result<Startup, StartupError> {
        start(role, line.split_whitespace())
    }

    fn update(s: &Startup) -> &crate::node_params::UpdateParams {
        match &s.params.role {
            crate::node_params::RoleParams::Update(p) => p,
            other => panic!("not the update node's: {other:?}"),
        }
    }

    #[test]
    fn defaults_give_the_builtin_setting_in_sprl_namespace() {
        let s = start_with(Role::Update, "--ros-args").unwrap();
        assert_eq!(s.setting.name(), "gate-precision");
        assert_eq!(s.node.name, "update");
        assert_eq!(s.node.namespace, "/sprl");
        assert_eq!(s.seed, 1);
        assert_eq!(s.run_id, "gate-precision-sprl-seed1");
        assert_eq!(update(&s).episode_timeout, 2.0);
        let declared: Vec<&str> = s.node.parameters.iter().map(|(n, _)| n.as_str()).collect();
        assert!(declared.contains(&"epsilon"), "{declared:?}");
        assert!(declared.contains(&"alpha.mode"), "{declared:?}");
        assert!(declared.contains(&"seed"), "{declared:?}");
    }

    #[test]
    fn overrides_reach_the_setting_and_the_node() {
        let s = start_with(
            Role::Update,
            "--ros-args -p epsilon:=0.3 -p policy.initial_variance:=50.0 -p seed:=7 \
             -p policy:theta_dim:=3 -r __node:=update_b -r __ns:=/runs/a -p episode_timeout:=3",
        )
        .unwrap();
        assert_eq!(s.setting.update().epsilon, 0.3);
        assert_eq!(s.setting.policy().initial_variance, 50.0);
        assert_eq!(
            s.setting.policy().theta_dim,
            14,
            "a rule aimed at the policy node"
        );
        assert_eq!(s.seed, 7);
        assert_eq!(s.run_id, "gate-precision-sprl-seed7");
        assert_eq!(
            (s.node.name.as_str(), s.node.namespace.as_str()),
            ("update_b", "/runs/a")
        );
        assert_eq!(update(&s).episode_timeout, 3.0, "an integer for a number");
    }

    #[test]
    fn a_params_file_is_the_setting() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../launch_scripts/params/gate-precision.yaml"
        );
        let s = start_with(
            Role::Policy,
            &format!("--ros-args --params-file {path} -p run_id:=r1"),
        )
        .unwrap();
        assert_eq!(s.setting.name(), "gate-precision");
        assert_eq!(s.run_id, "r1");
        assert_eq!(s.node.name, "policy");
    }

    #[test]
    fn bad_values_are_errors_naming_the_parameter() {
        let e = start_with(Role::Update, "--ros-args -p epsilon:=-1").unwrap_err();
        assert!(e.to_string().contains("epsilon"), "{e}");
        let e = start_with(Role::Update, "--ros-args -p seed:=x").unwrap_err();
        assert!(e.to_string().contains("seed"), "{e}");
        let e = start_with(Role::Update, "--ros-args -p bogus:=1").unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
        assert!(matches!(
            start_with(Role::Update, "stray"),
            Err(StartupError::UserArgs(_))
        ));
    }
}
