// Pose-graph benchmarks (issue 4, bench part):
//  1. every graph in ../shared/data/pose_graphs/se_sync: time and final SE-Sync objective beside
//     SE-Sync's certified optimum (reference-notes.md, Rosen et al. IJRR 2019 tables 1-2);
//  2. sphere2500 and torus3D with a seeded fraction of random outlier loop closures: precision and
//     recall of the rejection, time, and the distance of the result from the outlier-free solution.
// Usage: bench_pgo [SE_SYNC_DIR] [--sweep-only | --optimum-only] [--fractions 0.1,0.5] [--seed N]
//                  [--inlier-probabilities 0.99,0.9999] [--verbose]
// Each table starts and ends with the machine's load average (/proc/loadavg): timings on a shared
// machine mean little without it.

#include <spdlog/spdlog.h>

#include <Eigen/Core>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pgo/outliers.h"

namespace {

namespace fs = std::filesystem;

// The anchor: SE-Sync's certified global optima of the objective (no 1/2), reference-notes.md.
const std::map<std::string, double> kPublishedOptimum = {
    {"sphere2500", 1.687e3},     {"torus3D", 2.423e4}, {"grid3D", 8.432e4},
    {"parking-garage", 1.263e0}, {"cubicle", 7.171e2}, {"rim", 5.461e3},
};

void print_load(const char* when) {
  std::ifstream in("/proc/loadavg");
  double one = 0, five = 0, fifteen = 0;
  in >> one >> five >> fifteen;
  std::printf("load average %s: %.2f %.2f %.2f\n", when, one, five, fifteen);
}

double extent_of(const mm::PoseGraph& g) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& [key, pose] : g.vertices) {
    lo = lo.cwiseMin(pose.translation());
    hi = hi.cwiseMax(pose.translation());
  }
  return (hi - lo).norm();
}

double max_distance(const mm::PoseGraph& a, const mm::PoseGraph& b) {
  double d = 0;
  for (const auto& [key, pose] : a.vertices) {
    d = std::max(d, (pose.translation() - b.vertices.at(key).translation()).norm());
  }
  return d;
}

void optimum_table(const fs::path& dir) {
  std::printf("\n== SE-Sync benchmarks: objective f (no 1/2) beside the certified optimum ==\n");
  print_load("before");
  std::printf("%-16s %7s %7s %12s %12s %9s %8s %6s %6s\n", "graph", "poses", "edges", "f (ours)",
              "f* (SE-Sync)", "gap", "seconds", "LM it", "Newton");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() == ".g2o") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  for (const fs::path& file : files) {
    const mm::PoseGraph graph = mm::read_g2o({file});
    mm::pgo::PgoOptions options;
    options.robust = mm::pgo::Robust::kNone;
    const mm::pgo::PgoResult r = mm::pgo::optimize_pose_graph(graph, options);
    const std::string name = file.stem().string();
    const auto published = kPublishedOptimum.find(name);
    if (published != kPublishedOptimum.end()) {
      std::printf("%-16s %7zu %7zu %12.6g %12.4g %+8.3f%% %8.2f %6d %6d\n", name.c_str(),
                  graph.vertices.size(), graph.edges.size(), r.cost, published->second,
                  100 * (r.cost - published->second) / published->second, r.seconds, r.iterations,
                  r.newton_iterations);
    } else {
      std::printf("%-16s %7zu %7zu %12.6g %12s %9s %8.2f %6d %6d\n", name.c_str(),
                  graph.vertices.size(), graph.edges.size(), r.cost, "-", "-", r.seconds,
                  r.iterations, r.newton_iterations);
    }
    std::fflush(stdout);
  }
  print_load("after");
}

struct SweepCase {
  const char* name;
  const mm::PoseGraph& clean;
  const mm::PoseGraph& reference;  // the outlier-free solution
  double extent;                   // of the reference trajectory (bounding-box diagonal)
};

