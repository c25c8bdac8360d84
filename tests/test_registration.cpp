// Point-to-plane ICP on analytically rendered depth: a room corner with a box and a sphere seen
// from two poses 30 cm and 12 degrees apart, started from a pose a few centimetres and degrees
// off (a loop closure's error is millimetres and a fraction of a degree: this is a margin).

#include <gtest/gtest.h>

#include <random>

#include "fusion_scene.h"
#include "multimesh/registration/icp.h"

namespace mm {
namespace {

using registration::IcpOptions;
using registration::IcpResult;
using registration::refine_relative_pose;

double angle_deg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd((a.linear().transpose() * b.linear())).angle() * 180.0 / M_PI;
}

double distance_m(const Pose& a, const Pose& b) {
  return (a.translation() - b.translation()).norm();
}

/// Floor z = 0, walls x = 0 and y = 0, a box and a sphere on the floor.
struct Corner {
  test::Plane floor{Eigen::Vector3d::UnitZ(), 0.0};
  test::Plane wall_x{Eigen::Vector3d::UnitX(), 0.0};
  test::Plane wall_y{Eigen::Vector3d::UnitY(), 0.0};
  test::Box box{{0.6, 0.3, 0.0}, {1.0, 0.7, 0.4}};
  test::Sphere sphere{{0.4, 1.1, 0.25}, 0.25};

  DepthImage render(const PinholeCamera& camera, const Pose& T_world_camera) const {
    return test::render_depth(camera, T_world_camera, floor, wall_x, wall_y, box, sphere);
  }
};

/// The first pose moved by (dx, dy, dz) metres and turned `deg` degrees about `axis`.
Pose perturbed(const Pose& T, const Eigen::Vector3d& dt, double deg, const Eigen::Vector3d& axis) {
  Pose out = T;
  out.linear() = Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()) * T.linear();
  out.translation() += dt;
  return out;
}

/// A Kinect v1's axial noise, each pixel its own: 0.0012 + 0.0019 (z - 0.4)^2 metres (Nguyen,
/// Izadi and Lovell, 2012), 4 mm at 1.7 m and 9 mm at 2.5 m.
DepthImage with_kinect_noise(DepthImage depth, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (float& z : depth.data) {
    if (z > 0) z += float((0.0012 + 0.0019 * (z - 0.4) * (z - 0.4)) * unit(rng));
  }
  return depth;
}

struct TwoViews {
  PinholeCamera camera = test::test_camera();
  Pose T_world_target = test::look_at({2.2, 2.0, 1.4}, {0.5, 0.5, 0.3});
  Pose T_world_source = test::look_at({2.4, 1.7, 1.5}, {0.6, 0.7, 0.2});
  Pose truth() const { return T_world_target.inverse() * T_world_source; }
};

TEST(Icp, RecoversTheRelativePoseOfExactDepthFromCentimetresAndDegreesOff) {
  const Corner scene;
  const TwoViews views;
  const Pose start = perturbed(views.truth(), {0.02, -0.015, 0.01}, 2.0, {1, 2, 3});
  const DepthImage target = scene.render(views.camera, views.T_world_target);
  const DepthImage source = scene.render(views.camera, views.T_world_source);
  const IcpResult r = refine_relative_pose({target, views.camera}, {source, views.camera}, start);
  EXPECT_TRUE(r.converged);
  // Exact depth: what remains is the nearest-pixel pairing on the sphere's curved surface and
  // the windowed normals at the box's edges (measured 0.02 mm and 0.001 degrees).
  EXPECT_LT(distance_m(r.T_target_source, views.truth()), 1e-4);
  EXPECT_LT(angle_deg(r.T_target_source, views.truth()), 0.01);
  EXPECT_GT(r.overlap, 0.5);
  EXPECT_LT(r.rms, 1e-3);
  EXPECT_GT(r.conditioning, 0.003);  // measured 0.0065: all six directions are held
}

TEST(Icp, NoisyDepthStillGivesASubMillimetreRelativePose) {
  const Corner scene;
  const TwoViews views;
  const Pose start = perturbed(views.truth(), {-0.01, 0.02, -0.01}, 1.5, {3, -1, 1});
  const DepthImage target = with_kinect_noise(scene.render(views.camera, views.T_world_target), 1);
  const DepthImage source = with_kinect_noise(scene.render(views.camera, views.T_world_source), 2);
  const IcpResult r = refine_relative_pose({target, views.camera}, {source, views.camera}, start);
  EXPECT_TRUE(r.converged);
  // Thousands of pairs average the noise down: a loop closure measured to 3 mm and 0.2 degrees
  // (the synthetic front end's noise) is refined well below that (measured 0.14 mm and
  // 0.007 degrees).
  EXPECT_LT(distance_m(r.T_target_source, views.truth()), 1.5e-3);
  EXPECT_LT(angle_deg(r.T_target_source, views.truth()), 0.03);
}

