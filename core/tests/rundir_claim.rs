//! Two runs given one run directory at once: exactly one claims it, the other is refused
//! with `RunDirError::Exists` and writes nothing there.

use std::sync::{Arc, Barrier};

use sprl_core::config::Setting;
use sprl_core::rundir::{RunDir, RunDirError};

#[test]
fn of_runs_started_together_on_one_directory_exactly_one_runs() {
    let base = std::env::temp_dir().join(format!("sprl-rundir-claim-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let gate = Setting::builtin("gate-precision").expect("gate-precision");
    let mut reacher = Setting::builtin("reacher").expect("reacher");
    reacher.set("update.iterations", "7").expect("iterations");
    for round in 0..20 {
        let dir = base.join(format!("round-{round}"));
        let starters = 8;
        let barrier = Arc::new(Barrier::new(starters));
        let handles: Vec<_> = (0..starters)
            .map(|k| {
                let (dir, barrier) = (dir.clone(), Arc::clone(&barrier));
                // Every other run brings another setting: the winner's config.yaml must be
                // whole and its own.
                let setting = if k % 2 == 0 {
                    gate.clone()
                } else {
                    reacher.clone()
                };
                std::thread::spawn(move || {
                    barrier.wait();
                    (setting.to_yaml(), RunDir::create(&dir, &setting, k as u64))
                })
            })
            .collect();
        let outcomes: Vec<_> = handles
            .into_iter()
            .map(|h| h.join().expect("thread"))
            .collect();
        let mut winners = Vec::new();
        for (yaml, outcome) in outcomes {
            match outcome {
                Ok(run) => winners.push((yaml, run)),
                Err(RunDirError::Exists { path }) => assert_eq!(path, dir),
                Err(e) => panic!("round {round}: {e}"),
            }
        }
        assert_eq!(
            winners.len(),
            1,
            "round {round}: {} runs claimed it",
            winners.len()
        );
        let (yaml, run) = winners.pop().expect("one");
        drop(run);
        let config = std::fs::read_to_string(dir.join("config.yaml")).expect("config.yaml");
        assert_eq!(
            config, yaml,
            "round {round}: config.yaml is not the winner's"
        );
        let metrics = std::fs::read_to_string(dir.join("metrics.csv")).expect("metrics.csv");
        assert_eq!(metrics.lines().count(), 1, "round {round}: one header line");
    }
    std::fs::remove_dir_all(&base).expect("clean up");
}
