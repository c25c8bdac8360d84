// Tests of mm_pgo: the chordal residual and its Jacobian, SE-Sync weights, chordal initialisation,
// the TLS pieces of GNC, robust optimisation, Kimera-Multi robust initialisation, trajectory
// metrics, and bad input.

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/pgo/chordal_init.h"
#include "multimesh/pgo/chordal_residual.h"
#include "multimesh/pgo/gnc.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pgo/outliers.h"
#include "multimesh/pgo/robust_init.h"
#include "multimesh/pgo/trajectory_metrics.h"
#include "shared_data.h"

namespace mm::pgo {
namespace {

Pose make_pose(const Eigen::Vector3d& axis_angle, const Eigen::Vector3d& t) {
  Pose p = Pose::Identity();
  if (axis_angle.norm() > 0) {
    p.linear() = Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized()).toRotationMatrix();
  }
  p.translation() = t;
  return p;
}

// The solver's retraction: a rigid motion on the left (chordal_residual.h).
Pose retract(const Pose& p, const Eigen::Matrix<double, 6, 1>& d) {
  const Pose step = make_pose(d.head<3>(), Eigen::Vector3d::Zero());
  Pose q = p;
  q.linear() = step.linear() * p.linear();
  q.translation() = step.linear() * p.translation() + d.tail<3>();
  return q;
}

Eigen::Matrix<double, 6, 6> isotropic_information(double translation, double rotation) {
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  info.topLeftCorner<3, 3>() = translation * Eigen::Matrix3d::Identity();
  info.bottomRightCorner<3, 3>() = rotation * Eigen::Matrix3d::Identity();
  return info;
}

// A helix of poses (a robot circling while climbing), with odometry and loop closures between
// poses one turn apart. Noise: rotation sigma (rad) and translation sigma (m) on every edge.
PoseGraph helix_graph(int poses, double rot_sigma, double trans_sigma, std::uint32_t seed,
                      char robot = 0, std::vector<Pose>* truth = nullptr) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::vector<Pose> gt;
  for (int k = 0; k < poses; ++k) {
    const double a = 2 * M_PI * k / 25;
    gt.push_back(make_pose(Eigen::Vector3d(0.1 * std::sin(a), 0.05, a),
                           Eigen::Vector3d(5 * std::cos(a), 5 * std::sin(a), 0.05 * k)));
  }
  PoseGraph g;
  for (int k = 0; k < poses; ++k) g.vertices[make_key(robot, k)] = gt[k];
  auto add = [&](int i, int j) {
    PoseGraphEdge e;
    e.from = make_key(robot, i);
    e.to = make_key(robot, j);
    const Eigen::Vector3d dr(gauss(rng), gauss(rng), gauss(rng));
    const Eigen::Vector3d dt(gauss(rng), gauss(rng), gauss(rng));
    e.measurement = gt[i].inverse() * gt[j] * make_pose(rot_sigma * dr, trans_sigma * dt);
    e.information = isotropic_information(100, 1000);
    e.kind = classify_edge(e.from, e.to);
    g.edges.push_back(e);
  };
  for (int k = 0; k + 1 < poses; ++k) add(k, k + 1);
  for (int k = 0; k + 25 < poses; k += 2) add(k, k + 25);
  if (truth != nullptr) *truth = gt;
  return g;
}

double max_translation_difference(const PoseGraph& a, const PoseGraph& b) {
  double d = 0;
  for (const auto& [key, pose] : a.vertices) {
    d = std::max(d, (pose.translation() - b.vertices.at(key).translation()).norm());
  }
  return d;
}

class PgoTest : public ::testing::Test {
 protected:
  void SetUp() override { Progress::set_enabled(false); }
};

TEST_F(PgoTest, EdgeWeightsFollowSeSync) {
  // tau = 3 / tr(inv(I_tt)) = 3 / (3 / 10) = 10; kappa = 3 / (2 tr(inv(I_RR))) = 3 / (2 * 3 / 400).
  const EdgeWeights w = edge_weights_from_information(isotropic_information(10, 400));
  EXPECT_NEAR(w.tau, 10, 1e-12);  // exact arithmetic up to rounding
  EXPECT_NEAR(w.kappa, 200, 1e-12);
  Eigen::Matrix<double, 6, 6> info = isotropic_information(1, 1);
  info.topLeftCorner<3, 3>().diagonal() << 1, 2, 4;  // tr(inv) = 1 + 1/2 + 1/4 = 1.75
  EXPECT_NEAR(edge_weights_from_information(info).tau, 3 / 1.75, 1e-12);
}

