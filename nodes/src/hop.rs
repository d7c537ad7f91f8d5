//! The points one iteration passes on its way round the node graph (update -> curriculum ->
//! policy -> environment nodes -> update), and the time between them.
//!
//! The nodes of [`crate::graph`] log each point with [`passed`] as a debug event under
//! [`TARGET`], carrying the iteration. A program that runs the graph in its own process
//! (`graph_bench --hops`) can collect them with one clock, and [`HopTable::of`] turns what it
//! collected into the median time of each step of an iteration: which hops, and which nodes'
//! own work, the time per iteration goes to. Without a subscriber for the target the events
//! cost a cached check each.

use std::collections::BTreeMap;
use std::time::Duration;

/// The `tracing` target of the events.
pub const TARGET: &str = "sprl_nodes::hop";

/// A point of an iteration's way round the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Hop {
    /// The update node published the policy and context distribution of the next iteration
    /// (logged with the iteration it updated; the messages carry the one after).
    UpdatePublished,
    /// The curriculum node received the context distribution.
    DistributionReceived,
    /// The curriculum node published the contexts.
    ContextsPublished,
    /// The policy node received the contexts.
    ContextsReceived,
    /// The policy node received the policy.
    PolicyReceived,
    /// The policy node published the episode requests.
    RequestsPublished,
    /// An environment node received the episode requests.
    RequestsReceived,
    /// An environment node published results.
    ResultsPublished,
    /// The update node received results.
    ResultsReceived,
    /// The update node has every result of the iteration and starts its update.
    UpdateStarted,
}

impl Hop {
    /// Every point, in the order an iteration passes them.
    pub const ALL: [Hop; 10] = [
        Hop::UpdatePublished,
        Hop::DistributionReceived,
        Hop::ContextsPublished,
        Hop::ContextsReceived,
        Hop::PolicyReceived,
        Hop::RequestsPublished,
        Hop::RequestsReceived,
        Hop::ResultsPublished,
        Hop::ResultsReceived,
        Hop::UpdateStarted,
    ];

    /// The name the event carries in its `hop` field.
    pub fn name(self) -> &'static str {
        match self {
            Hop::UpdatePublished => "update published",
            Hop::DistributionReceived => "distribution received",
            Hop::ContextsPublished => "contexts published",
            Hop::ContextsReceived => "contexts received",
            Hop::PolicyReceived => "policy received",
            Hop::RequestsPublished => "requests published",
            Hop::RequestsReceived => "requests received",
            Hop::ResultsPublished => "results published",
            Hop::ResultsReceived => "results received",
            Hop::UpdateStarted => "update started",
        }
    }

    /// The point an event's `hop` field names.
    pub fn from_name(name: &str) -> Option<Hop> {
        Hop::ALL.into_iter().find(|h| h.name() == name)
    }
}

/// Logs that `iteration` passed `hop` (a debug event under [`TARGET`]).
pub fn passed(hop: Hop, iteration: i64) {
    tracing::debug!(target: TARGET, hop = hop.name(), iteration);
}

/// One step of an iteration: from the `from` point to the `to` point, each taken as the first
/// or the last time the iteration passed it (several environment nodes pass the same points).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// What the step is, as printed.
    pub label: &'static str,
    /// Where it starts; `true`: in the iteration before.
    pub from: (Hop, Pass, bool),
    /// Where it ends.
    pub to: (Hop, Pass),
}

/// Which of the times an iteration passed a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    /// The first.
    First,
    /// The last.
    Last,
}

/// The steps of an iteration, in order: the graph's four hops and each node's own work. The
/// policy node waits for the later of the contexts and the policy, so both hops to it are
/// listed, and its own work starts at the later one (here: the contexts, which come the
/// longer way).
pub const STEPS: [Step; 11] = [
    Step {
        label: "hop update -> curriculum (distribution)",
        from: (Hop::UpdatePublished, Pass::First, true),
        to: (Hop::DistributionReceived, Pass::First),
    },
    Step {
        label: "curriculum: sample contexts",
        from: (Hop::DistributionReceived, Pass::First, false),
        to: (Hop::ContextsPublished, Pass::First),
    },
    Step {
        label: "hop curriculum -> policy (contexts)",
        from: (Hop::ContextsPublished, Pass::First, false),
        to: (Hop::ContextsReceived, Pass::First),
    },
    Step {
        label: "hop update -> policy (policy)",
        from: (Hop::UpdatePublished, Pass::First, true),
        to: (Hop::PolicyReceived, Pass::First),
    },
    Step {
        label: "policy: sample thetas",
        from: (Hop::ContextsReceived, Pass::First, false),
        to: (Hop::RequestsPublished, Pass::First),
    },
    Step {
        label: "hop policy -> first environment node",
        from: (Hop::RequestsPublished, Pass::First, false),
        to: (Hop::RequestsReceived, Pass::First),
    },
    Step {
        label: "hop policy -> last environment node",
        from: (Hop::RequestsPublished, Pass::First, false),
        to: (Hop::RequestsReceived, Pass::Last),
    },
    Step {
        label: "environment nodes: episodes",
        from: (Hop::RequestsReceived, Pass::First, false),
        to: (Hop::ResultsPublished, Pass::Last),
    },
    Step {
        label: "hop last results -> update",
        from: (Hop::ResultsPublished, Pass::Last, false),
        to: (Hop::ResultsReceived, Pass::Last),
    },
    Step {
        label: "update: results to update start",
        from: (Hop::ResultsReceived, Pass::Last, false),
        to: (Hop::UpdateStarted, Pass::First),
    },
    Step {
        label: "update: the update",
        from: (Hop::UpdateStarted, Pass::First, false),
        to: (Hop::UpdatePublished, Pass::First),
    },
];

