// The 3D funnel: cross-section circles from the 2D fit, lofted with Catmull-Rom in height.
#include "tornado/shape/funnel_shape.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "tornado/core/error.h"

namespace tornado {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Cubic Hermite basis on t in [0,1] for values v0, v1 and end slopes s0, s1 already scaled by
// the interval length.
double hermite(double v0, double s0, double v1, double s1, double t) {
    const double t2 = t * t, t3 = t2 * t;
    return (2 * t3 - 3 * t2 + 1) * v0 + (t3 - 2 * t2 + t) * s0 + (-2 * t3 + 3 * t2) * v1 + (t3 - t2) * s1;
}
// d/dt of hermite().
double hermiteDt(double v0, double s0, double v1, double s1, double t) {
    const double t2 = t * t;
    return (6 * t2 - 6 * t) * v0 + (3 * t2 - 4 * t + 1) * s0 + (-6 * t2 + 6 * t) * v1 + (3 * t2 - 2 * t) * s1;
}

// Extremes over t in [0,1] of the Hermite cubic (roots of its derivative, a quadratic).
void hermiteRange(double v0, double s0, double v1, double s1, double& lo, double& hi) {
    lo = std::fmin(v0, v1);
    hi = std::fmax(v0, v1);
    // p(t) = v0 + s0 t + c2 t^2 + c3 t^3, so p'(t) = s0 + 2 c2 t + 3 c3 t^2.
    const double c2 = -3 * v0 - 2 * s0 + 3 * v1 - s1, c3 = 2 * v0 + s0 - 2 * v1 + s1;
    const double a = 3 * c3, b = 2 * c2, c = s0;
    double roots[2];
    int n = 0;
    if (std::fabs(a) < 1e-300) {
        if (std::fabs(b) > 1e-300) roots[n++] = -c / b;
    } else {
        const double disc = b * b - 4 * a * c;
        if (disc >= 0) {
            const double sq = std::sqrt(disc);
            roots[n++] = (-b - sq) / (2 * a);
            roots[n++] = (-b + sq) / (2 * a);
        }
    }
    for (int i = 0; i < n; ++i) {
        if (roots[i] <= 0 || roots[i] >= 1) continue;
        const double v = hermite(v0, s0, v1, s1, roots[i]);
        lo = std::fmin(lo, v);
        hi = std::fmax(hi, v);
    }
}

// Piecewise-linear sample of values[k] (at s = k/(n-1)) at normalised height s in [0,1].
double sampleProfile(const std::vector<double>& values, double s) {
    const int n = int(values.size());
    if (n == 1) return values[0];
    const double u = std::clamp(s, 0.0, 1.0) * (n - 1);
    const int k = std::min(int(u), n - 2);
    return values[k] + (values[k + 1] - values[k]) * (u - k);
}

/// An image point (column, row).
struct Pixel {
    double x = 0, y = 0;
    Pixel operator-(const Pixel& o) const { return {x - o.x, y - o.y}; }
    Pixel operator*(double s) const { return {x * s, y * s}; }
};

/// A level's outline points in the image, left and right.
struct LevelEdges {
    Pixel left, right;
};

/// A level's section on the plane Z = 0: the centre (X, Y) and radius of the points its edges see.
struct PlaneSection {
    double x = 0, y = 0, radius = 0;
};
PlaneSection planeSection(const LevelEdges& e, const FootageProjection& pr) {
    const Vec3 l = pr.onPlane(e.left.x, e.left.y), r = pr.onPlane(e.right.x, e.right.y);
    return {0.5 * (l.x + r.x), 0.5 * (l.y + r.y), std::max(0.0, 0.5 * (r.x - l.x))};
}

/// The edges at fractional level u (0 = the foot, size - 1 = the top), linear between levels.
LevelEdges edgesAtLevel(const std::vector<LevelEdges>& e, double u) {
    const int k = std::clamp(int(std::floor(u)), 0, int(e.size()) - 2);
    const double w = u - k;
    const LevelEdges &a = e[size_t(k)], &b = e[size_t(k + 1)];
    const auto mix = [w](const Pixel& p, const Pixel& q) { return Pixel{p.x + (q.x - p.x) * w, p.y + (q.y - p.y) * w}; };
    return {mix(a.left, b.left), mix(a.right, b.right)};
}

/// Where each level's edges must lie in the image for the revolved funnel's perspective outline
/// to be the fit's. A cross-section circle seen from below (or above) is an ellipse with
/// semi-axes a (half the level's width) and b (half the rows between its near and far rims):
/// along an outline whose outward normal is n, it reaches sqrt(a^2 nx^2 + b^2 ny^2) from its
/// centre where the fit's flat section reaches a |nx|. On the steep sides the two agree; on the
/// flare's underside and its top the ellipse pokes out by up to b (a few pixels for a funnel
/// kilometres away seen from below its top). Each edge is moved in along n by that excess,
/// measured on the sections placed from the fit's own edges (times kSkinReach, below); the top
/// level's normal leans half up (its outline turns there into the flat top). The top's dome is
/// visibleTopLevel's. Without `perspective`, the fit's edges.
std::vector<LevelEdges> outlineEdges(const FunnelParams& p, const FootageProjection& pr, bool perspective) {
    // The volume's half-opacity outline reaches further than its surface where the view grazes
    // the flare's top and underside (its soft skin and fBm seen along a long chord) than on the
    // steep sides, where the density's calibration (the wall's offset) puts it on the radius. So
    // the edges move in twice the geometric excess: once leaves the render's outline past the
    // silhouette's there, three times overshoots (docs/benchmarks.md, the look one change at a time).
    constexpr double kSkinReach = 2;
    const int levels = p.segments() + 1;
    std::vector<LevelEdges> e(static_cast<size_t>(levels));
    for (int k = 0; k < levels; ++k) {
        const double row = p.y - k * p.height / p.segments();
        e[size_t(k)] = {{p.x + p.left[size_t(k)], row}, {p.x + p.right[size_t(k)], row}};
    }
    if (!perspective) return e;
    std::vector<LevelEdges> moved = e;
    for (int k = 0; k < levels; ++k) {
        const LevelEdges& c = e[size_t(k)];
        const PlaneSection s = planeSection(c, pr);
        const Vec3 centre{s.x, s.y, 0.0};
        const double radius = s.radius;
        double nearCol, nearRow, farCol, farRow;
        if (!(radius > 0) || !pr.project(centre + Vec3{0, 0, radius}, nearCol, nearRow) ||
            !pr.project(centre - Vec3{0, 0, radius}, farCol, farRow))
            continue;
        double centreCol, centreRow;
        if (!pr.project(centre, centreCol, centreRow)) continue;
        // Perspective: the near half of the circle reaches further from the centre's row than the far
        // half (above the eye it reaches up, below it down).
        const double a = 0.5 * (c.right.x - c.left.x);
        const double bUp = std::max(0.0, centreRow - std::min(nearRow, farRow));
        const double bDown = std::max(0.0, std::max(nearRow, farRow) - centreRow);
        const LevelEdges& lo = e[size_t(std::max(0, k - 1))];
        const LevelEdges& hi = e[size_t(std::min(levels - 1, k + 1))];
        const auto shift = [&](Pixel tangent, double side, Pixel& point) {
            // Outward normal of the outline going up the funnel (rows grow downward): the
            // tangent turned toward -x on the left (side -1), +x on the right (side +1).
            Pixel n{-side * tangent.y, side * tangent.x};
            double len = std::sqrt(n.x * n.x + n.y * n.y);
            if (!(len > 0)) return;
            n = n * (1 / len);
            if (k == levels - 1) {
                n = Pixel{n.x, n.y - 1};
                len = std::sqrt(n.x * n.x + n.y * n.y);
                if (!(len > 0)) return;
                n = n * (1 / len);
            }
            const double b = n.y < 0 ? bUp : bDown;  // rows grow downward: n.y < 0 faces up
            const double excess = std::sqrt(a * a * n.x * n.x + b * b * n.y * n.y) - a * std::abs(n.x);
            point = point - n * (kSkinReach * excess);
        };
        shift(hi.left - lo.left, -1, moved[size_t(k)].left);
        shift(hi.right - lo.right, +1, moved[size_t(k)].right);
        // A level never turns inside out.
        if (!(moved[size_t(k)].right.x - moved[size_t(k)].left.x > 0.5 * (c.right.x - c.left.x)))
            moved[size_t(k)] = c;
    }
    return moved;
}

/// The highest row (smallest) the section's circle reaches in the image: its near rim seen from
/// below, its far rim from above. +inf when it is not in front of the camera.
double highestRow(const PlaneSection& s, const FootageProjection& pr) {
    double col, rowA, rowB;
    const Vec3 c{s.x, s.y, 0.0};
    if (!pr.project(c + Vec3{0, 0, s.radius}, col, rowA) || !pr.project(c - Vec3{0, 0, s.radius}, col, rowB))
        return std::numeric_limits<double>::infinity();
    return std::min(rowA, rowB);
}

/// Where the funnel's top must stop for its top circle to stay under the fit's top row. Seen from
/// below, a level's circle reaches b = a sin(elevation) rows above its own row, so a funnel that
/// widens upward (a flare, a cone) revolved up to the fit's top row pokes a dome of its top
/// sections' near rims above it: 15 px over a 116 px wide top seen 15 degrees up (the synthetic
/// default). Moving each edge in along the outline (outlineEdges) cannot take that dome in: the
/// top level would have to sink past the levels under it. So the top stops at the fractional level
/// u (0 = the foot, `levels - 1` = the fit's top) whose circle's highest row is the fit's top row,
/// its section taken from the edges there; the levels above u are dropped. Returns u (the top
/// level itself when its circle is under the row already).
double visibleTopLevel(const std::vector<LevelEdges>& e, const FootageProjection& pr, double topRow) {
    const auto reach = [&](double u) { return highestRow(planeSection(edgesAtLevel(e, u), pr), pr) - topRow; };
    const double top = double(e.size()) - 1;
    constexpr double kTolerancePx = 0.25;
    if (!(reach(top) < -kTolerancePx)) return top;
    // reach grows going down (each level lower, its rim no higher): bisect between the foot and the top.
    double lo = 0, hi = top;
    if (reach(lo) < 0) return top;  // even the foot's circle pokes above: nothing to gain
    for (int i = 0; i < 40; ++i) {
        const double mid = 0.5 * (lo + hi);
        (reach(mid) < 0 ? hi : lo) = mid;
    }
    return lo;
}

}  // namespace

