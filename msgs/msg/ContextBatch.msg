# The contexts the curriculum sampled for one iteration: c_j ~ mu_i(c), j = 0 .. episodes - 1
# (thesis 4.2, algorithm 2, "Collect Data"). Published once per iteration by the curriculum node.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i these contexts are for (0-based).
# Negative iterations pre-fill the sample buffer from the initial distributions.
int64 iteration
# The dimension of one context (2 for the gate: gate position, gate half-width).
uint32 dim
# All contexts of the iteration, row-major: episodes x dim values (episode j at [j*dim, (j+1)*dim)).
float64[] contexts
