#include "tornado/look/plate_colour.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"

namespace tornado {

namespace {

using json = nlohmann::json;

Vec3 clamp01(const Vec3& c) {
    return {std::clamp(c.x, 0.0, 1.0), std::clamp(c.y, 0.0, 1.0), std::clamp(c.z, 0.0, 1.0)};
}

}  // namespace

std::map<int, PlateRows> readPlateRows(const std::string& reportPath) {
    std::map<int, PlateRows> rows;
    try {
        const json report = json::parse(readTextFile(reportPath));
        for (const json& f : report.at("frames"))
            rows[f.at("frame").get<int>()] = {f.value("cloud_base_row", -1.0), f.value("ground_row", -1.0)};
    } catch (const json::exception& e) {
        throw InputError(reportPath + ": cannot read the frames' cloud-base and ground rows: " + e.what());
    }
    return rows;
}

PlateColour::PlateColour(const ImageF& img, const Mask& mask, const FootageProjection& projection, const PlateLook& look,
                         double cloudBaseRow, double groundRow, int frame, const PlateColourOptions& o)
    : width_(img.width()), height_(img.height()), projection_(projection), deck_(clamp01(look.deck.linear)),
      ground_(clamp01(look.ground.linear)), cloudBaseRow_(cloudBaseRow), groundRow_(groundRow), funnel_(o.funnel),
      toFrame_(o.toFrame) {
    const std::string where = "frame " + std::to_string(frame) + ": ";
    if (cloudBaseRow_ >= 0)
        deckLowestRow_ = std::max(0, int(std::floor(cloudBaseRow_)) - plateRegionMarginRows(height_));
    if (img.channels() < 3)
        throw InputError(where + "the plate has " + std::to_string(img.channels()) + " channel(s), expected RGB");
    if (mask.width() != width_ || mask.height() != height_)
        throw InputError(where + "the plate is " + std::to_string(width_) + "x" + std::to_string(height_) +
                         " but its silhouette is " + std::to_string(mask.width()) + "x" + std::to_string(mask.height()) +
                         " (expected the same working size)");
    // 3x3 box filter over the pixels on the same side of the silhouette's edge (the funnel's edge
    // pixels must not take the sky's colour), clamped at the borders, in a fixed order.
    rgb_.assign(size_t(width_) * size_t(height_) * 3, 0.f);
    const int nc = img.channels();
    for (int y = 0; y < height_; ++y)
        for (int x = 0; x < width_; ++x) {
            float sum[3] = {0, 0, 0};
            int n = 0;
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    const int xx = x + dx, yy = y + dy;
                    if (!img.inside(xx, yy) || (mask.at(xx, yy) != 0) != (mask.at(x, y) != 0)) continue;
                    const float* p = img.row(yy) + size_t(xx) * size_t(nc);
                    for (int c = 0; c < 3; ++c) sum[c] += p[c];
                    ++n;
                }
            float* q = rgb_.data() + (size_t(y) * size_t(width_) + size_t(x)) * 3;
            for (int c = 0; c < 3; ++c) q[c] = sum[c] / float(n);
        }
    // Spans of every row; rows without any (within edgeRows of the silhouette's ends) use the
    // nearest row that has some.
    std::vector<int> ownFirst(size_t(height_), 0), ownCount(size_t(height_), 0);
    for (int y = 0; y < height_; ++y) {
        ownFirst[size_t(y)] = int(spans_.size());
        for (int x = 0; x < width_;) {
            if (!mask.at(x, y)) {
                ++x;
                continue;
            }
            const int x0 = x;
            while (x < width_ && mask.at(x, y)) ++x;
            spans_.push_back({x0, x - 1});
        }
        ownCount[size_t(y)] = int(spans_.size()) - ownFirst[size_t(y)];
    }
    rowFirst_ = ownFirst;
    rowCount_ = ownCount;
    rowOwn_.assign(size_t(height_), 0);
    for (int y = 0; y < height_; ++y) rowOwn_[size_t(y)] = ownCount[size_t(y)] > 0;
    rowEdge_.assign(size_t(height_), 0.0);
    for (int y = 0; y < height_; ++y) {
        if (ownCount[size_t(y)] == 0)
            for (int d = 1; d <= o.edgeRows; ++d) {
                const int cand[2] = {y - d, y + d};
                const auto hit = std::find_if(cand, cand + 2, [&](int r) { return r >= 0 && r < height_ && ownCount[size_t(r)] > 0; });
                if (hit == cand + 2) continue;
                rowFirst_[size_t(y)] = ownFirst[size_t(*hit)];
                rowCount_[size_t(y)] = ownCount[size_t(*hit)];
                break;
            }
        if (rowCount_[size_t(y)] == 0) continue;
        const Span& a = spans_[size_t(rowFirst_[size_t(y)])];
        const Span& b = spans_[size_t(rowFirst_[size_t(y)] + rowCount_[size_t(y)] - 1)];
        rowEdge_[size_t(y)] = o.edgePixels > 0 ? o.edgePixels : std::max(3.0, 0.5 * (b.x1 - a.x0 + 1));
    }
}

