#include "tornado/track/clean_plate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "tornado/core/color.h"
#include "tornado/core/error.h"
#include "tornado/segment/morphology.h"

namespace tornado {

namespace {

/// dilate(mask, radius) over the part of the frame it can reach alone (the set pixels' box grown
/// by the radius): the same mask, without a pass over the rest of the frame.
Mask dilateNear(const Mask& mask, int radius) {
    const int W = mask.width(), H = mask.height();
    int x0 = W, y0 = H, x1 = -1, y1 = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (mask.at(x, y)) x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
    Mask out(W, H, 1, 0);
    if (x1 < 0) return out;
    x0 = std::max(0, x0 - radius), y0 = std::max(0, y0 - radius);
    x1 = std::min(W - 1, x1 + radius), y1 = std::min(H - 1, y1 + radius);
    Mask part(x1 - x0 + 1, y1 - y0 + 1, 1, 0);
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) part.at(x - x0, y - y0) = mask.at(x, y);
    const Mask grown = dilate(part, radius);
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) out.at(x, y) = grown.at(x - x0, y - y0);
    return out;
}

}  // namespace

Mask cleanPlateMask(const Mask& silhouette, const CleanPlateOptions& o) {
    const int W = silhouette.width(), H = silhouette.height();
    Mask out = dilateNear(silhouette, std::max(1, int(std::lround(o.marginFraction * W))));
    int foot = -1;
    for (int y = H - 1; y >= 0 && foot < 0; --y)
        for (int x = 0; x < W; ++x)
            if (silhouette.at(x, y)) {
                foot = y;
                break;
            }
    if (foot < 0 || !(o.dustWidths > 0)) return out;
    // The foot's width: the silhouette's span over its lowest rows (a few percent of the height).
    const int rows = std::max(2, int(std::lround(0.04 * H)));
    int x0 = W, x1 = -1;
    for (int y = std::max(0, foot - rows); y <= foot; ++y)
        for (int x = 0; x < W; ++x)
            if (silhouette.at(x, y)) x0 = std::min(x0, x), x1 = std::max(x1, x);
    const double width = x1 - x0 + 1;
    const double a = 0.5 * std::max(o.dustWidths * width, o.dustMinFraction * W), b = 0.5 * a;
    const double cx = 0.5 * (x0 + x1 + 1), cy = foot + 0.5;
    for (int y = std::max(0, int(cy - b)); y <= std::min(H - 1, int(cy + b) + 1); ++y)
        for (int x = std::max(0, int(cx - a)); x <= std::min(W - 1, int(cx + a) + 1); ++x) {
            const double dx = (x + 0.5 - cx) / a, dy = (y + 0.5 - cy) / b;
            if (dx * dx + dy * dy <= 1) out.at(x, y) = 255;
        }
    return out;
}

std::vector<int> cleanPlateSampleFrames(const std::vector<int>& shotFrames, int n) {
    if (n <= 0 || shotFrames.empty()) return {};
    if (size_t(n) >= shotFrames.size()) return shotFrames;
    std::vector<int> out;
    for (int i = 0; i < n; ++i) {
        const size_t k = n == 1 ? 0 : size_t(std::lround(double(i) * double(shotFrames.size() - 1) / double(n - 1)));
        if (out.empty() || out.back() != shotFrames[k]) out.push_back(shotFrames[k]);
    }
    return out;
}

namespace {

const std::array<float, 256>& srgbTable() {
    static const std::array<float, 256> t = [] {
        std::array<float, 256> v{};
        for (int k = 0; k < 256; ++k) v[size_t(k)] = srgbDecode(float(k) / 255.f);
        return v;
    }();
    return t;
}

}  // namespace

ImageF linearFromSrgbBytes(const Image<uint8_t>& rgb) {
    const std::array<float, 256>& t = srgbTable();
    ImageF out(rgb.width(), rgb.height(), rgb.channels());
    for (size_t i = 0; i < rgb.data().size(); ++i) out.data()[i] = t[rgb.data()[i]];
    return out;
}