TEST_F(PgoTest, ResidualSquaredNormIsTheSeedsCost) {
  // A pure rotation error of angle theta about one axis: |R_j - R_i R_ij|_F^2 = 8 sin^2(theta/2).
  const double theta = 0.3;
  const Pose pose_i = make_pose(Eigen::Vector3d(0.2, -0.1, 0.4), Eigen::Vector3d(1, 2, 3));
  const Pose measurement = make_pose(Eigen::Vector3d(0, 0.5, 0), Eigen::Vector3d(0.5, 0, 0));
  const Pose pose_j =
      pose_i * measurement * make_pose(Eigen::Vector3d(theta, 0, 0), Eigen::Vector3d::Zero());
  PoseGraphEdge edge;
  edge.measurement = measurement;
  edge.information = isotropic_information(10, 400);
  ChordalResidual r;
  evaluate_chordal_residual(pose_i, pose_j, measurement, {200, 10}, r);
  const double expected = 200 * 8 * std::pow(std::sin(theta / 2), 2);
  EXPECT_NEAR(r.squaredNorm(), expected, 1e-10 * expected);  // closed form, rounding only
  EXPECT_NEAR(chordal_edge_cost(pose_i, pose_j, edge), expected, 1e-10 * expected);
}

TEST_F(PgoTest, JacobianMatchesNumericDifferentiation) {
  const Pose pose_i = make_pose(Eigen::Vector3d(0.7, -0.2, 1.1), Eigen::Vector3d(1, 2, 3));
  const Pose pose_j = make_pose(Eigen::Vector3d(-0.4, 0.9, 0.1), Eigen::Vector3d(-1, 0.5, 2));
  const Pose z = make_pose(Eigen::Vector3d(0.3, 0.2, -0.5), Eigen::Vector3d(0.3, -0.2, 1));
  const EdgeWeights w{2.0, 3.0};
  ChordalResidual r;
  ChordalJacobian J_i, J_j;
  evaluate_chordal_residual(pose_i, pose_j, z, w, r, &J_i, &J_j);
  ChordalJacobian N_i, N_j;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
    d(k) = h;
    ChordalResidual plus, minus;
    evaluate_chordal_residual(retract(pose_i, d), pose_j, z, w, plus);
    evaluate_chordal_residual(retract(pose_i, -d), pose_j, z, w, minus);
    N_i.col(k) = (plus - minus) / (2 * h);
    evaluate_chordal_residual(pose_i, retract(pose_j, d), z, w, plus);
    evaluate_chordal_residual(pose_i, retract(pose_j, -d), z, w, minus);
    N_j.col(k) = (plus - minus) / (2 * h);
  }
  // Central differences: truncation O(h^2) ~ 1e-12 and rounding ~ 1e-16 / h ~ 1e-10 per entry.
  EXPECT_LT((J_i - N_i).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_LT((J_j - N_j).cwiseAbs().maxCoeff(), 1e-7);
}

