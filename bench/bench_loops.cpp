// Loop-closure detection benchmark and evaluation (precision and recall of the detected closures): on a dataset with ground
// truth, our detector (bag of words, 3D-3D RANSAC, point-to-plane ICP) beside a plain baseline in
// the same run on the same keyframes and the same candidate pairs: OpenCV's brute-force ORB
// matching (ratio 0.8) and cv::solvePnPRansac, without ICP (Kimera-Multi's own recipe is not
// runnable here). Prints, for both: seconds per keyframe, candidates, verified closures,
// precision per robot pair (a closure is correct within 5 cm and 3 degrees of the ground-truth
// relative pose) and recall against the keyframe pairs that truly overlap (30 % or more both
// ways, from the ground-truth poses and the depth). Ground truth is read here only, never by the
// detector.
// Usage: bench_loops DATASET [--no-odometry] [--list-wrong]   (the dataset's odometry spaces
// keyframes unless --no-odometry; --list-wrong prints each wrong closure of ours with its evidence)

#include <Eigen/Geometry>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/features2d.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/loops/detect.h"
#include "multimesh/loops/keyframes.h"
#include "multimesh/synth/closures.h"

namespace {

using namespace mm;
using loops::CandidatePair;
using loops::Keyframe;
using loops::RobotKeyframes;

constexpr double kCorrectTranslation = 0.05;
constexpr double kCorrectDegrees = 3.0;
constexpr double kOverlap = 0.30;

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  double one = 0, five = 0, fifteen = 0;
  in >> one >> five >> fifteen;
  char text[64];
  std::snprintf(text, sizeof text, "%.2f %.2f %.2f", one, five, fifteen);
  return text;
}

/// A closure as the evaluation sees it: which keyframes, and the measured T_ci_cj.
struct Found {
  std::size_t robot_i, keyframe_i, robot_j, keyframe_j;
  Pose T_ci_cj;
  const ClosureEvidence* evidence = nullptr;  ///< ours only
};

struct Truth {
  std::vector<std::vector<Pose>> T_world_camera;  ///< per robot, per keyframe (ground truth)
  std::set<std::tuple<std::size_t, std::size_t, std::size_t, std::size_t>> overlapping;
};

bool eligible(const RobotKeyframes& a, std::size_t ra, std::size_t ka, const RobotKeyframes& b,
              std::size_t rb, std::size_t kb, const loops::LoopOptions& o) {
  if (ra != rb) return true;
  return std::abs(a.keyframes[ka].stamp - b.keyframes[kb].stamp) >= o.min_time_gap_s;
}

Truth ground_truth(const DatasetManifest& m, const std::vector<RobotKeyframes>& robots,
                   const loops::LoopOptions& o) {
  Truth t;
  std::vector<std::vector<synth::ViewSample>> views(robots.size());
  for (std::size_t r = 0; r < robots.size(); ++r) {
    const Trajectory gt = read_tum_trajectory(*m.robots[r].groundtruth);
    t.T_world_camera.emplace_back();
    for (const Keyframe& k : robots[r].keyframes) {
      const Pose T = gt.at(k.stamp).value_or(Pose::Identity());
      t.T_world_camera[r].push_back(T);
      views[r].push_back(
          synth::make_view_sample(robots[r].robot_id, k.frame, k.stamp, T, k.camera, k.depth, 8));
    }
  }
  for (std::size_t ra = 0; ra < robots.size(); ++ra) {
    for (std::size_t ka = 0; ka < views[ra].size(); ++ka) {
      for (std::size_t rb = ra; rb < robots.size(); ++rb) {
        for (std::size_t kb = (rb == ra ? ka + 1 : 0); kb < views[rb].size(); ++kb) {
          if (!eligible(robots[ra], ra, ka, robots[rb], rb, kb, o)) continue;
          if (synth::view_overlap(views[ra][ka], views[rb][kb]) >= kOverlap &&
              synth::view_overlap(views[rb][kb], views[ra][ka]) >= kOverlap)
            t.overlapping.insert({ra, ka, rb, kb});
        }
      }
    }
  }
  return t;
}

