//! A real SIGKILL: this test binary re-runs itself as a recorder, kills it with SIGKILL after
//! it reported some flushed iterations, and checks that `recover` gives back at least those
//! iterations, message for message, plus the custom data of the preliminary metadata.yaml.

mod common;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use common::*;
use sprl_rosbag::{BagInfo, BagMetadata, BagWriter, BagWriterOptions, recover};

const DIR_VAR: &str = "SPRL_BAG_KILL_DIR";

/// The recorder run as a child process by `sigkill_leaves_a_recoverable_bag`.
#[test]
#[ignore = "child process of sigkill_leaves_a_recoverable_bag"]
fn child_records_until_killed() {
    let dir = std::env::var(DIR_VAR).expect("run only by sigkill_leaves_a_recoverable_bag");
    let mut bag = BagWriter::create(
        &dir,
        BagWriterOptions {
            chunk_size: 4096,
            custom_data: BTreeMap::from([("run".to_string(), "killed".to_string())]),
            ..BagWriterOptions::default()
        },
    )
    .unwrap();
    let demo = Demo::add(&mut bag);
    for i in 0.. {
        demo.record_iteration(&mut bag, i);
        bag.flush().unwrap();
        println!("flushed {i}");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

#[test]
fn sigkill_leaves_a_recoverable_bag() {
    let dir = scratch("killed");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "child_records_until_killed",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(DIR_VAR, &dir)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let child_pid = child.id();
    let stdout = child.stdout.take().unwrap();
    let mut flushed = None;
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(i) = line.strip_prefix("flushed ") {
            let i: u32 = i.parse().unwrap();
            flushed = Some(i);
            if i >= 8 {
                break;
            }
        }
    }
    child.kill().unwrap(); // SIGKILL on Unix
    let status = child.wait().unwrap();
    assert!(!status.success());
    let flushed = flushed.expect("the child reported no flush") + 1;

    assert_eq!(
        sprl_rosbag::lock::state(&dir),
        sprl_rosbag::lock::LockState::Stale(child_pid)
    );
    let before = BagInfo::read(&dir).unwrap();
    assert!(
        before.problems.iter().any(|p| p.contains("died")),
        "{before}"
    );
    assert!(!before.files[0].complete, "{before}");
    assert!(before.check().is_err());

    recover(&dir).unwrap();
    let (info, got) = read_all(&dir);
    assert!(info.is_sound(), "{info}");
    assert!(
        got.len() >= flushed as usize * 21,
        "{} messages for {flushed} flushed iterations",
        got.len()
    );
    let want = expected_messages(flushed + 50);
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.0.as_str(), g.1, &g.2), (w.0, w.1, &w.2));
    }
    let m = BagMetadata::read(&dir).unwrap();
    assert_eq!(m.message_count, got.len() as u64);
    assert_eq!(
        sprl_rosbag::lock::state(&dir),
        sprl_rosbag::lock::LockState::Free
    );
    assert_eq!(m.custom_data.unwrap()["run"], "killed");
}