Vec3 FootageProjection::onPlane(double col, double row) const {
    const Vec3 d = forward + (right * (col - cx) - up * (row - cy)) * (1.0 / focalPixels);
    if (std::abs(d.z) < 1e-12) return eye;  // a ray parallel to the plane (never for a real view)
    return eye + d * (-eye.z / d.z);
}

bool FootageProjection::project(const Vec3& p, double& col, double& row) const {
    const Vec3 d = p - eye;
    const double z = dot(d, forward);
    if (!(z > 0)) return false;
    col = cx + focalPixels * dot(d, right) / z;
    row = cy - focalPixels * dot(d, up) / z;
    return true;
}

FunnelShape FunnelShape::fromFit(const FunnelParams& fitted, const ShapeOptions& options, double metersPerPixel,
                                 int /*frame*/) {
    // A fit.json that does not keep every level kMinLevelWidthPixels wide (older files, and
    // extended sequences' blends) may hold a level whose edges meet or cross: the same projection
    // here, so no section has a zero radius.
    const FunnelParams p = fitted.withMinimumWidth();
    if (!p.valid() || p.segments() < 1 || p.right.size() != p.left.size())
        throw InputError("funnel parameters: found invalid values (height <= 0, NaN or fewer than 2 "
                         "levels), expected a valid fit");
    if (!(metersPerPixel > 0) || !std::isfinite(metersPerPixel))
        throw InputError("meters per pixel: found " + std::to_string(metersPerPixel) +
                         ", expected a finite number > 0");
    int levels = p.segments() + 1;
    std::vector<double> xs(size_t(levels), 0.0), ys(size_t(levels), 0.0), radii(size_t(levels), 0.0);
    if (options.projection) {
        std::vector<LevelEdges> edges = outlineEdges(p, *options.projection, options.perspectiveOutline);
        const double spacingRows = p.height / p.segments();
        std::vector<double> rows(static_cast<size_t>(levels));
        for (int k = 0; k < levels; ++k) rows[size_t(k)] = p.y - k * spacingRows;
        if (options.perspectiveOutline && !options.keepFitTop) {
            // The top circle under the fit's top row: the levels above the visible top dropped,
            // the top's section from the edges there (kept a quarter level above the one under it).
            const double u = visibleTopLevel(edges, *options.projection, p.y - p.height);
            const int below = int(std::ceil(u - 0.25)) - 1;
            if (u < levels - 1 && below >= 0) {
                const LevelEdges top = edgesAtLevel(edges, u);
                edges.resize(size_t(below + 1));
                edges.push_back(top);
                rows.resize(size_t(below + 1));
                rows.push_back(p.y - u * spacingRows);
                levels = int(edges.size());
                xs.assign(size_t(levels), 0.0), ys.assign(size_t(levels), 0.0), radii.assign(size_t(levels), 0.0);
            }
        }
        for (int k = 0; k < levels; ++k) {
            const PlaneSection s = planeSection(edges[size_t(k)], *options.projection);
            xs[k] = s.x, ys[k] = s.y, radii[k] = s.radius;
        }
        // The edges moved in keep the sections in order (a quarter of a level's spacing at least).
        for (int k = 1; k < levels; ++k) {
            const double row = rows[size_t(k)];
            const double spacing = options.projection->onPlane(p.x, row).y -
                                   options.projection->onPlane(p.x, row + spacingRows).y;
            ys[k] = std::max(ys[k], ys[k - 1] + 0.25 * spacing);
        }
    }
    double meanX = 0;
    for (int k = 0; k < levels; ++k) {
        if (!options.projection) {  // (with one: from the edges above)
            xs[k] = (p.centreX(k) - 0.5 * options.imageWidth) * metersPerPixel;
            ys[k] = k * p.height / p.segments() * metersPerPixel;
            radii[k] = std::max(0.0, 0.5 * p.width(k)) * metersPerPixel;
        }
        meanX += xs[k] / levels;
    }
    const double footY = ys[0];
    for (int k = levels - 1; k >= 0; --k) ys[k] -= footY;  // the foot on the ground
    // Depth variation: the X sway profile read a third of the height higher up, mirrored at the
    // top (a triangle wave, so the profile stays continuous), centred on Z = 0 (see ShapeOptions).
    std::vector<double> zs(size_t(levels), 0.0);
    if (options.depthVariation != 0) {
        std::vector<double> sway(static_cast<size_t>(levels), 0.0);
        for (int k = 0; k < levels; ++k) sway[k] = xs[k] - meanX;
        double meanZ = 0;
        for (int k = 0; k < levels; ++k) {
            double u = double(k) / (levels - 1) + 1.0 / 3.0;
            if (u > 1) u = 2 - u;
            zs[k] = options.depthVariation * sampleProfile(sway, u);
            meanZ += zs[k] / levels;
        }
        for (double& z : zs) z -= meanZ;
    }
    std::vector<CrossSection> sections;
    for (int k = 0; k < levels; ++k) sections.push_back({Vec3{xs[k], ys[k], zs[k]}, radii[k]});
    FunnelShape shape = fromSections(std::move(sections));
    if (options.projection && options.perspectiveOutline && options.keepFitTop) {
        // The fit's top row's ray met at the top section's depth (the edges moved in can leave
        // the section's centre a few rows under the row itself).
        const FootageProjection& pr = *options.projection;
        const Vec3 d = pr.forward - pr.up * ((p.y - p.height - pr.cy) / pr.focalPixels);
        const Vec3& c = shape.sections().back().centre;
        const double t = std::abs(d.z) > 1e-12 ? (c.z - pr.eye.z) / d.z : 0;
        shape.setView(pr.eye - Vec3{0, footY, 0}, Vec3{c.x, pr.eye.y + d.y * t - footY, c.z});
    }
    return shape;
}

