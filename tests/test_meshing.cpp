// Tests of meshing/: marching cubes on analytically rendered scenes, and the surface distance
// metrics.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <tuple>

#include "../meshing/src/mc_tables.h"
#include "fusion_scene.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/meshing/surface_distance.h"

namespace {

using mm::Pose;
using mm::TriangleMesh;
using mm::meshing::completeness;
using mm::meshing::extract_mesh;
using mm::meshing::sample_surface;
using mm::test::Box;
using mm::test::Plane;
using mm::test::Sphere;
using mm::tsdf::TsdfOptions;
using mm::tsdf::TsdfVolume;

constexpr double kVoxel = 0.02;

/// Fuses analytic depth of `shape` seen from `poses` (default: 2 cm voxels, 8 cm truncation).
template <typename Shape>
TsdfVolume fuse(const std::vector<Pose>& poses, const Shape& shape,
                const TsdfOptions& options = {}) {
  const auto camera = mm::test::test_camera();
  TsdfVolume volume(options);
  mm::ColorImage color(camera.width, camera.height, 0);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) color.at(u, v, 0) = std::uint8_t(u % 256);
  }
  for (const Pose& pose : poses) {
    volume.integrate(mm::test::render_depth(camera, pose, shape), &color, camera, pose);
  }
  return volume;
}

template <typename Distance>
double max_vertex_distance(const TriangleMesh& mesh, Distance&& distance) {
  double worst = 0;
  for (const auto& v : mesh.vertices) worst = std::max(worst, distance(v.cast<double>()));
  return worst;
}

/// Each undirected edge and how often it is used in each direction.
std::map<std::pair<int, int>, std::pair<int, int>> edge_uses(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, std::pair<int, int>> uses;
  for (const auto& f : mesh.triangles) {
    for (int c = 0; c < 3; ++c) {
      const int a = f[c], b = f[(c + 1) % 3];
      auto& u = uses[{std::min(a, b), std::max(a, b)}];
      (a < b ? u.first : u.second) += 1;
    }
  }
  return uses;
}

TEST(MarchingCubes, TablesAreComplete) {
  // Every one of the 254 non-trivial cases has triangles; the counts of the classic cases:
  // a cut corner 1, a cut edge (quad) 2, a face's four corners (quad across) 2, the 3D checkerboard
  // of four separated corners 4. Each case has (crossed edges) - 2 * (loops) triangles.
  const auto& cases = mm::meshing::mc::cases();
  EXPECT_EQ(cases[0].count, 0);
  EXPECT_EQ(cases[255].count, 0);
  EXPECT_EQ(cases[1].count, 1);
  EXPECT_EQ(cases[3].count, 2);
  EXPECT_EQ(cases[15].count, 2);
  EXPECT_EQ(cases[0x5A].count, 4);
  int most = 0;
  for (int c = 1; c < 255; ++c) {
    EXPECT_GT(cases[c].count, 0) << c;
    most = std::max(most, int(cases[c].count));
  }
  // Lorensen-Cline never needs more than 5 triangles in a cube.
  EXPECT_LE(most, 5);
}

TEST(MarchingCubes, PlaneVerticesLieOnThePlane) {
  // A tilted plane seen from five poses, up to 35 degrees off its normal.
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, 1.0).normalized();
  const Plane plane{n, 1.23};
  std::vector<Pose> poses;
  const Eigen::Vector3d target = n * 1.23;
  for (const Eigen::Vector3d& offset :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.6, 0, 0), Eigen::Vector3d(-0.6, 0, 0),
        Eigen::Vector3d(0, 0.6, 0), Eigen::Vector3d(0, -0.6, 0)}) {
    poses.push_back(mm::test::look_at(target - 1.3 * n + offset, target, Eigen::Vector3d::UnitY()));
  }
  const TriangleMesh mesh = extract_mesh(fuse(poses, plane));
  EXPECT_GT(mesh.num_triangles(), 5000u);
  // Point-to-plane distances to a plane are exact (the normal from neighbouring pixels is exact
  // there up to float rounding), so the zero crossing is the plane up to float arithmetic and
  // the linear interpolation of an exactly linear field; required: within a tenth of a voxel.
  const double plane_worst =
      max_vertex_distance(mesh, [&](const Eigen::Vector3d& p) { return plane.distance(p); });
  std::printf("plane: %zu vertices, worst %.4f mm\n", mesh.num_vertices(), 1000 * plane_worst);
  EXPECT_LT(plane_worst, 0.1 * kVoxel);
  // Normals face the cameras (the observed side): against the plane's normal.
  for (const auto& normal : mesh.normals) ASSERT_LT(normal.cast<double>().dot(n), -0.9);
  ASSERT_EQ(mesh.colors.size(), mesh.vertices.size());
}

