#pragma once
// The ranks of an `mpirun` as an mm::Exchange (MPI_COMM_WORLD, Open MPI). No MPI in this header.

#include <memory>

#include "multimesh/data/exchange.h"

namespace mm {

class MpiExchange final : public Exchange {
 public:
  /// Initialises MPI for this process (once; a process started without mpirun is a run of one
  /// rank). A rank that dies ends the whole run: mpirun then names it and exits non-zero.
  MpiExchange();
  /// Finalises MPI.
  ~MpiExchange() override;
  MpiExchange(const MpiExchange&) = delete;
  MpiExchange& operator=(const MpiExchange&) = delete;

  int rank() const override { return rank_; }
  int size() const override { return size_; }

  /// Ends every rank of the run at once with `code` (after an error on this rank alone, which the
  /// others would otherwise wait for forever).
  [[noreturn]] void abort(int code);

  /// True when this process was started by mpirun (Open MPI's environment says so).
  static bool started_by_mpirun();

 protected:
  std::vector<std::string> transport_all_to_all(const std::vector<std::string>& to_rank) override;
  std::vector<std::string> transport_all_gather(const std::string& mine) override;

 private:
  int rank_ = 0;
  int size_ = 1;
};

}  // namespace mm
