#pragma once
// Private to loops/: a keyframe as a message between ranks (depth image, features, descriptors),
// byte for byte, so that the rank that verifies a candidate holds exactly its owner's keyframe.

#include "multimesh/data/exchange.h"
#include "multimesh/loops/keyframes.h"

namespace mm::loops {

void put_keyframe(MessageWriter& message, const Keyframe& keyframe);
Keyframe get_keyframe(MessageReader& message);

}  // namespace mm::loops
