# The Gaussian context distribution mu_i(c) = N(mean, covariance) the curriculum samples
# iteration i from (thesis 4.2). Published by the update node after each update, for the next
# iteration; latched (transient-local, depth 1), so a late joiner sees the current one.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i this distribution is sampled in (the update of iteration i - 1 produced it).
int64 iteration
# The context dimension d.
uint32 dim
# The mean (d values).
float64[] mean
# The covariance, row-major (d x d values).
float64[] covariance
