// Tests of tsdf/: projective integration on analytically rendered depth.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>

#include "../tsdf/src/pixel_step.h"
#include "fusion_scene.h"
#include "multimesh/tsdf/surface_prediction.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace {

using mm::DepthImage;
using mm::Pose;
using mm::test::Box;
using mm::test::Plane;
using mm::test::Sphere;
using mm::tsdf::TsdfOptions;
using mm::tsdf::TsdfVolume;
using mm::tsdf::Weighting;

/// Camera at the origin looking along +z at the plane z = `distance`.
DepthImage frontal_plane(double distance) {
  const Plane plane{Eigen::Vector3d::UnitZ(), distance};
  return mm::test::render_depth(mm::test::test_camera(), Pose::Identity(), plane);
}

/// The voxel on the optical axis at depth z (voxel size 2 cm).
Eigen::Vector3i on_axis(double z) { return {0, 0, int(std::lround(z / 0.02))}; }

/// DefaultGridOfAFixedSceneIsPinned's grid.
constexpr std::size_t kPinnedActiveVoxels = 54420;
constexpr std::uint64_t kPinnedGridHash = 5642678788664770194ull;

TEST(Tsdf, FrontalPlaneGivesTruncatedDistance) {
  TsdfVolume volume;  // 2 cm voxels, 8 cm truncation, constant weight, band-only update
  const auto stats =
      volume.integrate(frontal_plane(1.0), nullptr, mm::test::test_camera(), Pose::Identity());
  EXPECT_EQ(stats.valid_pixels, 320u * 240u);  // every pixel counts
  // Point-to-plane distance to the plane z = 1: exactly 1 - z up to float arithmetic (1e-5 m).
  EXPECT_NEAR(volume.voxel(on_axis(0.94)).distance, 0.06, 1e-5);
  EXPECT_NEAR(volume.voxel(on_axis(0.96)).distance, 0.04, 1e-5);
  EXPECT_NEAR(volume.voxel(on_axis(1.00)).distance, 0.00, 1e-5);
  EXPECT_NEAR(volume.voxel(on_axis(1.04)).distance, -0.04, 1e-5);
  // The weight is the cosine between the ray and the normal: the axis voxel projects to pixel
  // (160, 120), half a pixel off the axis, cosine 1 - 3e-6.
  EXPECT_NEAR(volume.voxel(on_axis(1.00)).weight, 1.0, 1e-5);
  // Outside the band [-8, 8] cm: not observed (the block of 0.90 m was touched, its voxel not).
  EXPECT_EQ(volume.voxel(on_axis(0.90)).weight, 0.0f);
  EXPECT_EQ(volume.voxel(on_axis(1.10)).weight, 0.0f);

  // With free-space carving, voxels in front of the band get +truncation.
  TsdfOptions carve;
  carve.carve_free_space = true;
  TsdfVolume carved(carve);
  carved.integrate(frontal_plane(1.0), nullptr, mm::test::test_camera(), Pose::Identity());
  EXPECT_NEAR(carved.voxel(on_axis(0.90)).distance, 0.08, 1e-6);
  EXPECT_NEAR(carved.voxel(on_axis(0.90)).weight, 1.0, 1e-5);
  EXPECT_EQ(carved.voxel(on_axis(1.10)).weight, 0.0f);
}

TEST(Tsdf, InverseSquareWeightWithDropOffBehindTheSurface) {
  TsdfOptions options;
  options.weighting = Weighting::kInverseSquareDepth;
  TsdfVolume volume(options);
  for (int i = 0; i < 3; ++i) {
    volume.integrate(frontal_plane(2.0), nullptr, mm::test::test_camera(), Pose::Identity());
  }
  // Three frames at z = 2 m: 3 / 4 in front; at 4 cm behind, Voxblox's drop-off
  // (0.08 - 0.04) / (0.08 - 0.02) = 2/3 of that. Float arithmetic and the cosine of the axis
  // pixel's ray (1 - 3e-6), relative error < 1e-5.
  EXPECT_NEAR(volume.voxel(on_axis(1.96)).weight, 0.75, 1e-5);
  EXPECT_NEAR(volume.voxel(on_axis(2.04)).weight, 0.75 * 2.0 / 3.0, 1e-5);
  EXPECT_NEAR(volume.voxel(on_axis(2.04)).distance, -0.04, 1e-5);
}

