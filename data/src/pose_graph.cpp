#include "multimesh/data/pose_graph.h"

namespace mm {

EdgeKind classify_edge(Key from, Key to) {
  const bool same_robot = key_robot(from) == key_robot(to);
  const bool consecutive = key_index(to) == key_index(from) + 1;
  return same_robot && consecutive ? EdgeKind::kOdometry : EdgeKind::kLoopClosure;
}

}  // namespace mm
