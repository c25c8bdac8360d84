#pragma once
// Messages among the processes (ranks) of one run: the collective operations the stages that meet
// across robots need, behind an interface so that the maths does not depend on the transport (MPI
// in mpi/, or a single process). Every rank calls the same operations in the same order.

#include <cstdint>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace mm {

class Exchange {
 public:
  struct Traffic {
    std::uint64_t sent = 0;      ///< bytes this rank sent to other ranks
    std::uint64_t received = 0;  ///< bytes this rank received from other ranks
    std::uint64_t messages = 0;  ///< collective operations
  };

  virtual ~Exchange() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;

  /// `to_rank[r]` goes to rank r (size() entries); returns what each rank sent to this one.
  std::vector<std::string> all_to_all(const std::vector<std::string>& to_rank);
  /// Every rank's `mine`, in rank order.
  std::vector<std::string> all_gather(const std::string& mine);
  /// Rank `root`'s `message` on every rank (the others' argument is ignored).
  std::string broadcast(const std::string& message, int root = 0);
  /// The same error on every rank: if any rank passes a non-empty `error`, every rank gets the
  /// lowest such rank's (so that a check failing on one rank ends all of them alike).
  std::string first_error(const std::string& error);

  /// The stage the following messages are counted under (per-stage traffic in the report).
  void set_stage(const std::string& stage) { stage_ = stage; }
  const std::map<std::string, Traffic>& traffic() const { return traffic_; }

 protected:
  virtual std::vector<std::string> transport_all_to_all(
      const std::vector<std::string>& to_rank) = 0;
  virtual std::vector<std::string> transport_all_gather(const std::string& mine) = 0;

 private:
  std::string stage_ = "other";
  std::map<std::string, Traffic> traffic_;
};

/// The share of `count` items (files, robots) that rank `rank` of `ranks` owns: the contiguous
/// block [floor(rank count / ranks), floor((rank + 1) count / ranks)) of their order, so that the
/// shares differ in size by at most one and a rank's items are neighbours.
struct RankShare {
  std::size_t begin = 0, end = 0;
  bool holds(std::size_t item) const { return item >= begin && item < end; }
};
inline RankShare share_of_rank(std::size_t count, int rank, int ranks) {
  return {count * static_cast<std::size_t>(rank) / static_cast<std::size_t>(ranks),
          count * static_cast<std::size_t>(rank + 1) / static_cast<std::size_t>(ranks)};
}
/// The rank whose share holds `item`.
inline int owner_of_item(std::size_t item, std::size_t count, int ranks) {
  int rank = 0;
  while (rank + 1 < ranks && !share_of_rank(count, rank, ranks).holds(item)) ++rank;
  return rank;
}

/// Collective: every rank's traffic per stage, as a JSON array in rank order of objects
/// {stage: {bytes_sent, bytes_received, collectives}} (counted before this gather).
std::string gather_traffic_json(Exchange& exchange);

/// A run of one process: every message is to itself.
class SingleProcess final : public Exchange {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }

 protected:
  std::vector<std::string> transport_all_to_all(const std::vector<std::string>& to_rank) override {
    return to_rank;
  }
  std::vector<std::string> transport_all_gather(const std::string& mine) override { return {mine}; }
};

/// Builds a message from trivially copyable values, byte for byte (both ends are one build on
/// machines of one byte order).
class MessageWriter {
 public:
  template <typename T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>, "only plain values go into a message");
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  template <typename T>
  void put_array(const T* values, std::size_t count) {
    static_assert(std::is_trivially_copyable_v<T>, "only plain values go into a message");
    if (count == 0) return;  // an empty vector's data() may be null
    bytes_.append(reinterpret_cast<const char*>(values), sizeof(T) * count);
  }
  /// Its length, then its values.
  template <typename Vector>
  void put_vector(const Vector& values) {
    put<std::uint64_t>(values.size());
    put_array(values.data(), values.size());
  }
  /// Its length, then its bytes.
  void put_string(const std::string& text) {
    put<std::uint64_t>(text.size());
    put_array(text.data(), text.size());
  }
  const std::string& bytes() const { return bytes_; }
  std::string take() { return std::move(bytes_); }

 private:
  std::string bytes_;
};

/// Reads what a MessageWriter wrote, in the same order. Reading past the end is our bug
/// (std::logic_error).
class MessageReader {
 public:
  explicit MessageReader(const std::string& bytes) : bytes_(bytes) {}
  /// It reads in place: the bytes must outlive it.
  explicit MessageReader(std::string&&) = delete;
  template <typename T>
  T get() {
    T value;
    get_array(&value, 1);
    return value;
  }
  template <typename T>
  void get_array(T* values, std::size_t count) {
    static_assert(std::is_trivially_copyable_v<T>, "only plain values come out of a message");
    const std::size_t n = sizeof(T) * count;
    if (n == 0) return;  // an empty vector's data() may be null
    if (n > bytes_.size() - offset_) throw std::logic_error("MessageReader: read past the end");
    std::memcpy(static_cast<void*>(values), bytes_.data() + offset_, n);
    offset_ += n;
  }
  /// What put_vector wrote, as a `Vector` (std::vector or alike).
  template <typename Vector>
  Vector get_vector() {
    Vector values(get<std::uint64_t>());
    get_array(values.data(), values.size());
    return values;
  }
  std::string get_string() {
    std::string text(get<std::uint64_t>(), '\0');
    get_array(text.data(), text.size());
    return text;
  }
  bool at_end() const { return offset_ == bytes_.size(); }

 private:
  const std::string& bytes_;
  std::size_t offset_ = 0;
};

}  // namespace mm