FunnelShape FunnelShape::fromSections(std::vector<CrossSection> sections) {
    if (sections.size() < 2)
        throw InputError("funnel sections: found " + std::to_string(sections.size()) +
                         ", expected at least 2");
    for (size_t k = 0; k < sections.size(); ++k) {
        const CrossSection& c = sections[k];
        const std::string where = "funnel section " + std::to_string(k) + ": ";
        if (!std::isfinite(c.centre.x) || !std::isfinite(c.centre.y) || !std::isfinite(c.centre.z) ||
            !std::isfinite(c.radius) || c.radius < 0)
            throw InputError(where + "found a NaN/infinite value or a negative radius, expected finite "
                             "values and radius >= 0");
        if (k > 0 && !(c.centre.y > sections[k - 1].centre.y))
            throw InputError(where + "found Y = " + std::to_string(c.centre.y) + ", expected Y > " +
                             std::to_string(sections[k - 1].centre.y) + " (strictly increasing)");
    }
    FunnelShape s;
    s.sections_ = std::move(sections);
    const size_t n = s.sections_.size();
    s.centreTangent_.resize(n);
    s.radiusTangent_.resize(n);
    for (size_t k = 0; k < n; ++k) {
        // Catmull-Rom tangents for non-uniform knots in Y: central difference, one-sided at the ends.
        const size_t a = k == 0 ? 0 : k - 1, b = k + 1 == n ? k : k + 1;
        const CrossSection &lo = s.sections_[a], &hi = s.sections_[b];
        const double dy = hi.centre.y - lo.centre.y;
        s.centreTangent_[k] = (hi.centre - lo.centre) / dy;
        s.centreTangent_[k].y = 1;
        s.radiusTangent_[k] = (hi.radius - lo.radius) / dy;
    }
    return s;
}

