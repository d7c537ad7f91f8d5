//! Settings: ROS 2 parameter files (`<node>: ros__parameters: ...`) with one section per
//! node of the graph (curriculum, policy, environment, update), read by `sprl train` and by
//! the DDS nodes alike. Values are validated once, into errors that name the parameter,
//! its value and the file it came from.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_yaml_ng::{Mapping, Value};

use crate::alpha::AlphaSchedule;
use crate::features::{FeatureConfig, Features};
use crate::gaussian::Gaussian;
use crate::threshold::TargetBoundParams;
use crate::wasserstein::WassersteinParams;

/// The settings shipped with the project (the files of `launch_scripts/params/`), embedded
/// so that `sprl train` needs no set-up.
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "gate-precision",
        include_str!("../../launch_scripts/params/gate-precision.yaml"),
    ),
    (
        "gate-global",
        include_str!("../../launch_scripts/params/gate-global.yaml"),
    ),
    (
        "gate-precision-authors",
        include_str!("../../launch_scripts/params/gate-precision-authors.yaml"),
    ),
    (
        "gate-global-authors",
        include_str!("../../launch_scripts/params/gate-global-authors.yaml"),
    ),
    (
        "reacher",
        include_str!("../../launch_scripts/params/reacher.yaml"),
    ),
    (
        "reacher-obstacle",
        include_str!("../../launch_scripts/params/reacher-obstacle.yaml"),
    ),
    (
        "reacher-obstacle-authors",
        include_str!("../../launch_scripts/params/reacher-obstacle-authors.yaml"),
    ),
];

/// The node sections a parameter file may hold.
pub const SECTIONS: [&str; 4] = ["curriculum", "policy", "environment", "update"];

/// Why a setting could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read parameter file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// No built-in setting of that name.
    #[error("unknown setting `{name}`; known settings: {known}")]
    UnknownSetting {
        /// The requested name.
        name: String,
        /// The built-in names.
        known: String,
    },
    /// The YAML does not have the expected structure.
    #[error("{source_name}: {message}")]
    Parse {
        /// File or built-in name.
        source_name: String,
        /// What is wrong.
        message: String,
    },
    /// A value is out of range.
    #[error("{source_name}: parameter `{parameter}` = {value}: {reason}")]
    Invalid {
        /// File or built-in name.
        source_name: String,
        /// Dotted parameter name, e.g. `update.epsilon`.
        parameter: String,
        /// The value, as text.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// How distributions are refitted after the dual.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RefitMode {
    /// Plain weighted fits (thesis ch. 5).
    Plain,
    /// KL-bounded fits (appendix A.6).
    KlBounded,
}

/// Which learner the update runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Self-paced contextual RL (Algorithm 2, dual (4.15)).
    Sprl,
    /// Episodic C-REPS (thesis 4.1), contexts from the target distribution.
    Creps,
    /// SPRL with the penalty replaced by the bound `KL(mu~ || mu) <= kappa_i` (chapter 7;
    /// `update.target_bound`, docs/extensions.md).
    SprlKlBound,
    /// SPRL with the KL penalty replaced by the Wasserstein penalty of appendix A.7
    /// (`update.wasserstein`, docs/extensions.md).
    SprlWasserstein,
}

impl Algorithm {
    /// Every algorithm, in the order of the command line's list.
    pub const ALL: [Algorithm; 4] = [
        Algorithm::Sprl,
        Algorithm::Creps,
        Algorithm::SprlKlBound,
        Algorithm::SprlWasserstein,
    ];

    /// Whether the algorithm moves the context distribution (all but C-REPS).
    pub fn is_self_paced(self) -> bool {
        self != Algorithm::Creps
    }
}

impl std::str::FromStr for Algorithm {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sprl" => Ok(Algorithm::Sprl),
            "creps" => Ok(Algorithm::Creps),
            "sprl-kl-bound" => Ok(Algorithm::SprlKlBound),
            "sprl-wasserstein" => Ok(Algorithm::SprlWasserstein),
            other => Err(format!(
                "unknown algorithm `{other}` (known: sprl, creps, sprl-kl-bound, sprl-wasserstein)"
            )),
        }
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Algorithm::Sprl => "sprl",
            Algorithm::Creps => "creps",
            Algorithm::SprlKlBound => "sprl-kl-bound",
            Algorithm::SprlWasserstein => "sprl-wasserstein",
        })
    }
}