TEST(Tsdf, WeightIsCappedAndColourIsAveraged) {
  TsdfOptions options;
  options.max_weight = 2.0;
  TsdfVolume volume(options);
  const auto camera = mm::test::test_camera();
  const DepthImage depth = frontal_plane(1.0);
  mm::ColorImage red(camera.width, camera.height, 0), blue(camera.width, camera.height, 0);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      red.at(u, v, 0) = 200;
      blue.at(u, v, 2) = 100;
    }
  }
  volume.integrate(depth, &red, camera, Pose::Identity());
  volume.integrate(depth, &blue, camera, Pose::Identity());
  const auto voxel = volume.voxel(on_axis(1.0));
  // Equal weights: the mean of the two colours, exactly representable in float.
  EXPECT_FLOAT_EQ(voxel.color.x(), 100.0f);
  EXPECT_FLOAT_EQ(voxel.color.y(), 0.0f);
  EXPECT_FLOAT_EQ(voxel.color.z(), 50.0f);
  volume.integrate(depth, &blue, camera, Pose::Identity());
  EXPECT_FLOAT_EQ(volume.voxel(on_axis(1.0)).weight, 2.0f);  // capped at max_weight
}

/// A plane through (0, 0, 1) tilted by `degrees` about the camera's y axis, seen from the origin.
Plane tilted_plane(double degrees) {
  const double a = degrees * M_PI / 180;
  return Plane{Eigen::Vector3d(std::sin(a), 0, -std::cos(a)), -std::cos(a)};
}

TEST(Tsdf, PointToPlaneDistanceIsExactOnATiltedPlane) {
  // A plane 50 degrees off the view direction. The voxel at (0, 0, 0.98), 2 cm in front of the
  // plane along the axis, is 2 cm * cos 50 = 1.29 cm from it; it projects to pixel (160, 120), half
  // a pixel off the axis. The point-to-plane distance is the true one up to float arithmetic
  // (1e-5 m); its weight is the cosine between that pixel's ray and the normal, to 1e-4: depth
  // is not linear in the pixel on a slanted plane, so its tile's second differences read about
  // 0.01 mm of depth noise, which raises the weight by 5e-5 of itself (grazing_factor in
  // voxel_update.cpp). The projective distance is (depth - z) * ray length at that pixel: 1.7
  // times the true distance.
  const Plane plane = tilted_plane(50);
  const auto camera = mm::test::test_camera();
  const DepthImage depth = mm::test::render_depth(camera, Pose::Identity(), plane);
  const Eigen::Vector3i index(0, 0, 49);
  const double truth = plane.distance(index.cast<double>() * 0.02);
  const Eigen::Vector3d ray((160 - camera.cx) / camera.fx, (120 - camera.cy) / camera.fy, 1.0);
  TsdfVolume plane_volume;
  plane_volume.integrate(depth, nullptr, camera, Pose::Identity());
  EXPECT_NEAR(plane_volume.voxel(index).distance, truth, 1e-5);
  EXPECT_NEAR(plane_volume.voxel(index).weight, std::abs(plane.normal.dot(ray)) / ray.norm(), 1e-4);
  TsdfOptions projective;
  projective.distance = mm::tsdf::Distance::kProjective;
  TsdfVolume projective_volume(projective);
  projective_volume.integrate(depth, nullptr, camera, Pose::Identity());
  const double along_ray = (depth.at(160, 120) - 0.98) * ray.norm();
  EXPECT_NEAR(projective_volume.voxel(index).distance, along_ray, 1e-5);
  EXPECT_GT(along_ray, 1.6 * truth);
  EXPECT_FLOAT_EQ(projective_volume.voxel(index).weight, 1.0f);
}

TEST(Tsdf, WeightIsAHeadOnViewsVarianceOverThisOnes) {
  // A frontal plane at 2 m whose depths alternate by +-5 mm in a checkerboard. Every second
  // difference is then 4 * 5 mm, so each tile measures a noise deviation sigma = 20 mm
  // sqrt(pi / 12) (pixel_planes.cpp), and every central slope is 0: the planes face the optical
  // axis, at cosine c = 1 / ray to a pixel's ray (ray: its length per unit depth). A measurement
  // at depth d weighs c (sigma^2 ray^2 + m^2) / (c^2 sigma^2 ray^2 + m^2), m^2 = d^2 / (12 fx fy)
  // the variance of a position across the pixel's footprint: the depth noise moves the point by
  // c sigma ray along the normal, a head-on view's by sigma ray. Without the pattern (no noise)
  // the weight is the cosine c itself. The voxel (1.08, 0.78, 2.00) projects to pixel (316, 233),
  // 34 degrees off the axis. Float arithmetic: relative error < 1e-5.
  const auto camera = mm::test::test_camera();
  const double delta = 0.005;
  DepthImage checkered = frontal_plane(2.0);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u)
      checkered.at(u, v) += float((u + v) % 2 ? -delta : delta);
  }
  TsdfVolume noisy, clean;
  noisy.integrate(checkered, nullptr, camera, Pose::Identity());
  clean.integrate(frontal_plane(2.0), nullptr, camera, Pose::Identity());
  const Eigen::Vector3i voxel(54, 39, 100);
  const Eigen::Vector3d ray((316 - camera.cx) / camera.fx, (233 - camera.cy) / camera.fy, 1.0);
  const double c = 1.0 / ray.norm(), d = 2.0 - delta;  // 316 + 233 is odd
  const double sigma = 4 * delta * std::sqrt(M_PI / 12), m2 = d * d / (12 * camera.fx * camera.fy);
  const double head_on = sigma * sigma * ray.squaredNorm();
  const double expected = c * (head_on + m2) / (c * c * head_on + m2);
  EXPECT_NEAR(noisy.voxel(voxel).weight, expected, 1e-5 * expected);
  EXPECT_GT(expected, 1.3 * c);  // the noise lies mostly along this oblique plane
  EXPECT_NEAR(clean.voxel(voxel).weight, c, 1e-5);
}

