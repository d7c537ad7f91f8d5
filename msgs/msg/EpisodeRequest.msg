# One episode to execute: the context c_j and the controller parameters theta_j ~ pi_i(theta | c_j)
# the policy node sampled for it. Any environment node may serve it; the environment's own noise
# comes from (seed, iteration, episode), so the result does not depend on which node serves it.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i (0-based).
uint32 iteration
# The episode index j within the iteration (0-based, below the iteration's episode count).
uint32 episode
# The context c_j (context dim values).
float64[] context
# The controller parameters theta_j (theta dim values; 14 for the gate).
float64[] theta
