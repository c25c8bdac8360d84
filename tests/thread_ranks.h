#pragma once
// Ranks as threads of one test process: an mm::Exchange per thread over shared slots, so that a
// function meant for the ranks of an mpirun runs as R ranks inside a unit test (and under the
// sanitizers) without MPI. Each collective is two rendezvous of all the threads: every rank puts
// its messages in its slot, then every rank takes what is addressed to it.

#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "multimesh/data/exchange.h"

namespace mm::test {

class ThreadRanks {
 public:
  explicit ThreadRanks(int ranks) : ranks_(ranks), slots_(ranks) {}

  /// Runs `body(exchange)` on `ranks` threads, one Exchange each, and waits for all of them.
  void run(const std::function<void(Exchange&)>& body) {
    std::vector<std::thread> threads;
    for (int r = 0; r < ranks_; ++r) {
      threads.emplace_back([this, r, &body] {
        Rank rank(*this, r);
        body(rank);
      });
    }
    for (std::thread& t : threads) t.join();
  }

 private:
  class Rank final : public Exchange {
   public:
    Rank(ThreadRanks& all, int rank) : all_(all), rank_(rank) {}
    int rank() const override { return rank_; }
    int size() const override { return all_.ranks_; }

   protected:
    std::vector<std::string> transport_all_to_all(
        const std::vector<std::string>& to_rank) override {
      all_.slots_[rank_] = to_rank;
      all_.rendezvous();
      std::vector<std::string> received(size());
      for (int r = 0; r < size(); ++r) received[r] = all_.slots_[r][rank_];
      all_.rendezvous();  // nobody overwrites a slot before everyone has read it
      return received;
    }
    std::vector<std::string> transport_all_gather(const std::string& mine) override {
      return transport_all_to_all(std::vector<std::string>(size(), mine));
    }

   private:
    ThreadRanks& all_;
    int rank_;
  };

  /// Waits until every rank has arrived (a reusable barrier).
  void rendezvous() {
    std::unique_lock<std::mutex> lock(mutex_);
    const long generation = generation_;
    if (++arrived_ == ranks_) {
      arrived_ = 0;
      ++generation_;
      all_arrived_.notify_all();
      return;
    }
    all_arrived_.wait(lock, [&] { return generation_ != generation; });
  }

  int ranks_;
  std::vector<std::vector<std::string>> slots_;
  std::mutex mutex_;
  std::condition_variable all_arrived_;
  int arrived_ = 0;
  long generation_ = 0;
};

}  // namespace mm::test
