//! What `sprl train` records, and `sprl bag verify`: the bag holds every message of the run on
//! the graph's topics with their QoS and decodes to the run's metrics; verify recomputes every
//! update from the recorded episodes and names the first iteration whose recorded weights,
//! policy or episodes do not reproduce.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sprl_msgs::msg;
use sprl_rosbag::{BagInfo, BagWriter, BagWriterOptions, MessageTimes, MetadataState, TopicSpec};

mod bag_support;
use bag_support::{scratch, sprl};

/// A 12-iteration recorded gate-precision run in `cwd`: (bag, run directory).
fn record(cwd: &Path) -> (PathBuf, PathBuf) {
    let (ok, out, err) = sprl(
        cwd,
        &["train", "--quiet", "--iterations", "12", "--seed", "3"],
    );
    assert!(ok, "{out}{err}");
    let name = "gate-precision-sprl-seed3";
    (cwd.join("bags").join(name), cwd.join("runs").join(name))
}

/// Copies the bag at `from` to `to` message by message, letting `edit` change a message
/// (topic, CDR bytes).
fn rewrite(from: &Path, to: &Path, edit: impl FnMut(&str, &mut Vec<u8>)) {
    rewrite_with_types(from, to, |_, type_name| type_name.to_string(), edit);
}

/// [`rewrite`], with `retype` giving each topic's type name from (topic, recorded type name).
fn rewrite_with_types(
    from: &Path,
    to: &Path,
    retype: impl Fn(&str, &str) -> String,
    mut edit: impl FnMut(&str, &mut Vec<u8>),
) {
    let mut messages = Vec::new();
    let info = BagInfo::read_with_messages(from, |m| {
        messages.push((m.topic.to_string(), m.log_time, m.data.to_vec()));
    })
    .unwrap();
    let MetadataState::Present(meta) = &info.metadata else {
        panic!("no metadata");
    };
    let mut bag = BagWriter::create(
        to,
        BagWriterOptions {
            custom_data: meta.custom_data.clone().unwrap(),
            ..BagWriterOptions::default()
        },
    )
    .unwrap();
    let mut ids = BTreeMap::new();
    for t in &info.topics {
        let id = bag
            .add_topic(TopicSpec {
                name: t.name.clone(),
                type_name: retype(&t.name, &t.type_name),
                definition: t.definition.clone(),
                offered_qos_profiles: t.offered_qos_profiles.clone(),
                type_description_hash: String::new(),
            })
            .unwrap();
        ids.insert(t.name.clone(), id);
    }
    for (topic, time, mut data) in messages {
        edit(&topic, &mut data);
        let times = MessageTimes {
            log_time: time,
            publish_time: time,
        };
        bag.write(ids[&topic], times, &data).unwrap();
    }
    bag.finish().unwrap();
}

