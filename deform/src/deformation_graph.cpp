#include "multimesh/deform/deformation_graph.h"

#include <ceres/ceres.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "control_nodes.h"
#include "deformation_energy.h"
#include "interpolation.h"
#include "multimesh/data/error.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/stopwatch.h"
#include "visibility.h"

namespace mm::deform {
namespace {

constexpr int kMaxK = 32;

template <typename F>
auto run_with_threads(int num_threads, F&& f) {
  tbb::task_arena arena(num_threads > 0 ? num_threads : tbb::task_arena::automatic);
  return arena.execute(std::forward<F>(f));
}

void check_options(const DeformationOptions& o) {
  auto fail = [](const std::string& what) { throw InputError("deformation options: " + what); };
  if (!(o.node_grid > 0) || !std::isfinite(o.node_grid)) fail("node_grid must be > 0");
  if (o.k < 1 || o.k > kMaxK) fail("k must be in [1, " + std::to_string(kMaxK) + "]");
  if (!(o.anchor_weight > 0) || !(o.rigidity_weight > 0) || !(o.observation_weight > 0)) {
    fail("the anchor, rigidity and observation weights must be > 0");
  }
  if (!(o.min_depth > 0) || !(o.max_depth > o.min_depth)) fail("need 0 < min_depth < max_depth");
  if (o.visibility_downsample < 1) fail("visibility_downsample must be >= 1");
  if (o.max_iterations < 1) fail("max_iterations must be >= 1");
  if (o.num_threads < 0) fail("num_threads must be >= 0");
}

void check_keyframes(const std::vector<Keyframe>& keyframes) {
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const Keyframe& kf = keyframes[i];
    if (!kf.T_odom_camera.matrix().allFinite() ||
        !kf.T_world_camera_optimised.matrix().allFinite() || !std::isfinite(kf.timestamp)) {
      throw InputError("keyframe " + std::to_string(i) + " (t = " + std::to_string(kf.timestamp) +
                       "): pose is not finite");
    }
  }
}

/// Index of the keyframe whose camera (odometry frame) is nearest `p`; lowest index on ties.
std::size_t nearest_keyframe(const std::vector<Keyframe>& keyframes, const Eigen::Vector3d& p) {
  std::size_t best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const double d = (keyframes[i].T_odom_camera.translation() - p).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = i;
    }
  }
  return best;
}

/// Connected components of the node graph (union-find); each node gets its component's root.
std::vector<std::uint32_t> components(
    std::size_t n, const std::vector<std::pair<std::uint32_t, std::uint32_t>>& edges) {
  std::vector<std::uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& [a, b] : edges) {
    const std::uint32_t ra = find(a), rb = find(b);
    if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
  }
  for (std::uint32_t i = 0; i < n; ++i) parent[i] = find(i);
  return parent;
}

/// The correction C_i = Xbar_i (X_i^odom)^-1 that keyframe i asks of what it saw.
Pose correction(const Keyframe& kf) {
  return kf.T_world_camera_optimised * kf.T_odom_camera.inverse();
}

/// Reports Levenberg-Marquardt iterations as they happen.
class ProgressCallback : public ceres::IterationCallback {
 public:
  explicit ProgressCallback(Progress& progress) : progress_(progress) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    progress_.advance();
    return ceres::SOLVER_CONTINUE;
  }

 private:
  Progress& progress_;
};

}  // namespace