TEST(Tsdf, EveryKthPixelKeepsTheMeasurementOfItsPixel) {
  // The tilted plane above fused from every second pixel: the voxel (0, 0, 0.98) projects to
  // kept pixel (80, 60) (u = 79.75 with the halved camera), which is pixel (160, 120) of the
  // full frame, the one it projects to there. Its distance and weight are those of the full
  // frame's, to float arithmetic (1e-5), the weight to 2e-4: the kept pixels' footprints and
  // second differences (the slanted plane's, about 0.01 mm: see the test above) are those of a
  // coarser image.
  const Plane plane = tilted_plane(50);
  const auto camera = mm::test::test_camera();
  const DepthImage depth = mm::test::render_depth(camera, Pose::Identity(), plane);
  const Eigen::Vector3i index(0, 0, 49);
  TsdfVolume every_pixel;
  every_pixel.integrate(depth, nullptr, camera, Pose::Identity());
  TsdfOptions options;
  options.pixel_step = 2;
  TsdfVolume every_second(options);
  every_second.integrate(depth, nullptr, camera, Pose::Identity());
  EXPECT_NEAR(every_second.voxel(index).distance, plane.distance(index.cast<double>() * 0.02),
              1e-5);
  EXPECT_NEAR(every_second.voxel(index).weight, every_pixel.voxel(index).weight, 2e-4);
  // Every voxel both update is within float arithmetic of the other's (the plane is exact from
  // any of its pixels), and a quarter of the pixels still reach most voxels.
  std::size_t both = 0, only_every_pixel = 0;
  for (int x = -20; x <= 20; ++x) {
    for (int z = 40; z <= 60; ++z) {
      const auto full = every_pixel.voxel({x, 0, z}), kept = every_second.voxel({x, 0, z});
      if (full.weight > 0 && kept.weight > 0) {
        ++both;
        EXPECT_NEAR(kept.distance, full.distance, 1e-5) << x << " " << z;
      } else if (full.weight > 0) {
        ++only_every_pixel;
      }
    }
  }
  EXPECT_GT(both, 100u);
  EXPECT_LE(only_every_pixel, both / 20);
}

TEST(Tsdf, PixelStepKeepsTwoPixelsAcrossAVoxelAtTheFarthestDepth) {
  // floor(voxel * f / (2 max_depth)), from 1 to 8, for a 640 x 480 camera with f = 525.
  mm::PinholeCamera camera{640, 480, 525, 525, 319.5, 239.5};
  const auto step = [&](double voxel, double max_depth, int fixed = 0) {
    TsdfOptions options;
    options.voxel_size = voxel;
    options.max_depth = max_depth;
    options.pixel_step = fixed;
    return mm::tsdf::detail::pixel_step(options, camera);
  };
  EXPECT_EQ(step(0.01, 1.2), 2);  // 4.4 pixels per voxel at 1.2 m
  EXPECT_EQ(step(0.02, 4.0), 1);  // 2.6
  EXPECT_EQ(step(0.01, 4.0), 1);  // 1.3
  EXPECT_EQ(step(0.05, 1.0), 8);  // 26, capped
  EXPECT_EQ(step(0.01, 4.0, 3), 3);
  // Pixel (u, v) of the camera with step 3 is pixel (3 u, 3 v) of the full one (to 1e-9 pixel).
  const mm::PinholeCamera kept = camera.every_kth_pixel(3);
  EXPECT_EQ(kept.width, 214);
  EXPECT_EQ(kept.height, 160);
  const Eigen::Vector3d point(0.3, -0.2, 1.7);
  EXPECT_LT((3 * kept.project(point) - camera.project(point)).norm(), 1e-9);
}

