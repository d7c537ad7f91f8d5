//! Wall time per iteration of one training run in process (`sprl_core::runner`) and over DDS
//! inside one process (`sprl_nodes::local_graph`) with 1 and 3 environment nodes, and the
//! episode throughput over DDS. A benchmark that prints figures, not a timed test.
//!
//! ```text
//! cargo run --release -p sprl-nodes --example graph_bench -- [--setting NAME]
//!     [--iterations N] [--reps R] [--seed S] [--domain D] [--threads] [--hops]
//! ```
//!
//! Defaults: gate-precision, the setting's own iteration count, 3 repetitions, seed 1, the
//! domain of `ROS_DOMAIN_ID`. Every repetition runs the three modes in the same order, each
//! the same seeded run, so what runs is the same every time; every DDS run's metrics must be
//! bit-identical to the in-process run's or the bench stops. Per mode it prints the median
//! (min to max) over repetitions of:
//! - the run time per iteration: the update node's own run time (`summary.json`, from its
//!   start to its last update, so without the 1 s linger at the end) for DDS, the runner's
//!   for in-process, divided by the number of updates;
//! - over DDS, the ratio of that run time to the in-process run's of the same repetition
//!   (the machine's speed drifts between repetitions more than within one);
//! - the whole wall time of the run, start-up and shut-down included;
//! - over DDS, episodes per second: the requests and results of every episode (the pre-fill
//!   iterations' too; repeated requests, rare, not counted), which travel in one request batch
//!   per iteration and one result batch per iteration and environment node, over the update
//!   node's run time.
//!
//! With them go the machine's cores, CPU model and load average (`/proc/loadavg`) before and
//! after. `--threads` adds, per DDS run, the CPU time, run-queue wait and context switches of
//! the process's threads by name (`/proc/self/task/*/schedstat`, sampled every 50 ms while the
//! run goes on, so a thread's last 50 ms before it ends are missed; start-up, discovery and
//! shut-down included), and the UDP datagrams sent on the machine meanwhile
//! (`/proc/net/snmp`, everyone's). `--hops` adds, per DDS run, the median time of each hop
//! of an iteration round the graph and of each node's own work in it
//! ([`sprl_nodes::hop`]: the nodes' debug events, collected here with one clock).

use std::error::Error;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tracing_subscriber::Layer;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;

use sprl_core::config::Setting;
use sprl_core::rundir::RunDir;
use sprl_core::runner::{self, RunOptions};
use sprl_nodes::convert::Shapes;
use sprl_nodes::hop::{self, Hop, HopTable};
use sprl_nodes::local_graph::{LocalGraph, LocalGraphOptions, SettingSource};

/// The bench's options.
#[derive(Debug)]
struct Options {
    setting: String,
    iterations: Option<usize>,
    reps: usize,
    seed: u64,
    domain: Option<u16>,
    threads: bool,
    hops: bool,
}

const USAGE: &str = "graph_bench [--setting NAME] [--iterations N] [--reps R] [--seed S] [--domain D] [--threads] [--hops]";

fn parse_args() -> Result<Options, Box<dyn Error>> {
    let mut o = Options {
        setting: "gate-precision".into(),
        iterations: None,
        reps: 3,
        seed: 1,
        domain: None,
        threads: false,
        hops: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| format!("{flag} needs a value; usage: {USAGE}"))
        };
        match flag.as_str() {
            "--setting" => o.setting = value()?,
            "--iterations" => o.iterations = Some(parse_number(&flag, &value()?)?),
            "--reps" => o.reps = parse_number(&flag, &value()?)?,
            "--seed" => o.seed = parse_number(&flag, &value()?)?,
            "--domain" => o.domain = Some(parse_number(&flag, &value()?)?),
            "--threads" => o.threads = true,
            "--hops" => o.hops = true,
            other => return Err(format!("unknown argument `{other}`; usage: {USAGE}").into()),
        }
    }
    if o.reps == 0 {
        return Err("--reps 0: at least one repetition".into());
    }
    Ok(o)
}

fn parse_number<T: std::str::FromStr>(flag: &str, text: &str) -> Result<T, Box<dyn Error>>
where
    T::Err: std::fmt::Display,
{
    text.parse()
        .map_err(|e| format!("{flag} {text}: {e}").into())
}

