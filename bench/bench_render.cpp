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
//   bench_render [--threads N] [--passes P] [--cell METRES]   (defaults 2, 3, 0.017)

#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "embree_single_ray.h"
#include "machine_load.h"
#include "multimesh/data/stopwatch.h"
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
};

Options parse(int argc, char** argv) {
  const auto flags =
      mm::bench::parse_value_flags(argc, argv, {"--threads", "--passes", "--cell"},
                                   "bench_render [--threads N] [--passes P] [--cell METRES]");
  Options o;
  o.threads = int(mm::bench::flag_or(flags, "--threads", o.threads));
  o.passes = int(mm::bench::flag_or(flags, "--passes", o.passes));
  o.cell_m = mm::bench::flag_or(flags, "--cell", o.cell_m);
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
  mm::bench::print_idle_verdict();
  return 0;
}
