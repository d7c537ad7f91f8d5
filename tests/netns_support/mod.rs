//! Simulated hosts for `tests/netns_workers.rs`: Linux network namespaces, each with one
//! `eth0` (a veth pair) on a bridge that lives in a hub namespace of its own, so that nothing
//! of a test touches the machine's own network or another test's. Host 0 is 10.77.0.1, host
//! `i` is 10.77.0.(i+1), all in 10.77.0.0/24 (every test has its own hub, so the addresses
//! repeat without meeting). DDS discovery runs on multicast over the bridge (rustdds 0.15
//! has no unicast initial peers): the bridge's multicast snooping is off, so that SPDP's
//! 239.255.0.1 reaches every port whatever IGMP has been seen; each host has a route for
//! 224.0.0.0/4 on its `eth0` (a real host's default route covers it).
//!
//! Link faults on a host's `eth0`: random loss (nftables `numgen random`), a rate limit (tc
//! `tbf`, on both ends of the veth pair, so both directions), a cut (an nftables table that
//! drops everything, removed afterwards) and the deletion of the whole namespace with every
//! process in it. Everything is torn down on drop, failures included. Needs root, `ip` with
//! `netns`, `tc` and `nft`; [`require_netns`] fails (it does not skip) without them.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The prefix of every namespace these tests create, followed by the test process id.
const PREFIX: &str = "sprlt";