double FunnelShape::bottomY() const { return sections_.empty() ? 0 : sections_.front().centre.y; }
double FunnelShape::topY() const { return sections_.empty() ? 0 : sections_.back().centre.y; }

int FunnelShape::segmentAt(double y, double& t, double& h) const {
    TORNADO_CHECK(sections_.size() >= 2);
    const double yc = std::clamp(y, bottomY(), topY());
    // First section strictly above yc (upper_bound), minus one, kept inside [0, n-2].
    auto it = std::upper_bound(sections_.begin(), sections_.end(), yc,
                               [](double v, const CrossSection& c) { return v < c.centre.y; });
    const int k = std::clamp(int(it - sections_.begin()) - 1, 0, int(sections_.size()) - 2);
    h = sections_[k + 1].centre.y - sections_[k].centre.y;
    t = std::clamp((yc - sections_[k].centre.y) / h, 0.0, 1.0);
    return k;
}

Vec3 FunnelShape::centreAt(double y) const {
    double t, h;
    const int k = segmentAt(y, t, h);
    const CrossSection &a = sections_[k], &b = sections_[k + 1];
    const Vec3 &ta = centreTangent_[k], &tb = centreTangent_[k + 1];
    return {hermite(a.centre.x, ta.x * h, b.centre.x, tb.x * h, t), std::clamp(y, bottomY(), topY()),
            hermite(a.centre.z, ta.z * h, b.centre.z, tb.z * h, t)};
}

