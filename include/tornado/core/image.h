#pragma once
/// \file image.h
/// Minimal owning images: interleaved channels, row 0 at the top (as in the footage).

#include <cstdint>
#include <vector>

#include "tornado/core/error.h"

namespace tornado {

/// An owning interleaved image of `channels` samples per pixel; (0,0) is the top-left pixel.
template <class T>
class Image {
public:
    Image() = default;
    Image(int width, int height, int channels = 1, T fill = T())
        : width_(width), height_(height), channels_(channels),
          data_(size_t(width) * size_t(height) * size_t(channels), fill) {
        TORNADO_CHECK(width >= 0 && height >= 0 && channels >= 1);
    }

    int width() const { return width_; }
    int height() const { return height_; }
    int channels() const { return channels_; }
    bool empty() const { return data_.empty(); }
    size_t pixelCount() const { return size_t(width_) * size_t(height_); }

    T& at(int x, int y, int c = 0) { return data_[index(x, y, c)]; }
    const T& at(int x, int y, int c = 0) const { return data_[index(x, y, c)]; }
    T* row(int y) { return data_.data() + size_t(y) * size_t(width_) * size_t(channels_); }
    const T* row(int y) const { return data_.data() + size_t(y) * size_t(width_) * size_t(channels_); }
    bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < width_ && y < height_; }

    std::vector<T>& data() { return data_; }
    const std::vector<T>& data() const { return data_; }
    bool operator==(const Image& o) const {
        return width_ == o.width_ && height_ == o.height_ && channels_ == o.channels_ && data_ == o.data_;
    }

private:
    size_t index(int x, int y, int c) const {
        return (size_t(y) * size_t(width_) + size_t(x)) * size_t(channels_) + size_t(c);
    }
    int width_ = 0, height_ = 0, channels_ = 1;
    std::vector<T> data_;
};

/// Linear-light or display RGB(A) float image, values nominally in [0,1].
using ImageF = Image<float>;
/// Single-channel 8-bit mask: 255 = inside (funnel), 0 = outside.
using Mask = Image<uint8_t>;

/// Rec. 709 luma of an RGB(A) image (first three channels; single channel passes through).
ImageF luminance(const ImageF& rgb);
/// Intersection over union of two masks of equal size (non-zero = inside). 1 when both empty.
double maskIoU(const Mask& a, const Mask& b);
/// Number of non-zero pixels.
size_t maskArea(const Mask& m);
/// Number of non-zero bytes among `count` bytes from `bytes`.
size_t countNonZero(const uint8_t* bytes, size_t count);
/// A display value to 8 bits: clamped to [0,1] (NaN to 0), then lround(v * 255) exactly (the
/// float product rounded half away from zero, by adding 0.5 in double: no libm call).
inline uint8_t unitToByte(float v) {
    const float c = v > 0.f ? (v < 1.f ? v : 1.f) : 0.f;
    return uint8_t(int(double(c * 255.f) + 0.5));
}
/// Display values to 8 bits per sample (unitToByte): what an 8-bit PNG of the image holds.
Image<uint8_t> toBytes(const ImageF& img);
/// 8-bit samples to display values v * (1/255) (as OpenImageIO reads them); toBytes undoes it.
ImageF fromBytes(const Image<uint8_t>& img);

}  // namespace tornado
