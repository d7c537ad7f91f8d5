# Episodes to execute, one iteration's at a time: for each episode j its context c_j and the
# controller parameters theta_j ~ pi_i(theta | c_j) the policy node sampled for it (thesis 4.2,
# algorithm 2, "Collect Data"). The policy node publishes one batch with every episode of an
# iteration, and after an EpisodeRetry one with the episodes asked for again. The environment's
# own noise comes from (seed, iteration, episode), so a result does not depend on which node
# serves it. Environment node k of K serves the episodes with episode % K == k of their first
# request (attempt 0), and every repeated one (attempt > 0), so that the episodes of a node that
# died are served by the others.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i (0-based).
# Negative iterations pre-fill the sample buffer from the initial distributions.
int64 iteration
# The episode indices j within the iteration, ascending, each below the iteration's episode count.
uint32[] episodes
# Per episode: 0 for its first request; each repetition (after an EpisodeRetry) counts up.
uint32[] attempts
# The context dimension (2 for the gate: gate position, gate half-width).
uint32 context_dim
# The dimension of theta (14 for the gate).
uint32 theta_dim
# The contexts c_j, row-major: episodes x context_dim values (the k-th listed episode's at
# [k*context_dim, (k+1)*context_dim)).
float64[] contexts
# The controller parameters theta_j, row-major: episodes x theta_dim values.
float64[] thetas