double FunnelShape::radiusAt(double y) const {
    double t, h;
    const int k = segmentAt(y, t, h);
    const double r = hermite(sections_[k].radius, radiusTangent_[k] * h, sections_[k + 1].radius,
                             radiusTangent_[k + 1] * h, t);
    return std::max(0.0, r);
}

Vec3 FunnelShape::centreSlopeAt(double y) const {
    double t, h;
    const int k = segmentAt(y, t, h);
    const CrossSection &a = sections_[k], &b = sections_[k + 1];
    const Vec3 &ta = centreTangent_[k], &tb = centreTangent_[k + 1];
    return {hermiteDt(a.centre.x, ta.x * h, b.centre.x, tb.x * h, t) / h, 1,
            hermiteDt(a.centre.z, ta.z * h, b.centre.z, tb.z * h, t) / h};
}

double FunnelShape::radiusSlopeAt(double y) const {
    double t, h;
    const int k = segmentAt(y, t, h);
    return hermiteDt(sections_[k].radius, radiusTangent_[k] * h, sections_[k + 1].radius,
                     radiusTangent_[k + 1] * h, t) / h;
}

double FunnelShape::signedDistance(const Vec3& p) const {
    // Implicit wall F(p) = |p_xz - c(y)| - r(y), divided by |grad F| for a first-order distance,
    // then combined with the two caps like a capped cylinder.
    const double yc = std::clamp(p.y, bottomY(), topY());
    const Vec3 c = centreAt(yc), dc = centreSlopeAt(yc);
    const double dx = p.x - c.x, dz = p.z - c.z, rho = std::hypot(dx, dz);
    const double nx = rho > 0 ? dx / rho : 1, nz = rho > 0 ? dz / rho : 0;
    const double dFdy = -(nx * dc.x + nz * dc.z) - radiusSlopeAt(yc);
    const double wall = (rho - radiusAt(yc)) / std::sqrt(1 + dFdy * dFdy);
    const double cap = std::max(bottomY() - p.y, p.y - topY());
    return std::min(std::max(wall, cap), 0.0) + std::hypot(std::max(wall, 0.0), std::max(cap, 0.0));
}