TEST_F(PgoTest, ChordalInitialisationIsExactOnNoiseFreeGraphs) {
  std::vector<Pose> truth;
  const PoseGraph graph = helix_graph(120, 0, 0, 3, 0, &truth);
  PoseGraph perturbed = graph;  // the vertices' values must not matter, except the first
  for (auto& [key, pose] : perturbed.vertices) {
    if (key != perturbed.vertices.begin()->first) pose = Pose::Identity();
  }
  const std::map<Key, Pose> init = chordal_initialization(perturbed);
  double worst = 0;
  for (int k = 0; k < 120; ++k) {
    const Pose& p = init.at(make_key(0, k));
    worst = std::max(worst, (p.matrix() - truth[k].matrix()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-9);  // consistent measurements: the linear systems are solved exactly
  EXPECT_LT(se_sync_objective(PoseGraph{init, graph.edges}), 1e-15);
}

TEST_F(PgoTest, ChiSquareQuantilesMatchTables) {
  EXPECT_NEAR(chi_square_quantile(0.9, 2), -2 * std::log(0.1), 1e-9);  // closed form for dof 2
  EXPECT_NEAR(chi_square_quantile(0.99, 6), 16.8119, 1e-4);            // table values, 4 decimals
  EXPECT_NEAR(chi_square_quantile(0.95, 3), 7.8147, 1e-4);
  // The default TLS threshold chi2inv(0.9999, 6): the value the project's earlier bisection on the
  // incomplete gamma series gave (27.8563412360163), to 1e-9.
  EXPECT_NEAR(chi_square_quantile(0.9999, 6), 27.8563412360163, 1e-9);
  // Far in the tail the closed form for dof 2, -2 ln(1 - p), still holds to 1e-9 relative.
  EXPECT_NEAR(chi_square_quantile(1 - 1e-6, 2) / (-2 * std::log(1e-6)), 1.0, 1e-9);
  EXPECT_THROW(chi_square_quantile(1.0, 6), std::invalid_argument);
  EXPECT_THROW(chi_square_quantile(0.5, 0), std::invalid_argument);
}

TEST_F(PgoTest, TlsWeightsAndInitialMuByHand) {
  // c^2 = 1, mu = 1: weight 1 below mu/(mu+1) c^2 = 0.5, 0 above (mu+1)/mu c^2 = 2, and
  // sqrt(c^2 mu (mu+1) / r^2) - mu = sqrt(2) - 1 at r^2 = 1.
  EXPECT_DOUBLE_EQ(tls_weight(0.25, 1, 1), 1.0);
  EXPECT_DOUBLE_EQ(tls_weight(4.0, 1, 1), 0.0);
  EXPECT_NEAR(tls_weight(1.0, 1, 1), std::sqrt(2.0) - 1, 1e-15);
  // mu0 = c^2 / (2 r_max^2 - c^2) over residuals above c^2 / 2: 1 / (2 * 2 - 1).
  EXPECT_NEAR(tls_initial_mu({0.1, 2.0}, 1.0), 1.0 / 3, 1e-15);
  EXPECT_LT(tls_initial_mu({0.1, 0.4}, 1.0), 0);  // all inliers: no GNC needed
  EXPECT_TRUE(tls_weights_converged({0.0, 1.0, 0.99995}));
  EXPECT_FALSE(tls_weights_converged({0.0, 0.5}));
}

TEST_F(PgoTest, ReachesSeSyncOptimumOnSphere2500) {
  MM_REQUIRE_SHARED("pose_graphs/se_sync/sphere2500.g2o");
  const PoseGraph graph = read_g2o({mm_shared_path});
  PgoOptions options;
  options.robust = Robust::kNone;
  const PgoResult r = optimize_pose_graph(graph, options);
  // SE-Sync's certified optimum 1.687e3 (reference-notes.md) is given to 4 digits: 0.1% is both
  // the distance target and above that rounding (0.03%).
  EXPECT_NEAR(r.cost, 1.687e3, 1e-3 * 1.687e3);
  EXPECT_NEAR(se_sync_objective(r.graph), r.cost, 1e-9 * r.cost);
  EXPECT_TRUE(r.converged);
}

TEST_F(PgoTest, GncRejectsRandomOutliersAndKeepsTrueClosures) {
  std::vector<Pose> truth;
  const PoseGraph clean = helix_graph(300, 0.01, 0.02, 5, 0, &truth);
  PgoOptions plain;
  plain.robust = Robust::kNone;
  const PgoResult reference = optimize_pose_graph(clean, plain);
  for (double fraction : {0.3, 0.5}) {
    std::vector<bool> is_outlier;
    OutlierOptions spoil;
    spoil.fraction = fraction;
    spoil.seed = 11;
    const PoseGraph spoiled = add_random_outliers(clean, spoil, &is_outlier);
    const PgoResult r = optimize_pose_graph(spoiled, {});
    int outliers = 0, rejected_outliers = 0, closures = 0, kept_closures = 0;
    for (std::size_t e = 0; e < spoiled.edges.size(); ++e) {
      if (spoiled.edges[e].kind != EdgeKind::kLoopClosure) continue;
      if (is_outlier[e]) {
        ++outliers;
        rejected_outliers += !r.inlier[e];
      } else {
        ++closures;
        kept_closures += r.inlier[e];
      }
    }
    ASSERT_GT(outliers, 50) << fraction;
    // The robustness targets: at least 98% of the outliers rejected, 95% of the true closures kept.
    EXPECT_GE(rejected_outliers, 0.98 * outliers) << fraction;
    EXPECT_GE(kept_closures, 0.95 * closures) << fraction;
    // And the result within 1e-3 of the trajectory's extent (about 14 m) of the outlier-free one.
    EXPECT_LT(max_translation_difference(r.graph, reference.graph), 1e-3 * 14) << fraction;
    EXPECT_EQ(r.inliers + r.outliers, outliers + closures);
    // With the chordal start the first GNC phase runs on the relaxation (optimize.cpp).
    EXPECT_GT(r.gnc_relaxation_iterations, 0) << fraction;
  }
}

TEST_F(PgoTest, GncKeepsEveryClosureOfAnOutlierFreeGraph) {
  const PoseGraph clean = helix_graph(100, 0.01, 0.02, 7);
  const PgoResult r = optimize_pose_graph(clean, {});
  // Noise at the information's level: the default chi2(0.9999) rejects none.
  EXPECT_EQ(r.outliers, 0);
  PgoOptions plain;
  plain.robust = Robust::kNone;
  EXPECT_NEAR(r.cost, optimize_pose_graph(clean, plain).cost, 1e-9 * r.cost);
}

TEST_F(PgoTest, OdometryAndVertexInitialisationsAlsoConverge) {
  const PoseGraph clean = helix_graph(100, 0.01, 0.02, 9);
  PgoOptions chordal;
  chordal.robust = Robust::kNone;
  const double best = optimize_pose_graph(clean, chordal).cost;
  for (Init init : {Init::kOdometry, Init::kVertices}) {
    PgoOptions o = chordal;
    o.init = init;
    // Small noise: every start reaches the same minimum, to the solver's convergence (1e-6).
    EXPECT_NEAR(optimize_pose_graph(clean, o).cost, best, 1e-6 * best);
  }
}

TEST_F(PgoTest, DisconnectedGraphIsAnchoredPerComponent) {
  PoseGraph a = helix_graph(40, 0.01, 0.02, 1, 'a');
  const PoseGraph b = helix_graph(40, 0.01, 0.02, 2, 'b');
  a.vertices.insert(b.vertices.begin(), b.vertices.end());
  a.edges.insert(a.edges.end(), b.edges.begin(), b.edges.end());
  const PgoResult r = optimize_pose_graph(a, {});
  EXPECT_EQ(r.components, 2);
  // Each component's first vertex is held at its input pose (exactly).
  EXPECT_TRUE(
      r.graph.vertices.at(make_key('b', 0)).isApprox(a.vertices.at(make_key('b', 0)), 1e-12));
  EXPECT_TRUE(std::isfinite(r.cost));
}

TEST_F(PgoTest, BadInputGivesClearErrors) {
  PoseGraph g = helix_graph(10, 0, 0, 1);
  PoseGraph unknown = g;
  unknown.edges[3].to = make_key(0, 99);
  try {
    optimize_pose_graph(unknown, {});
    FAIL() << "an edge to an unknown vertex must throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("edge 3"), std::string::npos) << e.what();
  }
  PoseGraph indefinite = g;
  indefinite.edges[2].information(4, 4) = -1;
  try {
    optimize_pose_graph(indefinite, {});
    FAIL() << "a non-positive-definite rotation information must throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rotation block"), std::string::npos) << e.what();
  }
  PoseGraph nan = g;
  nan.edges[1].measurement.translation().x() = std::nan("");
  EXPECT_THROW(optimize_pose_graph(nan, {}), InputError);
}

