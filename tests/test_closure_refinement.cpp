// Tests of the loop-closure refinement (closure_refinement.h): ICP between the two depth frames of
// each kept closure, on a small synthetic dataset made here. One test per gate a registration
// must pass to be used (overlap, conditioning, convergence, the change limits), the mean
// chi-square gate over all of them, and the early exit after the first sample.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include "fusion_scene.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pipeline/closure_refinement.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/pose_graph_builder.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "small_synthetic.h"
#include "temp_dir.h"

using namespace mm;
using namespace mm::pipeline;

namespace {

/// A small synthetic dataset with inlier closures only, its pose graph and its true poses.
struct ClosureFixture {
  explicit ClosureFixture(const std::string& name) : dir("closure_refinement_" + name) {
    Progress::set_enabled(false);
    synth::SynthOptions options = test::small_synthetic();
    options.closures.outlier_ratio = 0.0;
    synth::generate_synthetic_dataset(dir / "data", options);
    manifest = load_dataset(dir / "data");
    closures = read_numbered_closures(*manifest.loop_closures);
    for (const RobotRecording& robot : manifest.robots) {
      const Trajectory odometry = read_tum_trajectory(*robot.odometry);
      std::vector<double> keyframes;
      for (std::size_t i = 0; i < odometry.size(); i += 10)
        keyframes.push_back(odometry.poses()[i].timestamp);
      inputs.push_back({robot.id, odometry, keyframes, {}});
      truth.emplace(robot.id, read_tum_trajectory(*robot.groundtruth));
    }
    rebuild();
  }

  void rebuild() {
    built = build_pose_graph(inputs, closures, *manifest.loop_closures, PoseGraphNoise{});
  }

  /// Every closure moved by `offset` (in its frame j's camera).
  void offset_closures(const Pose& offset) {
    for (NumberedClosure& c : closures) c.closure.T_ci_cj = c.closure.T_ci_cj * offset;
    rebuild();
  }

  /// Rms error of the graph's closure measurements against the true relative poses.
  std::pair<double, double> closure_error_m_deg(const PoseGraph& graph) const {
    double t2 = 0, r2 = 0;
    for (std::size_t c = 0; c < built.edge_of_closure.size(); ++c) {
      const LoopClosure& lc = closures[built.closure_of_edge[c]].closure;
      const Pose T_true =
          truth.at(lc.robot_i).at(lc.stamp_i)->inverse() * *truth.at(lc.robot_j).at(lc.stamp_j);
      const Pose& measured = graph.edges[built.edge_of_closure[c]].measurement;
      t2 += (measured.translation() - T_true.translation()).squaredNorm();
      const double deg = rotation_angle_between(measured, T_true) * 180.0 / M_PI;
      r2 += deg * deg;
    }
    const double n = double(built.edge_of_closure.size());
    return {std::sqrt(t2 / n), std::sqrt(r2 / n)};
  }

  ClosureRefinementConfig config() const {
    ClosureRefinementConfig c;
    c.icp.prior_translation_sigma = PoseGraphNoise{}.loop_translation_sigma;
    c.icp.prior_rotation_sigma = PoseGraphNoise{}.loop_rotation_sigma;
    return c;
  }

  /// Refines every closure (all flagged inliers) of a copy of the graph under `c`.
  ClosureRefinementStats refine(const ClosureRefinementConfig& c,
                                PoseGraph* refined = nullptr) const {
    PoseGraph graph = built.graph;
    const std::vector<bool> inlier(graph.edges.size(), true);
    const ClosureRefinementStats stats =
        refine_loop_closures(graph, built, closures, inlier, manifest.robots, c);
    if (refined) *refined = graph;
    return stats;
  }

  /// Every measurement and information of `graph` is the built graph's, bit for bit.
  bool unchanged(const PoseGraph& graph) const {
    for (std::size_t e = 0; e < graph.edges.size(); ++e) {
      if (!graph.edges[e].measurement.isApprox(built.graph.edges[e].measurement, 0.0)) return false;
      if (graph.edges[e].information != built.graph.edges[e].information) return false;
    }
    return true;
  }

