#include "multimesh/data/undistortion.h"

#include <map>
#include <mutex>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <tuple>

#include "multimesh/data/io.h"

namespace mm {

struct Undistortion::Maps {
  cv::Mat map1, map2;  ///< fixed-point tables (CV_16SC2 and its interpolation offsets)
  int width = 0, height = 0;
};

Undistortion::Undistortion(const PinholeCamera& camera) : maps_(std::make_unique<Maps>()) {
  const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const cv::Mat coefficients(1, 5, CV_64F, const_cast<double*>(camera.distortion.data()));
  // The new camera matrix is the recorded one: the undistorted image keeps the camera's pinhole
  // intrinsics, which every stage uses.
  cv::initUndistortRectifyMap(K, coefficients, cv::Matx33d::eye(), K,
                              cv::Size(camera.width, camera.height), CV_16SC2, maps_->map1,
                              maps_->map2);
  maps_->width = camera.width;
  maps_->height = camera.height;
}

Undistortion::~Undistortion() = default;

DepthImage Undistortion::depth(const DepthImage& recorded) const {
  DepthImage out(recorded.width, recorded.height, 0.0f);
  const cv::Mat in(recorded.height, recorded.width, CV_32F,
                   const_cast<float*>(recorded.data.data()));
  cv::Mat dst(out.height, out.width, CV_32F, out.data.data());
  cv::remap(in, dst, maps_->map1, cv::Mat(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  return out;
}

ColorImage Undistortion::color(const ColorImage& recorded) const {
  ColorImage out(recorded.width, recorded.height);
  const cv::Mat in(recorded.height, recorded.width, CV_8UC3,
                   const_cast<std::uint8_t*>(recorded.data.data()));
  cv::Mat dst(out.height, out.width, CV_8UC3, out.data.data());
  cv::remap(in, dst, maps_->map1, maps_->map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar::all(0));
  return out;
}

const Undistortion* undistortion_of(const PinholeCamera& camera) {
  if (!camera.distorted()) return nullptr;
  using Key = std::tuple<int, int, double, double, double, double, std::array<double, 5>>;
  static std::mutex mutex;
  static std::map<Key, std::unique_ptr<Undistortion>> made;
  const Key key{camera.width, camera.height, camera.fx,        camera.fy,
                camera.cx,    camera.cy,     camera.distortion};
  const std::lock_guard<std::mutex> lock(mutex);
  std::unique_ptr<Undistortion>& u = made[key];
  if (!u) u = std::make_unique<Undistortion>(camera);
  return u.get();
}

DepthImage read_depth_frame(const RobotRecording& robot, const std::filesystem::path& relative) {
  DepthImage depth = read_depth_png(robot.sequence_dir / relative, robot.camera.depth_scale);
  const Undistortion* u = undistortion_of(robot.camera);
  if (!u || depth.width != robot.camera.width || depth.height != robot.camera.height) return depth;
  return u->depth(depth);
}

ColorImage read_color_frame(const RobotRecording& robot, const std::filesystem::path& relative) {
  ColorImage color = read_color_image(robot.sequence_dir / relative);
  const Undistortion* u = undistortion_of(robot.camera);
  if (!u || color.width != robot.camera.width || color.height != robot.camera.height) return color;
  return u->color(color);
}

}  // namespace mm
