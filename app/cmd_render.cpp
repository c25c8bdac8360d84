// `multimesh render MESH DATASET_DIR -o OUT --robot ID --poses ...`: consistency images (the mesh
// rendered from each chosen pose beside what the sensor recorded), consistency.json, and overview
// pictures of the mesh.

#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "dataset_args.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/render/consistency.h"
#include "multimesh/render/consistency_pass.h"
#include "multimesh/render/rasterizer.h"
#include "multimesh/render/ray_caster.h"

namespace fs = std::filesystem;

namespace mm::app {
namespace {

struct RenderArgs {
  std::string mesh, out, robot, poses = "groundtruth";
  DatasetArgs data;
  std::size_t every = 10;
  std::size_t max_frames = 0;
  double scale_m = 0.10;
  int overview_width = 1024, overview_height = 768;
  std::vector<double> up = {0, 0, 1};
};

Trajectory choose_poses(const RobotRecording& robot, const DatasetManifest& manifest,
                        const std::string& poses) {
  if (poses == "groundtruth") {
    if (!robot.groundtruth) {
      throw InputError(manifest.manifest_path, "robot '" + robot.id + "' has no groundtruth");
    }
    return read_tum_trajectory(*robot.groundtruth);
  }
  if (poses == "odometry") {
    if (!robot.odometry) {
      throw InputError(manifest.manifest_path, "robot '" + robot.id + "' has no odometry");
    }
    return read_tum_trajectory(*robot.odometry);
  }
  return read_tum_trajectory(poses);
}

/// Marks each pose's camera centre in a picture taken with `view` (a 3x3 dot), for overviews.
void draw_trajectory(ColorImage& image, const render::OverviewView& view, const Trajectory& poses,
                     const std::array<std::uint8_t, 3>& rgb) {
  const Pose T_camera_world = view.T_world_camera.inverse();
  for (const StampedPose& p : poses.poses()) {
    const Eigen::Vector3d q = T_camera_world * p.pose.translation();
    if (q.z() <= 0) continue;
    const Eigen::Vector2d uv = view.camera.project(q);
    for (int dv = -1; dv <= 1; ++dv) {
      for (int du = -1; du <= 1; ++du) {
        const int u = int(std::lround(uv.x())) + du, v = int(std::lround(uv.y())) + dv;
        if (u < 0 || v < 0 || u >= image.width || v >= image.height) continue;
        for (int c = 0; c < 3; ++c) image.at(u, v, c) = rgb[c];
      }
    }
  }
}

std::string frame_image_name(std::size_t index) {
  char name[64];
  std::snprintf(name, sizeof name, "frame_%06zu.png", index);
  return name;
}

nlohmann::json stats_json(const render::DepthResidualStats& s) {
  return {{"pixels_both_valid", s.both_valid},
          {"median_abs_depth_residual_m", s.median_abs_residual_m},
          {"inlier_ratio_3cm", s.inlier_ratio}};
}

void run(const RenderArgs& args) {
  const TriangleMesh mesh = read_mesh(args.mesh);
  if (mesh.triangles.empty()) throw InputError(args.mesh, "the mesh has no triangles");
  const DatasetManifest manifest = load_dataset(dataset_manifest_for(args.data, args.out));
  const RobotRecording& robot = manifest.robot(args.robot);
  const Trajectory poses = choose_poses(robot, manifest, args.poses);
  const fs::path out = args.out;
  std::error_code ec;
  fs::create_directories(out / "frames", ec);
  if (ec) throw OutputError(out, "cannot create the folder: " + ec.message());

  const render::RayCaster caster(mesh);
  render::ConsistencyPassOptions pass_options;
  pass_options.every = std::max<std::size_t>(1, args.every);
  pass_options.max_frames = args.max_frames;
  pass_options.pictures = render::ConsistencyPassOptions::kAllPictures;
  pass_options.residual_scale_m = args.scale_m;
  const std::string view_name = "poses: " + args.poses;
  render::ConsistencyPassResult pass = render::consistency_pass(
      robot, {{view_name, &caster, &poses}}, pass_options,
      [&](const Frame& frame, const ColorImage& picture) {
        write_color_png(out / "frames" / frame_image_name(frame.index), picture);
      });
  nlohmann::json frames = nlohmann::json::array();
  for (const render::FrameConsistency& f : pass.frames) {
    nlohmann::json entry = stats_json(f.per_view.front());
    entry["index"] = f.index;
    entry["timestamp"] = f.timestamp;
    entry["image"] = "frames/" + frame_image_name(f.index);
    frames.push_back(entry);
  }
  if (frames.empty()) {
    throw InputError(manifest.manifest_path,
                     "robot '" + robot.id + "': no frame has a pose in the chosen trajectory");
  }
  const render::DepthResidualStats overall = pass.residuals.front().stats();

  // Overviews: a doll's-house orbit (back faces culled) and a top-down view with the trajectory.
  if (args.up.size() != 3) throw InputError("--up needs three numbers");
  const Eigen::Vector3d up(args.up[0], args.up[1], args.up[2]);
  if (up.norm() < 1e-9) throw InputError("--up must not be zero");
  render::RasterOptions raster_options;
  raster_options.cull_back_faces = true;
  render::Rasterizer rasterizer(mesh, raster_options);
  std::vector<std::string> overviews;
  const auto orbit =
      render::orbit_views(mesh, args.overview_width, args.overview_height, 4, 50.0, up);
  for (std::size_t i = 0; i < orbit.size(); ++i) {
    const std::string name = "overview_orbit_" + std::to_string(i) + ".png";
    write_color_png(out / name, rasterizer.render(orbit[i].camera, orbit[i].T_world_camera).color);
    overviews.push_back(name);
  }
  const render::OverviewView top =
      render::top_down_view(mesh, args.overview_width, args.overview_height, up);
  ColorImage top_image = rasterizer.render(top.camera, top.T_world_camera).color;
  draw_trajectory(top_image, top, poses, {255, 40, 200});
  write_color_png(out / "overview_top.png", top_image);
  overviews.push_back("overview_top.png");

  nlohmann::json report = {{"mesh", args.mesh},
                           {"dataset", manifest.manifest_path.string()},
                           {"robot", robot.id},
                           {"poses", args.poses},
                           {"every", args.every},
                           {"frames_skipped", pass.frames_skipped},
                           {"overall", stats_json(overall)},
                           {"frames", frames},
                           {"overviews", overviews}};
  write_text_file_atomically(out / "consistency.json", report.dump(2) + "\n");
  spdlog::info(
      "render: robot {} with {} poses: {} frames, median |depth residual| {:.1f} mm, "
      "{:.1f}% of pixels within 3 cm; wrote {}",
      robot.id, args.poses, frames.size(), overall.median_abs_residual_m * 1000.0,
      overall.inlier_ratio * 100.0, (out / "consistency.json").string());
}

}  // namespace

void add_render_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render",
      "Render a mesh from a robot's poses beside what its sensor recorded (consistency "
      "images and figures), plus overview pictures of the mesh");
  cmd->add_option("MESH", args->mesh, "Mesh (PLY or OBJ), in the frame of the chosen poses")
      ->required();
  add_dataset_options(*cmd, args->data);
  cmd->add_option("-o,--out", args->out, "Output folder")->required();
  cmd->add_option("--robot", args->robot, "Robot id")->required();
  cmd->add_option("--poses", args->poses, "groundtruth, odometry, or a TUM trajectory file")
      ->capture_default_str();
  cmd->add_option("--every", args->every, "Render one frame in N")
      ->check(CLI::Range(std::size_t(1), std::size_t(1000000)))
      ->capture_default_str();
  cmd->add_option("--max-frames", args->max_frames, "At most this many frames (0 = all)")
      ->capture_default_str();
  cmd->add_option("--scale", args->scale_m, "Residual colour scale, metres (+-)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--overview-width", args->overview_width, "Overview picture width")
      ->check(CLI::Range(16, 8192))
      ->capture_default_str();
  cmd->add_option("--overview-height", args->overview_height, "Overview picture height")
      ->check(CLI::Range(16, 8192))
      ->capture_default_str();
  cmd->add_option("--up", args->up, "The mesh's up direction, for overviews")
      ->expected(3)
      ->capture_default_str();
  cmd->callback([args, &exit_code] {
    run(*args);
    exit_code = 0;
  });
}

}  // namespace mm::app