TEST(MarchingCubes, FullyObservedSphereIsClosedAndOriented) {
  const Sphere sphere{{0.013, -0.007, 0.004}, 0.3};
  const TriangleMesh mesh = extract_mesh(fuse(mm::test::views_around(sphere.center, 1.2), sphere));
  ASSERT_GT(mesh.num_triangles(), 5000u);
  // Accuracy: every vertex within a tenth of a voxel (2 mm). The point-to-plane distance to the
  // tangent plane errs on a sphere only to second order (t^2 sin^2 / 2r for a voxel t from the
  // surface point), and grazing views, whose one-sided normals at the limb are the worst, weigh
  // their cosine. Measured worst 0.6 mm (1.1 mm without bound_behind_band, which also keeps the
  // limb pixels' rays from marking voxels outside the sphere beyond the limb). (The projective
  // distance gave a worst vertex of 7.4 mm at the limbs: it overestimates |sdf| by 1 / cos on
  // oblique rays.)
  double worst = 0;
  for (const auto& v : mesh.vertices) worst = std::max(worst, sphere.distance(v.cast<double>()));
  std::printf("sphere: %zu vertices, worst %.3f mm\n", mesh.num_vertices(), 1000 * worst);
  EXPECT_LT(worst, 0.1 * kVoxel);
  // Closed and consistently oriented: every edge has exactly two triangles, which traverse it in
  // opposite directions; Euler characteristic V - E + F = 2 (a sphere).
  const auto uses = edge_uses(mesh);
  for (const auto& [edge, count] : uses) {
    ASSERT_EQ(count.first, 1) << edge.first << "-" << edge.second;
    ASSERT_EQ(count.second, 1) << edge.first << "-" << edge.second;
  }
  EXPECT_EQ(long(mesh.num_vertices()) - long(uses.size()) + long(mesh.num_triangles()), 2);
  // No duplicate vertices: every position is distinct.
  std::set<std::tuple<float, float, float>> positions;
  for (const auto& v : mesh.vertices) positions.emplace(v.x(), v.y(), v.z());
  EXPECT_EQ(positions.size(), mesh.num_vertices());
  // Normals and windings face outward, the observed side.
  for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
    ASSERT_GT((mesh.vertices[i].cast<double>() - sphere.center)
                  .normalized()
                  .dot(mesh.normals[i].cast<double>()),
              0.9);
  }
}

/// The worst distance of the mesh's vertices to the box's surface, on the faces (vertices farther
/// than `trunc` from every edge) and near the edges.
struct BoxErrors {
  double on_faces = 0, near_edges = 0, inward = 0;
  std::size_t face_vertices = 0;
};
BoxErrors box_errors(const TriangleMesh& mesh, const Box& box, double trunc) {
  BoxErrors e;
  const Eigen::Vector3d c = 0.5 * (box.lo + box.hi), h = 0.5 * (box.hi - box.lo);
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d p = v.cast<double>();
    Eigen::Vector3d q = (h - (p - c).cwiseAbs()).cwiseAbs();  // distance to each face's plane
    std::sort(q.data(), q.data() + 3);
    const bool on_face = q[1] >= trunc;  // far from the second-nearest face: far from any edge
    e.face_vertices += on_face;
    double& worst = on_face ? e.on_faces : e.near_edges;
    worst = std::max(worst, box.distance(p));
    const bool inside = ((p - c).cwiseAbs() - h).maxCoeff() < 0;
    if (!on_face && inside) e.inward = std::max(e.inward, box.distance(p));
  }
  return e;
}