DeformationGraph DeformationGraph::build(const TriangleMesh& mesh_in_odom_frame,
                                         const std::vector<Keyframe>& keyframes,
                                         const PinholeCamera& camera,
                                         const DeformationOptions& options) {
  const Stopwatch stopwatch;
  check_options(options);
  if (!camera.valid()) throw InputError("deformation graph: the camera intrinsics are not valid");
  check_keyframes(keyframes);
  if (keyframes.empty() && !mesh_in_odom_frame.vertices.empty()) {
    throw InputError("deformation graph: a mesh to correct needs at least one keyframe");
  }

  DeformationGraph graph;
  graph.options_ = options;
  graph.keyframes_ = keyframes;
  run_with_threads(options.num_threads, [&] {
    ControlNodes nodes = cluster_vertices(mesh_in_odom_frame, options.node_grid);
    std::vector<Pose> odom_poses;
    odom_poses.reserve(keyframes.size());
    for (const Keyframe& kf : keyframes) odom_poses.push_back(kf.T_odom_camera);
    VisibilityOptions visibility;
    visibility.min_depth = options.min_depth;
    visibility.max_depth = options.max_depth;
    visibility.downsample = options.visibility_downsample;
    visibility.occlusion_tolerance = options.node_grid;
    Progress progress("deformation graph: visibility", odom_poses.size(), "keyframes");
    graph.observed_ = deform::observed_nodes(nodes, odom_poses, camera, visibility, &progress);
    graph.node_positions_ = std::move(nodes.positions);
    graph.edges_ = std::move(nodes.edges);
  });

  // A piece of the graph that no keyframe sees would float free in eq. 11; tie each of its nodes
  // to the nearest keyframe instead (a surface is fused by cameras near it).
  const std::size_t n = graph.node_positions_.size();
  std::vector<bool> observed(n, false);
  for (const auto& seen : graph.observed_) {
    for (std::uint32_t l : seen) observed[l] = true;
  }
  const std::vector<std::uint32_t> root = components(n, graph.edges_);
  std::vector<bool> component_observed(n, false);
  for (std::size_t l = 0; l < n; ++l) {
    if (observed[l]) component_observed[root[l]] = true;
  }
  for (std::size_t l = 0; l < n; ++l) {
    if (component_observed[root[l]]) continue;
    graph.observed_[nearest_keyframe(keyframes, graph.node_positions_[l])].push_back(
        static_cast<std::uint32_t>(l));
    ++graph.stats_.num_fallback_observations;
  }
  for (auto& seen : graph.observed_) {
    std::sort(seen.begin(), seen.end());
    graph.stats_.num_observations += seen.size();
  }

  graph.node_translations_ = graph.node_positions_;
  graph.node_rotations_.assign(n, Eigen::Quaterniond::Identity());
  for (const Keyframe& kf : keyframes) graph.keyframe_poses_.push_back(kf.T_world_camera_optimised);
  graph.stats_.num_nodes = n;
  graph.stats_.num_edges = graph.edges_.size();
  graph.stats_.num_keyframes = keyframes.size();
  graph.stats_.build_seconds = stopwatch.seconds();
  return graph;
}