namespace {

/// Fills each row's runs of `hole` (CV_8U) by a linear blend of the plate's mean over the few
/// pixels left and right of the run, and clears them from `hole`; a run that reaches the frame's
/// edge stays a hole (for Telea). The sky, the storm base and the horizon lie in rows, so a
/// funnel's hole takes its row's sky, not the cloud above it.
void fillRows(ImageF& img, cv::Mat& hole, int y0, int y1) {
    constexpr int kSide = 3;  // pixels averaged each side: one noisy pixel does not streak the row
    const int W = img.width();
    for (int y = y0; y <= y1; ++y) {
        const uint8_t* h = hole.ptr<uint8_t>(y);
        for (int x = 0; x < W;) {
            if (!h[x]) {
                ++x;
                continue;
            }
            int e = x;
            while (e + 1 < W && h[e + 1]) ++e;
            if (x > 0 && e + 1 < W) {
                float left[3] = {0, 0, 0}, right[3] = {0, 0, 0};
                int nl = 0, nr = 0;
                for (int k = x - 1; k >= 0 && k >= x - kSide && !h[k]; --k, ++nl)
                    for (int c = 0; c < 3; ++c) left[c] += img.at(k, y, c);
                for (int k = e + 1; k < W && k <= e + kSide && !h[k]; ++k, ++nr)
                    for (int c = 0; c < 3; ++c) right[c] += img.at(k, y, c);
                for (int c = 0; c < 3; ++c) left[c] /= float(nl), right[c] /= float(nr);
                for (int k = x; k <= e; ++k) {
                    const float t = float(k - x + 1) / float(e - x + 2);
                    for (int c = 0; c < 3; ++c) img.at(k, y, c) = left[c] + (right[c] - left[c]) * t;
                    hole.ptr<uint8_t>(y)[k] = 0;
                }
            }
            x = e + 1;
        }
    }
}

/// True when `g` moves no corner of the box [x0, x1] x [y0, y1] by more than a twentieth of a
/// pixel: a steady camera's track is not exactly the identity, and resampling for that would
/// only blur the samples.
bool nearIdentity(const Affine2& g, int x0, int y0, int x1, int y1) {
    for (const double x : {double(x0), double(x1 + 1)})
        for (const double y : {double(y0), double(y1 + 1)}) {
            const Point2 q = g({x, y});
            if (std::abs(q.x - x) > 0.05 || std::abs(q.y - y) > 0.05) return false;
        }
    return true;
}

/// The most `g` moves a point of the box [x0, x1 + 1] x [y0, y1 + 1] along either axis (pixels):
/// its shift is affine, so largest at a corner.
double largestShift(const Affine2& g, int x0, int y0, int x1, int y1) {
    double d = 0;
    for (const double x : {double(x0), double(x1 + 1)})
        for (const double y : {double(y0), double(y1 + 1)}) {
            const Point2 q = g({x, y});
            d = std::max({d, std::abs(q.x - x), std::abs(q.y - y)});
        }
    return d;
}

/// How far (pixels, either axis) a sample's `sure` mask looks around each pixel.
constexpr int kSurePx = 2;

/// Per pixel of `remove`: 0 when every pixel within kSurePx of it along both axes is free and
/// inside the picture, 255 when every one is removed, 128 otherwise. A view that moves no point
/// by more than kSurePx - 1 pixels sees the pixel free (0) or not (255) without warping it.
Mask sureMask(const Mask& remove) {
    const int W = remove.width(), H = remove.height();
    // Per pixel the removed count over the (2 kSurePx + 1)^2 square, rows then columns (a square
    // that leaves the picture stays mixed).
    std::vector<int> rows(size_t(W) * size_t(H), 0);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            int n = 0;
            for (int k = std::max(0, x - kSurePx); k <= std::min(W - 1, x + kSurePx); ++k) n += remove.at(k, y) != 0;
            rows[size_t(y) * size_t(W) + size_t(x)] = n;
        }
    Mask out(W, H, 1, 128);
    constexpr int side = 2 * kSurePx + 1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (x < kSurePx || y < kSurePx || x + kSurePx >= W || y + kSurePx >= H) continue;  // stays mixed
            int n = 0;
            for (int k = y - kSurePx; k <= y + kSurePx; ++k) n += rows[size_t(k) * size_t(W) + size_t(x)];
            out.at(x, y) = n == 0 ? 0 : n == side * side ? 255 : 128;
        }
    return out;
}

