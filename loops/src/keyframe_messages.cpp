// The keyframe message of keyframe_messages.h: each field in a fixed order, vectors after their
// length; fixed-size Eigen vectors as their scalars.

#include "keyframe_messages.h"

namespace mm::loops {

namespace {

template <typename Scalar, int N>
void put_eigen_vectors(MessageWriter& m, const std::vector<Eigen::Matrix<Scalar, N, 1>>& v) {
  m.put<std::uint64_t>(v.size());
  for (const auto& x : v) m.put_array(x.data(), N);
}

template <typename Scalar, int N>
void get_eigen_vectors(MessageReader& m, std::vector<Eigen::Matrix<Scalar, N, 1>>& v) {
  v.resize(m.get<std::uint64_t>());
  for (auto& x : v) m.get_array(x.data(), N);
}

}  // namespace

void put_keyframe(MessageWriter& m, const Keyframe& k) {
  m.put<std::uint64_t>(k.frame);
  m.put(k.stamp);
  m.put(k.camera);
  m.put(k.depth.width);
  m.put(k.depth.height);
  m.put_vector(k.depth.data);
  put_eigen_vectors(m, k.pixels);
  put_eigen_vectors(m, k.points);
  m.put_vector(k.descriptors);
}

Keyframe get_keyframe(MessageReader& m) {
  Keyframe k;
  k.frame = m.get<std::uint64_t>();
  k.stamp = m.get<double>();
  k.camera = m.get<PinholeCamera>();
  k.depth.width = m.get<int>();
  k.depth.height = m.get<int>();
  k.depth.data = m.get_vector<decltype(k.depth.data)>();
  get_eigen_vectors(m, k.pixels);
  get_eigen_vectors(m, k.points);
  k.descriptors = m.get_vector<std::vector<BinaryDescriptor>>();
  return k;
}

}  // namespace mm::loops