TEST(MarchingCubes, BoxFacesFromSeveralPoses) {
  // The box's faces lie at half-voxel (x, z) and whole-voxel (y) coordinates of the 2 cm lattice.
  // There, even a sharp edge is representable: the exact signed distance of the box, sampled on
  // the lattice, puts every linearly interpolated crossing exactly on the surface. At a generic
  // offset it is not (the exact field shifted by 0.25 voxel meshes 5 mm, 0.25 voxel, off at the
  // edges): this test's bound holds for this placement only.
  const Box box{{-0.25, -0.2, -0.15}, {0.25, 0.2, 0.15}};
  const auto poses = mm::test::views_around({0, 0, 0}, 1.3);
  const TriangleMesh mesh = extract_mesh(fuse(poses, box));
  ASSERT_GT(mesh.num_triangles(), 5000u);
  const BoxErrors e = box_errors(mesh, box, 0.08);
  std::printf("box: %zu vertices, %zu on faces; worst on faces %.2f mm, near edges %.2f mm\n",
              mesh.num_vertices(), e.face_vertices, 1000 * e.on_faces, 1000 * e.near_edges);
  EXPECT_GT(e.face_vertices, mesh.num_vertices() / 10);
  // On the faces the point-to-plane distances are exact: measured 0.00 mm. Near the edges, the
  // bound of the band behind the surface (TsdfOptions::bound_behind_band) keeps the views that
  // see an edge as a silhouette from marking the voxels beyond the turned-away face as inside;
  // what is left are the voxels within min_behind_band_voxels (0.25 voxel) behind the seen face:
  // measured worst 1.32 mm, 1 cm from an edge. Required: every vertex within a tenth of a voxel.
  EXPECT_LT(e.on_faces, 0.1 * kVoxel);
  EXPECT_LT(e.near_edges, 0.1 * kVoxel);
  // Closed, every edge used once each way, V - E + F = 2.
  const auto uses = edge_uses(mesh);
  for (const auto& [edge, count] : uses) {
    ASSERT_EQ(count.first, 1) << edge.first << "-" << edge.second;
    ASSERT_EQ(count.second, 1) << edge.first << "-" << edge.second;
  }
  EXPECT_EQ(long(mesh.num_vertices()) - long(uses.size()) + long(mesh.num_triangles()), 2);

  // Without the bound, every projective TSDF (ours, Open3D's, Voxblox's) bulges outward along
  // convex edges: measured 23 mm (1.15 voxel), none inward. More than half a voxel, so the bound
  // is what makes the difference.
  TsdfOptions unbounded;
  unbounded.bound_behind_band = false;
  const BoxErrors u = box_errors(extract_mesh(fuse(poses, box, unbounded)), box, 0.08);
  EXPECT_GT(u.near_edges, 0.5 * kVoxel);
  EXPECT_LT(u.inward, 0.1 * kVoxel);
}

TEST(MarchingCubes, MinWeightDropsFacesAndOrderIsDeterministic) {
  const Sphere sphere{{0, 0, 0}, 0.3};
  const auto poses = mm::test::views_around(sphere.center, 1.2);
  const TsdfVolume volume = fuse(poses, sphere);
  mm::meshing::MeshingOptions strict;
  strict.min_weight = 1000;  // more than the 26 frames could give
  EXPECT_EQ(extract_mesh(volume, strict).num_triangles(), 0u);
  TriangleMesh one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = extract_mesh(volume);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = extract_mesh(volume);
  }
  ASSERT_EQ(one.num_vertices(), two.num_vertices());
  EXPECT_TRUE(one.vertices == two.vertices);
  EXPECT_TRUE(one.triangles == two.triangles);
  EXPECT_TRUE(one.colors == two.colors);
}
using mm::meshing::surface_distance;
using mm::meshing::symmetric_mean_distance;

/// The square [x0, x1] x [0, 1] at height z, split into n x n cells of two triangles each. With
/// `jitter`, interior grid points move inside the plane (deterministically) so that the triangles
/// have many sizes and shapes; the surface stays exactly the same plane.
TriangleMesh plane_grid(double x0, double x1, double z, int n, double jitter = 0) {
  TriangleMesh mesh;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      double u = double(i) / n, v = double(j) / n;
      if (i > 0 && i < n && j > 0 && j < n) {
        u += jitter / n * std::sin(12.9898 * i + 78.233 * j);
        v += jitter / n * std::cos(39.3468 * i + 11.135 * j);
      }
      mesh.vertices.emplace_back(float(x0 + (x1 - x0) * u), float(v), float(z));
    }
  }
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      mesh.triangles.emplace_back(a, b, d);
      mesh.triangles.emplace_back(a, d, c);
    }
  }
  return mesh;
}

TEST(SurfaceDistance, ClosestPointOnTriangleInEveryRegion) {
  using mm::meshing::closest_point_on_triangle;
  using V = Eigen::Vector3d;
  const V a(0, 0, 0), b(2, 0, 0), c(0, 2, 0);
  const auto expect = [&](const V& p, const V& want) {
    EXPECT_NEAR((closest_point_on_triangle(p, a, b, c) - want).norm(), 0.0, 1e-12) << p.transpose();
  };
  expect(V(0.5, 0.5, 3), V(0.5, 0.5, 0));  // above the face: the foot of the perpendicular
  expect(V(-1, -1, 1), a);                 // the three vertex regions
  expect(V(3, -0.5, 0), b);
  expect(V(-0.5, 3, -2), c);
  expect(V(1, -2, 0), V(1, 0, 0));  // the three edge regions
  expect(V(-3, 1.5, 1), V(0, 1.5, 0));
  expect(V(2, 2, 0), V(1, 1, 0));  // beyond the hypotenuse: its midpoint
  // A degenerate (collinear) triangle still gives a point of it, the nearest one on the segment.
  EXPECT_NEAR((closest_point_on_triangle(V(1, 1, 0), a, b, V(1, 0, 0)) - V(1, 0, 0)).norm(), 0.0,
              1e-12);
}

