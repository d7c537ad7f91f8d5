//! Resuming an experiment: finished seeds are skipped, interrupted ones are trained again,
//! and the summary equals that of an uninterrupted experiment; bad input is refused before
//! anything is written.

mod common;

use std::path::Path;

use common::{FakeTrainer, plan, run, temp};
use sprl_core::config::Algorithm;
use sprl_experiments::driver::{self, Trainer};
use sprl_experiments::error::RunFailure;
use sprl_experiments::summary::Summary;
use sprl_experiments::{ExperimentError, layout};

#[test]
fn resume_skips_finished_seeds_and_gives_the_same_summary() {
    // Uninterrupted: 4 seeds of both algorithms on 3 threads.
    let full = temp("full");
    let t_full = FakeTrainer::new("gate-precision");
    run(&full, 1..=4, 3, &t_full);
    assert_eq!(t_full.calls().len(), 8);
    let reference = Summary::of_experiment(&full).expect("summary").to_csv();

    // Interrupted: 2 seeds first, then seed 3 of sprl left unfinished, then all 4.
    let resumed = temp("resumed");
    let t1 = FakeTrainer::new("gate-precision");
    run(&resumed, 1..=2, 1, &t1);
    let partial = layout::run_dir(&resumed, "sprl", 3);
    std::fs::create_dir_all(&partial).unwrap();
    std::fs::write(partial.join("metrics.csv"), "iteration,alpha\n0,0\n").unwrap();
    let t2 = FakeTrainer::new("gate-precision");
    let restarted = run(&resumed, 1..=4, 2, &t2);
    assert_eq!(
        t2.calls(),
        vec![
            ("creps".to_string(), 3),
            ("creps".to_string(), 4),
            ("sprl".to_string(), 3),
            ("sprl".to_string(), 4)
        ],
        "only the unfinished seeds are trained"
    );
    assert_eq!(
        restarted,
        vec![partial.clone()],
        "the interrupted run is reported"
    );
    let again = Summary::of_experiment(&resumed).expect("summary").to_csv();
    assert_eq!(again, reference);

    // A third call has nothing to do.
    let t3 = FakeTrainer::new("gate-precision");
    let prepared = driver::prepare(plan(&resumed, 1..=4, 2), &t3).unwrap();
    assert!(prepared.jobs.is_empty());
    assert_eq!(prepared.skipped.len(), 8);
    let manifest = driver::read_manifest(&resumed).unwrap();
    assert_eq!(manifest.seeds, vec![1, 2, 3, 4]);
    assert_eq!(manifest.setting, "gate-precision");

    for d in [full, resumed] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn bad_input_is_refused_before_any_work() {
    let t = FakeTrainer::new("gate-precision");
    let out = temp("bad");
    let mut p = plan(&out, 1..=2, 1);
    p.algorithms = vec!["sprl".into(), "ppo".into()];
    let e = driver::prepare(p, &t).unwrap_err();
    assert!(e.to_string().contains("unknown algorithm \"ppo\""), "{e}");

    let mut p = plan(&out, 1..=1, 1);
    p.seeds.clear();
    let e = driver::prepare(p, &t).unwrap_err();
    assert!(e.to_string().contains("--seeds"), "{e}");

    let mut p = plan(&out, 1..=2, 1);
    p.algorithms = vec!["sprl".into(), "sprl".into()];
    assert!(driver::prepare(p, &t).is_err());
    assert!(!out.exists(), "nothing written for refused plans");
    assert!(t.calls().is_empty());

    // Another setting's results.
    run(&out, 1..=1, 1, &t);
    let other = FakeTrainer::new("gate-global");
    let e = driver::prepare(plan(&out, 1..=1, 1), &other).unwrap_err();
    assert!(matches!(e, ExperimentError::Conflict { .. }), "{e}");
    assert!(e.to_string().contains("gate-global"), "{e}");

    // Same name, different parameters.
    let mut changed = FakeTrainer::new("gate-precision");
    changed.text = "name: gate-precision\nepsilon: 0.3\n".into();
    let e = driver::prepare(plan(&out, 1..=1, 1), &changed).unwrap_err();
    assert!(e.to_string().contains("different parameters"), "{e}");

    // A directory with unrelated files.
    let stranger = temp("stranger");
    std::fs::create_dir_all(&stranger).unwrap();
    std::fs::write(stranger.join("notes.txt"), "mine").unwrap();
    let e = driver::prepare(plan(&stranger, 1..=1, 1), &t).unwrap_err();
    assert!(e.to_string().contains("refusing"), "{e}");
    assert_eq!(
        std::fs::read_to_string(stranger.join("notes.txt")).unwrap(),
        "mine"
    );

    for d in [out, stranger] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn a_failing_run_is_reported_not_marked_finished_and_does_not_stop_the_others() {
    struct Failing(FakeTrainer);
    impl Trainer for Failing {
        fn setting_name(&self) -> &str {
            self.0.setting_name()
        }
        fn setting_text(&self) -> &str {
            self.0.setting_text()
        }
        fn algorithms(&self) -> Vec<Algorithm> {
            self.0.algorithms()
        }
        fn iterations(&self, a: Algorithm) -> usize {
            self.0.iterations(a)
        }
        fn train(
            &self,
            a: Algorithm,
            seed: u64,
            dir: &Path,
            f: &mut dyn FnMut(usize),
        ) -> Result<(), RunFailure> {
            if seed == 2 {
                std::fs::create_dir_all(dir).unwrap();
                panic!("diverged at seed 2");
            }
            self.0.train(a, seed, dir, f)
        }
    }
    let out = temp("failing");
    let t = Failing(FakeTrainer::new("gate-precision"));
    let prepared = driver::prepare(plan(&out, 1..=2, 1), &t).unwrap();
    let e = driver::run(&prepared, &t, &|_| {}).unwrap_err();
    assert!(e.to_string().contains("diverged at seed 2"), "{e}");
    assert!(!layout::is_finished(&layout::run_dir(&out, "sprl", 2)));
    assert!(layout::is_finished(&layout::run_dir(&out, "sprl", 1)));
    // The other runs were still attempted.
    assert!(layout::is_finished(&layout::run_dir(&out, "creps", 1)));
    assert!(!layout::is_finished(&layout::run_dir(&out, "creps", 2)));
    std::fs::remove_dir_all(out).ok();
}
