//! `launch_scripts/gate.sh` starts the graph as separate processes with a parameter file,
//! prints where the logs go, finishes a run with the in-process metrics, and stops every node
//! on Ctrl-C (SIGINT to the script); with `--record` its recorder has every message of the run.
//! Domains 77, 78 and 134.

#[path = "dds_support/mod.rs"]
mod support;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use support::{SMALL, assert_bag_matches, in_process, node_bin, read_bag, scratch, sprl};

fn script() -> String {
    format!("{}/launch_scripts/gate.sh", env!("CARGO_MANIFEST_DIR"))
}

fn bin_dir() -> String {
    node_bin("update").parent().unwrap().display().to_string()
}

fn alive(pid: u32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists()
}

/// Runs `gate.sh --envs 2 ARGS --out OUT -- ` with SPRL for 3 iterations to its end; returns
/// its stdout (panics with both streams if it failed).
fn small_run(args: &[&str], out: &std::path::Path) -> String {
    let output = Command::new("bash")
        .arg(script())
        .args(["--envs", "2"])
        .args(args)
        .args(["--out", &out.display().to_string(), "--"])
        .args(["-p", "update.algorithm:=sprl", "-p", "update.iterations:=3"])
        .env("SPRL_BIN_DIR", bin_dir())
        .stdin(Stdio::null())
        .output()
        .expect("gate.sh");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

#[test]
fn the_gate_script_runs_a_graph_to_the_end() {
    let expected = in_process(SMALL, 1, &scratch("launch-end-inproc").join("run"));
    let out = scratch("launch-end").join("run");
    let stdout = small_run(&["--setting", "gate-precision", "--domain", "78"], &out);
    assert!(
        stdout.contains(&format!("logs in {}", out.join("logs").display())),
        "{stdout}"
    );
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    assert_eq!(metrics, expected);
}

#[test]
fn ctrl_c_stops_every_node() {
    let out = scratch("launch-ctrl-c").join("run");
    // bash cannot trap a signal ignored when it started, and an asynchronous command of a
    // non-interactive shell (`.ci/run &` in a script) starts with SIGINT ignored: restore it.
    let mut child = Command::new("env")
        .args(["--default-signal=INT", "bash"])
        .arg(script())
        .args(["--setting", "gate-global", "--envs", "2", "--domain", "77"])
        .args(["--out", &out.display().to_string()])
        // Far more iterations than the run can reach before the SIGINT below, so that the
        // signal, not the end of the run, stops it (the 350 iterations of gate-global take
        // seconds now, and ended a CI run before its SIGINT came).
        .args(["--", "-p", "update.iterations:=1000000"])
        .env("SPRL_BIN_DIR", bin_dir())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .expect("gate.sh");
    let mut pids = Vec::new();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    for line in lines.by_ref() {
        let line = line.unwrap();
        if let Some(pid) = line.split(" pid ").nth(1) {
            pids.push(pid.trim().parse::<u32>().unwrap());
        }
        if line.contains("logs in") {
            break;
        }
    }
    assert_eq!(pids.len(), 5, "update, 2 environments, policy, curriculum");
    // Let the run get going.
    let metrics = out.join("metrics.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&metrics).map_or(0, |m| m.lines().count()) < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(pids.iter().all(|p| alive(*p)));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let start = Instant::now();
    let exit = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("gate.sh did not stop within 20 s of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(exit.code(), Some(130));
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    assert!(
        rest.iter().any(|l| l.contains("stopping the graph")),
        "{rest:?}"
    );
    for pid in pids {
        assert!(!alive(pid), "node pid {pid} survived Ctrl-C");
    }
}

#[test]
fn with_record_the_script_records_every_message_of_the_run() {
    let dir = scratch("launch-record");
    let bag = dir.join("bag");
    // The run id of `sprl train`'s run, so that the two bags can be compared byte for byte.
    small_run(
        &[
            "--domain",
            "134",
            "--record",
            bag.to_str().expect("utf-8"),
            "--run-id",
            "gate-precision-sprl-seed1",
        ],
        &dir.join("run"),
    );
    // The same run in process, recorded by `sprl train`: the recorder of the separate
    // processes, which the policy, environment and curriculum nodes waited for, has every
    // message of every topic it records.
    let reference = dir.join("reference-bag");
    let (ok, log) = sprl(&[
        "train",
        "-p",
        "update.algorithm:=sprl",
        "-p",
        "update.iterations:=3",
        "--seed",
        "1",
        "--quiet",
        "--out",
        dir.join("reference").to_str().expect("utf-8"),
        "--bag",
        reference.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{log}");
    let (want, got) = (read_bag(&reference).info, read_bag(&bag).info);
    for t in &want.topics {
        let g = got
            .topic(&t.name)
            .unwrap_or_else(|| panic!("{} is not in the bag of gate.sh --record\n{got}", t.name));
        // Requests and results are compared below, where the update node's retries (on a
        // slow machine) may have added repeats.
        if !t.name.starts_with("/sprl/episode_") {
            assert_eq!(g.message_count, t.message_count, "{}\n{got}", t.name);
        }
    }
    assert_bag_matches(&bag, &reference, false);
}
