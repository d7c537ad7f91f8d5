# One episode to execute: the context c_j and the controller parameters theta_j ~ pi_i(theta | c_j)
# the policy node sampled for it. The environment's own noise comes from (seed, iteration,
# episode), so the result does not depend on which node serves it. Environment node k of K
# serves the first requests of the episodes with episode % K == k, and every repeated request
# (attempt > 0), so that the episodes of a node that died are served by the others.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i (0-based).
# Negative iterations pre-fill the sample buffer from the initial distributions.
int64 iteration
# The episode index j within the iteration (0-based, below the iteration's episode count).
uint32 episode
# The context c_j (context dim values).
float64[] context
# The controller parameters theta_j (theta dim values; 14 for the gate).
float64[] theta
# 0 for the first request of the episode; each repetition (after an EpisodeRetry) counts up.
uint32 attempt
