//! The Kantorovich (Wasserstein-1, earth mover's) distance (3.8) as a transport problem,
//! solved exactly by a min-cost flow (successive shortest paths).

use super::{Distribution, MdpError};

const MASS_TOL: f64 = 1e-9;
const FLOW_EPS: f64 = 1e-15;

/// The transport linear program of (3.8):
/// `min_l sum_ij l_ij cost(i, j)` s.t. `sum_j l_ij = supply_i`, `sum_i l_ij = demand_j`,
/// `l >= 0`, solved exactly (up to rounding) as a min-cost flow from a source through the
/// supply nodes and the demand nodes to a sink, by successive shortest augmenting paths
/// (Bellman-Ford on the residual graph, which handles the negative reverse costs). Each
/// augmentation saturates a supply, a demand or a reverse edge, so it terminates after
/// finitely many steps; with `m` supplies and `k` demands one Bellman-Ford pass costs
/// `O((m + k) m k)`.
///
/// `cost[i][j]` and the masses must be non-negative and finite, and the total masses must
/// agree to 1e-9; otherwise an error is returned.
pub fn transport_cost(supply: &[f64], demand: &[f64], cost: &[Vec<f64>]) -> Result<f64, MdpError> {
    let (m, k) = (supply.len(), demand.len());
    let (ms, md): (f64, f64) = (supply.iter().sum(), demand.iter().sum());
    if (ms - md).abs() > MASS_TOL {
        return Err(MdpError::MassMismatch(ms, md));
    }
    if supply
        .iter()
        .chain(demand)
        .any(|&w| w < 0.0 || !w.is_finite())
    {
        return Err(MdpError::Shape("negative or non-finite mass".to_string()));
    }
    if cost.iter().flatten().any(|&c| c < 0.0 || !c.is_finite()) {
        return Err(MdpError::Shape(
            "negative or non-finite transport cost".to_string(),
        ));
    }
    if cost.len() != m || cost.iter().any(|row| row.len() != k) {
        return Err(MdpError::Shape(format!("cost matrix is not {m} x {k}")));
    }
    // Nodes: 0 source, 1..=m supplies, m+1..=m+k demands, m+k+1 sink.
    let n = m + k + 2;
    let sink = n - 1;
    // Edge list with residual twins at index ^ 1.
    let mut to = Vec::new();
    let mut cap = Vec::new();
    let mut cst = Vec::new();
    let mut adj = vec![Vec::new(); n];
    let mut add = |u: usize, v: usize, c: f64, w: f64, adj: &mut Vec<Vec<usize>>| {
        adj[u].push(to.len());
        to.push(v);
        cap.push(c);
        cst.push(w);
        adj[v].push(to.len());
        to.push(u);
        cap.push(0.0);
        cst.push(-w);
    };
    for (i, &s) in supply.iter().enumerate() {
        add(0, 1 + i, s, 0.0, &mut adj);
    }
    for (j, &d) in demand.iter().enumerate() {
        add(1 + m + j, sink, d, 0.0, &mut adj);
    }
    for (i, row) in cost.iter().enumerate() {
        for (j, &w) in row.iter().enumerate() {
            add(1 + i, 1 + m + j, f64::INFINITY, w, &mut adj);
        }
    }
    let mut total = 0.0;
    let mut shipped = 0.0;
    while shipped < ms - FLOW_EPS {
        // Bellman-Ford from the source over edges with residual capacity.
        let mut dist = vec![f64::INFINITY; n];
        let mut via = vec![usize::MAX; n];
        dist[0] = 0.0;
        for _ in 0..n {
            let mut changed = false;
            for u in 0..n {
                if dist[u].is_infinite() {
                    continue;
                }
                for &e in &adj[u] {
                    if cap[e] > FLOW_EPS && dist[u] + cst[e] < dist[to[e]] - 1e-15 {
                        dist[to[e]] = dist[u] + cst[e];
                        via[to[e]] = e;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        if dist[sink].is_infinite() {
            break;
        }
        // Bottleneck along the path.
        let mut bottleneck = f64::INFINITY;
        let mut v = sink;
        while v != 0 {
            let e = via[v];
            bottleneck = bottleneck.min(cap[e]);
            v = to[e ^ 1];
        }
        let mut v = sink;
        while v != 0 {
            let e = via[v];
            cap[e] -= bottleneck;
            cap[e ^ 1] += bottleneck;
            v = to[e ^ 1];
        }
        total += bottleneck * dist[sink];
        shipped += bottleneck;
    }
    Ok(total)
}

/// `T_K(d)(p, q)` of (3.8) for sparse distributions `p` over the states of one MDP and `q`
/// over those of another, with ground distance `d(s1, s2)`.
///
/// When both are point masses the only transport plan is `l(s1', s2') = 1`, so the
/// distance is `d(s1', s2')` (returned without setting up the flow problem).
pub fn kantorovich(
    p: &Distribution,
    q: &Distribution,
    d: impl Fn(usize, usize) -> f64,
) -> Result<f64, MdpError> {
    let p: Vec<&(usize, f64)> = p.iter().filter(|(_, w)| *w > 0.0).collect();
    let q: Vec<&(usize, f64)> = q.iter().filter(|(_, w)| *w > 0.0).collect();
    if let ([a], [b]) = (p.as_slice(), q.as_slice()) {
        let (&(s1, w1), &(s2, w2)) = (*a, *b);
        if (w1 - w2).abs() > MASS_TOL {
            return Err(MdpError::MassMismatch(w1, w2));
        }
        return Ok(w1 * d(s1, s2));
    }
    let supply: Vec<f64> = p.iter().map(|(_, w)| *w).collect();
    let demand: Vec<f64> = q.iter().map(|(_, w)| *w).collect();
    let cost: Vec<Vec<f64>> = p
        .iter()
        .map(|(s1, _)| q.iter().map(|(s2, _)| d(*s1, *s2)).collect())
        .collect();
    transport_cost(&supply, &demand, &cost)
}
