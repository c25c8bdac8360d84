// Tests of the deformation graph (seed eq. 11-13) and the merge of robot meshes, on meshes made
// here: planar grids of triangles seen by a pinhole camera moving along them.

#include <ceres/problem.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "../deform/src/deformation_energy.h"
#include "../deform/src/interpolation.h"
#include "multimesh/data/error.h"
#include "multimesh/data/progress.h"
#include "multimesh/deform/deformation_graph.h"
#include "multimesh/deform/keyframes.h"
#include "multimesh/deform/merge.h"

namespace mm::deform {
namespace {

constexpr double kPi = 3.14159265358979323846;

PinholeCamera test_camera() {
  PinholeCamera camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = camera.fy = 525.0;
  camera.cx = 319.5;
  camera.cy = 239.5;
  return camera;
}

/// A planar grid of (nu + 1) x (nv + 1) vertices, two triangles per cell, spanning
/// origin + [0, nu * step] * u + [0, nv * step] * v.
TriangleMesh grid_mesh(const Eigen::Vector3d& origin, const Eigen::Vector3d& u,
                       const Eigen::Vector3d& v, int nu, int nv, double step) {
  TriangleMesh mesh;
  for (int j = 0; j <= nv; ++j) {
    for (int i = 0; i <= nu; ++i) {
      mesh.vertices.push_back((origin + i * step * u + j * step * v).cast<float>());
      mesh.colors.emplace_back(static_cast<std::uint8_t>(i % 256),
                               static_cast<std::uint8_t>(j % 256), 7);
    }
  }
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const int a = j * (nu + 1) + i;
      mesh.triangles.emplace_back(a, a + 1, a + nu + 2);
      mesh.triangles.emplace_back(a, a + nu + 2, a + nu + 1);
    }
  }
  return mesh;
}

/// A camera at `position` looking along world +y, with its image "down" along world -z.
Pose camera_looking_along_y(const Eigen::Vector3d& position) {
  Pose T = Pose::Identity();
  T.linear() << 1, 0, 0,  //
      0, 0, 1,            //
      0, -1, 0;
  T.translation() = position;
  return T;
}

/// The wall of the tests: the plane y = 2, x in [-1, 11], z in [-0.8, 0.8], 4 cm triangles.
TriangleMesh wall_mesh(double step = 0.04) {
  return grid_mesh({-1, 2, -0.8}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(),
                   static_cast<int>(std::lround(12 / step)),
                   static_cast<int>(std::lround(1.6 / step)), step);
}

/// Keyframes every 0.25 m along x in [0, 10], 2 m from the wall, with odometry = corrected.
std::vector<Keyframe> keyframes_along_wall() {
  std::vector<Keyframe> keyframes;
  for (int s = 0; s <= 40; ++s) {
    Keyframe kf;
    kf.timestamp = s;
    kf.T_odom_camera = camera_looking_along_y({0.25 * s, 0, 0});
    kf.T_world_camera_optimised = kf.T_odom_camera;
    keyframes.push_back(kf);
  }
  return keyframes;
}

double max_distance(const TriangleMesh& a, const TriangleMesh& b) {
  double worst = 0;
  for (std::size_t i = 0; i < a.vertices.size(); ++i) {
    worst = std::max(worst, static_cast<double>((a.vertices[i] - b.vertices[i]).norm()));
  }
  return worst;
}

class DeformTest : public ::testing::Test {
 protected:
  void SetUp() override { Progress::set_enabled(false); }
};

TEST_F(DeformTest, IdentityCorrectionLeavesEveryVertexInPlace) {
  const TriangleMesh mesh = wall_mesh();
  DeformationGraph graph = DeformationGraph::build(mesh, keyframes_along_wall(), test_camera());
  graph.optimize();
  const TriangleMesh out = graph.deform(mesh);
  ASSERT_EQ(out.num_vertices(), mesh.num_vertices());
  // 1e-6 m: the brief's bound; every residual of eq. 11 is zero at the start, so only rounding
  // (float vertices, ~1e-7 m at 10 m) can move a vertex.
  EXPECT_LT(max_distance(out, mesh), 1e-6);
  EXPECT_EQ(out.triangles, mesh.triangles);
  EXPECT_EQ(out.colors, mesh.colors);
  EXPECT_GT(graph.stats().num_nodes, 50u);
  EXPECT_EQ(graph.stats().num_fallback_observations, 0u);
}

