// Image<T>: a width × height × channels raster, channels interleaved, rows contiguous.
// Frames stay uint16 (as captured) on the hot path: the estimator reads them in place, so a
// 24 MP 9-frame stack is never widened to float (issue 3: peak memory ≤ 1.2 × the stack).
#pragma once

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace impasto::imaging {

template <typename T>
class Image {
 public:
  Image() = default;
  Image(int width, int height, int channels, T fill = T{})
      : width_(width), height_(height), channels_(channels),
        data_(static_cast<size_t>(width) * height * channels, fill) {
    assert(width >= 0 && height >= 0 && channels > 0);
  }

  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  size_t pixel_count() const { return static_cast<size_t>(width_) * height_; }
  size_t sample_count() const { return data_.size(); }
  bool empty() const { return data_.empty(); }
  bool SameShape(const Image& o) const {
    return width_ == o.width_ && height_ == o.height_ && channels_ == o.channels_;
  }
  template <typename U>
  bool SameSize(const Image<U>& o) const {
    return width_ == o.width() && height_ == o.height();
  }

  T& at(int x, int y, int c = 0) { return data_[Index(x, y, c)]; }
  const T& at(int x, int y, int c = 0) const { return data_[Index(x, y, c)]; }
  T* row(int y) { return data_.data() + static_cast<size_t>(y) * width_ * channels_; }
  const T* row(int y) const { return data_.data() + static_cast<size_t>(y) * width_ * channels_; }
  T* data() { return data_.data(); }
  const T* data() const { return data_.data(); }
  std::span<T> samples() { return data_; }
  std::span<const T> samples() const { return data_; }

 private:
  size_t Index(int x, int y, int c) const {
    assert(x >= 0 && x < width_ && y >= 0 && y < height_ && c >= 0 && c < channels_);
    return (static_cast<size_t>(y) * width_ + x) * channels_ + c;
  }

  int width_ = 0;
  int height_ = 0;
  int channels_ = 0;
  std::vector<T> data_;
};

using ImageU16 = Image<uint16_t>;
using ImageF = Image<float>;
using ImageU8 = Image<uint8_t>;

}  // namespace impasto::imaging