TEST(Tsdf, BandBehindTheSurfaceEndsWhereTheSurfaceVisiblyEnds) {
  // A 60 cm square plate (the front face of a box, z = 1 m) in front of a wall at z = 2 m, seen
  // head-on from the origin: the plate's silhouette is a depth jump of 1 m.
  const Box plate{{-0.3, -0.3, 1.0}, {0.3, 0.3, 1.2}};
  const Plane wall{Eigen::Vector3d::UnitZ(), 2.0};
  const auto camera = mm::test::test_camera();
  const DepthImage depth = mm::test::render_depth(camera, Pose::Identity(), plate, wall);
  TsdfVolume bounded;
  bounded.integrate(depth, nullptr, camera, Pose::Identity());
  // Far from the silhouette (30 cm sideways, more than the truncation) the band behind the plate
  // is the whole truncation: the voxel 6 cm behind its centre gets -6 cm (exact, 1e-5 m).
  EXPECT_NEAR(bounded.voxel({0, 0, 53}).distance, -0.06, 1e-5);
  // 2 cm from the silhouette (x = 0.28 m; its pixel is 7.4 pixels, 2.5 cm at 1 m, from the
  // plate's edge) the band behind ends after less than 2 cm: the voxel 4 cm behind is not
  // updated. Just behind the surface (0.25 voxel, the least band) it still is: the voxel on the
  // surface gets 0.
  EXPECT_EQ(bounded.voxel({14, 0, 52}).weight, 0.0f);
  EXPECT_NEAR(bounded.voxel({14, 0, 50}).distance, 0.0, 1e-5);
  EXPECT_GT(bounded.voxel({14, 0, 50}).weight, 0.0f);
  // The wall's pixels next to the plate's silhouette belong to the far side of the jump: the wall
  // goes on behind the plate, so its band is whole. The bound is kept per 4 x 4 pixel tile, and
  // the wall pixels 247 of the plate's last tile (244-247) share its bound; voxel (0.64, 0, 2.06)
  // projects to pixel 250 (u = 249.6), in the next tile, 3.5 pixels from the plate's edge at
  // u = 246.5, and gets -6 cm.
  EXPECT_NEAR(bounded.voxel({32, 0, 103}).distance, -0.06, 1e-5);
  // Without the bound the voxel behind the plate's edge is updated (inside the plate here, but
  // the same ray geometry marks voxels beyond a turned-away face inside: docs/fusion.md).
  TsdfOptions options;
  options.bound_behind_band = false;
  TsdfVolume unbounded(options);
  unbounded.integrate(depth, nullptr, camera, Pose::Identity());
  EXPECT_NEAR(unbounded.voxel({14, 0, 52}).distance, -0.04, 1e-5);
}

TEST(Tsdf, ScatteredDropoutsAndTheImageBorderEndNoSurface) {
  // A wall filling the view at z = 1 m, with 2% of its pixels missing at random, as a depth
  // sensor drops them. A dropout, or the image border, is not where the wall ends, so the band
  // behind it stays the whole truncation: the voxels 6 cm behind the wall get -6 cm (exact, 1e-5
  // m). When each dropout and the border counted as a surface end, about every pixel had one
  // within two tiles and these voxels were left out (weight 0), and fusing the synthetic room
  // with true poses lost accuracy (0.97 -> 4.3 mm).
  DepthImage depth = frontal_plane(1.0);
  std::mt19937 random(5);
  std::uniform_real_distribution<double> uniform(0, 1);
  for (float& d : depth.data) {
    if (uniform(random) < 0.02) d = 0;
  }
  const auto camera = mm::test::test_camera();
  TsdfVolume volume;
  volume.integrate(depth, nullptr, camera, Pose::Identity());
  const auto missing_near = [&](const Eigen::Vector3i& voxel) {
    const Eigen::Vector3d p = voxel.cast<double>() * 0.02;
    const int u = int(std::lround(camera.fx * p.x() / p.z() + camera.cx));
    const int v = int(std::lround(camera.fy * p.y() / p.z() + camera.cy));
    for (int dv = -1; dv <= 1; ++dv) {
      for (int du = -1; du <= 1; ++du) {
        const int uu = std::clamp(u + du, 0, camera.width - 1);
        const int vv = std::clamp(v + dv, 0, camera.height - 1);
        if (depth.at(uu, vv) == 0) return true;
      }
    }
    return false;
  };
  int checked = 0;
  // Inside the image, and 6 pixels from its left, right, top and bottom borders.
  for (const Eigen::Vector3i& voxel :
       {Eigen::Vector3i(-20, -15, 53), Eigen::Vector3i(-10, 0, 53), Eigen::Vector3i(0, 15, 53),
        Eigen::Vector3i(10, -15, 53), Eigen::Vector3i(20, 0, 53), Eigen::Vector3i(15, 10, 53),
        Eigen::Vector3i(-15, 10, 53), Eigen::Vector3i(5, -5, 53), Eigen::Vector3i(-28, 0, 53),
        Eigen::Vector3i(28, 0, 53), Eigen::Vector3i(0, -21, 53), Eigen::Vector3i(0, 21, 53)}) {
    if (missing_near(voxel)) continue;
    ++checked;
    EXPECT_NEAR(volume.voxel(voxel).distance, -0.06, 1e-5) << voxel.transpose();
  }
  EXPECT_GE(checked, 8);
}

