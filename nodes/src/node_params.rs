//! The node parameters beyond the setting, as one typed table per group: each field's name is
//! its ROS 2 parameter name, its type the one it is read as and its default the one declared,
//! so that a node, its defaults and a launcher that sets it ([`crate::local_graph`]) cannot
//! disagree on a spelling.

use serde_yaml_ng::Value;

use serde_yaml_ng::Mapping;

use crate::role::Role;

/// A node parameter of the wrong type, or one the node does not have.
#[derive(Debug, thiserror::Error)]
#[error("parameter `{name}` = {value}: {reason}")]
pub struct ParamError {
    /// The parameter.
    pub name: String,
    /// Its value as YAML.
    pub value: String,
    /// What is wrong.
    pub reason: String,
}

/// The node's own parameters (not part of the setting), with their values after the command
/// line and parameter files.
#[derive(Debug, Clone, Default)]
pub struct ShellParams(pub Mapping);

impl ShellParams {
    fn get(&self, name: &str) -> Option<&Value> {
        self.0.get(name)
    }

    /// The error for parameter `name` = `value`.
    pub fn bad(name: &str, value: &Value, reason: &str) -> ParamError {
        ParamError {
            name: name.to_string(),
            value: serde_yaml_ng::to_string(value)
                .unwrap_or_default()
                .trim()
                .to_string(),
            reason: reason.to_string(),
        }
    }

    /// An unsigned integer parameter.
    pub fn u64(&self, name: &str) -> Result<u64, ParamError> {
        let v = self.get(name).unwrap_or(&Value::Null);
        v.as_u64()
            .ok_or_else(|| Self::bad(name, v, "expected a non-negative integer"))
    }

    /// A number parameter (integers accepted).
    pub fn f64(&self, name: &str) -> Result<f64, ParamError> {
        let v = self.get(name).unwrap_or(&Value::Null);
        v.as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| Self::bad(name, v, "expected a finite number"))
    }

    /// A boolean parameter.
    pub fn bool(&self, name: &str) -> Result<bool, ParamError> {
        let v = self.get(name).unwrap_or(&Value::Null);
        v.as_bool()
            .ok_or_else(|| Self::bad(name, v, "expected true or false"))
    }

    /// A list of strings.
    pub fn string_list(&self, name: &str) -> Result<Vec<String>, ParamError> {
        let v = self.get(name).unwrap_or(&Value::Null);
        let bad = || Self::bad(name, v, "expected a list of names, e.g. [update, recorder]");
        let Value::Sequence(items) = v else {
            return Err(bad());
        };
        items
            .iter()
            .map(|i| i.as_str().map(str::to_string).ok_or_else(bad))
            .collect()
    }

    /// A string parameter.
    pub fn string(&self, name: &str) -> Result<String, ParamError> {
        let v = self.get(name).unwrap_or(&Value::Null);
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| Self::bad(name, v, "expected a string"))
    }
}

