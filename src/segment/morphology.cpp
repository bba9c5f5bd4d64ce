#include "tornado/segment/morphology.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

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

// Rows per task: a 480x270 mask is ~130 KB, so a few tasks per pass are plenty.
constexpr int kRowGrain = 32;

struct OrOp {
    static uint8_t apply(uint8_t a, uint8_t b) { return a | b; }
};
struct AndOp {
    static uint8_t apply(uint8_t a, uint8_t b) { return a & b; }
};

// Disk morphology of a 0/255 mask: Op = OrOp dilates (a pixel is set when any pixel of the disk
// around it is), AndOp erodes (when all are). Pixels beyond the image take the value `border`.
// The disk is separable into rows: each row of the disk is a horizontal segment of half-width
// halfWidth[dy], so every image row is first dilated (eroded) horizontally by each half-width
// k = 0..r (level k from level k-1 by one shift each way), then each output row combines the
// 2r + 1 rows above and below at their half-widths. O(W H r) byte operations that vectorise.
// Byte loops over raw pointers with the bounds in locals, so that the compiler vectorises them
// (captured references could alias the stores).
template <class Op>
void combine3(const uint8_t* __restrict cur, uint8_t* __restrict next, int begin, int end) {
    for (int i = begin; i < end; ++i) next[i] = Op::apply(Op::apply(cur[i - 1], cur[i]), cur[i + 1]);
}
template <class Op>
void combine2(const uint8_t* __restrict cur, uint8_t* __restrict next, int begin, int end) {
    for (int i = begin; i < end; ++i) next[i] = Op::apply(cur[i - 1], cur[i + 1]);
}
template <class Op>
void combineInto(uint8_t* __restrict out, const uint8_t* __restrict src, int n) {
    for (int i = 0; i < n; ++i) out[i] = Op::apply(out[i], src[i]);
}
void binarise(const uint8_t* __restrict src, uint8_t* __restrict dst, int n) {
    for (int i = 0; i < n; ++i) dst[i] = src[i] ? 255 : 0;
}

template <class Op>
Mask diskMorph(const Mask& mask, const int r, const uint8_t border) {
    const int w = mask.width(), h = mask.height();
    const size_t plane = size_t(w) * size_t(h);
    const std::vector<int> halfWidth = diskHalfWidths(r);
    // Every byte of every level is written below: no need to clear the buffer first.
    const std::unique_ptr<uint8_t[]> levels(new uint8_t[size_t(r + 1) * plane]);
    uint8_t* const level0 = levels.get();
    const int pw = w + 2 * r;  // padded row: r border pixels on each side
    tbb::parallel_for(tbb::blocked_range<int>(0, h, kRowGrain), [=, &mask](const tbb::blocked_range<int>& rows) {
        std::vector<uint8_t> bufA(static_cast<size_t>(pw), border), bufB(static_cast<size_t>(pw), border);
        uint8_t* a = bufA.data();
        uint8_t* b = bufB.data();
        for (int y = rows.begin(); y < rows.end(); ++y) {
            binarise(mask.row(y), a + r, w);
            std::fill(a, a + r, border), std::fill(a + r + w, a + pw, border);
            std::copy(a + r, a + r + w, level0 + size_t(y) * size_t(w));
            for (int k = 1; k <= r; ++k) {
                // Level k is valid on [k, pw - k): it reads level k - 1 one pixel to each side.
                if (k == 1) combine3<Op>(a, b, 1, pw - 1);
                else combine2<Op>(a, b, k, pw - k);
                std::copy(b + r, b + r + w, level0 + size_t(k) * plane + size_t(y) * size_t(w));
                std::swap(a, b);
            }
        }
    });
    Mask out(w, h, 1, 0);
    // Rows beyond the image are all `border`: they decide the output row alone when the
    // operation cannot be changed by the rows inside (border set for OR, clear for AND).
    const bool borderDecides = Op::apply(border, 0) == Op::apply(border, 255);
    tbb::parallel_for(tbb::blocked_range<int>(0, h, kRowGrain), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y) {
            uint8_t* o = out.row(y);
            bool decided = false;
            if (borderDecides && (y - r < 0 || y + r >= h)) std::fill(o, o + w, border), decided = true;
            // Rows of the disk inside the image; a border row changes nothing otherwise.
            const int dy0 = std::max(-r, -y), dy1 = std::min(r, h - 1 - y);
            for (int dy = dy0; dy <= dy1 && !decided; ++dy) {
                const uint8_t* src = level0 + size_t(halfWidth[size_t(dy + r)]) * plane + size_t(y + dy) * size_t(w);
                if (dy == dy0) std::copy(src, src + w, o);
                else combineInto<Op>(o, src, w);
            }
        }
    });
    return out;
}