  test::TempDir dir;
  DatasetManifest manifest;
  std::vector<NumberedClosure> closures;
  std::vector<RobotOdometry> inputs;
  std::map<std::string, Trajectory> truth;
  BuiltPoseGraph built;
};

TEST(ClosureRefinement, RefinedClosuresAreNearerTheTruth) {
  ClosureFixture f("refine");
  ASSERT_GT(f.built.edge_of_closure.size(), 5u);
  PoseGraph graph;
  const ClosureRefinementStats stats = f.refine(f.config(), &graph);
  EXPECT_TRUE(stats.applied);
  EXPECT_GT(stats.refined, stats.attempted / 2);
  const auto [t_before, r_before] = f.closure_error_m_deg(f.built.graph);
  const auto [t_after, r_after] = f.closure_error_m_deg(graph);
  // The synthetic closures are 3 mm and 0.2 degrees off per axis; ICP on the two frames' depth
  // (Kinect-like noise) halves the rotation error at the 160 x 120 of this test (measured 0.33 ->
  // 0.17 degrees, 4.1 -> 3.7 mm rms; on the full dataset's 320 x 240 a third: 0.34 -> 0.105
  // degrees, 5.2 -> 3.5 mm, see ClosureRefinementConfig).
  EXPECT_LT(r_after, 0.7 * r_before) << r_before << " -> " << r_after << " degrees";
  EXPECT_LT(t_after, t_before) << t_before << " -> " << t_after << " m";
}

TEST(ClosureRefinement, RegistrationsThatDisagreeWithTheClosuresAreNotUsed) {
  // Every closure 4 cm off along its camera's x, against a stated noise of 5 mm: a systematic
  // disagreement between depth and poses such as 7-Scenes has (13 mm, 0.6 degrees). ICP
  // pulls each closure back by centimetres, far more than the noise allows on average (mean chi2
  // 9.4 at 3 cm), and the graph must be left as measured rather than mixed.
  ClosureFixture f("refine_disagree");
  Pose offset = Pose::Identity();
  offset.translation() = Eigen::Vector3d(0.04, 0.0, 0.0);
  f.offset_closures(offset);
  const ClosureRefinementConfig config = f.config();
  PoseGraph graph;
  const ClosureRefinementStats stats = f.refine(config, &graph);
  EXPECT_FALSE(stats.applied);
  EXPECT_GT(stats.mean_change_chi2, stats.max_mean_change_chi2);
  EXPECT_TRUE(f.unchanged(graph));
}

TEST(ClosureRefinement, OutliersAreNotRefined) {
  ClosureFixture f("refine_outliers");
  PoseGraph graph = f.built.graph;
  std::vector<bool> inlier(graph.edges.size(), true);
  for (std::size_t e : f.built.edge_of_closure) inlier[e] = false;
  const ClosureRefinementStats stats =
      refine_loop_closures(graph, f.built, f.closures, inlier, f.manifest.robots, f.config());
  EXPECT_EQ(stats.attempted, 0u);
  EXPECT_EQ(stats.refined, 0u);
  EXPECT_TRUE(f.unchanged(graph));
}

// ------------------------------------------------------------------------ one test per gate
//
// The gates are tried in order (overlap, conditioning, convergence, change limits), each on its
// own: its bound is set past every registration's value, and every closure that reaches the gate
// must stop there, be counted there, and be kept as measured. At the defaults, 4 of this
// dataset's 14 closures are ill-conditioned (their frames see mostly one wall) and the other 10
// pass every gate (measured).

/// The defaults' outcome on this dataset, with its closures all found and registered.
ClosureRefinementStats defaults_of(const ClosureFixture& f) {
  const ClosureRefinementStats s = f.refine(f.config());
  EXPECT_EQ(s.attempted, f.built.edge_of_closure.size());
  EXPECT_EQ(s.missing_frame, 0u);
  EXPECT_GT(s.refined, s.attempted / 2)
      << "low overlap " << s.low_overlap << ", ill-conditioned " << s.ill_conditioned
      << ", not converged " << s.not_converged << ", moved too far " << s.moved_too_far;
  return s;
}

TEST(ClosureRefinementGates, LowOverlapKeepsTheMeasuredClosure) {
  const ClosureFixture f("gate_overlap");
  const ClosureRefinementStats defaults = defaults_of(f);
  EXPECT_EQ(defaults.low_overlap, 0u);
  ClosureRefinementConfig config = f.config();
  // No two frames of a moving camera pair every sample.
  config.min_overlap = 0.999;
  PoseGraph graph;
  const ClosureRefinementStats s = f.refine(config, &graph);
  EXPECT_EQ(s.low_overlap, s.attempted);
  EXPECT_EQ(s.refined, 0u);
  EXPECT_FALSE(s.applied);
  EXPECT_TRUE(f.unchanged(graph));
}

TEST(ClosureRefinementGates, IllConditionedKeepsTheMeasuredClosure) {
  const ClosureFixture f("gate_conditioning");
  const ClosureRefinementStats defaults = defaults_of(f);
  // Frames that see mostly one plane hold the sliding directions weakly: measured 4 of 14 here.
  EXPECT_GT(defaults.ill_conditioned, 0u);
  EXPECT_LT(defaults.ill_conditioned, defaults.attempted / 2);
  ClosureRefinementConfig config = f.config();
  // The conditioning is at most 1 (IcpResult): above it, no registration holds every direction.
  config.min_conditioning = 1.5;
  PoseGraph graph;
  const ClosureRefinementStats s = f.refine(config, &graph);
  EXPECT_EQ(s.ill_conditioned, s.attempted - defaults.low_overlap);
  EXPECT_EQ(s.refined, 0u);
  EXPECT_TRUE(f.unchanged(graph));
}

TEST(ClosureRefinementGates, UnconvergedKeepsTheMeasuredClosure) {
  const ClosureFixture f("gate_convergence");
  const ClosureRefinementStats defaults = defaults_of(f);
  EXPECT_EQ(defaults.not_converged, 0u);
  ClosureRefinementConfig config = f.config();
  // One iteration from a start 3 mm and 0.2 degrees off moves more than the 0.1 mm convergence
  // step: no registration has settled.
  config.icp.max_iterations = 1;
  PoseGraph graph;
  const ClosureRefinementStats s = f.refine(config, &graph);
  EXPECT_GT(s.not_converged, 0u);
  EXPECT_EQ(s.not_converged + s.low_overlap + s.ill_conditioned, s.attempted);
  EXPECT_EQ(s.refined, 0u);
  EXPECT_TRUE(f.unchanged(graph));
}

TEST(ClosureRefinementGates, ChangesBeyondTheLimitsKeepTheMeasuredClosure) {
  const ClosureFixture f("gate_limits");
  const ClosureRefinementStats defaults = defaults_of(f);
  // The defaults, 5 cm and 3 degrees, are far above what ICP changes here (measured means 3.1
  // mm, 0.24 degrees): nothing is refused by them.
  EXPECT_EQ(f.config().max_translation_change, 0.05);
  EXPECT_EQ(f.config().max_rotation_change_deg, 3.0);
  EXPECT_EQ(defaults.moved_too_far, 0u);
  EXPECT_LT(defaults.mean_translation_change, 0.01);
  EXPECT_LT(defaults.mean_rotation_change_deg, 0.6);
  const std::size_t reaching = defaults.refined;  // the registrations that reach this gate

  // A limit below the mean change refuses some closures and keeps only changes within it.
  ClosureRefinementConfig config = f.config();
  config.max_translation_change = 0.5 * defaults.mean_translation_change;
  ClosureRefinementStats s = f.refine(config);
  EXPECT_GT(s.moved_too_far, 0u);
  EXPECT_EQ(s.moved_too_far + s.refined, reaching);
  EXPECT_LE(s.mean_translation_change, config.max_translation_change);

  config = f.config();
  config.max_rotation_change_deg = 0.5 * defaults.mean_rotation_change_deg;
  s = f.refine(config);
  EXPECT_GT(s.moved_too_far, 0u);
  EXPECT_EQ(s.moved_too_far + s.refined, reaching);
  EXPECT_LE(s.mean_rotation_change_deg, config.max_rotation_change_deg);

  // Below every change: nothing is used, the graph stays as measured.
  config = f.config();
  config.max_translation_change = 1e-9;
  PoseGraph graph;
  s = f.refine(config, &graph);
  EXPECT_EQ(s.moved_too_far, reaching);
  EXPECT_EQ(s.refined, 0u);
  EXPECT_TRUE(f.unchanged(graph));
}

TEST(ClosureRefinementGates, ASampleThatClearlyDisagreesEndsTheRegistrations) {
  // The 4 cm disagreement of RegistrationsThatDisagreeWithTheClosuresAreNotUsed: a sample of 8
  // already shows it (mean chi2 above the bound for its number), so only those 8 are registered.
  // (A sample of 4 did not; the bound grows as the number falls: 16.8 for one closure.)
  ClosureFixture f("gate_sample");
  Pose offset = Pose::Identity();
  offset.translation() = Eigen::Vector3d(0.04, 0.0, 0.0);
  f.offset_closures(offset);
  const std::size_t n = f.built.edge_of_closure.size();
  ASSERT_GT(n, 10u);
  ClosureRefinementConfig config = f.config();
  config.sample_size = 8;
  const ClosureRefinementStats sampled = f.refine(config);
  EXPECT_EQ(sampled.attempted, 8u);
  EXPECT_FALSE(sampled.applied);
  EXPECT_GT(sampled.mean_change_chi2, sampled.max_mean_change_chi2);
  // A sample as large as the file registers every closure, with the same verdict.
  config.sample_size = n;
  const ClosureRefinementStats all = f.refine(config);
  EXPECT_EQ(all.attempted, n);
  EXPECT_FALSE(all.applied);
}

TEST(ClosureRefinementGates, ASampleThatAgreesGoesOnToEveryClosure) {
  const ClosureFixture f("gate_sample_agree");
  const std::size_t n = f.built.edge_of_closure.size();
  ASSERT_GT(n, 8u);
  ClosureRefinementConfig config = f.config();
  config.sample_size = 4;
  const ClosureRefinementStats s = f.refine(config);
  EXPECT_EQ(s.attempted, n);
  EXPECT_TRUE(s.applied);
  // The sample changes which closures are registered first, not the result.
  const ClosureRefinementStats whole = defaults_of(f);
  EXPECT_EQ(whole.refined, s.refined);
  EXPECT_DOUBLE_EQ(whole.mean_change_chi2, s.mean_change_chi2);
}

// ------------------------------------------------------------------------ a corridor
//
// A floor and two long walls along x: two views of it hold every motion but sliding along x. An
// end wall with a box against it, seen from the other end, holds all six.

/// Two robots, each with a keyframe in the corridor (stamp 100) and one at the end (stamp 101),
/// their odometry exact and held tightly, and their depth frames rendered with Kinect-like noise.
class CorridorPair {
 public:
  CorridorPair() : dir_("closure_refinement_corridor") {
    Progress::set_enabled(false);
    PinholeCamera camera = test::test_camera();
    camera.depth_scale = 5000.0;
    truth_ = {{test::look_at({4.0, 1.4, 1.2}, {4.3, 0.0, 0.4}),
               test::look_at({1.4, 1.3, 1.2}, {0.3, 0.2, 0.3})},
              {test::look_at({4.15, 1.3, 1.25}, {4.5, 0.0, 0.35}),
               test::look_at({1.5, 1.2, 1.25}, {0.35, 0.25, 0.25})}};
    const test::Plane floor{Eigen::Vector3d::UnitZ(), 0.0}, wall{Eigen::Vector3d::UnitY(), 0.0},
        far_wall{Eigen::Vector3d::UnitY(), 2.0}, end_wall{Eigen::Vector3d::UnitX(), 0.0};
    const test::Box box{{0.2, 0.0, 0.0}, {0.6, 0.5, 0.5}};
    std::mt19937 rng(3);
    std::normal_distribution<double> unit(0.0, 1.0);
    for (std::size_t r = 0; r < 2; ++r) {
      RobotRecording& robot = robots_.emplace_back();
      robot.id = std::string(1, char('a' + r));
      robot.camera = camera;
      robot.sequence_dir = dir_ / robot.id;
      std::filesystem::create_directories(robot.sequence_dir / "depth");
      std::ofstream list(robot.sequence_dir / "depth.txt");
      std::vector<StampedPose> poses;
      for (std::size_t k = 0; k < 2; ++k) {
        DepthImage depth =
            test::render_depth(camera, truth_[r][k], floor, wall, far_wall, end_wall, box);
        for (float& z : depth.data) {
          if (z > 0) z += float((0.0012 + 0.0019 * (z - 0.4) * (z - 0.4)) * unit(rng));
        }
        const std::string name = "depth/" + std::to_string(k) + ".png";
        write_depth_png(robot.sequence_dir / name, depth, camera.depth_scale);
        list << 100 + k << " " << name << "\n";
        poses.push_back({100.0 + double(k), truth_[r][k]});
      }
      inputs_.push_back({robot.id, Trajectory(poses), {100.0, 101.0}, {}});
    }
  }

