// Tests of the one check of every option (pipeline/config.h: check_config and the ranges of
// visit_config): each key's out-of-range value is rejected before any work starts, naming the
// key and where the value came from, whether it came from a file, --set or a default.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <string>
#include <utility>

#include "multimesh/data/error.h"
#include "multimesh/pipeline/config.h"
#include "temp_dir.h"

using namespace mm;
using namespace mm::pipeline;

namespace {

/// A value outside each key's allowed range (or not of its kind). Every key must be here: a new
/// key without a stated bad value fails AllKeysHaveABadValueHere.
const std::map<std::string, std::string>& bad_values() {
  static const std::map<std::string, std::string> values = {
      {"frontend.odometry", "ground_truth"},
      {"frontend.loop_closures", "yes"},
      {"frontend.tracking_max_width", "15"},
      {"frontend.tracking_photometric", "2"},
      {"frontend.tracking_photometric_all_directions", "perhaps"},
      {"frontend.tracking_colour_test", "maybe"},
      {"frontend.tracking_model", "2"},
      {"frontend.tracking_model_voxel", "0"},
      {"frontend.keyframe_interval", "0"},
      {"frontend.keyframe_features", "3"},
      {"frontend.loop_candidates", "0"},
      {"frontend.loop_min_inliers", "2"},
      {"frontend.loop_min_time_gap", "-1"},
      {"fusion.voxel_size", "0"},
      {"fusion.truncation", "-1"},
      {"fusion.max_weight", "0"},
      {"fusion.min_depth", "-0.1"},
      {"fusion.max_depth", "0"},
      {"fusion.weighting", "inverse-square"},
      {"fusion.distance", "euclidean"},
      {"fusion.grazing_weight", "maybe"},
      {"fusion.carve_free_space", "2"},
      {"fusion.integrate_color", "yes please"},
      {"fusion.bound_behind_band", "[1]"},
      {"fusion.min_behind_band_voxels", "-1"},
      {"fusion.block_search_stride", "17"},
      {"fusion.pixel_step", "9"},
      {"fusion.every", "0"},
      {"fusion.max_frames", "-1"},
      {"fusion.min_weight", "-1"},
      {"fusion.submap_length", "-2"},
      {"keyframes.stride", "-1"},
      {"keyframes.min_translation", "0"},
      {"keyframes.min_rotation", "0"},
      {"pose_graph.odometry_translation_sigma", "0"},
      {"pose_graph.odometry_translation_sigma_per_sqrt_m", "-1"},
      {"pose_graph.odometry_rotation_sigma", "0"},
      {"pose_graph.odometry_rotation_sigma_per_sqrt_m", "-1"},
      {"pose_graph.loop_translation_sigma", "0"},
      {"pose_graph.loop_rotation_sigma", "0"},
      {"closure_refinement.enabled", "on-ish"},
      {"closure_refinement.min_overlap", "1"},
      {"closure_refinement.min_conditioning", "-1"},
      {"closure_refinement.max_translation_change", "0"},
      {"closure_refinement.max_rotation_change_deg", "0"},
      {"closure_refinement.mean_change_confidence", "1"},
      {"closure_refinement.sample_size", "0"},
      {"closure_refinement.icp_max_width", "15"},
      {"closure_refinement.icp_max_iterations", "0"},
      {"closure_refinement.icp_final_gate", "0"},
      {"robust_init.max_rotation_deg", "0"},
      {"robust_init.max_translation_fraction", "0"},
      {"robust_init.min_inliers", "0"},
      {"pgo.robust", "huber"},
      {"pgo.init", "random"},
      {"pgo.inlier_probability", "1"},
      {"pgo.gnc_mu_factor", "1"},
      {"pgo.gnc_max_iterations", "0"},
      {"pgo.gnc_relative_cost_tolerance", "0"},
      {"pgo.gnc_weight_tolerance", "0"},
      {"pgo.max_iterations", "0"},
      {"pgo.max_iterations_per_gnc_step", "0"},
      {"deformation.node_grid", "0"},
      {"deformation.k", "33"},
      {"deformation.node_rotations", "sometimes"},
      {"deformation.anchor_weight", "0"},
      {"deformation.rigidity_weight", "0"},
      {"deformation.observation_weight", "0"},
      {"submap_registration.enabled", "sometimes"},
      {"submap_registration.rounds", "0"},
      {"submap_registration.cell", "-0.01"},
      {"submap_registration.min_view_overlap", "1"},
      {"submap_registration.pairs_per_keyframe", "0"},
      {"submap_registration.min_overlap", "0"},
      {"submap_registration.min_conditioning", "-1"},
      {"submap_registration.max_translation_change", "0"},
      {"submap_registration.max_rotation_change_deg", "0"},
      {"submap_registration.max_free_space_violation", "0"},
      {"submap_registration.icp_initial_gate", "0"},
      {"submap_registration.icp_final_gate", "0"},
      {"submap_registration.icp_max_iterations", "0"},
      {"deformation.min_depth", "0"},
      {"deformation.max_depth", "0"},
      {"deformation.visibility_downsample", "0"},
      {"deformation.max_iterations", "0"},
      {"merge.voxel_size", "-1"},
      {"merge.view_every", "0"},
      {"merge.before_voxel_size", "-1"},
      {"render.enabled", "2"},
      {"render.stats_every", "0"},
      {"render.images_per_robot", "-1"},
      {"render.overview_width", "15"},
      {"render.overview_height", "8"},
      {"render.overview_views", "-1"},
      {"output.ply", "ply"},
      {"output.obj", "obj"},
      {"output.robot_meshes", "yes please"},
      {"output.keep_stages", "always"},
      {"evaluation.groundtruth_fusion", "perhaps"},
      {"evaluation.completeness_threshold", "0"},
      {"evaluation.sample_spacing", "0"},
      {"evaluation.samples", "0"},
      {"reintegrate", "x"},
      {"threads", "-1"},
  };
  return values;
}

TEST(ConfigCheck, AllKeysHaveABadValueHere) {
  std::set<std::string> listed;
  for (const auto& [key, value] : bad_values()) listed.insert(key);
  for (const std::string& key : config_keys()) EXPECT_TRUE(listed.count(key)) << key;
  EXPECT_EQ(listed.size(), config_keys().size());
}

TEST(ConfigCheck, EveryKeyRejectsItsBadValueFromSetNamingTheKeyAndSource) {
  for (const auto& [key, value] : bad_values()) {
    PipelineConfig config;
    try {
      set_config_value(config, key, value, "--set");
      check_config(config, "command line");
      ADD_FAILURE() << key << " accepted " << value;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(key), std::string::npos) << what;
      EXPECT_NE(what.find("--set"), std::string::npos) << what;
    }
  }
}

