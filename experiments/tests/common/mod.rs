//! A fake trainer for the driver and plot tests: deterministic metrics, no learning.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use sprl_core::config::Algorithm;
use sprl_experiments::driver::{self, Plan, Progress, Trainer};
use sprl_experiments::error::RunFailure;
use sprl_experiments::metrics::SCALAR_COLUMNS;

/// Writes a deterministic fake run: values depend only on (algorithm, seed, iteration).
pub struct FakeTrainer {
    pub setting: String,
    pub text: String,
    pub iterations: usize,
    pub calls: Mutex<Vec<(String, u64)>>,
}

impl FakeTrainer {
    /// The setting text is the built-in setting of that name if there is one.
    pub fn new(setting: &str) -> FakeTrainer {
        FakeTrainer {
            setting: setting.into(),
            text: sprl_core::config::Setting::builtin(setting)
                .map(|s| s.to_yaml())
                .unwrap_or_else(|_| format!("name: {setting}\n")),
            iterations: 12,
            calls: Mutex::new(Vec::new()),
        }
    }
    pub fn calls(&self) -> Vec<(String, u64)> {
        let mut c = self.calls.lock().unwrap().clone();
        c.sort();
        c
    }
}

impl Trainer for FakeTrainer {
    fn setting_name(&self) -> &str {
        &self.setting
    }
    fn setting_text(&self) -> &str {
        &self.text
    }
    fn algorithms(&self) -> Vec<Algorithm> {
        vec![Algorithm::Sprl, Algorithm::Creps]
    }
    fn iterations(&self, _: Algorithm) -> usize {
        self.iterations
    }
    fn train(
        &self,
        algorithm: Algorithm,
        seed: u64,
        dir: &Path,
        on_iteration: &mut dyn FnMut(usize),
    ) -> Result<(), RunFailure> {
        self.calls
            .lock()
            .unwrap()
            .push((algorithm.to_string(), seed));
        std::fs::create_dir_all(dir).map_err(RunFailure::io(dir))?;
        let mut header: Vec<String> = SCALAR_COLUMNS.iter().map(|s| s.to_string()).collect();
        header.extend(
            [
                "context_mean_0",
                "context_mean_1",
                "context_cov_0_0",
                "context_cov_0_1",
                "context_cov_1_0",
                "context_cov_1_1",
            ]
            .map(String::from),
        );
        let mut text = header.join(",") + "\n";
        let speed = if algorithm == Algorithm::Sprl {
            0.1
        } else {
            0.03
        };
        for it in 0..self.iterations {
            let s = ((it as f64 * speed) * (1.0 + 0.1 * seed as f64)).min(1.0);
            let eval = if it % 3 == 0 || it + 1 == self.iterations {
                format!("{},{s}", 100.0 * s)
            } else {
                ",".into()
            };
            text += &format!(
                "{it},0,1,1,{},{},{eval},,0,{},{},0.25,{},0,0,0.003\n",
                10.0 * s,
                s * 0.9,
                1.0 - it as f64 * 0.1,
                -4.0 * s,
                7.0 * (1.0 - s) + 0.1
            );
            on_iteration(it);
        }
        std::fs::write(dir.join("metrics.csv"), text)
            .map_err(RunFailure::io(dir.join("metrics.csv")))?;
        std::fs::write(dir.join("summary.json"), "{}\n")
            .map_err(RunFailure::io(dir.join("summary.json")))?;
        Ok(())
    }
}

pub fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sprl-exp-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    dir
}

pub fn plan(out: &Path, seeds: std::ops::RangeInclusive<u64>, jobs: usize) -> Plan {
    Plan {
        out: out.to_path_buf(),
        algorithms: vec!["sprl".into(), "creps".into()],
        seeds: seeds.collect(),
        jobs,
    }
}

pub fn run(
    out: &Path,
    seeds: std::ops::RangeInclusive<u64>,
    jobs: usize,
    t: &FakeTrainer,
) -> Vec<PathBuf> {
    let prepared = driver::prepare(plan(out, seeds, jobs), t).expect("valid plan");
    let restarted = Mutex::new(Vec::new());
    driver::run(&prepared, t, &|p| {
        if let Progress::Restarting { dir } = p {
            restarted.lock().unwrap().push(dir.to_path_buf());
        }
    })
    .expect("runs succeed");
    restarted.into_inner().unwrap()
}
