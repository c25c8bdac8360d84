// Tests of mm_render: Embree ray casting against analytic depth, OSMesa rasterisation against the
// ray caster, the consistency statistics and picture, and the consistency pass over a recording.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numeric>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/sequence.h"
#include "multimesh/render/consistency.h"
#include "multimesh/render/consistency_pass.h"
#include "multimesh/render/picture_labels.h"
#include "multimesh/render/rasterizer.h"
#include "multimesh/render/ray_caster.h"
#include "temp_dir.h"

namespace mm::render {
namespace {

PinholeCamera vga() { return {640, 480, 525.0, 525.0, 319.5, 239.5, 5000.0}; }

/// A quad p0 p1 p2 p3 (counter-clockwise seen from the front) as two triangles, in one colour.
void add_quad(TriangleMesh& m, const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
              const Eigen::Vector3d& p2, const Eigen::Vector3d& p3, const Rgb8& color) {
  const int first = int(m.vertices.size());
  for (const Eigen::Vector3d& p : {p0, p1, p2, p3}) {
    m.vertices.push_back(p.cast<float>());
    m.colors.push_back(color);
  }
  m.triangles.emplace_back(first, first + 1, first + 2);
  m.triangles.emplace_back(first, first + 2, first + 3);
}

/// Axis-aligned box, faces outwards.
void add_box(TriangleMesh& m, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Rgb8& c) {
  const auto P = [&](int x, int y, int z) {
    return Eigen::Vector3d(x ? hi.x() : lo.x(), y ? hi.y() : lo.y(), z ? hi.z() : lo.z());
  };
  add_quad(m, P(0, 0, 0), P(0, 1, 0), P(1, 1, 0), P(1, 0, 0), c);  // -z
  add_quad(m, P(0, 0, 1), P(1, 0, 1), P(1, 1, 1), P(0, 1, 1), c);  // +z
  add_quad(m, P(0, 0, 0), P(1, 0, 0), P(1, 0, 1), P(0, 0, 1), c);  // -y
  add_quad(m, P(0, 1, 0), P(0, 1, 1), P(1, 1, 1), P(1, 1, 0), c);  // +y
  add_quad(m, P(0, 0, 0), P(0, 0, 1), P(0, 1, 1), P(0, 1, 0), c);  // -x
  add_quad(m, P(1, 0, 0), P(1, 1, 0), P(1, 1, 1), P(1, 0, 1), c);  // +x
}

/// Ray (through pixel u, v at T) against the axis-aligned box: z-depth of the nearest hit, or 0.
double analytic_box_depth(const PinholeCamera& c, const Pose& T, int u, int v,
                          const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d d = T.linear() * Eigen::Vector3d((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1);
  const Eigen::Vector3d o = T.translation();
  double t0 = 0, t1 = 1e30;
  for (int k = 0; k < 3; ++k) {
    double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  return t0 <= t1 ? t0 : 0.0;  // t along a direction with camera-z 1 is the z-depth
}

Pose camera_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  return look_at(eye, target, Eigen::Vector3d::UnitZ());
}

TEST(RayCaster, DepthOfATiltedPlaneMatchesTheAnalyticDepth) {
  // Plane n . p = c through (0, 0, 3) with a 30 degree tilt, seen from the origin along +z.
  const Eigen::Vector3d n = Eigen::Vector3d(0, std::sin(M_PI / 6), std::cos(M_PI / 6));
  const Eigen::Vector3d centre(0, 0, 3), a = n.unitOrthogonal(), b = n.cross(a);
  TriangleMesh mesh;
  const double s = 20;
  add_quad(mesh, centre - s * a - s * b, centre + s * a - s * b, centre + s * a + s * b,
           centre - s * a + s * b, Rgb8(200, 100, 50));
  const RayCaster caster(mesh);
  const PinholeCamera cam = vga();
  const RenderedView view = caster.render(cam, Pose::Identity());
  double worst = 0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d ray((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1);
      const double expected = n.dot(centre) / n.dot(ray);
      worst = std::max(worst, std::abs(view.depth.at(u, v) - expected));
    }
  }
  // 1e-4 m is the target for the rendered depth; float vertices and rays at 3-5 m give about 1e-6
  // m.
  EXPECT_LT(worst, 1e-4);
  // The normal faces the camera and is the plane's (sign flipped towards the camera).
  const Eigen::Vector3d normal(view.normal.at(320, 240, 0), view.normal.at(320, 240, 1),
                               view.normal.at(320, 240, 2));
  EXPECT_NEAR((normal + n).norm(), 0.0, 1e-5);  // single-precision normal of one triangle
}

TEST(RayCaster, DepthOfABoxMatchesSlabIntersection) {
  const Eigen::Vector3d lo(-0.4, -0.3, -0.25), hi(0.5, 0.35, 0.3);
  TriangleMesh mesh;
  add_box(mesh, lo, hi, Rgb8(10, 200, 30));
  const RayCaster caster(mesh);
  const PinholeCamera cam = vga();
  const Pose T = camera_at({1.6, -1.3, 1.1}, {0.05, 0.02, 0.0});
  const RenderedView view = caster.render(cam, T);
  double worst = 0;
  std::size_t hits = 0, disagreements = 0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const double expected = analytic_box_depth(cam, T, u, v, lo, hi);
      const double got = view.depth.at(u, v);
      if ((expected > 0) != (got > 0)) {
        ++disagreements;  // a ray through an edge may go either way in float
        continue;
      }
      if (expected > 0) {
        ++hits;
        worst = std::max(worst, std::abs(got - expected));
        EXPECT_GE(view.triangle_id.at(u, v), 0);
        EXPECT_LT(view.triangle_id.at(u, v), 12);
      } else {
        EXPECT_EQ(view.triangle_id.at(u, v), -1);
      }
    }
  }
  EXPECT_GT(hits, 20000u);
  EXPECT_LT(worst, 1e-4);        // the target, as above
  EXPECT_LE(disagreements, 5u);  // only rays grazing the silhouette to within float precision
  EXPECT_EQ(int(view.color.at(320, 240, 1)), 200);  // flat colour interpolates to itself
}