struct Sample {
    int frame;
    ImageF image;  ///< linear RGB, 3 channels
    Mask remove;   ///< 255 = its funnel or dust
    Mask sure;     ///< sureMask(remove)
    Affine2 toReference;
};

/// Whether the target's pixel (x, y) lands through `g` on a free pixel of `s` (inside it, not on
/// its funnel or dust): sampleAt's test alone.
bool freeAt(const Sample& s, const Affine2& g, int x, int y) {
    const Point2 q = g({x + 0.5, y + 0.5});
    const int nx = int(std::floor(q.x)), ny = int(std::floor(q.y));
    return nx >= 0 && ny >= 0 && nx < s.remove.width() && ny < s.remove.height() && !s.remove.at(nx, ny);
}

/// Sample `s` where the target's pixel centre (x + 0.5, y + 0.5) lands through `g`, bilinear:
/// false when it lands outside the sample or on its own funnel or dust (nearest pixel).
bool sampleAt(const Sample& s, const Affine2& g, bool identity, int x, int y, float rgb[3]) {
    const int W = s.image.width(), H = s.image.height();
    if (identity) {
        if (s.remove.at(x, y)) return false;
        for (int c = 0; c < 3; ++c) rgb[c] = s.image.at(x, y, c);
        return true;
    }
    const Point2 q = g({x + 0.5, y + 0.5});
    const int nx = int(std::floor(q.x)), ny = int(std::floor(q.y));
    if (nx < 0 || ny < 0 || nx >= W || ny >= H || s.remove.at(nx, ny)) return false;
    const double fx = std::clamp(q.x - 0.5, 0.0, double(W - 1)), fy = std::clamp(q.y - 0.5, 0.0, double(H - 1));
    const int x0 = std::min(int(fx), W - 1), y0 = std::min(int(fy), H - 1);
    const int x1 = std::min(x0 + 1, W - 1), y1 = std::min(y0 + 1, H - 1);
    const float tx = float(fx - x0), ty = float(fy - y0);
    for (int c = 0; c < 3; ++c) {
        const float a = s.image.at(x0, y0, c) + (s.image.at(x1, y0, c) - s.image.at(x0, y0, c)) * tx;
        const float b = s.image.at(x0, y1, c) + (s.image.at(x1, y1, c) - s.image.at(x0, y1, c)) * tx;
        rgb[c] = a + (b - a) * ty;
    }
    return true;
}

}  // namespace

struct CleanPlateMaker::State {
    CleanPlateOptions options;
    std::vector<Sample> samples;
    Mask overlay;
    /// What a frame's plate replaces: its funnel's pixels (cleanPlateMask) and the overlay's.
    Mask removeOf(const Mask& silhouette) const {
        Mask m = cleanPlateMask(silhouette, options);
        if (overlay.width() == m.width() && overlay.height() == m.height())
            for (size_t i = 0; i < m.data().size(); ++i)
                if (overlay.data()[i]) m.data()[i] = 255;
        return m;
    }
};

void CleanPlateMaker::setOverlay(Mask overlay) { state_->overlay = std::move(overlay); }