Mask normalised(const Mask& mask) {
    Mask m(mask.width(), mask.height(), 1, 0);
    binarise(mask.data().data(), m.data().data(), int(m.data().size()));
    return m;
}

// Erosion by a disk. `outsideInside` decides whether pixels beyond the border count as inside
// the mask (they then never erode it).
Mask erodeImpl(const Mask& mask, int radius, bool outsideInside) {
    if (radius <= 0) return normalised(mask);
    return diskMorph<AndOp>(mask, radius, outsideInside ? 255 : 0);
}

// First index in [from, n) whose byte is non-zero (`inside`) or zero (not `inside`); n when
// there is none. Eight bytes at a time while a word cannot hold it (all zero, or no zero byte).
size_t findByte(const uint8_t* row, size_t from, size_t n, bool inside) {
    size_t i = from;
    for (; i + 8 <= n; i += 8) {
        uint64_t v;
        std::memcpy(&v, row + i, 8);
        const bool hasZero = ((v - 0x0101010101010101ull) & ~v & 0x8080808080808080ull) != 0;
        if (inside ? v != 0 : hasZero) break;
    }
    for (; i < n; ++i)
        if ((row[i] != 0) == inside) return i;
    return n;
}

/// Runs of pixels that are inside (non-zero) or outside (zero), row by row, in raster order;
/// rowStart[y] is the first run of row y.
std::vector<ComponentRun> runsOf(const Mask& mask, bool inside, std::vector<size_t>& rowStart) {
    std::vector<ComponentRun> runs;
    const size_t w = size_t(mask.width());
    const int h = mask.height();
    rowStart.assign(size_t(h) + 1, 0);
    for (int y = 0; y < h; ++y) {
        rowStart[size_t(y)] = runs.size();
        const uint8_t* row = mask.row(y);
        for (size_t x = findByte(row, 0, w, inside); x < w;) {
            const size_t end = findByte(row, x, w, !inside);
            runs.push_back({y, int(x), int(end) - 1, 0});
            x = end < w ? findByte(row, end, w, inside) : w;
        }
    }
    rowStart[size_t(h)] = runs.size();
    return runs;
}

int findRoot(std::vector<int>& parent, int i) {
    while (parent[size_t(i)] != i) {
        parent[size_t(i)] = parent[size_t(parent[size_t(i)])];
        i = parent[size_t(i)];
    }
    return i;
}

}  // namespace

Mask dilate(const Mask& mask, int radius) {
    if (radius <= 0) return normalised(mask);
    return diskMorph<OrOp>(mask, radius, 0);
}

Mask erode(const Mask& mask, int radius) { return erodeImpl(mask, radius, false); }

Mask open(const Mask& mask, int radius) { return dilate(erode(mask, radius), radius); }

Mask close(const Mask& mask, int radius) { return erodeImpl(dilate(mask, radius), radius, true); }

