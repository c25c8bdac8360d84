#include "multimesh/data/frame_prefetcher.h"

#include <algorithm>
#include <optional>

namespace mm {

FramePrefetcher::FramePrefetcher(SequenceReader& reader, std::size_t ahead, std::size_t workers)
    : reader_(reader), ahead_(std::max<std::size_t>(1, ahead)) {
  try {
    for (std::size_t w = 0; w < std::max<std::size_t>(1, workers); ++w) {
      threads_.emplace_back([this] { work(); });
    }
  } catch (...) {  // a thread that could not start: stop those that did before giving up
    stop_and_join();
    throw;
  }
}

FramePrefetcher::~FramePrefetcher() { stop_and_join(); }

void FramePrefetcher::stop_and_join() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  for (std::thread& t : threads_) t.join();
}

FramePrefetcher::Item FramePrefetcher::next() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return ready_.count(delivered_) > 0; });
  const auto it = ready_.find(delivered_);
  Item item = std::move(it->second);
  ready_.erase(it);
  ++delivered_;
  if (item.have) reader_.note_loaded(item.frame);
  changed_.notify_all();
  return item;
}

void FramePrefetcher::work() {
  for (;;) {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return stop_ || ended_ || claimed_ - delivered_ < ahead_; });
    if (stop_ || ended_) return;
    // Taking the next frame from the list is cheap and ordered: done under the lock.
    const std::size_t place = claimed_++;
    Item item;
    std::optional<SequenceReader::FrameToLoad> request;
    const std::size_t skipped_before = reader_.frames_skipped();
    try {
      request = reader_.next_to_load();
    } catch (...) {
      item.error = std::current_exception();
    }
    item.newly_skipped = reader_.frames_skipped() - skipped_before;
    if (!request && !item.error) ended_ = true;
    lock.unlock();
    if (request) {
      try {
        item.frame = reader_.load(*request);
        item.have = true;
      } catch (...) {
        item.error = std::current_exception();
      }
    }
    lock.lock();
    ready_.emplace(place, std::move(item));
    changed_.notify_all();
  }
}

}  // namespace mm