  /// The true pose of robot r's keyframe k relative to robot a's keyframe k.
  Pose true_relative(std::size_t k) const { return truth_[0][k].inverse() * truth_[1][k]; }
  /// The corridor's axis in robot b's first camera (the closure's tangent is b's camera).
  Eigen::Vector3d axis_in_b() const { return in_b(Eigen::Vector3d::UnitX()); }
  /// A world direction in robot b's first camera.
  Eigen::Vector3d in_b(const Eigen::Vector3d& world) const {
    return truth_[1][0].linear().transpose() * world;
  }
  Eigen::Vector3d axis_in_a() const { return truth_[0][0].linear().transpose().col(0); }

  /// The graph of the two closures a-b: in the corridor, measured `slide` metres off along its
  /// axis, and at the end, exact; the odometry held to a millimetre.
  BuiltPoseGraph graph(double slide) {
    closures_.clear();
    for (std::size_t k = 0; k < 2; ++k) {
      LoopClosure c{"a", 100.0 + double(k), "b", 100.0 + double(k), true_relative(k), 0};
      if (k == 0) c.T_ci_cj.translation() += slide * axis_in_a();
      closures_.push_back({c, k + 1, std::nullopt});
    }
    PoseGraphNoise noise;
    noise.odometry_translation_sigma = noise.odometry_rotation_sigma = 5e-5;
    noise.odometry_translation_sigma_per_sqrt_m = noise.odometry_rotation_sigma_per_sqrt_m = 5e-5;
    return build_pose_graph(inputs_, closures_, dir_ / "loop_closures.txt", noise);
  }

