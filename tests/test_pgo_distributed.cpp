// The back end over MPI ranks (pgo/distributed.h), which CTest runs under `mpirun -n 1`, `-n 2` and
// `-n 3`: both modes against the single-process back end (robust_initialize, then
// optimize_pose_graph) on the shared multi-robot sets with 30 % inter-robot outliers added, one
// file per robot. Every rank runs every test, in the same order, as the collectives need.
//
// What is asserted, from what the modes promise:
//  - gather: rank 0 runs the single-process back end on the same graph, so every pose is equal
//    bit for bit, and so are the inliers;
//  - distributed: the same inliers, the cost within 1e-6 relative (the descent stops when a sweep
//    lowers it by less than 1e-13 relative) or lower (see below), poses then within 1e-4 m.

#include <gtest/gtest.h>

#include <optional>
#include <set>
#include <sstream>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/mpi/mpi_exchange.h"
#include "multimesh/pgo/distributed.h"
#include "multimesh/pgo/outliers.h"
#include "shared_data.h"
#include "temp_dir.h"

namespace {

mm::MpiExchange* ranks = nullptr;

// Rank 0 writes the files of one set (with outliers) into a folder of its own; every rank gets
// their names.
class SpoiledSet {
 public:
  SpoiledSet(const std::filesystem::path& set, double outlier_fraction) {
    std::string names;
    if (ranks->rank() == 0) {
      folder_.emplace("pgo_distributed");
      std::vector<std::filesystem::path> inputs;
      for (const auto& entry : std::filesystem::directory_iterator(set)) {
        // fullGraph.g2o repeats every robot's file in one.
        if (entry.path().extension() == ".g2o" && entry.path().stem() != "fullGraph")
          inputs.push_back(entry.path());
      }
      std::sort(inputs.begin(), inputs.end());
      mm::pgo::OutlierOptions outliers;
      outliers.fraction = outlier_fraction;
      outliers.inter_robot_only = true;
      const mm::PoseGraph graph = mm::pgo::add_random_outliers(mm::read_g2o(inputs), outliers);
      for (const auto& file : mm::write_g2o_per_robot(folder_->path(), graph))
        names += file.string() + "\n";
    }
    std::istringstream lines(ranks->broadcast(names));
    for (std::string line; std::getline(lines, line);) files_.push_back(line);
  }
  /// Rank 0 removes the folder once every rank is done with it.
  ~SpoiledSet() { ranks->all_gather(""); }
  const std::vector<std::filesystem::path>& files() const { return files_; }