#[test]
fn the_bag_holds_every_message_and_decodes_to_the_metrics() {
    let cwd = scratch("content");
    let (bag, run) = record(&cwd);
    assert!(!bag.join(".sprl-recording").exists());
    let mut summaries = Vec::new();
    // Per iteration: the request batches and their episodes, the result batches and theirs.
    let mut requests_per_iteration: BTreeMap<i64, (usize, Vec<u32>)> = BTreeMap::new();
    let mut results_per_iteration: BTreeMap<i64, (usize, Vec<u32>)> = BTreeMap::new();
    let info = BagInfo::read_with_messages(&bag, |m| match m.topic {
        "/sprl/summary" => {
            summaries.push(sprl_msgs::decode::<msg::IterationSummary>(m.data).unwrap())
        }
        "/sprl/episode_requests" => {
            let r: msg::EpisodeRequestBatch = sprl_msgs::decode(m.data).unwrap();
            assert_eq!(r.run_id, "gate-precision-sprl-seed3");
            assert!(r.attempts.iter().all(|&a| a == 0), "{:?}", r.attempts);
            assert_eq!((r.context_dim, r.theta_dim), (2, 14));
            assert_eq!(r.contexts.len(), 2 * r.episodes.len());
            assert_eq!(r.thetas.len(), 14 * r.episodes.len());
            let seen = requests_per_iteration.entry(r.iteration).or_default();
            seen.0 += 1;
            seen.1.extend(r.episodes);
        }
        "/sprl/episode_results" => {
            let r: msg::EpisodeResultBatch = sprl_msgs::decode(m.data).unwrap();
            assert_eq!(r.run_id, "gate-precision-sprl-seed3");
            assert_eq!(r.worker, "in-process");
            assert_eq!(r.rewards.len(), r.episodes.len());
            assert_eq!(r.successes.len(), r.episodes.len());
            let seen = results_per_iteration.entry(r.iteration).or_default();
            seen.0 += 1;
            seen.1.extend(r.episodes);
        }
        _ => {}
    })
    .unwrap();
    assert!(info.is_sound(), "{:?}", info.problems);
    // gate-precision: 100 episodes per iteration, 9 pre-fill iterations (-9..-1), each
    // iteration's requests in one batch and its results in another.
    let every: Vec<u32> = (0..100).collect();
    for per_iteration in [&requests_per_iteration, &results_per_iteration] {
        assert_eq!(per_iteration.len(), 21);
        assert_eq!(per_iteration.keys().next(), Some(&-9));
        assert!(
            per_iteration
                .values()
                .all(|(batches, episodes)| *batches == 1 && *episodes == every),
            "{per_iteration:?}"
        );
    }
    let count = |topic: &str| info.topic(topic).map(|t| t.message_count);
    for (topic, n) in [
        ("/sprl/contexts", 21),
        // One batch per iteration; their 2100 episodes are counted above.
        ("/sprl/episode_requests", 21),
        ("/sprl/episode_results", 21),
        ("/sprl/weights", 12),
        ("/sprl/policy", 12),
        ("/sprl/context_distribution", 12),
        ("/sprl/summary", 12),
    ] {
        assert_eq!(count(topic), Some(n), "{topic}");
    }
    let latched = &info.topic("/sprl/policy").unwrap().offered_qos_profiles;
    assert!(latched.contains("durability: transient_local"), "{latched}");
    assert!(latched.contains("depth: 1\n"), "{latched}");
    let per_episode = &info
        .topic("/sprl/episode_results")
        .unwrap()
        .offered_qos_profiles;
    assert!(
        per_episode.contains("durability: volatile"),
        "{per_episode}"
    );
    let depth = format!("depth: {}\n", sprl_nodes::transport::EPISODE_HISTORY);
    assert!(per_episode.contains(&depth), "{per_episode}");
    // The summaries carry the metrics.csv rows (mean reward: column 4, shortest round trip).
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let rows: Vec<&str> = metrics.lines().skip(1).collect();
    assert_eq!(rows.len(), summaries.len());
    for (row, s) in rows.iter().zip(&summaries) {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells[0].parse::<i64>().unwrap(), s.iteration);
        assert_eq!(
            cells[4].parse::<f64>().unwrap().to_bits(),
            s.mean_reward.to_bits()
        );
    }
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", bag.to_str().unwrap()]);
    assert!(ok, "{out}{err}");
    assert!(
        out.contains("12 of 12 updates recomputed bit for bit"),
        "{out}"
    );
}

#[test]
fn verify_names_the_first_iteration_that_differs() {
    let cwd = scratch("tamper");
    let (bag, _) = record(&cwd);
    // A faithful copy verifies: the copying itself changes nothing.
    let copy = cwd.join("bags/copy");
    rewrite(&bag, &copy, |_, _| {});
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", "bags/copy"]);
    assert!(ok, "{out}{err}");

    // One recorded weight of iteration 5, one ulp off.
    rewrite(&bag, &cwd.join("bags/weights"), |topic, data| {
        if topic == "/sprl/weights" {
            let mut w: msg::Weights = sprl_msgs::decode(data).unwrap();
            if w.iteration == 5 {
                w.policy_weights[3] = w.policy_weights[3].next_up();
                *data = sprl_msgs::encode(&w).unwrap();
            }
        }
    });
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", "bags/weights"]);
    assert!(!ok, "{out}");
    assert!(out.contains("5 of 12 updates"), "{out}");
    assert!(
        err.contains("iteration 5: /sprl/weights field `policy_weights[3]` differs"),
        "{err}"
    );

    // One recorded reward of iteration 7: its update no longer reproduces the recorded one.
    rewrite(&bag, &cwd.join("bags/reward"), |topic, data| {
        if topic == "/sprl/episode_results" {
            let mut r: msg::EpisodeResultBatch = sprl_msgs::decode(data).unwrap();
            if r.iteration == 7 {
                let k = r.episodes.iter().position(|&e| e == 40).unwrap();
                r.rewards[k] += 1.0;
                *data = sprl_msgs::encode(&r).unwrap();
            }
        }
    });
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", "bags/reward"]);
    assert!(!ok, "{out}");
    assert!(err.contains("first difference at iteration 7:"), "{err}");

    // A pre-fill batch (iteration -4) changed: every update from iteration 0 on uses it.
    rewrite(&bag, &cwd.join("bags/prefill"), |topic, data| {
        if topic == "/sprl/episode_requests" {
            let mut r: msg::EpisodeRequestBatch = sprl_msgs::decode(data).unwrap();
            if r.iteration == -4 {
                // The first value of episode 0's theta.
                let k = r.episodes.iter().position(|&e| e == 0).unwrap();
                r.thetas[k * r.theta_dim as usize] += 1e-3;
                *data = sprl_msgs::encode(&r).unwrap();
            }
        }
    });
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", "bags/prefill"]);
    assert!(!ok, "{out}");
    assert!(err.contains("first difference at iteration 0:"), "{err}");
}

