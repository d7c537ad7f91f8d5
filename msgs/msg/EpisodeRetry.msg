# The update node asks for the episodes of an iteration it has not heard back from within its
# timeout; the policy node publishes their EpisodeRequests again and any live environment node
# serves them (duplicates are ignored).

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i (0-based).
# Negative iterations pre-fill the sample buffer from the initial distributions.
int64 iteration
# The missing episode indices, ascending.
uint32[] episodes
