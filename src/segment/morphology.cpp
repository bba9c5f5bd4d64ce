#include "tornado/segment/morphology.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace tornado {
namespace {

// Half-widths of a digital disk: row dy of the disk spans |dx| <= halfWidth[dy + r]. Using
// r + 0.5 gives round disks (radius 1 = 3x3 square, radius 2 = the usual 5x5 disk).
std::vector<int> diskHalfWidths(int r) {
    std::vector<int> w(size_t(2 * r + 1));
    const double rr = (r + 0.5) * (r + 0.5);
    for (int dy = -r; dy <= r; ++dy) w[size_t(dy + r)] = int(std::floor(std::sqrt(rr - dy * dy)));
    return w;
}

// Disk dilation of the set {set(x,y)}: out(x,y) = 1 iff a set pixel lies within the disk.
// Pixels outside the image belong to the set when `borderInSet`. Each row first gets the
// horizontal distance to the nearest set pixel (two linear passes), then every output pixel
// checks 2r+1 rows: O(W H r) rather than O(W H r^2).
std::vector<uint8_t> dilateSet(const std::vector<uint8_t>& set, int width, int height, int r,
                               bool borderInSet) {
    const int far = std::numeric_limits<int>::max() / 4;
    std::vector<int> hdist(set.size());
    tbb::parallel_for(0, height, [&](int y) {
        int* d = hdist.data() + size_t(y) * size_t(width);
        const uint8_t* s = set.data() + size_t(y) * size_t(width);
        int last = borderInSet ? -1 : -far;
        for (int x = 0; x < width; ++x) {
            if (s[x]) last = x;
            d[x] = x - last;
        }
        last = borderInSet ? width : 2 * far;
        for (int x = width - 1; x >= 0; --x) {
            if (s[x]) last = x;
            d[x] = std::min(d[x], last - x);
        }
    });
    const std::vector<int> halfWidth = diskHalfWidths(r);
    std::vector<uint8_t> out(set.size(), 0);
    tbb::parallel_for(0, height, [&](int y) {
        uint8_t* o = out.data() + size_t(y) * size_t(width);
        for (int dy = -r; dy <= r; ++dy) {
            const int yy = y + dy;
            const int w = halfWidth[size_t(dy + r)];
            if (yy < 0 || yy >= height) {
                if (borderInSet) std::fill(o, o + width, uint8_t(1));
                continue;
            }
            const int* d = hdist.data() + size_t(yy) * size_t(width);
            for (int x = 0; x < width; ++x)
                if (d[x] <= w) o[x] = 1;
        }
    });
    return out;
}

std::vector<uint8_t> toSet(const Mask& m, bool inverted) {
    std::vector<uint8_t> s(m.pixelCount());
    for (size_t i = 0; i < s.size(); ++i) s[i] = uint8_t((m.data()[i] != 0) != inverted);
    return s;
}

Mask fromSet(const std::vector<uint8_t>& s, int width, int height, bool inverted) {
    Mask m(width, height, 1, 0);
    for (size_t i = 0; i < s.size(); ++i) m.data()[i] = (s[i] != 0) != inverted ? 255 : 0;
    return m;
}

// Erosion = complement of the dilation of the complement. `outsideInside` decides whether pixels
// beyond the border count as inside the mask (they then never erode it).
Mask erodeImpl(const Mask& mask, int radius, bool outsideInside) {
    if (radius <= 0) return fromSet(toSet(mask, false), mask.width(), mask.height(), false);
    const auto grown = dilateSet(toSet(mask, true), mask.width(), mask.height(), radius, !outsideInside);
    return fromSet(grown, mask.width(), mask.height(), true);
}

}  // namespace

Mask dilate(const Mask& mask, int radius) {
    const auto set = toSet(mask, false);
    if (radius <= 0) return fromSet(set, mask.width(), mask.height(), false);
    return fromSet(dilateSet(set, mask.width(), mask.height(), radius, false), mask.width(),
                   mask.height(), false);
}

Mask erode(const Mask& mask, int radius) { return erodeImpl(mask, radius, false); }

Mask open(const Mask& mask, int radius) { return dilate(erode(mask, radius), radius); }

Mask close(const Mask& mask, int radius) { return erodeImpl(dilate(mask, radius), radius, true); }

Mask fillHoles(const Mask& mask) {
    const int w = mask.width(), h = mask.height();
    Mask out(w, h, 1, 255);
    std::vector<int> stack;
    // Flood the outside from every border pixel that is outside the mask (4-connected).
    auto push = [&](int x, int y) {
        if (x < 0 || y < 0 || x >= w || y >= h) return;
        if (mask.at(x, y) != 0 || out.at(x, y) == 0) return;
        out.at(x, y) = 0;
        stack.push_back(y * w + x);
    };
    for (int x = 0; x < w; ++x) push(x, 0), push(x, h - 1);
    for (int y = 0; y < h; ++y) push(0, y), push(w - 1, y);
    while (!stack.empty()) {
        const int i = stack.back();
        stack.pop_back();
        const int x = i % w, y = i / w;
        push(x - 1, y), push(x + 1, y), push(x, y - 1), push(x, y + 1);
    }
    return out;
}

Components labelComponents(const Mask& mask) {
    Components cc;
    cc.width = mask.width();
    cc.height = mask.height();
    cc.labels.assign(mask.pixelCount(), 0);
    std::vector<int> stack;
    for (int y = 0; y < cc.height; ++y) {
        for (int x = 0; x < cc.width; ++x) {
            if (mask.at(x, y) == 0 || cc.labelAt(x, y) != 0) continue;
            Component c;
            c.label = int(cc.components.size()) + 1;
            c.x0 = c.x1 = x;
            c.y0 = c.y1 = y;
            cc.labels[size_t(y) * size_t(cc.width) + size_t(x)] = c.label;
            stack.assign(1, y * cc.width + x);
            while (!stack.empty()) {
                const int i = stack.back();
                stack.pop_back();
                const int px = i % cc.width, py = i / cc.width;
                ++c.area;
                c.x0 = std::min(c.x0, px), c.x1 = std::max(c.x1, px);
                c.y0 = std::min(c.y0, py), c.y1 = std::max(c.y1, py);
                for (int dy = -1; dy <= 1; ++dy) {
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int nx = px + dx, ny = py + dy;
                        if (!mask.inside(nx, ny) || mask.at(nx, ny) == 0) continue;
                        int& l = cc.labels[size_t(ny) * size_t(cc.width) + size_t(nx)];
                        if (l != 0) continue;
                        l = c.label;
                        stack.push_back(ny * cc.width + nx);
                    }
                }
            }
            cc.components.push_back(c);
        }
    }
    return cc;
}

Mask componentMask(const Components& cc, const std::vector<int>& labels) {
    std::vector<uint8_t> keep(cc.components.size() + 1, 0);
    for (int l : labels)
        if (l >= 1 && size_t(l) <= cc.components.size()) keep[size_t(l)] = 1;
    Mask m(cc.width, cc.height, 1, 0);
    for (size_t i = 0; i < cc.labels.size(); ++i) m.data()[i] = keep[size_t(cc.labels[i])] ? 255 : 0;
    return m;
}

}  // namespace tornado
