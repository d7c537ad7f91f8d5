//! `sprl bag play`: a bag recorded by `sprl train --iterations 5` is republished over DDS, and a
//! subscriber in this process (raw subscriptions of `sprl_nodes::transport`, which hand out the
//! received CDR bytes) receives exactly the recorded messages of the chosen topics, byte for
//! byte (plus, for a sample not sent in fragments, RTPS's zero padding to a multiple of 4) and
//! in order, with the recorded timing scaled by `--rate`; `--loop` plays it again until
//! SIGTERM; a bag split into several files streams in order; a bad `--rate` and unknown
//! `--topics` are errors. Domains 130, 131 and 133.

#[path = "bag_support/mod.rs"]
mod bag_support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use sprl_nodes::transport::{self, NodeSpec, RawSub, Transport};

const TIMEOUT: Duration = Duration::from_secs(120);

/// Records a 5-iteration run in `dir` and returns its bag directory.
fn record(dir: &Path) -> PathBuf {
    let (ok, out, err) = bag_support::sprl(dir, &["train", "--iterations", "5", "--quiet"]);
    assert!(ok, "sprl train failed:\n{out}\n{err}");
    let bag = dir.join("bags/gate-precision-sprl-seed1");
    assert!(bag.join("metadata.yaml").exists(), "{out}\n{err}");
    bag
}

/// The recorded messages of `topics`, in bag order.
fn recorded(bag: &Path, topics: &[&str]) -> BTreeMap<String, Vec<Vec<u8>>> {
    let mut by_topic: BTreeMap<String, Vec<Vec<u8>>> =
        topics.iter().map(|t| (t.to_string(), Vec::new())).collect();
    sprl_rosbag::BagInfo::read_with_messages(bag, |m| {
        if let Some(v) = by_topic.get_mut(m.topic) {
            v.push(m.data.to_vec());
        }
    })
    .expect("reading the recorded bag");
    by_topic
}

/// The episodes the result batches `messages` hold.
fn episodes_in(messages: &[Vec<u8>]) -> usize {
    messages
        .iter()
        .map(|m| {
            sprl_msgs::decode::<sprl_msgs::msg::EpisodeResultBatch>(m)
                .expect("an EpisodeResultBatch")
                .episodes
                .len()
        })
        .sum()
}

/// A node in `domain` with a raw subscription (reliable, volatile, deep history: it matches
/// every recorded profile) to each of `topics`.
fn subscriber(domain: u16, topics: &[(&str, &str)]) -> (Transport, Vec<RawSub>) {
    let mut t = Transport::new(NodeSpec {
        name: "play_check".into(),
        namespace: "/".into(),
        remaps: Vec::new(),
        domain_id: domain,
        parameters: Vec::new(),
        parameter_check: None,
    })
    .expect("joining the domain");
    let subs = topics
        .iter()
        .map(|(topic, ty)| {
            t.raw_subscription(topic, ty, &transport::per_episode_qos())
                .expect("raw subscription")
        })
        .collect();
    (t, subs)
}

fn play(bag: &Path, domain: u16, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_sprl"))
        .args(["bag", "play"])
        .arg(bag)
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("RUST_BACKTRACE", "0")
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting sprl bag play")
}