// Union-find over runs: each run joins the runs of the row above it touches (`diagonal`: also
// those one column beyond its ends, for 8-connectivity). Returns each run's root, the smallest
// run index of its set.
std::vector<int> joinRuns(const std::vector<ComponentRun>& runs, const std::vector<size_t>& rowStart, int height,
                          bool diagonal) {
    std::vector<int> parent(runs.size());
    for (size_t i = 0; i < runs.size(); ++i) parent[i] = int(i);
    const int reach = diagonal ? 1 : 0;
    for (int y = 1; y < height; ++y) {
        size_t j = rowStart[size_t(y - 1)];
        const size_t jEnd = rowStart[size_t(y)];
        for (size_t i = rowStart[size_t(y)]; i < rowStart[size_t(y) + 1]; ++i) {
            while (j < jEnd && runs[j].x1 < runs[i].x0 - reach) ++j;
            for (size_t k = j; k < jEnd && runs[k].x0 <= runs[i].x1 + reach; ++k) {
                const int a = findRoot(parent, int(i)), b = findRoot(parent, int(k));
                if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
            }
        }
    }
    for (size_t i = 0; i < runs.size(); ++i) parent[i] = findRoot(parent, int(i));
    return parent;
}

Mask fillHoles(const Mask& mask) {
    // The outside's 4-connected pieces, as runs: those touching the image border stay outside,
    // every other outside pixel is a hole and becomes inside.
    const int w = mask.width(), h = mask.height();
    std::vector<size_t> rowStart;
    const std::vector<ComponentRun> runs = runsOf(mask, false, rowStart);
    const std::vector<int> root = joinRuns(runs, rowStart, h, false);
    std::vector<uint8_t> border(runs.size(), 0);
    for (size_t i = 0; i < runs.size(); ++i)
        if (runs[i].y == 0 || runs[i].y == h - 1 || runs[i].x0 == 0 || runs[i].x1 == w - 1) border[size_t(root[i])] = 1;
    Mask out(w, h, 1, 255);
    for (size_t i = 0; i < runs.size(); ++i)
        if (border[size_t(root[i])]) std::fill(out.row(runs[i].y) + runs[i].x0, out.row(runs[i].y) + runs[i].x1 + 1, uint8_t(0));
    return out;
}

Components labelComponents(const Mask& mask) {
    // Runs joined into 8-connected sets, then numbered in the order of their first run, which
    // holds the component's first pixel in raster order.
    Components cc;
    cc.width = mask.width();
    cc.height = mask.height();
    cc.labels.assign(mask.pixelCount(), 0);
    std::vector<size_t> rowStart;
    cc.runs = runsOf(mask, true, rowStart);
    const std::vector<int> root = joinRuns(cc.runs, rowStart, cc.height, true);
    std::vector<int> labelOfRoot(cc.runs.size(), 0);
    for (size_t i = 0; i < cc.runs.size(); ++i) {
        ComponentRun& run = cc.runs[i];
        int& label = labelOfRoot[size_t(root[i])];
        if (!label) {
            Component c;
            c.label = label = int(cc.components.size()) + 1;
            c.x0 = run.x0, c.x1 = run.x1, c.y0 = c.y1 = run.y;
            cc.components.push_back(c);
        }
        run.label = label;
        Component& c = cc.components[size_t(label - 1)];
        c.area += size_t(run.x1 - run.x0 + 1);
        c.x0 = std::min(c.x0, run.x0), c.x1 = std::max(c.x1, run.x1);
        c.y0 = std::min(c.y0, run.y), c.y1 = std::max(c.y1, run.y);
        int* row = cc.labels.data() + size_t(run.y) * size_t(cc.width);
        std::fill(row + run.x0, row + run.x1 + 1, label);
    }
    return cc;
}

Mask componentMask(const Components& cc, const std::vector<int>& labels) {
    std::vector<uint8_t> keep(cc.components.size() + 1, 0);
    for (int l : labels)
        if (l >= 1 && size_t(l) <= cc.components.size()) keep[size_t(l)] = 255;
    Mask m(cc.width, cc.height, 1, 0);
    for (const ComponentRun& r : cc.runs)
        if (keep[size_t(r.label)]) std::fill(m.row(r.y) + r.x0, m.row(r.y) + r.x1 + 1, uint8_t(255));
    return m;
}

}  // namespace tornado
