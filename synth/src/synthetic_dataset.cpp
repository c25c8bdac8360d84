#include "multimesh/synth/synthetic_dataset.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "camera_path.h"
#include "fusion_scenes.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/render/ray_caster.h"
#include "multimesh/synth/random.h"
#include "recording_faults.h"

namespace fs = std::filesystem;

namespace mm::synth {

double kinect_depth_sigma(double z, double theta) {
  const double axial = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
  const double grazing = 0.0001 / std::sqrt(z) * theta * theta / std::pow(M_PI / 2 - theta, 2);
  return axial + grazing;
}

DepthNoiseModel scene_noise(SceneKind kind) {
  DepthNoiseModel model;
  if (kind == SceneKind::kFarHall) {
    // A Kinect v1's 11 cm at 8 m would bury 3 cm legs; a time-of-flight camera's error there is
    // a few centimetres (the Azure Kinect's datasheet: at most 17 mm random error at its range).
    model.max_range_m = 9.0;
    model.sigma_scale = 0.25;
  } else if (kind == SceneKind::kCloseTable) {
    model.min_range_m = 0.25;  // short-range structured light (e.g. RealSense SR300: 0.2 m)
  }
  return model;
}

DepthImage add_depth_noise(const DepthImage& depth, const Image<float, 3>& normal,
                           const PinholeCamera& camera, const DepthNoiseModel& model,
                           std::uint64_t seed) {
  if (!model.enabled) return depth;
  Rng rng(seed);
  DepthImage out(depth.width, depth.height, 0.0f);
  const double max_incidence = model.max_incidence_deg * M_PI / 180.0;
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      // Draw the same number of values for every pixel, so a pixel's noise does not depend on
      // whether its neighbours were valid.
      const double drop = rng.uniform();
      const double gaussian = rng.normal();
      const double z = depth.at(u, v);
      if (!(z > 0) || z < model.min_range_m || z > model.max_range_m || drop < model.dropout)
        continue;
      const Eigen::Vector3d ray = camera.unproject(u, v, 1.0).normalized();
      const Eigen::Vector3d n(normal.at(u, v, 0), normal.at(u, v, 1), normal.at(u, v, 2));
      const double theta = std::acos(std::clamp(std::abs(n.dot(ray)), 0.0, 1.0));
      if (theta > max_incidence) continue;
      out.at(u, v) = float(z + gaussian * model.sigma_scale * kinect_depth_sigma(z, theta));
    }
  }
  return out;
}

std::string robot_id(int index) { return std::string(1, char('a' + index)); }

namespace {

/// The head-lit colour (as the renderer shows maps) plus sensor noise of 2 grey levels.
ColorImage shade_and_noise(const render::RenderedView& view, const PinholeCamera& camera,
                           std::uint64_t seed) {
  Rng rng(seed);
  ColorImage out = render::shaded_color(view, camera);
  for (std::uint8_t& value : out.data) {
    value = std::uint8_t(std::clamp(std::lround(value + rng.normal(2.0)), 0L, 255L));
  }
  return out;
}

/// Frame i's colour with motion blur: the mean of 5 shaded renders at the true poses over the
/// exposure (the last faults.motion_blur of the frame interval before the frame's stamp).
ColorImage blurred_color(const render::RayCaster& caster, const Trajectory& gt, std::size_t i,
                         const SynthOptions& o, std::uint64_t seed) {
  constexpr int kSubframes = 5;
  const double stamp = gt.poses()[i].timestamp;
  const double exposure = o.faults.motion_blur / o.frame_rate;
  std::vector<double> sum(std::size_t(o.camera.width) * o.camera.height * 3, 0.0);
  for (int k = 0; k < kSubframes; ++k) {
    const double t = stamp - exposure * double(k) / double(kSubframes - 1);
    const Pose T = gt.at(t).value_or(gt.poses()[i].pose);
    const ColorImage shaded = render::shaded_color(caster.render(o.camera, T), o.camera);
    for (std::size_t j = 0; j < sum.size(); ++j) sum[j] += shaded.data[j];
  }
  Rng rng(seed);
  ColorImage out(o.camera.width, o.camera.height);
  for (std::size_t j = 0; j < sum.size(); ++j) {
    out.data[j] =
        std::uint8_t(std::clamp(std::lround(sum[j] / kSubframes + rng.normal(2.0)), 0L, 255L));
  }
  return out;
}

void write_image_list(const fs::path& file, const std::string& what,
                      const std::vector<std::pair<double, std::string>>& entries) {
  std::ostringstream s;
  s << "# " << what << "\n# timestamp filename\n";
  char line[256];
  for (const auto& [stamp, path] : entries) {
    std::snprintf(line, sizeof line, "%.6f %s\n", stamp, path.c_str());
    s << line;
  }
  write_text_file_atomically(file, s.str());
}

}  // namespace