#[test]
fn verify_refuses_a_bag_of_another_run_kind() {
    let cwd = scratch("foreign");
    let (bag, _) = record(&cwd);
    let foreign = cwd.join("bags/foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    for entry in std::fs::read_dir(&bag).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "mcap") {
            std::fs::copy(&p, foreign.join("foreign_0.mcap")).unwrap();
        }
    }
    // No metadata.yaml: no setting to recompute with, and the error says what to do.
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", "bags/foreign"]);
    assert!(!ok, "{out}");
    assert!(
        err.contains("custom_data") && err.contains("recover"),
        "{err}"
    );
}

#[test]
fn verify_refuses_a_bag_of_the_per_episode_messages() {
    // Bags recorded before 2026-12-25 carry EpisodeRequest and EpisodeResult, one per
    // episode, on the episode topics.
    let cwd = scratch("per-episode");
    let (bag, _) = record(&cwd);
    let old = |topic: &str, type_name: &str| match topic {
        "/sprl/episode_requests" => "sprl_msgs/msg/EpisodeRequest".to_string(),
        "/sprl/episode_results" => "sprl_msgs/msg/EpisodeResult".to_string(),
        _ => type_name.to_string(),
    };
    rewrite_with_types(&bag, &cwd.join("bags/old"), old, |_, _| {});
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", "bags/old"]);
    assert!(!ok, "{out}");
    assert!(
        err.contains(
            "/sprl/episode_requests holds sprl_msgs/msg/EpisodeRequest, where this version of \
             sprl reads sprl_msgs/msg/EpisodeRequestBatch"
        ),
        "{err}"
    );
}

#[test]
fn a_split_bag_has_several_files_and_verifies_like_one() {
    let cwd = scratch("split");
    let (whole, _) = record(&cwd);
    let (ok, out, err) = sprl(
        &cwd,
        &[
            "train",
            "--quiet",
            "--iterations",
            "12",
            "--seed",
            "3",
            "--out",
            "runs/split",
            "--bag-split-size",
            "65536",
        ],
    );
    assert!(ok, "{out}{err}");
    let split = cwd.join("bags").join("split");
    let (a, b) = (
        BagInfo::read(&whole).unwrap(),
        BagInfo::read(&split).unwrap(),
    );
    assert_eq!(a.files.len(), 1);
    assert!(b.files.len() >= 3, "{} files", b.files.len());
    assert!(
        b.files[0].path.ends_with("split_0.mcap"),
        "{:?}",
        b.files[0].path
    );
    assert_eq!(a.message_count, b.message_count);
    for (ta, tb) in a.topics.iter().zip(&b.topics) {
        assert_eq!((&ta.name, ta.message_count), (&tb.name, tb.message_count));
    }
    let (ok, out, err) = sprl(&cwd, &["bag", "verify", split.to_str().unwrap()]);
    assert!(ok, "{out}{err}");
    let (ok, out, err) = sprl(&cwd, &["train", "--no-record", "--bag-split-size", "0"]);
    assert!(!ok && err.contains("bag-split-size"), "{out}{err}");
}
