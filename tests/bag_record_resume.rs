//! `sprl train` records its traffic to a bag; a run stopped by SIGINT finishes the bag cleanly,
//! a run killed with SIGKILL leaves its completed iterations readable, and `sprl train
//! --resume <bag>` continues either to the same metrics.csv, row for row and bit for bit, as
//! the uninterrupted run with the same seed.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const ITERATIONS: &str = "60";

mod bag_support;
use bag_support::{scratch, sprl};

fn rows(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// The uninterrupted run's metrics.csv.
fn reference(cwd: &Path) -> String {
    let (ok, out, err) = sprl(
        cwd,
        &[
            "train",
            "--quiet",
            "--iterations",
            ITERATIONS,
            "--out",
            "runs/full",
            "--no-record",
        ],
    );
    assert!(ok, "{out}{err}");
    std::fs::read_to_string(cwd.join("runs/full/metrics.csv")).unwrap()
}

/// Starts a recorded run and waits until it has completed a few iterations (but not all).
fn start_and_wait(cwd: &Path) -> Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sprl"))
        .current_dir(cwd)
        .args([
            "train",
            "--quiet",
            "--iterations",
            ITERATIONS,
            "--out",
            "runs/cut",
            "--bag",
            "bags/cut",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let metrics = cwd.join("runs/cut/metrics.csv");
    let deadline = Instant::now() + Duration::from_secs(120);
    while rows(&metrics) < 3 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be interrupted"
        );
        assert!(Instant::now() < deadline, "no iteration in 120 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{name}");
}

fn resume_and_compare(cwd: &Path, full: &str) {
    let (ok, out, err) = sprl(cwd, &["train", "--quiet", "--resume", "bags/cut"]);
    assert!(ok, "{out}{err}");
    let resumed = std::fs::read_to_string(cwd.join("runs/cut-resumed/metrics.csv")).unwrap();
    assert_eq!(resumed.lines().count(), full.lines().count());
    for (k, (a, b)) in full.lines().zip(resumed.lines()).enumerate() {
        assert_eq!(a, b, "metrics.csv line {k} differs");
    }
    assert!(cwd.join("runs/cut-resumed/summary.json").exists());
    // The resumed bag holds the whole run and recomputes.
    let (ok, out, err) = sprl(cwd, &["bag", "verify", "bags/cut-resumed"]);
    assert!(ok, "{out}{err}");
    assert!(
        out.contains(&format!("{ITERATIONS} of {ITERATIONS} updates")),
        "{out}"
    );
}

#[test]
fn sigint_finishes_the_bag_and_resume_equals_the_uninterrupted_run() {
    let cwd = scratch("sigint");
    let full = reference(&cwd);
    let child = start_and_wait(&cwd);
    signal(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "an interrupted run reports failure");
    assert!(stderr.contains("interrupted by a signal"), "{stderr}");
    assert!(stderr.contains("--resume bags/cut"), "{stderr}");
    let done = rows(&cwd.join("runs/cut/metrics.csv"));
    assert!(done < 60, "the run was interrupted after {done} iterations");
    // Finished cleanly: no recording lock, the metadata agrees with the file.
    assert!(!cwd.join("bags/cut/.sprl-recording").exists());
    let (ok, info, err) = sprl(&cwd, &["bag", "info", "bags/cut"]);
    assert!(ok, "{info}{err}");
    let (ok, verify, err) = sprl(&cwd, &["bag", "verify", "bags/cut"]);
    assert!(ok, "{verify}{err}");
    assert!(
        verify.contains(&format!("{done} of {ITERATIONS} updates")),
        "{verify} (metrics.csv has {done} rows)"
    );
    resume_and_compare(&cwd, &full);
}

#[test]
fn sigkill_keeps_completed_iterations_and_resume_equals_the_uninterrupted_run() {
    let cwd = scratch("sigkill");
    let full = reference(&cwd);
    let mut child = start_and_wait(&cwd);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        cwd.join("bags/cut/.sprl-recording").exists(),
        "a killed recorder leaves its lock"
    );
    let (ok, verify, err) = sprl(&cwd, &["bag", "verify", "bags/cut"]);
    assert!(!ok, "an unfinished bag is reported: {verify}");
    assert!(err.contains("unfinished"), "{verify}{err}");
    // Every iteration whose update was flushed is intact.
    let done = rows(&cwd.join("runs/cut/metrics.csv"));
    let checked: usize = verify
        .lines()
        .find_map(|l| l.split(" of ").next()?.parse().ok())
        .unwrap_or_else(|| panic!("{verify}"));
    assert!(
        (checked == done || checked == done + 1) && checked >= 3,
        "{checked} updates intact, metrics.csv has {done} rows"
    );
    // Resuming straight from the killed bag (no recover needed).
    resume_and_compare(&cwd, &full);
}

#[test]
fn resume_refuses_a_bag_without_a_run() {
    let cwd = scratch("nobag");
    let (ok, out, err) = sprl(&cwd, &["train", "--resume", "bags/none"]);
    assert!(!ok, "{out}");
    assert!(err.contains("bags/none"), "{err}");
    let (ok, _, err) = sprl(
        &cwd,
        &["train", "--resume", "bags/none", "--iterations", "3"],
    );
    assert!(!ok);
    assert!(err.contains("cannot be used with"), "{err}");
}

#[test]
fn sigterm_finishes_the_bag_and_a_second_run_refuses_it() {
    let cwd = scratch("sigterm");
    let child = start_and_wait(&cwd);
    signal(&child, "TERM");
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("interrupted by a signal"), "{stderr}");
    assert!(!cwd.join("bags/cut/.sprl-recording").exists());
    let (ok, verify, err) = sprl(&cwd, &["bag", "verify", "bags/cut"]);
    assert!(ok, "{verify}{err}");
    // The bag is not overwritten by another run, and nothing of that run is started.
    let (ok, _, err) = sprl(
        &cwd,
        &[
            "train",
            "--quiet",
            "--out",
            "runs/other",
            "--bag",
            "bags/cut",
        ],
    );
    assert!(!ok);
    assert!(err.contains("bags/cut already holds files"), "{err}");
    assert!(!cwd.join("runs/other").exists());
}
