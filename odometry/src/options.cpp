// OdometryOptions::check: every option's range, named as the user wrote it.

#include <string>

#include "multimesh/data/error.h"
#include "multimesh/odometry/odometry.h"

namespace mm::odometry {
namespace {

void require(bool ok, const char* option, const std::string& what) {
  if (!ok) throw InputError(std::string("odometry option ") + option + ": " + what);
}

}  // namespace

void OdometryOptions::check() const {
  require(max_width >= 8, "max_width", "must be at least 8 pixels");
  require(colour_test_frames >= 1, "colour_test_frames", "must be at least 1");
  require(colour_test_chi2 > 0, "colour_test_chi2", "must be positive");
  require(!iterations.empty() && iterations.size() <= 6, "iterations",
          "give 1 to 6 pyramid levels (steps per level, coarsest first)");
  for (int steps : iterations) require(steps >= 1, "iterations", "each level needs >= 1 step");
  require(convergence > 0, "convergence", "must be positive");
  require(step_noise_chi2 >= 0, "step_noise_chi2", "must not be negative");
  require(min_depth > 0 && max_depth > min_depth, "min_depth/max_depth",
          "need 0 < min_depth < max_depth");
  require(max_pair_distance > 0, "max_pair_distance", "must be positive");
  require(max_normal_angle_deg > 0 && max_normal_angle_deg <= 90, "max_normal_angle_deg",
          "must be in (0, 90]");
  require(depth_noise_exponent >= 0 && depth_noise_exponent <= 3, "depth_noise_exponent",
          "must be in [0, 3]");
  require(degenerate_conditioning >= 0 && degenerate_conditioning < 1, "degenerate_conditioning",
          "must be in [0, 1)");
  require(tukey_scales > 0, "tukey_scales", "must be positive");
  require(photometric_weight >= 0, "photometric_weight", "must not be negative");
  require(keyframe_min_overlap > 0 && keyframe_min_overlap <= 1, "keyframe_min_overlap",
          "must be in (0, 1]");
  require(keyframe_max_distance > 0, "keyframe_max_distance", "must be positive");
  require(keyframe_max_angle_deg > 0, "keyframe_max_angle_deg", "must be positive");
  require(min_valid_fraction >= 0 && min_valid_fraction < 1, "min_valid_fraction",
          "must be in [0, 1)");
  require(min_inlier_fraction >= 0 && min_inlier_fraction < keyframe_min_overlap,
          "min_inlier_fraction", "must be in [0, keyframe_min_overlap)");
  require(residual_factor > 1, "residual_factor", "must be above 1");
  require(residual_history >= 5, "residual_history", "must be at least 5 frames");
  require(residual_floor_m >= 0, "residual_floor_m", "must not be negative");
  require(max_speed > 0, "max_speed", "must be positive");
  require(max_angular_speed_deg > 0, "max_angular_speed_deg", "must be positive");
  require(bridge_max_gap_s >= 0, "bridge_max_gap_s", "must not be negative");
}

}  // namespace mm::odometry