// One row: GNC on the clean graph plus `fraction` random outliers, against the outlier-free
// solution.
void sweep_row(const SweepCase& c, double probability, double fraction, std::uint32_t seed) {
  std::vector<bool> is_outlier;
  mm::pgo::OutlierOptions outliers;
  outliers.fraction = fraction;
  outliers.seed = seed;
  const mm::PoseGraph spoiled = mm::pgo::add_random_outliers(c.clean, outliers, &is_outlier);
  mm::pgo::PgoOptions robust;
  robust.inlier_probability = probability;
  const mm::pgo::PgoResult r = mm::pgo::optimize_pose_graph(spoiled, robust);
  int true_rejected = 0, false_rejected = 0, outliers_total = 0, inliers_total = 0;
  for (std::size_t e = 0; e < spoiled.edges.size(); ++e) {
    if (spoiled.edges[e].kind != mm::EdgeKind::kLoopClosure) continue;
    ++(is_outlier[e] ? outliers_total : inliers_total);
    if (!r.inlier[e]) ++(is_outlier[e] ? true_rejected : false_rejected);
  }
  const int rejected = true_rejected + false_rejected;
  // Precision: rejected closures that were outliers. Recall: outliers that were rejected.
  const double precision = rejected > 0 ? double(true_rejected) / rejected : 1.0;
  const double recall = outliers_total > 0 ? double(true_rejected) / outliers_total : 1.0;
  const double distance = max_distance(r.graph, c.reference);
  std::printf(
      "%-11s %7.5g %5.2f %6d %9.4f %9.4f %8.2f %6d %11.4g %11.3g   (true closures kept %d/%d)\n",
      c.name, probability, fraction, outliers_total, precision, recall, r.seconds, r.gnc_iterations,
      distance, distance / c.extent, inliers_total - false_rejected, inliers_total);
  std::fflush(stdout);
}

void outlier_sweep(const fs::path& dir, const std::vector<double>& fractions, std::uint32_t seed,
                   const std::vector<double>& probabilities) {
  std::printf(
      "\n== GNC-TLS with random outlier loop closures (fraction of all loop closures), seed %u; "
      "p: TLS threshold c^2 = chi2inv(p, 6) ==\n",
      seed);
  print_load("before");
  std::printf("%-11s %7s %5s %6s %9s %9s %8s %6s %11s %11s\n", "graph", "p", "frac", "added",
              "precision", "recall", "seconds", "GNC", "max dist", "dist/extent");
  for (const char* name : {"sphere2500", "torus3D"}) {
    const fs::path file = dir / (std::string(name) + ".g2o");
    if (!fs::exists(file)) continue;
    const mm::PoseGraph clean = mm::read_g2o({file});
    mm::pgo::PgoOptions plain;
    plain.robust = mm::pgo::Robust::kNone;
    const mm::pgo::PgoResult reference = mm::pgo::optimize_pose_graph(clean, plain);
    const SweepCase c{name, clean, reference.graph, extent_of(reference.graph)};
    for (double probability : probabilities) {
      for (double fraction : fractions) sweep_row(c, probability, fraction, seed);
    }
  }
  print_load("after");
}

std::vector<double> parse_list(const std::string& text) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) values.push_back(std::stod(item));
  return values;
}

}  // namespace

int main(int argc, char** argv) {
  fs::path dir = fs::path(MM_SHARED_DIR) / "data/pose_graphs/se_sync";
  bool optimum = true, sweep = true;
  std::vector<double> fractions = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7};
  // 0.99: the top of GTSAM's range 0.9-0.99; 0.9999: the library's default, what keeps every true
  // closure of torus3D (docs/backend.md).
  std::vector<double> probabilities = {0.99, 0.9999};
  std::uint32_t seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--verbose")
      spdlog::set_level(spdlog::level::debug);
    else if (arg == "--sweep-only")
      optimum = false;
    else if (arg == "--optimum-only")
      sweep = false;
    else if (arg == "--fractions" && i + 1 < argc)
      fractions = parse_list(argv[++i]);
    else if (arg == "--inlier-probabilities" && i + 1 < argc)
      probabilities = parse_list(argv[++i]);
    else if (arg == "--seed" && i + 1 < argc)
      seed = static_cast<std::uint32_t>(std::stoul(argv[++i]));
    else
      dir = arg;
  }
  mm::Progress::set_enabled(false);
  if (optimum) optimum_table(dir);
  if (sweep) outlier_sweep(dir, fractions, seed, probabilities);
  return 0;
}