/// `curriculum.context`: the context space and its distributions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextParams {
    /// A name per context dimension (for tables and figures).
    pub names: Vec<String>,
    /// Lower bounds of the context box.
    pub lower: Vec<f64>,
    /// Upper bounds of the context box.
    pub upper: Vec<f64>,
    /// Mean of the initial sampling distribution `mu~_0`.
    pub initial_mean: Vec<f64>,
    /// Covariance of `mu~_0`, row-major.
    pub initial_covariance: Vec<f64>,
    /// Mean of the target distribution `mu`.
    pub target_mean: Vec<f64>,
    /// Covariance of `mu`, row-major.
    pub target_covariance: Vec<f64>,
}

/// The `curriculum` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurriculumParams {
    /// Episodes (contexts) per iteration, `N` (thesis ch. 5: 100).
    pub episodes_per_iteration: usize,
    /// Redraws of an out-of-bounds context before it is clipped.
    pub sampling_retries: usize,
    /// Context space and distributions.
    pub context: ContextParams,
}

/// The `policy` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyParams {
    /// Dimension of theta.
    pub theta_dim: usize,
    /// Lower bounds of theta (one value is used for every entry).
    pub theta_lower: Vec<f64>,
    /// Upper bounds of theta (one value is used for every entry).
    pub theta_upper: Vec<f64>,
    /// Initial mean (one value is used for every entry).
    pub initial_mean: Vec<f64>,
    /// Initial covariance is `initial_variance * I`.
    pub initial_variance: f64,
    /// Redraws of an out-of-bounds theta before it is clipped.
    pub sampling_retries: usize,
    /// Policy features `phi_pi`.
    pub features: FeatureConfig,
}

/// `update.evaluation`: the evaluation protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationParams {
    /// Number of contexts drawn from the target distribution.
    pub contexts: usize,
    /// Seed of the evaluation streams (the same for every run, so runs are comparable).
    pub seed: u64,
    /// Evaluate after every `every`-th update (and after the last one).
    pub every: usize,
}

impl EvaluationParams {
    /// Whether the policy after update `iteration` (0-based) of `iterations` is evaluated:
    /// every `every`-th update and always the last.
    pub fn due(&self, iteration: i64, iterations: i64) -> bool {
        (iteration as usize + 1).is_multiple_of(self.every.max(1)) || iteration + 1 == iterations
    }
}

/// The `update` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpdateParams {
    /// SPRL or C-REPS.
    pub algorithm: Algorithm,
    /// Number of iterations (updates).
    pub iterations: usize,
    /// KL bound epsilon of (4.3) / (4.8), (4.12), and of the A.6 refits.
    pub epsilon: f64,
    /// Each update uses the samples of the last `buffer_iterations` iterations.
    pub buffer_iterations: usize,
    /// Pre-fill the buffer with `buffer_iterations - 1` batches from the initial
    /// distributions before the first update (the authors' practice).
    pub prefill_buffer: bool,
    /// Plain or KL-bounded refits.
    pub refit: RefitMode,
    /// Ridge of the policy regression.
    pub policy_ridge: f64,
    /// L2 regulariser on the value weights omega in the dual.
    pub value_ridge: f64,
    /// Value features `phi` of `V(c) = omega^T phi(c)`.
    pub value_features: FeatureConfig,
    /// The alpha schedule (SPRL only).
    pub alpha: AlphaSchedule,
    /// The target bound of `sprl-kl-bound` (required by it; chapter 7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_bound: Option<TargetBoundParams>,
    /// The Wasserstein penalty of `sprl-wasserstein` (required by it; appendix A.7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wasserstein: Option<WassersteinParams>,
    /// Evaluation protocol.
    pub evaluation: EvaluationParams,
    /// SPRL only: a lower bound on the context distribution's variances, applied after the
    /// refit while the context distribution is far from the target. Not in the thesis; the
    /// authors' code (psclklnk/self-paced-rl, run_experiment.py, `sprl_iteration_function`,
    /// with `lower_variance_bound` and `kl_div_thresh` of sprl/envs/reach_avoid.py). Absent:
    /// no floor (the default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub context_variance_floor: Option<VarianceFloor>,
    /// Publish and record the markers of every update on `markers` (`/sprl/markers`,
    /// [`crate::markers`]); they change no metric and no other message. Absent: `true`.
    #[serde(default = "markers_on")]
    pub markers: bool,
}

