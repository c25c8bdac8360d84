// Pose-graph benchmarks:
//  1. every graph in ../shared/data/pose_graphs/se_sync and the multi-robot sets, solved side by
//     side by ours (pgo::optimize_pose_graph), a plain Ceres solve in the formulation of Ceres'
//     examples/slam/pose_graph_3d (ceres_pose_graph_3d.h) and Open3D 0.16's global optimisation
//     (open3d_pose_graph.py, a time cap): the wall time of each, and the final SE-Sync objective
//     of each side's poses evaluated by one function (pgo::se_sync_objective), beside SE-Sync's
//     certified optimum where it is published (reference-notes.md, Rosen et al. IJRR 2019);
//  2. sphere2500 and torus3D with a seeded fraction of random outlier loop closures: precision and
//     recall of the rejection, time, and the distance of the result from the outlier-free solution.
// Usage: bench_pgo [GRAPH_DIR ...] [--sweep-only | --optimum-only] [--open3d-seconds N]
//                  [--open3d-max-gb G] [--fractions 0.1,0.5] [--seed N]
//                  [--inlier-probabilities 0.99,0.9999] [--verbose]
// A GRAPH_DIR holds either .g2o files, each one graph (se_sync), or one graph split into one file
// per robot (multi-robot). Ours and the plain Ceres solve run on one thread (the pgo stage's
// Ceres is single-threaded); run with OMP_NUM_THREADS=1 and OPENBLAS_NUM_THREADS=1 so that
// Open3D and CHOLMOD's BLAS use one as well (scripts/bench.sh does). The load average is printed
// before each side, and the run is flagged NOT IDLE if it was above 1.

#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "ceres_pose_graph_3d.h"
#include "machine_load.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/pgo/chordal_residual.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pgo/outliers.h"

namespace {

namespace fs = std::filesystem;

// SE-Sync's certified global optima of the objective (no 1/2), reference-notes.md: printed as a
// reference line, not measured here.
const std::map<std::string, double> kPublishedOptimum = {
    {"sphere2500", 1.687e3},     {"torus3D", 2.423e4}, {"grid3D", 8.432e4},
    {"parking-garage", 1.263e0}, {"cubicle", 7.171e2}, {"rim", 5.461e3},
};

// The multi-robot sets solved beside the SE-Sync graphs (distinct ones: example_4robots and
// blocks_world/4robots are the same graph); pcm_spoiled is left out, its outliers would only
// measure that the two plain least-squares anchors have no robust kernel.
const char* const kMultiRobotSets[] = {"example_2robots", "example_9robots",
                                       "blocks_world/49robots"};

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

struct NamedGraph {
  std::string name;
  std::vector<fs::path> files;  ///< one, or one per robot
};

/// The graphs of `dir`: every .g2o file on its own, except in a folder of per-robot files
/// (0.g2o, 1.g2o, ...), which is one graph; a full-graph copy beside them is skipped.
std::vector<NamedGraph> graphs_in(const fs::path& dir, const std::string& name) {
  if (!fs::is_directory(dir)) {
    std::fprintf(stderr, "bench_pgo: no graph folder %s (give the folders on the command line)\n",
                 dir.c_str());
    std::exit(2);
  }
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() == ".g2o") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  const auto per_robot = [](const fs::path& f) {
    const std::string stem = f.stem().string();
    return !stem.empty() && std::all_of(stem.begin(), stem.end(),
                                        [](unsigned char c) { return std::isdigit(c) != 0; });
  };
  if (!files.empty() && per_robot(files.front())) {
    files.erase(std::remove_if(files.begin(), files.end(), [&](auto& f) { return !per_robot(f); }),
                files.end());
    return {{name, files}};
  }
  std::vector<NamedGraph> graphs;
  for (const fs::path& f : files) graphs.push_back({f.stem().string(), {f}});
  return graphs;
}

struct SideResult {
  std::optional<double> seconds;  ///< empty: did not finish (or did not run)
  std::optional<double> cost;     ///< the SE-Sync objective of the side's final poses
  std::string note;               ///< iterations, or why there is no result
};

struct Open3dLimits {
  double seconds = 120;  ///< wall-time cap of the whole Python process
  double max_gb = 6;     ///< memory its dense solve may take
};

