#pragma once
// Lens distortion removed from a recording's images as they are read, so that every stage
// (tracking, fusion, loop detection, registration, the consistency renders) sees one pinhole
// camera. OpenCV's model and its remap tables: for each pixel of the undistorted image, where the
// lens put it in the recorded one. Depth is resampled at the nearest pixel (interpolating across
// an occlusion edge would invent surface between foreground and background); colour bilinearly.

#include <filesystem>
#include <memory>

#include "multimesh/data/camera.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/image.h"

namespace mm {

/// The tables of one camera (intrinsics and distortion), computed once. The undistorted image has
/// the same size and intrinsics as the recorded one. Thread-safe once made.
class Undistortion {
 public:
  explicit Undistortion(const PinholeCamera& camera);
  ~Undistortion();
  Undistortion(const Undistortion&) = delete;
  Undistortion& operator=(const Undistortion&) = delete;

  /// Pixels that map outside the recorded image get no depth (0) or black.
  DepthImage depth(const DepthImage& recorded) const;
  ColorImage color(const ColorImage& recorded) const;

 private:
  struct Maps;
  std::unique_ptr<Maps> maps_;
};

/// The tables of `camera`, made on first use and shared by every caller; null if the camera has no
/// distortion.
const Undistortion* undistortion_of(const PinholeCamera& camera);

/// A depth or colour image of `robot`'s recording (a path relative to its sequence folder), read
/// and, where its camera has distortion, undistorted. A colour image of another size than the
/// camera is returned as recorded (the camera's distortion is not its). Throws InputError as
/// read_depth_png and read_color_image do.
DepthImage read_depth_frame(const RobotRecording& robot, const std::filesystem::path& relative);
ColorImage read_color_frame(const RobotRecording& robot, const std::filesystem::path& relative);

}  // namespace mm