fn markers_on() -> bool {
    true
}

/// `update.context_variance_floor`: after the refit of update `i`, when the KL estimate of
/// that update (the mean over the buffered contexts of `log mu~_i(c) - log mu(c)`, the
/// quantity the automatic alpha divides by) exceeds `kl_threshold`, every diagonal entry
/// of the new context covariance below `lower[k]` is raised to `lower[k]` (off-diagonal
/// entries unchanged), as the authors' code does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VarianceFloor {
    /// The lower bound per context dimension (one value is used for every dimension).
    pub lower: Vec<f64>,
    /// The floor applies only while the KL estimate is above this.
    pub kl_threshold: f64,
}

/// A loaded and validated setting. It cannot be changed but through [`Setting::set`], which
/// validates again, so whatever validation derived (the context distributions) holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    name: String,
    source: String,
    raw: Value,
    curriculum: CurriculumParams,
    policy: PolicyParams,
    environment: Value,
    update: UpdateParams,
    initial_context: Gaussian,
    target_context: Gaussian,
}

/// The parameters of a setting as parsed, before validation.
struct Unchecked {
    name: String,
    source: String,
    raw: Value,
    curriculum: CurriculumParams,
    policy: PolicyParams,
    environment: Value,
    update: UpdateParams,
}

fn section<'a>(raw: &'a Value, name: &str, source: &str) -> Result<&'a Value, ConfigError> {
    raw.get(name)
        .and_then(|s| s.get("ros__parameters"))
        .ok_or_else(|| ConfigError::Parse {
            source_name: source.to_string(),
            message: format!("missing section `{name}: ros__parameters:`"),
        })
}

fn typed<T: serde::de::DeserializeOwned>(
    raw: &Value,
    name: &str,
    source: &str,
) -> Result<T, ConfigError> {
    serde_yaml_ng::from_value(section(raw, name, source)?.clone()).map_err(|e| ConfigError::Parse {
        source_name: source.to_string(),
        message: format!("section `{name}`: {e}"),
    })
}

