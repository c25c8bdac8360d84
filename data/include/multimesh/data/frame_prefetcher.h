#pragma once
// Reading a sequence's frames on a thread of their own, a few frames ahead of the consumer, so that
// decoding the next frame's PNGs overlaps the work on this one.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

#include "multimesh/data/frame.h"
#include "multimesh/data/sequence.h"

namespace mm {

/// Drives a SequenceReader on a background thread. Frames, read errors and skip counts arrive in
/// the reader's order, so a consumer gets exactly what reading in line would give it.
class FramePrefetcher {
 public:
  struct Item {
    bool have = false;  ///< false at the end of the sequence (or with `error`)
    Frame frame;
    std::exception_ptr error;       ///< what reading this frame threw (the reader goes on after it)
    std::size_t newly_skipped = 0;  ///< frames without a pose the reader passed before this one
  };

  /// `reader` must outlive this object; `ahead` frames at most are decoded before they are asked.
  explicit FramePrefetcher(SequenceReader& reader, std::size_t ahead = 2);
  ~FramePrefetcher();
  FramePrefetcher(const FramePrefetcher&) = delete;
  FramePrefetcher& operator=(const FramePrefetcher&) = delete;

  /// The next item; blocks until the reading thread has it. After an item with neither `have` nor
  /// `error`, the sequence is over.
  Item next();

 private:
  void run();

  SequenceReader& reader_;
  const std::size_t ahead_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Item> queue_;
  bool stop_ = false;
  std::thread thread_;  // last: started once the members it uses exist
};

}  // namespace mm
