#include "multimesh/pgo/gnc.h"

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace mm::pgo {

double chi_square_quantile(double probability, int dof) {
  if (!(probability > 0 && probability < 1) || dof < 1) {
    throw std::invalid_argument("chi_square_quantile: probability must be in (0, 1), dof >= 1");
  }
  return boost::math::quantile(boost::math::chi_squared_distribution<double>(dof), probability);
}

double tls_initial_mu(const std::vector<double>& squared_residuals, double threshold_sq) {
  double mu = std::numeric_limits<double>::infinity();
  for (double r2 : squared_residuals) {
    if (2 * r2 - threshold_sq > 0) mu = std::min(mu, threshold_sq / (2 * r2 - threshold_sq));
  }
  if (std::isinf(mu)) return -1;
  return std::max(mu, 1e-6);
}

double tls_weight(double squared_residual, double threshold_sq, double mu) {
  const double upper = (mu + 1) / mu * threshold_sq;
  const double lower = mu / (mu + 1) * threshold_sq;
  if (squared_residual >= upper) return 0;
  if (squared_residual <= lower) return 1;
  const double w = std::sqrt(threshold_sq * mu * (mu + 1) / squared_residual) - mu;
  return std::clamp(w, 0.0, 1.0);
}

bool tls_weights_converged(const std::vector<double>& weights, double tolerance) {
  return std::all_of(weights.begin(), weights.end(), [tolerance](double w) {
    return std::abs(w) <= tolerance || std::abs(1 - w) <= tolerance;
  });
}

}  // namespace mm::pgo