impl Setting {
    /// A built-in setting by name.
    pub fn builtin(name: &str) -> Result<Self, ConfigError> {
        let text = BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .ok_or_else(|| ConfigError::UnknownSetting {
                name: name.to_string(),
                known: BUILTIN
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        Self::from_yaml_str(text, name, &format!("builtin:{name}"))
    }

    /// A setting from a parameter file; its name is the file stem.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let name = path.file_stem().map_or_else(
            || "setting".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        Self::from_yaml_str(&text, &name, &path.display().to_string())
    }

    /// A setting from YAML text.
    pub fn from_yaml_str(text: &str, name: &str, source: &str) -> Result<Self, ConfigError> {
        let raw: Value = serde_yaml_ng::from_str(text).map_err(|e| ConfigError::Parse {
            source_name: source.to_string(),
            message: e.to_string(),
        })?;
        Self::from_value(raw, name, source)
    }

    fn from_value(raw: Value, name: &str, source: &str) -> Result<Self, ConfigError> {
        let map = raw.as_mapping().ok_or_else(|| ConfigError::Parse {
            source_name: source.to_string(),
            message: "a parameter file is a mapping of node names".into(),
        })?;
        for key in map.keys() {
            let k = key.as_str().unwrap_or("?");
            if !SECTIONS.contains(&k) {
                return Err(ConfigError::Parse {
                    source_name: source.to_string(),
                    message: format!(
                        "unknown node section `{k}` (known: {})",
                        SECTIONS.join(", ")
                    ),
                });
            }
        }
        Unchecked {
            name: name.to_string(),
            source: source.to_string(),
            curriculum: typed(&raw, "curriculum", source)?,
            policy: typed(&raw, "policy", source)?,
            environment: section(&raw, "environment", source)?.clone(),
            update: typed(&raw, "update", source)?,
            raw,
        }
        .validate()
    }

    /// The same setting under another name.
    pub fn with_name(mut self, name: &str) -> Self {
        self.name = name.to_string();
        self
    }

    /// Setting name (file stem or built-in name).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where it came from (file path or `builtin:<name>`), for error messages.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The whole parameter tree after overrides (written back as `config.yaml`).
    pub fn raw(&self) -> &Value {
        &self.raw
    }

    /// Curriculum node parameters.
    pub fn curriculum(&self) -> &CurriculumParams {
        &self.curriculum
    }

    /// Policy node parameters.
    pub fn policy(&self) -> &PolicyParams {
        &self.policy
    }

    /// Environment node parameters, parsed by `sprl-envs`.
    pub fn environment(&self) -> &Value {
        &self.environment
    }

    /// Update node parameters.
    pub fn update(&self) -> &UpdateParams {
        &self.update
    }

    /// Sets one parameter, `node.name[.sub]` (e.g. `update.epsilon`), to a YAML scalar or
    /// list given as text, as `-p name:=value` does, and re-validates.
    pub fn set(&mut self, parameter: &str, value: &str) -> Result<(), ConfigError> {
        let mut parts = parameter.split('.');
        let node = parts.next().unwrap_or_default();
        if !SECTIONS.contains(&node) {
            return Err(ConfigError::Invalid {
                source_name: self.source.clone(),
                parameter: parameter.to_string(),
                value: value.to_string(),
                reason: format!(
                    "the first part must be a node section ({})",
                    SECTIONS.join(", ")
                ),
            });
        }
        let parsed: Value = serde_yaml_ng::from_str(value).map_err(|e| ConfigError::Invalid {
            source_name: self.source.clone(),
            parameter: parameter.to_string(),
            value: value.to_string(),
            reason: e.to_string(),
        })?;
        let mut raw = self.raw.clone();
        let mut cursor = raw
            .get_mut(node)
            .and_then(|s| s.get_mut("ros__parameters"))
            .ok_or_else(|| ConfigError::Parse {
                source_name: self.source.clone(),
                message: format!("missing section `{node}`"),
            })?;
        let keys: Vec<&str> = parts.collect();
        for (k, key) in keys.iter().enumerate() {
            let map = cursor
                .as_mapping_mut()
                .ok_or_else(|| ConfigError::Invalid {
                    source_name: self.source.clone(),
                    parameter: parameter.to_string(),
                    value: value.to_string(),
                    reason: format!("`{}` is not a group of parameters", keys[..k].join(".")),
                })?;
            let key_value = Value::String((*key).to_string());
            if k + 1 == keys.len() {
                map.insert(key_value, parsed.clone());
                break;
            }
            if !map.contains_key(&key_value) {
                map.insert(key_value.clone(), Value::Mapping(Mapping::new()));
            }
            cursor = map.get_mut(&key_value).expect("inserted above");
        }
        let source = format!("{} (with {parameter}:={value})", self.source);
        *self = Self::from_value(raw, &self.name, &source)?;
        Ok(())
    }

    /// The parameter tree as YAML text (a loadable parameter file).
    pub fn to_yaml(&self) -> String {
        serde_yaml_ng::to_string(&self.raw).unwrap_or_default()
    }

    /// Context dimension.
    pub fn context_dim(&self) -> usize {
        self.curriculum.context.lower.len()
    }

    /// `theta` bounds expanded to `theta_dim` entries.
    pub fn theta_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        theta_bounds(&self.policy)
    }

    /// The initial context distribution `mu~_0`.
    pub fn initial_context(&self) -> Gaussian {
        self.initial_context.clone()
    }

    /// The target context distribution `mu`.
    pub fn target_context(&self) -> Gaussian {
        self.target_context.clone()
    }
}

/// `theta` bounds of `policy` expanded to `theta_dim` entries.
fn theta_bounds(policy: &PolicyParams) -> (Vec<f64>, Vec<f64>) {
    let d = policy.theta_dim;
    (
        expand(&policy.theta_lower, d),
        expand(&policy.theta_upper, d),
    )
}

fn gaussian(mean: &[f64], cov: &[f64]) -> Result<Gaussian, crate::error::MathError> {
    let d = mean.len();
    Gaussian::new(
        nalgebra::DVector::from_column_slice(mean),
        nalgebra::DMatrix::from_row_slice(d, d, cov),
    )
}

