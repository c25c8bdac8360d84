#pragma once
// Graduated non-convexity with a truncated-least-squares cost (Yang et al. 2020, as GTSAM's
// GncOptimizer used by Kimera-RPGO): the closed-form pieces, shared by the pose-graph optimiser and
// the robust pairwise frame averaging.

#include <vector>

namespace mm::pgo {

/// Quantile of the chi-square distribution with `dof` degrees of freedom: P(X <= x) = probability
/// (Boost.Math). Throws std::invalid_argument unless 0 < probability < 1 and dof >= 1.
double chi_square_quantile(double probability, int dof);

/// GNC-TLS initial mu (GNC paper, remark 5): min over residuals with 2 r^2 > c^2 of
/// c^2 / (2 r^2 - c^2); returns a negative value when every residual is below the threshold (the
/// problem is plain least squares and GNC need not run). Clamped below at 1e-6 as GTSAM does.
double tls_initial_mu(const std::vector<double>& squared_residuals, double threshold_sq);

/// GNC-TLS weight for one squared residual (GNC paper eq. 14): 1 below mu/(mu+1) c^2, 0 above
/// (mu+1)/mu c^2, c sqrt(mu (mu+1)) / r - mu in between.
double tls_weight(double squared_residual, double threshold_sq, double mu);

/// True when every weight is within `tolerance` of 0 or 1 (GTSAM's weight convergence test).
bool tls_weights_converged(const std::vector<double>& weights, double tolerance = 1e-4);

struct GncSchedule {
  double mu_factor = 1.4;    ///< mu *= 1.4 per step (GTSAM default for TLS)
  int max_iterations = 100;  ///< GTSAM default
  double relative_cost_tolerance = 1e-5;
  double weight_tolerance = 1e-4;
};

}  // namespace mm::pgo
