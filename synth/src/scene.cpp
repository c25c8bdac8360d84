#include "multimesh/synth/scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "fusion_scenes.h"
#include "multimesh/data/error.h"
#include "multimesh/synth/random.h"
#include "scene_parts.h"

namespace mm::synth {
namespace {

Rgb8 to_rgb8(const Eigen::Vector3d& c) {
  Rgb8 out;
  for (int i = 0; i < 3; ++i) out[i] = std::uint8_t(std::clamp(std::lround(c[i]), 0L, 255L));
  return out;
}

/// Cell brightness in [0.7, 1.3] from a hash of the face and cell: no RNG state, so the texture of
/// a face does not depend on the order faces are built in.
double cell_brightness(std::uint64_t seed, std::uint64_t face, int i, int j) {
  const std::uint64_t h = derive_seed(seed, face * 1000003ull + std::uint64_t(i), std::uint64_t(j));
  return 0.7 + 0.6 * double(h >> 11) * (1.0 / 9007199254740992.0);
}

std::uint64_t next_face_id(std::uint64_t& counter) { return counter++; }

}  // namespace

void add_face(TriangleMesh& mesh, const Eigen::Vector3d& origin, const Eigen::Vector3d& du,
              const Eigen::Vector3d& dv, const Eigen::Vector3d& base, double cell_m,
              std::uint64_t seed, std::uint64_t face, const std::vector<Poster>& posters) {
  const double lu = du.norm(), lv = dv.norm();
  const int nu = std::max(1, int(std::ceil(lu / cell_m)));
  const int nv = std::max(1, int(std::ceil(lv / cell_m)));
  const Eigen::Vector3d normal = du.cross(dv).normalized();
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const double s0 = double(i) / nu, s1 = double(i + 1) / nu;
      const double t0 = double(j) / nv, t1 = double(j + 1) / nv;
      Eigen::Vector3d rgb = base;
      const double cu = (i + 0.5) * lu / nu, cv = (j + 0.5) * lv / nv;
      for (const Poster& p : posters) {
        if (cu >= p.u0 && cu <= p.u1 && cv >= p.v0 && cv <= p.v1) {
          // Posters: a coarse pattern of strong contrast (every other 2x2 block inverted).
          const bool flip =
              ((int(std::floor(cu / (2 * cell_m))) + int(std::floor(cv / (2 * cell_m)))) & 1) != 0;
          rgb = flip ? Eigen::Vector3d(255, 255, 255) - p.rgb : p.rgb;
        }
      }
      rgb *= cell_brightness(seed, face, i, j);
      const Rgb8 color = to_rgb8(rgb);
      const int first = int(mesh.vertices.size());
      for (const auto& [s, t] : {std::pair{s0, t0}, {s1, t0}, {s1, t1}, {s0, t1}}) {
        mesh.vertices.push_back((origin + s * du + t * dv).cast<float>());
        mesh.normals.push_back(normal.cast<float>());
        mesh.colors.push_back(color);
      }
      mesh.triangles.emplace_back(first, first + 1, first + 2);
      mesh.triangles.emplace_back(first, first + 2, first + 3);
    }
  }
}

void add_cylinder(TriangleMesh& mesh, const Eigen::Vector3d& base_centre, double radius,
                  double height, int segments, const Eigen::Vector3d& base, double cell_m,
                  std::uint64_t seed, std::uint64_t& face) {
  for (int k = 0; k < segments; ++k) {
    const double a0 = 2 * M_PI * k / segments, a1 = 2 * M_PI * (k + 1) / segments;
    const Eigen::Vector3d p0 =
        base_centre + radius * Eigen::Vector3d(std::cos(a0), std::sin(a0), 0);
    const Eigen::Vector3d p1 =
        base_centre + radius * Eigen::Vector3d(std::cos(a1), std::sin(a1), 0);
    // Facets of alternating brightness make the cylinder's rotation visible.
    const Eigen::Vector3d rgb = (k % 2 == 0) ? base : 0.6 * base;
    add_face(mesh, p0, p1 - p0, Eigen::Vector3d(0, 0, height), rgb, cell_m, seed, face++);
  }
}

