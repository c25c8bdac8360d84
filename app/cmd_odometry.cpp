// `multimesh odometry DATASET -o OUT [--robot ID]...`: RGB-D odometry of each robot from its
// images alone; writes OUT/<robot>.txt (TUM, the robot's own frame) and OUT/odometry_stats.json.

#include <spdlog/spdlog.h>

#include <filesystem>
#include <memory>

#include "commands.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/odometry/odometry.h"
#include "multimesh/pipeline/tracking_model.h"

namespace mm::app {
namespace {

struct OdometryCommand {
  std::string dataset;
  std::string out_dir;
  std::vector<std::string> robots;
  odometry::OdometryOptions options;
  bool no_photometric = false;
  bool unregistered_colour = false;
  bool no_colour_test = false;
  bool use_model = false;
  pipeline::TrackingModelOptions model;
};

void run(const OdometryCommand& c) {
  odometry::OdometryOptions options = c.options;
  options.photometric = !c.no_photometric;
  options.photometric_in_all_directions = !c.unregistered_colour;
  options.test_colour_registration = !c.no_colour_test;
  options.check();
  c.model.check();
  const Stopwatch clock;
  const DatasetManifest manifest = load_dataset(c.dataset);
  std::vector<const RobotRecording*> robots;
  for (const std::string& id : c.robots) robots.push_back(&manifest.robot(id));
  if (robots.empty()) {
    for (const RobotRecording& r : manifest.robots) robots.push_back(&r);
  }
  const std::filesystem::path out(c.out_dir);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw OutputError(out, "cannot create the folder: " + ec.message());
  OdometryStats stats;
  stats.dataset = manifest.name;
  std::size_t frames = 0, failures = 0;
  for (const RobotRecording* robot : robots) {
    odometry::OdometryResult result = odometry::track_sequence(
        *robot, options,
        c.use_model ? pipeline::make_tsdf_tracking_model(c.model, options) : nullptr);
    write_tum_trajectory(out / (robot->id + ".txt"), result.trajectory);
    spdlog::info("robot {}: {} frames, {} in the trajectory, {} segments, {} tracking failures",
                 robot->id, result.stats.frames, result.trajectory.size(),
                 result.stats.segments.size(), result.stats.failures);
    frames += result.stats.frames;
    failures += result.stats.failures;
    stats.robots.push_back(std::move(result.stats));
  }
  write_odometry_stats(out / "odometry_stats.json", stats);
  const double seconds = clock.seconds();
  spdlog::info("odometry: {} robots, {} frames in {:.1f} s ({:.1f} frames/s), {} failures; {}",
               robots.size(), frames, seconds, seconds > 0 ? frames / seconds : 0.0, failures,
               out.string());
}

}  // namespace

void add_odometry_command(CLI::App& app, int& exit_code) {
  auto c = std::make_shared<OdometryCommand>();
  CLI::App* cmd = app.add_subcommand(
      "odometry",
      "RGB-D odometry of each robot from its depth and colour images (frame to keyframe or to "
      "model, "
      "point-to-plane + photometric); writes OUT/<robot>.txt and OUT/odometry_stats.json");
  cmd->add_option("DATASET", c->dataset, "Dataset folder or its dataset.yaml")->required();
  cmd->add_option("-o,--out", c->out_dir, "Folder for the trajectories and the stats")->required();
  cmd->add_option("--robot", c->robots, "Only this robot (repeatable; default: all)");
  cmd->add_option("--max-width", c->options.max_width, "Finest tracked width (pixels)")
      ->capture_default_str();
  cmd->add_flag("--no-photometric", c->no_photometric, "Point-to-plane term only");
  cmd->add_flag("--no-colour-test", c->no_colour_test,
                "Use colour in every direction without testing that it agrees with depth");
  cmd->add_flag("--model", c->use_model,
                "Track against a TSDF of the segment's frames (frame to model), not each "
                "keyframe's own depth");
  cmd->add_option("--model-voxel", c->model.voxel_size, "The tracking model's voxel (metres)")
      ->capture_default_str();
  cmd->add_flag("--unregistered-colour", c->unregistered_colour,
                "Colour not registered to depth (raw Kinect v1, 7-Scenes): colour only where the "
                "geometry leaves a motion unobserved");
  cmd->callback([c, &exit_code] {
    run(*c);
    exit_code = 0;
  });
}

}  // namespace mm::app