Trajectory robot_trajectory(int robot, int robots, std::size_t frames, double frame_rate,
                            double first_stamp, const SceneOptions& scene) {
  if (scene.kind == SceneKind::kFarHall) {
    return far_hall_trajectory(robot, robots, frames, frame_rate, first_stamp);
  }
  if (scene.kind == SceneKind::kCloseTable) {
    return close_table_trajectory(robot, robots, frames, frame_rate, first_stamp);
  }
  const double sx = scene.length_m / 7.0, sy = scene.width_m / 5.5;
  const double phi = 2.0 * M_PI * robot / std::max(robots, 1);
  const Eigen::Vector2d centre(0.5 * scene.length_m + 0.5 * sx * std::cos(phi),
                               0.5 * scene.width_m + 0.5 * sy * std::sin(phi));
  const double a = 1.5 * sx, b = 1.1 * sy;
  const double deg = M_PI / 180.0;
  std::vector<StampedPose> poses;
  for (std::size_t i = 0; i < frames; ++i) {
    const double s = frames > 1 ? scene.laps * double(i) / double(frames - 1) : 0.0;
    const double theta = phi + 2.0 * M_PI * s;
    const Eigen::Vector3d position(centre.x() + a * std::cos(theta),
                                   centre.y() + b * std::sin(theta),
                                   1.35 + 0.12 * std::sin(2 * theta + phi));
    const double yaw = theta + 35 * deg * std::sin(3 * theta + phi);
    const double pitch = -14 * deg + 6 * deg * std::sin(2 * theta + 1 + phi);
    const double roll = 2 * deg * std::sin(5 * theta);
    poses.push_back(
        {round_stamp(first_stamp + double(i) / frame_rate), look_pose(position, yaw, pitch, roll)});
  }
  return Trajectory(std::move(poses));
}

void write_manifest(const fs::path& dir, const std::string& name, const PinholeCamera& c,
                    const std::vector<std::string>& robot_ids, const ManifestParts& parts) {
  std::ostringstream s;
  s.precision(10);
  s << "# Written by multimesh; format: dataset-format.md\n"
    << "name: " << name << "\n"
    << "camera:\n"
    << "  width: " << c.width << "\n  height: " << c.height << "\n  fx: " << c.fx
    << "\n  fy: " << c.fy << "\n  cx: " << c.cx << "\n  cy: " << c.cy
    << "\n  depth_scale: " << c.depth_scale << "\n";
  if (c.distorted()) {
    s << "  distortion: [" << c.distortion[0] << ", " << c.distortion[1] << ", " << c.distortion[2]
      << ", " << c.distortion[3] << ", " << c.distortion[4] << "]\n";
  }
  s << "robots:\n";
  for (const std::string& id : robot_ids) {
    s << "  - id: \"" << id << "\"\n    sequence: robot_" << id << "\n";
    if (parts.odometry) s << "    odometry: robot_" << id << "/odometry.txt\n";
    s << "    groundtruth: robot_" << id << "/groundtruth.txt\n";
  }
  if (parts.loop_closures) s << "loop_closures: loop_closures.txt\n";
  if (parts.ground_truth_mesh) s << "ground_truth_mesh: gt_mesh.ply\n";
  write_text_file_atomically(dir / "dataset.yaml", s.str());
}

