# The linear-Gaussian policy pi_i(theta | c) = N(A^T phi(c), Sigma) the policy node samples
# iteration i from (thesis 4.1). Published by the update node after each update, for the next
# iteration; latched (transient-local, depth 1), so a late joiner sees the current one.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i this policy is sampled in (the update of iteration i - 1 produced it).
uint32 iteration
# The policy features phi(c) ("linear": [1, c]).
string features
# The number of features (rows of A; 3 for the gate's linear features with bias).
uint32 feature_dim
# The dimension of theta (columns of A; 14 for the gate).
uint32 theta_dim
# The feature matrix A, row-major (feature_dim x theta_dim values): mean(c) = A^T phi(c).
float64[] feature_matrix
# The covariance Sigma, row-major (theta_dim x theta_dim values).
float64[] covariance
