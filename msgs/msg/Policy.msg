# The linear-Gaussian policy pi_i(theta | c) = N(A phi(c), Sigma) the policy node samples
# iteration i from (thesis 4.1). Published by the update node after each update, for the next
# iteration; latched (transient-local, depth 1), so a late joiner sees the current one.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i this policy is sampled in (the update of iteration i - 1 produced it).
int64 iteration
# The policy features phi(c) as JSON, e.g. {"kind":"linear"} for [1, c].
string features
# The dimension of theta (rows of A; 14 for the gate).
uint32 theta_dim
# The number of features (columns of A; 3 for the gate's linear features with bias).
uint32 feature_dim
# The mean weights A, row-major (theta_dim x feature_dim values): mean(c) = A phi(c).
float64[] mean_weights
# The covariance Sigma, row-major (theta_dim x theta_dim values).
float64[] covariance