TEST(SurfaceDistance, ParallelPlanesGiveTheirOffset) {
  // Samples on the upper square all lie above the lower square, so each exact distance is the
  // offset; float vertices limit the agreement to about 1e-7 m.
  const TriangleMesh lower = plane_grid(0, 1, 0, 37, 0.4);
  const TriangleMesh upper = plane_grid(0, 1, 0.03, 3);
  const auto d = surface_distance(upper, lower);
  EXPECT_NEAR(d.mean, 0.03, 1e-6);
  EXPECT_NEAR(d.median, 0.03, 1e-6);
  EXPECT_NEAR(d.p90, 0.03, 1e-6);
  EXPECT_NEAR(d.rms, 0.03, 1e-6);
  // Area-uniform sampling at 5 mm spacing of a 1 m^2 square: about 40000 samples (+-1 per
  // triangle).
  EXPECT_NEAR(double(d.samples), 40000.0, 20.0);
}

TEST(SurfaceDistance, LargeTrianglesAreFoundFromFarAway) {
  // The target is two big triangles; samples far outside their span reach the edge: for the
  // square [2, 3] x [0, 1] at z = 0 against [0, 1] x [0, 1], the mean distance is the mean of x - 1
  // over the square, 1.5 m (sampling error of a uniform variable, 40000 samples: about 0.0015).
  const TriangleMesh target = plane_grid(0, 1, 0, 1);
  const TriangleMesh far = plane_grid(2, 3, 0, 4);
  EXPECT_NEAR(surface_distance(far, target).mean, 1.5, 0.005);
}

TEST(SurfaceDistance, SymmetricMeanAndCompleteness) {
  const TriangleMesh full = plane_grid(0, 1, 0, 10);
  const TriangleMesh half = plane_grid(0, 0.5, 0, 5);
  // From the half square to the full one every distance is 0 (to float precision).
  EXPECT_NEAR(surface_distance(half, full).mean, 0.0, 1e-7);
  // From the full square to the half: 0 on the left half, x - 0.5 on the right, mean 0.125.
  // Sampling error with 40000 samples: about 0.001.
  EXPECT_NEAR(surface_distance(full, half).mean, 0.125, 0.004);
  EXPECT_NEAR(symmetric_mean_distance(full, half), 0.0625, 0.002);
  // The part of the full square within 5 cm of the half one is [0, 0.55] x [0, 1]: 55 % by area;
  // binomial sampling error with 40000 samples is 0.25 %.
  EXPECT_NEAR(completeness(full, half, 0.05), 0.55, 0.01);
}

TEST(SurfaceDistance, SamplesAreSpreadByAreaNotByTriangles) {
  // A 1 m^2 square in 4 triangles and a 2 m^2 rectangle in 2048 jittered ones: the samples go
  // two to one by area, whatever the triangle counts (about 120000 samples at 5 mm; binomial
  // sd of the share 0.0014).
  TriangleMesh mesh = plane_grid(0, 1, 0, 1);
  const TriangleMesh big = plane_grid(0, 2, 1, 32, 0.4);
  const int offset = int(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), big.vertices.begin(), big.vertices.end());
  for (const Eigen::Vector3i& f : big.triangles) mesh.triangles.push_back(f.array() + offset);
  const std::vector<Eigen::Vector3d> samples = sample_surface(mesh);
  std::size_t on_big = 0;
  for (const Eigen::Vector3d& p : samples) on_big += p.z() > 0.5;
  EXPECT_NEAR(double(on_big) / double(samples.size()), 2.0 / 3.0, 0.006);
  EXPECT_NEAR(double(samples.size()), 3.0 / (0.005 * 0.005), 2100.0);  // +-1 per triangle
  EXPECT_EQ(samples, sample_surface(mesh));                            // deterministic
}

TEST(SurfaceDistance, SameResultWithOneAndTwoThreads) {
  const TriangleMesh a = plane_grid(0, 1, 0, 23, 0.45);
  TriangleMesh b = plane_grid(0.3, 1.2, 0.01, 17, 0.3);
  for (auto& v : b.vertices) v.z() += 0.02f * std::sin(7.0f * v.x());
  mm::meshing::SurfaceDistance one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = surface_distance(a, b);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = surface_distance(a, b);
  }
  // Exactly equal: samples, queries and the reduction order do not depend on the threads.
  EXPECT_EQ(one.mean, two.mean);
  EXPECT_EQ(one.p90, two.p90);
  EXPECT_EQ(one.samples, two.samples);
}

}  // namespace
