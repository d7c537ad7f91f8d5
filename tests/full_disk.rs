//! A full disk while `sprl train` writes: a small tmpfs mounted for the test holds the run
//! directory (and the bag). The run stops with an error naming the file it could not write
//! and "No space left on device"; what was written stays readable: `metrics.csv` holds whole
//! rows only, the same rows as an unconstrained run's; the bag, once there is room again,
//! is rebuilt by `sprl bag recover` and `sprl bag verify` recomputes every update it holds.
//! `sprl bag recover` on the still-full disk fails naming its file and leaves the bag as it was.
//!
//! Mounting needs root (CI runs as root). Where `mount` is refused these tests fail, saying
//! so: they are not skipped.

mod bag_support;

use std::path::{Path, PathBuf};
use std::process::Command;

use bag_support::{scratch, sprl};

/// A tmpfs mounted on a scratch directory for the test's lifetime.
struct Tmpfs {
    dir: PathBuf,
}

impl Tmpfs {
    fn mount(name: &str, size: &str) -> Tmpfs {
        let dir = scratch(name).join("disk");
        std::fs::create_dir_all(&dir).unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .output()
            .expect("running mount");
        assert!(
            out.status.success(),
            "this test mounts a {size} tmpfs on {} to fill it, which needs root (as CI runs); \
             mount said: {}",
            dir.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
        Tmpfs { dir }
    }

    /// Gives the file system `size` of room: what deleting other files would do.
    fn resize(&self, size: &str) {
        let out = Command::new("mount")
            .args(["-o", &format!("remount,size={size}")])
            .arg(&self.dir)
            .output()
            .expect("running mount");
        assert!(
            out.status.success(),
            "remount: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.dir).status();
    }
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `metrics.csv` holds its header and whole rows only (each ending in a newline, with the
/// header's number of columns); returns the rows.
fn whole_rows(metrics: &Path) -> Vec<String> {
    let text = text(metrics);
    assert!(
        text.ends_with('\n'),
        "{} ends inside a row: {:?}",
        metrics.display(),
        &text[text.len().saturating_sub(80)..]
    );
    let mut lines = text.lines();
    let columns = lines.next().expect("a header").split(',').count();
    let rows: Vec<String> = lines.map(str::to_string).collect();
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(
            row.split(',').count(),
            columns,
            "row {i} of {}: {row}",
            metrics.display()
        );
        assert!(
            row.starts_with(&format!("{i},")),
            "row {i} of {}: {row}",
            metrics.display()
        );
    }
    rows
}

/// The metrics rows of an unconstrained run of `iterations` (same setting and seed).
fn reference_rows(cwd: &Path, iterations: &str) -> Vec<String> {
    let out = cwd.join("reference");
    let (ok, _, err) = sprl(
        cwd,
        &[
            "train",
            "--iterations",
            iterations,
            "--quiet",
            "--no-record",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(ok, "{err}");
    whole_rows(&out.join("metrics.csv"))
}

#[test]
fn a_full_disk_under_the_run_directory_keeps_whole_metrics_rows() {
    // Two pages: config.yaml takes one, metrics.csv fills the other after a dozen rows.
    let disk = Tmpfs::mount("full-disk-run", "8k");
    let cwd = disk.dir.parent().unwrap().to_path_buf();
    let out = disk.dir.join("run");
    let (ok, _, err) = sprl(
        &cwd,
        &[
            "train",
            "--iterations",
            "40",
            "--quiet",
            "--no-record",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(!ok, "the run succeeded on a full disk");
    let metrics = out.join("metrics.csv");
    assert!(
        err.contains(&metrics.display().to_string()),
        "the error does not name metrics.csv:\n{err}"
    );
    assert!(err.contains("No space left on device"), "{err}");
    let rows = whole_rows(&metrics);
    assert!(!rows.is_empty() && rows.len() < 40, "{} rows", rows.len());
    let reference = reference_rows(&cwd, "40");
    assert_eq!(
        rows[..],
        reference[..rows.len()],
        "the rows written differ from the run's"
    );
    assert!(
        !out.join("summary.json").exists(),
        "a failed run looks finished"
    );
}

#[test]
fn a_full_disk_under_the_bag_leaves_a_bag_that_recovers() {
    // The first iteration's messages (with the sample buffer's prefill) take about 230 kB,
    // each further one about 45 kB: the bag fills 400 kB within a few iterations.
    let disk = Tmpfs::mount("full-disk-bag", "400k");
    let cwd = disk.dir.parent().unwrap().to_path_buf();
    let out = disk.dir.join("run");
    let bag = disk.dir.join("bag");
    let (ok, _, err) = sprl(
        &cwd,
        &[
            "train",
            "--iterations",
            "30",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
            "--bag",
            bag.to_str().unwrap(),
        ],
    );
    assert!(!ok, "the run succeeded on a full disk");
    let file = bag.join("bag_0.mcap");
    assert!(
        err.contains(&file.display().to_string()),
        "the error does not name the bag file:\n{err}"
    );
    assert!(err.contains("No space left on device"), "{err}");
    let rows = whole_rows(&out.join("metrics.csv"));
    assert!(rows.len() < 30, "{} rows", rows.len());

    // Recovering on the full disk fails, names its file, and changes nothing.
    let before = std::fs::read(&file).unwrap();
    let (ok, _, err) = sprl(&cwd, &["bag", "recover", bag.to_str().unwrap()]);
    assert!(!ok, "recover succeeded on a full disk");
    assert!(err.contains("bag_0.mcap.recovering"), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    let mut left: Vec<String> = std::fs::read_dir(&bag)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        ["bag_0.mcap", "metadata.yaml"],
        "recover left files behind"
    );
    assert_eq!(
        std::fs::read(&file).unwrap(),
        before,
        "recover changed the bag"
    );

    // With room again, recover rebuilds the bag and verify recomputes every update it holds:
    // at least those of the metrics rows written.
    disk.resize("8m");
    let (ok, report, err) = sprl(&cwd, &["bag", "recover", bag.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(report.contains("rewritten with"), "{report}");
    let (ok, verified, err) = sprl(&cwd, &["bag", "verify", bag.to_str().unwrap()]);
    assert!(ok, "verify after recover: {verified}\n{err}");
    let recomputed: usize = verified
        .lines()
        .find_map(|l| {
            l.strip_suffix(
                " updates recomputed bit for bit (weights, policy, context distribution, summary)",
            )
        })
        .and_then(|l| l.split(" of ").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count of recomputed updates in:\n{verified}"));
    assert!(
        recomputed >= rows.len(),
        "{recomputed} updates recomputed, {} metrics rows:\n{verified}",
        rows.len()
    );
    assert!(recomputed > 0, "{verified}");
}