/// A whole iteration: from the update before to its own.
const WHOLE: Step = Step {
    label: "whole iteration",
    from: (Hop::UpdatePublished, Pass::First, true),
    to: (Hop::UpdatePublished, Pass::First),
};

/// The median duration of each of [`STEPS`] and of a whole iteration (update published to
/// update published), over the iterations that passed every point.
#[derive(Debug, Clone, PartialEq)]
pub struct HopTable {
    /// Per step of [`STEPS`], in its order: the median.
    pub steps: Vec<(&'static str, Duration)>,
    /// The median of a whole iteration.
    pub iteration: Duration,
    /// How many iterations the medians are over.
    pub iterations: usize,
}

impl HopTable {
    /// The table of `events`: (point, iteration, time since any fixed instant). `None` when no
    /// iteration after the first passed every point.
    pub fn of(events: &[(Hop, i64, Duration)]) -> Option<HopTable> {
        let mut at: BTreeMap<(Hop, i64), (Duration, Duration)> = BTreeMap::new();
        for &(hop, iteration, t) in events {
            at.entry((hop, iteration))
                .and_modify(|(first, last)| {
                    *first = (*first).min(t);
                    *last = (*last).max(t);
                })
                .or_insert((t, t));
        }
        let time = |hop: Hop, pass: Pass, iteration: i64| {
            at.get(&(hop, iteration)).map(|&(first, last)| match pass {
                Pass::First => first,
                Pass::Last => last,
            })
        };
        let first = at.keys().map(|k| k.1).min()?;
        let last = at.keys().map(|k| k.1).max()?;
        // the steps, then the whole iteration, for each iteration that passed every point
        let mut spans: Vec<Vec<Duration>> = vec![Vec::new(); STEPS.len() + 1];
        for i in first + 1..=last {
            let of_i: Option<Vec<Duration>> = STEPS
                .iter()
                .chain([&WHOLE])
                .map(|s| {
                    let (hop, pass, before) = s.from;
                    let from = time(hop, pass, if before { i - 1 } else { i })?;
                    let to = time(s.to.0, s.to.1, i)?;
                    Some(to.saturating_sub(from))
                })
                .collect();
            for (v, d) in spans.iter_mut().zip(of_i.into_iter().flatten()) {
                v.push(d);
            }
        }
        let mut whole = spans.pop()?;
        if whole.is_empty() {
            return None;
        }
        Some(HopTable {
            steps: STEPS
                .iter()
                .zip(&mut spans)
                .map(|(s, v)| (s.label, median(v)))
                .collect(),
            iterations: whole.len(),
            iteration: median(&mut whole),
        })
    }
}

/// The median (the lower middle one of an even count).
fn median(v: &mut [Duration]) -> Duration {
    v.sort_unstable();
    v[(v.len() - 1) / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn us(n: u64) -> Duration {
        Duration::from_micros(n)
    }

    /// One iteration's points at `t0` plus the offsets, two environment nodes.
    fn iteration(i: i64, t0: u64, events: &mut Vec<(Hop, i64, Duration)>) {
        let at = |d: u64| us(t0 + d);
        events.extend([
            (Hop::DistributionReceived, i, at(200)),
            (Hop::ContextsPublished, i, at(250)),
            (Hop::PolicyReceived, i, at(210)),
            (Hop::ContextsReceived, i, at(400)),
            (Hop::RequestsPublished, i, at(500)),
            (Hop::RequestsReceived, i, at(900)),
            (Hop::RequestsReceived, i, at(700)),
            (Hop::ResultsPublished, i, at(1000)),
            (Hop::ResultsPublished, i, at(1100)),
            (Hop::ResultsReceived, i, at(1150)),
            (Hop::ResultsReceived, i, at(1300)),
            (Hop::UpdateStarted, i, at(1350)),
            (Hop::UpdatePublished, i, at(3000)),
        ]);
    }

    #[test]
    fn each_step_is_timed_from_its_first_or_last_point() {
        let mut events = vec![(Hop::UpdatePublished, 0, us(0))];
        iteration(1, 0, &mut events);
        iteration(2, 3000, &mut events);
        let table = HopTable::of(&events).expect("two whole iterations");
        assert_eq!(table.iterations, 2);
        assert_eq!(table.iteration, us(3000));
        let expected = [200, 50, 150, 210, 100, 200, 400, 400, 200, 50, 1650];
        let got: Vec<u64> = table
            .steps
            .iter()
            .map(|(_, d)| d.as_micros() as u64)
            .collect();
        assert_eq!(got, expected);
        // The steps of one iteration add up to it along the contexts' way.
        let along: u64 = [0, 1, 2, 4, 5, 7, 8, 9, 10]
            .iter()
            .map(|&k| expected[k])
            .sum();
        assert_eq!(along, 3000);
    }

    #[test]
    fn an_iteration_that_missed_a_point_is_left_out() {
        let mut events = vec![(Hop::UpdatePublished, 0, us(0))];
        iteration(1, 0, &mut events);
        iteration(2, 3000, &mut events);
        events.retain(|e| !(e.0 == Hop::ContextsReceived && e.1 == 2));
        let table = HopTable::of(&events).expect("one whole iteration");
        assert_eq!(table.iterations, 1);
        assert!(HopTable::of(&[(Hop::UpdatePublished, 0, us(0))]).is_none());
    }

    #[test]
    fn names_go_both_ways() {
        for h in Hop::ALL {
            assert_eq!(Hop::from_name(h.name()), Some(h));
        }
        assert_eq!(Hop::from_name("nothing"), None);
    }
}