TEST(Tsdf, ADepthOfZeroIsMissingAlsoWithNoMinimumDepth) {
  // A wall at z = 1 m with a 40 cm square hole (depth 0) in its middle. With min_depth 0, the
  // hole's pixels must still be missing measurements, not a surface at the camera: the hole ends
  // the wall, so the voxel 4 cm behind the wall 2 cm from the hole's rim (x = 0.22 m, 6 pixels
  // from it at 1 m) is not updated, and the grid is the one min_depth 1 mm gives, bit for bit.
  DepthImage depth = frontal_plane(1.0);
  const auto camera = mm::test::test_camera();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const double x = (u - camera.cx) / camera.fx, y = (v - camera.cy) / camera.fy;
      if (std::abs(x) < 0.2 && std::abs(y) < 0.2) depth.at(u, v) = 0;
    }
  }
  const auto fused = [&](double min_depth) {
    TsdfOptions options;
    options.min_depth = min_depth;
    auto volume = std::make_unique<TsdfVolume>(options);
    volume->integrate(depth, nullptr, camera, Pose::Identity());
    return volume;
  };
  const auto no_minimum = fused(0.0), one_millimetre = fused(0.001);
  EXPECT_EQ(no_minimum->content_hash(), one_millimetre->content_hash());
  EXPECT_EQ(no_minimum->voxel({11, 0, 52}).weight, 0.0f);
  EXPECT_NEAR(no_minimum->voxel({11, 0, 50}).distance, 0.0, 1e-5);
  // Far from the hole (more than the truncation) the band behind is whole.
  EXPECT_NEAR(no_minimum->voxel({0, 17, 53}).distance, -0.06, 1e-5);
}

TEST(Tsdf, BandBehindANoisySurfaceIsNotCutInsideItsNoise) {
  // A wall at z = 2 m with a 60 cm square hole, seen 30 times from the origin with independent
  // depth noise of 2.5 cm (a structured-light sensor's at about 4 m). Near the hole's rim, and
  // wherever a noise spike passes for a depth jump, the band behind the wall is bounded by the
  // lateral distance to that end, often less than the noise: cut there, the deeper part of the
  // scatter is dropped, the averaged distances are biased positive and the surface moves away
  // from the camera. The band reaches at least three noise deviations (measured from the frames'
  // second differences) instead: the zero crossing 4-8 cm from the rim is within 3 mm of the wall
  // (mean over 33 columns; measured 1.5 mm in front). Cut at the lateral distance alone, it was
  // 31 mm behind.
  const auto camera = mm::test::test_camera();
  const DepthImage wall = frontal_plane(2.0);
  std::mt19937 random(11);
  std::normal_distribution<float> noise(0.0f, 0.025f);
  TsdfVolume volume;
  for (int frame = 0; frame < 30; ++frame) {
    DepthImage depth = wall;
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const double x = 2.0 * (u - camera.cx) / camera.fx, y = 2.0 * (v - camera.cy) / camera.fy;
        float& d = depth.at(u, v);
        d = std::abs(x) < 0.3 && std::abs(y) < 0.3 ? 0.0f : d + noise(random);
      }
    }
    volume.integrate(depth, nullptr, camera, Pose::Identity());
  }
  double crossing_sum = 0;
  int columns = 0;
  for (int x = 17; x <= 19; ++x) {  // 0.34-0.38 m: 4-8 cm from the rim at x = 0.3 m
    for (int y = -5; y <= 5; ++y) {
      for (int k = 95; k < 105; ++k) {
        const auto a = volume.voxel({x, y, k}), b = volume.voxel({x, y, k + 1});
        if (a.weight > 0 && b.weight > 0 && a.distance > 0 && b.distance <= 0) {
          crossing_sum += 0.02 * (k + a.distance / (a.distance - b.distance));
          ++columns;
          break;
        }
      }
    }
  }
  ASSERT_EQ(columns, 33);
  EXPECT_NEAR(crossing_sum / columns, 2.0, 0.003);
}

/// RMS over the voxel columns along z in |x|, |y| < 0.3 m of the distance from `plane` of the
/// zero crossing of `volume` near depth z0 (1 cm voxels); counts the columns in `columns`.
double zero_crossing_rms(const TsdfVolume& volume, const Plane& plane, double z0, int& columns) {
  double sum2 = 0;
  columns = 0;
  const int k0 = int(std::lround(z0 / 0.01));
  for (int x = -30; x <= 30; ++x) {
    for (int y = -30; y <= 30; ++y) {
      for (int k = k0 - 40; k < k0 + 40; ++k) {
        const auto a = volume.voxel({x, y, k}), b = volume.voxel({x, y, k + 1});
        if (a.weight > 0 && b.weight > 0 && a.distance > 0 && b.distance <= 0) {
          const double z = 0.01 * (k + a.distance / (a.distance - b.distance));
          const double error = plane.distance(Eigen::Vector3d(0.01 * x, 0.01 * y, z));
          sum2 += error * error;
          ++columns;
          break;
        }
      }
    }
  }
  return columns > 0 ? std::sqrt(sum2 / columns) : std::numeric_limits<double>::infinity();
}