TEST(RayCaster, ColoursInterpolateBarycentrically) {
  TriangleMesh mesh;
  mesh.vertices = {{-1, -1, 2}, {1, -1, 2}, {0, 1, 2}};
  mesh.colors = {Rgb8(255, 0, 0), Rgb8(0, 255, 0), Rgb8(0, 0, 255)};
  mesh.triangles = {{0, 1, 2}};
  const RayCaster caster(mesh);
  PinholeCamera cam{101, 101, 50.0, 50.0, 50.0, 50.0, 1000.0};
  const RenderedView view = caster.render(cam, Pose::Identity());
  // Pixel (50, 50) looks at (0, 0, 2): barycentrics (0.25, 0.25, 0.5) of the corners.
  EXPECT_NEAR(view.color.at(50, 50, 0), 0.25 * 255, 1.0);  // 1 level: rounding to 8 bits
  EXPECT_NEAR(view.color.at(50, 50, 1), 0.25 * 255, 1.0);
  EXPECT_NEAR(view.color.at(50, 50, 2), 0.5 * 255, 1.0);
  EXPECT_EQ(view.triangle_id.at(50, 50), 0);
  EXPECT_EQ(view.triangle_id.at(0, 0), -1);  // outside the triangle
  EXPECT_EQ(view.depth.at(0, 0), 0.0f);
}

/// A small scene with varied depth: floor, two walls, boxes, a tilted panel.
TriangleMesh test_scene() {
  TriangleMesh m;
  add_quad(m, {-3, -3, 0}, {3, -3, 0}, {3, 3, 0}, {-3, 3, 0}, Rgb8(180, 170, 150));
  add_quad(m, {-3, 3, 0}, {3, 3, 0}, {3, 3, 2.5}, {-3, 3, 2.5}, Rgb8(150, 170, 190));
  add_quad(m, {3, -3, 0}, {3, -3, 2.5}, {3, 3, 2.5}, {3, 3, 0}, Rgb8(190, 150, 170));
  add_box(m, {-0.5, 0.5, 0}, {0.3, 1.2, 0.8}, Rgb8(200, 50, 40));
  add_box(m, {1.0, -0.5, 0}, {1.6, 0.2, 1.5}, Rgb8(40, 160, 60));
  add_quad(m, {-2, 1, 0.2}, {-1, 1.5, 0.2}, {-1, 1.8, 1.4}, {-2, 1.3, 1.4}, Rgb8(50, 60, 200));
  return m;
}

