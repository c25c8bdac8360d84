// The odometry's length scale and noise measured against registrations of its keyframe pairs
// (pipeline/odometry_noise.h). A robot's odometry edges Z_k = X_k^-1 X_k+1 exp(d_k) carry noise d_k
// of a known sigma, a tenth of what their information assumes; registrations exact at the true
// relative poses, of consecutive keyframes or across several edges, measure that tenth. Across
// edges the odometry's covariance is the edges' carried through the chain by the adjoints, so a
// rotation error makes a translation error at the far end; a scale measured only over such spans
// checks that transport.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <random>

#include "multimesh/pipeline/odometry_noise.h"

namespace mm {
namespace {

using pipeline::OdometryNoiseScale;
using pipeline::SubmapConstraint;

constexpr double kAssumedTranslation = 0.01;  // metres, per axis
constexpr double kAssumedRotation = 0.03;     // radians, per axis

Pose exp_tangent(const Eigen::Matrix<double, 6, 1>& d) {
  Pose T = Pose::Identity();
  const Eigen::Vector3d w = d.tail<3>();
  if (w.norm() > 0) T.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  T.translation() = d.head<3>();
  return T;
}

/// One robot walking a curve (0.3 m and 10 degrees of turn a keyframe), its odometry edges as
/// noisy as `true_fraction` of what their information states.
struct Robot {
  /// `length`: the odometry's translations are that many times the true ones.
  Robot(char id, std::size_t keyframes, double true_fraction, unsigned seed, double length = 1.0)
      : id(id) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> unit(0.0, 1.0);
    Pose X = Pose::Identity();
    for (std::size_t k = 0; k < keyframes; ++k) {
      truth.push_back(X);
      Pose step = Pose::Identity();
      step.linear() =
          Eigen::AngleAxisd(10.0 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
      step.translation() = Eigen::Vector3d(0.3, 0.0, 0.05);
      X = X * step;
    }
    for (std::size_t k = 0; k + 1 < keyframes; ++k) {
      Eigen::Matrix<double, 6, 1> d;
      for (int a = 0; a < 3; ++a) d[a] = true_fraction * kAssumedTranslation * unit(rng);
      for (int a = 3; a < 6; ++a) d[a] = true_fraction * kAssumedRotation * unit(rng);
      PoseGraphEdge e;
      e.from = make_key(id, k);
      e.to = make_key(id, k + 1);
      e.kind = EdgeKind::kOdometry;
      e.measurement = truth[k].inverse() * truth[k + 1] * exp_tangent(d);
      e.measurement.translation() *= length;
      e.information.setZero();
      e.information.diagonal() << Eigen::Vector3d::Constant(
          1 / (kAssumedTranslation * kAssumedTranslation)),
          Eigen::Vector3d::Constant(1 / (kAssumedRotation * kAssumedRotation));
      odometry.push_back(e);
    }
  }

  /// The exact registration of keyframe i (target) and keyframe j (source).
  SubmapConstraint registration(std::size_t i, std::size_t j) const {
    SubmapConstraint c;
    c.edge.from = make_key(id, i);
    c.edge.to = make_key(id, j);
    c.edge.measurement = truth[i].inverse() * truth[j];
    return c;
  }