TEST(Icp, TheInformationOfNoisyDepthGivesMillimetreStandardDeviations) {
  // The registration's own covariance (the inverse information) must be of the size of what the
  // pairs can tell: a few thousand pairs with 4-9 mm of noise, counted as 30 times fewer
  // independent ones, hold each direction to millimetres or less and a few hundredths of
  // a degree, not to microns (the mean residual unscaled) nor to centimetres.
  const Corner scene;
  const TwoViews views;
  const DepthImage target = with_kinect_noise(scene.render(views.camera, views.T_world_target), 3);
  const DepthImage source = with_kinect_noise(scene.render(views.camera, views.T_world_source), 4);
  const IcpResult r =
      refine_relative_pose({target, views.camera}, {source, views.camera}, views.truth());
  const Eigen::Matrix<double, 6, 6> covariance = r.information.inverse();
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(std::sqrt(covariance(k, k)), 1e-5) << "translation axis " << k;
    // Measured 2.4, 3.0 and 0.8 mm (2.4, 2.9, 0.7 before the normals' noise was taken out).
    EXPECT_LT(std::sqrt(covariance(k, k)), 4e-3) << "translation axis " << k;
    EXPECT_GT(std::sqrt(covariance(3 + k, 3 + k)) * 180 / M_PI, 1e-4) << "rotation axis " << k;
    EXPECT_LT(std::sqrt(covariance(3 + k, 3 + k)) * 180 / M_PI, 0.2) << "rotation axis " << k;
  }
  EXPECT_TRUE(r.information.isApprox(r.information.transpose(), 1e-9));
}

TEST(Icp, OnePlaneKeepsTheDirectionsItCannotSee) {
  // A wall seen head-on fixes the distance to it and the two tilts; sliding along it and turning
  // about its normal change nothing, and the damped step must leave them at their start.
  const test::Plane wall{Eigen::Vector3d::UnitX(), 0.0};
  const PinholeCamera camera = test::test_camera();
  const Pose T_world_target = test::look_at({2.0, 0.0, 1.0}, {0.0, 0.0, 1.0});
  const Pose T_world_source = test::look_at({1.8, 0.1, 1.0}, {0.0, 0.1, 1.0});
  const Pose truth = T_world_target.inverse() * T_world_source;
  // Off by 1 cm along the wall (camera x) and 1 cm towards it (camera z).
  Pose start = truth;
  start.translation() += Eigen::Vector3d(0.01, 0.0, 0.01);
  const DepthImage target = test::render_depth(camera, T_world_target, wall);
  const DepthImage source = test::render_depth(camera, T_world_source, wall);
  const IcpResult r = refine_relative_pose({target, camera}, {source, camera}, start);
  const Eigen::Vector3d error = r.T_target_source.translation() - truth.translation();
  EXPECT_LT(std::abs(error.z()), 1e-5) << "the distance to the wall is observed";
  EXPECT_NEAR(error.x(), 0.01, 1e-5) << "sliding along the wall is not, and stays as started";
  EXPECT_LT(r.conditioning, 1e-6);
  // The information says the same: the three directions the wall holds (towards it, the two
  // tilts) carry it all, the three it does not (sliding in camera x and y, turning about the
  // wall's normal) none, to rounding. Ordered (translation, rotation) in the source camera.
  const Eigen::Matrix<double, 6, 6>& info = r.information;
  for (int held : {2, 3, 4}) {
    for (int free : {0, 1, 5}) EXPECT_LT(info(free, free), 1e-9 * info(held, held));
  }
}

TEST(Icp, FramesThatSeeDifferentThingsHaveLittleOverlap) {
  const Corner scene;
  const PinholeCamera camera = test::test_camera();
  const Pose T_world_target = test::look_at({2.2, 2.0, 1.4}, {0.5, 0.5, 0.3});
  // The source looks away from the corner, at the far side of the floor only.
  const Pose T_world_source = test::look_at({2.2, 2.0, 1.4}, {4.5, 4.0, 0.0});
  const DepthImage target = scene.render(camera, T_world_target);
  const DepthImage source = scene.render(camera, T_world_source);
  const IcpResult r = refine_relative_pose({target, camera}, {source, camera},
                                           T_world_target.inverse() * T_world_source);
  EXPECT_LT(r.overlap, 0.2);
}

TEST(Icp, ImagesOfAnotherSizeThanTheCameraAreRejected) {
  const PinholeCamera camera = test::test_camera();
  const DepthImage small(camera.width / 2, camera.height, 1.0f);
  const DepthImage right(camera.width, camera.height, 1.0f);
  EXPECT_THROW(refine_relative_pose({right, camera}, {small, camera}, Pose::Identity()),
               std::invalid_argument);
}

}  // namespace
}  // namespace mm
