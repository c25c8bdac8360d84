// Rendering beside its anchors, on one mesh of about a million triangles (the synthetic room
// tessellated at 1.7 cm) and the same 30 poses of a robot's loop, 640x480:
//  - our Embree ray caster (render/ray_caster.h: 8-ray packets), depth only and all channels;
//  - the same mesh as an Embree scene cast one ray at a time with rtcIntersect1 (a plain loop,
//    embree_single_ray.h), on the same TBB threads;
//  - OSMesa rasterisation (render/rasterizer.h) of the same mesh and poses, llvmpipe pinned to
//    the same number of threads (LP_NUM_THREADS).
// Prints frames per second, the ratios of ours to each anchor, and how far each anchor's depth is
// from ours (median |difference| where both see the mesh, and the pixels only one of them sees).
//
// Then the consistency pass as `multimesh run`'s render stage does it (pipeline/src/renders.cpp):
// a recording of the room (every 10th of 360 frames of a robot's loop, Kinect depth noise, head-lit
// colour, written as PNGs), a map after correction (the mesh) and before (three copies of it, each
// moved by a few centimetres and about a degree, as three robots' drift leaves them); both scenes
// built for few views, render::consistency_pass with three pictures written as PNGs. Beside it, the
// same without pictures, and the anchor: the same frames read one after the other, both maps cast
// with rtcIntersect1 (embree_single_ray.h), compared and pooled. Wall and CPU seconds, the ratios,
// and whether the pooled residuals agree.
//
//   bench_render [--threads N] [--passes P] [--cell METRES] [--frames F]   (2, 3, 0.017, 36)

#include <sys/resource.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "embree_single_ray.h"
#include "machine_load.h"
#include "multimesh/data/io.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/render/consistency_pass.h"
#include "multimesh/render/rasterizer.h"
#include "multimesh/render/ray_caster.h"
#include "multimesh/synth/scene.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "value_flags.h"

namespace {

const mm::PinholeCamera kVga{640, 480, 525.0, 525.0, 319.5, 239.5, 5000.0};

struct Options {
  int threads = 2;
  int passes = 3;
  double cell_m = 0.017;
  int frames = 36;
};

Options parse(int argc, char** argv) {
  const auto flags =
      mm::bench::parse_value_flags(argc, argv, {"--threads", "--passes", "--cell", "--frames"},
                                   "bench_render [--threads N] [--passes P] [--cell METRES] "
                                   "[--frames F]");
  Options o;
  o.threads = int(mm::bench::flag_or(flags, "--threads", o.threads));
  o.passes = int(mm::bench::flag_or(flags, "--passes", o.passes));
  o.cell_m = mm::bench::flag_or(flags, "--cell", o.cell_m);
  o.frames = int(mm::bench::flag_or(flags, "--frames", o.frames));
  return o;
}

/// 30 poses of a robot's loop through the room.
std::vector<mm::Pose> loop_poses() {
  const mm::Trajectory loop = mm::synth::robot_trajectory(0, 3, 30, 30.0, 0.0, {});
  std::vector<mm::Pose> out;
  for (const auto& s : loop.poses()) out.push_back(s.pose);
  return out;
}

using DepthRenderer = std::function<mm::DepthImage(const mm::Pose&)>;

struct Timing {
  double frames_per_second = 0;
  std::vector<mm::DepthImage> depth;  ///< of the first pass, one per pose
};

/// `passes` rounds over the poses after one warm-up frame; frames per second of the wall time.
Timing time_side(const std::string& side, const DepthRenderer& render,
                 const std::vector<mm::Pose>& poses, int passes) {
  mm::bench::print_load_before(side);
  render(poses.front());
  Timing t;
  const mm::Stopwatch clock;
  for (int p = 0; p < passes; ++p) {
    for (const mm::Pose& pose : poses) {
      mm::DepthImage depth = render(pose);
      if (p == 0) t.depth.push_back(std::move(depth));
    }
  }
  t.frames_per_second = double(passes) * double(poses.size()) / clock.seconds();
  return t;
}

struct Agreement {
  double median_abs_m = 0;    ///< over pixels where both depths are set
  double only_one_share = 0;  ///< pixels set in exactly one of the two, over all pixels
};

Agreement depth_agreement(const std::vector<mm::DepthImage>& a,
                          const std::vector<mm::DepthImage>& b) {
  std::vector<float> differences;
  std::size_t only_one = 0, pixels = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t p = 0; p < a[i].data.size(); ++p) {
      const float x = a[i].data[p], y = b[i].data[p];
      ++pixels;
      if ((x > 0) != (y > 0)) ++only_one;
      if (x > 0 && y > 0) differences.push_back(std::abs(x - y));
    }
  }
  Agreement agreement;
  if (!differences.empty()) {
    auto middle = differences.begin() + std::ptrdiff_t(differences.size() / 2);
    std::nth_element(differences.begin(), middle, differences.end());
    agreement.median_abs_m = *middle;
  }
  agreement.only_one_share = pixels > 0 ? double(only_one) / double(pixels) : 0;
  return agreement;
}

