// The cloud deck above the funnel (cloud_deck.h): an fBm-billowed slab whose underside dips into
// a rotating wall cloud around the funnel's top.
#include "tornado/fields/cloud_deck.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "tornado/fields/funnel_density.h"

namespace tornado {

namespace {

constexpr double kTwoPi = 6.28318530717958647692;

inline double smooth01(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3 - 2 * t);
}

inline double floorDiv8(double v) { return std::floor(v / kLeafDim) * kLeafDim; }

}  // namespace

const OptionTable<DeckParams>& deckTable() {
    static const OptionTable<DeckParams> t = [] {
        using D = DeckParams;
        OptionTable<D> t("deck");
        t.value("enabled", &D::enabled, "bake the storm base above the funnel (its own VDB sequence, deck.####.vdb)");
        t.value("voxel_size_m", &D::voxelSizeMeters, "the deck's voxel (m)", {1, 200}, "--deck-voxel-size");
        t.value("width_m", &D::widthMeters, "extent along X (m)", {10, 1e5}, "--deck-width");
        t.value("depth_m", &D::depthMeters, "extent along Z (m)", {10, 1e5}, "--deck-depth");
        t.value("offset_x_m", &D::offsetXMeters, "the deck's centre from the funnel's top, X (m)", {-1e5, 1e5});
        t.value("behind_m", &D::behindMeters,
                "how far the deck reaches behind the funnel's top (m; the rest of depth_m is toward the camera, on +Z)",
                {-1e5, 1e5});
        t.value("rise_fraction", &D::riseFraction, "flat base above the funnel's top (fraction of its height)",
                {0, 2});
        t.value("thickness_m", &D::thicknessMeters, "base to top (m)", {1, 1e4});
        t.value("billow_m", &D::billowMeters, "fBm displacement of the underside (m)", {0, 1e4});
        t.value("feature_m", &D::featureMeters, "the billows' first octave (m)", {1, 1e5});
        t.section("fbm", &D::fbm, fbmTable(), "deck");
        t.value("density", &D::density, "peak density", {0, 1e3}, "--deck-density");
        t.value("edge_m", &D::edgeMeters, "soft underside and top (m)", {0.1, 1e4});
        t.value("wall_radius_scale", &D::wallRadiusScale, "wall cloud radius / the funnel's top radius", {1, 100});
        t.value("spin_rad_per_s", &D::spinRadPerSecond, "the wall cloud's angular speed (rad/s)", {0, 10});
        t.value("drift_m_per_s", &D::driftMetersPerSecond, "the deck's texture drift along +X (m/s)", {-100, 100});
        t.value("evolve_m_per_s", &D::evolveMetersPerSecond, "how fast the billows change (m/s)", {0, 1000});
        t.value("seed", &D::seed, "noise seed", {}, "--deck-seed");
        return t;
    }();
    return t;
}

CloudDeck::CloudDeck(const DeckParams& params, const Vec3& funnelTop, double topRadius, double topFade, double sign,
                     double timeSeconds, double inCloudFraction)
    : p_(params), top_(funnelTop), rt_(std::max(topRadius, 1.0)), sign_(sign), time_(timeSeconds) {
    const double H = funnelTop.y;
    overlap_ = inCloudFraction > 0 ? 0 : topFade * H;
    base_ = H + p_.riseFraction * H;
    under_ = std::make_unique<Fbm>(p_.fbm, hashMix(p_.seed * 97 + 1));
    over_ = std::make_unique<Fbm>(p_.fbm, hashMix(p_.seed * 97 + 2));
    FbmParams fine = p_.fbm;
    fine.octaves = std::min(2.0, fine.octaves);
    detail_ = std::make_unique<Fbm>(fine, hashMix(p_.seed * 97 + 3));
    const double amp = under_->amplitudeBound();
    lowest_ = std::min(H - overlap_, base_ - p_.billowMeters * amp);
    highest_ = base_ + p_.thicknessMeters + 0.5 * p_.billowMeters * over_->amplitudeBound();
    const double cx = funnelTop.x + p_.offsetXMeters, cz = funnelTop.z - p_.behindMeters + 0.5 * p_.depthMeters;
    bounds_.expand(Vec3{cx - 0.5 * p_.widthMeters, lowest_, cz - 0.5 * p_.depthMeters});
    bounds_.expand(Vec3{cx + 0.5 * p_.widthMeters, highest_, cz + 0.5 * p_.depthMeters});
}

