# The sample weights of one update (thesis 4.3, algorithm 2): w_j^pi = exp(delta_j / eta_p) for
# the policy refit and w_j^mu = exp(beta(c_j) / (alpha + eta_mu)) for the context refit, one per
# sample of the update's buffer (oldest iteration first, episodes in order), normalised to sum 1.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i whose update produced these weights (0-based).
int64 iteration
# The policy weights w^pi, one per buffered sample.
float64[] policy_weights
# The context weights w^mu, one per buffered sample (empty for C-REPS).
float64[] context_weights