CleanPlateMaker::CleanPlateMaker(const CleanPlateOptions& options) : state_(std::make_unique<State>()) {
    state_->options = options;
}
CleanPlateMaker::~CleanPlateMaker() = default;
CleanPlateMaker::CleanPlateMaker(CleanPlateMaker&&) noexcept = default;
CleanPlateMaker& CleanPlateMaker::operator=(CleanPlateMaker&&) noexcept = default;

namespace {

void checkSizes(int frame, const ImageF& image, const Mask& silhouette) {
    if (image.width() != silhouette.width() || image.height() != silhouette.height())
        throw InputError("clean plate: frame " + std::to_string(frame) + " is " + std::to_string(image.width()) + "x" +
                         std::to_string(image.height()) + " but its silhouette is " +
                         std::to_string(silhouette.width()) + "x" + std::to_string(silhouette.height()) +
                         " (expected the same working size)");
}

}  // namespace

void CleanPlateMaker::addSample(int frame, const ImageF& image, const Mask& silhouette, const Affine2& toReference) {
    checkSizes(frame, image, silhouette);
    if (!state_->samples.empty() &&
        (state_->samples.front().image.width() != image.width() || state_->samples.front().image.height() != image.height()))
        throw InputError("clean plate: frame " + std::to_string(frame) + " is " + std::to_string(image.width()) + "x" +
                         std::to_string(image.height()) + ", frame " + std::to_string(state_->samples.front().frame) +
                         " of the same shot " + std::to_string(state_->samples.front().image.width()) + "x" +
                         std::to_string(state_->samples.front().image.height()));
    ImageF rgb(image.width(), image.height(), 3);
    for (size_t i = 0; i < image.pixelCount(); ++i)
        for (size_t c = 0; c < 3; ++c)
            rgb.data()[i * 3 + c] = image.data()[i * size_t(image.channels()) + std::min<size_t>(c, size_t(image.channels()) - 1)];
    Mask remove = state_->removeOf(silhouette);
    Mask sure = sureMask(remove);
    state_->samples.push_back({frame, std::move(rgb), std::move(remove), std::move(sure), toReference});
}

namespace {

/// A sample seen from the frame being made: the target's pixel (continuous p) is the sample's
/// sample.toReference^-1(toReference(p)).
struct View {
    const Sample* sample;
    Affine2 g;
    bool identity;
    bool small;                 ///< moves no point of the hole's box by more than kSurePx - 1 pixels
    float gain[3] = {1, 1, 1};  ///< this frame's light over the sample's, around the hole

