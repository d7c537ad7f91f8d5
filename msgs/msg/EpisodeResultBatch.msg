# What episodes of one iteration produced: for each, the return r(theta_j, c_j) and whether it
# succeeded (thesis ch. 5). An environment node publishes the episodes it executed of an
# EpisodeRequestBatch in one batch, or where executing them takes long, in several (the sprl
# environment node publishes what it has every 0.2 s, so that the update node sees progress).
# Results are keyed by (run_id, iteration, episode); duplicates are ignored.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i (0-based).
# Negative iterations pre-fill the sample buffer from the initial distributions.
int64 iteration
# The episode indices j within the iteration, ascending.
uint32[] episodes
# Per episode: its return r(theta_j, c_j).
float64[] rewards
# Per episode: whether the final state is within the success distance of the goal.
bool[] successes
# The fully qualified name of the environment node that executed the episodes (diagnostics only).
string worker