TEST(Rasterizer, DepthAgreesWithTheRayCaster) {
  const TriangleMesh mesh = test_scene();
  const RayCaster caster(mesh);
  Rasterizer raster(mesh);
  const PinholeCamera cam = vga();
  for (const Pose& T : {camera_at({-1.5, -2.5, 1.5}, {0.5, 1.0, 0.6}),
                        camera_at({2.0, -2.0, 2.0}, {0.0, 1.0, 0.3})}) {
    const RenderedView ray = caster.render(cam, T);
    const RasterView gl = raster.render(cam, T);
    std::size_t both = 0, within = 0, only_one = 0;
    for (std::size_t i = 0; i < ray.depth.data.size(); ++i) {
      const float a = ray.depth.data[i], b = gl.depth.data[i];
      if (a > 0 && b > 0) {
        ++both;
        if (std::abs(a - b) <= 0.001) ++within;
      } else if ((a > 0) != (b > 0)) {
        ++only_one;
      }
    }
    ASSERT_GT(both, 200000u);  // the scene fills most of the 307200 pixels
    // The two back ends agree within 1 mm on at least 99% of the pixels both cover (disagreements
    // are pixels on silhouettes, where a pixel centre falls on either side of an edge).
    EXPECT_GE(double(within) / double(both), 0.99);
    EXPECT_LT(double(only_one) / double(both), 0.01);  // coverage differs only along edges
  }
}

TEST(Rasterizer, RendersLargeImagesAndShadesColour) {
  const TriangleMesh mesh = test_scene();
  Rasterizer raster(mesh);
  const auto views = orbit_views(mesh, 1600, 1200, 2);
  ASSERT_EQ(views.size(), 2u);
  const RasterView out = raster.render(views[0].camera, views[0].T_world_camera);
  ASSERT_EQ(out.color.width, 1600);
  ASSERT_EQ(out.color.height, 1200);
  std::size_t covered = 0;
  for (float d : out.depth.data) covered += d > 0;
  // The orbit view frames the whole bounding box: the scene covers a good part of the picture
  // and does not spill over it (a few tenths, from the framing of a box in a 50 degree view).
  EXPECT_GT(double(covered) / out.depth.data.size(), 0.15);
  EXPECT_LT(double(covered) / out.depth.data.size(), 0.9);
  const OverviewView top = top_down_view(mesh, 800, 600);
  const RasterView t = raster.render(top.camera, top.T_world_camera);
  // The middle of a top-down view sees the floor (or the boxes on it), lit by the head-light:
  // colour between the ambient share and the full vertex colour.
  const auto* px = t.color.pixel(400, 300);
  EXPECT_GT(int(px[0]) + px[1] + px[2], 100);
}

TEST(RayCaster, SameResultForAnyThreadCount) {
  const TriangleMesh mesh = test_scene();
  const RayCaster caster(mesh);
  const PinholeCamera cam = vga();
  const Pose T = camera_at({-1.5, -2.5, 1.5}, {0.5, 1.0, 0.6});
  RenderedView one, many;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = caster.render(cam, T);
  }
  many = caster.render(cam, T);
  EXPECT_EQ(one.depth.data, many.depth.data);  // bit-identical: each pixel is its own ray
  EXPECT_EQ(one.color.data, many.color.data);
  EXPECT_EQ(one.triangle_id.data, many.triangle_id.data);
}

TEST(Consistency, ResidualStatisticsOfKnownImages) {
  DepthImage recorded(4, 2, 0.0f), rendered(4, 2, 0.0f);
  // Residuals +0.01, -0.02, +0.05, +0.10 where both are valid; one pixel only recorded, one only
  // rendered, two with neither.
  const float rec[8] = {1.01f, 0.98f, 2.05f, 3.10f, 1.0f, 0.0f, 0.0f, 0.0f};
  const float ren[8] = {1.00f, 1.00f, 2.00f, 3.00f, 0.0f, 1.0f, 0.0f, 0.0f};
  std::copy(rec, rec + 8, recorded.data.begin());
  std::copy(ren, ren + 8, rendered.data.begin());
  const DepthResidual r = depth_residual(recorded, rendered);
  const DepthResidualStats s = residual_stats(abs_residuals(r));
  EXPECT_EQ(s.both_valid, 4u);
  // Median of {0.01, 0.02, 0.05, 0.10} is 0.035; float inputs carry ~1e-7 of error.
  EXPECT_NEAR(s.median_abs_residual_m, 0.035, 1e-6);
  EXPECT_DOUBLE_EQ(s.inlier_ratio, 0.5);  // 0.01 and 0.02 are within 3 cm
  EXPECT_NEAR(r.residual.at(1, 0), -0.02, 1e-6);
  EXPECT_EQ(r.valid.at(0, 1), 0);
  EXPECT_THROW(depth_residual(recorded, DepthImage(3, 2)), std::invalid_argument);
}