/// Open3D's LM builds the 6N x 6N normal equations densely (H, H + lambda I and the identity
/// it adds), so three dense matrices of doubles.
double open3d_dense_gb(std::size_t poses) {
  const double n = 6.0 * double(poses);
  return 3 * n * n * 8 / 1e9;
}

SideResult run_open3d(const mm::PoseGraph& graph, const fs::path& work,
                      const Open3dLimits& limits) {
  SideResult side;
  const double gb = open3d_dense_gb(graph.vertices.size());
  if (gb > limits.max_gb) {
    char why[160];
    std::snprintf(why, sizeof why, "not run: its dense 6N x 6N system needs %.1f GB (cap %.1f GB)",
                  gb, limits.max_gb);
    side.note = why;
    return side;
  }
  const fs::path in = work / "open3d_in.g2o", out = work / "open3d_out.g2o",
                 log = work / "open3d.json";
  fs::remove(out);
  mm::write_g2o(in, graph);
  const std::string command = "timeout " + std::to_string(int(limits.seconds)) +
                              " /usr/bin/python3 " + MM_BENCH_DIR "/open3d_pose_graph.py '" +
                              in.string() + "' '" + out.string() + "' > '" + log.string() + "'";
  const int status = std::system(command.c_str());
  if (status != 0 || !fs::exists(out)) {
    side.note = WIFEXITED(status) && WEXITSTATUS(status) == 124
                    ? "did not finish in " + std::to_string(int(limits.seconds)) + " s"
                    : "failed (exit status " + std::to_string(status) +
                          "; is python3-open3d installed? make bench installs it)";
    return side;
  }
  std::ifstream report(log);
  std::string text((std::istreambuf_iterator<char>(report)), std::istreambuf_iterator<char>());
  const auto at = text.find("\"seconds\":");
  if (at != std::string::npos) side.seconds = std::stod(text.substr(at + 10));
  side.cost = mm::pgo::se_sync_objective(mm::read_g2o({out}));
  return side;
}

SideResult run_ours(const mm::PoseGraph& graph) {
  mm::pgo::PgoOptions options;
  options.robust = mm::pgo::Robust::kNone;
  const mm::pgo::PgoResult r = mm::pgo::optimize_pose_graph(graph, options);
  return {r.seconds, mm::pgo::se_sync_objective(r.graph),
          std::to_string(r.iterations) + " LM + " + std::to_string(r.newton_iterations) +
              " Newton it."};
}

SideResult run_plain_ceres(const mm::PoseGraph& graph) {
  const mm::bench::PlainCeresResult r = mm::bench::solve_like_pose_graph_3d(graph);
  return {r.seconds, mm::pgo::se_sync_objective(r.graph),
          std::to_string(r.iterations) + " LM it." + (r.converged ? "" : ", not converged")};
}

void print_side(const char* label, const SideResult& side, const SideResult& ours,
                std::optional<double> optimum) {
  std::printf("  %-22s", label);
  if (side.seconds) {
    std::printf(" %9.2f", *side.seconds);
  } else {
    std::printf(" %9s", "-");
  }
  if (side.cost) {
    std::printf(" %14.6g", *side.cost);
    if (optimum) {
      std::printf(" %+9.3f%%", 100 * (*side.cost - *optimum) / *optimum);
    } else {
      std::printf(" %10s", "-");
    }
    std::printf(" %11.4f", *side.cost / *ours.cost);
  } else {
    std::printf(" %14s %10s %11s", "-", "-", "-");
  }
  if (side.seconds && ours.seconds) {
    std::printf(" %10.2f", *side.seconds / *ours.seconds);
  } else {
    std::printf(" %10s", "-");
  }
  std::printf("   %s\n", side.note.c_str());
  std::fflush(stdout);
}