void add_box(TriangleMesh& mesh, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
             const Eigen::Vector3d& base_rgb, double cell_m, std::uint64_t seed) {
  const Eigen::Vector3d d = hi - lo;
  const Eigen::Vector3d ex(d.x(), 0, 0), ey(0, d.y(), 0), ez(0, 0, d.z());
  std::uint64_t face = derive_seed(seed, 77) & 0xFFFFFFull;
  // Each face's du x dv points out of the box.
  add_face(mesh, lo, ey, ex, base_rgb, cell_m, seed, face++);       // bottom (-z)
  add_face(mesh, lo + ez, ex, ey, base_rgb, cell_m, seed, face++);  // top (+z)
  add_face(mesh, lo, ex, ez, base_rgb, cell_m, seed, face++);       // -y
  add_face(mesh, lo + ey, ez, ex, base_rgb, cell_m, seed, face++);  // +y
  add_face(mesh, lo, ez, ey, base_rgb, cell_m, seed, face++);       // -x
  add_face(mesh, lo + ex, ey, ez, base_rgb, cell_m, seed, face++);  // +x
}

TriangleMesh make_indoor_scene(const SceneOptions& o, std::uint64_t seed) {
  TriangleMesh mesh;
  Rng rng(derive_seed(seed, 1));
  std::uint64_t face = 0;
  const double L = o.length_m, W = o.width_m, H = o.wall_height_m;
  const auto jitter = [&rng](double amplitude) { return rng.uniform(-amplitude, amplitude); };
  const auto color = [&rng](double r, double g, double b) -> Eigen::Vector3d {
    return Eigen::Vector3d(r, g, b) * rng.uniform(0.85, 1.1);
  };

  // Floor: seen from above (du x dv = +z), light and dark 30 cm tiles.
  {
    const double tile = 0.30;
    const int nx = int(std::ceil(L / tile)), ny = int(std::ceil(W / tile));
    const Eigen::Vector3d light = color(196, 184, 160), dark = color(120, 104, 88);
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const double x0 = i * tile, y0 = j * tile;
        const double x1 = std::min(L, x0 + tile), y1 = std::min(W, y0 + tile);
        add_face(mesh, {x0, y0, 0}, {x1 - x0, 0, 0}, {0, y1 - y0, 0}, ((i + j) % 2) ? dark : light,
                 o.cell_m, seed, next_face_id(face));
      }
    }
  }
  // Walls, seen from inside; each with a few posters.
  struct Wall {
    Eigen::Vector3d origin, du;
    Eigen::Vector3d rgb;
  };
  const Eigen::Vector3d up(0, 0, H);
  const std::vector<Wall> walls = {
      {{0, 0, 0}, {L, 0, 0}, color(200, 190, 170)},   // y = 0, faces +y
      {{L, 0, 0}, {0, W, 0}, color(170, 190, 200)},   // x = L, faces -x
      {{L, W, 0}, {-L, 0, 0}, color(190, 200, 170)},  // y = W, faces -y
      {{0, W, 0}, {0, -W, 0}, color(200, 175, 185)},  // x = 0, faces +x
  };
  for (const Wall& w : walls) {
    std::vector<Poster> posters;
    const double length = w.du.norm();
    const int count = 3 + int(rng.index(3));
    for (int k = 0; k < count; ++k) {
      const double pw = rng.uniform(0.5, 1.1), ph = rng.uniform(0.4, 0.9);
      const double u0 = rng.uniform(0.2, std::max(0.3, length - pw - 0.2));
      const double v0 = rng.uniform(0.9, 1.7);
      posters.push_back(
          {u0, v0, u0 + pw, v0 + ph,
           Eigen::Vector3d(rng.uniform(20, 235), rng.uniform(20, 235), rng.uniform(20, 235))});
    }
    // The walls are listed counter-clockwise seen from above; walking each one backwards makes
    // du x up point into the room.
    add_face(mesh, w.origin + w.du, -w.du, up, w.rgb, o.cell_m, seed, next_face_id(face), posters);
  }

  const auto box = [&](Eigen::Vector3d lo, Eigen::Vector3d hi, const Eigen::Vector3d& rgb) {
    add_box(mesh, lo, hi, rgb, o.cell_m, derive_seed(seed, 100 + face++));
  };
  const auto table = [&](double x, double y, double sx, double sy) {
    const double h = 0.74, top = 0.04, leg = 0.05;
    const Eigen::Vector3d wood = color(150, 100, 60), steel = color(90, 90, 100);
    box({x, y, h - top}, {x + sx, y + sy, h}, wood);
    for (const auto& [lx, ly] : {std::pair{x + 0.03, y + 0.03},
                                 {x + sx - 0.03 - leg, y + 0.03},
                                 {x + 0.03, y + sy - 0.03 - leg},
                                 {x + sx - 0.03 - leg, y + sy - 0.03 - leg}}) {
      box({lx, ly, 0}, {lx + leg, ly + leg, h - top}, steel);
    }
  };
  // Furniture: positions in metres for the default 7 x 5.5 room, scaled to other sizes.
  const double sx = L / 7.0, sy = W / 5.5;
  table(2.2 * sx + jitter(0.1), 2.3 * sy + jitter(0.1), 1.2, 0.7);
  table(4.3 * sx + jitter(0.1), 2.6 * sy + jitter(0.1), 0.8, 0.8);
  // Cabinets and shelves against the walls.
  box({1.6 * sx + jitter(0.1), W - 0.5, 0}, {2.6 * sx, W - 0.02, 1.8}, color(110, 70, 40));
  box({L - 0.5, 0.8 * sy + jitter(0.1), 0}, {L - 0.02, 1.8 * sy, 2.0}, color(60, 80, 120));
  box({4.6 * sx + jitter(0.1), 0.02, 0}, {5.8 * sx, 0.45, 1.1}, color(140, 140, 130));
  // Boxes on the floor.
  box({0.4, 4.0 * sy + jitter(0.1), 0}, {0.9, 4.6 * sy, 0.5}, color(180, 60, 50));
  box({5.8 * sx + jitter(0.1), 4.5 * sy, 0}, {6.4 * sx, 5.0 * sy, 0.6}, color(60, 150, 70));
  box({3.3 * sx, 0.5 + jitter(0.05), 0}, {3.8 * sx, 1.0, 0.45}, color(200, 170, 40));
  box({2.5 * sx + jitter(0.05), 2.4 * sy, 0.74}, {2.8 * sx, 2.7 * sy, 0.95}, color(40, 120, 190));
  // Pillars, between the robots' paths and the walls.
  add_cylinder(mesh, {0.85 * sx, 2.0 * sy, 0}, 0.15, H, 24, color(210, 210, 215), o.cell_m, seed,
               face);
  add_cylinder(mesh, {6.15 * sx, 3.5 * sy, 0}, 0.15, H, 24, color(120, 60, 140), o.cell_m, seed,
               face);
  return mesh;
}

TriangleMesh make_scene(const SceneOptions& options, std::uint64_t seed) {
  switch (options.kind) {
    case SceneKind::kFarHall:
      return make_far_hall_scene(seed);
    case SceneKind::kCloseTable:
      return make_close_table_scene(seed);
    case SceneKind::kRoom:
      break;
  }
  return make_indoor_scene(options, seed);
}

const char* scene_kind_name(SceneKind kind) {
  switch (kind) {
    case SceneKind::kFarHall:
      return "far";
    case SceneKind::kCloseTable:
      return "close";
    case SceneKind::kRoom:
      break;
  }
  return "room";
}

SceneKind parse_scene_kind(const std::string& name) {
  for (SceneKind kind : {SceneKind::kRoom, SceneKind::kFarHall, SceneKind::kCloseTable}) {
    if (name == scene_kind_name(kind)) return kind;
  }
  throw InputError("unknown scene '" + name + "' (expected room, far or close)");
}

}  // namespace mm::synth