  ClosureRefinementStats refine(const BuiltPoseGraph& built, PoseGraph& graph) const {
    graph = built.graph;
    ClosureRefinementConfig config;
    return refine_loop_closures(graph, built, closures_,
                                std::vector<bool>(graph.edges.size(), true), robots_, config);
  }

  /// How far the solve of `graph` leaves b's corridor keyframe from the truth, along the axis.
  double solved_slide(const BuiltPoseGraph& built, const PoseGraph& graph) const {
    pgo::PgoOptions options;
    options.robust = pgo::Robust::kNone;
    const pgo::PgoResult solved = pgo::optimize_pose_graph(graph, options);
    const Key a0 = built.nodes.at("a")[0].key, b0 = built.nodes.at("b")[0].key;
    const Pose relative = solved.graph.vertices.at(a0).inverse() * solved.graph.vertices.at(b0);
    return (relative.translation() - true_relative(0).translation()).dot(axis_in_a());
  }

 private:
  test::TempDir dir_;
  std::vector<std::vector<Pose>> truth_;
  std::vector<RobotRecording> robots_;
  std::vector<RobotOdometry> inputs_;
  std::vector<NumberedClosure> closures_;
};

TEST(ClosureRefinementCorridor, TheInformationIsSmallAlongTheCorridorAndTheSolveDoesNotSlide) {
  CorridorPair corridor;
  // The corridor closure 3 cm off along the axis, which its two frames cannot see.
  const BuiltPoseGraph built = corridor.graph(0.03);
  PoseGraph refined;
  const ClosureRefinementStats stats = corridor.refine(built, refined);
  ASSERT_TRUE(stats.applied);
  EXPECT_EQ(stats.refined, 2u);
  const PoseGraphEdge& in_corridor = refined.edges.at(built.edge_of_closure[0]);

  // Its refined information: along the axis the closure's own 5 mm is nearly all that is known
  // (measured 4.2 mm; 2.2 mm while the normals' noise counted as information); across it, the
  // wall's and the floor's normals, the pairs hold it to a millimetre or less (measured 0.6 and
  // 0.9 mm, marginals that include the rotations' share).
  const Eigen::Matrix3d covariance = in_corridor.information.inverse().topLeftCorner<3, 3>();
  const auto sigma_along = [&](const Eigen::Vector3d& direction) {
    return std::sqrt(direction.dot(covariance * direction));
  };
  const double along = sigma_along(corridor.axis_in_b());
  EXPECT_GT(along, 0.8 * PoseGraphNoise{}.loop_translation_sigma);
  EXPECT_LT(sigma_along(corridor.in_b(Eigen::Vector3d::UnitY())), 0.25 * along);
  EXPECT_LT(sigma_along(corridor.in_b(Eigen::Vector3d::UnitZ())), 0.25 * along);
  // ICP did not slide along the axis either (the prior holds it where it was measured).
  const Pose change = built.graph.edges.at(built.edge_of_closure[0]).measurement.inverse() *
                      in_corridor.measurement;
  EXPECT_LT(std::abs(change.translation().dot(corridor.axis_in_b())), 0.002)
      << change.translation().transpose();

  // The solve: the end closure, which sees the box and the end wall, places b along the axis;
  // the corridor closure's 3 cm there weighs only its own 5 mm against the end's measurement.
  // Measured 0.9 mm from the truth; weighed as measured (5 mm each way for both) the solve
  // splits the difference: 15.0 mm.
  const double slide = corridor.solved_slide(built, refined);
  EXPECT_LT(std::abs(slide), 0.003) << "measured " << slide;
  const double as_measured = corridor.solved_slide(built, built.graph);
  EXPECT_GT(std::abs(as_measured), 0.01) << "measured " << as_measured;
}

}  // namespace
