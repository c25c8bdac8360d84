// `multimesh eval-traj ESTIMATE GROUND_TRUTH [ESTIMATE GROUND_TRUTH ...]`: ATE and RPE of TUM
// trajectories, per robot (one pair of files each) and overall in the shared frame. Each estimate
// pose is paired with the ground truth interpolated at its stamp (pgo::pair_with_ground_truth).

#include <spdlog/spdlog.h>

#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/pgo/trajectory_metrics.h"

namespace mm::app {
namespace {

struct EvalCommand {
  std::vector<std::string> files;
  std::string json;
  pgo::TrajectoryMetricsOptions options;
};

nlohmann::json errors_json(const pgo::TrajectoryErrors& e) {
  return {{"pairs", e.pairs},
          {"ate_rmse", e.ate_rmse},
          {"ate_mean", e.ate_mean},
          {"ate_rmse_unaligned", e.ate_rmse_unaligned},
          {"ate_max", e.ate_max},
          {"rpe_translation_rmse", e.rpe_translation_rmse},
          {"rpe_rotation_rmse_deg", e.rpe_rotation_rmse_deg}};
}

void print(const std::string& name, const pgo::TrajectoryErrors& e) {
  spdlog::info(
      "{}: {} poses; ATE RMSE {:.4f} m aligned, {:.4f} m unaligned (max {:.4f} m); RPE {:.4f} m, "
      "{:.3f} deg",
      name, e.pairs, e.ate_rmse, e.ate_rmse_unaligned, e.ate_max, e.rpe_translation_rmse,
      e.rpe_rotation_rmse_deg);
}

void run(const EvalCommand& c) {
  if (c.files.size() % 2 != 0) {
    throw InputError("eval-traj: give files in pairs ESTIMATE GROUND_TRUTH (got " +
                     std::to_string(c.files.size()) + " files)");
  }
  std::vector<Trajectory> estimates, truths;
  for (std::size_t k = 0; k < c.files.size(); k += 2) {
    estimates.push_back(read_tum_trajectory(c.files[k]));
    truths.push_back(read_tum_trajectory(c.files[k + 1]));
  }
  pgo::MultiTrajectoryErrors errors;
  try {
    errors = pgo::evaluate_trajectories(estimates, truths, c.options);
  } catch (const InputError& e) {
    throw InputError(c.files.front() + ": " + e.what());
  }
  nlohmann::json out;
  out["per_robot"] = nlohmann::json::array();
  for (std::size_t r = 0; r < errors.per_robot.size(); ++r) {
    print(c.files[2 * r], errors.per_robot[r]);
    nlohmann::json j = errors_json(errors.per_robot[r]);
    j["estimate"] = c.files[2 * r];
    j["ground_truth"] = c.files[2 * r + 1];
    out["per_robot"].push_back(j);
  }
  if (errors.per_robot.size() > 1) print("overall", errors.overall);
  out["overall"] = errors_json(errors.overall);
  if (!c.json.empty()) write_text_file_atomically(c.json, out.dump(2) + "\n");
}

}  // namespace

void add_eval_traj_command(CLI::App& app, int& exit_code) {
  auto c = std::make_shared<EvalCommand>();
  CLI::App* cmd = app.add_subcommand(
      "eval-traj",
      "Trajectory errors (TUM files): ATE after SE(3) alignment and in the given frame, and RPE, "
      "per robot and overall");
  cmd->add_option("FILES", c->files, "ESTIMATE GROUND_TRUTH [ESTIMATE GROUND_TRUTH ...]")
      ->required();
  cmd->add_option("--json", c->json, "Write the figures as JSON");
  cmd->add_option("--rpe-delta", c->options.rpe_delta, "RPE over this many consecutive poses")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->callback([c, &exit_code] {
    run(*c);
    exit_code = 0;
  });
}

}  // namespace mm::app
