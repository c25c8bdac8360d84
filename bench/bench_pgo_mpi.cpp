// The back end over MPI ranks against the single process, its anchor: `mpirun -n R bench_pgo_mpi`
// on every shared multi-robot set (../shared/data/pose_graphs/multi_robot, 2 to 49 robots) with a
// fraction of random inter-robot outlier closures added (30 % by default), one file per robot.
// Per set: the single process's seconds, cost and rejected closures (robust_initialize, then
// optimize_pose_graph, on rank 0 while the others wait); the ranks' seconds, sweeps and bytes
// sent by all ranks together; whether the inliers are the same (or +kept -rejected closures that
// the single process did not keep or reject); the relative differences of the cost and of the
// truncated least-squares objective (the cost plus c^2 per rejected closure, what GNC minimises);
// and the ratio of the seconds.
//
// usage: mpirun -n R bench_pgo_mpi [--fraction F] [--seed N] [--mode distributed|gather] [SET...]

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "machine_load.h"
#include "multimesh/data/io.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/mpi/mpi_exchange.h"
#include "multimesh/pgo/distributed.h"
#include "multimesh/pgo/gnc.h"
#include "multimesh/pgo/outliers.h"

namespace fs = std::filesystem;

namespace {

std::vector<fs::path> sets_under(const fs::path& root) {
  std::vector<fs::path> sets;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (entry.path().extension() == ".g2o" &&
        std::find(sets.begin(), sets.end(), entry.path().parent_path()) == sets.end())
      sets.push_back(entry.path().parent_path());
  }
  std::sort(sets.begin(), sets.end());
  return sets;
}

// Rank 0 writes the set with outliers, one file per robot; every rank gets the names.
std::vector<fs::path> spoiled_files(mm::Exchange& ranks, const fs::path& set, const fs::path& out,
                                    double fraction, std::uint32_t seed) {
  std::string names;
  if (ranks.rank() == 0) {
    std::vector<fs::path> inputs;
    for (const auto& entry : fs::directory_iterator(set)) {
      if (entry.path().extension() == ".g2o" && entry.path().stem() != "fullGraph")
        inputs.push_back(entry.path());
    }
    std::sort(inputs.begin(), inputs.end());
    mm::pgo::OutlierOptions outliers;
    outliers.fraction = fraction;
    outliers.seed = seed;
    outliers.inter_robot_only = true;
    fs::remove_all(out);
    fs::create_directories(out);
    const mm::PoseGraph graph = mm::pgo::add_random_outliers(mm::read_g2o(inputs), outliers);
    for (const fs::path& file : mm::write_g2o_per_robot(out, graph)) names += file.string() + "\n";
  }
  std::istringstream lines(ranks.broadcast(names));
  std::vector<fs::path> files;
  for (std::string line; std::getline(lines, line);) files.push_back(line);
  return files;
}

std::uint64_t bytes_sent(const mm::Exchange& ranks) {
  std::uint64_t sent = 0;
  for (const auto& [stage, t] : ranks.traffic()) sent += t.sent;
  return sent;
}

}  // namespace

int main(int argc, char** argv) {
  mm::MpiExchange ranks;
  double fraction = 0.3;
  std::uint32_t seed = 1;
  mm::pgo::DistributedOptions options;
  std::vector<fs::path> sets;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--fraction" && i + 1 < argc) {
      fraction = std::stod(argv[++i]);
    } else if (arg == "--seed" && i + 1 < argc) {
      seed = static_cast<std::uint32_t>(std::stoul(argv[++i]));
    } else if (arg == "--mode" && i + 1 < argc) {
      options.mode = std::string(argv[++i]) == "gather" ? mm::pgo::DistributedMode::kGather
                                                        : mm::pgo::DistributedMode::kDistributed;
    } else {
      sets.push_back(arg);
    }
  }
  if (sets.empty()) sets = sets_under(fs::path(MM_SHARED_DIR) / "data/pose_graphs/multi_robot");
  spdlog::set_level(spdlog::level::err);
  const fs::path scratch = fs::temp_directory_path() / "bench_pgo_mpi";
  if (ranks.rank() == 0) {
    mm::bench::print_load_before("the sets");
    std::printf("%d ranks, %s mode, %.0f %% inter-robot outliers (seed %u)\n", ranks.size(),
                options.mode == mm::pgo::DistributedMode::kGather ? "gather" : "distributed",
                100 * fraction, seed);
    std::printf("%-28s %6s %9s %8s | %8s %7s %11s %8s %10s %10s | %6s\n", "set", "robots",
                "single s", "rejected", "ranks s", "sweeps", "bytes sent", "same", "cost diff",
                "TLS diff", "ratio");
  }
  for (const fs::path& set : sets) {
    const std::vector<fs::path> files = spoiled_files(ranks, set, scratch, fraction, seed);
    const auto mine = mm::pgo::files_of_rank(files.size(), ranks.rank(), ranks.size());
    const std::uint64_t before = bytes_sent(ranks);
    ranks.all_gather("");
    const mm::Stopwatch over_ranks;
    const mm::pgo::DistributedResult r =
        mm::pgo::optimize_distributed(mm::read_g2o_share(files, mine), ranks, options);
    const double ranks_seconds = over_ranks.seconds();
    std::uint64_t sent = 0;
    for (const std::string& bytes : ranks.all_gather(std::to_string(bytes_sent(ranks) - before))) {
      sent += std::stoull(bytes);
    }
    if (ranks.rank() == 0) {
      const mm::Stopwatch single;
      const mm::PoseGraph graph = mm::read_g2o(files);
      const mm::pgo::RobustInitResult init = mm::pgo::robust_initialize(graph);
      mm::pgo::PgoOptions pgo;
      pgo.initialization_weights = init.edge_weights;
      const mm::pgo::PgoResult expected = mm::pgo::optimize_pose_graph(init.graph, pgo);
      const double single_seconds = single.seconds();
      const std::string name = fs::relative(set, set.parent_path().parent_path()).string();
      int kept_only_here = 0, rejected_only_here = 0;  // against the single process
      for (std::size_t e = 0; e < expected.inlier.size() && e < r.pgo.inlier.size(); ++e) {
        kept_only_here += r.pgo.inlier[e] && !expected.inlier[e];
        rejected_only_here += !r.pgo.inlier[e] && expected.inlier[e];
      }
      const double c2 = mm::pgo::chi_square_quantile(pgo.inlier_probability, 6);
      const double tls_single = expected.cost + c2 * expected.outliers;
      const double tls_ranks = r.pgo.cost + c2 * r.pgo.outliers;
      char same[32];
      std::snprintf(same, sizeof same, "+%d -%d", kept_only_here, rejected_only_here);
      std::printf("%-28s %6zu %9.3f %8d | %8.3f %7d %11llu %8s %10.2e %10.2e | %6.2f\n",
                  name.c_str(), files.size(), single_seconds, expected.outliers, ranks_seconds,
                  r.sweeps, static_cast<unsigned long long>(sent),
                  r.pgo.inlier == expected.inlier ? "yes" : same,
                  (r.pgo.cost - expected.cost) / expected.cost,
                  (tls_ranks - tls_single) / tls_single, ranks_seconds / single_seconds);
      std::fflush(stdout);
    }
    ranks.all_gather("");
  }
  if (ranks.rank() == 0) {
    fs::remove_all(scratch);
    mm::bench::print_idle_verdict();
  }
  return 0;
}
