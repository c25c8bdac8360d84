// The far hall with thin structures and the close-range table top (fusion_scenes.h): scenes whose
// distances differ from the room's by a factor of three either way, so that the fusion benchmark
// does not only measure the distances it was tuned on.

#include "fusion_scenes.h"

#include <cmath>
#include <vector>

#include "camera_path.h"
#include "multimesh/synth/random.h"
#include "multimesh/synth/scene.h"
#include "scene_parts.h"

namespace mm::synth {
namespace {

constexpr double kDeg = M_PI / 180.0;

/// Floor tiles of `tile` metres over [0, length] x [0, width] and four walls of `height` seen from
/// inside, each with a few posters.
void add_floor_and_walls(TriangleMesh& mesh, double length, double width, double height,
                         double tile, double cell_m, std::uint64_t seed, Rng& rng,
                         std::uint64_t& face) {
  const int nx = int(std::ceil(length / tile)), ny = int(std::ceil(width / tile));
  const Eigen::Vector3d light(190, 186, 176), dark(96, 100, 108);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x0 = i * tile, y0 = j * tile;
      const double x1 = std::min(length, x0 + tile), y1 = std::min(width, y0 + tile);
      add_face(mesh, {x0, y0, 0}, {x1 - x0, 0, 0}, {0, y1 - y0, 0}, ((i + j) % 2) ? dark : light,
               cell_m, seed, face++);
    }
  }
  const Eigen::Vector3d up(0, 0, height);
  const Eigen::Vector3d corners[4] = {{0, 0, 0}, {length, 0, 0}, {length, width, 0}, {0, width, 0}};
  for (int w = 0; w < 4; ++w) {
    const Eigen::Vector3d from = corners[w], to = corners[(w + 1) % 4];
    const double wall_length = (to - from).norm();
    std::vector<Poster> posters;
    for (int k = 0; k < 4; ++k) {
      const double pw = rng.uniform(0.8, 1.6), ph = rng.uniform(0.6, 1.2);
      const double u0 = rng.uniform(0.3, wall_length - pw - 0.3), v0 = rng.uniform(0.8, 2.2);
      posters.push_back(
          {u0, v0, u0 + pw, v0 + ph,
           Eigen::Vector3d(rng.uniform(20, 235), rng.uniform(20, 235), rng.uniform(20, 235))});
    }
    // Walked backwards, (from - to) x up points into the hall.
    add_face(mesh, to, from - to, up, Eigen::Vector3d(180, 176, 168), cell_m, seed, face++,
             posters);
  }
}

/// A chair at (x, y) with its back on the side of -y when `back_at_low_y`: seat 45 x 45 cm at 45 cm
/// on four legs of 3 cm, a back rest of 45 x 3 x 45 cm on two of them.
void add_chair(TriangleMesh& mesh, double x, double y, bool back_at_low_y, double cell_m,
               std::uint64_t seed, std::uint64_t& face) {
  const double s = 0.45, leg = 0.03, seat_h = 0.45, seat_t = 0.04;
  const Eigen::Vector3d frame(70, 70, 78), seat(40, 90, 160);
  add_box(mesh, {x, y, seat_h - seat_t}, {x + s, y + s, seat_h}, seat, cell_m, seed + face++);
  for (const auto& [lx, ly] :
       {std::pair{x, y}, {x + s - leg, y}, {x, y + s - leg}, {x + s - leg, y + s - leg}}) {
    add_box(mesh, {lx, ly, 0}, {lx + leg, ly + leg, seat_h - seat_t}, frame, cell_m, seed + face++);
  }
  const double by = back_at_low_y ? y : y + s - leg;
  add_box(mesh, {x, by, seat_h}, {x + s, by + leg, seat_h + 0.45}, seat, cell_m, seed + face++);
}

/// A railing along x from x0 to x1 at y: posts of 4 cm every metre, rails of 4 cm at 1 m and of
/// 3 cm at 0.5 m.
void add_railing(TriangleMesh& mesh, double x0, double x1, double y, double cell_m,
                 std::uint64_t seed, std::uint64_t& face) {
  const Eigen::Vector3d steel(150, 150, 160);
  const int posts = int(std::round(x1 - x0)) + 1;
  for (int k = 0; k < posts; ++k) {
    const double px = x0 + (x1 - x0 - 0.04) * k / (posts - 1);
    add_box(mesh, {px, y, 0}, {px + 0.04, y + 0.04, 0.96}, steel, cell_m, seed + face++);
  }
  add_box(mesh, {x0, y, 0.96}, {x1, y + 0.04, 1.0}, steel, cell_m, seed + face++);
  add_box(mesh, {x0, y + 0.005, 0.485}, {x1, y + 0.035, 0.515}, steel, cell_m, seed + face++);
}