BBox3 FunnelShape::bounds() const {
    BBox3 box;
    if (sections_.size() < 2) return box;
    double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};  // X and Z
    for (size_t k = 0; k + 1 < sections_.size(); ++k) {
        const CrossSection &a = sections_[k], &b = sections_[k + 1];
        const double h = b.centre.y - a.centre.y;
        const double sa = radiusTangent_[k] * h, sb = radiusTangent_[k + 1] * h;
        const Vec3 ta = centreTangent_[k] * h, tb = centreTangent_[k + 1] * h;
        // Exact extremes of c - r, c + r and c (where r clamps to 0) over the segment, per axis.
        for (int axis = 0; axis < 2; ++axis) {
            const int i = axis == 0 ? 0 : 2;
            const double ca = a.centre[i], cb = b.centre[i], da = ta[i], db = tb[i];
            double l, u;
            hermiteRange(ca - a.radius, da - sa, cb - b.radius, db - sb, l, u);
            lo[axis] = std::fmin(lo[axis], l);
            hermiteRange(ca + a.radius, da + sa, cb + b.radius, db + sb, l, u);
            hi[axis] = std::fmax(hi[axis], u);
            hermiteRange(ca, da, cb, db, l, u);
            lo[axis] = std::fmin(lo[axis], l);
            hi[axis] = std::fmax(hi[axis], u);
        }
    }
    box.expand(Vec3{lo[0], bottomY(), lo[1]});
    box.expand(Vec3{hi[0], topY(), hi[1]});
    return box;
}

TriangleMesh loftMesh(const FunnelShape& shape, int rings, int segments) {
    if (rings < 2 || segments < 3)
        throw InputError("loft mesh: found " + std::to_string(rings) + " rings and " +
                         std::to_string(segments) + " segments, expected rings >= 2 and segments >= 3");
    TriangleMesh mesh;
    const double y0 = shape.bottomY(), y1 = shape.topY();
    // No ring collapses to a point (its faces would have zero area): a section may have radius 0
    // and the Catmull-Rom radius can dip to 0 between sections, so rings keep at least 1e-3 of
    // the widest section's radius (1e-4 of the height when every section has radius 0).
    double widest = 0;
    for (const CrossSection& c : shape.sections()) widest = std::max(widest, c.radius);
    const double minRing = widest > 0 ? 1e-3 * widest : 1e-4 * std::max(y1 - y0, 1e-3);
    for (int i = 0; i < rings; ++i) {
        const double y = i + 1 == rings ? y1 : y0 + (y1 - y0) * i / (rings - 1);
        const Vec3 c = shape.centreAt(y);
        const double r = std::max(shape.radiusAt(y), minRing);
        for (int j = 0; j < segments; ++j) {
            const double a = 2 * kPi * j / segments;
            mesh.vertices.push_back({c.x + r * std::cos(a), y, c.z + r * std::sin(a)});
        }
    }
    const int bottom = int(mesh.vertices.size());
    mesh.vertices.push_back(shape.centreAt(y0));
    mesh.vertices.push_back(shape.centreAt(y1));
    const int top = bottom + 1;
    auto v = [segments](int i, int j) { return i * segments + (j % segments); };
    for (int i = 0; i + 1 < rings; ++i)
        for (int j = 0; j < segments; ++j) {
            // Up x around = outward (Y x Z = X at angle 0).
            mesh.triangles.push_back({v(i, j), v(i + 1, j), v(i, j + 1)});
            mesh.triangles.push_back({v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)});
        }
    for (int j = 0; j < segments; ++j) {
        mesh.triangles.push_back({bottom, v(0, j), v(0, j + 1)});
        mesh.triangles.push_back({top, v(rings - 1, j + 1), v(rings - 1, j)});
    }
    return mesh;
}

}  // namespace tornado