void print_row(const char* side, const Timing& t, const Timing& ours) {
  std::printf("  %-44s %8.1f %12.1f %10.2f\n", side, t.frames_per_second,
              t.frames_per_second * kVga.width * kVga.height / 1e6,
              ours.frames_per_second / t.frames_per_second);
}

void print_agreement(const char* anchor, const Agreement& a) {
  std::printf("  depth, ours against %-26s median |difference| %.3g mm, seen by one only %.3f %%\n",
              anchor, 1000 * a.median_abs_m, 100 * a.only_one_share);
}

namespace fs = std::filesystem;

/// A robot's recording of `scene`, as the synthetic generator makes one: ray-cast depth with the
/// Kinect's noise and head-lit colour from every pose of `poses`, in TUM RGB-D layout in `dir`.
mm::RobotRecording record(const mm::TriangleMesh& scene, const mm::Trajectory& poses,
                          const fs::path& dir) {
  fs::create_directories(dir / "depth");
  fs::create_directories(dir / "rgb");
  std::ofstream depth_list(dir / "depth.txt"), rgb_list(dir / "rgb.txt");
  const mm::render::RayCaster caster(scene);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const mm::render::RenderedView view = caster.render(kVga, poses.poses()[i].pose);
    const std::string name = std::to_string(100000 + i) + ".png";
    mm::write_depth_png(dir / "depth" / name,
                        mm::synth::add_depth_noise(view.depth, view.normal, kVga, {}, i),
                        kVga.depth_scale);
    mm::write_color_png(dir / "rgb" / name, mm::render::shaded_color(view, kVga));
    depth_list << std::to_string(poses.poses()[i].timestamp) << " depth/" << name << "\n";
    rgb_list << std::to_string(poses.poses()[i].timestamp) << " rgb/" << name << "\n";
  }
  return {"a", kVga, dir, std::nullopt, std::nullopt};
}

/// Three copies of `scene`, each moved by a few centimetres and about a degree: the maps of three
/// robots before correction, merged, as their drift leaves them.
mm::TriangleMesh drifted_copies(const mm::TriangleMesh& scene) {
  mm::TriangleMesh out;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Matrix3f R =
        Eigen::AngleAxisf(0.015f * float(k - 1), Eigen::Vector3f::UnitZ()).toRotationMatrix();
    const Eigen::Vector3f t(0.03f * float(k - 1), -0.02f * float(k), 0.01f * float(k));
    const int first = int(out.vertices.size());
    for (const Eigen::Vector3f& v : scene.vertices) out.vertices.push_back(R * v + t);
    out.colors.insert(out.colors.end(), scene.colors.begin(), scene.colors.end());
    for (const Eigen::Vector3i& f : scene.triangles) {
      out.triangles.push_back(f + Eigen::Vector3i::Constant(first));
    }
  }
  return out;
}

double cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * double(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

struct PassTiming {
  double wall_s = 0, cpu_s = 0;
  std::vector<mm::render::ResidualHistogram> residuals;
};

/// Wall and CPU seconds of `pass` (scene builds included), which returns its pooled residuals.
PassTiming time_pass(const std::string& side,
                     const std::function<std::vector<mm::render::ResidualHistogram>()>& pass) {
  mm::bench::print_load_before(side);
  PassTiming t;
  const double cpu_start = cpu_seconds();
  const mm::Stopwatch clock;
  t.residuals = pass();
  t.wall_s = clock.seconds();
  t.cpu_s = cpu_seconds() - cpu_start;
  return t;
}

/// Ours as the render stage runs it: scenes built for few views, the pass over the TBB pool,
/// `pictures` consistency images written as PNGs into `out`.
std::vector<mm::render::ResidualHistogram> our_pass(const mm::RobotRecording& robot,
                                                    const mm::TriangleMesh& before_map,
                                                    const mm::TriangleMesh& after_map,
                                                    const mm::Trajectory& poses,
                                                    std::size_t pictures, const fs::path& out) {
  const mm::render::RayCaster before(before_map, mm::render::SceneUse::kFewViews);
  const mm::render::RayCaster after(after_map, mm::render::SceneUse::kFewViews);
  mm::render::ConsistencyPassOptions options;
  options.every = 1;
  options.pictures = pictures;
  return mm::render::consistency_pass(
             robot, {{"before correction", &before, &poses}, {"after correction", &after, &poses}},
             options,
             [&](const mm::Frame& frame, const mm::ColorImage& picture) {
               mm::write_color_png(out / ("picture_" + std::to_string(frame.index) + ".png"),
                                   picture);
             })
      .residuals;
}

std::vector<mm::render::ResidualHistogram> anchor_pass(const mm::RobotRecording& robot,
                                                       const mm::TriangleMesh& before_map,
                                                       const mm::TriangleMesh& after_map,
                                                       const mm::Trajectory& poses) {
  const mm::bench::SingleRayCaster before(before_map, mm::render::SceneUse::kFewViews);
  const mm::bench::SingleRayCaster after(after_map, mm::render::SceneUse::kFewViews);
  return mm::bench::single_ray_consistency_pass(robot, {{&before, &poses}, {&after, &poses}}, 1)
      .residuals;
}

void print_pass_row(const char* side, const PassTiming& t, const PassTiming& ours, int frames) {
  std::printf("  %-52s %8.2f %8.2f %9.1f %10.2f %9.2f\n", side, t.wall_s, t.cpu_s,
              frames / t.wall_s, t.wall_s / ours.wall_s, t.cpu_s / ours.cpu_s);
}

void print_pass_agreement(const PassTiming& ours, const PassTiming& anchor) {
  const char* names[] = {"before", "after"};
  for (std::size_t v = 0; v < 2; ++v) {
    const mm::render::DepthResidualStats a = ours.residuals[v].stats();
    const mm::render::DepthResidualStats b = anchor.residuals[v].stats();
    std::printf(
        "  map %-6s ours: %zu pixels, median |residual| %.2f mm, within 3 cm %.4f; rtcIntersect1: "
        "%zu pixels (%+lld), %.2f mm, %.4f\n",
        names[v], a.both_valid, 1000 * a.median_abs_residual_m, a.inlier_ratio, b.both_valid,
        static_cast<long long>(b.both_valid) - static_cast<long long>(a.both_valid),
        1000 * b.median_abs_residual_m, b.inlier_ratio);
  }
}

void bench_consistency_pass(const mm::TriangleMesh& after_map, int frames) {
  const fs::path dir = fs::temp_directory_path() / ("bench_render_" + std::to_string(getpid()));
  // Every 10th frame of a 360-frame loop: what `run` compares of each robot at stats_every 10.
  const mm::Trajectory loop =
      mm::synth::robot_trajectory(0, 3, std::size_t(frames) * 10, 30.0, 1000.0, {});
  std::vector<mm::StampedPose> sampled;
  for (std::size_t i = 0; i < loop.size(); i += 10) sampled.push_back(loop.poses()[i]);
  const mm::Trajectory poses(std::move(sampled));
  const mm::RobotRecording robot = record(after_map, poses, dir / "recording");
  fs::create_directories(dir / "pictures");
  const mm::TriangleMesh before_map = drifted_copies(after_map);
  std::printf(
      "== Consistency pass as `run` renders it: %zu frames at %dx%d, map before %zu triangles, "
      "after %zu; scene builds included ==\n",
      poses.size(), kVga.width, kVga.height, before_map.num_triangles(), after_map.num_triangles());
  const PassTiming ours = time_pass("ours, 3 pictures", [&] {
    return our_pass(robot, before_map, after_map, poses, 3, dir / "pictures");
  });
  const PassTiming ours_bare = time_pass("ours, no pictures", [&] {
    return our_pass(robot, before_map, after_map, poses, 0, dir / "pictures");
  });
  const PassTiming anchor = time_pass(
      "rtcIntersect1 pass", [&] { return anchor_pass(robot, before_map, after_map, poses); });
  std::printf("  %-52s %8s %8s %9s %10s %9s\n", "side", "wall s", "cpu s", "frames/s", "wall/ours",
              "cpu/ours");
  print_pass_row("ours: render::consistency_pass, 3 pictures as PNG", ours, ours, frames);
  print_pass_row("ours, no pictures", ours_bare, ours, frames);
  print_pass_row("frame by frame, rtcIntersect1, no pictures", anchor, ours, frames);
  std::printf("  rtcIntersect1 pass over ours without pictures: %.2f wall, %.2f cpu\n",
              anchor.wall_s / ours_bare.wall_s, anchor.cpu_s / ours_bare.cpu_s);
  print_pass_agreement(ours, anchor);
  std::error_code ignored;
  fs::remove_all(dir, ignored);
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parse(argc, argv);
  // llvmpipe reads its thread count when the GL context is made: set it before the rasteriser.
  const std::string lp_threads = std::to_string(options.threads);
  setenv("LP_NUM_THREADS", lp_threads.c_str(), 0);
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              std::size_t(options.threads));
  mm::synth::SceneOptions scene;
  scene.cell_m = options.cell_m;
  const mm::TriangleMesh mesh = mm::synth::make_indoor_scene(scene, 1);
  const std::vector<mm::Pose> poses = loop_poses();
  std::printf(
      "== Rendering side by side: %zu triangles, %zu poses x %d passes at %dx%d; TBB threads %d "
      "(ray casters), LP_NUM_THREADS %s (OSMesa llvmpipe) ==\n",
      mesh.num_triangles(), poses.size(), options.passes, kVga.width, kVga.height, options.threads,
      std::getenv("LP_NUM_THREADS"));

  const mm::render::RayCaster caster(mesh);
  const mm::bench::SingleRayCaster single(mesh);
  mm::render::Rasterizer raster(mesh);
  const Timing ours = time_side(
      "multimesh ray caster (depth)",
      [&](const mm::Pose& p) { return caster.render_depth(kVga, p); }, poses, options.passes);
  const Timing ours_all = time_side(
      "multimesh ray caster (all channels)",
      [&](const mm::Pose& p) { return caster.render(kVga, p).depth; }, poses, options.passes);
  const Timing one_ray = time_side(
      "rtcIntersect1 loop (depth)", [&](const mm::Pose& p) { return single.render_depth(kVga, p); },
      poses, options.passes);
  const Timing osmesa = time_side(
      "OSMesa (colour + depth)", [&](const mm::Pose& p) { return raster.render(kVga, p).depth; },
      poses, options.passes);

  std::printf("  %-44s %8s %12s %10s\n", "side", "frames/s", "Mrays/s", "ours/side");
  print_row("multimesh ray caster, depth (8-ray packets)", ours, ours);
  print_row("multimesh ray caster, depth+normal+colour+id", ours_all, ours);
  print_row("Embree rtcIntersect1, one ray at a time", one_ray, ours);
  print_row("OSMesa llvmpipe rasteriser, colour + depth", osmesa, ours);
  print_agreement("rtcIntersect1:", depth_agreement(ours.depth, one_ray.depth));
  print_agreement("OSMesa:", depth_agreement(ours.depth, osmesa.depth));
  bench_consistency_pass(mesh, options.frames);
  mm::bench::print_idle_verdict();
  return 0;
}
