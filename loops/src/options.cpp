// The loop detector's option checks: every range, named as the user wrote it. A file of its own
// so that the config reader (and its fuzz harness) checks them without the detector's code.

#include <cmath>
#include <string>

#include "multimesh/data/error.h"
#include "multimesh/loops/detect.h"
#include "multimesh/loops/keyframes.h"

namespace mm::loops {

void KeyframeOptions::check() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw InputError(std::string("keyframe option ") + what);
  };
  require(interval_s >= 0 && std::isfinite(interval_s), "interval_s must be >= 0");
  require(min_translation_m >= 0, "min_translation_m must be >= 0");
  require(min_rotation_deg >= 0, "min_rotation_deg must be >= 0");
  require(max_features >= 10, "max_features must be >= 10");
  require(min_depth_m > 0 && max_depth_m > min_depth_m,
          "min_depth_m and max_depth_m must satisfy 0 < min_depth_m < max_depth_m");
}

void LoopOptions::check() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw InputError(std::string("loop detection option ") + what);
  };
  require(vocabulary_branching >= 2, "vocabulary_branching must be >= 2");
  require(vocabulary_levels >= 1 && vocabulary_levels <= 4, "vocabulary_levels must be in [1, 4]");
  require(vocabulary_training_descriptors >= 100, "vocabulary_training_descriptors must be >= 100");
  require(candidates_per_keyframe >= 1, "candidates_per_keyframe must be >= 1");
  require(min_time_gap_s >= 0, "min_time_gap_s must be >= 0");
  require(max_descriptor_distance > 0 && max_descriptor_distance <= 256,
          "max_descriptor_distance must be in (0, 256]");
  require(ratio > 0 && ratio <= 1, "ratio must be in (0, 1]");
  require(ransac_iterations >= 1, "ransac_iterations must be >= 1");
  require(ransac_inlier_distance_m > 0, "ransac_inlier_distance_m must be > 0");
  require(min_inliers >= 3, "min_inliers must be >= 3");
  require(min_overlap >= 0 && min_overlap <= 1, "min_overlap must be in [0, 1]");
  require(max_rms_m > 0, "max_rms_m must be > 0");
  require(min_conditioning >= 0, "min_conditioning must be >= 0");
  require(max_icp_correction_m > 0, "max_icp_correction_m must be > 0");
  require(max_icp_correction_deg > 0, "max_icp_correction_deg must be > 0");
  require(max_free_space_violation >= 0 && max_free_space_violation <= 1,
          "max_free_space_violation must be in [0, 1]");
  require(icp.max_iterations >= 1 && icp.final_gate > 0 && icp.initial_gate >= icp.final_gate,
          "icp needs max_iterations >= 1 and initial_gate >= final_gate > 0");
}

}  // namespace mm::loops
