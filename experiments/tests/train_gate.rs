//! Real training through the driver on a shortened gate-precision: runs are deterministic
//! whatever the number of parallel jobs, and the trajectory figure is drawn from the final
//! policies.

mod common;

use common::temp;
use sprl_core::config::Setting;
use sprl_experiments::driver::{self, Plan};
use sprl_experiments::trainer::SettingTrainer;
use sprl_experiments::{layout, plot};

fn short_setting() -> Setting {
    let mut s = Setting::builtin("gate-precision").expect("built-in");
    s.set("update.iterations", "4").expect("valid");
    s
}

fn experiment(out: &std::path::Path, seeds: Vec<u64>, jobs: usize) {
    let trainer = SettingTrainer::new(short_setting(), 1).expect("trainer");
    let plan = Plan {
        out: out.to_path_buf(),
        algorithms: vec!["sprl".into(), "creps".into()],
        seeds,
        jobs,
    };
    let prepared = driver::prepare(plan, &trainer).expect("valid plan");
    driver::run(&prepared, &trainer, &|_| {}).expect("training succeeds");
}

#[test]
fn runs_do_not_depend_on_the_number_of_jobs_and_trajectories_are_drawn() {
    let parallel = temp("train-parallel");
    let serial = temp("train-serial");
    experiment(&parallel, vec![1, 2], 2);
    experiment(&serial, vec![2], 1);
    for alg in ["sprl", "creps"] {
        let a = std::fs::read_to_string(layout::run_dir(&parallel, alg, 2).join("metrics.csv"))
            .expect("metrics");
        let b = std::fs::read_to_string(layout::run_dir(&serial, alg, 2).join("metrics.csv"))
            .expect("metrics");
        assert_eq!(a, b, "{alg} seed 2 differs between 2 jobs and 1 job");
        assert_eq!(a.lines().count(), 1 + 4);
    }
    let out = plot::plot(&parallel).expect("plotted");
    let traj = parallel.join("figures").join("trajectories.svg");
    assert!(out.files.contains(&traj), "skipped: {:?}", out.skipped);
    let svg = std::fs::read_to_string(&traj).expect("svg");
    // gate-precision's target is narrow: one panel per algorithm, each with its
    // trajectories in the algorithm's colour.
    for i in 0..2 {
        let c = sprl_viz::series_color(i);
        let hex = format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        assert!(
            svg.matches(&hex).count() >= 12,
            "panel {i}: trajectories drawn"
        );
    }
    for d in [parallel, serial] {
        std::fs::remove_dir_all(d).ok();
    }
}