/// A table 80 x 80 cm at 74 cm on legs of 3 cm.
void add_thin_table(TriangleMesh& mesh, double x, double y, double cell_m, std::uint64_t seed,
                    std::uint64_t& face) {
  const double s = 0.8, leg = 0.03, h = 0.74;
  add_box(mesh, {x, y, h - 0.03}, {x + s, y + s, h}, {160, 110, 70}, cell_m, seed + face++);
  for (const auto& [lx, ly] :
       {std::pair{x, y}, {x + s - leg, y}, {x, y + s - leg}, {x + s - leg, y + s - leg}}) {
    add_box(mesh, {lx, ly, 0}, {lx + leg, ly + leg, h - 0.03}, {80, 80, 90}, cell_m, seed + face++);
  }
}

constexpr double kHallLength = 15.0, kHallWidth = 13.0;
const Eigen::Vector2d kHallCentre(0.5 * kHallLength, 0.5 * kHallWidth);

}  // namespace

TriangleMesh make_far_hall_scene(std::uint64_t seed) {
  TriangleMesh mesh;
  Rng rng(derive_seed(seed, 11));
  std::uint64_t face = 0;
  const double cell = 0.1;
  add_floor_and_walls(mesh, kHallLength, kHallWidth, 4.0, 0.5, cell, seed, rng, face);
  const Eigen::Vector2d c = kHallCentre;
  // Poles 6 cm thick on a ring of 5 m.
  for (int k = 0; k < 8; ++k) {
    const double a = (22.5 + 45.0 * k) * kDeg + rng.uniform(-0.05, 0.05);
    const Eigen::Vector3d base(c.x() + 5.0 * std::cos(a), c.y() + 5.0 * std::sin(a), 0);
    const Eigen::Vector3d rgb(rng.uniform(60, 220), rng.uniform(60, 220), rng.uniform(60, 220));
    add_cylinder(mesh, base, 0.03, 3.0, 8, rgb, cell, seed, face);
  }
  // Railings 4 m long, 4 m to either side.
  add_railing(mesh, c.x() - 2.0, c.x() + 2.0, c.y() + 4.0, cell, seed, face);
  add_railing(mesh, c.x() - 2.0, c.x() + 2.0, c.y() - 4.04, cell, seed, face);
  // Chairs at 4.5 m, their backs turned to the middle or away from it.
  for (int k = 0; k < 6; ++k) {
    const double a = (k < 2 ? 180.0 * k : 45.0 + 90.0 * (k - 2)) * kDeg;
    add_chair(mesh, c.x() + 4.5 * std::cos(a) - 0.225, c.y() + 4.5 * std::sin(a) - 0.225,
              k % 2 == 0, cell, seed, face);
  }
  // Tables near the short walls.
  add_thin_table(mesh, c.x() + 6.0 - 0.4, c.y() - 0.4 + rng.uniform(-0.2, 0.2), cell, seed, face);
  add_thin_table(mesh, c.x() - 6.0 - 0.4, c.y() - 0.4 + rng.uniform(-0.2, 0.2), cell, seed, face);
  return mesh;
}