 private:
  std::optional<mm::test::TempDir> folder_;
  std::vector<std::filesystem::path> files_;
};

mm::pgo::PgoResult single_process(const std::vector<std::filesystem::path>& files) {
  mm::PoseGraph graph = mm::read_g2o(files);
  const mm::pgo::RobustInitResult init = mm::pgo::robust_initialize(graph);
  mm::pgo::PgoOptions options;
  options.initialization_weights = init.edge_weights;
  return mm::pgo::optimize_pose_graph(init.graph, options);
}

mm::pgo::DistributedResult over_ranks(const std::vector<std::filesystem::path>& files,
                                      mm::pgo::DistributedMode mode) {
  mm::pgo::DistributedOptions options;
  options.mode = mode;
  const auto mine = mm::pgo::files_of_rank(files.size(), ranks->rank(), ranks->size());
  return mm::pgo::optimize_distributed(mm::read_g2o_share(files, mine), *ranks, options);
}

const char* const kSets[] = {"example_2robots", "example_4robots", "example_9robots",
                             "pcm_spoiled/example_4robots", "blocks_world/9robots"};

TEST(DistributedPgo, GatherModeIsTheSingleProcessBackEndBitForBit) {
  MM_REQUIRE_SHARED("pose_graphs/multi_robot");
  for (const char* name : kSets) {
    const SpoiledSet set(mm_shared_path / name, 0.3);
    const mm::pgo::DistributedResult r = over_ranks(set.files(), mm::pgo::DistributedMode::kGather);
    if (ranks->rank() != 0) continue;
    const mm::pgo::PgoResult expected = single_process(set.files());
    ASSERT_EQ(r.pgo.graph.vertices.size(), expected.graph.vertices.size()) << name;
    for (const auto& [key, pose] : expected.graph.vertices) {
      EXPECT_EQ(r.pgo.graph.vertices.at(key).matrix(), pose.matrix()) << name << " " << key;
    }
    EXPECT_EQ(r.pgo.inlier, expected.inlier) << name;
    EXPECT_EQ(r.pgo.cost, expected.cost) << name;
  }
}

TEST(DistributedPgo, DistributedModeReachesTheSingleProcessOptimumAndInliers) {
  MM_REQUIRE_SHARED("pose_graphs/multi_robot");
  for (const char* name : kSets) {
    const SpoiledSet set(mm_shared_path / name, 0.3);
    const mm::pgo::DistributedResult r =
        over_ranks(set.files(), mm::pgo::DistributedMode::kDistributed);
    if (ranks->rank() != 0) continue;
    const mm::pgo::PgoResult expected = single_process(set.files());
    EXPECT_EQ(r.pgo.inlier, expected.inlier) << name;
    // Never worse than the single process. These sets' closures carry identity information (1 m,
    // 1 rad), under which most random closures pass the TLS test and the cost has many local
    // minima; from the same relaxation, block-coordinate descent and Levenberg-Marquardt on the
    // whole can settle in different ones (example_4robots on 3 ranks: 1.3 % lower, same inliers).
    EXPECT_LE(r.pgo.cost / expected.cost, 1.0 + 1e-6) << name;
    if (r.pgo.cost / expected.cost < 1.0 - 1e-6) {
      std::printf("%s: a lower minimum than the single process's: %.9g against %.9g\n", name,
                  r.pgo.cost, expected.cost);
      continue;
    }
    double worst = 0;
    for (const auto& [key, pose] : expected.graph.vertices) {
      worst =
          std::max(worst, (r.pgo.graph.vertices.at(key).translation() - pose.translation()).norm());
    }
    EXPECT_LT(worst, 1e-4) << name << ": worst pose " << worst << " m apart";
  }
}

TEST(DistributedPgo, OnlyPosesAtEdgesBetweenRanksAreSentDuringTheDescent) {
  MM_REQUIRE_SHARED("pose_graphs/multi_robot");
  const SpoiledSet set(mm_shared_path / "example_9robots", 0.3);
  const int before = static_cast<int>(ranks->traffic().count("optimization") > 0
                                          ? ranks->traffic().at("optimization").messages
                                          : 0);
  const std::uint64_t sent_before =
      ranks->traffic().count("optimization") > 0 ? ranks->traffic().at("optimization").sent : 0;
  over_ranks(set.files(), mm::pgo::DistributedMode::kDistributed);
  const mm::Exchange::Traffic& t = ranks->traffic().at("optimization");
  const std::uint64_t sent = t.sent - sent_before;
  const std::uint64_t collectives = t.messages - before;
  if (ranks->size() == 1) {
    EXPECT_EQ(sent, 0u);
    return;
  }
  // This rank's vertices with an edge to another rank's: the only poses it may send. Each
  // collective sends each of them (16 doubles, or 9 for the relaxation's rotation rows) to at
  // most every other rank, or one number (a sum).
  const mm::PoseGraph whole = mm::read_g2o(set.files());
  std::set<char> mine;
  for (std::size_t f : mm::pgo::files_of_rank(set.files().size(), ranks->rank(), ranks->size())) {
    for (const auto& [key, pose] : mm::read_g2o_share(set.files(), {f}).vertices)
      mine.insert(mm::key_robot(key));
  }
  std::set<mm::Key> boundary;
  for (const mm::PoseGraphEdge& e : whole.edges) {
    const bool from = mine.count(mm::key_robot(e.from)) > 0,
               to = mine.count(mm::key_robot(e.to)) > 0;
    if (from && !to) boundary.insert(e.from);
    if (to && !from) boundary.insert(e.to);
  }
  const std::uint64_t others = ranks->size() - 1;
  EXPECT_GT(sent, 0u);
  EXPECT_LE(sent, collectives * others * std::max<std::uint64_t>(boundary.size() * 128, 8));
  EXPECT_LT(boundary.size(), whole.vertices.size());
}

TEST(DistributedPgo, ARobotSplitOverTwoRanksIsRefusedOnEveryRank) {
  // Two files, two ranks: rank 0's file defines a vertex of robot b, whose others are rank 1's.
  if (ranks->size() != 2) GTEST_SKIP() << "needs exactly 2 ranks";
  std::string names;
  std::optional<mm::test::TempDir> folder;
  if (ranks->rank() == 0) {
    folder.emplace("pgo_split_robot");
    mm::PoseGraph a, b;
    a.vertices[mm::make_key('a', 0)] = mm::Pose::Identity();
    a.vertices[mm::make_key('b', 0)] = mm::Pose::Identity();
    b.vertices[mm::make_key('b', 1)] = mm::Pose::Identity();
    mm::write_g2o(folder->path() / "a.g2o", a);
    mm::write_g2o(folder->path() / "b.g2o", b);
    names = (folder->path() / "a.g2o").string() + "\n" + (folder->path() / "b.g2o").string();
  }
  std::istringstream lines(ranks->broadcast(names));
  std::vector<std::filesystem::path> files;
  for (std::string line; std::getline(lines, line);) files.push_back(line);
  try {
    over_ranks(files, mm::pgo::DistributedMode::kDistributed);
    ADD_FAILURE() << "no error";
  } catch (const mm::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("robot b's vertices are in the files of ranks 0 and 1"),
              std::string::npos)
        << e.what();
  }
  ranks->all_gather("");  // rank 0 removes the folder after both have read it
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  mm::MpiExchange exchange;
  ranks = &exchange;
  return RUN_ALL_TESTS();
}