TEST(Tsdf, NoisyFarDepthTiltsNoPlaneItCannotMeasure) {
  // A wall 3 m away, 30 degrees off the view direction, seen 20 times from positions a few cm
  // apart with independent depth noise of 1.5 cm (a structured-light sensor's at about 3 m) at
  // 1 cm voxels and 4 cm truncation. A pixel there spans 1 cm, so the depth differences across
  // a pixel that give its normal are mostly noise (2.1 cm of noise on a 1.2 cm true difference):
  // taken as they were, those normals tilted every measurement's plane at random, and the fused
  // wall was 4.4 mm RMS from the truth against 3.1 mm with the projective distance (1.44x).
  // Each slope is now shrunk by its Wiener gain from its tile's measured noise and slopes
  // (slope_gain in pixel_planes.cpp): 3.3 mm, 1.08x the projective distance's.
  const auto camera = mm::test::test_camera();
  const double a = 30 * M_PI / 180;
  const Plane wall{Eigen::Vector3d(std::sin(a), 0, -std::cos(a)), -3.0 * std::cos(a)};
  std::mt19937 random(5);
  std::normal_distribution<float> noise(0.0f, 0.015f);
  TsdfOptions options;
  options.voxel_size = 0.01;
  options.truncation = 0.04;
  TsdfOptions projective = options;
  projective.distance = mm::tsdf::Distance::kProjective;
  TsdfVolume with_planes(options), with_rays(projective);
  for (int frame = 0; frame < 20; ++frame) {
    Pose pose = Pose::Identity();
    pose.translation() = Eigen::Vector3d(0.013 * (frame % 5), 0.011 * (frame / 5), 0);
    DepthImage depth = mm::test::render_depth(camera, pose, wall);
    for (float& d : depth.data) d = d > 0 ? d + noise(random) : d;
    with_planes.integrate(depth, nullptr, camera, pose);
    with_rays.integrate(depth, nullptr, camera, pose);
  }
  int plane_columns = 0, ray_columns = 0;
  const double plane_rms = zero_crossing_rms(with_planes, wall, 3.0, plane_columns);
  const double ray_rms = zero_crossing_rms(with_rays, wall, 3.0, ray_columns);
  EXPECT_GT(plane_columns, 3000);
  EXPECT_GT(ray_columns, 3000);
  EXPECT_LT(ray_rms, 0.004);
  EXPECT_LT(plane_rms, 1.2 * ray_rms) << plane_rms << " against " << ray_rms;
}