/// Drains `subs` into `got` until `done(got)` or `timeout`.
fn collect(
    subs: &[RawSub],
    got: &mut BTreeMap<String, Vec<Vec<u8>>>,
    timeout: Duration,
    mut done: impl FnMut(&BTreeMap<String, Vec<Vec<u8>>>) -> bool,
) {
    let start = Instant::now();
    while !done(got) && start.elapsed() < timeout {
        let mut busy = false;
        for s in subs {
            for r in s.drain() {
                busy = true;
                got.entry(s.topic().to_string())
                    .or_default()
                    .push(r.sample.0);
            }
        }
        if !busy {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn finish(child: Child) -> (bool, String, String) {
    let start = Instant::now();
    let mut child = child;
    loop {
        if child.try_wait().expect("try_wait").is_some() {
            break;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            panic!("sprl bag play still running after {TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `got` is the recorded message `want`, byte for byte, followed by the zero bytes RTPS pads
/// an unfragmented serialized payload with to a multiple of 4 (its sender, RustDDS, does not
/// announce them in the encapsulation options, so a receiver cannot strip them without
/// decoding). A payload too large for one DATA submessage in RustDDS's datagram budget (a
/// request batch; already a result batch of 100 episodes, 1371 bytes) comes in DATA_FRAG
/// submessages, which carry its exact length: then nothing follows.
fn assert_same_message(got: &[u8], want: &[u8], what: &str) {
    assert!(
        got.len() == want.len() || got.len() == want.len().next_multiple_of(4),
        "{what}: {} bytes received, {} recorded",
        got.len(),
        want.len()
    );
    assert_eq!(
        &got[..want.len()],
        want,
        "{what} differs from the recorded bytes"
    );
    assert!(
        got[want.len()..].iter().all(|b| *b == 0),
        "{what}: padding {:?} is not zero",
        &got[want.len()..]
    );
}

/// The numbers of the report line "published N messages in X s (P pass(es) of a Y s recording)".
fn report_times(stdout: &str) -> (f64, f64) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("published "))
        .unwrap_or_else(|| panic!("no report in {stdout}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let wall: f64 = words[4].parse().expect("wall seconds");
    let span: f64 = words[words.len() - 3].parse().expect("recorded seconds");
    (wall, span)
}

#[test]
fn the_chosen_topics_arrive_as_recorded_bytes_with_the_recorded_timing() {
    let dir = bag_support::scratch("play");
    let bag = record(&dir);
    let chosen = ["/sprl/episode_results", "/sprl/summary", "/sprl/policy"];
    let want = recorded(&bag, &chosen);
    // 14 iterations (9 pre-fill, 5 updates) of 100 episodes, one result batch each.
    assert_eq!(want["/sprl/episode_results"].len(), 14);
    assert_eq!(episodes_in(&want["/sprl/episode_results"]), 1400);
    assert_eq!(want["/sprl/summary"].len(), 5);

    let domain = 130;
    let (_node, subs) = subscriber(
        domain,
        &[
            ("/sprl/episode_results", "sprl_msgs/msg/EpisodeResultBatch"),
            ("/sprl/summary", "sprl_msgs/msg/IterationSummary"),
            ("/sprl/policy", "sprl_msgs/msg/Policy"),
            // Not chosen: nothing may arrive on it.
            (
                "/sprl/episode_requests",
                "sprl_msgs/msg/EpisodeRequestBatch",
            ),
        ],
    );
    // The summary and policy topics keep only their last sample (as recorded); played fast
    // on a loaded machine, a writer may replace one before the reader took it. At 0.1 the
    // summaries are over 100 ms apart.
    let rate = 0.1;
    let child = play(
        &bag,
        domain,
        &[
            "--topics",
            "/sprl/episode_results,summary,/sprl/policy",
            "--rate",
            &rate.to_string(),
            "--wait-for-subscribers",
            "1",
            "--wait-timeout",
            "30",
            // The writers see the subscription match before the reader accepts their data;
            // on a loaded machine (CI) 1 s was not always enough for the summary writer.
            "--delay",
            "5",
        ],
    );
    let mut got = BTreeMap::new();
    let complete = |got: &BTreeMap<String, Vec<Vec<u8>>>| {
        chosen
            .iter()
            .all(|t| got.get(*t).map_or(0, Vec::len) >= want[*t].len())
    };
    collect(&subs, &mut got, TIMEOUT, complete);
    let (ok, out, err) = finish(child);
    assert!(ok, "sprl bag play failed:\n{out}\n{err}");
    // Anything late or extra would show up now.
    collect(&subs, &mut got, Duration::from_millis(500), |_| false);
    for t in chosen {
        let got = got.get(t).map(Vec::as_slice).unwrap_or_default();
        if t == "/sprl/episode_results" {
            // Reliable with a deep history: every message, in order.
            assert_eq!(got.len(), want[t].len(), "{t}: message count\n{out}\n{err}");
            for (i, (g, w)) in got.iter().zip(&want[t]).enumerate() {
                assert_same_message(g, w, &format!("{t}: message {i}"));
            }
        } else {
            // Reliable, transient-local, keep-last 1, as recorded: a sample the writer
            // replaces before a reader took it (a repair after a lost packet during the
            // burst of episode results) is gone, as in any DDS. What arrives is recorded
            // samples in order, ending with the last one.
            let mut next = 0;
            for (i, g) in got.iter().enumerate() {
                let at = want[t][next..]
                    .iter()
                    .position(|w| {
                        g.starts_with(w)
                            && (g.len() == w.len() || g.len() == w.len().next_multiple_of(4))
                    })
                    .unwrap_or_else(|| panic!("{t}: message {i} is not a later recorded one"));
                next += at + 1;
            }
            assert_eq!(
                next,
                want[t].len(),
                "{t}: the last sample did not arrive\n{out}"
            );
            assert!(!got.is_empty(), "{t}: nothing arrived\n{out}\n{err}");
        }
    }
    assert!(
        got.get("/sprl/episode_requests").is_none_or(Vec::is_empty),
        "a topic that was not chosen was played"
    );
    let (wall, span) = report_times(&out);
    assert!(span > 0.0, "{out}");
    assert!(
        wall >= 0.95 * span / rate,
        "played in {wall} s, the recording spans {span} s at rate {rate}\n{out}"
    );
    assert!(
        wall <= span / rate + 5.0,
        "played in {wall} s, far slower than {span} s at rate {rate}\n{out}"
    );
}

#[test]
fn loop_plays_again_until_sigterm() {
    let dir = bag_support::scratch("play-loop");
    let bag = record(&dir);
    let want = recorded(&bag, &["/sprl/summary"]);
    let want = &want["/sprl/summary"];
    let domain = 131;
    let (_node, subs) = subscriber(
        domain,
        &[("/sprl/summary", "sprl_msgs/msg/IterationSummary")],
    );
    let child = play(
        &bag,
        domain,
        &[
            "--topics",
            "summary",
            "--loop",
            "--rate",
            "4",
            "--wait-for-subscribers",
            "1",
            "--wait-timeout",
            "30",
            // The writers see the subscription match before the reader accepts their data;
            // on a loaded machine (CI) 1 s was not always enough for the summary writer.
            "--delay",
            "5",
        ],
    );
    let mut got = BTreeMap::new();
    let n = 3 * want.len();
    collect(&subs, &mut got, TIMEOUT, |g| {
        g.get("/sprl/summary").map_or(0, Vec::len) >= n
    });
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill -TERM");
    assert!(status.success());
    let (ok, out, err) = finish(child);
    assert!(
        ok,
        "sprl bag play --loop did not stop cleanly:\n{out}\n{err}"
    );
    assert!(out.contains("interrupted"), "{out}");
    let got = &got["/sprl/summary"];
    assert!(
        got.len() >= n,
        "{} of {n} summaries\n{out}\n{err}",
        got.len()
    );
    for (i, g) in got.iter().enumerate() {
        assert_same_message(
            g,
            &want[i % want.len()],
            &format!("summary {i} (pass {})", i / want.len() + 1),
        );
    }
}

#[test]
fn bad_rates_and_unknown_topics_are_errors() {
    let dir = bag_support::scratch("play-errors");
    let bag = record(&dir);
    let bag_arg = bag.to_str().expect("utf-8 path");
    for rate in ["0", "-1", "NaN", "inf"] {
        let (ok, _out, err) = bag_support::sprl(&dir, &["bag", "play", bag_arg, "--rate", rate]);
        assert!(!ok, "--rate {rate} was accepted");
        assert!(err.contains("--rate"), "--rate {rate}: {err}");
    }
    let (ok, _out, err) = bag_support::sprl(
        &dir,
        &["bag", "play", bag_arg, "--topics", "policy,/sprl/nope"],
    );
    assert!(!ok, "an unknown topic was accepted");
    assert!(err.contains("/sprl/nope"), "{err}");
    for t in [
        "/sprl/contexts",
        "/sprl/episode_requests",
        "/sprl/episode_results",
        "/sprl/weights",
        "/sprl/policy",
        "/sprl/context_distribution",
        "/sprl/summary",
    ] {
        assert!(err.contains(t), "the error does not list {t}: {err}");
    }
}

#[test]
fn a_bag_split_into_files_streams_in_order() {
    let dir = bag_support::scratch("play-split");
    let (ok, out, err) = bag_support::sprl(
        &dir,
        &[
            "train",
            "--iterations",
            "3",
            "--quiet",
            "--bag-split-size",
            "40000",
        ],
    );
    assert!(ok, "sprl train failed:\n{out}\n{err}");
    let bag = dir.join("bags/gate-precision-sprl-seed1");
    let files = std::fs::read_dir(&bag)
        .expect("bag directory")
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "mcap"))
        })
        .count();
    assert!(files >= 3, "{files} files in {}", bag.display());
    let topic = "/sprl/episode_results";
    let want = recorded(&bag, &[topic]);
    let want = &want[topic];
    // 12 iterations (9 pre-fill, 3 updates) of 100 episodes, one result batch each.
    assert_eq!(want.len(), 12);
    assert_eq!(episodes_in(want), 1200);

    let domain = 133;
    let (_node, subs) = subscriber(domain, &[(topic, "sprl_msgs/msg/EpisodeResultBatch")]);
    let child = play(
        &bag,
        domain,
        &[
            "--topics",
            "episode_results",
            "--wait-for-subscribers",
            "1",
            "--wait-timeout",
            "30",
            "--delay",
            "2",
        ],
    );
    let mut got = BTreeMap::new();
    collect(&subs, &mut got, TIMEOUT, |g| {
        g.get(topic).map_or(0, Vec::len) >= want.len()
    });
    let (ok, out, err) = finish(child);
    assert!(ok, "sprl bag play failed:\n{out}\n{err}");
    // Streamed file by file: the files hold log-time order, so nothing was sorted in memory.
    assert!(err.contains("publishing"), "no info log to check:\n{err}");
    assert!(!err.contains("sorted from memory"), "{err}");
    collect(&subs, &mut got, Duration::from_millis(500), |_| false);
    let got = got.get(topic).map(Vec::as_slice).unwrap_or_default();
    assert_eq!(
        got.len(),
        want.len(),
        "{topic}: message count\n{out}\n{err}"
    );
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_same_message(g, w, &format!("{topic}: message {i}"));
    }
}