/// The baseline's verification of one candidate: ORB matches by OpenCV's brute force (k = 2,
/// ratio 0.8), the first keyframe's 3D points against the second's pixels, cv::solvePnPRansac.
std::optional<Pose> baseline_pose(const Keyframe& a, const Keyframe& b, std::size_t min_inliers) {
  auto to_mat = [](const Keyframe& k) {
    cv::Mat m(int(k.descriptors.size()), 32, CV_8U);
    for (std::size_t i = 0; i < k.descriptors.size(); ++i)
      std::memcpy(m.ptr(int(i)), k.descriptors[i].data(), 32);
    return m;
  };
  if (a.descriptors.size() < 2 || b.descriptors.size() < 2) return std::nullopt;
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(to_mat(b), to_mat(a), knn, 2);
  std::vector<cv::Point3f> object;
  std::vector<cv::Point2f> image;
  for (const auto& m : knn) {
    if (m.size() < 2 || m[0].distance >= 0.8f * m[1].distance) continue;
    const Eigen::Vector3f& p = a.points[std::size_t(m[0].trainIdx)];
    const Eigen::Vector2f& px = b.pixels[std::size_t(m[0].queryIdx)];
    object.emplace_back(p.x(), p.y(), p.z());
    image.emplace_back(px.x(), px.y());
  }
  if (object.size() < min_inliers) return std::nullopt;
  const cv::Matx33d K(b.camera.fx, 0, b.camera.cx, 0, b.camera.fy, b.camera.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  cv::setRNGSeed(1);
  if (!cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false, 100, 8.0, 0.99,
                          inliers) ||
      inliers.size() < min_inliers)
    return std::nullopt;
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d Re;
  Eigen::Vector3d te;
  cv::cv2eigen(R, Re);
  cv::cv2eigen(tvec, te);
  Pose T_b_a = Pose::Identity();
  T_b_a.linear() = Re;
  T_b_a.translation() = te;
  return T_b_a.inverse();
}

struct PairScore {
  std::size_t closures = 0, correct = 0, overlapping_found = 0, overlapping = 0;
};

/// One wrong closure, with what the detector measured of it (for ours), and where the same ICP
/// started at the ground-truth relative pose ends: near ours, the depth images themselves
/// disagree with the ground truth; near the truth, the detector went wrong.
bool print_wrong(const Found& f, const std::vector<RobotKeyframes>& robots, const Pose& T_true,
                 double dt, double da) {
  bool depth_agrees = false;
  std::printf("    wrong: %s %zu - %s %zu: %.1f cm, %.2f deg", robots[f.robot_i].robot_id.c_str(),
              f.keyframe_i, robots[f.robot_j].robot_id.c_str(), f.keyframe_j, 100 * dt, da);
  if (f.evidence != nullptr) {
    const Eigen::Matrix<double, 6, 6> covariance = f.evidence->information.inverse();
    std::printf("  inliers %zu score %.3f overlap %.2f rms %.1f mm sigma_t %.1f mm",
                f.evidence->inliers, f.evidence->score, f.evidence->overlap, 1e3 * f.evidence->rms,
                1e3 * std::sqrt(covariance.topLeftCorner<3, 3>().trace()));
    const Keyframe& a = robots[f.robot_i].keyframes[f.keyframe_i];
    const Keyframe& b = robots[f.robot_j].keyframes[f.keyframe_j];
    const Pose from_truth =
        registration::refine_relative_pose({a.depth, a.camera}, {b.depth, b.camera}, T_true,
                                           loops::LoopOptions{}.icp)
            .T_target_source;
    std::printf("  ICP from the truth ends %.1f cm from ours, %.1f cm from the truth",
                100 * (from_truth.translation() - f.T_ci_cj.translation()).norm(),
                100 * (from_truth.translation() - T_true.translation()).norm());
    const double deg =
        Eigen::AngleAxisd(from_truth.linear().transpose() * f.T_ci_cj.linear()).angle() * 180.0 /
        M_PI;
    depth_agrees =
        (from_truth.translation() - f.T_ci_cj.translation()).norm() <= kCorrectTranslation &&
        deg <= kCorrectDegrees;
  }
  std::printf("\n");
  return depth_agrees;
}