CloudDeck::~CloudDeck() = default;

void CloudDeck::heights(double x, double z, double& bottom, double& top) const {
    const double dx = x - top_.x, dz = z - top_.z, r = std::sqrt(dx * dx + dz * dz);
    const double Rw = p_.wallRadiusScale * rt_;
    // The wall cloud turns with the vortex (its texture at angle theta now stood at theta - phi),
    // fading out beyond twice its radius; the whole deck drifts and evolves.
    const double phi = sign_ * p_.spinRadPerSecond * time_ * (1 - smooth01((r - Rw) / Rw));
    const double c = std::cos(phi), s = std::sin(phi);
    // theta = atan2(-z, x) counter-clockwise seen from +Y: turning back by phi.
    const double qx = c * dx - s * dz + top_.x - p_.driftMetersPerSecond * time_;
    const double qz = s * dx + c * dz + top_.z;
    const double inv = 1 / p_.featureMeters, w = p_.evolveMetersPerSecond * time_ * inv;
    // Flat at its lowest over the funnel's top and a half radius beyond (the top ring's near side,
    // which a camera below sees above the fitted top row, stays inside it), then up to the base.
    const double wall = smooth01((r - 1.5 * rt_) / std::max(Rw - 1.5 * rt_, 1e-6));
    const double amp = p_.billowMeters * smooth01((r - rt_) / rt_);
    bottom = (top_.y - overlap_) + (base_ - (top_.y - overlap_)) * wall + amp * (*under_)(float(qx * inv), float(w), float(qz * inv));
    top = base_ + p_.thicknessMeters + 0.5 * p_.billowMeters * (*over_)(float(qx * inv + 17.3), float(w), float(qz * inv));
}

float CloudDeck::densityAt(const Vec3& p, double bottom, double top) const {
    if (p.y < bottom || p.y > top) return 0.f;
    // The wall cloud is denser than the deck and its underside sharper, so the funnel's top fades
    // out inside it (tornado_look.md: the funnel emerges from the lowered wall cloud).
    const double dx = p.x - top_.x, dz = p.z - top_.z, r = std::sqrt(dx * dx + dz * dz);
    const double near = 1 - smooth01((r - 1.5 * rt_) / std::max((p_.wallRadiusScale - 1.5) * rt_, 1e-6));
    // (A wall cloud that does not hang over the funnel, inCloudFraction, keeps a soft underside.)
    const double sharp = overlap_ > 0 ? std::min(p_.edgeMeters, 0.5 * overlap_) : 0.5 * p_.edgeMeters;
    const double e = p_.edgeMeters + (sharp - p_.edgeMeters) * near;
    double d = smooth01((p.y - bottom) / e) * smooth01((top - p.y) / e) * (1 + near);
    // Detail near the underside (above it the deck is opaque anyway): 3-D lumps of a fifth the size.
    // Its weight fades out smoothly (a cut-off would be a step in the density).
    if (p.y < bottom + 3 * e) {
        const double inv = 5 / p_.featureMeters, w = 1 - smooth01((p.y - bottom) / (3 * e));
        const double lump = std::clamp(0.5 + (*detail_)(float(p.x * inv), float(p.y * inv), float(p.z * inv)), 0.0, 1.0);
        d *= 1 - 0.3 * w * (1 - lump);
    }
    // A soft horizontal edge (a tenth of the smaller extent).
    const double fx = std::min(p.x - bounds_.min.x, bounds_.max.x - p.x), fz = std::min(p.z - bounds_.min.z, bounds_.max.z - p.z);
    const double ramp = 0.1 * std::min(p_.widthMeters, p_.depthMeters);
    d *= smooth01(std::min(fx, fz) / ramp);
    return float(p_.density * d);
}

float CloudDeck::density(const Vec3& p) const {
    if (!bounds_.contains(p)) return 0.f;
    double bottom, top;
    heights(p.x, p.z, bottom, top);
    return densityAt(p, bottom, top);
}

float CloudDeck::maxDensity(const BBox3& box) const {
    if (box.empty() || box.max.x < bounds_.min.x || box.min.x > bounds_.max.x || box.max.y < bounds_.min.y ||
        box.min.y > bounds_.max.y || box.max.z < bounds_.min.z || box.min.z > bounds_.max.z)
        return 0.f;
    return float(2 * p_.density);  // the wall cloud's
}