TEST(Tsdf, PredictedDepthIsTheFusedSurface) {
  // A plane tilted by 40 degrees and a sphere in front of it, fused from five views 10 cm apart,
  // predicted from a sixth pose between them, away from the sphere's silhouette (3 pixels). The
  // plane's distance field is linear, so trilinear samples of it are exact and so is the linear
  // interpolation of their zero: float rounding, < 0.1 mm. The sphere's (radius 12 cm) is
  // curved within a 2 cm voxel: < 1 mm.
  const auto camera = mm::test::test_camera();
  const Plane plane = tilted_plane(40);
  const Sphere sphere{Eigen::Vector3d(0.1, 0.05, 0.75), 0.12};
  auto view = [](double x) {
    Pose T = Pose::Identity();
    T.translation() = Eigen::Vector3d(x, 0.02 * x, 0);
    return T;
  };
  TsdfVolume volume;
  for (int i = -2; i <= 2; ++i) {
    volume.integrate(mm::test::render_depth(camera, view(0.1 * i), plane, sphere), nullptr, camera,
                     view(0.1 * i));
  }
  const Pose between = view(0.05);
  const DepthImage predicted = mm::tsdf::predict_depth(volume, camera, between);
  const DepthImage truth = mm::test::render_depth(camera, between, plane, sphere);
  // Within two voxels of the sphere's silhouette (16 pixels at 0.7 m) a voxel's band holds both
  // surfaces, and every view's rays pass it at other angles: the TSDF is not either surface there.
  const int margin = 16;
  mm::Image<std::uint8_t> near_silhouette(camera.width, camera.height, 0);
  for (int v = 1; v < camera.height - 1; ++v) {
    for (int u = 1; u < camera.width - 1; ++u) {
      const float z = truth.at(u, v);
      if (std::abs(truth.at(u + 1, v) - z) < 0.05f && std::abs(truth.at(u, v + 1) - z) < 0.05f) {
        continue;
      }
      for (int dv = std::max(0, v - margin); dv <= std::min(camera.height - 1, v + margin); ++dv) {
        for (int du = std::max(0, u - margin); du <= std::min(camera.width - 1, u + margin); ++du) {
          near_silhouette.at(du, dv) = 1;
        }
      }
    }
  }
  double worst_plane = 0, worst_sphere = 0;
  std::size_t compared = 0, missing = 0;
  for (int v = margin; v < camera.height - margin; ++v) {
    for (int u = margin; u < camera.width - margin; ++u) {
      const double z = truth.at(u, v), p = predicted.at(u, v);
      if (z <= 0) {
        EXPECT_EQ(p, 0.0f) << u << " " << v;
        continue;
      }
      if (near_silhouette.at(u, v)) continue;
      if (p <= 0) {
        ++missing;
        continue;
      }
      ++compared;
      const Eigen::Vector3d x = between * camera.unproject(u, v, z);
      const bool on_sphere = std::abs((x - sphere.center).norm() - sphere.radius) < 1e-4;
      double& worst = on_sphere ? worst_sphere : worst_plane;
      worst = std::max(worst, std::abs(p - z));
    }
  }
  EXPECT_LT(worst_plane, 1e-4);
  EXPECT_LT(worst_sphere, 1e-3);
  EXPECT_LT(double(missing), 0.01 * double(compared));  // only where no view saw it

  // Searched within 10 cm of a measurement: the same surface where it is there (to float
  // rounding of the other samples), and nothing where the measurement is 20 cm behind it (on the
  // plane, away from the sphere, nothing lies within [z + 0.1, z + 0.3]).
  const DepthImage near = mm::tsdf::predict_depth_near(volume, camera, between, truth, 0.1);
  DepthImage behind = truth;
  for (float& z : behind.data) z = z > 0 ? z + 0.2f : 0.0f;
  const DepthImage none = mm::tsdf::predict_depth_near(volume, camera, between, behind, 0.1);
  std::size_t same = 0, found_behind = 0, plane_pixels = 0, measured = 0;
  for (int v = margin; v < camera.height - margin; ++v) {
    for (int u = margin; u < camera.width - margin; ++u) {
      const double z = truth.at(u, v), p = predicted.at(u, v);
      if (z <= 0 || p <= 0 || near_silhouette.at(u, v)) continue;
      ++measured;
      same += std::abs(near.at(u, v) - p) < 1e-5;
      const Eigen::Vector3d x = between * camera.unproject(u, v, z);
      if (std::abs((x - sphere.center).norm() - sphere.radius) < 1e-4) continue;
      ++plane_pixels;
      found_behind += none.at(u, v) > 0;
    }
  }
  EXPECT_EQ(same, measured);
  EXPECT_GT(plane_pixels, 10000u);
  EXPECT_EQ(found_behind, 0u);
  EXPECT_THROW(mm::tsdf::predict_depth_near(volume, camera, between, DepthImage(4, 4, 1.0f), 0.1),
               std::invalid_argument);
}

TEST(Tsdf, MemoryFollowsTheSurfaceNotTheBoundingBox) {
  TsdfVolume volume;
  const auto camera = mm::test::test_camera();
  volume.integrate(frontal_plane(3.0), nullptr, camera, Pose::Identity());
  // The visible part of the plane z = 3 m: (320 / 290 * 3) x (240 / 290 * 3) m = 8.2 m^2.
  const double area = (320.0 / 290 * 3) * (240.0 / 290 * 3);
  const double voxel = 0.02;
  // Observed voxels: |sdf| <= 8 cm, where sdf = (3 - z) * (ray length per unit z, 1 to 1.24 over
  // this image): between 16 / 1.24 and 16 cm of slab, i.e. 6.4 to 8 layers of voxels (+ rounding).
  const double layers = double(volume.active_voxels()) / (area / (voxel * voxel));
  EXPECT_GT(layers, 6.0);
  EXPECT_LT(layers, 8.5);
  // A dense grid over the frustum's bounding box (the image at 3.08 m, 3.08 m deep) would need
  // about 6500 blocks of 16 cm; the slab needs 2-3 block layers over 8.2 m^2 (about 320 blocks a
  // layer).
  const double bbox_blocks = area * std::pow(3.08 / 3.0, 2) * 3.08 / std::pow(8 * voxel, 3);
  EXPECT_LT(double(volume.blocks()), bbox_blocks / 5);
  EXPECT_LT(double(volume.blocks()), 3.5 * area / std::pow(8 * voxel, 2));
  EXPECT_GT(volume.memory_bytes(), volume.blocks() * 8u * 8u * 8u * 20u);  // 4 + 4 + 12 bytes
}