void report(const char* method, const std::vector<Found>& found,
            const std::vector<RobotKeyframes>& robots, const Truth& truth, double seconds,
            std::size_t keyframes, bool list_wrong) {
  std::map<std::pair<std::size_t, std::size_t>, PairScore> pairs;
  for (const auto& [ra, ka, rb, kb] : truth.overlapping) ++pairs[{ra, rb}].overlapping;
  std::vector<double> errors_cm;
  std::size_t wrong_where_depth_agrees = 0;
  for (const Found& f : found) {
    const Pose T = truth.T_world_camera[f.robot_i][f.keyframe_i].inverse() *
                   truth.T_world_camera[f.robot_j][f.keyframe_j];
    const double dt = (f.T_ci_cj.translation() - T.translation()).norm();
    const double da =
        Eigen::AngleAxisd(f.T_ci_cj.linear().transpose() * T.linear()).angle() * 180.0 / M_PI;
    PairScore& s = pairs[{f.robot_i, f.robot_j}];
    ++s.closures;
    const bool correct = dt <= kCorrectTranslation && da <= kCorrectDegrees;
    s.correct += correct;
    if (correct) errors_cm.push_back(100 * dt);
    if (!correct && list_wrong) wrong_where_depth_agrees += print_wrong(f, robots, T, dt, da);
    if (correct && truth.overlapping.count({f.robot_i, f.keyframe_i, f.robot_j, f.keyframe_j}))
      ++s.overlapping_found;
  }
  std::sort(errors_cm.begin(), errors_cm.end());
  std::size_t closures = 0, correct = 0, hit = 0;
  for (const auto& [p, s] : pairs) {
    closures += s.closures;
    correct += s.correct;
    hit += s.overlapping_found;
  }
  std::printf(
      "%-9s %7.3f s/keyframe  %4zu closures  precision %6.2f %%  recall %6.2f %% (%zu of %zu"
      " overlapping pairs)  median error of correct %.2f cm\n",
      method, seconds / double(std::max<std::size_t>(keyframes, 1)), closures,
      closures ? 100.0 * correct / closures : 0.0,
      truth.overlapping.empty() ? 0.0 : 100.0 * hit / truth.overlapping.size(), hit,
      truth.overlapping.size(), errors_cm.empty() ? 0.0 : errors_cm[errors_cm.size() / 2]);
  if (list_wrong) {
    std::printf(
        "  of the %zu wrong, %zu are where ICP started at the ground truth ends within 5 cm "
        "and 3 degrees of ours: the depth images disagree with the ground truth there\n",
        closures - correct, wrong_where_depth_agrees);
  }
  for (const auto& [p, s] : pairs) {
    std::printf(
        "  %s-%s  %4zu closures, %4zu correct (precision %6.2f %%), recall %6.2f %% "
        "(%zu of %zu)\n",
        robots[p.first].robot_id.c_str(), robots[p.second].robot_id.c_str(), s.closures, s.correct,
        s.closures ? 100.0 * s.correct / s.closures : 0.0,
        s.overlapping ? 100.0 * s.overlapping_found / s.overlapping : 0.0, s.overlapping_found,
        s.overlapping);
  }
}