TEST(Consistency, AbsoluteResidualsWithoutTheImagesAreThoseOfTheResidualImage) {
  DepthImage recorded(7, 5, 0.0f), rendered(7, 5, 0.0f);
  for (std::size_t i = 0; i < recorded.data.size(); ++i) {
    // Both valid, one missing, the other missing, a NaN and an infinity among them.
    recorded.data[i] = i % 5 == 1 ? 0.0f : 1.0f + 0.013f * float(i);
    rendered.data[i] = i % 7 == 2 ? 0.0f : 1.5f - 0.011f * float(i);
  }
  recorded.data[3] = std::numeric_limits<float>::quiet_NaN();
  rendered.data[4] = std::numeric_limits<float>::infinity();
  const std::vector<float> direct = abs_depth_residuals(recorded, rendered);
  EXPECT_EQ(direct, abs_residuals(depth_residual(recorded, rendered)));  // bit for bit, in order
  EXPECT_EQ(direct.size(), 22u);  // 35 pixels less 7 + 5 missing (1 in both) and 2 non-finite
  EXPECT_THROW(abs_depth_residuals(recorded, DepthImage(5, 7, 1.0f)), std::invalid_argument);
}

TEST(Consistency, PooledHistogramGivesTheMedianWithinHalfABinAndTheExactInlierRatio) {
  // 200,001 residuals (an odd count: one middle element), log-uniform over 0.1 mm .. 3 m so that
  // some fall past the histogram's 2 m, pooled in two parts.
  std::vector<float> all;
  ResidualHistogram first, second;
  std::uint64_t state = 12345;
  for (int i = 0; i < 200001; ++i) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    const double u = double(state >> 11) / double(1ull << 53);
    const auto r = static_cast<float>(1e-4 * std::pow(3.0 / 1e-4, u));
    all.push_back(r);
    (i % 3 ? first : second).add(r);
  }
  ResidualHistogram pooled;
  pooled.add(first);
  pooled.add(second);
  const DepthResidualStats exact = residual_stats(all);
  const DepthResidualStats binned = pooled.stats();
  EXPECT_EQ(binned.both_valid, all.size());
  EXPECT_NEAR(binned.median_abs_residual_m, exact.median_abs_residual_m,
              0.5 * ResidualHistogram::kBinWidthM + 1e-9);
  EXPECT_DOUBLE_EQ(binned.inlier_ratio, exact.inlier_ratio);
  // A median past the last bin is reported as its lower edge, 2 m.
  ResidualHistogram far;
  for (float r : {2.5f, 3.0f, 0.01f}) far.add(r);
  EXPECT_DOUBLE_EQ(far.stats().median_abs_residual_m, ResidualHistogram::kMaxM);
  EXPECT_DOUBLE_EQ(far.stats().inlier_ratio, 1.0 / 3.0);
  EXPECT_EQ(ResidualHistogram().stats().both_valid, 0u);
}

TEST(Consistency, PictureHasThreePanelsAndTheScaleBarEnds) {
  ConsistencyPanels p;
  p.rendered_color = ColorImage(80, 60, 100);
  p.residual.residual = Image<float>(80, 60, 0.0f);
  p.residual.valid = Image<std::uint8_t>(80, 60, 1);
  p.residual_scale_m = 0.1;
  p.caption = "test";
  const ColorImage out = compose_consistency_image(p);
  EXPECT_EQ(out.width, 3 * 80);
  EXPECT_EQ(out.height, 26 + 60 + 46);  // caption strip, panels, labels and scale bar
  // A zero residual is white in the third panel.
  const auto* px = out.pixel(2 * 80 + 40, 26 + 30);
  EXPECT_EQ(int(px[0]) + px[1] + px[2], 3 * 255);
  // The colour map's ends: recorded nearer = blue, farther = red.
  EXPECT_GT(diverging_color(-1.0, 0.1)[2], diverging_color(-1.0, 0.1)[0]);
  EXPECT_GT(diverging_color(+1.0, 0.1)[0], diverging_color(+1.0, 0.1)[2]);
}