TEST_F(PgoTest, MalformedGraphFileNamesTheLine) {
  // In a folder named after the process: CTest runs this file's tests in parallel processes.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("mm_test_pgo_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / "truncated.g2o";
  {
    std::ofstream out(file);
    out << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n"
        << "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0\n";  // information cut short
  }
  try {
    optimize_pose_graph(read_g2o({file}), {});
    ADD_FAILURE() << "a truncated edge line must throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("truncated.g2o:3"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

// Robust initialisation on the shared multi-robot sets: each robot's vertices moved into an
// unknown random frame and outlier inter-robot closures added; the recovered frames must match,
// within 1 degree and 1% of the scene size, those recovered from the untouched clean graph moved
// by the same known frames.
void check_robust_init(const std::filesystem::path& folder, double outlier_fraction) {
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() == ".g2o" && name != "fullGraph.g2o")
      files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  const PoseGraph clean = read_g2o(files);
  const RobustInitResult reference = robust_initialize(clean);
  // pcm_spoiled/example_2robots has no consensus to find: of its 20 inter-robot closures no more
  // than 2 agree even at 60 degrees and 50% of the scene, so robot b must stay unaligned (the
  // all-outlier pair); every other set aligns every robot.
  const bool no_consensus =
      folder.filename() == "example_2robots" && folder.parent_path().filename() == "pcm_spoiled";
  EXPECT_EQ(reference.unaligned_robots.empty(), !no_consensus) << folder;

  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1, 1);
  std::map<char, Pose> frame;  // T_unknown_original per robot, the unaligned ones too
  for (const auto& [key, pose] : clean.vertices) {
    if (frame.count(key_robot(key)) > 0) continue;
    frame[key_robot(key)] = make_pose(Eigen::Vector3d(u(rng), u(rng), u(rng)) * 2,
                                      Eigen::Vector3d(u(rng), u(rng), u(rng)) * 20);
  }
  PoseGraph moved = clean;
  for (auto& [key, pose] : moved.vertices) pose = frame[key_robot(key)] * pose;
  OutlierOptions spoil;
  spoil.fraction = outlier_fraction;
  spoil.seed = 23;
  spoil.inter_robot_only = true;
  const PoseGraph spoiled = add_random_outliers(moved, spoil);
  const RobustInitResult r = robust_initialize(spoiled);
  EXPECT_EQ(r.unaligned_robots, reference.unaligned_robots) << folder;

  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& [key, pose] : reference.graph.vertices) {
    lo = lo.cwiseMin(pose.translation());
    hi = hi.cwiseMax(pose.translation());
  }
  const double scene = (hi - lo).norm();
  std::map<std::pair<char, char>, int> clean_inliers;
  for (const PairAlignment& p : reference.pairs) clean_inliers[{p.robot_a, p.robot_b}] = p.inliers;
  std::string pairs;  // printed on failure: which closures each run kept
  for (const PairAlignment& p : r.pairs) {
    const auto clean_pair = clean_inliers.find({p.robot_a, p.robot_b});
    pairs += std::string(" ") + p.robot_a + p.robot_b + ":" +
             (clean_pair != clean_inliers.end() ? std::to_string(clean_pair->second) : "-") + "/" +
             std::to_string(p.inliers) + "/" + std::to_string(p.candidates);
  }
  for (const auto& [robot, T_ref] : reference.T_world_robot) {
    // Moving robot x by F_x changes its recovered frame to T_world_x F_x^-1, expressed in the
    // moved frame of its group's root: F_root T_world_x F_x^-1.
    const char root = reference.group_root.at(robot);
    EXPECT_EQ(r.group_root.at(robot), root) << folder << " robot " << robot;
    const Pose expected = frame[root] * T_ref * frame[robot].inverse();
    const Pose& got = r.T_world_robot.at(robot);
    EXPECT_LT(rotation_angle_between(got, expected) * 180 / M_PI, 1.0)
        << folder << " robot " << robot;
    EXPECT_LT((got.translation() - expected.translation()).norm(), 0.01 * scene)
        << folder << " robot " << robot << "; pair inliers clean/spoiled/candidates:" << pairs;
  }
}

