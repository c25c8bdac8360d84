// Tests of meshing/: the surface distance metrics.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>

#include "multimesh/meshing/surface_distance.h"

namespace {

using mm::TriangleMesh;
using mm::meshing::completeness;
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
