//! Distances between contexts (MDPs): `d_MDP` from the lax bisimulation distance of the
//! initial states (section 3.2.4), the shortest context path under it, and the
//! policy-based measure of section 3.2.6.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::{Action, FiniteMdp, MdpError, MetricOptions, lax_bisimulation_metric};

/// `d_MDP(MDP_1, MDP_2) = E[d_LB(s0_1, s0_2)]` for deterministic initial states `s0_1`,
/// `s0_2` (section 3.2.4), with `d_LB` the lax bisimulation distance (3.9) between the
/// states of the two MDPs.
pub fn d_mdp(
    m1: &FiniteMdp,
    s0_1: usize,
    m2: &FiniteMdp,
    s0_2: usize,
    options: &MetricOptions,
) -> Result<f64, MdpError> {
    Ok(lax_bisimulation_metric(m1, m2, options)?.values[(s0_1, s0_2)])
}

/// A graph over contexts with non-negative edge costs.
#[derive(Debug, Clone, PartialEq)]
pub struct ContextGraph {
    /// `edges[i]` lists `(j, cost)`.
    pub edges: Vec<Vec<(usize, f64)>>,
}

/// A shortest path through a [`ContextGraph`].
#[derive(Debug, Clone, PartialEq)]
pub struct ContextPath {
    /// The nodes from start to end.
    pub nodes: Vec<usize>,
    /// The summed edge costs.
    pub cost: f64,
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Item {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// Dijkstra's shortest path (the thesis' reference 37) from `from` to `to`.
pub fn shortest_context_path(
    graph: &ContextGraph,
    from: usize,
    to: usize,
) -> Result<ContextPath, MdpError> {
    let n = graph.edges.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    dist[from] = 0.0;
    heap.push(Item(0.0, from));
    while let Some(Item(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        if u == to {
            break;
        }
        for &(v, w) in &graph.edges[u] {
            if d + w < dist[v] {
                dist[v] = d + w;
                prev[v] = u;
                heap.push(Item(d + w, v));
            }
        }
    }
    if dist[to].is_infinite() {
        return Err(MdpError::NoPath { from, to });
    }
    let mut nodes = vec![to];
    while *nodes.last().expect("non-empty") != from {
        nodes.push(prev[*nodes.last().expect("non-empty")]);
    }
    nodes.reverse();
    Ok(ContextPath {
        nodes,
        cost: dist[to],
    })
}

/// The policy-based measure of section 3.2.6,
/// `d~_MDP(MDP_1, MDP_2) = sum_(i=0)^N ||pi*_2(s_i) - pi*_1(s_i)||_a` along the (here
/// deterministic) trajectory `s_0 = start`, `s_(i+1) ~ p(. | s_i, pi*_2(s_i))` of `MDP_2`'s
/// optimal policy, with the action norm [`Action::distance`].
pub fn policy_distance(
    policy_1: &[usize],
    policy_2: &[usize],
    mdp_2: &FiniteMdp,
    start: usize,
    horizon: usize,
) -> f64 {
    let mut s = start;
    let mut total = 0.0;
    for _ in 0..=horizon {
        total += Action::distance(policy_2[s], policy_1[s]);
        // Deterministic transitions: follow the most likely successor.
        s = mdp_2
            .transition(s, policy_2[s])
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(s, |&(t, _)| t);
    }
    total
}