/// Applies the rigid correction T to every keyframe's optimised pose; returns the largest distance
/// of a vertex from where T puts it, and in `normal_error` the largest angle-like error |n' - R n|
/// of the normals (the wall's normals face the cameras, -y).
double rigid_correction_error(const Pose& T, bool node_rotations, double* normal_error = nullptr) {
  TriangleMesh mesh = wall_mesh();
  mesh.normals.assign(mesh.num_vertices(), -Eigen::Vector3f::UnitY());
  std::vector<Keyframe> keyframes = keyframes_along_wall();
  for (Keyframe& kf : keyframes) kf.T_world_camera_optimised = T * kf.T_odom_camera;
  DeformationOptions options;
  options.node_rotations = node_rotations;
  DeformationStats stats;
  const TriangleMesh out = correct_mesh(mesh, keyframes, test_camera(), options, &stats);
  EXPECT_TRUE(stats.converged);
  double worst = 0;
  for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
    const Eigen::Vector3d expected = T * mesh.vertices[i].cast<double>();
    worst = std::max(worst, (out.vertices[i].cast<double>() - expected).norm());
    if (normal_error != nullptr) {
      const Eigen::Vector3d n = T.linear() * mesh.normals[i].cast<double>();
      *normal_error = std::max(*normal_error, (out.normals[i].cast<double>() - n).norm());
    }
  }
  return worst;
}

TEST_F(DeformTest, RigidCorrectionWithNodeRotationsMovesEveryVertexRigidly) {
  Pose T = Pose::Identity();
  T.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 0.3, 1).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(1.5, -0.7, 0.4);
  // 1e-4 m: the brief's bound. (R, R g + p) on every node zeroes all of eq. 11, and eq. 12 with
  // weights summing to one then gives R v + p exactly; what is left is solver tolerance and floats.
  double normal_error = 0;
  EXPECT_LT(rigid_correction_error(T, /*node_rotations=*/true, &normal_error), 1e-4);
  EXPECT_LT(normal_error, 1e-5);  // normals turn by R too; 1e-5: float unit vectors, ~1e-7 each
}

TEST_F(DeformTest, RigidTranslationWithTranslationOnlyNodesMovesEveryVertexRigidly) {
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(0.8, 0.3, -0.2);
  // 1e-4 m, as above: a pure translation is exactly representable without node rotations.
  EXPECT_LT(rigid_correction_error(T, /*node_rotations=*/false), 1e-4);
}

TEST_F(DeformTest, RotatingCorrectionWithoutNodeRotationsIsFollowedToFirstOrder) {
  Pose T = Pose::Identity();
  T.linear() = Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // Translation-only nodes cannot turn a vertex about its node: the error is about the angle
  // (0.02 rad) times the vertex's offset from its nodes (< 0.5 m cells) plus the rigidity term's
  // pull, which resists the rotation. 2 cm bounds it; the rotating variant above is exact.
  EXPECT_LT(rigid_correction_error(T, /*node_rotations=*/false), 0.02);
}

TEST_F(DeformTest, DeformInPlaceMovesOnlyItsRangeAsDeformWould) {
  // A graph built from one part of a larger mesh (a robot's sub-map) deforms that part in place:
  // the same bits as deform() of the part alone, and nothing outside the range moves.
  const TriangleMesh part = wall_mesh(0.08);
  TriangleMesh whole = wall_mesh(0.1);
  const std::size_t first = whole.num_vertices();
  append_mesh(whole, part);
  std::vector<Keyframe> keyframes = keyframes_along_wall();
  const Pose T = Pose(Eigen::Translation3d(0.05, -0.02, 0.01)) *
                 Pose(Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitZ()));
  for (Keyframe& kf : keyframes) kf.T_world_camera_optimised = T * kf.T_odom_camera;
  DeformationGraph graph = DeformationGraph::build(part, keyframes, test_camera());
  graph.optimize();
  const TriangleMesh expected = graph.deform(part);
  TriangleMesh moved = whole;
  graph.deform_in_place(moved, first, whole.num_vertices());
  for (std::size_t i = 0; i < first; ++i) ASSERT_EQ(moved.vertices[i], whole.vertices[i]) << i;
  for (std::size_t i = 0; i < part.num_vertices(); ++i) {
    ASSERT_EQ(moved.vertices[first + i], expected.vertices[i]) << i;
  }
  EXPECT_EQ(moved.triangles, whole.triangles);
  EXPECT_THROW(graph.deform_in_place(moved, first, whole.num_vertices() + 1), mm::InputError);
}