// Every folder under `root` that holds g2o files: one multi-robot set each.
std::vector<std::filesystem::path> multi_robot_sets(const std::filesystem::path& root) {
  std::set<std::filesystem::path> sets;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(root)) {
    if (entry.path().extension() == ".g2o") sets.insert(entry.path().parent_path());
  }
  return {sets.begin(), sets.end()};
}

TEST_F(PgoTest, RobustInitRecoversRandomFramesDespiteOutliers) {
  MM_REQUIRE_SHARED("pose_graphs/multi_robot");
  // Every shared multi-robot set (2 to 49 robots), so a set added later is covered too.
  const std::vector<std::filesystem::path> sets = multi_robot_sets(mm_shared_path);
  ASSERT_GE(sets.size(), 13u);
  for (const std::filesystem::path& set : sets) {
    for (double fraction : {0.3, 0.5}) check_robust_init(set, fraction);
  }
}

TEST_F(PgoTest, RobustInitReportsAnAllOutlierPairAndGoesOn) {
  // Robots a and b share true closures; robot c's only closures (to a) are all random.
  PoseGraph g = helix_graph(60, 0.005, 0.01, 1, 'a');
  for (char robot : {'b', 'c'}) {
    const PoseGraph other = helix_graph(60, 0.005, 0.01, robot, robot);
    g.vertices.insert(other.vertices.begin(), other.vertices.end());
    g.edges.insert(g.edges.end(), other.edges.begin(), other.edges.end());
  }
  std::mt19937 rng(3);
  for (int k = 0; k < 10; ++k) {
    PoseGraphEdge e;  // a_k sees b_k at the same place: the helices coincide
    e.from = make_key('a', 5 * k);
    e.to = make_key('b', 5 * k);
    e.information = isotropic_information(100, 1000);
    g.edges.push_back(e);
    PoseGraphEdge bad = e;
    bad.to = make_key('c', (7 * k + 3) % 60);
    bad.measurement = make_pose(Eigen::Vector3d(rng() % 7 - 3.0, rng() % 5 - 2.0, 1),
                                Eigen::Vector3d(rng() % 11 - 5.0, rng() % 9 - 4.0, 2));
    g.edges.push_back(bad);
  }
  const RobustInitResult r = robust_initialize(g);
  ASSERT_EQ(r.unaligned_robots, std::vector<char>{'c'});
  EXPECT_EQ(r.T_world_robot.count('b'), 1u);
  // b's frame is the identity (the helices coincide), within the closures' noise.
  EXPECT_LT(r.T_world_robot.at('b').translation().norm(), 0.05);
  PgoOptions options;
  options.initialization_weights = r.edge_weights;
  const PgoResult optimised = optimize_pose_graph(r.graph, options);
  EXPECT_TRUE(std::isfinite(optimised.cost));
  // GNC rejects c's random closures too, all but at most one: c's frame is free (no usable link),
  // so any single one of them can be satisfied exactly.
  EXPECT_GE(optimised.outliers, 9);
}

