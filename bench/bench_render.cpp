// Rendering throughput on a mesh of about a million triangles (the synthetic room tessellated at
// 1.7 cm): Embree ray casting (depth only, and depth + normal + colour + triangle id) beside OSMesa
// rasterisation of the same mesh and views, 640x480. Reports frames per second and rays per second;
// the target is at least 60 ray-cast frames per second on 2 cores.

#include <benchmark/benchmark.h>

#include "multimesh/render/rasterizer.h"
#include "multimesh/render/ray_caster.h"
#include "multimesh/synth/scene.h"
#include "multimesh/synth/synthetic_dataset.h"

namespace {

const mm::TriangleMesh& million_triangle_room() {
  static const mm::TriangleMesh mesh = [] {
    mm::synth::SceneOptions o;
    o.cell_m = 0.017;
    return mm::synth::make_indoor_scene(o, 1);
  }();
  return mesh;
}

const mm::PinholeCamera kVga{640, 480, 525.0, 525.0, 319.5, 239.5, 5000.0};

/// 30 poses of a robot's loop through the room, cycled.
const std::vector<mm::Pose>& poses() {
  static const std::vector<mm::Pose> p = [] {
    std::vector<mm::Pose> out;
    const mm::Trajectory t = mm::synth::robot_trajectory(0, 3, 30, 30.0, 0.0, {});
    for (const auto& s : t.poses()) out.push_back(s.pose);
    return out;
  }();
  return p;
}

void report(benchmark::State& state) {
  const double frames = double(state.iterations());
  state.counters["triangles"] = double(million_triangle_room().num_triangles());
  state.counters["frames_per_s"] = benchmark::Counter(frames, benchmark::Counter::kIsRate);
  state.counters["rays_per_s"] =
      benchmark::Counter(frames * kVga.width * kVga.height, benchmark::Counter::kIsRate);
}

void BM_RayCastDepth(benchmark::State& state) {
  const mm::render::RayCaster caster(million_triangle_room());
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(caster.render_depth(kVga, poses()[i++ % poses().size()]));
  }
  report(state);
}
BENCHMARK(BM_RayCastDepth)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RayCastAll(benchmark::State& state) {
  const mm::render::RayCaster caster(million_triangle_room());
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(caster.render(kVga, poses()[i++ % poses().size()]));
  }
  report(state);
}
BENCHMARK(BM_RayCastAll)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Rasterize(benchmark::State& state) {
  mm::render::Rasterizer raster(million_triangle_room());
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(raster.render(kVga, poses()[i++ % poses().size()]));
  }
  report(state);
}
BENCHMARK(BM_Rasterize)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_BuildEmbreeScene(benchmark::State& state) {
  for (auto _ : state) {
    const mm::render::RayCaster caster(million_triangle_room());
    benchmark::DoNotOptimize(caster.num_triangles());
  }
}
BENCHMARK(BM_BuildEmbreeScene)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