  char id;
  std::vector<Pose> truth;
  std::vector<PoseGraphEdge> odometry;
};

PoseGraph graph_of(const std::vector<const Robot*>& robots) {
  PoseGraph graph;
  for (const Robot* r : robots) {
    for (std::size_t k = 0; k < r->truth.size(); ++k)
      graph.vertices[make_key(r->id, k)] = r->truth[k];
    graph.edges.insert(graph.edges.end(), r->odometry.begin(), r->odometry.end());
  }
  return graph;
}

TEST(OdometryNoise, ConsecutiveRegistrationsMeasureATenthOfTheAssumedNoise) {
  const Robot robot('a', 201, 0.1, 7);
  std::vector<SubmapConstraint> registrations;
  for (std::size_t k = 0; k + 1 < robot.truth.size(); ++k) {
    registrations.push_back(robot.registration(k, k + 1));
  }
  const std::vector<OdometryNoiseScale> scales =
      pipeline::measure_odometry_noise(graph_of({&robot}), registrations);
  ASSERT_EQ(scales.size(), 1u);
  EXPECT_EQ(scales[0].robot, 'a');
  EXPECT_EQ(scales[0].pairs, 200u);
  // 1200 unit components: the rms is within a few per cent of 0.1 (measured 0.096; the 99 %
  // clip takes 1 % of the samples, their tail).
  EXPECT_NEAR(scales[0].translation, 0.1, 0.006);
  EXPECT_EQ(scales[0].rotation, scales[0].translation);
}

TEST(OdometryNoise, RegistrationsAcrossTenEdgesMeasureTheSameThroughTheAdjoints) {
  // Each registration spans ten edges, either way round; the odometry's covariance over them
  // holds the rotation errors' lever arms (up to 3 m at 0.03 rad a keyframe assumed). Measured
  // 0.099; with the edges' covariances only summed, not carried by the adjoints, 0.143.
  const Robot robot('a', 401, 0.1, 11);
  std::vector<SubmapConstraint> registrations;
  for (std::size_t k = 0; k + 10 < robot.truth.size(); k += 2) {
    registrations.push_back(k % 4 == 0 ? robot.registration(k, k + 10)
                                       : robot.registration(k + 10, k));
  }
  const std::vector<OdometryNoiseScale> scales =
      pipeline::measure_odometry_noise(graph_of({&robot}), registrations);
  ASSERT_EQ(scales.size(), 1u);
  EXPECT_NEAR(scales[0].translation, 0.1, 0.01);
}

TEST(OdometryNoise, AnOdometryTwoPerCentLongIsScaledBackBeforeItsNoiseIsMeasured) {
  // A wheel odometry 2 % long: over registrations across ten edges (3 m) the length error is
  // 6 cm, six times the noise; fitted, the lengths are 1/1.02 and what is left is the noise.
  const Robot robot('a', 401, 0.1, 13, 1.02);
  std::vector<SubmapConstraint> registrations;
  for (std::size_t k = 0; k + 10 < robot.truth.size(); k += 2) {
    registrations.push_back(robot.registration(k, k + 10));
  }
  const std::vector<OdometryNoiseScale> scales =
      pipeline::measure_odometry_noise(graph_of({&robot}), registrations);
  ASSERT_EQ(scales.size(), 1u);
  // Measured 0.9826 (1/1.02 = 0.9804) and 0.118: the fit leaves 0.2 % of the 2 %, and the noise
  // is measured within a fifth.
  EXPECT_NEAR(scales[0].length, 1 / 1.02, 0.003);
  EXPECT_NEAR(scales[0].translation, 0.1, 0.025);
}

TEST(OdometryNoise, AWrongRegistrationIsClippedAndARobotWithFewPairsGetsThePooledScale) {
  const Robot a('a', 101, 0.1, 3), b('b', 4, 0.1, 5);
  std::vector<SubmapConstraint> registrations;
  for (std::size_t k = 0; k + 1 < a.truth.size(); ++k)
    registrations.push_back(a.registration(k, k + 1));
  SubmapConstraint wrong = a.registration(10, 11);  // slid 10 cm along a wall
  wrong.edge.measurement.translation().x() += 0.10;
  registrations.push_back(wrong);
  registrations.push_back(b.registration(0, 1));  // b: two pairs only
  registrations.push_back(b.registration(1, 2));
  SubmapConstraint between = a.registration(0, 1);  // another robot's: not an odometry check
  between.edge.to = make_key('b', 0);
  registrations.push_back(between);
  const std::vector<OdometryNoiseScale> scales =
      pipeline::measure_odometry_noise(graph_of({&a, &b}), registrations);
  ASSERT_EQ(scales.size(), 2u);
  EXPECT_EQ(scales[0].pairs, 101u);
  EXPECT_NEAR(scales[0].translation, 0.1, 0.012);  // measured 0.095: the 100-sigma slide clipped
  EXPECT_EQ(scales[1].robot, 'b');
  EXPECT_EQ(scales[1].pairs, 2u);
  EXPECT_NEAR(scales[1].translation, 0.1, 0.012);  // the pooled scale (0.095), b's pairs in it
}

TEST(OdometryNoise, TooFewPairsMeasureNothingAndTheScaleDividesTheInformation) {
  const Robot robot('a', 6, 0.1, 1);
  std::vector<SubmapConstraint> registrations;
  for (std::size_t k = 0; k + 1 < robot.truth.size(); ++k) {
    registrations.push_back(robot.registration(k, k + 1));
  }
  const PoseGraph assumed = graph_of({&robot});
  EXPECT_TRUE(pipeline::measure_odometry_noise(assumed, registrations).empty());  // 5 pairs

  PoseGraph graph = assumed;
  graph.edges.push_back(robot.odometry[0]);  // a registration's edge: not of the graph as built
  graph.edges.back().kind = EdgeKind::kLoopClosure;
  // Edge 0 confirmed by a registration, the others not.
  pipeline::set_odometry_noise(graph, assumed,
                               {{'a', 10, 0.1, 0.5, 0.99, {{make_key('a', 0), make_key('a', 1)}}}});
  EXPECT_TRUE(graph.edges[0].measurement.translation().isApprox(
      0.99 * robot.odometry[0].measurement.translation(), 1e-12));
  EXPECT_TRUE(
      graph.edges[0].measurement.linear().isApprox(robot.odometry[0].measurement.linear(), 1e-12));
  const Eigen::Matrix<double, 6, 6>& information = graph.edges[0].information;
  EXPECT_NEAR(information(0, 0), 1 / std::pow(0.1 * kAssumedTranslation, 2), 1e-6);
  EXPECT_NEAR(information(5, 5), 1 / std::pow(0.5 * kAssumedRotation, 2), 1e-6);
  EXPECT_EQ(graph.edges.back().information, robot.odometry[0].information);
  // An edge no registration confirmed: its length scaled, its assumed information kept.
  EXPECT_TRUE(graph.edges[1].measurement.translation().isApprox(
      0.99 * robot.odometry[1].measurement.translation(), 1e-12));
  EXPECT_EQ(graph.edges[1].information, robot.odometry[1].information);
}

// A tracker's step 5 cm off (beside an occluder, say) among steps at a tenth of the assumed noise:
// the registration of that pair disagrees, so that edge keeps the assumed bound while every other
// edge, confirmed by its own registration, gets the measured tenth.
TEST(OdometryNoise, AnEdgeItsRegistrationContradictsKeepsTheAssumedNoise) {
  Robot robot('a', 41, 0.1, 7);
  robot.odometry[20].measurement.translation().z() += 0.05;  // 50 sigma of the measured noise
  std::vector<SubmapConstraint> registrations;
  for (std::size_t k = 0; k + 1 < robot.truth.size(); ++k) {
    registrations.push_back(robot.registration(k, k + 1));
  }
  const PoseGraph assumed = graph_of({&robot});
  const std::vector<OdometryNoiseScale> scales =
      pipeline::measure_odometry_noise(assumed, registrations);
  ASSERT_EQ(scales.size(), 1u);
  EXPECT_NEAR(scales[0].translation, 0.1, 0.02);  // the wrong step clipped
  // 39 of 40 confirmed: chi-square 6's 0.99 quantile leaves one in a hundred true ones out, and
  // measured none here.
  EXPECT_EQ(scales[0].confirmed.size(), 39u);
  const std::pair<Key, Key> wrong{make_key('a', 20), make_key('a', 21)};
  EXPECT_EQ(std::count(scales[0].confirmed.begin(), scales[0].confirmed.end(), wrong), 0);
  PoseGraph graph = assumed;
  pipeline::set_odometry_noise(graph, assumed, scales);
  EXPECT_EQ(graph.edges[20].information, assumed.edges[20].information);
  EXPECT_NEAR(graph.edges[19].information(0, 0),
              assumed.edges[19].information(0, 0) / std::pow(scales[0].translation, 2), 1e-6);
}

}  // namespace
}  // namespace mm