namespace {

/// The start of the optimisation: keyframes at their optimised poses Xbar_i; every node where its
/// observers put it (the mean of C_i g_l), turned by the mean of their corrections' rotations; a
/// node nobody observes with its nearest keyframe's correction. At the optimum of a rigid
/// correction this is already exact; otherwise it saves iterations.
EnergyVariables initial_guess(const EnergyGraph& graph, bool node_rotations) {
  const std::size_t n = graph.node_positions.size();
  const std::size_t m = graph.keyframes.size();
  EnergyVariables x;
  for (const Keyframe& kf : graph.keyframes) {
    x.keyframe_rotations.emplace_back(kf.T_world_camera_optimised.linear());
    x.keyframe_translations.push_back(kf.T_world_camera_optimised.translation());
  }
  x.node_translations.assign(n, Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector4d> q_sum(n, Eigen::Vector4d::Zero());
  std::vector<int> observers(n, 0);
  std::vector<Pose> corrections(m);
  for (std::size_t i = 0; i < m; ++i) corrections[i] = correction(graph.keyframes[i]);
  for (std::size_t i = 0; i < m; ++i) {
    const Eigen::Quaterniond qc(corrections[i].linear());
    for (std::uint32_t l : graph.observed[i]) {
      x.node_translations[l] += corrections[i] * graph.node_positions[l];
      // Quaternions are averaged on one hemisphere (q and -q are the same rotation).
      const Eigen::Vector4d c = qc.coeffs();
      q_sum[l] += (observers[l] > 0 && q_sum[l].dot(c) < 0) ? Eigen::Vector4d(-c) : c;
      ++observers[l];
    }
  }
  x.node_rotations.resize(n);
  for (std::size_t l = 0; l < n; ++l) {
    if (observers[l] > 0) {
      x.node_translations[l] /= observers[l];
      x.node_rotations[l] = Eigen::Quaterniond(Eigen::Vector4d(q_sum[l].normalized()));
    } else {
      const Pose& c = corrections[nearest_keyframe(graph.keyframes, graph.node_positions[l])];
      x.node_translations[l] = c * graph.node_positions[l];
      x.node_rotations[l] = Eigen::Quaterniond(c.linear());
    }
    if (!node_rotations) x.node_rotations[l] = Eigen::Quaterniond::Identity();
  }
  return x;
}

/// Levenberg-Marquardt with conjugate gradients on the normal equations, Jacobi-preconditioned. A
/// sparse Cholesky factorisation fills in badly here: each keyframe's observations tie all the
/// nodes it sees into one dense clique (measured on a 1M-vertex room at a 0.25 m grid, 2882
/// nodes: 142 s with Eigen's sparse Cholesky, 23 s with CHOLMOD, 9 s with CGNR; at 0.5 m, 1.1 s
/// against 0.3 s). Single-threaded and BLAS-free, so the same input gives the same bits on any
/// thread count.
ceres::Solver::Options solver_options(int max_iterations) {
  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::CGNR;
  solver.preconditioner_type = ceres::JACOBI;
  solver.num_threads = 1;
  solver.max_num_iterations = max_iterations;
  solver.function_tolerance = 1e-8;
  solver.gradient_tolerance = 1e-10;
  solver.parameter_tolerance = 1e-8;
  solver.logging_type = ceres::SILENT;
  solver.minimizer_progress_to_stdout = false;
  return solver;
}

}  // namespace

void DeformationGraph::optimize() {
  const Stopwatch stopwatch;
  if (node_positions_.empty()) return;
  const EnergyGraph graph{node_positions_, edges_, keyframes_, observed_};
  EnergyVariables x = initial_guess(graph, options_.node_rotations);
  ceres::Problem problem;
  add_deformation_energy(graph, options_, x, problem);

  ceres::Solver::Options solver = solver_options(options_.max_iterations);
  Progress progress("deformation graph: optimisation", 0, "iterations");
  ProgressCallback callback(progress);
  solver.callbacks.push_back(&callback);
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  progress.finish();

  for (std::size_t i = 0; i < keyframes_.size(); ++i) {
    Pose X = Pose::Identity();
    X.linear() = x.keyframe_rotations[i].normalized().toRotationMatrix();
    X.translation() = x.keyframe_translations[i];
    keyframe_poses_[i] = X;
  }
  node_translations_ = x.node_translations;
  for (std::size_t l = 0; l < node_positions_.size(); ++l) {
    node_rotations_[l] = x.node_rotations[l].normalized();
  }
  stats_.iterations = static_cast<int>(summary.iterations.size());
  stats_.initial_cost = summary.initial_cost;
  stats_.final_cost = summary.final_cost;
  stats_.converged = summary.termination_type == ceres::CONVERGENCE;
  stats_.optimize_seconds = stopwatch.seconds();
}

TriangleMesh DeformationGraph::deform(const TriangleMesh& mesh_in_odom_frame) const {
  TriangleMesh out = mesh_in_odom_frame;
  deform_in_place(out, 0, out.vertices.size());
  return out;
}

void DeformationGraph::deform_in_place(TriangleMesh& mesh, std::size_t first,
                                       std::size_t end) const {
  if (first > end || end > mesh.vertices.size()) {
    throw InputError("deformation: vertex range [" + std::to_string(first) + ", " +
                     std::to_string(end) + ") is outside the mesh's " +
                     std::to_string(mesh.vertices.size()) + " vertices");
  }
  if (first == end) return;
  if (node_positions_.empty()) {
    throw InputError(
        "deformation graph: no control nodes (the graph was built from an empty mesh)");
  }
  for (std::size_t i = first; i < end; ++i) {
    if (!mesh.vertices[i].allFinite()) {
      throw InputError("mesh vertex " + std::to_string(i) + " is not finite");
    }
  }
  const Interpolator interpolator(node_positions_, node_translations_, node_rotations_, options_.k);
  Progress progress("deformation: interpolation", end - first, "vertices");
  constexpr std::size_t kBatch = std::size_t{1} << 16;
  run_with_threads(options_.num_threads, [&] {
    for (std::size_t batch = first; batch < end; batch += kBatch) {
      const std::size_t last = std::min(batch + kBatch, end);
      interpolator.deform_in_place(mesh, batch, last);
      progress.advance(last - batch);
    }
  });
}

std::vector<NodeWeight> DeformationGraph::interpolation_weights(const Eigen::Vector3d& v) const {
  std::vector<NodeWeight> result;
  if (node_positions_.empty()) return result;
  const Interpolator interpolator(node_positions_, node_translations_, node_rotations_, options_.k);
  std::uint32_t nodes[kMaxK + 1];
  double weights[kMaxK + 1];
  const int used = interpolator.weights(v, nodes, weights);
  for (int j = 0; j < used; ++j) result.push_back({nodes[j], weights[j]});
  return result;
}

TriangleMesh correct_mesh(const TriangleMesh& mesh_in_odom_frame,
                          const std::vector<Keyframe>& keyframes, const PinholeCamera& camera,
                          const DeformationOptions& options, DeformationStats* stats) {
  DeformationGraph graph = DeformationGraph::build(mesh_in_odom_frame, keyframes, camera, options);
  graph.optimize();
  TriangleMesh corrected = graph.deform(mesh_in_odom_frame);
  if (stats != nullptr) *stats = graph.stats();
  return corrected;
}

}  // namespace mm::deform
