#pragma once
// Small row-major images. We keep our own type so that stage headers need no OpenCV.

#include <cstdint>
#include <vector>

namespace mm {

template <typename T, int Channels = 1>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T> data;  // row-major, `Channels` interleaved values per pixel

  Image() = default;
  Image(int w, int h, T fill = T{}) : width(w), height(h), data(std::size_t(w) * h * Channels, fill) {}

  T* pixel(int u, int v) { return &data[(std::size_t(v) * width + u) * Channels]; }
  const T* pixel(int u, int v) const { return &data[(std::size_t(v) * width + u) * Channels]; }
  T& at(int u, int v, int c = 0) { return pixel(u, v)[c]; }
  const T& at(int u, int v, int c = 0) const { return pixel(u, v)[c]; }
  bool empty() const { return data.empty(); }
};

/// Depth in metres; 0 means no measurement.
using DepthImage = Image<float, 1>;
/// 8-bit RGB colour.
using ColorImage = Image<std::uint8_t, 3>;

}  // namespace mm