impl Unchecked {
    fn invalid(
        &self,
        parameter: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            source_name: self.source.clone(),
            parameter: parameter.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// Checks every parameter and derives the context distributions: the setting, or an
    /// error naming the first parameter at fault.
    fn validate(self) -> Result<Setting, ConfigError> {
        let c = &self.curriculum;
        let ctx = &c.context;
        let d = ctx.lower.len();
        if d == 0 {
            return Err(self.invalid(
                "curriculum.context.lower",
                "[]",
                "the context needs a dimension",
            ));
        }
        if c.episodes_per_iteration == 0 {
            return Err(self.invalid("curriculum.episodes_per_iteration", 0, "must be at least 1"));
        }
        for (name, v) in [
            ("names", ctx.names.len()),
            ("upper", ctx.upper.len()),
            ("initial_mean", ctx.initial_mean.len()),
            ("target_mean", ctx.target_mean.len()),
        ] {
            if v != d {
                return Err(self.invalid(
                    &format!("curriculum.context.{name}"),
                    format!("{v} entries"),
                    format!("the context has {d} dimensions (from `lower`)"),
                ));
            }
        }
        for k in 0..d {
            if !(ctx.lower[k] < ctx.upper[k]) {
                return Err(self.invalid(
                    &format!("curriculum.context.lower[{k}]"),
                    ctx.lower[k],
                    format!("must be below upper[{k}] = {}", ctx.upper[k]),
                ));
            }
        }
        let initial_context =
            self.context_gaussian("initial", &ctx.initial_mean, &ctx.initial_covariance)?;
        let target_context =
            self.context_gaussian("target", &ctx.target_mean, &ctx.target_covariance)?;
        let p = &self.policy;
        if p.theta_dim == 0 {
            return Err(self.invalid("policy.theta_dim", 0, "must be at least 1"));
        }
        for (name, v) in [
            ("theta_lower", &p.theta_lower),
            ("theta_upper", &p.theta_upper),
            ("initial_mean", &p.initial_mean),
        ] {
            if v.len() != 1 && v.len() != p.theta_dim {
                return Err(self.invalid(
                    &format!("policy.{name}"),
                    format!("{} entries", v.len()),
                    format!("give 1 value or theta_dim = {}", p.theta_dim),
                ));
            }
        }
        let (lo, hi) = theta_bounds(p);
        if let Some(k) = (0..p.theta_dim).find(|&k| !(lo[k] < hi[k])) {
            return Err(self.invalid(
                &format!("policy.theta_lower[{k}]"),
                lo[k],
                format!("must be below theta_upper[{k}] = {}", hi[k]),
            ));
        }
        if !(p.initial_variance > 0.0 && p.initial_variance.is_finite()) {
            return Err(self.invalid(
                "policy.initial_variance",
                p.initial_variance,
                "must be positive (the covariance is variance * I)",
            ));
        }
        if let Err(e) = Features::new(&p.features, d) {
            return Err(self.invalid(
                "policy.features",
                format!("{:?}", p.features),
                e.to_string(),
            ));
        }
        let u = &self.update;
        if u.iterations == 0 {
            return Err(self.invalid("update.iterations", 0, "must be at least 1"));
        }
        if !(u.epsilon > 0.0 && u.epsilon.is_finite()) {
            return Err(self.invalid("update.epsilon", u.epsilon, "the KL bound must be positive"));
        }
        if u.buffer_iterations == 0 {
            return Err(self.invalid("update.buffer_iterations", 0, "must be at least 1"));
        }
        for (name, v) in [
            ("policy_ridge", u.policy_ridge),
            ("value_ridge", u.value_ridge),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(self.invalid(&format!("update.{name}"), v, "must be >= 0"));
            }
        }
        if let Err(e) = Features::new(&u.value_features, d) {
            return Err(self.invalid(
                "update.value_features",
                format!("{:?}", u.value_features),
                e.to_string(),
            ));
        }
        if let Err((field, reason)) = u.alpha.validate() {
            return Err(self.invalid(&format!("update.{field}"), format!("{:?}", u.alpha), reason));
        }
        self.validate_extensions()?;
        if u.evaluation.contexts == 0 {
            return Err(self.invalid("update.evaluation.contexts", 0, "must be at least 1"));
        }
        if u.evaluation.every == 0 {
            return Err(self.invalid("update.evaluation.every", 0, "must be at least 1"));
        }
        if let Some(f) = &u.context_variance_floor {
            if f.lower.len() != 1 && f.lower.len() != d {
                return Err(self.invalid(
                    "update.context_variance_floor.lower",
                    format!("{} entries", f.lower.len()),
                    format!("give 1 value or one per context dimension ({d})"),
                ));
            }
            if let Some(v) = f.lower.iter().find(|v| !(**v > 0.0 && v.is_finite())) {
                return Err(self.invalid(
                    "update.context_variance_floor.lower",
                    v,
                    "variances must be positive",
                ));
            }
            if f.kl_threshold.is_nan() {
                return Err(self.invalid(
                    "update.context_variance_floor.kl_threshold",
                    f.kl_threshold,
                    "must be a number",
                ));
            }
        }
        Ok(Setting {
            name: self.name,
            source: self.source,
            raw: self.raw,
            curriculum: self.curriculum,
            policy: self.policy,
            environment: self.environment,
            update: self.update,
            initial_context,
            target_context,
        })
    }