TEST_F(PgoTest, RobustInitGivesTwoGroupsThatNeverMeetATreeEach) {
  // a meets b and c meets d (their helices coincide), but no closure links the two pairs; c and d
  // are moved together by one frame F, which the second group keeps (its root c's frame).
  const Pose F = make_pose(Eigen::Vector3d(0.3, -0.2, 1.1), Eigen::Vector3d(4, -3, 2));
  PoseGraph g;
  for (char robot : {'a', 'b', 'c', 'd'}) {
    PoseGraph one = helix_graph(60, 0.005, 0.01, robot, robot);
    if (robot == 'c' || robot == 'd') {
      for (auto& [key, pose] : one.vertices) pose = F * pose;
    }
    g.vertices.insert(one.vertices.begin(), one.vertices.end());
    g.edges.insert(g.edges.end(), one.edges.begin(), one.edges.end());
  }
  for (const auto& [from, to] : {std::pair<char, char>{'a', 'b'}, {'c', 'd'}}) {
    for (int k = 0; k < 10; ++k) {
      PoseGraphEdge e;
      e.from = make_key(from, 5 * k);
      e.to = make_key(to, 5 * k);
      e.information = isotropic_information(100, 1000);
      g.edges.push_back(e);
    }
  }
  const RobustInitResult r = robust_initialize(g);
  EXPECT_TRUE(r.unaligned_robots.empty());
  EXPECT_EQ(r.root, 'a');
  EXPECT_EQ(r.group_root, (std::map<char, char>{{'a', 'a'}, {'b', 'a'}, {'c', 'c'}, {'d', 'c'}}));
  // Each group in its root's frame: b and d each within the closures' noise of their root.
  EXPECT_LT(r.T_world_robot.at('b').translation().norm(), 0.05);
  EXPECT_LT(r.T_world_robot.at('d').translation().norm(), 0.05);
  EXPECT_LT(rotation_angle_between(r.T_world_robot.at('d'), Pose::Identity()) * 180 / M_PI, 1.0);
  PgoOptions options;
  options.initialization_weights = r.edge_weights;
  const PgoResult optimised = optimize_pose_graph(r.graph, options);
  EXPECT_EQ(optimised.outliers, 0);
  // The optimiser holds one vertex per component: c's group stays where its frame put it.
  EXPECT_LT((optimised.graph.vertices.at(make_key('c', 0)).translation() -
             r.graph.vertices.at(make_key('c', 0)).translation())
                .norm(),
            1e-6);
}