/// Which way one run goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    InProcess,
    Dds { envs: usize },
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Mode::InProcess => f.write_str("in process"),
            Mode::Dds { envs } => write!(
                f,
                "DDS, {envs} env node{}",
                if *envs == 1 { "" } else { "s" }
            ),
        }
    }
}

/// What one run took.
#[derive(Debug)]
struct Timing {
    /// Seconds of the run proper (runner, or the update node's own run time).
    run: f64,
    /// Seconds from start to the last thread joined.
    wall: f64,
}

fn in_process(setting: &Setting, seed: u64, out: &Path) -> Result<Timing, Box<dyn Error>> {
    let start = Instant::now();
    let env = sprl_envs::build_environment(setting)?;
    let mut dir = RunDir::create(out, setting, seed)?;
    let run_start = Instant::now();
    runner::train(
        setting,
        Arc::clone(&env),
        RunOptions {
            seed,
            workers: 1,
            scenery: None,
        },
        &mut dir,
    )?;
    let run = run_start.elapsed().as_secs_f64();
    Ok(Timing {
        run,
        wall: start.elapsed().as_secs_f64(),
    })
}

fn over_dds(
    setting: &Setting,
    options: &Options,
    envs: usize,
    out: &Path,
) -> Result<Timing, Box<dyn Error>> {
    let start = Instant::now();
    let graph = LocalGraph::prepare(&LocalGraphOptions {
        setting: SettingSource::Builtin(options.setting.clone()),
        overrides: vec![(
            "update.iterations".into(),
            setting.update().iterations.to_string(),
        )],
        seed: options.seed,
        envs,
        out: Some(out.to_path_buf()),
        eval_workers: 1,
        domain_id: options.domain,
        run_id: None,
        resume: None,
    })?;
    if graph.setting().raw() != setting.raw() {
        return Err("the DDS nodes resolved another setting than the in-process run".into());
    }
    let summary = graph
        .run()?
        .ok_or("the update node wrote no summary.json")?;
    Ok(Timing {
        run: summary.wall_seconds,
        wall: start.elapsed().as_secs_f64(),
    })
}

/// Per thread id: name, nanoseconds on a CPU, nanoseconds waiting for one, times scheduled.
type ThreadTimes = std::collections::HashMap<String, (String, u64, u64, u64)>;

fn thread_times() -> ThreadTimes {
    let mut out = ThreadTimes::new();
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return out;
    };
    for entry in dir.flatten() {
        let path = entry.path();
        let name = std::fs::read_to_string(path.join("comm")).unwrap_or_default();
        let stat = std::fs::read_to_string(path.join("schedstat")).unwrap_or_default();
        let f: Vec<u64> = stat
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        if f.len() == 3 {
            out.insert(
                entry.file_name().to_string_lossy().into_owned(),
                (name.trim().to_string(), f[0], f[1], f[2]),
            );
        }
    }
    out
}

/// The machine's UDP datagrams sent so far (`OutDatagrams` of `/proc/net/snmp`).
fn udp_datagrams_sent() -> Option<u64> {
    let snmp = std::fs::read_to_string("/proc/net/snmp").ok()?;
    let mut udp = snmp.lines().filter(|l| l.starts_with("Udp:"));
    let names: Vec<&str> = udp.next()?.split_whitespace().collect();
    let values: Vec<&str> = udp.next()?.split_whitespace().collect();
    let i = names.iter().position(|n| *n == "OutDatagrams")?;
    values.get(i)?.parse().ok()
}

