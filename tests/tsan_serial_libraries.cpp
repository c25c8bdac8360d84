// Linked into every test executable of the ThreadSanitizer tree (MULTIMESH_TSAN) and nowhere else.
//
// ThreadSanitizer sees only the ordering that instrumented code performs. Two libraries we cannot
// rebuild hand work between threads of their own in code that is not instrumented, and on a
// loaded machine TSan reports those hand-overs as races:
//
// - OpenCV's parallel_for_ spawns its stripes through TBB templates compiled into Debian's
//   libopencv_core.so. TSan sees a TBB worker read the task_group_context that OpenCV put on the
//   caller's stack, but not the join at the end of the loop that orders that read before the
//   caller reuses its stack, so a later, unrelated write there (a test's std::string) is
//   reported. The report's frames are TBB's and our test's, so no suppression could name it
//   without also hiding a race in our own parallel bodies, whose stacks pass through the same TBB
//   frames. cv::setNumThreads(0) makes parallel_for_ run its body on the calling thread.
// - Mesa's llvmpipe (libOSMesa.so, behind render/'s Rasterizer) rasterises on worker threads
//   that it orders with its own fences; TSan reported a mutex destroyed in a render while a worker
//   had locked it. LP_NUM_THREADS=0 is llvmpipe's switch for rasterising on the calling thread.
//   It is set before main, and llvmpipe reads it when render/ first loads OSMesa.
//
// With both, no code that TSan cannot see hands work between threads, and every TBB body of ours
// stays fully visible: a race introduced into one is still reported (docs/testing.md).

#include <cstdlib>
#include <opencv2/core/utility.hpp>

namespace {

const bool kLibrariesRunOnTheCallingThread = [] {
  cv::setNumThreads(0);
  setenv("LP_NUM_THREADS", "0", /*overwrite=*/1);
  return true;
}();

}  // namespace