/// A value as the text [`sprl_core::config::Setting::set`] parses back to it (a string stays a string).
pub fn yaml_text(value: &Value) -> String {
    serde_yaml_ng::to_string(value)
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// A value as one line of YAML that reads back as the same value (`-p name:=<it>`): scalars
/// as [`yaml_text`] writes them, sequences in flow style.
pub fn yaml_flow(value: &Value) -> String {
    match value {
        Value::Sequence(items) => {
            let items: Vec<String> = items.iter().map(yaml_flow).collect();
            format!("[{}]", items.join(", "))
        }
        other => yaml_text(other),
    }
}

/// The type of a node parameter: its YAML value and how it is read back.
pub trait ParamValue: Sized {
    /// The value as YAML (declared, and written into a `-p` rule).
    fn to_value(&self) -> Value;
    /// Reads parameter `name` from `params`.
    fn read(params: &ShellParams, name: &str) -> Result<Self, ParamError>;
}

/// [`ParamValue`] for a scalar type read by the [`ShellParams`] method of the same name.
macro_rules! scalar_param {
    ($($ty:ident),*) => {$(
        impl ParamValue for $ty {
            fn to_value(&self) -> Value {
                Value::from(self.clone())
            }
            fn read(params: &ShellParams, name: &str) -> Result<Self, ParamError> {
                scalar_param!(@read params, name, $ty)
            }
        }
    )*};
    (@read $params:ident, $name:ident, String) => { $params.string($name) };
    (@read $params:ident, $name:ident, $ty:ident) => { $params.$ty($name) };
}

scalar_param!(f64, u64, bool, String);

impl ParamValue for Vec<String> {
    fn to_value(&self) -> Value {
        Value::Sequence(self.iter().map(|s| Value::from(s.as_str())).collect())
    }
    fn read(params: &ShellParams, name: &str) -> Result<Self, ParamError> {
        params.string_list(name)
    }
}

/// A struct of node parameters with its defaults, its `(name, value)` table and its reader.
macro_rules! node_params {
    ($(#[$doc:meta])* $name:ident {
        $($(#[$fdoc:meta])* $field:ident: $ty:ty = $default:expr),* $(,)?
    }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $name {
            $($(#[$fdoc])* pub $field: $ty),*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $default),* }
            }
        }

        impl $name {
            /// Every parameter's name and value, in declaration order.
            pub fn table(&self) -> Vec<(&'static str, Value)> {
                vec![$((stringify!($field), ParamValue::to_value(&self.$field))),*]
            }

            /// [`Self::table`] as a YAML mapping.
            pub fn mapping(&self) -> serde_yaml_ng::Mapping {
                self.table().into_iter().map(|(k, v)| (Value::from(k), v)).collect()
            }

            /// Reads every parameter from `params` (which holds the defaults of
            /// [`Self::table`] where the command line sets none).
            pub fn read(params: &ShellParams) -> Result<Self, ParamError> {
                Ok(Self { $($field: ParamValue::read(params, stringify!($field))?),* })
            }

            /// The ROS 2 `-p name:=value` rules of the parameters that differ from `base`.
            pub fn rules_against(&self, base: &Self) -> Vec<String> {
                let mut rules = Vec::new();
                $(
                    if self.$field != base.$field {
                        rules.push("-p".to_string());
                        rules.push(format!(
                            "{}:={}",
                            stringify!($field),
                            yaml_flow(&ParamValue::to_value(&self.$field))
                        ));
                    }
                )*
                rules
            }
        }
    };
}

node_params! {
    /// Who the run is: every node's and the recorder's parameters besides the setting.
    RunParams {
        /// The run's seed.
        seed: u64 = 1,
        /// The run id every message carries (empty: `<setting>-<algorithm>-seed<seed>`).
        run_id: String = String::new(),
        /// The built-in setting, when no `--params-file` gives one.
        setting: String = "gate-precision".to_string(),
    }
}

node_params! {
    /// What every node of the graph has: its time limit and its discovery waits.
    CommonParams {
        /// Give up after this many seconds in total (0: never).
        max_seconds: f64 = 0.0,
        /// The nodes (names relative to the node's namespace, or absolute) that must read what
        /// the node publishes before its first sample ([`CommonParams::for_role`]).
        wait_for_nodes: Vec<String> = Vec::new(),
        /// Seconds the discovered endpoints must stay unchanged.
        discovery_quiet: f64 = DISCOVERY_QUIET,
        /// Seconds after joining before a first sample at the earliest.
        discovery_min: f64 = DISCOVERY_MIN,
        /// Seconds after which a node publishes anyway.
        discovery_timeout: f64 = 10.0,
        /// Seconds to wait, once the run is over, for every matched reader to acknowledge
        /// everything the node published.
        flush_timeout: f64 = 60.0,
        /// Seconds a node waits, once it has started, without receiving anything from the
        /// nodes it depends on before it fails naming them (0: never). The update node's bound
        /// is `episode_timeout` times `max_retries` instead.
        peer_timeout: f64 = 60.0,
    }
}

node_params! {
    /// The environment node's share of the episodes: episode `e` is its if
    /// `e % workers == worker_index`.
    EnvironmentParams {
        /// This node's index among the environment nodes.
        worker_index: u64 = 0,
        /// The number of environment nodes.
        workers: u64 = 1,
    }
}

node_params! {
    /// The update node's waits, run directory and evaluation threads.
    UpdateParams {
        /// Seconds without a new request or result of the current iteration before its
        /// missing episodes are asked for again.
        episode_timeout: f64 = 2.0,
        /// How often missing episodes are asked for before the node gives up.
        max_retries: u64 = 30,
        /// The run directory to write (empty: none).
        out: String = String::new(),
        /// Threads of the evaluation (results do not depend on it).
        eval_workers: u64 = 1,
        /// Seconds the node stays after the run, for late readers.
        linger: f64 = 1.0,
        /// A bag of this run to continue from (empty: start the run): a restarted update node
        /// recomputes the recorded iterations and goes on where the bag ends.
        resume: String = String::new(),
    }
}

node_params! {
    /// The recorder node's ([`crate::bag::recorder_node`]).
    RecorderParams {
        /// The bag directory (empty: `bags/<run id>`).
        bag: String = String::new(),
        /// Record only this run's messages (empty: the setting's default run id when a
        /// setting is named, else every run's).
        run_id: String = String::new(),
        /// The seed of the run, for the bag's custom data.
        seed: u64 = 1,
        /// The built-in setting of the run (empty: none, unless a `--params-file` names one).
        setting: String = String::new(),
        /// Give up after this many seconds (0: never).
        max_seconds: f64 = 0.0,
        /// With `stop_after_summary`: once a message of the run has been recorded, stop and
        /// finish the bag after this many seconds without another (0: never).
        peer_timeout: f64 = 60.0,
        /// Seconds to go on recording after the run's last summary.
        linger: f64 = 1.0,
        /// Stop after the run's last summary.
        stop_after_summary: bool = true,
        /// Start a new bag file past this many bytes (0: never).
        max_file_size: u64 = 0,
        /// A bag of this run to continue (empty: none): a recorder started again after it was
        /// killed writes that bag's messages to its new bag first, then records on.
        continue_from: String = String::new(),
    }
}

/// Default `discovery_quiet`, seconds: how long the discovered endpoints must stay unchanged.
pub const DISCOVERY_QUIET: f64 = 0.5;

/// Default `discovery_min`, seconds after joining: longer than a Fast DDS participant takes to
/// send its endpoints after it discovered a new one (1.2 to 1.6 s after the start of a
/// node measured here, also with both cores busy).
pub const DISCOVERY_MIN: f64 = 2.5;

impl CommonParams {
    /// The defaults of a node of `role`: it waits for the nodes that read what it publishes,
    /// the policy node (curriculum), the update node and an environment node (policy), the
    /// update node (environment); launchers add the recorder.
    pub fn for_role(role: Role) -> CommonParams {
        let wanted: &[&str] = match role {
            Role::Curriculum => &["policy"],
            Role::Policy => &["update", "environment_0"],
            Role::Environment => &["update"],
            Role::Update => &[],
        };
        CommonParams {
            wait_for_nodes: wanted.iter().map(|n| n.to_string()).collect(),
            ..CommonParams::default()
        }
    }
}

/// A role's own parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum RoleParams {
    /// The curriculum and policy nodes have none.
    None,
    /// The environment node's.
    Environment(EnvironmentParams),
    /// The update node's.
    Update(UpdateParams),
}

impl RoleParams {
    /// The defaults of `role`.
    pub fn for_role(role: Role) -> RoleParams {
        match role {
            Role::Curriculum | Role::Policy => RoleParams::None,
            Role::Environment => RoleParams::Environment(EnvironmentParams::default()),
            Role::Update => RoleParams::Update(UpdateParams::default()),
        }
    }

    /// Every parameter's name and value.
    pub fn table(&self) -> Vec<(&'static str, Value)> {
        match self {
            RoleParams::None => Vec::new(),
            RoleParams::Environment(p) => p.table(),
            RoleParams::Update(p) => p.table(),
        }
    }

    /// Reads the parameters of the same role from `params`.
    pub fn read_like(&self, params: &ShellParams) -> Result<RoleParams, ParamError> {
        Ok(match self {
            RoleParams::None => RoleParams::None,
            RoleParams::Environment(_) => RoleParams::Environment(EnvironmentParams::read(params)?),
            RoleParams::Update(_) => RoleParams::Update(UpdateParams::read(params)?),
        })
    }
}

/// A node's own parameters, read once at start-up.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeParams {
    /// Seed, run id, setting name.
    pub run: RunParams,
    /// Time limit and discovery waits.
    pub common: CommonParams,
    /// The role's own.
    pub role: RoleParams,
}

impl NodeParams {
    /// The defaults of a node of `role`.
    pub fn for_role(role: Role) -> NodeParams {
        NodeParams {
            run: RunParams::default(),
            common: CommonParams::for_role(role),
            role: RoleParams::for_role(role),
        }
    }

    /// Every parameter's name and value, in the order they are declared.
    pub fn table(&self) -> Vec<(&'static str, Value)> {
        let mut t = self.run.table();
        t.extend(self.common.table());
        t.extend(self.role.table());
        t
    }

    /// Reads the parameters of the same role from `params`.
    pub fn read_like(&self, params: &ShellParams) -> Result<NodeParams, ParamError> {
        Ok(NodeParams {
            run: RunParams::read(params)?,
            common: CommonParams::read(params)?,
            role: self.role.read_like(params)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_fields_with_their_defaults() {
        let p = NodeParams::for_role(Role::Update);
        let names: Vec<&str> = p.table().iter().map(|(n, _)| *n).collect();
        assert_eq!(
            names,
            [
                "seed",
                "run_id",
                "setting",
                "max_seconds",
                "wait_for_nodes",
                "discovery_quiet",
                "discovery_min",
                "discovery_timeout",
                "flush_timeout",
                "peer_timeout",
                "episode_timeout",
                "max_retries",
                "out",
                "eval_workers",
                "linger",
                "resume"
            ]
        );
        let changed = UpdateParams {
            out: "runs/123".into(),
            eval_workers: 2,
            ..UpdateParams::default()
        };
        assert_eq!(
            changed.rules_against(&UpdateParams::default()),
            ["-p", "out:=runs/123", "-p", "eval_workers:=2"]
        );
        let wanted = CommonParams {
            wait_for_nodes: vec!["update".into(), "recorder".into()],
            ..CommonParams::default()
        };
        assert_eq!(
            wanted.rules_against(&CommonParams::default()),
            ["-p", "wait_for_nodes:=[update, recorder]"]
        );
    }
}