TEST(InterpolationWeights, SumToOneAndVanishAtDmax) {
  const double d[5] = {0.1, 0.2, 0.3, 0.4, 0.5};
  double w[5];
  ASSERT_EQ(interpolation_weights(d, 5, 4, w), 4);
  // Eq. 13 by hand: (1 - d/0.5)^2 = 0.64, 0.36, 0.16, 0.04, sum 1.2.
  EXPECT_NEAR(w[0], 0.64 / 1.2, 1e-12);  // 1e-12: exact arithmetic up to a few roundings
  EXPECT_NEAR(w[3], 0.04 / 1.2, 1e-12);
  EXPECT_NEAR(w[0] + w[1] + w[2] + w[3], 1.0, 1e-12);

  // A k-th node as far as the (k+1)-th gets weight 0, and the weight tends to 0 as it approaches.
  const double tie[5] = {0.1, 0.2, 0.3, 0.5, 0.5};
  ASSERT_EQ(interpolation_weights(tie, 5, 4, w), 4);
  EXPECT_EQ(w[3], 0.0);
  EXPECT_NEAR(w[0] + w[1] + w[2], 1.0, 1e-12);
  const double near_tie[5] = {0.1, 0.2, 0.3, 0.5 - 1e-6, 0.5};
  interpolation_weights(near_tie, 5, 4, w);
  EXPECT_LT(w[3], 1e-10);  // (1e-6 / 0.5)^2 / ~1.2 = 3e-12
}

TEST(InterpolationWeights, FewerThanKPlusOneNodesAreAllUsedAndNeverNaN) {
  double w[5];
  // Three nodes for k = 4: all three used, dmax = 2 * 0.3, weights (0.5/0.6)^2 ... normalised.
  const double three[3] = {0.1, 0.2, 0.3};
  ASSERT_EQ(interpolation_weights(three, 3, 4, w), 3);
  EXPECT_NEAR(w[0] + w[1] + w[2], 1.0, 1e-12);
  EXPECT_GT(w[2], 0.0);
  EXPECT_GT(w[0], w[1]);
  // One node, at distance zero: weight one, not 0/0.
  const double zero[1] = {0.0};
  ASSERT_EQ(interpolation_weights(zero, 1, 4, w), 1);
  EXPECT_EQ(w[0], 1.0);
  // All five nodes equally far: the limit of eq. 13 is equal weights.
  const double equal[5] = {0.7, 0.7, 0.7, 0.7, 0.7};
  ASSERT_EQ(interpolation_weights(equal, 5, 4, w), 4);
  for (int j = 0; j < 4; ++j) EXPECT_DOUBLE_EQ(w[j], 0.25);
}

TEST(Interpolation, DeformPointBlendsTheFourNearestNodeTransforms) {
  // Nodes on the x axis at 0, 1, 2, 3, 4 and 10; v = (0.5, 0, 0). Distances 0.5, 0.5, 1.5, 2.5 to
  // the k = 4 nearest, dmax = 3.5 (the fifth). Eq. 13 by hand: (1 - d/3.5)^2 = 36/49, 36/49,
  // 16/49, 4/49; normalised: 36/92, 36/92, 16/92, 4/92. Nodes 4 and 10 get no weight.
  const std::vector<Eigen::Vector3d> g = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0},
                                          {3, 0, 0}, {4, 0, 0}, {10, 0, 0}};
  // Node j moves by (0, j, 0) (t_j = g_j + (0, j, 0)); node 0 also turns 90 degrees about z.
  std::vector<Eigen::Vector3d> t;
  for (std::size_t j = 0; j < g.size(); ++j) t.push_back(g[j] + Eigen::Vector3d(0, double(j), 0));
  std::vector<Eigen::Quaterniond> q(g.size(), Eigen::Quaterniond::Identity());
  q[0] = Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()));
  const Eigen::Vector3d v(0.5, 0, 0);

  // Eq. 12: node 0 gives R_0 (v - g_0) + t_0 = (0, 0.5, 0); node j > 0 gives v + (0, j, 0).
  const double w[4] = {36 / 92.0, 36 / 92.0, 16 / 92.0, 4 / 92.0};
  const Eigen::Vector3d expected =
      w[0] * Eigen::Vector3d(0, 0.5, 0) + w[1] * Eigen::Vector3d(0.5, 1, 0) +
      w[2] * Eigen::Vector3d(0.5, 2, 0) + w[3] * Eigen::Vector3d(0.5, 3, 0);
  const Interpolator rotating(g, t, q, 4);
  Eigen::Matrix3d blended;
  EXPECT_NEAR((rotating.deform_point(v, &blended) - expected).norm(), 0.0, 1e-12);
  // The blended rotation: w_0 R_0 + (1 - w_0) I.
  const Eigen::Matrix3d expected_rotation =
      w[0] * q[0].toRotationMatrix() + (1 - w[0]) * Eigen::Matrix3d::Identity();
  EXPECT_NEAR((blended - expected_rotation).norm(), 0.0, 1e-12);

  // Translation-only nodes (the seed's Kimera-Multi simplification, R_j = I): v + sum_j w_j (0,j,0)
  // = (0.5, (36 + 32 + 12) / 92, 0).
  const std::vector<Eigen::Quaterniond> identity(g.size(), Eigen::Quaterniond::Identity());
  const Interpolator translating(g, t, identity, 4);
  EXPECT_NEAR((translating.deform_point(v) - Eigen::Vector3d(0.5, 80 / 92.0, 0)).norm(), 0.0,
              1e-12);
}

