#pragma once
// Private to loops/: ORB keypoints of a colour image, kept where the depth image holds one surface.

#include "multimesh/data/image.h"
#include "multimesh/loops/keyframes.h"

namespace mm::loops {

/// Fills the keyframe's pixels, points and descriptors from `color` (any size: its pixels are
/// scaled onto the depth image, whose camera is the keyframe's).
void extract_features(const ColorImage& color, const KeyframeOptions& options, Keyframe& keyframe);

}  // namespace mm::loops
