#pragma once
// Small row-major images. We keep our own type so that stage headers need no OpenCV.

#include <cstdint>
#include <memory>
#include <vector>

namespace mm {

/// An allocator whose value-less construction leaves trivial values uninitialised: a decoder
/// that writes every pixel need not zero the image first (a memset of fresh pages, a tenth of
/// reading a 640 x 480 frame). Construction with a value (Image(w, h, fill)) still fills.
template <typename T>
struct DefaultInitAllocator : std::allocator<T> {
  template <typename U>
  struct rebind {
    using other = DefaultInitAllocator<U>;
  };
  DefaultInitAllocator() = default;
  template <typename U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}
  template <typename U>
  void construct(U* p) {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

template <typename T, int Channels = 1>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T, DefaultInitAllocator<T>> data;  // row-major, `Channels` values per pixel

  Image() = default;
  Image(int w, int h, T fill = T{})
      : width(w), height(h), data(std::size_t(w) * h * Channels, fill) {}

  /// An image whose pixels the caller writes, all of them, before reading any.
  static Image uninitialized(int w, int h) {
    Image image;
    image.width = w;
    image.height = h;
    image.data.resize(std::size_t(w) * h * Channels);
    return image;
  }

  T* pixel(int u, int v) { return &data[(std::size_t(v) * width + u) * Channels]; }
  const T* pixel(int u, int v) const { return &data[(std::size_t(v) * width + u) * Channels]; }
  T& at(int u, int v, int c = 0) { return pixel(u, v)[c]; }
  const T& at(int u, int v, int c = 0) const { return pixel(u, v)[c]; }
  bool empty() const { return data.empty(); }
};

/// Pixels (k u, k v) of `image` into `kept` (ceil(width / k) x ceil(height / k), the size of
/// PinholeCamera::every_kth_pixel), without averaging: a mean across a depth edge would be a
/// depth nobody measured.
template <typename T, int C>
void keep_every_kth_pixel(const Image<T, C>& image, int k, Image<T, C>& kept) {
  const int w = (image.width + k - 1) / k, h = (image.height + k - 1) / k;
  if (kept.width != w || kept.height != h) kept = Image<T, C>::uninitialized(w, h);
  for (int v = 0; v < h; ++v) {
    const T* row = image.pixel(0, k * v);
    T* out = kept.pixel(0, v);
    for (int u = 0; u < w; ++u) {
      for (int c = 0; c < C; ++c) out[C * u + c] = row[C * k * u + c];
    }
  }
}

/// Depth in metres; 0 means no measurement.
using DepthImage = Image<float, 1>;
/// 8-bit RGB colour.
using ColorImage = Image<std::uint8_t, 3>;

}  // namespace mm