TEST(DeformationEnergy, Eq11CostByHand) {
  // Two nodes g_0 = 0, g_1 = (1, 0, 0) joined by one edge, one keyframe at the identity (odometry
  // and optimised) observing both. State: keyframe shifted by (0.1, 0, 0), node 1 at (1.2, 0, 0),
  // node 0 in place and turned 90 degrees about z. Ceres' cost is half the sum of squares:
  //   anchor:      2 * 0.1^2                                         = 0.02
  //   rigidity:    0->1: R_0 (1,0,0) + t_0 - t_1 = (-1.2, 1, 0): 3 * 2.44; 1->0: (0.2,0,0): 3 *
  //   0.04 observation: l=0: (0.1,0,0), l=1: (1,0,0) + (0.1,0,0) - (1.2,0,0): 5 * (0.01 + 0.01)
  const std::vector<Eigen::Vector3d> g = {{0, 0, 0}, {1, 0, 0}};
  const std::vector<std::pair<std::uint32_t, std::uint32_t>> edges = {{0, 1}};
  Keyframe kf;
  kf.T_odom_camera = Pose::Identity();
  kf.T_world_camera_optimised = Pose::Identity();
  const std::vector<Keyframe> keyframes = {kf};
  const std::vector<std::vector<std::uint32_t>> observed = {{0, 1}};
  DeformationOptions options;
  options.anchor_weight = 2;
  options.rigidity_weight = 3;
  options.observation_weight = 5;
  const auto cost_of = [&](bool node_rotations) {
    options.node_rotations = node_rotations;
    EnergyVariables x;
    x.keyframe_rotations = {Eigen::Quaterniond::Identity()};
    x.keyframe_translations = {Eigen::Vector3d(0.1, 0, 0)};
    x.node_rotations = {Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
                        Eigen::Quaterniond::Identity()};
    x.node_translations = {Eigen::Vector3d::Zero(), Eigen::Vector3d(1.2, 0, 0)};
    ceres::Problem problem;
    add_deformation_energy({g, edges, keyframes, observed}, options, x, problem);
    EXPECT_EQ(problem.NumResidualBlocks(), 5);  // 1 anchor, 2 directed edges, 2 observations
    EXPECT_EQ(problem.IsParameterBlockConstant(x.node_rotations[0].coeffs().data()),
              !node_rotations);
    double cost = 0;
    problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
    return cost;
  };
  const double expected = 0.5 * (2 * 0.01 + 3 * (2.44 + 0.04) + 5 * (0.01 + 0.01));
  EXPECT_NEAR(cost_of(true), expected, 1e-12);
  // Held constant, the rotation still enters the cost at its value.
  EXPECT_NEAR(cost_of(false), expected, 1e-12);
}