TriangleMesh make_close_table_scene(std::uint64_t seed) {
  TriangleMesh mesh;
  Rng rng(derive_seed(seed, 12));
  std::uint64_t face = 0;
  const double cell = 0.02, top = 0.75;
  // The room around the table is there for completeness; at 1.2 m and beyond it is out of range.
  add_floor_and_walls(mesh, 3.0, 3.0, 2.5, 0.3, 0.06, seed, rng, face);
  const Eigen::Vector3d c(1.5, 1.5, top);
  add_box(mesh, {c.x() - 0.6, c.y() - 0.45, top - 0.04}, {c.x() + 0.6, c.y() + 0.45, top},
          {170, 130, 90}, cell, seed + face++);
  for (const auto& [sx, sy] : {std::pair{-1, -1}, {1, -1}, {-1, 1}, {1, 1}}) {
    const Eigen::Vector3d leg(c.x() + sx * 0.55 - 0.025, c.y() + sy * 0.4 - 0.025, 0);
    add_box(mesh, leg, leg + Eigen::Vector3d(0.05, 0.05, top - 0.04), {80, 80, 90}, cell,
            seed + face++);
  }
  const auto object = [&](double x, double y, double sx, double sy, double sz) {
    const Eigen::Vector3d rgb(rng.uniform(30, 230), rng.uniform(30, 230), rng.uniform(30, 230));
    add_box(mesh, {c.x() + x, c.y() + y, top}, {c.x() + x + sx, c.y() + y + sy, top + sz}, rgb,
            0.01, seed + face++);
  };
  object(-0.32, -0.22, 0.12, 0.08, 0.15);  // a carton
  object(0.22, 0.08, 0.20, 0.15, 0.06);    // a box
  object(-0.05, -0.35, 0.21, 0.15, 0.03);  // a book
  object(0.05, 0.15, 0.15, 0.008, 0.008);  // a pencil
  object(-0.35, 0.15, 0.10, 0.10, 0.10);   // a stack: two cubes
  object(-0.33, 0.17, 0.06, 0.06, 0.16);
  add_cylinder(mesh, {c.x() + 0.02, c.y() + 0.28, top}, 0.04, 0.10, 24, {200, 60, 50}, 0.01, seed,
               face);  // a mug
  add_cylinder(mesh, {c.x() - 0.12, c.y() - 0.05, top}, 0.033, 0.12, 24, {60, 160, 80}, 0.01, seed,
               face);  // a can
  return mesh;
}

namespace {

double loop_parameter(std::size_t i, std::size_t frames) {
  // 5 % past a full turn, as the room's loops: the end sees again what the start saw.
  return frames > 1 ? 1.05 * double(i) / double(frames - 1) : 0.0;
}

}  // namespace

Trajectory far_hall_trajectory(int robot, int robots, std::size_t frames, double frame_rate,
                               double first_stamp) {
  const double phi = 2.0 * M_PI * robot / std::max(robots, 1);
  std::vector<StampedPose> poses;
  for (std::size_t i = 0; i < frames; ++i) {
    const double theta = phi + 2.0 * M_PI * loop_parameter(i, frames);
    const Eigen::Vector3d position(kHallCentre.x() + std::cos(theta),
                                   kHallCentre.y() + std::sin(theta), 1.5);
    const double yaw = theta + 30 * kDeg * std::sin(3 * theta + phi);
    const double pitch = -10 * kDeg + 4 * kDeg * std::sin(2 * theta + phi);
    poses.push_back({round_stamp(first_stamp + double(i) / frame_rate),
                     look_pose(position, yaw, pitch, 2 * kDeg * std::sin(5 * theta))});
  }
  return Trajectory(std::move(poses));
}

Trajectory close_table_trajectory(int robot, int robots, std::size_t frames, double frame_rate,
                                  double first_stamp) {
  const double phi = 2.0 * M_PI * robot / std::max(robots, 1);
  const Eigen::Vector3d centre(1.5, 1.5, 0.75);
  std::vector<StampedPose> poses;
  for (std::size_t i = 0; i < frames; ++i) {
    const double theta = phi + 2.0 * M_PI * loop_parameter(i, frames);
    const Eigen::Vector3d position =
        centre + Eigen::Vector3d(0.45 * std::cos(theta), 0.45 * std::sin(theta),
                                 0.5 + 0.05 * std::sin(2 * theta));
    const Eigen::Vector3d target =
        centre + Eigen::Vector3d(0.12 * std::cos(theta + 1), 0.1 * std::sin(2 * theta), 0);
    const Eigen::Vector3d d = target - position;
    const double yaw = std::atan2(d.y(), d.x());
    const double pitch = std::atan2(d.z(), std::hypot(d.x(), d.y()));
    poses.push_back({round_stamp(first_stamp + double(i) / frame_rate),
                     look_pose(position, yaw, pitch, 3 * kDeg * std::sin(3 * theta))});
  }
  return Trajectory(std::move(poses));
}

}  // namespace mm::synth
