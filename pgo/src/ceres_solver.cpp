#include "ceres_solver.h"

#include <ceres/ceres.h>

#include <cmath>
#include <iostream>
#include <memory>

#include "newton_refine.h"

namespace mm::pgo {
namespace {

// A pose block on SE(3): R <- R Exp(dtheta), t <- t + dt (see pose_block.h).
class PoseManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return kPoseAmbientSize; }
  int TangentSize() const override { return kPoseTangentSize; }
  bool Plus(const double* x, const double* delta, double* x_plus) const override {
    pose_block_plus(x, delta, x_plus);
    return true;
  }
  bool PlusJacobian(const double* x, double* jacobian) const override {
    pose_block_plus_jacobian(x, jacobian);
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    pose_block_minus(y, x, y_minus_x);
    return true;
  }
  bool MinusJacobian(const double* x, double* jacobian) const override {
    pose_block_minus_jacobian(x, jacobian);
    return true;
  }
};

// One edge's chordal residual (chordal_residual.cpp derives it and its Jacobians), scaled by
// sqrt of the edge's GNC weight so that the solver minimises sum w_e |r_e|^2.
class ChordalCost final : public ceres::SizedCostFunction<12, kPoseAmbientSize, kPoseAmbientSize> {
 public:
  ChordalCost(const Pose& measurement, const EdgeWeights& weights, const double* gnc_weight)
      : R_ij_(measurement.linear()),
        t_ij_(measurement.translation()),
        sqrt_kappa_(std::sqrt(weights.kappa)),
        sqrt_tau_(std::sqrt(weights.tau)),
        gnc_weight_(gnc_weight) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double s = std::sqrt(*gnc_weight_);
    chordal_residual_ambient(parameters[0], parameters[1], R_ij_, t_ij_, s * sqrt_kappa_,
                             s * sqrt_tau_, residuals, jacobians ? jacobians[0] : nullptr,
                             jacobians ? jacobians[1] : nullptr);
    return true;
  }

 private:
  Eigen::Matrix3d R_ij_;
  Eigen::Vector3d t_ij_;
  double sqrt_kappa_;
  double sqrt_tau_;
  const double* gnc_weight_;
};

}  // namespace

struct ChordalProblem::Impl {
  PoseManifold manifold;  // first: it outlives the problem that points at it
  std::vector<PoseBlock, Eigen::aligned_allocator<PoseBlock>> blocks;
  std::vector<double> weights;  // GNC weights the residuals point at
  std::vector<std::pair<int, int>> edge_vertices;
  std::vector<EdgeWeights> edge_weights;
  std::vector<Pose> measurements;
  std::vector<int> anchors;
  // One cost per edge, owned here: a residual block is in the problem only while its edge's weight
  // is > 0 (residual[e] != nullptr), so zero-weight outliers do not fill in the factorisation.
  std::vector<std::unique_ptr<ChordalCost>> costs;
  std::vector<ceres::ResidualBlockId> residual;
  ceres::Problem problem;

  Impl()
      : problem([] {
          ceres::Problem::Options o;
          o.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
          o.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
          o.enable_fast_removal = true;
          return o;
        }()) {}

  // Adds the residual blocks of edges whose weight became > 0 and removes those whose weight
  // became 0, in edge order (deterministic). Returns the number of residual blocks.
  int sync_active_edges() {
    int active = 0;
    for (std::size_t e = 0; e < costs.size(); ++e) {
      const bool wanted = weights[e] > 0;
      if (wanted && residual[e] == nullptr) {
        const auto [i, j] = edge_vertices[e];
        residual[e] =
            problem.AddResidualBlock(costs[e].get(), nullptr, blocks[i].data(), blocks[j].data());
      } else if (!wanted && residual[e] != nullptr) {
        problem.RemoveResidualBlock(residual[e]);
        residual[e] = nullptr;
      }
      active += wanted;
    }
    return active;
  }
};

