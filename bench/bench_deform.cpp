// Deformation of a ~1M-vertex room mesh: build (clustering, visibility) + optimise (eq. 11) +
// interpolate (eq. 12-13), with and without node rotations. There is no outside anchor for this
// stage on this machine (Kimera-PGMO needs ROS); what it is weighed against is re-integrating the
// frames, which the pipeline's benchmark measures. Prints each stage's time and the vertex rate.
//
//   bench_deform [--benchmark_filter=...]   (Release build; MM_DEFORM_BENCH_SPACING=0.0134 m)

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "multimesh/data/progress.h"
#include "multimesh/deform/deformation_graph.h"
#include "multimesh/deform/keyframes.h"

namespace {

using mm::Pose;
using mm::TriangleMesh;

constexpr double kPi = 3.14159265358979323846;

/// A planar grid of triangles from `origin` along u (length lu) and v (length lv).
void add_grid(TriangleMesh& mesh, const Eigen::Vector3d& origin, const Eigen::Vector3d& u,
              const Eigen::Vector3d& v, double lu, double lv, double step) {
  const int nu = static_cast<int>(std::ceil(lu / step)),
            nv = static_cast<int>(std::ceil(lv / step));
  const int base = static_cast<int>(mesh.vertices.size());
  for (int j = 0; j <= nv; ++j) {
    for (int i = 0; i <= nu; ++i) {
      mesh.vertices.push_back((origin + (lu * i / nu) * u + (lv * j / nv) * v).cast<float>());
      mesh.colors.emplace_back(200, 180, 160);
    }
  }
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const int a = base + j * (nu + 1) + i;
      mesh.triangles.emplace_back(a, a + 1, a + nu + 2);
      mesh.triangles.emplace_back(a, a + nu + 2, a + nu + 1);
    }
  }
}

/// The inside of an 8 x 6 x 3 m room (floor, ceiling, four walls), z up.
TriangleMesh room_mesh(double step) {
  TriangleMesh mesh;
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX(), Y = Eigen::Vector3d::UnitY(),
                        Z = Eigen::Vector3d::UnitZ();
  add_grid(mesh, {0, 0, 0}, X, Y, 8, 6, step);
  add_grid(mesh, {0, 0, 3}, X, Y, 8, 6, step);
  add_grid(mesh, {0, 0, 0}, X, Z, 8, 3, step);
  add_grid(mesh, {0, 6, 0}, X, Z, 8, 3, step);
  add_grid(mesh, {0, 0, 0}, Y, Z, 6, 3, step);
  add_grid(mesh, {8, 0, 0}, Y, Z, 6, 3, step);
  return mesh;
}

/// Camera at `position` looking horizontally along `direction` (optical frame: y down = -z).
Pose camera_looking(const Eigen::Vector3d& position, const Eigen::Vector3d& direction) {
  const Eigen::Vector3d z = direction.normalized();
  const Eigen::Vector3d y = -Eigen::Vector3d::UnitZ();
  Pose T = Pose::Identity();
  T.linear().col(0) = y.cross(z);
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = position;
  return T;
}

struct Scene {
  TriangleMesh mesh;
  std::vector<mm::deform::Keyframe> keyframes;
};

/// Two laps of an ellipse inside the room looking outwards, 1200 frames; the optimised poses
/// differ from odometry by a correction that grows along the path (yaw 0.5 deg/m, 1 %/m).
const Scene& scene() {
  static const Scene s = [] {
    Scene scene;
    const char* spacing = std::getenv("MM_DEFORM_BENCH_SPACING");
    scene.mesh = room_mesh(spacing != nullptr ? std::atof(spacing) : 0.0134);
    std::vector<mm::StampedPose> odometry;
    for (int f = 0; f < 1200; ++f) {
      const double phi = 4 * kPi * f / 1200;
      const Eigen::Vector3d p(4 + 2.5 * std::cos(phi), 3 + 1.5 * std::sin(phi), 1.5);
      odometry.push_back(
          {f / 30.0, camera_looking(p, Eigen::Vector3d(std::cos(phi), std::sin(phi), 0))});
    }
    double s_path = 0;
    Eigen::Vector3d prev = odometry.front().pose.translation();
    std::vector<double> arc;
    for (const auto& sp : odometry) {
      s_path += (sp.pose.translation() - prev).norm();
      prev = sp.pose.translation();
      arc.push_back(s_path);
    }
    for (std::size_t i : mm::deform::select_keyframes(mm::Trajectory(odometry))) {
      Pose C = Pose::Identity();
      C.linear() =
          Eigen::AngleAxisd(0.5 * kPi / 180 * arc[i], Eigen::Vector3d::UnitZ()).toRotationMatrix();
      C.translation() = Eigen::Vector3d(0.01, -0.006, 0.002) * arc[i];
      scene.keyframes.push_back({odometry[i].timestamp, odometry[i].pose, C * odometry[i].pose});
    }
    return scene;
  }();
  return s;
}

mm::PinholeCamera camera() {
  mm::PinholeCamera c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 525;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

double seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

void BM_DeformRoom(benchmark::State& state) {
  mm::Progress::set_enabled(false);
  const Scene& s = scene();
  mm::deform::DeformationOptions options;
  options.node_rotations = state.range(0) != 0;
  options.node_grid = state.range(1) / 100.0;
  double build = 0, optimise = 0, interpolate = 0;
  mm::deform::DeformationStats stats;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto graph = mm::deform::DeformationGraph::build(s.mesh, s.keyframes, camera(), options);
    const auto t1 = std::chrono::steady_clock::now();
    graph.optimize();
    const auto t2 = std::chrono::steady_clock::now();
    TriangleMesh out = graph.deform(s.mesh);
    const auto t3 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(out.vertices.data());
    build += seconds(t0, t1);
    optimise += seconds(t1, t2);
    interpolate += seconds(t2, t3);
    stats = graph.stats();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["vertices"] = static_cast<double>(s.mesh.num_vertices());
  state.counters["nodes"] = static_cast<double>(stats.num_nodes);
  state.counters["keyframes"] = static_cast<double>(stats.num_keyframes);
  state.counters["observations"] = static_cast<double>(stats.num_observations);
  state.counters["lm_iterations"] = stats.iterations;
  state.counters["build_s"] = build / n;
  state.counters["optimise_s"] = optimise / n;
  state.counters["interpolate_s"] = interpolate / n;
  state.counters["Mvertices_per_s"] =
      s.mesh.num_vertices() / ((build + optimise + interpolate) / n) / 1e6;
}
BENCHMARK(BM_DeformRoom)
    ->ArgNames({"node_rotations", "grid_cm"})
    ->Args({0, 50})
    ->Args({1, 50})
    ->Args({1, 25})
    ->Unit(benchmark::kSecond)
    ->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