SynthSummary generate_synthetic_dataset(const fs::path& out_dir, const SynthOptions& o) {
  const Stopwatch stopwatch;
  if (o.robots < 1 || o.robots > 26) throw InputError("--robots must be between 1 and 26");
  if (o.frames < 2) throw InputError("--frames must be at least 2");
  if (!o.camera.valid()) throw InputError("invalid camera for the synthetic dataset");
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw OutputError(out_dir, "cannot create the folder: " + ec.message());
  // An old manifest would make a half-written folder look complete.
  fs::remove(out_dir / "dataset.yaml", ec);

  SynthSummary summary;
  const TriangleMesh scene = make_scene(o.scene, o.seed);
  summary.triangles = scene.num_triangles();
  const render::RayCaster caster(scene);

  std::vector<ViewSample> views;
  std::vector<std::string> ids;
  Progress progress("synth: frames", std::size_t(o.robots) * o.frames);
  for (int r = 0; r < o.robots; ++r) {
    const std::string id = robot_id(r);
    ids.push_back(id);
    const fs::path dir = out_dir / ("robot_" + id);
    for (const char* sub : {"depth", "rgb"}) {
      fs::create_directories(dir / sub, ec);
      if (ec) throw OutputError(dir / sub, "cannot create the folder: " + ec.message());
    }
    const Trajectory gt =
        robot_trajectory(r, o.robots, o.frames, o.frame_rate, o.first_stamp, o.scene);
    const Trajectory odometry = simulate_odometry(gt, o.drift, derive_seed(o.seed, 1000 + r));
    const std::vector<FrameFaults> faults =
        plan_faults(o.frames, o.faults, derive_seed(o.seed, 3000 + r));

    const std::size_t keyframes = (o.frames + o.keyframe_every - 1) / o.keyframe_every;
    std::vector<ViewSample> robot_views(keyframes);
    std::vector<std::pair<double, std::string>> depth_list, rgb_list;
    // Chunks keep progress on this thread while frames render and write in parallel.
    const std::size_t chunk = 16;
    for (std::size_t first = 0; first < o.frames; first += chunk) {
      const std::size_t last = std::min(o.frames, first + chunk);
      tbb::parallel_for(first, last, [&](std::size_t i) {
        const Pose& T = gt.poses()[i].pose;
        const render::RenderedView view = caster.render(o.camera, T);
        DepthImage noisy = add_depth_noise(view.depth, view.normal, o.camera, o.noise,
                                           derive_seed(o.seed, r, 2 * i));
        ColorImage color = o.faults.motion_blur > 0
                               ? blurred_color(caster, gt, i, o, derive_seed(o.seed, r, 2 * i + 1))
                               : shade_and_noise(view, o.camera, derive_seed(o.seed, r, 2 * i + 1));
        apply_faults(faults[i], noisy, color);
        char name[32];
        std::snprintf(name, sizeof name, "%06zu.png", i);
        write_depth_png(dir / "depth" / name, noisy, o.camera.depth_scale);
        write_color_png(dir / "rgb" / name, color);
        if (i % o.keyframe_every == 0) {
          // Overlap is judged on the noise-free depth: what the frame truly sees (nothing where
          // its depth dropped out).
          DepthImage seen = view.depth;
          ColorImage unused(1, 1);
          apply_faults({faults[i].dropout, 1.0}, seen, unused);
          robot_views[i / o.keyframe_every] =
              make_view_sample(id, i, gt.poses()[i].timestamp, T, o.camera, seen, 8);
        }
      });
      progress.advance(last - first);
    }
    for (std::size_t i = 0; i < o.frames; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "%06zu.png", i);
      depth_list.emplace_back(gt.poses()[i].timestamp, std::string("depth/") + name);
      rgb_list.emplace_back(gt.poses()[i].timestamp, std::string("rgb/") + name);
    }
    write_image_list(dir / "depth.txt", "depth maps (16-bit PNG, value / depth_scale = metres)",
                     depth_list);
    write_image_list(dir / "rgb.txt", "colour images", rgb_list);
    write_tum_trajectory(dir / "groundtruth.txt", gt);
    write_tum_trajectory(dir / "odometry.txt", odometry);
    // The odometry frame is the first camera pose: T_world_odom, as a one-pose TUM trajectory.
    write_tum_trajectory(dir / "T_world_odom.txt",
                         Trajectory({{gt.poses()[0].timestamp, gt.poses()[0].pose}}));

    RobotSummary rs;
    rs.id = id;
    rs.frames = o.frames;
    const Pose T_world_odom = gt.poses()[0].pose;
    for (std::size_t i = 0; i < o.frames; ++i) {
      if (i > 0) {
        rs.path_length_m +=
            (gt.poses()[i].pose.translation() - gt.poses()[i - 1].pose.translation()).norm();
      }
      const double drift = ((T_world_odom * odometry.poses()[i].pose).translation() -
                            gt.poses()[i].pose.translation())
                               .norm();
      rs.max_drift_m = std::max(rs.max_drift_m, drift);
      rs.final_drift_m = drift;
    }
    summary.robots.push_back(rs);
    views.insert(views.end(), robot_views.begin(), robot_views.end());
  }
  progress.finish();

  ClosureOptions closure_options = o.closures;
  const std::vector<TruthClosure> closures =
      make_loop_closures(views, closure_options, derive_seed(o.seed, 2000));
  for (const TruthClosure& c : closures) {
    if (!c.inlier) {
      ++summary.outlier_closures;
    } else {
      ++summary.inlier_closures;
      (c.measured.robot_i == c.measured.robot_j ? summary.intra_closures
                                                : summary.inter_closures)++;
    }
  }
  write_closures(out_dir, closures);
  write_mesh(out_dir / "gt_mesh.ply", scene);
  write_manifest(out_dir,
                 "synthetic_" + std::to_string(o.robots) + "_robots_seed_" + std::to_string(o.seed),
                 o.camera, ids, ManifestParts{true, true, true});
  summary.seconds = stopwatch.seconds();
  return summary;
}

}  // namespace mm::synth
