// Static overlays (logos, counters, watermarks, bars): what stays fixed on the screen.
#include "tornado/segment/overlay.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "tornado/core/error.h"
#include "tornado/segment/morphology.h"

namespace tornado {
namespace {

constexpr int kMinFrames = 3;           // fewer sampled frames say nothing about what changes
constexpr double kMinEdge = 0.06;       // |dL/dx| + |dL/dy| (central differences) of the frames' mean
constexpr double kCoherence = 0.8;      // the mean's edge over the frames' mean edge: fixed on screen
constexpr double kStill = 0.6;          // the pixel's temporal sigma at most this share of its surroundings'
constexpr double kMinChange = 0.0015;   // ... and the surroundings must change at least this much
constexpr double kMinDensity = 0.12;    // a group's fixed-edge pixels over its box's area
constexpr double kMaxAspect = 6;        // a group's box no longer than this many times its breadth
constexpr double kMaxSigma = 0.012;     // the median temporal sigma of a group's fixed edges
constexpr double kLineAspect = 3;       // a group this many times longer than broad may be a piece of a line
constexpr double kLineShare = 0.6;      // a group whose strong edges go on beside it in this share of lines is a scene line
constexpr double kMaxBoxArea = 0.08;    // a group's box at most this share of the frame
constexpr double kMaxBoxWidth = 0.6, kMaxBoxHeight = 0.25;  // ... and of its width and height
constexpr double kBarLevel = 0.1, kBarFlat = 0.012, kBarStill = 0.006;  // a bar's rows: dark, flat, still

double gradientAt(const float* data, int w, int h, int x, int y) {
    const float* r = data + size_t(y) * size_t(w);
    const double dx = std::abs(double(r[std::min(w - 1, x + 1)]) - r[std::max(0, x - 1)]);
    const double dy = std::abs(double(data[size_t(std::min(h - 1, y + 1)) * size_t(w) + size_t(x)]) -
                               data[size_t(std::max(0, y - 1)) * size_t(w) + size_t(x)]);
    return dx + dy;
}

/// Per pixel over the frames: the mean, the temporal sigma, the mean edge strength and the
/// edge strength of the mean.
struct PixelStats {
    std::vector<float> mean, sigma, meanEdge, edgeOfMean;
};

PixelStats pixelStats(const std::vector<const ImageF*>& frames, int w, int h) {
    const size_t n = size_t(w) * size_t(h);
    std::vector<double> sum(n, 0), sumSq(n, 0), edge(n, 0);
    for (const ImageF* f : frames) {
        const float* d = f->data().data();
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const size_t i = size_t(y) * size_t(w) + size_t(x);
                sum[i] += d[i], sumSq[i] += double(d[i]) * d[i];
                edge[i] += gradientAt(d, w, h, x, y);
            }
    }
    const double k = double(frames.size());
    PixelStats s;
    s.mean.resize(n), s.sigma.resize(n), s.meanEdge.resize(n);
    for (size_t i = 0; i < n; ++i) {
        const double m = sum[i] / k;
        s.mean[i] = float(m);
        s.sigma[i] = float(std::sqrt(std::max(0.0, sumSq[i] / k - m * m)));
        s.meanEdge[i] = float(edge[i] / k);
    }
    s.edgeOfMean.resize(n);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) s.edgeOfMean[size_t(y) * size_t(w) + size_t(x)] = float(gradientAt(s.mean.data(), w, h, x, y));
    return s;
}

/// Pixels on edges fixed on the screen, still while the picture around them changes.
Mask fixedEdges(const PixelStats& s, int w, int h) {
    cv::Mat sigma(h, w, CV_32F, const_cast<float*>(s.sigma.data())), around;
    const int r = std::max(6, w / 24);
    cv::boxFilter(sigma, around, CV_32F, cv::Size(2 * r + 1, 2 * r + 1), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
    Mask m(w, h, 1, 0);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const size_t i = size_t(y) * size_t(w) + size_t(x);
            const double edge = s.edgeOfMean[i];
            const double change = around.at<float>(y, x);
            if (edge >= kMinEdge && edge >= kCoherence * s.meanEdge[i] && change >= kMinChange &&
                s.sigma[i] <= kStill * change)
                m.at(x, y) = 255;
        }
    return m;
}

