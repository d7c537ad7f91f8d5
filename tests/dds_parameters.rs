//! The nodes' parameters are declared and reachable through the standard ROS 2 parameter
//! services: a tool sets the update node's epsilon mid-run with `rcl_interfaces/SetParameters`
//! (what `ros2 param set /sprl/update epsilon 0.3` sends), the change takes effect at the next
//! iteration and is published in the summaries; values the setting refuses, and parameters
//! fixed for the run, are refused with a reason.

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
    graph.standard(&run_args(run_id, overrides), 1, &[]);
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

    let timeout = Duration::from_secs(20);
    let results = tool
        .set_remote_parameters(
            "/sprl/update",
            vec![("epsilon".into(), ParameterValue::Double(0.3))],
            timeout,
        )
        .expect("set_parameters answered");
    assert_eq!(results, vec![Ok(())]);
    let changed_after = seen.last().unwrap().0;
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
    graph.wait_all_ok(Duration::from_secs(60));
    let last = *seen.last().unwrap();
    assert_eq!(last, (24, 0.3), "summaries seen: {seen:?}");
    // Every update after the one running when the change arrived used the new bound.
    for (i, eps) in &seen {
        if *i > changed_after + 1 {
            assert_eq!(*eps, 0.3, "iteration {i}: {seen:?}");
        }
    }
    assert!(
        graph.log(update).contains("changed at run time"),
        "{}",
        graph.log(update)
    );
}