TEST_F(DeformTest, GraphWeightsSumToOneWithKNearestNodes) {
  const TriangleMesh mesh = wall_mesh();
  const DeformationGraph graph =
      DeformationGraph::build(mesh, keyframes_along_wall(), test_camera());
  for (const Eigen::Vector3d& v :
       {Eigen::Vector3d(3.13, 2.0, 0.27), Eigen::Vector3d(-0.9, 2.0, 0.7)}) {
    const std::vector<NodeWeight> weights = graph.interpolation_weights(v);
    ASSERT_EQ(weights.size(), 4u);
    double sum = 0;
    for (const NodeWeight& nw : weights) sum += nw.weight;
    EXPECT_NEAR(sum, 1.0, 1e-12);  // normalised in double
  }
}

TEST_F(DeformTest, MeshWithFewerThanKPlusOneNodesIsStillCorrected) {
  // A 0.4 m patch on a 0.5 m grid: at most 8 cells, here fewer than 5 nodes for most offsets.
  const TriangleMesh mesh = grid_mesh({0.05, 2.0, 0.05}, Eigen::Vector3d::UnitX(),
                                      Eigen::Vector3d::UnitZ(), 10, 10, 0.04);
  std::vector<Keyframe> keyframes(1);
  keyframes[0].T_odom_camera = camera_looking_along_y({0.2, 0, 0.2});
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(0.1, -0.05, 0.02);
  keyframes[0].T_world_camera_optimised = T * keyframes[0].T_odom_camera;
  DeformationGraph graph = DeformationGraph::build(mesh, keyframes, test_camera());
  ASSERT_LT(graph.num_nodes(), 5u);
  graph.optimize();
  const TriangleMesh out = graph.deform(mesh);
  double worst = 0;
  for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
    ASSERT_TRUE(out.vertices[i].allFinite());
    worst = std::max(worst,
                     (out.vertices[i].cast<double>() - T * mesh.vertices[i].cast<double>()).norm());
  }
  EXPECT_LT(worst, 1e-4);  // a translation is exact (as in the rigid test), whatever the node count
}

TEST_F(DeformTest, SameResultWhateverTheThreadCount) {
  const TriangleMesh mesh = wall_mesh();
  std::vector<Keyframe> keyframes = keyframes_along_wall();
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    Pose drift = Pose::Identity();
    drift.linear() = Eigen::AngleAxisd(0.002 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    drift.translation() = Eigen::Vector3d(0.01 * i, 0.005 * i, 0);
    keyframes[i].T_world_camera_optimised = drift * keyframes[i].T_odom_camera;
  }
  std::vector<TriangleMesh> results;
  for (int threads : {1, 2}) {
    DeformationOptions options;
    options.num_threads = threads;
    options.node_rotations = true;
    DeformationGraph graph = DeformationGraph::build(mesh, keyframes, test_camera(), options);
    graph.optimize();
    results.push_back(graph.deform(mesh));
  }
  EXPECT_EQ(max_distance(results[0], results[1]), 0.0);  // bit for bit
}

TEST_F(DeformTest, NodesBehindAWallAreNotObserved) {
  // Wall A at y = 2 hides wall B at y = 4 from a camera at the origin looking along +y; both are
  // in the frustum and depth range.
  TriangleMesh mesh =
      grid_mesh({-2, 2, -1.5}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), 100, 75, 0.04);
  const std::size_t wall_a_vertices = mesh.num_vertices();
  const TriangleMesh behind =
      grid_mesh({-1, 4, -0.5}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), 50, 25, 0.04);
  append_mesh(mesh, behind);
  ASSERT_GT(mesh.num_vertices(), wall_a_vertices);
  std::vector<Keyframe> keyframes(1);
  keyframes[0].T_odom_camera = camera_looking_along_y({0, 0, 0});
  keyframes[0].T_world_camera_optimised = keyframes[0].T_odom_camera;
  const DeformationGraph graph = DeformationGraph::build(mesh, keyframes, test_camera());
  std::size_t seen_a = 0, seen_b = 0;
  for (std::uint32_t l : graph.observed_nodes()[0]) {
    (graph.node_positions()[l].y() > 3 ? seen_b : seen_a)++;
  }
  EXPECT_GT(seen_a, 10u);  // about 5 x 4 cells of wall A fall in the frustum
  // Wall B is a separate piece that nobody sees: it is linked only through the fallback.
  EXPECT_EQ(graph.stats().num_fallback_observations, seen_b);
  std::size_t nodes_b = 0;
  for (const Eigen::Vector3d& g : graph.node_positions()) nodes_b += g.y() > 3;
  EXPECT_EQ(seen_b, nodes_b);
  EXPECT_GT(nodes_b, 0u);
}