    /// The sections of `sprl-kl-bound` and `sprl-wasserstein`: required by their algorithm,
    /// checked wherever present.
    fn validate_extensions(&self) -> Result<(), ConfigError> {
        let u = &self.update;
        let missing = |section: &str| {
            self.invalid(
                &format!("update.{section}"),
                "absent",
                format!(
                    "update.algorithm = {} needs it (docs/extensions.md)",
                    u.algorithm
                ),
            )
        };
        if u.algorithm == Algorithm::SprlKlBound && u.target_bound.is_none() {
            return Err(missing("target_bound"));
        }
        if u.algorithm == Algorithm::SprlWasserstein && u.wasserstein.is_none() {
            return Err(missing("wasserstein"));
        }
        if let Some(t) = &u.target_bound
            && let Err((field, reason)) = t.validate()
        {
            return Err(self.invalid(
                &format!("update.target_bound.{field}"),
                format!("{t:?}"),
                reason,
            ));
        }
        if let Some(w) = &u.wasserstein
            && let Err((field, reason)) = w.validate(u.epsilon)
        {
            return Err(self.invalid(
                &format!("update.wasserstein.{field}"),
                format!("{w:?}"),
                reason,
            ));
        }
        Ok(())
    }

    /// The `name` (`initial`, `target`) context distribution, its covariance checked.
    fn context_gaussian(
        &self,
        name: &str,
        mean: &[f64],
        cov: &[f64],
    ) -> Result<Gaussian, ConfigError> {
        let d = mean.len();
        let param = format!("curriculum.context.{name}_covariance");
        if cov.len() != d * d {
            return Err(self.invalid(
                &param,
                format!("{} entries", cov.len()),
                format!("needs {} (row-major {d}x{d})", d * d),
            ));
        }
        gaussian(mean, cov).map_err(|e| self.invalid(&param, format!("{cov:?}"), e.to_string()))
    }
}