/// One graph, three sides, one cost function.
void compare_on(const NamedGraph& g, const fs::path& work, const Open3dLimits& limits) {
  const mm::PoseGraph graph = mm::read_g2o(g.files);
  std::optional<double> optimum;
  if (const auto it = kPublishedOptimum.find(g.name); it != kPublishedOptimum.end()) {
    optimum = it->second;
  }
  std::printf("\n%s: %zu poses, %zu edges, f at the file's vertices %.6g\n", g.name.c_str(),
              graph.vertices.size(), graph.edges.size(), mm::pgo::se_sync_objective(graph));
  mm::bench::print_load_before("multimesh");
  const SideResult ours = run_ours(graph);
  mm::bench::print_load_before("Ceres pose_graph_3d");
  const SideResult ceres = run_plain_ceres(graph);
  mm::bench::print_load_before("Open3D");
  const SideResult open3d = run_open3d(graph, work, limits);
  std::printf("  %-22s %9s %14s %10s %11s %10s\n", "side", "seconds", "f (SE-Sync)", "f/f*-1",
              "f/f(ours)", "t/t(ours)");
  print_side("multimesh", ours, ours, optimum);
  print_side("Ceres pose_graph_3d", ceres, ours, optimum);
  print_side("Open3D 0.16 LM", open3d, ours, optimum);
  if (optimum)
    std::printf("  %-22s %9s %14.6g   (published, SE-Sync's certificate)\n", "f*", "", *optimum);
}

void optimum_table(const std::vector<NamedGraph>& graphs, const Open3dLimits& limits) {
  const char* omp = std::getenv("OMP_NUM_THREADS");
  const char* blas = std::getenv("OPENBLAS_NUM_THREADS");
  std::printf(
      "\n== Pose-graph optimisation side by side: time and final SE-Sync objective f (no 1/2, "
      "weights from each edge's information) of each side's poses, evaluated by one function ==\n"
      "threads: multimesh 1 (Ceres), Ceres pose_graph_3d 1, Open3D OMP_NUM_THREADS=%s, "
      "OPENBLAS_NUM_THREADS=%s; Open3D capped at %d s and %.1f GB\n",
      omp ? omp : "(unset: all cores)", blas ? blas : "(unset: all cores)", int(limits.seconds),
      limits.max_gb);
  const fs::path work = fs::temp_directory_path() / ("bench_pgo_" + std::to_string(::getpid()));
  fs::create_directories(work);
  for (const NamedGraph& g : graphs) compare_on(g, work, limits);
  fs::remove_all(work);
  mm::bench::print_idle_verdict();
}

void print_load(const char* when) {
  std::printf("load average %s: %.2f\n", when, mm::bench::one_minute_load());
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

void append(std::vector<NamedGraph>& to, std::vector<NamedGraph> more) {
  to.insert(to.end(), more.begin(), more.end());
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
  const fs::path pose_graphs = fs::path(MM_SHARED_DIR) / "data/pose_graphs";
  std::vector<fs::path> dirs;
  bool optimum = true, sweep = true;
  Open3dLimits limits;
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
    else if (arg == "--open3d-seconds" && i + 1 < argc)
      limits.seconds = std::stod(argv[++i]);
    else if (arg == "--open3d-max-gb" && i + 1 < argc)
      limits.max_gb = std::stod(argv[++i]);
    else if (arg == "--fractions" && i + 1 < argc)
      fractions = parse_list(argv[++i]);
    else if (arg == "--inlier-probabilities" && i + 1 < argc)
      probabilities = parse_list(argv[++i]);
    else if (arg == "--seed" && i + 1 < argc)
      seed = static_cast<std::uint32_t>(std::stoul(argv[++i]));
    else
      dirs.push_back(arg);
  }
  std::vector<NamedGraph> graphs;
  if (dirs.empty()) {
    graphs = graphs_in(pose_graphs / "se_sync", "se_sync");
    for (const char* set : kMultiRobotSets) {
      const fs::path dir = pose_graphs / "multi_robot" / set;
      if (fs::exists(dir)) append(graphs, graphs_in(dir, set));
    }
  } else {
    for (const fs::path& dir : dirs) append(graphs, graphs_in(dir, dir.filename().string()));
  }
  mm::Progress::set_enabled(false);
  if (optimum) optimum_table(graphs, limits);
  if (sweep && !graphs.empty()) {
    outlier_sweep(dirs.empty() ? pose_graphs / "se_sync" : dirs.front(), fractions, seed,
                  probabilities);
  }
  return 0;
}