fn run(program: &str, args: &[&str]) -> Result<String, String> {
    let out = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("running {program}: {e}"))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(format!(
            "`{program} {}` failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

fn must(program: &str, args: &[&str]) -> String {
    run(program, args).unwrap_or_else(|e| panic!("{e}"))
}

/// Fails the test, with what is missing, unless it runs as root with `ip netns`, `tc` and
/// `nft` available (CI runs as root; `.ci/test` installs nftables).
pub fn require_netns() {
    let uid = run("id", &["-u"]).unwrap_or_else(|e| panic!("cannot tell the user id: {e}"));
    assert_eq!(
        uid.trim(),
        "0",
        "the network-namespace tests need root (uid 0, here {}): they create namespaces, \
         veth pairs and a bridge; run them as root (CI does)",
        uid.trim()
    );
    if let Err(e) = run("ip", &["netns", "list"]) {
        panic!("the network-namespace tests need `ip netns` (iproute2): {e}");
    }
    if let Err(e) = run("tc", &["-V"]) {
        panic!("the link-fault tests need `tc` (iproute2): {e}");
    }
    if let Err(e) = run("nft", &["--version"]) {
        panic!(
            "the link-fault tests need `nft` (Debian package nftables; .ci/test installs it): {e}"
        );
    }
}

/// Deletes namespaces of earlier test processes that are gone (killed before their drop).
fn remove_stale() {
    let Ok(list) = run("ip", &["netns", "list"]) else {
        return;
    };
    for name in list.lines().filter_map(|l| l.split_whitespace().next()) {
        let Some(rest) = name.strip_prefix(PREFIX) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = run("ip", &["netns", "del", name]);
        }
    }
}

/// One simulated host: a namespace with `eth0` at `addr`.
#[derive(Debug)]
pub struct Host {
    pub ns: String,
    pub addr: String,
    /// This host's end of the veth pair in the hub namespace (a bridge port).
    port: String,
    deleted: bool,
}

/// The hosts of one test and their hub; torn down on drop.
#[derive(Debug)]
pub struct Net {
    hub: String,
    pub hosts: Vec<Host>,
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

impl Net {
    /// `hosts` namespaces on a bridge, names unique to this test process and call.
    pub fn new(tag: &str, hosts: usize) -> Net {
        require_netns();
        remove_stale();
        let base = format!(
            "{PREFIX}{}-{}{tag}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        );
        let hub = format!("{base}-hub");
        let mut net = Net {
            hub: hub.clone(),
            hosts: Vec::new(),
        };
        // From here on a panic drops `net`, which deletes what was made so far.
        must("ip", &["netns", "add", &hub]);
        must(
            "ip",
            &[
                "-n",
                &hub,
                "link",
                "add",
                "br0",
                "type",
                "bridge",
                "mcast_snooping",
                "0",
            ],
        );
        must("ip", &["-n", &hub, "link", "set", "br0", "up"]);
        for i in 0..hosts {
            let ns = format!("{base}-h{i}");
            let port = format!("p{i}");
            let addr = format!("10.77.0.{}", i + 1);
            must("ip", &["netns", "add", &ns]);
            net.hosts.push(Host {
                ns: ns.clone(),
                addr: addr.clone(),
                port: port.clone(),
                deleted: false,
            });
            must(
                "ip",
                &[
                    "-n", &hub, "link", "add", &port, "type", "veth", "peer", "name", "eth0",
                    "netns", &ns,
                ],
            );
            must(
                "ip",
                &["-n", &hub, "link", "set", &port, "master", "br0", "up"],
            );
            must(
                "ip",
                &[
                    "-n",
                    &ns,
                    "addr",
                    "add",
                    &format!("{addr}/24"),
                    "dev",
                    "eth0",
                ],
            );
            must("ip", &["-n", &ns, "link", "set", "eth0", "up"]);
            must("ip", &["-n", &ns, "link", "set", "lo", "up"]);
            // A route for multicast, as a host's default route gives: without one, rustdds's
            // sends to 239.255.0.1 that do not name an interface fail (the update node's
            // summary writer then matched 4 of 5 readers until the 10 s discovery timeout) and
            // its listeners' leave_multicast_group logs ENODEV at exit.
            must(
                "ip",
                &["-n", &ns, "route", "add", "224.0.0.0/4", "dev", "eth0"],
            );
        }
        net
    }

    /// The argument list that runs `program args` inside host `host`'s namespace through
    /// `ip netns exec` (which execs it: the child's pid is the program's).
    pub fn exec_args(&self, host: usize, program: &Path, args: &[String]) -> Vec<String> {
        let mut all = vec![
            "netns".to_string(),
            "exec".into(),
            self.hosts[host].ns.clone(),
            program.display().to_string(),
        ];
        all.extend(args.iter().cloned());
        all
    }

    fn nft(&self, host: usize, script: &str) {
        let ns = &self.hosts[host].ns;
        let mut child = Command::new("ip")
            .args(["netns", "exec", ns, "nft", "-f", "-"])
            .stdin(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("running nft");
        use std::io::Write;
        child
            .stdin
            .take()
            .expect("nft stdin")
            .write_all(script.as_bytes())
            .expect("writing the nft script");
        let out = child.wait_with_output().expect("nft");
        assert!(
            out.status.success(),
            "nft in {ns} failed: {}\n{script}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    /// Drops `percent` % of the packets host `host` sends and of those it receives, at random.
    pub fn loss(&self, host: usize, percent: u32) {
        self.nft(
            host,
            &format!(
                "table inet sprl_loss {{\n\
                 chain out {{ type filter hook output priority 0; policy accept; \
                 oifname \"eth0\" numgen random mod 100 < {percent} drop; }}\n\
                 chain in {{ type filter hook input priority 0; policy accept; \
                 iifname \"eth0\" numgen random mod 100 < {percent} drop; }}\n}}\n"
            ),
        );
    }

    /// Limits host `host`'s link to `rate` (tc syntax, e.g. `256kbit`) in both directions:
    /// a token bucket on its `eth0` and one on the hub's end of the pair.
    pub fn rate(&self, host: usize, rate: &str, burst: &str) {
        let h = &self.hosts[host];
        for (ns, dev) in [(&h.ns, "eth0"), (&self.hub, h.port.as_str())] {
            must(
                "tc",
                &[
                    "-n", ns, "qdisc", "add", "dev", dev, "root", "tbf", "rate", rate, "burst",
                    burst, "latency", "200ms",
                ],
            );
        }
    }

    /// Cuts host `host` off: everything in and out of its `eth0` is dropped (the host's
    /// interface stays up, as when a switch or cable between hosts fails).
    pub fn cut(&self, host: usize) {
        self.nft(
            host,
            "table inet sprl_cut {\n\
             chain out { type filter hook output priority -10; policy accept; oifname \"eth0\" drop; }\n\
             chain in { type filter hook input priority -10; policy accept; iifname \"eth0\" drop; }\n}\n",
        );
    }

    /// Ends the cut of [`Net::cut`].
    pub fn restore(&self, host: usize) {
        must(
            "ip",
            &[
                "netns",
                "exec",
                &self.hosts[host].ns,
                "nft",
                "delete",
                "table",
                "inet",
                "sprl_cut",
            ],
        );
    }

    /// The packet counters of host `host`'s `eth0` (received, sent), from `ip -s`.
    pub fn packets(&self, host: usize) -> (u64, u64) {
        let text = must(
            "ip",
            &["-n", &self.hosts[host].ns, "-s", "link", "show", "eth0"],
        );
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        let after = |label: &str| -> u64 {
            let i = lines
                .iter()
                .position(|l| l.starts_with(label))
                .unwrap_or_else(|| panic!("no {label} in\n{text}"));
            lines[i + 1]
                .split_whitespace()
                .nth(1)
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| panic!("no packet count after {label} in\n{text}"))
        };
        (after("RX:"), after("TX:"))
    }

    /// Deletes host `host`'s namespace, killing every process in it first (all of them
    /// started by this test); its veth pair goes with it.
    pub fn delete(&mut self, host: usize) {
        let ns = self.hosts[host].ns.clone();
        kill_all_in(&ns);
        must("ip", &["netns", "del", &ns]);
        self.hosts[host].deleted = true;
    }
}

/// SIGKILLs every process in namespace `ns` (processes this test started there).
fn kill_all_in(ns: &str) {
    if let Ok(pids) = run("ip", &["netns", "pids", ns]) {
        for pid in pids.split_whitespace() {
            let _ = run("kill", &["-KILL", pid]);
        }
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for h in self.hosts.iter().filter(|h| !h.deleted) {
            kill_all_in(&h.ns);
            if let Err(e) = run("ip", &["netns", "del", &h.ns]) {
                eprintln!("netns teardown: {e}");
            }
        }
        if let Err(e) = run("ip", &["netns", "del", &self.hub]) {
            eprintln!("netns teardown: {e}");
        }
    }
}
