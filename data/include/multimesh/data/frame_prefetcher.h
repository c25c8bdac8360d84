#pragma once
// Reading a sequence's frames on threads of their own, a few frames ahead of the consumer, so that
// decoding the next frames' PNGs overlaps the work on this one.

#include <condition_variable>
#include <cstddef>
#include <exception>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "multimesh/data/frame.h"
#include "multimesh/data/sequence.h"

namespace mm {

/// Drives a SequenceReader on background threads: one at a time takes the next frame from the
/// reader's list, and up to `workers` decode frames at once. Frames, read errors and skip counts
/// arrive in the reader's order, so a consumer gets exactly what reading in line would give it.
class FramePrefetcher {
 public:
  struct Item {
    bool have = false;  ///< false at the end of the sequence (or with `error`)
    Frame frame;
    std::exception_ptr error;       ///< what reading this frame threw (the reader goes on after it)
    std::size_t newly_skipped = 0;  ///< frames without a pose the reader passed before this one
  };

  /// `reader` must outlive this object; `ahead` frames at most are decoded before they are asked.
  /// Two workers by default: a 640 x 480 depth and colour pair takes 5-6 ms to decode on one core,
  /// three times what fusing it takes on two.
  explicit FramePrefetcher(SequenceReader& reader, std::size_t ahead = 4, std::size_t workers = 2);
  ~FramePrefetcher();
  FramePrefetcher(const FramePrefetcher&) = delete;
  FramePrefetcher& operator=(const FramePrefetcher&) = delete;

  /// The next item; blocks until it is read. After an item with neither `have` nor `error`, the
  /// sequence is over.
  Item next();

 private:
  void work();
  void stop_and_join();

  SequenceReader& reader_;
  const std::size_t ahead_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::map<std::size_t, Item> ready_;  ///< by place in the sequence, until delivered
  std::size_t claimed_ = 0;            ///< places handed to workers (the end's included)
  std::size_t delivered_ = 0;
  bool ended_ = false;  ///< the reader's list is done: no more places to hand out
  bool stop_ = false;
  std::vector<std::thread> threads_;  // last: started once the members they use exist
};

}  // namespace mm