std::pair<std::size_t, std::size_t> locate(const std::vector<RobotKeyframes>& robots,
                                           const std::string& id, double stamp) {
  for (std::size_t r = 0; r < robots.size(); ++r) {
    if (robots[r].robot_id != id) continue;
    for (std::size_t k = 0; k < robots[r].keyframes.size(); ++k)
      if (robots[r].keyframes[k].stamp == stamp) return {r, k};
  }
  return {0, 0};
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_loops DATASET [--no-odometry] [--list-wrong]\n");
    return 2;
  }
  bool use_odometry = true, list_wrong = false;
  for (int a = 2; a < argc; ++a) {
    use_odometry = use_odometry && std::strcmp(argv[a], "--no-odometry") != 0;
    list_wrong = list_wrong || std::strcmp(argv[a], "--list-wrong") == 0;
  }
  Progress::set_enabled(false);
  const DatasetManifest m = load_dataset(argv[1]);
  for (const RobotRecording& r : m.robots) {
    if (!r.groundtruth) {
      std::fprintf(stderr, "robot %s has no ground truth: nothing to evaluate against\n",
                   r.id.c_str());
      return 2;
    }
  }
  std::printf("loop detection on %s (%zu robots), load average %s\n", argv[1], m.robots.size(),
              load_average().c_str());
  const loops::LoopOptions options;
  Stopwatch clock;
  std::vector<RobotKeyframes> robots;
  for (const RobotRecording& r : m.robots) {
    std::optional<Trajectory> odometry;
    if (use_odometry && r.odometry) odometry = read_tum_trajectory(*r.odometry);
    robots.push_back(loops::extract_keyframes(r, odometry ? &*odometry : nullptr, {}));
  }
  const double seconds_keyframes = clock.seconds();
  std::size_t keyframes = 0;
  for (const RobotKeyframes& r : robots) keyframes += r.keyframes.size();

  clock.restart();
  const loops::LoopDetection ours = loops::detect_loop_closures(robots, options);
  const double seconds_ours = clock.seconds();
  clock.restart();
  const std::vector<CandidatePair> candidates = loops::retrieve_candidates(robots, options);
  const double seconds_retrieval = clock.seconds();
  clock.restart();
  std::vector<Found> baseline;
  for (const CandidatePair& c : candidates) {
    const std::optional<Pose> T =
        baseline_pose(robots[c.first.robot].keyframes[c.first.keyframe],
                      robots[c.second.robot].keyframes[c.second.keyframe], options.min_inliers);
    if (T)
      baseline.push_back({c.first.robot, c.first.keyframe, c.second.robot, c.second.keyframe, *T});
  }
  const double seconds_baseline = clock.seconds() + seconds_retrieval;

  const Truth truth = ground_truth(m, robots, options);
  std::vector<Found> found;
  for (const ClosureEvidence& e : ours.closures) {
    const auto [ri, ki] = locate(robots, e.closure.robot_i, e.closure.stamp_i);
    const auto [rj, kj] = locate(robots, e.closure.robot_j, e.closure.stamp_j);
    found.push_back({ri, ki, rj, kj, e.closure.T_ci_cj, &e});
  }
  const loops::LoopStats& s = ours.stats;
  std::printf(
      "%zu keyframes (%.2f s to extract, %s odometry), %zu candidates, %zu passed the "
      "features, %zu verified\n",
      keyframes, seconds_keyframes, use_odometry ? "with" : "without", s.candidates,
      s.feature_verified, s.verified);
  std::printf("ours: vocabulary %.2f s, retrieval %.2f s, verification %.2f s\n",
              s.seconds_vocabulary, s.seconds_retrieval, s.seconds_verification);
  report("ours", found, robots, truth, seconds_ours, keyframes, list_wrong);
  report("baseline", baseline, robots, truth, seconds_baseline, keyframes, false);
  std::printf("time ratio (baseline / ours, detection after keyframes): %.2f; load average %s\n",
              seconds_baseline / seconds_ours, load_average().c_str());
  return 0;
}
