#include "ceres_pose_graph_3d.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <map>
#include <vector>

#include "multimesh/data/stopwatch.h"

namespace mm::bench {
namespace {

/// One pose as the example parameterises it: position and orientation as separate blocks.
struct PositionAndOrientation {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
};

/// Relative-pose error of an edge a -> b with measurement (p_ab, q_ab). The estimate of the
/// relative pose is q_ab' = q_a^-1 q_b, p_ab' = q_a^-1 (p_b - p_a); the error is
///   e = [p_ab' - p_ab; 2 vec(q_ab q_ab'^-1)],
/// where 2 vec(.) of the small rotation between measurement and estimate is its rotation vector
/// to first order, so that e is in the (translation, rotation) order of g2o's information. The
/// residual is S e with S^T S = information, making |r|^2 the Mahalanobis error.
class RelativePoseError {
 public:
  RelativePoseError(const Pose& measurement, const Eigen::Matrix<double, 6, 6>& sqrt_information)
      : p_ab_(measurement.translation()),
        q_ab_(Eigen::Quaterniond(measurement.linear()).normalized()),
        sqrt_information_(sqrt_information) {}

  template <typename T>
  bool operator()(const T* p_a_raw, const T* q_a_raw, const T* p_b_raw, const T* q_b_raw,
                  T* residual_raw) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_a(p_a_raw), p_b(p_b_raw);
    const Eigen::Map<const Eigen::Quaternion<T>> q_a(q_a_raw), q_b(q_b_raw);
    const Eigen::Quaternion<T> q_a_inverse = q_a.conjugate();
    const Eigen::Quaternion<T> q_ab_estimate = q_a_inverse * q_b;
    const Eigen::Matrix<T, 3, 1> p_ab_estimate = q_a_inverse * (p_b - p_a);
    const Eigen::Quaternion<T> rotation_error =
        q_ab_.template cast<T>() * q_ab_estimate.conjugate();
    Eigen::Map<Eigen::Matrix<T, 6, 1>> residual(residual_raw);
    residual.template head<3>() = p_ab_estimate - p_ab_.template cast<T>();
    residual.template tail<3>() = T(2.0) * rotation_error.vec();
    residual.applyOnTheLeft(sqrt_information_.template cast<T>());
    return true;
  }

  static ceres::CostFunction* create(const PoseGraphEdge& edge) {
    // Upper-triangular S with S^T S = information (Cholesky factor, transposed).
    const Eigen::Matrix<double, 6, 6> sqrt_information =
        edge.information.llt().matrixL().transpose();
    return new ceres::AutoDiffCostFunction<RelativePoseError, 6, 3, 4, 3, 4>(
        new RelativePoseError(edge.measurement, sqrt_information));
  }

 private:
  Eigen::Vector3d p_ab_;
  Eigen::Quaterniond q_ab_;
  Eigen::Matrix<double, 6, 6> sqrt_information_;
};

}  // namespace

PlainCeresResult solve_like_pose_graph_3d(const PoseGraph& graph, int max_iterations) {
  std::map<Key, PositionAndOrientation> poses;
  for (const auto& [key, pose] : graph.vertices) {
    poses[key] = {pose.translation(), Eigen::Quaterniond(pose.linear()).normalized()};
  }
  const Stopwatch clock;
  ceres::EigenQuaternionManifold quaternion_manifold_storage;
  ceres::Manifold* quaternion_manifold = &quaternion_manifold_storage;
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (const PoseGraphEdge& edge : graph.edges) {
    PositionAndOrientation& a = poses.at(edge.from);
    PositionAndOrientation& b = poses.at(edge.to);
    problem.AddResidualBlock(RelativePoseError::create(edge), nullptr, a.p.data(),
                             a.q.coeffs().data(), b.p.data(), b.q.coeffs().data());
    problem.SetManifold(a.q.coeffs().data(), quaternion_manifold);
    problem.SetManifold(b.q.coeffs().data(), quaternion_manifold);
  }
  // The gauge: the first pose stays where the file puts it.
  PositionAndOrientation& first = poses.begin()->second;
  if (problem.HasParameterBlock(first.p.data())) {
    problem.SetParameterBlockConstant(first.p.data());
    problem.SetParameterBlockConstant(first.q.coeffs().data());
  }
  ceres::Solver::Options options;
  options.max_num_iterations = max_iterations;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  PlainCeresResult result;
  result.seconds = clock.seconds();
  result.iterations = static_cast<int>(summary.iterations.size()) - 1;
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.graph = graph;
  for (auto& [key, pose] : result.graph.vertices) {
    const PositionAndOrientation& solved = poses.at(key);
    pose = Pose::Identity();
    pose.linear() = solved.q.normalized().toRotationMatrix();
    pose.translation() = solved.p;
  }
  return result;
}

}  // namespace mm::bench