/// Samples [`thread_times`] every 50 ms while `run` goes on and prints, by thread name, what
/// the threads that ran meanwhile used, and the UDP datagrams sent.
fn with_thread_times<T>(
    label: &str,
    iterations: usize,
    run: impl FnOnce() -> Result<T, Box<dyn Error>>,
) -> Result<T, Box<dyn Error>> {
    let before = thread_times();
    let sent_before = udp_datagrams_sent();
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let sampler = {
        let done = Arc::clone(&done);
        std::thread::spawn(move || {
            let mut last = ThreadTimes::new();
            while !done.load(std::sync::atomic::Ordering::SeqCst) {
                last.extend(thread_times());
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            last.extend(thread_times());
            last
        })
    };
    let outcome = run();
    done.store(true, std::sync::atomic::Ordering::SeqCst);
    let last = sampler.join().map_err(|_| "the thread sampler panicked")?;
    let sent = udp_datagrams_sent()
        .zip(sent_before)
        .map(|(a, b)| a.saturating_sub(b));
    let mut by_name: std::collections::BTreeMap<String, (f64, f64, u64)> = Default::default();
    for (tid, (name, cpu, wait, switches)) in &last {
        if name == "graph_bench" {
            continue;
        }
        let (_, cpu0, wait0, switches0) = before.get(tid).cloned().unwrap_or_default();
        let e = by_name.entry(name.clone()).or_default();
        e.0 += cpu.saturating_sub(cpu0) as f64 / 1e9;
        e.1 += wait.saturating_sub(wait0) as f64 / 1e9;
        e.2 += switches.saturating_sub(switches0);
    }
    eprintln!("  {label}: threads by name: CPU s, run-queue wait s, times scheduled");
    for (name, (cpu, wait, switches)) in by_name.iter().filter(|(_, v)| v.0 >= 0.005) {
        eprintln!("    {name:<18} {cpu:7.3} {wait:7.3} {switches:8}");
    }
    match sent {
        Some(n) => eprintln!(
            "  {label}: {n} UDP datagrams sent on the machine ({:.0} per iteration)",
            n as f64 / iterations as f64
        ),
        None => eprintln!("  {label}: UDP datagrams unknown (/proc/net/snmp)"),
    }
    outcome
}

/// The hop events of the node graph ([`sprl_nodes::hop`]), timed with one clock as they are
/// logged.
#[derive(Clone)]
struct HopRecorder {
    start: Instant,
    events: Arc<Mutex<Vec<(Hop, i64, Duration)>>>,
}

impl HopRecorder {
    /// What was collected since the last take.
    fn take(&self) -> Vec<(Hop, i64, Duration)> {
        std::mem::take(&mut *self.events.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for HopRecorder {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        let t = self.start.elapsed();
        let mut fields = HopFields::default();
        event.record(&mut fields);
        if let (Some(hop), Some(iteration)) = (fields.hop, fields.iteration) {
            self.events
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((hop, iteration, t));
        }
    }
}

/// The two fields of a hop event.
#[derive(Default)]
struct HopFields {
    hop: Option<Hop>,
    iteration: Option<i64>,
}

impl tracing::field::Visit for HopFields {
    fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
        if field.name() == "hop" {
            self.hop = Hop::from_name(value);
        }
    }

    fn record_i64(&mut self, field: &tracing::field::Field, value: i64) {
        if field.name() == "iteration" {
            self.iteration = Some(value);
        }
    }

    fn record_debug(&mut self, _: &tracing::field::Field, _: &dyn std::fmt::Debug) {}
}

/// Prints the hop table of one DDS run.
fn print_hops(label: &str, events: &[(Hop, i64, Duration)]) {
    let Some(table) = HopTable::of(events) else {
        eprintln!("  {label}: no iteration passed every point of the graph");
        return;
    };
    eprintln!(
        "  {label}: median us per iteration step, over {} iterations",
        table.iterations
    );
    for (step, d) in &table.steps {
        eprintln!("    {step:<42} {:7}", d.as_micros());
    }
    eprintln!(
        "    {:<42} {:7}",
        "whole iteration",
        table.iteration.as_micros()
    );
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|t| t.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|e| format!("unknown (/proc/loadavg: {e})"))
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// Median, min and max.
fn spread(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let median = if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    };
    (median, s[0], s[n - 1])
}

fn main() -> Result<(), Box<dyn Error>> {
    let options = parse_args()?;
    // Warnings (retries, discovery) are shown; rustdds' errors about entities it removes after
    // their participant during node shut-down are not.
    let log = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
                tracing_subscriber::EnvFilter::new(
                    "warn,ros2_client::distributions=error,rustdds::dds::pubsub=off",
                )
            }),
        );
    let hops = options.hops.then(|| HopRecorder {
        start: Instant::now(),
        events: Arc::default(),
    });
    tracing_subscriber::registry()
        .with(log)
        .with(hops.clone().map(|h| {
            h.with_filter(
                tracing_subscriber::filter::Targets::new()
                    .with_target(hop::TARGET, tracing::Level::DEBUG),
            )
        }))
        .init();
    let mut setting = Setting::builtin(&options.setting)?;
    if let Some(n) = options.iterations {
        setting.set("update.iterations", &n.to_string())?;
    }
    let shapes = Shapes::of(&setting);
    let updates = setting.update().iterations;
    let all_iterations = (shapes.iterations.end - shapes.iterations.start) as usize;
    let messages = 2 * shapes.episodes * all_iterations;

    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let load_before = load_average();
    println!(
        "graph_bench: {} {} seed {}, {updates} updates (+{} pre-fill iterations) x {} episodes, {} repetitions",
        setting.name(),
        setting.update().algorithm,
        options.seed,
        all_iterations - updates,
        shapes.episodes,
        options.reps
    );
    println!(
        "machine: {cores} cores ({}), load average before {load_before}",
        cpu_model()
    );

    let scratch: PathBuf =
        std::env::temp_dir().join(format!("sprl-graph-bench-{}", std::process::id()));
    let modes = [
        Mode::InProcess,
        Mode::Dds { envs: 1 },
        Mode::Dds { envs: 3 },
    ];
    let mut timings: Vec<Vec<Timing>> = modes.iter().map(|_| Vec::new()).collect();
    let outcome = (|| -> Result<(), Box<dyn Error>> {
        for rep in 0..options.reps {
            let reference = scratch.join(format!("rep{rep}-inprocess"));
            for (m, mode) in modes.iter().enumerate() {
                let out = match mode {
                    Mode::InProcess => reference.clone(),
                    Mode::Dds { envs } => scratch.join(format!("rep{rep}-dds{envs}")),
                };
                let t = match *mode {
                    Mode::InProcess => in_process(&setting, options.seed, &out)?,
                    Mode::Dds { envs } if options.threads => {
                        with_thread_times(&format!("rep {rep} {mode}"), all_iterations, || {
                            over_dds(&setting, &options, envs, &out)
                        })?
                    }
                    Mode::Dds { envs } => over_dds(&setting, &options, envs, &out)?,
                };
                if let (Some(h), Mode::Dds { .. }) = (&hops, mode) {
                    print_hops(&format!("rep {rep} {mode}"), &h.take());
                }
                if *mode != Mode::InProcess {
                    let same = std::fs::read(out.join("metrics.csv"))?
                        == std::fs::read(reference.join("metrics.csv"))?;
                    if !same {
                        return Err(format!(
                            "rep {rep}, {mode}: metrics.csv differs from the in-process run's \
                             ({} vs {})",
                            out.display(),
                            reference.display()
                        )
                        .into());
                    }
                }
                eprintln!(
                    "rep {rep} {mode}: {:.3} s run, {:.3} s wall, load {}",
                    t.run,
                    t.wall,
                    load_average()
                );
                timings[m].push(t);
            }
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&scratch);
    outcome?;

    println!("every DDS run's metrics.csv was bit-identical to the in-process run's");
    println!(
        "{:<22} {:>24} {:>24} {:>24} {:>30}",
        "mode", "ms per iteration", "ratio to in process", "wall s per run", "episodes per s"
    );
    for (mode, ts) in modes.iter().zip(&timings) {
        let ratio = match mode {
            Mode::InProcess => "-".to_string(),
            Mode::Dds { .. } => {
                let r: Vec<f64> = ts
                    .iter()
                    .zip(&timings[0])
                    .map(|(t, reference)| t.run / reference.run)
                    .collect();
                let (rm, rlo, rhi) = spread(&r);
                format!("{rm:.2} ({rlo:.2} to {rhi:.2})")
            }
        };
        let per_iteration: Vec<f64> = ts.iter().map(|t| 1e3 * t.run / updates as f64).collect();
        let wall: Vec<f64> = ts.iter().map(|t| t.wall).collect();
        let (pm, plo, phi) = spread(&per_iteration);
        let (wm, wlo, whi) = spread(&wall);
        let throughput = match mode {
            Mode::InProcess => "-".to_string(),
            Mode::Dds { .. } => {
                let rates: Vec<f64> = ts.iter().map(|t| messages as f64 / t.run).collect();
                let (rm, rlo, rhi) = spread(&rates);
                format!("{rm:.0} ({rlo:.0} to {rhi:.0})")
            }
        };
        println!(
            "{:<22} {:>24} {:>24} {:>24} {:>30}",
            mode.to_string(),
            format!("{pm:.1} ({plo:.1} to {phi:.1})"),
            ratio,
            format!("{wm:.2} ({wlo:.2} to {whi:.2})"),
            throughput
        );
    }
    println!(
        "load average after {}; {messages} episodes per DDS run (requests and results)",
        load_average()
    );
    Ok(())
}
