//! The nodes' parameters are declared and reachable through the standard ROS 2 parameter
//! services: a tool sets the update node's epsilon mid-run with `rcl_interfaces/SetParameters`
//! (what `ros2 param set /sprl/update epsilon 0.3` sends), the change takes effect at the next
//! iteration and is published in the summaries; values the setting refuses, and parameters
//! fixed for the run, are refused with a reason. The run is held (its environment node
//! stopped) while the tool looks for the service, so that the change lands mid-run.

#[path = "dds_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use ros2_client::ParameterValue;
use sprl_nodes::transport::{self, NodeSpec, Transport};
use support::{Graph, run_args, scratch};

#[test]
fn epsilon_changes_at_run_time_through_set_parameters() {
    let overrides: &[(&str, &str)] = &[
        ("setting", "gate-global"),
        ("update.algorithm", "creps"),
        ("update.iterations", "25"),
    ];
    let domain = 79;
    let dir = scratch("parameters");
    let run_id = "parameters";
    let mut tool = Transport::new(NodeSpec {
        name: "param_tool".into(),
        namespace: "/sprl".into(),
        remaps: Vec::new(),
        domain_id: domain,
        parameters: Vec::new(),
        parameter_check: None,
    })
    .expect("tool node");
    let summaries = tool
        .subscription(&transport::SUMMARY)
        .expect("summary subscription");

    let mut graph = Graph::new(domain, &dir);
    graph.standard(
        &run_args(run_id, overrides),
        1,
        &["-p", "episode_timeout:=0.5"],
    );
    let update = 0;
    let start = Instant::now();
    let mut seen = Vec::new();
    while seen.is_empty() {
        seen.extend(
            summaries
                .drain()
                .into_iter()
                .map(|s| (s.iteration, s.epsilon)),
        );
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{}",
            graph.logs_tail(20)
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(seen[0].1, 0.25, "gate-global's epsilon before the change");
    // Hold the run while the tool looks for the service: without its environment node the
    // update node waits (and re-requests) at its current iteration.
    let environment = 1;
    graph.kill(environment);

    let timeout = Duration::from_secs(20);
    let results = tool
        .set_remote_parameters(
            "/sprl/update",
            vec![("epsilon".into(), ParameterValue::Double(0.3))],
            timeout,
        )
        .expect("set_parameters answered");
    assert_eq!(results, vec![Ok(())]);
    for (name, value) in [
        ("epsilon", ParameterValue::Double(-1.0)),
        ("seed", ParameterValue::Integer(3)),
    ] {
        let r = tool
            .set_remote_parameters("/sprl/update", vec![(name.into(), value)], timeout)
            .expect("set_parameters answered");
        assert!(
            matches!(&r[..], [Err(reason)] if reason.contains(name)),
            "{name}: {r:?}"
        );
    }

    graph.node(
        "environment",
        "environment_0",
        &run_args(run_id, overrides),
        &["-p", "worker_index:=0", "-p", "workers:=1"],
    );
    while graph.procs[update].child.try_wait().unwrap().is_none() {
        seen.extend(
            summaries
                .drain()
                .into_iter()
                .map(|s| (s.iteration, s.epsilon)),
        );
        assert!(
            start.elapsed() < Duration::from_secs(240),
            "{}",
            graph.logs_tail(20)
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    seen.extend(
        summaries
            .drain()
            .into_iter()
            .map(|s| (s.iteration, s.epsilon)),
    );
    for i in [0, 2, 3, 4] {
        let status = graph.wait(i, Duration::from_secs(60));
        assert!(
            status.success(),
            "{}: {status}\n{}",
            graph.procs[i].name,
            graph.logs_tail(20)
        );
    }
    let last = *seen.last().unwrap();
    assert_eq!(last, (24, 0.3), "summaries seen: {seen:?}");
    // One switch: the old bound up to the hold, the new one from the next update on.
    let switches = seen.windows(2).filter(|w| w[0].1 != w[1].1).count();
    assert_eq!(switches, 1, "summaries seen: {seen:?}");
    assert!(
        graph.log(update).contains("changed at run time"),
        "{}",
        graph.log(update)
    );
}