/// A one-value list broadcast to `n` entries; longer lists unchanged.
pub fn expand(v: &[f64], n: usize) -> Vec<f64> {
    if v.len() == 1 {
        vec![v[0]; n]
    } else {
        v.to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_settings_load() {
        for (name, _) in BUILTIN {
            let s = Setting::builtin(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(s.context_dim() >= 2);
        }
        let err = Setting::builtin("nope").unwrap_err().to_string();
        assert!(
            err.contains("unknown setting `nope`") && err.contains("gate-precision"),
            "{err}"
        );
    }

    #[test]
    fn overrides_are_validated_and_named() {
        let mut s = Setting::builtin("gate-precision").expect("builtin");
        s.set("update.epsilon", "0.3").expect("valid override");
        assert_eq!(s.update.epsilon, 0.3);
        let err = s.set("update.epsilon", "-0.1").unwrap_err().to_string();
        assert!(
            err.contains("`update.epsilon` = -0.1") && err.contains("builtin:gate-precision"),
            "{err}"
        );
        assert_eq!(
            s.update.epsilon, 0.3,
            "a failed override leaves the setting unchanged"
        );
    }

    #[test]
    fn bad_values_name_parameter_and_file() {
        let base = BUILTIN[0].1;
        let cases = [
            (
                "initial_covariance: [7.0, 0.0, 0.0, 0.003]",
                "initial_covariance: [7.0, 8.0, 8.0, 0.003]",
                "curriculum.context.initial_covariance",
            ),
            (
                "lower: [-5.0, 0.1]\n      upper",
                "lower: [6.0, 0.1]\n      upper",
                "curriculum.context.lower[0]",
            ),
            ("iterations: 350", "iterations: 0", "update.iterations"),
            (
                "theta_lower: [-10.0]",
                "theta_lower: [-10.0, 1.0]",
                "policy.theta_lower",
            ),
        ];
        for (from, to, param) in cases {
            assert!(base.contains(from), "{from}");
            let text = base.replacen(from, to, 1);
            let err = Setting::from_yaml_str(&text, "x", "params/x.yaml")
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(param) && err.contains("params/x.yaml"),
                "{param}: {err}"
            );
        }
        let typo = base.replacen("epsilon: 0.4", "epsilom: 0.4", 1);
        let err = Setting::from_yaml_str(&typo, "x", "params/x.yaml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("epsilom"), "{err}");
    }
    #[test]
    fn the_chapter_7_algorithms_parse_and_print_their_names() {
        for a in Algorithm::ALL {
            assert_eq!(a.to_string().parse::<Algorithm>(), Ok(a));
        }
        let err = "sprl-kl".parse::<Algorithm>().unwrap_err();
        assert!(err.contains("sprl-kl-bound, sprl-wasserstein"), "{err}");
    }

    #[test]
    fn the_chapter_7_algorithms_need_their_sections_and_validate_every_value() {
        // a setting without the sections: refused for the algorithm that needs one
        let mut s = Setting::builtin("gate-precision-authors").expect("builtin");
        for (algorithm, section) in [
            ("sprl-kl-bound", "update.target_bound"),
            ("sprl-wasserstein", "update.wasserstein"),
        ] {
            let err = s
                .set("update.algorithm", algorithm)
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(&format!("`{section}` = absent"))
                    && err.contains(algorithm)
                    && err.contains("builtin:gate-precision-authors"),
                "{err}"
            );
        }
        let mut s = Setting::builtin("gate-precision").expect("builtin");
        s.set("update.algorithm", "sprl-kl-bound")
            .expect("has its section");
        s.set("update.algorithm", "sprl-wasserstein")
            .expect("has its section");
        let cases = [
            ("update.target_bound.multiplier_cap", "-1.0", "-1 must be"),
            (
                "update.target_bound.threshold",
                "{mode: auto, share: 1.5, offset: 0, floor: 1.0}",
                "1.5 must be in (0, 1)",
            ),
            (
                "update.target_bound.threshold",
                "{mode: auto, share: 0.1, offset: 0, floor: 0.0}",
                "0 must be finite and > 0",
            ),
            (
                "update.target_bound.threshold",
                "{mode: steps, iterations: [0, 9], values: [1.0, -2.0]}",
                "-2 is not a threshold",
            ),
            (
                "update.wasserstein.epsilon_gamma",
                "0.1",
                "at least update.epsilon = 0.4",
            ),
            ("update.wasserstein.target_samples", "0", "at least 1"),
            (
                "update.wasserstein.alpha",
                "{mode: auto, share: 0.1, offset: 0, cap: 0.0}",
                "must be > 0",
            ),
        ];
        for (parameter, value, reason) in cases {
            let err = s.set(parameter, value).unwrap_err().to_string();
            let named = parameter
                .rsplit_once('.')
                .map_or(parameter, |(head, _)| head);
            assert!(
                err.contains(named)
                    && err.contains(reason)
                    && err.contains("builtin:gate-precision"),
                "{parameter} := {value}: {err}"
            );
        }
        // the step table's `.inf`: no bound
        s.set(
            "update.target_bound.threshold",
            "{mode: steps, iterations: [0], values: [.inf]}",
        )
        .expect("an infinite threshold is no bound");
    }

    #[test]
    fn context_variance_floor_is_optional_and_validated() {
        let mut s = Setting::builtin("gate-precision").expect("builtin");
        assert_eq!(s.update.context_variance_floor, None, "absent: no floor");
        assert!(
            !s.to_yaml().contains("context_variance_floor"),
            "an absent floor is not written back"
        );
        s.set("update.context_variance_floor.lower", "[3.0e-5]")
            .unwrap_err();
        s.set(
            "update.context_variance_floor",
            "{lower: [3.0e-5, 3.0e-5], kl_threshold: 20.0}",
        )
        .expect("valid floor");
        assert_eq!(
            s.update.context_variance_floor,
            Some(VarianceFloor {
                lower: vec![3e-5, 3e-5],
                kl_threshold: 20.0
            })
        );
        for (value, reason) in [
            ("{lower: [1.0, 1.0, 1.0], kl_threshold: 20.0}", "entries"),
            ("{lower: [0.0], kl_threshold: 20.0}", "positive"),
        ] {
            let err = s
                .set("update.context_variance_floor", value)
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("update.context_variance_floor.lower") && err.contains(reason),
                "{err}"
            );
        }
    }
}