TEST(Tsdf, OneAndTwoThreadsGiveIdenticalGrids) {
  const auto camera = mm::test::test_camera();
  const Sphere sphere{{0.1, -0.05, 0.2}, 0.3};
  const Box box{{-0.6, -0.5, -0.4}, {-0.2, 0.5, 0.1}};
  const auto poses = mm::test::views_around({0, 0, 0}, 1.4);
  auto fuse = [&](int threads, bool simd, int pixel_step = 0) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    TsdfOptions options;
    options.weighting = Weighting::kInverseSquareDepth;
    options.use_simd = simd;
    options.pixel_step = pixel_step;
    TsdfVolume volume(options);
    // Colours that differ per pixel and channel, so that a channel or lane mix-up shows.
    mm::ColorImage color(camera.width, camera.height, 0);
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        for (int ch = 0; ch < 3; ++ch)
          color.at(u, v, ch) = std::uint8_t((7 * u + 3 * v + 80 * ch) % 256);
      }
    }
    for (std::size_t i = 0; i < poses.size(); i += 3) {
      volume.integrate(mm::test::render_depth(camera, poses[i], sphere, box), &color, camera,
                       poses[i]);
    }
    return volume;
  };
  const TsdfVolume one = fuse(1, true), two = fuse(2, true);
  EXPECT_GT(one.active_voxels(), 10000u);
  EXPECT_EQ(one.active_voxels(), two.active_voxels());
  EXPECT_EQ(one.content_hash(), two.content_hash());  // every value, bit for bit
  // The scalar kernel computes the same bits as the AVX2 one (where the CPU has AVX2; elsewhere
  // both runs use the scalar kernel and this holds trivially).
  EXPECT_EQ(fuse(2, false).content_hash(), two.content_hash());
  // Likewise from every second pixel (the kept pixels' frame is fused by the same code).
  const std::uint64_t kept_two = fuse(2, true, 2).content_hash();
  EXPECT_EQ(fuse(1, true, 2).content_hash(), kept_two);
  EXPECT_EQ(fuse(2, false, 2).content_hash(), kept_two);
  EXPECT_NE(kept_two, two.content_hash());
}

// The grid that the default options fuse from a fixed analytic scene, pinned by its hash: any
// change of the fusion's numbers (a reordered sum, another rounding, a changed default) shows here,
// so that it is made on purpose. Update the value only with a measurement that says why.
TEST(Tsdf, DefaultGridOfAFixedSceneIsPinned) {
  const auto camera = mm::test::test_camera();
  const Sphere sphere{{0.1, -0.05, 0.2}, 0.3};
  const Box box{{-0.6, -0.5, -0.4}, {-0.2, 0.5, 0.1}};
  const auto poses = mm::test::views_around({0, 0, 0}, 1.4);
  mm::ColorImage color(camera.width, camera.height, 0);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      for (int ch = 0; ch < 3; ++ch) color.at(u, v, ch) = std::uint8_t((5 * u + 11 * v + ch) % 256);
    }
  }
  TsdfVolume volume;
  for (const mm::Pose& pose : poses) {
    volume.integrate(mm::test::render_depth(camera, pose, sphere, box), &color, camera, pose);
  }
  EXPECT_EQ(volume.active_voxels(), kPinnedActiveVoxels);
  EXPECT_EQ(volume.content_hash(), kPinnedGridHash);
}

TEST(Tsdf, UnusableFramesAndBadArguments) {
  const auto camera = mm::test::test_camera();
  TsdfVolume volume;
  const DepthImage empty(camera.width, camera.height, 0.0f);
  const auto stats = volume.integrate(empty, nullptr, camera, Pose::Identity());
  EXPECT_EQ(stats.valid_pixels, 0u);
  EXPECT_EQ(stats.blocks_touched, 0u);
  EXPECT_EQ(volume.blocks(), 0u);
  const DepthImage too_far = frontal_plane(5.0);  // beyond max_depth = 4 m
  EXPECT_EQ(volume.integrate(too_far, nullptr, camera, Pose::Identity()).valid_pixels, 0u);
  const DepthImage small(10, 10, 1.0f);
  EXPECT_THROW(volume.integrate(small, nullptr, camera, Pose::Identity()), std::invalid_argument);
  Pose broken = Pose::Identity();
  broken.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(volume.integrate(frontal_plane(1.0), nullptr, camera, broken),
               std::invalid_argument);
  DepthImage holes = frontal_plane(1.0);  // NaN and infinite depths are no measurement
  holes.at(3, 4) = std::numeric_limits<float>::quiet_NaN();
  holes.at(5, 6) = std::numeric_limits<float>::infinity();
  EXPECT_EQ(volume.integrate(holes, nullptr, camera, Pose::Identity()).valid_pixels,
            320u * 240u - 2u);
  TsdfOptions bad;
  bad.truncation = 0.01;  // below the voxel size
  EXPECT_THROW(TsdfVolume{bad}, std::invalid_argument);
  bad = TsdfOptions{};
  bad.max_depth = 0.05;  // below min_depth
  EXPECT_THROW(TsdfVolume{bad}, std::invalid_argument);
  for (const int step : {-1, 9}) {
    bad = TsdfOptions{};
    bad.pixel_step = step;  // 0 (chosen) and 1 to 8 only
    EXPECT_THROW(TsdfVolume{bad}, std::invalid_argument);
  }
}

}  // namespace