TEST(ConfigCheck, EveryKeyRejectsItsBadValueFromAFileNamingTheLine) {
  const test::TempDir dir("config_check_file");
  for (const auto& [key, value] : bad_values()) {
    // "a.b" as "a:\n  b: value" on line 2; a top-level key on line 1.
    const auto dot = key.find('.');
    const std::string text =
        dot == std::string::npos
            ? key + ": " + value + "\n"
            : key.substr(0, dot) + ":\n  " + key.substr(dot + 1) + ": " + value + "\n";
    std::ofstream(dir / "c.yaml") << text;
    try {
      load_config(dir / "c.yaml");
      ADD_FAILURE() << key << " accepted " << value;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(key), std::string::npos) << what;
      const std::string line = dot == std::string::npos ? ":1" : ":2";
      EXPECT_NE(what.find("c.yaml" + line), std::string::npos) << what;
    }
  }
}

TEST(ConfigCheck, DefaultsOfTheStageLibrariesAreCheckedToo) {
  // A value that no file or flag set (here: changed in code, as a library default might be) is
  // still checked, and the message says it is a built-in default.
  PipelineConfig config;
  config.deformation.rigidity_weight = 0;
  try {
    check_config(config, "config");
    FAIL() << "rigidity_weight 0 accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("deformation.rigidity_weight (built-in default)"),
              std::string::npos)
        << e.what();
  }
}

TEST(ConfigCheck, KeysThatConstrainEachOtherNameBothAndWhereTheyCameFrom) {
  const test::TempDir dir("config_check_pairs");
  std::ofstream(dir / "c.yaml") << "fusion:\n  voxel_size: 0.05\n";
  PipelineConfig config;
  try {
    config = load_config(dir / "c.yaml");  // truncation 0.04 (default) <= voxel 0.05
    FAIL() << "truncation below the voxel size accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("fusion.truncation (0.04, built-in default)"), std::string::npos) << what;
    EXPECT_NE(what.find("fusion.voxel_size (0.05, from "), std::string::npos) << what;
    EXPECT_NE(what.find("c.yaml:2"), std::string::npos) << what;
  }
  // Equal is rejected too, as the TSDF itself requires truncation > voxel size.
  PipelineConfig equal;
  set_config_value(equal, "fusion.truncation", "0.01", "--truncation");
  EXPECT_THROW(check_config(equal, "command line"), InputError);
}

#ifdef MM_MULTIMESH_BIN
/// The command's exit code and what it printed on stderr.
std::pair<int, std::string> run_command(const std::string& arguments, const test::TempDir& dir) {
  const std::string command = std::string(MM_MULTIMESH_BIN) + " " + arguments + " 2> " +
                              (dir / "stderr.txt").string() + " > /dev/null";
  const int status = std::system(command.c_str());
  std::ifstream in(dir / "stderr.txt");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, text};
}

TEST(ConfigCheck, TheExecutableExitsWithCode2NamingTheKeyBeforeAnyWork) {
  // The dataset does not exist: a run that got past the option check would fail on it instead,
  // with another message, so the key in the message shows the check came first.
  // One key in six through the executable (each start loads every library: about 0.1 s idle); the
  // in-process tests above cover every key, and the executable's path is the same for all.
  const test::TempDir dir("config_check_exit");
  std::size_t i = 0;
  for (const auto& [key, value] : bad_values()) {
    if (i++ % 6 != 0) continue;
    const auto [code, text] = run_command("run /nonexistent/dataset -o " + (dir / "out").string() +
                                              " --set '" + key + "=" + value + "'",
                                          dir);
    EXPECT_EQ(code, 2) << key << ": " << text;
    EXPECT_NE(text.find(key), std::string::npos) << text;
    EXPECT_FALSE(std::filesystem::exists(dir / "out")) << key;
  }
  const auto [code, text] = run_command("map /nonexistent -o x --voxel 0.05 --trunc 0.05", dir);
  EXPECT_EQ(code, 2) << text;
  EXPECT_NE(text.find("fusion.truncation"), std::string::npos) << text;
  EXPECT_NE(text.find("--trunc"), std::string::npos) << text;
}
#endif

TEST(ConfigCheck, ValuesAtTheRangeEdgesAreAccepted) {
  PipelineConfig config;
  set_config_value(config, "fusion.block_search_stride", "16");
  set_config_value(config, "deformation.k", "32");
  set_config_value(config, "fusion.max_frames", "0");
  set_config_value(config, "threads", "0");
  EXPECT_NO_THROW(check_config(config, "command line"));
}

}  // namespace