    /// sampleAt's free test for the target's pixel (x, y), from the sample's sure mask where that
    /// settles it.
    bool sees(int x, int y) const {
        if (identity) return !sample->remove.at(x, y);
        if (small) {
            const uint8_t c = sample->sure.at(x, y);
            if (c != 128) return c == 0;
        }
        return freeAt(*sample, g, x, y);
    }
};

/// The pixels a frame removes and their bounding box.
struct Hole {
    const Mask& remove;
    int x0, y0, x1, y1;
};

/// Each view's gain per channel: the frame's light over the sample's on a ring just outside the
/// pixels removed (both free there), so a sample filmed brighter or darker (exposure, a cloud's
/// shadow passing) does not print a patch of other light into the hole. The ring's pixels are
/// listed once for all the views, every kRingStride-th of them: a mean ratio needs no more.
void matchLight(const ImageF& image, const Hole& h, std::vector<View>& views) {
    const int W = image.width(), H = image.height();
    const int ringPx = std::max(2, int(std::lround(0.01 * W)));
    const Mask ring = dilateNear(h.remove, ringPx);
    std::vector<std::pair<int, int>> pixels;
    for (int y = std::max(0, h.y0 - ringPx); y <= std::min(H - 1, h.y1 + ringPx); ++y)
        for (int x = std::max(0, h.x0 - ringPx); x <= std::min(W - 1, h.x1 + ringPx); ++x)
            if (ring.at(x, y) && !h.remove.at(x, y)) pixels.emplace_back(x, y);
    constexpr size_t kRingStride = 4;
    for (size_t i = 0; i * kRingStride < pixels.size(); ++i) pixels[i] = pixels[i * kRingStride];
    pixels.resize((pixels.size() + kRingStride - 1) / kRingStride);
    for (View& view : views) {
        double sf[3] = {0, 0, 0}, ss[3] = {0, 0, 0};
        for (const auto& [x, y] : pixels) {
            float p[3];
            if (!sampleAt(*view.sample, view.g, view.identity, x, y, p)) continue;
            for (int c = 0; c < 3; ++c) sf[c] += image.at(x, y, c), ss[c] += p[c];
        }
        for (int c = 0; c < 3; ++c)
            if (ss[c] > 1e-6) view.gain[c] = float(std::clamp(sf[c] / ss[c], 0.5, 2.0));
    }
}

/// The removed pixels at least `need` views see free take their per-channel median (each view
/// scaled by its gain); the others are marked in `hole`. The views are counted first (View::sees,
/// mostly one read each): most pixels of a funnel that never leaves are holes, never resampled.
void medianFill(const Hole& h, const std::vector<View>& views, int need, ImageF& out, cv::Mat& hole,
                CleanPlateStats& st) {
    std::vector<float> v[3];
    for (auto& c : v) c.reserve(views.size());
    for (int y = h.y0; y <= h.y1; ++y)
        for (int x = h.x0; x <= h.x1; ++x) {
            if (!h.remove.at(x, y)) continue;
            ++st.removed;
            int seen = 0;
            for (const View& view : views) seen += view.sees(x, y);
            if (seen < need || views.empty()) {
                hole.at<uint8_t>(y, x) = 255;
                continue;
            }
            for (auto& c : v) c.clear();
            for (const View& view : views) {
                float p[3];
                if (!sampleAt(*view.sample, view.g, view.identity, x, y, p)) continue;
                for (int c = 0; c < 3; ++c) v[c].push_back(p[c] * view.gain[c]);
            }
            ++st.fromFrames;
            for (int c = 0; c < 3; ++c) {
                std::vector<float>& a = v[c];
                const size_t m = a.size() / 2;
                std::nth_element(a.begin(), a.begin() + long(m), a.end());
                float med = a[m];
                if (a.size() % 2 == 0) med = 0.5f * (med + *std::max_element(a.begin(), a.begin() + long(m)));
                out.at(x, y, c) = med;
            }
        }
}

/// Telea's method on 8-bit sRGB (OpenCV's inpainting of colour) over the holes left in `out`,
/// their box and a border wide enough for its neighbourhood; only the hole pixels are taken back.
void inpaintTelea(ImageF& out, const cv::Mat& hole, const Hole& h, double radius) {
    const int W = out.width(), H = out.height();
    int hx0 = W, hy0 = H, hx1 = -1, hy1 = -1;
    for (int y = h.y0; y <= h.y1; ++y)
        for (int x = h.x0; x <= h.x1; ++x)
            if (hole.at<uint8_t>(y, x)) hx0 = std::min(hx0, x), hy0 = std::min(hy0, y), hx1 = std::max(hx1, x), hy1 = std::max(hy1, y);
    const int pad = int(std::ceil(radius)) + 2;
    const cv::Rect box(std::max(0, hx0 - pad), std::max(0, hy0 - pad), 0, 0);
    const cv::Rect area(box.x, box.y, std::min(W, hx1 + pad + 1) - box.x, std::min(H, hy1 + pad + 1) - box.y);
    cv::Mat src(area.height, area.width, CV_8UC3), dst;
    for (int y = 0; y < area.height; ++y)
        for (int x = 0; x < area.width; ++x)
            for (int c = 0; c < 3; ++c) src.ptr<uint8_t>(y)[x * 3 + c] = srgbEncode8(out.at(area.x + x, area.y + y, c));
    cv::inpaint(src, hole(area), dst, radius, cv::INPAINT_TELEA);
    for (int y = 0; y < area.height; ++y)
        for (int x = 0; x < area.width; ++x)
            if (hole.at<uint8_t>(area.y + y, area.x + x))
                for (int c = 0; c < 3; ++c) out.at(area.x + x, area.y + y, c) = srgbTable()[dst.ptr<uint8_t>(y)[x * 3 + c]];
}

/// The fill fades into the frame's own pixels over the outer part of the margin (they are its
/// sky, not its funnel): no seam where the hole's edge was. Overlay pixels (a logo, a counter)
/// keep the fill whole: the frame's own pixels there are the overlay.
void featherInto(ImageF& out, const ImageF& image, const Hole& h, double marginFraction, const Mask* overlay) {
    const int W = out.width(), H = out.height();
    const float feather = float(std::max(1.0, 0.5 * marginFraction * W));
    // Over the hole's box and a pixel round it (free there, or the frame's edge): the distance to
    // the nearest free pixel is the same as over the whole frame.
    const int bx = std::max(0, h.x0 - 1), by = std::max(0, h.y0 - 1);
    const int bw = std::min(W - 1, h.x1 + 1) - bx + 1, bh = std::min(H - 1, h.y1 + 1) - by + 1;
    cv::Mat removed(bh, bw, CV_8U), distance;
    for (int y = 0; y < bh; ++y) std::copy(h.remove.row(by + y) + bx, h.remove.row(by + y) + bx + bw, removed.ptr<uint8_t>(y));
    cv::distanceTransform(removed, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    for (int y = h.y0; y <= h.y1; ++y)
        for (int x = h.x0; x <= h.x1; ++x) {
            const float d = distance.at<float>(y - by, x - bx);
            if (!h.remove.at(x, y) || d >= feather || (overlay && overlay->at(x, y))) continue;
            const float w = d / feather;
            for (int c = 0; c < 3; ++c) out.at(x, y, c) = image.at(x, y, c) + (out.at(x, y, c) - image.at(x, y, c)) * w;
        }
}

}  // namespace

ImageF CleanPlateMaker::make(int frame, const ImageF& image, const Mask& silhouette, const Affine2& toReference,
                             CleanPlateStats* stats) const {
    checkSizes(frame, image, silhouette);
    const CleanPlateOptions& o = state_->options;
    const int W = image.width(), H = image.height();
    const Mask remove = state_->removeOf(silhouette);
    const Mask& overlay = state_->overlay;
    const bool hasOverlay = overlay.width() == W && overlay.height() == H;
    int x0 = W, y0 = H, x1 = -1, y1 = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (remove.at(x, y)) x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
    ImageF out = image;
    CleanPlateStats st;
    if (x1 < 0) {
        if (stats) *stats = st;
        return out;
    }
    const Hole h{remove, x0, y0, x1, y1};
    std::vector<View> views;
    for (const Sample& s : state_->samples) {
        if (s.frame == frame || s.image.width() != W || s.image.height() != H) continue;
        const Affine2 g = s.toReference.inverse() * toReference;
        views.push_back({&s, g, nearIdentity(g, x0, y0, x1, y1), largestShift(g, x0, y0, x1, y1) <= kSurePx - 1});
    }
    matchLight(image, h, views);
    const int need = std::max(1, std::min<int>(o.minFrames, int(views.size())));
    cv::Mat hole(H, W, CV_8U, cv::Scalar(0));
    medianFill(h, views, need, out, hole, st);
    st.inpainted = st.removed - st.fromFrames;
    if (st.inpainted > 0 && o.inpaint == PlateInpaint::Rows) fillRows(out, hole, y0, y1);
    if (st.inpainted > 0 && cv::countNonZero(hole) > 0) inpaintTelea(out, hole, h, o.inpaintRadius);
    featherInto(out, image, h, o.marginFraction, hasOverlay ? &overlay : nullptr);
    if (stats) *stats = st;
    return out;
}

}  // namespace tornado