Trajectory line_trajectory(int n, double step, const Pose& frame) {
  std::vector<StampedPose> poses;
  for (int k = 0; k < n; ++k) {
    poses.push_back(
        {1.0 * k, frame * make_pose(Eigen::Vector3d::Zero(), Eigen::Vector3d(step * k, 0, 0))});
  }
  return Trajectory(poses);
}

TEST_F(PgoTest, TrajectoryMetricsMatchHandComputedValues) {
  const Trajectory gt = line_trajectory(4, 1.0, Pose::Identity());
  // The estimate is the ground truth turned 90 degrees about z: points (k,0,0) become (0,k,0).
  const Pose turn = make_pose(Eigen::Vector3d(0, 0, M_PI / 2), Eigen::Vector3d::Zero());
  const TrajectoryErrors turned = evaluate_trajectory(line_trajectory(4, 1.0, turn), gt);
  EXPECT_EQ(turned.pairs, 4);
  EXPECT_NEAR(turned.ate_rmse, 0, 1e-9);  // a rigid motion aligns away exactly
  // Unaligned: |(k,0,0) - (0,k,0)| = k sqrt(2); RMSE = sqrt(2 (0+1+4+9) / 4) = sqrt(7).
  EXPECT_NEAR(turned.ate_rmse_unaligned, std::sqrt(7.0), 1e-12);
  EXPECT_NEAR(turned.rpe_translation_rmse, 0, 1e-12);  // same relative motions
  EXPECT_NEAR(turned.rpe_rotation_rmse_deg, 0, 1e-9);
  // Steps of 1.1 m against 1 m: every relative motion is 0.1 m too long.
  const TrajectoryErrors longer =
      evaluate_trajectory(line_trajectory(4, 1.1, Pose::Identity()), gt);
  EXPECT_NEAR(longer.rpe_translation_rmse, 0.1, 1e-12);
  // Unaligned errors 0, 0.1, 0.2, 0.3: RMSE sqrt(0.14 / 4).
  EXPECT_NEAR(longer.ate_rmse_unaligned, std::sqrt(0.14 / 4), 1e-12);
  // Aligned: the best shift along x centres the errors (-0.15, -0.05, 0.05, 0.15): RMSE
  // sqrt(0.05 / 4).
  EXPECT_NEAR(longer.ate_rmse, std::sqrt(0.05 / 4), 1e-9);
  // Too few matching timestamps is a clear error, not a NaN.
  EXPECT_THROW(evaluate_trajectory(line_trajectory(2, 1.0, Pose::Identity()), gt), InputError);
}

TEST_F(PgoTest, TrajectoryMetricsInterpolateTheGroundTruthAtEachStamp) {
  // Ground truth at (t, 0, 0) every 0.25 s from 0 to 3 s (gaps below the 0.5 s interpolation
  // limit).
  std::vector<StampedPose> truth;
  for (int k = 0; k <= 12; ++k) {
    truth.push_back(
        {0.25 * k, make_pose(Eigen::Vector3d::Zero(), Eigen::Vector3d(0.25 * k, 0, 0))});
  }
  const Trajectory gt(truth);
  // Estimate poses between the ground truth's stamps, and two outside its span (left out).
  std::vector<StampedPose> poses;
  for (double t : {-1.0, 0.3, 1.6, 2.9, 3.5}) {
    poses.push_back({t, make_pose(Eigen::Vector3d::Zero(), Eigen::Vector3d(t, 0.1, 0))});
  }
  const PosePairs pairs = pair_with_ground_truth(Trajectory(poses), gt);
  ASSERT_EQ(pairs.ground_truth.size(), 3u);
  // 1.6 s lies between the entries at 1.5 and 1.75 s: interpolated, not the nearest entry.
  EXPECT_NEAR((pairs.ground_truth[1].translation() - Eigen::Vector3d(1.6, 0, 0)).norm(), 0, 1e-12);
  const TrajectoryErrors e = evaluate_trajectory(Trajectory(poses), gt);
  EXPECT_EQ(e.pairs, 3);
  // Every paired position is 0.1 m off in y: unaligned RMSE 0.1, and a shift aligns it away.
  EXPECT_NEAR(e.ate_rmse_unaligned, 0.1, 1e-12);
  EXPECT_NEAR(e.ate_rmse, 0, 1e-9);
  EXPECT_NEAR(e.rpe_translation_rmse, 0, 1e-12);
}

