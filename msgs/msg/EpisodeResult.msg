# What one episode produced: the return r(theta_j, c_j) and whether it succeeded (thesis ch. 5).
# Results are keyed by (run_id, iteration, episode); duplicates are ignored.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i (0-based).
# Negative iterations pre-fill the sample buffer from the initial distributions.
int64 iteration
# The episode index j within the iteration (0-based).
uint32 episode
# The episode's return r(theta_j, c_j).
float64 reward
# Whether the final state is within the success distance of the goal.
bool success
# The fully qualified name of the environment node that executed the episode (diagnostics only).
string worker