/// Rows (or columns) at each edge of the frame that are dark, flat along their length and still.
void findBars(const PixelStats& s, int w, int h, OverlayResult& out) {
    auto lineIsBar = [&](bool isRow, int k) {
        const int len = isRow ? w : h;
        double sum = 0, sumSq = 0, still = 0;
        for (int t = 0; t < len; ++t) {
            const size_t i = isRow ? size_t(k) * size_t(w) + size_t(t) : size_t(t) * size_t(w) + size_t(k);
            sum += s.mean[i], sumSq += double(s.mean[i]) * s.mean[i], still += s.sigma[i];
        }
        const double m = sum / len, sd = std::sqrt(std::max(0.0, sumSq / len - m * m));
        return m < kBarLevel && sd < kBarFlat && still / len < kBarStill;
    };
    for (int side = 0; side < 4; ++side) {
        const bool isRow = side < 2;
        const int lines = isRow ? h : w, limit = lines / 4;
        int n = 0;
        while (n < limit && lineIsBar(isRow, side % 2 == 0 ? n : lines - 1 - n)) ++n;
        if (n < 2) continue;
        const int a = side % 2 == 0 ? 0 : lines - n, b = side % 2 == 0 ? n - 1 : lines - 1;
        // The bar's edge row goes with it: the picture's first row is soft against it.
        const int a1 = std::max(0, a - (side % 2)), b1 = std::min(lines - 1, b + 1 - (side % 2));
        out.boxes.push_back(isRow ? std::array<int, 4>{0, a1, w - 1, b1} : std::array<int, 4>{a1, 0, b1, h - 1});
        out.kinds.push_back("bar");
    }
}

/// Whether the box [x0, x1] x [y0, y1], when elongated, is a piece of a longer line of the
/// picture (a horizon, a cloud base, a pole): beside it along its long axis, most lines across a
/// strip as long as the box cross a strong edge of the mean. A compact box (a badge, a counter)
/// is no piece of a line, whatever runs behind it.
bool continuesBeyond(const PixelStats& s, int w, int h, int x0, int y0, int x1, int y1) {
    auto strong = [&](int x, int y) { return s.edgeOfMean[size_t(y) * size_t(w) + size_t(x)] >= kMinEdge; };
    const int len = std::max(x1 - x0 + 1, y1 - y0 + 1);
    auto strip = [&](bool alongRows, int from, int to) {
        int lines = 0, crossed = 0;
        for (int t = from; t <= to; ++t) {
            if (t < 0 || t >= (alongRows ? w : h)) continue;
            ++lines;
            bool any = false;
            for (int u = alongRows ? y0 : x0; u <= (alongRows ? y1 : x1) && !any; ++u) any = alongRows ? strong(t, u) : strong(u, t);
            crossed += any;
        }
        return lines > 0 && crossed >= kLineShare * lines;
    };
    const int bw = x1 - x0 + 1, bh = y1 - y0 + 1;
    if (bw >= kLineAspect * bh) return strip(true, x0 - len, x0 - 1) || strip(true, x1 + 1, x1 + len);
    if (bh >= kLineAspect * bw) return strip(false, y0 - len, y0 - 1) || strip(false, y1 + 1, y1 + len);
    return false;
}

/// The fixed edges grouped: closed over the gaps between glyphs; a group dense with fixed
/// edges, compact and still is an overlay, taken as its whole box (a counter's digits change,
/// its box stays). Boxes that touch or nearly touch are merged (the words of a watermark).
void groupEdges(const Mask& edges, const PixelStats& s, int w, int h, OverlayResult& out) {
    const int rc = std::max(2, int(std::lround(w / 120.0)));
    const Components cc = labelComponents(fillHoles(close(edges, rc)));
    const size_t minEdges = std::max<size_t>(10, size_t(w) * size_t(h) / 15000);
    std::vector<std::array<int, 4>> boxes;
    std::vector<float> sigmas;
    for (const Component& c : cc.components) {
        const int bw = c.x1 - c.x0 + 1, bh = c.y1 - c.y0 + 1;
        sigmas.clear();
        for (int y = c.y0; y <= c.y1; ++y)
            for (int x = c.x0; x <= c.x1; ++x)
                if (cc.labelAt(x, y) == c.label && edges.at(x, y)) sigmas.push_back(s.sigma[size_t(y) * size_t(w) + size_t(x)]);
        const size_t n = sigmas.size();
        const double boxArea = double(bw) * bh;
        if (n < minEdges || n < kMinDensity * boxArea || boxArea > kMaxBoxArea * w * h || bw > kMaxBoxWidth * w ||
            bh > kMaxBoxHeight * h || std::max(bw, bh) > kMaxAspect * std::min(bw, bh))
            continue;
        std::nth_element(sigmas.begin(), sigmas.begin() + std::ptrdiff_t(n / 2), sigmas.end());
        if (sigmas[n / 2] > kMaxSigma || continuesBeyond(s, w, h, c.x0, c.y0, c.x1, c.y1)) continue;
        boxes.push_back({std::max(0, c.x0 - 1), std::max(0, c.y0 - 1), std::min(w - 1, c.x1 + 1), std::min(h - 1, c.y1 + 1)});
    }
    const int gap = 2 * rc;
    for (bool merged = true; merged;) {
        merged = false;
        for (size_t i = 0; i < boxes.size() && !merged; ++i)
            for (size_t j = i + 1; j < boxes.size() && !merged; ++j) {
                auto& a = boxes[i];
                const auto& b = boxes[j];
                if (a[0] > b[2] + gap || b[0] > a[2] + gap || a[1] > b[3] + gap || b[1] > a[3] + gap) continue;
                a = {std::min(a[0], b[0]), std::min(a[1], b[1]), std::max(a[2], b[2]), std::max(a[3], b[3])};
                boxes.erase(boxes.begin() + std::ptrdiff_t(j));
                merged = true;
            }
    }
    for (const auto& b : boxes) {
        out.boxes.push_back(b);
        out.kinds.push_back("fixed edges");
    }
}

}  // namespace

