#include "multimesh/mpi/mpi_exchange.h"

#include <mpi.h>

#include <climits>
#include <cstdlib>
#include <numeric>
#include <stdexcept>

namespace mm {
namespace {

void check(int status, const char* what) {
  if (status != MPI_SUCCESS) throw std::runtime_error(std::string("MPI: ") + what + " failed");
}

// MPI counts are ints: a message of 2 GB or more is refused rather than truncated.
std::vector<int> as_counts(const std::vector<std::uint64_t>& sizes) {
  std::vector<int> counts(sizes.size());
  for (std::size_t r = 0; r < sizes.size(); ++r) {
    if (sizes[r] > static_cast<std::uint64_t>(INT_MAX))
      throw std::runtime_error("MPI: a message of 2 GB or more");
    counts[r] = static_cast<int>(sizes[r]);
  }
  return counts;
}

std::vector<int> offsets_of(const std::vector<int>& counts) {
  std::vector<int> offsets(counts.size(), 0);
  std::uint64_t total = 0;
  for (std::size_t r = 0; r < counts.size(); ++r) {
    if (total > static_cast<std::uint64_t>(INT_MAX))
      throw std::runtime_error("MPI: messages of 2 GB or more in all");
    offsets[r] = static_cast<int>(total);
    total += static_cast<std::uint64_t>(counts[r]);
  }
  return offsets;
}

std::vector<std::string> split(const std::string& all, const std::vector<int>& counts,
                               const std::vector<int>& offsets) {
  std::vector<std::string> parts(counts.size());
  for (std::size_t r = 0; r < counts.size(); ++r) parts[r] = all.substr(offsets[r], counts[r]);
  return parts;
}

}  // namespace

MpiExchange::MpiExchange() {
  int initialized = 0;
  check(MPI_Initialized(&initialized), "MPI_Initialized");
  if (initialized) throw std::logic_error("MpiExchange: MPI is initialised once per process");
  // Only the calling thread speaks MPI: the stages' thread pools never do.
  int provided = 0;
  check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "MPI_Comm_rank");
  check(MPI_Comm_size(MPI_COMM_WORLD, &size_), "MPI_Comm_size");
}

MpiExchange::~MpiExchange() { MPI_Finalize(); }

void MpiExchange::abort(int code) {
  MPI_Abort(MPI_COMM_WORLD, code);
  std::_Exit(code);
}

bool MpiExchange::started_by_mpirun() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMIX_RANK") != nullptr;
}

std::vector<std::string> MpiExchange::transport_all_to_all(
    const std::vector<std::string>& to_rank) {
  std::vector<std::uint64_t> send_sizes(size_), receive_sizes(size_);
  for (int r = 0; r < size_; ++r) send_sizes[r] = to_rank[r].size();
  check(MPI_Alltoall(send_sizes.data(), 1, MPI_UINT64_T, receive_sizes.data(), 1, MPI_UINT64_T,
                     MPI_COMM_WORLD),
        "MPI_Alltoall");
  const std::vector<int> send_counts = as_counts(send_sizes);
  const std::vector<int> receive_counts = as_counts(receive_sizes);
  const std::vector<int> send_offsets = offsets_of(send_counts);
  const std::vector<int> receive_offsets = offsets_of(receive_counts);
  std::string sent;
  for (const std::string& part : to_rank) sent += part;
  std::string received(
      std::accumulate(receive_sizes.begin(), receive_sizes.end(), std::uint64_t{0}), '\0');
  check(
      MPI_Alltoallv(sent.data(), send_counts.data(), send_offsets.data(), MPI_BYTE, received.data(),
                    receive_counts.data(), receive_offsets.data(), MPI_BYTE, MPI_COMM_WORLD),
      "MPI_Alltoallv");
  return split(received, receive_counts, receive_offsets);
}

std::vector<std::string> MpiExchange::transport_all_gather(const std::string& mine) {
  std::uint64_t my_size = mine.size();
  std::vector<std::uint64_t> sizes(size_);
  check(MPI_Allgather(&my_size, 1, MPI_UINT64_T, sizes.data(), 1, MPI_UINT64_T, MPI_COMM_WORLD),
        "MPI_Allgather");
  const std::vector<int> counts = as_counts(sizes);
  const std::vector<int> offsets = offsets_of(counts);
  std::string all(std::accumulate(sizes.begin(), sizes.end(), std::uint64_t{0}), '\0');
  check(MPI_Allgatherv(mine.data(), static_cast<int>(mine.size()), MPI_BYTE, all.data(),
                       counts.data(), offsets.data(), MPI_BYTE, MPI_COMM_WORLD),
        "MPI_Allgatherv");
  return split(all, counts, offsets);
}

}  // namespace mm
