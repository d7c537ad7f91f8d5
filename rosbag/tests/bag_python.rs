//! Readers no one here wrote: the Python `mcap` + `mcap-ros2-support` libraries and `rosbags`
//! open the demo bags (plain, split, recovered after an abandoned writer) and check counts,
//! times and decoded field values (tests/python/bag_check.py).
//!
//! Needs a Python with .ci/python-requirements-bag.txt installed, given as SPRL_BAG_PYTHON;
//! ignored by a plain `cargo test`, run by CI with
//! `SPRL_BAG_PYTHON=<venv>/bin/python cargo test -p sprl-rosbag --test bag_python -- --ignored`.

mod common;

use std::process::Command;

#[test]
#[ignore = "needs SPRL_BAG_PYTHON (a Python with .ci/python-requirements-bag.txt)"]
fn python_readers_decode_the_demo_bags() {
    let python = std::env::var("SPRL_BAG_PYTHON")
        .expect("set SPRL_BAG_PYTHON to a Python with .ci/python-requirements-bag.txt");
    let out = common::scratch("python");
    common::write_demo_bags(&out).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/python/bag_check.py");
    let run = Command::new(&python)
        .arg(script)
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success(),
        "{python} {script} failed:\n{stdout}\n{stderr}"
    );
    let last = stdout.lines().last().unwrap_or_default();
    let passed: u64 = last
        .strip_suffix(" passed, 0 failed")
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("unexpected summary {last:?}"));
    assert!(passed > 1000, "{last}");
}