OverlayResult detectOverlay(const std::vector<const ImageF*>& frames, const OverlayOptions& o, int w, int h) {
    OverlayResult out;
    out.mask = Mask(w, h, 1, 0);
    for (const ImageF* f : frames)
        TORNADO_CHECK(f && f->width() == w && f->height() == h && f->channels() == 1);
    if (o.enabled && int(frames.size()) >= kMinFrames) {
        out.framesCompared = int(frames.size());
        const PixelStats s = pixelStats(frames, w, h);
        groupEdges(fixedEdges(s, w, h), s, w, h, out);
        findBars(s, w, h, out);
        for (size_t b = 0; b < out.boxes.size(); ++b)
            for (int y = out.boxes[b][1]; y <= out.boxes[b][3]; ++y)
                std::fill(out.mask.row(y) + out.boxes[b][0], out.mask.row(y) + out.boxes[b][2] + 1, uint8_t(255));
    }
    for (size_t i = 0; i + 3 < o.boxes.size(); i += 4) {
        const int x0 = std::clamp(o.boxes[i], 0, w - 1), y0 = std::clamp(o.boxes[i + 1], 0, h - 1);
        const int x1 = std::clamp(o.boxes[i + 2], 0, w - 1), y1 = std::clamp(o.boxes[i + 3], 0, h - 1);
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) out.mask.at(x, y) = 255;
        out.boxes.push_back({x0, y0, x1, y1});
        out.kinds.push_back("forced");
    }
    out.pixels = maskArea(out.mask);
    return out;
}

void fillOverlay(ImageF& img, const Mask& overlay) {
    if (overlay.empty() || img.empty() || maskArea(overlay) == 0) return;
    TORNADO_CHECK(overlay.width() == img.width() && overlay.height() == img.height());
    const int w = img.width(), h = img.height(), ch = img.channels();
    const ImageF src = img;
    // Each pixel from its row's and its column's gap, each linear between the gap's known ends
    // (or the one end there is), weighted by the inverse of the gap's length: a badge over a
    // funnel is bridged down the funnel, a bar across the frame from the picture beside it.
    std::vector<float> sum(size_t(w) * size_t(h) * size_t(ch), 0.f), weight(size_t(w) * size_t(h), 0.f);
    auto scan = [&](bool isRow, int k) {
        const int len = isRow ? w : h;
        auto in = [&](int t) { return isRow ? overlay.at(t, k) != 0 : overlay.at(k, t) != 0; };
        auto val = [&](int t, int c) { return isRow ? src.at(t, k, c) : src.at(k, t, c); };
        for (int t = 0; t < len;) {
            if (!in(t)) { ++t; continue; }
            int e = t;
            while (e + 1 < len && in(e + 1)) ++e;
            const bool lo = t > 0, hi = e + 1 < len;
            if (lo || hi) {
                const float wgt = 1.f / float((e - t + 2) * (lo && hi ? 1 : 2));
                for (int u = t; u <= e; ++u) {
                    const size_t i = isRow ? size_t(k) * size_t(w) + size_t(u) : size_t(u) * size_t(w) + size_t(k);
                    const double f = lo && hi ? double(u - t + 1) / double(e - t + 2) : lo ? 0.0 : 1.0;
                    for (int c = 0; c < ch; ++c) {
                        const double a = lo ? val(t - 1, c) : val(e + 1, c), b = hi ? val(e + 1, c) : val(t - 1, c);
                        sum[i * size_t(ch) + size_t(c)] += wgt * float((1 - f) * a + f * b);
                    }
                    weight[i] += wgt;
                }
            }
            t = e + 1;
        }
    };
    for (int y = 0; y < h; ++y) scan(true, y);
    for (int x = 0; x < w; ++x) scan(false, x);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const size_t i = size_t(y) * size_t(w) + size_t(x);
            if (!overlay.at(x, y) || weight[i] <= 0) continue;
            for (int c = 0; c < ch; ++c) img.at(x, y, c) = sum[i * size_t(ch) + size_t(c)] / weight[i];
        }
}

}  // namespace tornado
