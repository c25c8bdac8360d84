#pragma once
// One RGB-D frame of a robot's recording, with the pose it is to be fused at.

#include <cstddef>
#include <optional>
#include <string>

#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"

namespace mm {

struct Frame {
  std::size_t index = 0;     ///< position in depth.txt (0-based, comment lines not counted)
  double timestamp = 0;      ///< depth timestamp, seconds
  std::string depth_path;    ///< as named in depth.txt, for messages
  DepthImage depth;          ///< metres, 0 = no measurement
  std::optional<ColorImage> color;  ///< associated colour (nearest stamp within 20 ms), if any
  Pose T_world_camera = Pose::Identity();  ///< pose in the chosen trajectory's reference frame
};

}  // namespace mm