// The bent-trajectory test: a robot drives 10 m along a wall while its odometry drifts in yaw and
// translation; the wall fused along the drifting trajectory is bent. Corrected with the true
// trajectory it must end near the true wall.
struct BentWallResult {
  double mean_before = 0, mean_after = 0, max_after = 0;
  Eigen::Vector3f worst_vertex = Eigen::Vector3f::Zero();  ///< true position of the worst vertex
};

BentWallResult bent_wall(bool node_rotations) {
  const PinholeCamera camera = test_camera();
  const TriangleMesh truth = wall_mesh();
  // Drift after s metres: yaw 0.3 deg/m about the start, translation 1 %/m: 0.58 m at the end.
  auto drift = [](double s) {
    Pose D = Pose::Identity();
    D.linear() =
        Eigen::AngleAxisd(0.3 * kPi / 180 * s, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    D.translation() = Eigen::Vector3d(0.006, -0.008, 0.003) * s;
    return D;
  };
  std::vector<StampedPose> odometry;
  std::vector<Pose> true_poses;
  for (int f = 0; f <= 100; ++f) {
    const double s = 0.1 * f;
    true_poses.push_back(camera_looking_along_y({s, 0, 0}));
    odometry.push_back({s, drift(s) * true_poses.back()});
  }
  // "Fusion": each vertex lands at the mean of where the frames that saw it put it (a TSDF's
  // weighted average with equal weights).
  TriangleMesh fused = truth;
  for (std::size_t v = 0; v < truth.num_vertices(); ++v) {
    const Eigen::Vector3d p = truth.vertices[v].cast<double>();
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int seen = 0;
    for (std::size_t f = 0; f < true_poses.size(); ++f) {
      const Eigen::Vector3d c = true_poses[f].inverse() * p;
      const Eigen::Vector2d uv = camera.project(c);
      if (c.z() <= 0 || !camera.contains(uv.x(), uv.y())) continue;
      sum += drift(odometry[f].timestamp) * p;
      ++seen;
    }
    if (seen > 0) fused.vertices[v] = (sum / seen).cast<float>();
  }

  std::vector<Keyframe> keyframes;
  for (std::size_t i : select_keyframes(Trajectory(odometry))) {
    keyframes.push_back({odometry[i].timestamp, odometry[i].pose, true_poses[i]});
  }
  DeformationOptions options;
  options.node_rotations = node_rotations;
  DeformationGraph graph = DeformationGraph::build(fused, keyframes, camera, options);
  graph.optimize();
  const TriangleMesh corrected = graph.deform(fused);

  BentWallResult r;
  for (std::size_t v = 0; v < truth.num_vertices(); ++v) {
    r.mean_before += (fused.vertices[v] - truth.vertices[v]).norm();
    const double after = (corrected.vertices[v] - truth.vertices[v]).norm();
    r.mean_after += after;
    if (after > r.max_after) {
      r.max_after = after;
      r.worst_vertex = truth.vertices[v];
    }
  }
  r.mean_before /= truth.num_vertices();
  r.mean_after /= truth.num_vertices();
  std::printf(
      "bent wall (node rotations %s): mean error %.4f m -> %.4f m, max after %.4f m at x = %.2f, "
      "z = %.2f\n",
      node_rotations ? "on" : "off", r.mean_before, r.mean_after, r.max_after, r.worst_vertex.x(),
      r.worst_vertex.z());
  return r;
}

TEST_F(DeformTest, BentWallEndsCloserToTheTrueWall) {
  const BentWallResult r = bent_wall(/*node_rotations=*/true);  // the default
  EXPECT_GT(r.mean_before, 0.15);  // the drift really bends the wall (0.153 m measured)
  // Measured 1.2 mm mean, 6.5 mm max: the bounds leave 2.5x for solver and platform differences
  // and are still 50x under the error before correction.
  EXPECT_LT(r.mean_after, 0.003);
  EXPECT_LT(r.max_after, 0.015);
}

TEST_F(DeformTest, BentWallWithTranslationOnlyNodes) {
  const BentWallResult r = bent_wall(/*node_rotations=*/false);
  // Measured 3.3 mm mean, 42 mm max (at the wall's ends, where the yaw has turned most and the
  // nodes cannot turn): bounds with 1.5-2x margin.
  EXPECT_LT(r.mean_after, 0.006);
  EXPECT_LT(r.max_after, 0.065);
}

TEST(SelectKeyframes, ByStrideAndByMotion) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < 11; ++i) {
    Pose p = Pose::Identity();
    p.translation() = Eigen::Vector3d(0.1 * i, 0, 0);
    poses.push_back({double(i), p});
  }
  KeyframeSelection stride;
  stride.stride = 4;
  EXPECT_EQ(select_keyframes(Trajectory(poses), stride), (std::vector<std::size_t>{0, 4, 8, 10}));
  KeyframeSelection motion;
  motion.min_translation = 0.25;
  // 0.1 m steps (rounded in binary): a keyframe when 0.3 m from the last, plus the last pose.
  EXPECT_EQ(select_keyframes(Trajectory(poses), motion),
            (std::vector<std::size_t>{0, 3, 6, 9, 10}));
  // Turning in place also makes keyframes.
  std::vector<StampedPose> turning;
  for (int i = 0; i < 5; ++i) {
    Pose p = Pose::Identity();
    p.linear() = Eigen::AngleAxisd(0.2 * i, Eigen::Vector3d::UnitY()).toRotationMatrix();
    turning.push_back({double(i), p});
  }
  EXPECT_EQ(select_keyframes(Trajectory(turning)), (std::vector<std::size_t>{0, 2, 4}));
  KeyframeSelection bad;
  bad.min_translation = 0;
  EXPECT_THROW(select_keyframes(Trajectory(poses), bad), InputError);
}