TEST_F(PgoTest, TrajectoryMetricsOverallIsTheJointAlignmentOfAllPairs) {
  // Two robots' estimates in one frame, each with its own error: the overall ATE is one alignment
  // over both robots' pairs, the figure report.json gives as ate_after (the pipeline's
  // evaluation calls pair_with_ground_truth, align_rigid and position_errors): equal to 1e-9 m.
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.05);
  std::vector<Trajectory> estimates, truths;
  std::vector<Eigen::Vector3d> all_est, all_gt;
  for (int r = 0; r < 2; ++r) {
    std::vector<StampedPose> gt;
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector3d p(std::cos(0.3 * k) + r, std::sin(0.3 * k), 0.05 * k);
      gt.push_back({0.1 * k, make_pose(Eigen::Vector3d(0, 0, 0.3 * k), p)});
    }
    truths.emplace_back(gt);
    // Estimates half-way between the ground truth's stamps, at the interpolated truth plus noise.
    std::vector<StampedPose> est;
    for (int k = 0; k < 20; ++k) {
      const double t = 0.1 * k + 0.05;
      Pose pose = truths.back().at(t).value_or(gt.back().pose);
      pose.translation() += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      est.push_back({t, pose});
    }
    estimates.emplace_back(est);
    const PosePairs pairs = pair_with_ground_truth(estimates.back(), truths.back());
    for (std::size_t k = 0; k < pairs.estimate.size(); ++k) {
      all_est.push_back(pairs.estimate[k].translation());
      all_gt.push_back(pairs.ground_truth[k].translation());
    }
  }
  const MultiTrajectoryErrors e = evaluate_trajectories(estimates, truths);
  ASSERT_EQ(e.per_robot.size(), 2u);
  EXPECT_EQ(e.overall.pairs, 38);  // the last estimate of each robot is past its ground truth
  const PositionErrors joint = position_errors(all_est, all_gt, align_rigid(all_est, all_gt));
  EXPECT_NEAR(e.overall.ate_rmse, joint.rmse, 1e-9);
  EXPECT_NEAR(e.overall.ate_mean, joint.mean, 1e-9);
  EXPECT_NEAR(e.overall.ate_max, joint.max, 1e-9);
  // The noise is 0.05 m per axis: the aligned RMSE is near sqrt(3) 0.05 = 0.087 m.
  EXPECT_GT(e.overall.ate_rmse, 0.05);
  EXPECT_LT(e.overall.ate_rmse, 0.12);
}

TEST_F(PgoTest, RpeAtAFixedTimeDeltaPairsEachPoseWithTheOneThatLongAfter) {
  // Stamps 0, 1, ..., 9 s; steps of 1.1 m against 1 m: over 3 s every motion is 0.3 m too long.
  const Trajectory gt = line_trajectory(10, 1.0, Pose::Identity());
  TrajectoryMetricsOptions three_seconds;
  three_seconds.rpe_delta_seconds = 3.0;
  const TrajectoryErrors longer =
      evaluate_trajectory(line_trajectory(10, 1.1, Pose::Identity()), gt, three_seconds);
  EXPECT_NEAR(longer.rpe_translation_rmse, 0.3, 1e-12);
  // As TUM's evaluate_rpe --fixed_delta, no pair ends at the last pose: an error only there is
  // not counted (it is with a delta of 3 poses: 1 pair of 7 is 1 m off, RMSE sqrt(1/7)).
  Trajectory last_off = line_trajectory(10, 1.0, Pose::Identity());
  last_off.poses().back().pose.translation().y() += 1.0;
  EXPECT_NEAR(evaluate_trajectory(last_off, gt, three_seconds).rpe_translation_rmse, 0, 1e-12);
  TrajectoryMetricsOptions three_poses;
  three_poses.rpe_delta = 3;
  EXPECT_NEAR(evaluate_trajectory(last_off, gt, three_poses).rpe_translation_rmse,
              std::sqrt(1.0 / 7.0), 1e-12);
}

}  // namespace
}  // namespace mm::pgo
