//! Bench command: wall time of complete in-process training runs of a built-in setting.
//!
//! `cargo run --release -p sprl-envs --example train_bench -- gate-precision sprl 1 3`
//! runs seeds 1..=3 of gate-precision with SPRL and prints, per run, the wall time, the
//! final target success and the dual minimiser's iterations; then the median time. A fifth
//! argument overrides the number of iterations.

use std::time::Instant;

use sprl_core::bus::BusMessage;
use sprl_core::config::Setting;
use sprl_core::runner::{self, RunOptions};
use sprl_core::sink;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let setting_name = args.first().map_or("gate-precision", String::as_str);
    let algorithm = args.get(1).map_or("sprl", String::as_str);
    let first: u64 = args.get(2).map_or(Ok(1), |s| s.parse())?;
    let count: u64 = args.get(3).map_or(Ok(3), |s| s.parse())?;
    let mut setting = Setting::builtin(setting_name)?;
    setting.set("update.algorithm", algorithm)?;
    if let Some(n) = args.get(4) {
        setting.set("update.iterations", n)?;
    }
    let env = sprl_envs::build_environment(&setting)?;
    let mut times = Vec::new();
    for seed in first..first + count {
        let mut newton = 0usize; // dual minimiser iterations
        let start = Instant::now();
        let out = runner::train(
            &setting,
            env.clone(),
            RunOptions {
                seed,
                workers: 1,
                scenery: None,
            },
            &mut sink::from_fn(|m| {
                if let BusMessage::Update(u) = m {
                    newton += u.summary.dual_iterations;
                }
                Ok(())
            }),
        )?;
        let secs = start.elapsed().as_secs_f64();
        times.push(secs);
        let eval = out.last.summary.eval.expect("final evaluation");
        println!(
            "{setting_name} {algorithm} seed {seed}: {secs:.3} s, {} iterations, {newton} dual iterations, final target success {:.2} (greedy {:.2})",
            setting.update().iterations,
            eval.success,
            eval.greedy_success
        );
    }
    times.sort_by(f64::total_cmp);
    println!(
        "median wall time {:.3} s over {} runs",
        times[times.len() / 2],
        times.len()
    );
    Ok(())
}