double CloudDeck::estimateGridBytes(double vs, double pad) const {
    // The slab's voxels (its thickness plus the billows), 4 bytes each, leaves half full.
    const double columns = (p_.widthMeters + 2 * pad) * (p_.depthMeters + 2 * pad) / (vs * vs);
    return 2.0 * columns * ((highest_ - lowest_) / vs + 2) * 4.0;
}

namespace {

/// The deck's bake: underside and top per voxel column, tabulated once, give each leaf column's
/// height range (candidate leaves) and each voxel's density without evaluating the billows again.
class DeckBaker : public SourceBaker {
public:
    DeckBaker(const CloudDeck& deck, double vs, double pad) : deck_(deck), vs_(vs) {
        BBox3 b = deck.bounds();
        b.pad(pad);
        x0_ = int(floorDiv8(std::ceil(b.min.x / vs)));
        z0_ = int(floorDiv8(std::ceil(b.min.z / vs)));
        nx_ = int(floorDiv8(std::floor(b.max.x / vs))) - x0_ + kLeafDim;
        nz_ = int(floorDiv8(std::floor(b.max.z / vs))) - z0_ + kLeafDim;
        bottom_.assign(size_t(nx_) * size_t(nz_), 0.0);
        top_.assign(bottom_.size(), -1.0);
        tbb::parallel_for(0, nx_, [&](int i) {
            for (int k = 0; k < nz_; ++k) {
                double lo, hi;
                deck_.heights((x0_ + i) * vs_, (z0_ + k) * vs_, lo, hi);
                bottom_[size_t(i) * nz_ + k] = lo;
                top_[size_t(i) * nz_ + k] = hi;
            }
        });
        // Leaves: every leaf column, the rows its voxels' [bottom, top] reach.
        const int lx = nx_ / kLeafDim, lz = nz_ / kLeafDim;
        std::vector<std::vector<LeafOrigin>> per(static_cast<size_t>(lx));
        tbb::parallel_for(0, lx, [&](int a) {
            for (int c = 0; c < lz; ++c) {
                double lo = 1e300, hi = -1e300;
                for (int i = 0; i < kLeafDim; ++i)
                    for (int k = 0; k < kLeafDim; ++k) {
                        const size_t n = size_t(a * kLeafDim + i) * nz_ + size_t(c * kLeafDim + k);
                        lo = std::min(lo, bottom_[n]);
                        hi = std::max(hi, top_[n]);
                    }
                const int y0 = int(floorDiv8(std::floor(lo / vs_))), y1 = int(floorDiv8(std::ceil(hi / vs_)));
                for (int y = y0; y <= y1; y += kLeafDim)
                    per[size_t(a)].push_back(LeafOrigin{x0_ + a * kLeafDim, y, z0_ + c * kLeafDim});
            }
        });
        for (auto& v : per) leaves_.insert(leaves_.end(), v.begin(), v.end());
    }

    std::vector<LeafOrigin> candidateLeaves() const override { return leaves_; }

    void addLeaf(const LeafOrigin& o, float* values) const override {
        for (int x = 0; x < kLeafDim; ++x)
            for (int z = 0; z < kLeafDim; ++z) {
                const size_t n = size_t(o.x - x0_ + x) * nz_ + size_t(o.z - z0_ + z);
                const double lo = bottom_[n], hi = top_[n];
                for (int y = 0; y < kLeafDim; ++y) {
                    const Vec3 p{(o.x + x) * vs_, (o.y + y) * vs_, (o.z + z) * vs_};
                    if (p.y < lo || p.y > hi) continue;
                    values[leafOffset(x, y, z)] += deck_.densityAt(p, lo, hi);  // = density(p)
                }
            }
    }

private:
    const CloudDeck& deck_;
    double vs_;
    int x0_ = 0, z0_ = 0, nx_ = 0, nz_ = 0;
    std::vector<double> bottom_, top_;
    std::vector<LeafOrigin> leaves_;
};

}  // namespace

std::unique_ptr<SourceBaker> CloudDeck::baker(double voxelMeters, double padMeters) const {
    return std::make_unique<DeckBaker>(*this, voxelMeters, padMeters);
}

}  // namespace tornado
