#include "tornado/core/image.h"

#include <cstring>

#include "tornado/core/color.h"

namespace tornado {

Image<uint8_t> toBytes(const ImageF& img) {
    Image<uint8_t> out(img.width(), img.height(), img.channels());
    const float* s = img.data().data();
    uint8_t* d = out.data().data();
    for (size_t i = 0; i < out.data().size(); ++i) d[i] = unitToByte(s[i]);
    return out;
}

ImageF fromBytes(const Image<uint8_t>& img) {
    ImageF out(img.width(), img.height(), img.channels());
    const uint8_t* s = img.data().data();
    float* d = out.data().data();
    for (size_t i = 0; i < out.data().size(); ++i) d[i] = float(s[i]) * (1.f / 255.f);
    return out;
}

ImageF luminance(const ImageF& rgb) {
    ImageF out(rgb.width(), rgb.height(), 1);
    const int c = rgb.channels();
    const size_t n = rgb.pixelCount();
    const float* src = rgb.data().data();
    float* dst = out.data().data();
    for (size_t i = 0; i < n; ++i) {
        const float* p = src + i * size_t(c);
        dst[i] = c >= 3 ? rec709Luminance(p[0], p[1], p[2]) : p[0];
    }
    return out;
}

double maskIoU(const Mask& a, const Mask& b) {
    TORNADO_CHECK_EQ(a.width(), b.width());
    TORNADO_CHECK_EQ(a.height(), b.height());
    size_t inter = 0, uni = 0;
    const auto& da = a.data();
    const auto& db = b.data();
    for (size_t i = 0; i < da.size(); ++i) {
        const bool ia = da[i] != 0, ib = db[i] != 0;
        inter += ia && ib;
        uni += ia || ib;
    }
    return uni == 0 ? 1.0 : double(inter) / double(uni);
}

size_t countNonZero(const uint8_t* p, size_t n) {
    // Zero words (most of a mask) are skipped eight bytes at a time.
    size_t count = 0, i = 0;
    for (; i + 8 <= n; i += 8) {
        uint64_t word;
        std::memcpy(&word, p + i, 8);
        if (word)
            for (size_t k = 0; k < 8; ++k) count += p[i + k] != 0;
    }
    for (; i < n; ++i) count += p[i] != 0;
    return count;
}

size_t maskArea(const Mask& m) { return countNonZero(m.data().data(), m.data().size()); }

}  // namespace tornado