ChordalProblem::ChordalProblem(const PoseGraph& graph, const GraphIndex& index,
                               const std::vector<EdgeWeights>& weights,
                               const std::vector<int>& anchors)
    : impl_(std::make_unique<Impl>()) {
  const std::size_t n = index.keys.size();
  impl_->blocks.resize(n);
  for (std::size_t v = 0; v < n; ++v) {
    impl_->blocks[v] = pose_to_block(graph.vertices.at(index.keys[v]));
  }
  impl_->weights.assign(graph.edges.size(), 1.0);
  impl_->edge_vertices = index.edge_vertices;
  impl_->edge_weights = weights;
  for (const PoseGraphEdge& edge : graph.edges) impl_->measurements.push_back(edge.measurement);
  for (std::size_t v = 0; v < n; ++v) {
    impl_->problem.AddParameterBlock(impl_->blocks[v].data(), kPoseAmbientSize, &impl_->manifold);
  }
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    impl_->costs.push_back(
        std::make_unique<ChordalCost>(graph.edges[e].measurement, weights[e], &impl_->weights[e]));
  }
  impl_->residual.assign(graph.edges.size(), nullptr);
  for (int a : anchors) impl_->problem.SetParameterBlockConstant(impl_->blocks[a].data());
  impl_->anchors = anchors;
}

ChordalProblem::~ChordalProblem() = default;

void ChordalProblem::set_poses(const std::vector<Pose>& poses) {
  for (std::size_t v = 0; v < poses.size(); ++v) impl_->blocks[v] = pose_to_block(poses[v]);
}

std::vector<Pose> ChordalProblem::poses() const {
  std::vector<Pose> out;
  out.reserve(impl_->blocks.size());
  for (const PoseBlock& b : impl_->blocks) out.push_back(block_to_pose(b.data()));
  return out;
}

SolveReport ChordalProblem::solve(int max_iterations, double function_tolerance, bool verbose) {
  if (!edge_weights_.empty()) impl_->weights = edge_weights_;
  if (impl_->sync_active_edges() == 0) return {0, true};
  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  // SuiteSparse (CHOLMOD) is in Debian's Ceres 2.1 and measured faster here than Eigen's sparse
  // Cholesky (sphere2500: 9 s against 16 s for the same iterations on a loaded machine).
  options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  options.num_threads = 1;
  options.max_num_iterations = max_iterations;
  // Levenberg-Marquardt converges linearly on these graphs near the optimum (a constant step ratio
  // near 2 on sphere2500 and torus3D), so the stopping rule is the relative cost change alone.
  options.function_tolerance = function_tolerance;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-10;
  options.minimizer_progress_to_stdout = verbose;
  options.logging_type = verbose ? ceres::PER_MINIMIZER_ITERATION : ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &impl_->problem, &summary);
  if (verbose) std::cerr << summary.FullReport() << "\n";
  SolveReport report;
  report.iterations = static_cast<int>(summary.iterations.size()) - 1;
  report.converged = summary.termination_type == ceres::CONVERGENCE;
  // Re-project the rotations: the manifold keeps them on SO(3) up to rounding.
  for (PoseBlock& b : impl_->blocks) b = pose_to_block(block_to_pose(b.data()));
  return report;
}

SolveReport ChordalProblem::refine(int max_iterations) {
  if (!edge_weights_.empty()) impl_->weights = edge_weights_;
  std::vector<RefineEdge> edges(impl_->edge_vertices.size());
  for (std::size_t e = 0; e < edges.size(); ++e) {
    edges[e].i = impl_->edge_vertices[e].first;
    edges[e].j = impl_->edge_vertices[e].second;
    edges[e].R_ij = impl_->measurements[e].linear();
    edges[e].t_ij = impl_->measurements[e].translation();
    edges[e].weights = impl_->edge_weights[e];
    edges[e].gnc_weight = impl_->weights[e];
  }
  const RefineReport refined = newton_refine(impl_->blocks, edges, impl_->anchors, max_iterations);
  for (PoseBlock& b : impl_->blocks) b = pose_to_block(block_to_pose(b.data()));
  return {refined.iterations, refined.converged};
}

std::vector<double> ChordalProblem::edge_costs() const {
  std::vector<double> costs(impl_->edge_vertices.size());
  Eigen::Matrix<double, 12, 1> r;
  for (std::size_t e = 0; e < costs.size(); ++e) {
    const auto [i, j] = impl_->edge_vertices[e];
    const EdgeWeights& w = impl_->edge_weights[e];
    chordal_residual_ambient(impl_->blocks[i].data(), impl_->blocks[j].data(),
                             impl_->measurements[e].linear(), impl_->measurements[e].translation(),
                             std::sqrt(w.kappa), std::sqrt(w.tau), r.data(), nullptr, nullptr);
    costs[e] = r.squaredNorm();
  }
  return costs;
}

}  // namespace mm::pgo