TEST(Consistency, CoarseCountsRegroupTheBinsExactly) {
  ResidualHistogram h;
  // 2 mm bins of 40 fine ones: 0.5 mm and 1.9 mm in the first, 2.1 mm in the second, 9.9 cm in
  // the 50th, 10.1 cm and 3 m (past the fine histogram's end) beyond.
  for (float r : {0.0005f, 0.0019f, 0.0021f, 0.099f, 0.101f, 3.0f}) h.add(r);
  const std::vector<std::uint64_t> c = h.coarse_counts(40, 50);
  ASSERT_EQ(c.size(), 51u);
  EXPECT_EQ(c[0], 2u);
  EXPECT_EQ(c[1], 1u);
  EXPECT_EQ(c[49], 1u);
  EXPECT_EQ(c[50], 2u);
  EXPECT_EQ(std::accumulate(c.begin(), c.end(), std::uint64_t{0}), h.count());
}

TEST(PictureLabels, TitleBandAndLegendSwatchAreDrawnInPlace) {
  ColorImage image(320, 240, 255);
  draw_title_and_legend(image, "a title", {{"robot a", Rgb8(31, 119, 180)}});
  EXPECT_EQ(image.width, 320);
  EXPECT_EQ(image.height, 240);
  // The band darkens white to a quarter (64), but where the light letters are.
  EXPECT_EQ(int(image.pixel(300, 2)[0]), 64);
  // The swatch: 18x12 pixels from (12, 28 + 6 + 4 + 3), in the entry's colour.
  const auto* swatch = image.pixel(20, 46);
  EXPECT_EQ(int(swatch[0]), 31);
  EXPECT_EQ(int(swatch[1]), 119);
  EXPECT_EQ(int(swatch[2]), 180);
  // Below the legend the picture is untouched.
  EXPECT_EQ(int(image.pixel(160, 200)[0]), 255);
}

TEST(Rasterizer, RecolouredMeshEqualsAFreshUploadPixelForPixel) {
  const TriangleMesh mesh = test_scene();
  TriangleMesh recoloured = mesh;
  for (std::size_t v = 0; v < recoloured.colors.size(); ++v) {
    recoloured.colors[v] = Rgb8(std::uint8_t(37 * v), std::uint8_t(255 - 11 * v), 90);
  }
  RasterOptions options;
  options.cull_back_faces = true;
  Rasterizer once(mesh, options);
  const OverviewView top = top_down_view(mesh, 400, 300);
  const ColorImage own = once.render(top.camera, top.T_world_camera).color;
  once.set_colors(recoloured.colors);
  const ColorImage swapped = once.render(top.camera, top.T_world_camera).color;
  Rasterizer fresh(recoloured, options);
  // The same GL state and buffers: the same bytes (tolerance 0), and not those of the own colours.
  EXPECT_EQ(swapped.data, fresh.render(top.camera, top.T_world_camera).color.data);
  EXPECT_NE(swapped.data, own.data);
  once.set_colors(mesh.colors);
  EXPECT_EQ(once.render(top.camera, top.T_world_camera).color.data, own.data);
  EXPECT_THROW(once.set_colors(std::vector<Rgb8>(3)), std::invalid_argument);
}

/// A recording of `mesh` in `dir`: the ray caster's depth (16-bit, 0.2 mm steps) and shaded colour
/// from `poses`, one frame every 0.1 s from t = 1.
RobotRecording record(const TriangleMesh& mesh, const Trajectory& poses, const PinholeCamera& cam,
                      const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir / "depth");
  std::filesystem::create_directories(dir / "rgb");
  std::ofstream depth_list(dir / "depth.txt"), rgb_list(dir / "rgb.txt");
  const RayCaster caster(mesh);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const RenderedView view = caster.render(cam, poses.poses()[i].pose);
    char name[32];
    std::snprintf(name, sizeof name, "%06zu.png", i);
    write_depth_png(dir / "depth" / name, view.depth, cam.depth_scale);
    write_color_png(dir / "rgb" / name, shaded_color(view, cam));
    depth_list << poses.poses()[i].timestamp << " depth/" << name << "\n";
    rgb_list << poses.poses()[i].timestamp << " rgb/" << name << "\n";
  }
  return {"a", cam, dir, std::nullopt, std::nullopt};
}