Vec3 PlateColour::plate(int x, int y) const {
    const float* q = rgb_.data() + (size_t(y) * size_t(width_) + size_t(x)) * 3;
    return clamp01({q[0], q[1], q[2]});
}

Vec3 PlateColour::colourAtPixel(double col, double row) const {
    if (!std::isfinite(col) || !std::isfinite(row)) return deck_;
    const double ry = std::floor(row), cx = std::floor(col);
    const bool inside = ry >= 0 && ry < height_ && cx >= 0 && cx < width_;
    if (funnel_ && ry >= 0 && ry < height_) {
        const int y = int(ry);
        const int n = rowCount_[size_t(y)];
        if (n > 0) {
            // The nearest silhouette pixel on this row (0 away when inside a span).
            double best = std::numeric_limits<double>::infinity();
            int bestX = 0;
            for (int k = 0; k < n; ++k) {
                const Span& s = spans_[size_t(rowFirst_[size_t(y)] + k)];
                const double x = std::clamp(cx, double(s.x0), double(s.x1));
                if (std::fabs(x - cx) < best) best = std::fabs(x - cx), bestX = int(x);
            }
            if (best <= rowEdge_[size_t(y)]) return plate(bestX, y);
        }
    }
    if (cloudBaseRow_ >= 0 && row < cloudBaseRow_) {
        if (!inside) return deck_;
        int x = int(cx);
        const int y = funnel_ ? int(ry) : std::min(int(ry), deckLowestRow_);
        if (!funnel_ && rowOwn_[size_t(y)]) {
            // The funnel followed up into the cloud is not cloud: the deck there takes the cloud
            // beside it (the nearer side of the span it falls in), never the funnel's colour.
            for (int k = 0; k < rowCount_[size_t(y)]; ++k) {
                const Span& s = spans_[size_t(rowFirst_[size_t(y)] + k)];
                if (x < s.x0 || x > s.x1) continue;
                const bool leftOk = s.x0 > 0, rightOk = s.x1 + 1 < width_;
                if (!leftOk && !rightOk) return deck_;
                x = leftOk && (!rightOk || x - s.x0 <= s.x1 - x) ? s.x0 - 1 : s.x1 + 1;
                break;
            }
        }
        return plate(x, y);
    }
    if (groundRow_ >= 0 && row >= groundRow_) return ground_;
    return deck_;
}

Vec3 PlateColour::colour(const Vec3& p) const {
    double col = 0, row = 0;
    if (!projection_.project(p, col, row)) return deck_;
    const Point2 q = toFrame_({col, row});
    return colourAtPixel(q.x, q.y);
}

}  // namespace tornado
