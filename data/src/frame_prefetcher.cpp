#include "multimesh/data/frame_prefetcher.h"

#include <algorithm>

namespace mm {

FramePrefetcher::FramePrefetcher(SequenceReader& reader, std::size_t ahead)
    : reader_(reader), ahead_(std::max<std::size_t>(1, ahead)), thread_([this] { run(); }) {}

FramePrefetcher::~FramePrefetcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  thread_.join();
}

FramePrefetcher::Item FramePrefetcher::next() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return !queue_.empty(); });
  Item item = std::move(queue_.front());
  queue_.pop_front();
  changed_.notify_all();
  return item;
}

void FramePrefetcher::run() {
  for (;;) {
    Item item;
    const std::size_t skipped_before = reader_.frames_skipped();
    try {
      item.have = reader_.next(item.frame);
    } catch (...) {
      item.error = std::current_exception();
    }
    item.newly_skipped = reader_.frames_skipped() - skipped_before;
    const bool last = !item.have && !item.error;
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return stop_ || queue_.size() < ahead_; });
    if (stop_) return;
    queue_.push_back(std::move(item));
    changed_.notify_all();
    if (last) return;
  }
}

}  // namespace mm