/// 12 poses around the test scene, looking at its middle.
Trajectory orbit_of_test_scene() {
  std::vector<StampedPose> poses;
  for (int i = 0; i < 12; ++i) {
    const double a = -2.4 + 0.12 * i;
    poses.push_back(
        {1.0 + 0.1 * i, camera_at({2.5 * std::cos(a), 2.5 * std::sin(a), 1.4}, {0.2, 0.8, 0.5})});
  }
  return Trajectory(std::move(poses));
}

/// The test scene moved by 2 cm and half a degree: a map before correction.
TriangleMesh displaced_test_scene() {
  TriangleMesh m = test_scene();
  const Eigen::Matrix3f R = Eigen::AngleAxisf(0.009f, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  for (Eigen::Vector3f& v : m.vertices) v = R * v + Eigen::Vector3f(0.02f, -0.01f, 0.015f);
  return m;
}

struct Picture {
  std::size_t index;
  ColorImage image;
};

/// The test scene recorded from its orbit, and two maps of it seen from the same poses: the scene
/// moved by 2 cm ("before") and the scene itself ("after").
struct TwoMapRecording {
  explicit TwoMapRecording(const std::string& name)
      : dir(name),
        poses(orbit_of_test_scene()),
        robot(record(test_scene(), poses, cam, dir.path())),
        before_mesh(displaced_test_scene()),
        after_mesh(test_scene()),
        before(before_mesh, SceneUse::kFewViews),
        after(after_mesh) {}
  std::vector<ConsistencyView> views() const {
    return {{"before", &before, &poses}, {"after", &after, &poses}};
  }

  test::TempDir dir;
  PinholeCamera cam{160, 120, 131.25, 131.25, 79.5, 59.5, 5000.0};
  Trajectory poses;
  RobotRecording robot;
  TriangleMesh before_mesh, after_mesh;
  RayCaster before, after;
};

struct PassOutput {
  ConsistencyPassResult result;
  std::vector<Picture> pictures;
};

PassOutput run_pass(const RobotRecording& robot, const std::vector<ConsistencyView>& views,
                    std::size_t pictures) {
  ConsistencyPassOptions options;
  options.every = 1;
  options.pictures = pictures;
  PassOutput out;
  out.result = consistency_pass(robot, views, options, [&](const Frame& f, const ColorImage& p) {
    out.pictures.push_back({f.index, p});
  });
  return out;
}

TEST(ConsistencyPass, FiguresAndPicturesEqualAFrameByFrameWalkWithEveryChannel) {
  const TwoMapRecording rec("consistency_pass");
  const PinholeCamera& cam = rec.cam;
  const Trajectory& poses = rec.poses;
  const RobotRecording& robot = rec.robot;
  const std::vector<ConsistencyView> views = rec.views();
  const PassOutput pass = run_pass(robot, views, 3);

  // The reference: every frame read with its colour, each map traced with every channel.
  SequenceReader reader(robot, poses, {});
  std::vector<ResidualHistogram> pooled(2);
  std::vector<RenderedView> rendered_of_picture;
  std::size_t n = 0;
  for (Frame frame; reader.next(frame); ++n) {
    ASSERT_LT(n, pass.result.frames.size());
    const FrameConsistency& f = pass.result.frames[n];
    EXPECT_EQ(f.index, frame.index);
    for (std::size_t v = 0; v < 2; ++v) {
      const RenderedView full = views[v].map->render(cam, frame.T_world_camera);
      std::vector<float> residuals = abs_residuals(depth_residual(frame.depth, full.depth));
      for (float r : residuals) pooled[v].add(r);
      const DepthResidualStats s = residual_stats(residuals);
      // Exact (tolerance 0): the depth of a depth-only trace is that of the full one.
      EXPECT_EQ(f.per_view[v].both_valid, s.both_valid);
      EXPECT_EQ(f.per_view[v].median_abs_residual_m, s.median_abs_residual_m);
      EXPECT_EQ(f.per_view[v].inlier_ratio, s.inlier_ratio);
      if (v == 0 && (n == 2 || n == 6 || n == 10)) rendered_of_picture.push_back(full);
    }
    if (n == 6) {
      // The map moved by 2 cm is seen 2 cm off; the map itself agrees to the depth's 0.2 mm steps.
      EXPECT_GT(f.per_view[0].median_abs_residual_m, 0.005);
      EXPECT_LT(f.per_view[1].median_abs_residual_m, 0.0002);
      EXPECT_GT(f.per_view[1].both_valid, 10000u);
    }
  }
  EXPECT_EQ(n, 12u);
  EXPECT_EQ(pass.result.frames.size(), 12u);
  for (std::size_t v = 0; v < 2; ++v) {
    EXPECT_EQ(pass.result.residuals[v].coarse_counts(1, 40001), pooled[v].coarse_counts(1, 40001));
    EXPECT_EQ(pass.result.residuals[v].stats().inlier_ratio, pooled[v].stats().inlier_ratio);
  }
  // Three pictures, half a step of 4 into each step, in frame order.
  ASSERT_EQ(pass.pictures.size(), 3u);
  const int caption_h = 26;  // compose_consistency_image's caption band
  for (std::size_t p = 0; p < 3; ++p) {
    EXPECT_EQ(pass.pictures[p].index, 2 + 4 * p);
    const ColorImage& image = pass.pictures[p].image;
    ASSERT_EQ(image.width, 3 * cam.width);
    const ColorImage shaded = shaded_color(rendered_of_picture[p], cam);
    char name[32];
    std::snprintf(name, sizeof name, "%06zu.png", 2 + 4 * p);
    const ColorImage recorded = read_color_image(rec.dir.path() / "rgb" / name);
    std::size_t differing = 0;
    for (int v = 0; v < cam.height; ++v) {
      for (int u = 0; u < cam.width; ++u) {
        for (int c = 0; c < 3; ++c) {
          differing += image.at(u, caption_h + v, c) != recorded.at(u, v, c);
          differing += image.at(cam.width + u, caption_h + v, c) != shaded.at(u, v, c);
        }
      }
    }
    EXPECT_EQ(differing, 0u);  // the panels are the recorded colour and the map's, byte for byte
  }
}

TEST(ConsistencyPass, SameFiguresAndPicturesForAnyThreadCount) {
  const TwoMapRecording rec("consistency_threads");
  const PinholeCamera& cam = rec.cam;
  const Trajectory& poses = rec.poses;
  const RobotRecording& robot = rec.robot;
  const std::vector<ConsistencyView> views = rec.views();
  PassOutput one;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = run_pass(robot, views, ConsistencyPassOptions::kAllPictures);
  }
  const PassOutput many = run_pass(robot, views, ConsistencyPassOptions::kAllPictures);
  ASSERT_EQ(one.pictures.size(), 12u);
  ASSERT_EQ(many.pictures.size(), 12u);
  for (std::size_t p = 0; p < 12; ++p) {
    EXPECT_EQ(one.pictures[p].index, many.pictures[p].index);
    EXPECT_EQ(one.pictures[p].image.data, many.pictures[p].image.data);
  }
  for (std::size_t v = 0; v < 2; ++v) {
    EXPECT_EQ(one.result.residuals[v].coarse_counts(1, 40001),
              many.result.residuals[v].coarse_counts(1, 40001));
  }
}

TEST(ConsistencyPass, AMissingImageNamesTheFirstBrokenFrame) {
  const test::TempDir dir("consistency_missing");
  const PinholeCamera cam{160, 120, 131.25, 131.25, 79.5, 59.5, 5000.0};
  const Trajectory poses = orbit_of_test_scene();
  const RobotRecording robot = record(test_scene(), poses, cam, dir.path());
  std::filesystem::remove(dir.path() / "depth" / "000005.png");
  std::filesystem::remove(dir.path() / "depth" / "000007.png");
  const TriangleMesh mesh = test_scene();
  const RayCaster map(mesh);
  try {
    run_pass(robot, {{"map", &map, &poses}}, 0);
    FAIL() << "a missing depth image must throw";
  } catch (const InputError& e) {
    // Frames 5 and 7 are in one batch: the error is frame 5's, as a serial walk would report.
    EXPECT_NE(std::string(e.what()).find("frame 5 "), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mm::render