TEST(MergeRobotMeshes, KeepsRobotIdsAndReindexesTriangles) {
  const TriangleMesh a =
      grid_mesh({0, 0, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), 2, 2, 1);
  TriangleMesh b =
      grid_mesh({5, 0, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), 1, 1, 1);
  b.colors.clear();
  const TriangleMesh merged = merge_robot_meshes({a, b});
  ASSERT_EQ(merged.num_vertices(), 13u);
  ASSERT_EQ(merged.robot_ids.size(), 13u);
  EXPECT_EQ(merged.robot_ids[8], 0);
  EXPECT_EQ(merged.robot_ids[9], 1);
  EXPECT_EQ(merged.triangles[8], b.triangles[0] + Eigen::Vector3i::Constant(9));
  EXPECT_EQ(merged.colors[0], a.colors[0]);
  EXPECT_EQ(merged.colors[9], Rgb8(128, 128, 128));  // b had none: grey
  const TriangleMesh by_robot = merge_robot_meshes({a, b}, {true});
  EXPECT_EQ(by_robot.colors[0], robot_color(0));
  EXPECT_EQ(by_robot.colors[12], robot_color(1));
  EXPECT_NE(robot_color(0), robot_color(1));
  TriangleMesh broken = b;
  broken.triangles.emplace_back(0, 1, 99);
  EXPECT_THROW(merge_robot_meshes({a, broken}), InputError);
}

TEST(DeformErrors, BadInputIsAnInputError) {
  TriangleMesh mesh = wall_mesh(0.2);
  const std::vector<Keyframe> keyframes = keyframes_along_wall();
  EXPECT_THROW(DeformationGraph::build(mesh, {}, test_camera()), InputError);
  DeformationOptions bad;
  bad.k = 0;
  EXPECT_THROW(DeformationGraph::build(mesh, keyframes, test_camera(), bad), InputError);
  EXPECT_THROW(DeformationGraph::build(mesh, keyframes, PinholeCamera{}), InputError);
  std::vector<Keyframe> nan_keyframes = keyframes;
  nan_keyframes[3].T_world_camera_optimised.translation().x() = std::nan("");
  EXPECT_THROW(DeformationGraph::build(mesh, nan_keyframes, test_camera()), InputError);
  mesh.vertices[5].x() = std::nanf("");
  EXPECT_THROW(DeformationGraph::build(mesh, keyframes, test_camera()), InputError);
  // An empty mesh builds an empty graph whose deformation of an empty mesh is empty.
  DeformationGraph empty = DeformationGraph::build(TriangleMesh{}, {}, test_camera());
  empty.optimize();
  EXPECT_EQ(empty.deform(TriangleMesh{}).num_vertices(), 0u);
}

}  // namespace
}  // namespace mm::deform
