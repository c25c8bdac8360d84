// `multimesh run` over MPI ranks (run_pipeline with an Exchange), which CTest runs under
// `mpirun -n 1`, `-n 2` and `-n 3`, one thread per rank. The promise is that the ranks' run writes
// what a run of one process writes, byte for byte: every file of OUT but report.json (whose
// seconds are the ranks' and which says how many there were) and odometry_stats.json (whose
// tracking seconds are), and those two equal once their times are left out. Every rank runs
// every test, in the same order, as the collectives need.

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <optional>

#include "multimesh/data/progress.h"
#include "multimesh/mpi/mpi_exchange.h"
#include "multimesh/pipeline/pipeline.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "temp_dir.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

mm::MpiExchange* ranks = nullptr;

std::string bytes_of(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// The report without what depends on the processes: seconds, the output folder, the ranks.
json report_without_times(const fs::path& file) {
  json report = json::parse(bytes_of(file));
  report.erase("seconds");
  report.erase("output");
  report.erase("ranks");
  for (json& robot : report["robots"]) robot.erase("seconds");
  if (report["pose_graph"].contains("loop_detection")) {
    for (const char* stage : {"seconds_vocabulary", "seconds_retrieval", "seconds_verification"})
      report["pose_graph"]["loop_detection"].erase(stage);
  }
  return report;
}

json stats_without_times(const fs::path& file) {
  json stats = json::parse(bytes_of(file));
  for (json& robot : stats["robots"]) robot.erase("seconds");
  return stats;
}

void make_dataset(const fs::path& dir) {
  mm::synth::SynthOptions options;
  options.robots = 3;
  // Slow enough for the images to track at 160 x 120, long enough for the robots to meet.
  options.frames = 90;
  options.scene.laps = 0.6;
  options.camera = {160, 120, 131.25, 131.25, 79.5, 59.5, 5000.0};
  options.seed = 11;
  mm::synth::generate_synthetic_dataset(dir, options);
}

/// Rank 0 makes a small synthetic dataset in a folder of its own and every rank runs the pipeline
/// on it over the ranks; then rank 0 runs it alone and compares every file.
class OverRanks {
 public:
  explicit OverRanks(const mm::pipeline::PipelineConfig& config) {
    std::string dir;
    if (ranks->rank() == 0) {
      folder_.emplace("pipeline_mpi");
      make_dataset(folder_->path() / "data");
      dir = folder_->path().string();
    }
    root_ = ranks->broadcast(dir);
    mm::pipeline::run_pipeline(root_ / "data", root_ / "ranks", config, false, *ranks);
    if (ranks->rank() == 0) {
      mm::pipeline::run_pipeline(root_ / "data", root_ / "one", config);
    }
  }

  /// Rank 0 runs alone first, keeping its stages, which the ranks' run then resumes from.
  OverRanks(mm::pipeline::PipelineConfig config, const std::string& resumed) : resumed_(true) {
    std::string dir;
    config.output.keep_stages = true;
    if (ranks->rank() == 0) {
      folder_.emplace("pipeline_mpi_" + resumed);
      make_dataset(folder_->path() / "data");
      mm::pipeline::run_pipeline(folder_->path() / "data", folder_->path() / "one", config);
      fs::create_directories(folder_->path() / "ranks");
      fs::copy(folder_->path() / "one" / "stages", folder_->path() / "ranks" / "stages",
               fs::copy_options::recursive);
      dir = folder_->path().string();
    }
    root_ = ranks->broadcast(dir);
    mm::pipeline::run_pipeline(root_ / "data", root_ / "ranks", config, true, *ranks);
  }
  /// Rank 0 removes the folder once every rank is done with it.
  ~OverRanks() { ranks->all_gather(""); }

  /// The ranks' output folder (on rank 0).
  fs::path out() const { return root_ / "ranks"; }

  /// On rank 0: the files of the run of one process, each the same in the ranks' run.
  void expect_same_outputs() const {
    if (ranks->rank() != 0) return;
    std::size_t files = 0;
    for (const auto& entry : fs::recursive_directory_iterator(root_ / "one")) {
      if (!entry.is_regular_file()) continue;
      const fs::path relative = fs::relative(entry.path(), root_ / "one");
      if (*relative.begin() == "stages") continue;  // kept for a resumed run: compared below
      const fs::path other = root_ / "ranks" / relative;
      ASSERT_TRUE(fs::exists(other)) << relative;
      ++files;
      if (relative.filename() == "report.json") {
        json one = report_without_times(entry.path()), over_ranks = report_without_times(other);
        if (resumed_) {
          // Every robot's tracking and fusion came from the stored stages, whichever rank owns
          // it, and so did rank 0's reference fusion at true poses.
          EXPECT_EQ(over_ranks["reused_stages"],
                    json({"odometry a", "odometry b", "odometry c", "fusion a", "fusion b",
                          "fusion c", "groundtruth_fusion a+b+c"}));
          one.erase("reused_stages");
          over_ranks.erase("reused_stages");
        }
        EXPECT_EQ(one, over_ranks);
      } else if (relative.filename() == "odometry_stats.json") {
        EXPECT_EQ(stats_without_times(entry.path()), stats_without_times(other));
      } else {
        EXPECT_TRUE(bytes_of(entry.path()) == bytes_of(other)) << relative << " differs";
      }
    }
    EXPECT_GE(files, 6u);  // config, merged map, trajectories, graph, inliers, report at least
    const json report = json::parse(bytes_of(root_ / "ranks" / "report.json"));
    if (ranks->size() == 1) {
      EXPECT_FALSE(report.contains("ranks"));
      return;
    }
    if (resumed_) return;  // nothing was fused to send
    ASSERT_TRUE(report.contains("ranks"));
    EXPECT_EQ(report["ranks"]["count"], ranks->size());
    // Every other rank sent its robots' fusion to rank 0, and rank 0 got exactly those bytes.
    const json& traffic = report["ranks"]["traffic"];
    std::uint64_t sent = 0;
    for (int k = 1; k < ranks->size(); ++k) {
      const std::uint64_t rank_sent = traffic[k]["fusion"]["bytes_sent"];
      EXPECT_GT(rank_sent, 0u) << "rank " << k;
      sent += rank_sent;
    }
    EXPECT_EQ(traffic[0]["fusion"]["bytes_received"].get<std::uint64_t>(), sent);
  }

 private:
  std::optional<mm::test::TempDir> folder_;
  fs::path root_;
  bool resumed_ = false;
};

/// One thread per rank, 2 cm voxels: a small run.
mm::pipeline::PipelineConfig one_thread() {
  mm::pipeline::PipelineConfig config;
  config.threads = 1;
  config.fusion.tsdf.voxel_size = 0.02;
  config.fusion.tsdf.truncation = 0.08;
  return config;
}

// The dataset's odometry refined by the images and its closures: tracking, fusion, the back end,
// deformation, merge, evaluation and renders.
TEST(PipelineOverRanks, WritesWhatOneProcessWrites) {
  OverRanks run(one_thread());
  run.expect_same_outputs();
}

// Odometry and closures from the images alone: every rank's keyframes go to rank 0 for detection.
TEST(PipelineOverRanks, RawRecordingsDetectTheSameClosures) {
  mm::pipeline::PipelineConfig config = one_thread();
  config.frontend.odometry = mm::pipeline::OdometrySource::kRgbd;
  config.frontend.loop_closures = mm::pipeline::ClosureSource::kDetect;
  config.render.enabled = false;
  OverRanks run(config);
  run.expect_same_outputs();
  if (ranks->rank() == 0) {
    // Detection found closures to compare (measured: 3 detected, 2 kept).
    const std::string detected = bytes_of(run.out() / "loop_closures_detected.txt");
    EXPECT_GE(std::count(detected.begin(), detected.end(), '\n'), 2);
    if (ranks->size() > 1) {
      // The ranks met in detection: word counts went to rank 0, keyframes only for candidates.
      const json traffic = json::parse(bytes_of(run.out() / "report.json"))["ranks"]["traffic"];
      for (int k = 1; k < ranks->size(); ++k) {
        EXPECT_GT(traffic[k]["loop_descriptors"]["bytes_sent"].get<std::uint64_t>(), 0u);
        EXPECT_TRUE(traffic[k].contains("loop_verification"));
      }
    }
  }
}

// A run that resumes over the ranks from what a run of one process stored: every stage is taken
// from rank 0's cache, whichever rank owns the robot now, and the outputs are the same.
TEST(PipelineOverRanks, ResumesFromTheStagesOfAnotherNumberOfRanks) {
  OverRanks run(one_thread(), "resumed");
  run.expect_same_outputs();
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  mm::Progress::set_enabled(false);
  mm::MpiExchange exchange;
  ranks = &exchange;
  return RUN_ALL_TESTS();
}
