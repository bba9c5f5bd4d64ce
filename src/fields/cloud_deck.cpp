// The cloud deck above the funnel (cloud_deck.h): an fBm-billowed slab whose underside dips into
// a rotating wall cloud around the funnel's top.
#include "tornado/fields/cloud_deck.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "tornado/fields/funnel_density.h"
#include "tornado/fields/volume_layer.h"
#include "tornado/fields/wind_model.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

namespace {

constexpr double kTwoPi = 6.28318530717958647692;

inline double smooth01(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3 - 2 * t);
}

inline double floorDiv8(double v) { return std::floor(v / kLeafDim) * kLeafDim; }

// The lowering in front of the top: full over the top circle's width and to this many of its
// radii toward the eye, gone half a radius further.
constexpr double kLobeWidth = 1.1, kLobeDepth = 1.2, kLobeFade = 0.5;
constexpr double kLobeReach = kLobeDepth + kLobeFade;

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
                     double timeSeconds, double inCloudFraction, const std::optional<TopView>& view)
    : p_(params), top_(funnelTop), rt_(std::max(topRadius, 1.0)), sign_(sign), time_(timeSeconds) {
    // An eye within the lowering's reach in front of the top leaves it no plane to hang on.
    if (view && view->radius > 0 && view->eye.z > view->top.z + 2 * kLobeReach * view->radius) view_ = view;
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
    if (view_) {
        double planeY;
        lobeAt(view_->top.x, view_->top.z + kLobeReach * view_->radius, planeY);  // its lowest: the front
        lowest_ = std::min(lowest_, planeY);
    }
    highest_ = base_ + p_.thicknessMeters + 0.5 * p_.billowMeters * over_->amplitudeBound();
    const double cx = funnelTop.x + p_.offsetXMeters, cz = funnelTop.z - p_.behindMeters + 0.5 * p_.depthMeters;
    bounds_.expand(Vec3{cx - 0.5 * p_.widthMeters, lowest_, cz - 0.5 * p_.depthMeters});
    bounds_.expand(Vec3{cx + 0.5 * p_.widthMeters, highest_, cz + 0.5 * p_.depthMeters});
}

CloudDeck::~CloudDeck() = default;

void CloudDeck::heightCoords(double x, double z, float& ux, float& ox, float& uw, float& uz) const {
    const double dx = x - top_.x, dz = z - top_.z, r = std::sqrt(dx * dx + dz * dz);
    const double Rw = p_.wallRadiusScale * rt_;
    // The wall cloud turns with the vortex (its texture at angle theta now stood at theta - phi),
    // fading out beyond twice its radius; the whole deck drifts and evolves.
    const double phi = sign_ * p_.spinRadPerSecond * time_ * (1 - smooth01((r - Rw) / Rw));
    // Beyond 2 Rw phi is 0: cos(0) = 1 and sin(+-0) = +-0 exactly, without the calls (most columns).
    const double c = phi == 0 ? 1.0 : std::cos(phi), s = phi == 0 ? phi : std::sin(phi);
    // theta = atan2(-z, x) counter-clockwise seen from +Y: turning back by phi.
    const double qx = c * dx - s * dz + top_.x - p_.driftMetersPerSecond * time_;
    const double qz = s * dx + c * dz + top_.z;
    const double inv = 1 / p_.featureMeters, w = p_.evolveMetersPerSecond * time_ * inv;
    // The top's billows: the same point 17.3 feature lengths along x.
    ux = float(qx * inv), ox = float(qx * inv + 17.3), uw = float(w), uz = float(qz * inv);
}

double CloudDeck::lobeAt(double x, double z, double& planeY) const {
    planeY = 0;
    if (!view_) return 0;
    const TopView& v = *view_;
    // The plane holds the eye and the top circle's diameter along X (the footage's rows are level).
    // The underside lies half a voxel above it: the grid's interpolation spreads the deck below
    // its underside, and the rays just under the top row run along the plane through it.
    planeY = v.top.y + (v.eye.y - v.top.y) * (z - v.top.z) / (v.eye.z - v.top.z) + 0.5 * p_.voxelSizeMeters;
    const double ax = (std::fabs(x - v.top.x) - kLobeWidth * v.radius) / (kLobeFade * v.radius);
    const double az = (z - v.top.z - kLobeDepth * v.radius) / (kLobeFade * v.radius);
    // (Behind the top the plane is above the underside: nothing to lower, the billows kept.)
    const double behind = smooth01((z - v.top.z) / (kLobeFade * v.radius) + 1);
    return (1 - smooth01(ax)) * (1 - smooth01(az)) * behind;
}

void CloudDeck::heightsFrom(double x, double z, float under, float over, double& bottom, double& top) const {
    const double dx = x - top_.x, dz = z - top_.z, r = std::sqrt(dx * dx + dz * dz);
    const double Rw = p_.wallRadiusScale * rt_;
    // Flat at its lowest over the funnel's top and a half radius beyond (the top ring's near side,
    // which a camera below sees above the fitted top row, stays inside it), then up to the base.
    const double wall = smooth01((r - 1.5 * rt_) / std::max(Rw - 1.5 * rt_, 1e-6));
    double planeY;
    const double lobe = lobeAt(x, z, planeY);
    // The lowering's underside is the view plane itself (no billows: they would hang below it
    // and cut into what the footage shows under the top row); between it and the rest a blend,
    // which stays above the plane.
    const double amp = p_.billowMeters * smooth01((r - rt_) / rt_) * (1 - lobe);
    bottom = (top_.y - overlap_) + (base_ - (top_.y - overlap_)) * wall + amp * under;
    if (lobe > 0 && planeY < bottom) bottom += (planeY - bottom) * lobe;
    top = base_ + p_.thicknessMeters + 0.5 * p_.billowMeters * over;
}

void CloudDeck::heights(double x, double z, double& bottom, double& top) const {
    float ux, ox, uw, uz;
    heightCoords(x, z, ux, ox, uw, uz);
    heightsFrom(x, z, (*under_)(ux, uw, uz), (*over_)(ox, uw, uz), bottom, top);
}

void CloudDeck::heightsRow(double vs, int i, int k0, int n, double* bottom, double* top) const {
    // The billows of a whole row through Fbm::evalMany (8 columns a step with AVX2; bit-identical
    // to heights(), column by column).
    const size_t count = static_cast<size_t>(n);
    std::vector<float> ux(count), uw(count), uz(count), ox(count), under(count), over(count);
    const double x = i * vs;
    for (int k = 0; k < n; ++k) heightCoords(x, (k0 + k) * vs, ux[size_t(k)], ox[size_t(k)], uw[size_t(k)], uz[size_t(k)]);
    under_->evalMany(ux.data(), uw.data(), uz.data(), n, under.data());
    over_->evalMany(ox.data(), uw.data(), uz.data(), n, over.data());
    for (int k = 0; k < n; ++k) heightsFrom(x, (k0 + k) * vs, under[size_t(k)], over[size_t(k)], bottom[k], top[k]);
}

CloudDeck::Column CloudDeck::column(double x, double z, double bottom, double top) const {
    Column c;
    c.bottom = bottom;
    c.top = top;
    // The wall cloud is denser than the deck and its underside sharper, so the funnel's top fades
    // out inside it (in footage the funnel emerges from the lowered wall cloud).
    const double dx = x - top_.x, dz = z - top_.z, r = std::sqrt(dx * dx + dz * dz);
    const double near = 1 - smooth01((r - 1.5 * rt_) / std::max((p_.wallRadiusScale - 1.5) * rt_, 1e-6));
    // (A wall cloud that does not hang over the funnel, inCloudFraction, keeps a soft underside.)
    const double sharp = overlap_ > 0 ? std::min(p_.edgeMeters, 0.5 * overlap_) : 0.5 * p_.edgeMeters;
    c.edge = p_.edgeMeters + (sharp - p_.edgeMeters) * near;
    c.peak = 1 + near;
    // A soft horizontal edge (a tenth of the smaller extent).
    const double fx = std::min(x - bounds_.min.x, bounds_.max.x - x), fz = std::min(z - bounds_.min.z, bounds_.max.z - z);
    const double ramp = 0.1 * std::min(p_.widthMeters, p_.depthMeters);
    c.side = smooth01(std::min(fx, fz) / ramp);
    return c;
}

bool CloudDeck::needsDetail(double y, const Column& c) const { return y < c.bottom + 3 * c.edge; }

void CloudDeck::detailMany(const float* x, const float* y, const float* z, int n, float* out) const {
    detail_->evalMany(x, y, z, n, out);
}

float CloudDeck::densityAt(double y, const Column& c, float lump) const {
    if (y < c.bottom || y > c.top) return 0.f;
    const double e = c.edge;
    double d = smooth01((y - c.bottom) / e) * smooth01((c.top - y) / e) * c.peak;
    // Detail near the underside (above it the deck is opaque anyway): 3-D lumps of a fifth the size.
    // Its weight fades out smoothly (a cut-off would be a step in the density).
    if (needsDetail(y, c)) {
        const double w = 1 - smooth01((y - c.bottom) / (3 * e));
        d *= 1 - 0.3 * w * (1 - std::clamp(0.5 + double(lump), 0.0, 1.0));
    }
    d *= c.side;
    return float(p_.density * d);
}

void CloudDeck::detailCoords(const Vec3& p, float& x, float& y, float& z) const {
    const double inv = 5 / p_.featureMeters;
    x = float(p.x * inv), y = float(p.y * inv), z = float(p.z * inv);
}

float CloudDeck::density(const Vec3& p) const {
    if (!bounds_.contains(p)) return 0.f;
    double bottom, top;
    heights(p.x, p.z, bottom, top);
    return densityAt(p, bottom, top);
}

float CloudDeck::densityAt(const Vec3& p, double bottom, double top) const {
    const Column c = column(p.x, p.z, bottom, top);
    float lump = 0;
    if (p.y >= c.bottom && p.y <= c.top && needsDetail(p.y, c)) {
        float x, y, z;
        detailCoords(p, x, y, z);
        lump = (*detail_)(x, y, z);
    }
    return densityAt(p.y, c, lump);
}

float CloudDeck::maxDensity(const BBox3& box) const {
    if (box.empty() || box.max.x < bounds_.min.x || box.min.x > bounds_.max.x || box.max.y < bounds_.min.y ||
        box.min.y > bounds_.max.y || box.max.z < bounds_.min.z || box.min.z > bounds_.max.z)
        return 0.f;
    return float(2 * p_.density);  // the wall cloud's
}

double CloudDeck::estimateGridBytes(double vs, double pad) const {
    // The slab's voxels (its thickness plus the billows), 4 bytes each. The leaves are not full
    // (each leaf column reaches from its lowest underside to its highest top), but the wall
    // cloud's dip and the billows' full range, which the whole deck's height range holds, are
    // local, so the leaves come close to this bound: a "half full" guess would undercount them.
    const double columns = (p_.widthMeters + 2 * pad) * (p_.depthMeters + 2 * pad) / (vs * vs);
    return columns * ((highest_ - lowest_) / vs + 2) * 4.0;
}

namespace {

/// The deck's bake: each voxel column's underside, top and the rest of what depends on x and z
/// alone (CloudDeck::Column), tabulated once with the billows a row at a time, give each leaf
/// column's height range (candidate leaves) and each voxel's density from its height alone; the
/// underside's 3-D detail runs through Fbm::evalMany a leaf at a time. Bit-identical to density().
class DeckBaker : public SourceBaker {
public:
    DeckBaker(const CloudDeck& deck, double vs, double pad) : deck_(deck), vs_(vs) {
        BBox3 b = deck.bounds();
        b.pad(pad);
        x0_ = int(floorDiv8(std::ceil(b.min.x / vs)));
        z0_ = int(floorDiv8(std::ceil(b.min.z / vs)));
        nx_ = int(floorDiv8(std::floor(b.max.x / vs))) - x0_ + kLeafDim;
        nz_ = int(floorDiv8(std::floor(b.max.z / vs))) - z0_ + kLeafDim;
        columns_.reset(new CloudDeck::Column[size_t(nx_) * size_t(nz_)]);  // every one written below
        tbb::parallel_for(0, nx_, [&](int i) {
            std::vector<double> lo(static_cast<size_t>(nz_)), hi(static_cast<size_t>(nz_));
            deck_.heightsRow(vs_, x0_ + i, z0_, nz_, lo.data(), hi.data());
            for (int k = 0; k < nz_; ++k)
                columns_[size_t(i) * nz_ + k] = deck_.column((x0_ + i) * vs_, (z0_ + k) * vs_, lo[size_t(k)], hi[size_t(k)]);
        });
        // Leaves: every leaf column, the rows its voxels' [bottom, top] reach.
        const int lx = nx_ / kLeafDim, lz = nz_ / kLeafDim;
        std::vector<std::vector<LeafOrigin>> per(static_cast<size_t>(lx));
        tbb::parallel_for(0, lx, [&](int a) {
            for (int c = 0; c < lz; ++c) {
                double lo = 1e300, hi = -1e300;
                for (int i = 0; i < kLeafDim; ++i)
                    for (int k = 0; k < kLeafDim; ++k) {
                        const CloudDeck::Column& col = columns_[size_t(a * kLeafDim + i) * nz_ + size_t(c * kLeafDim + k)];
                        lo = std::min(lo, col.bottom);
                        hi = std::max(hi, col.top);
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
        // Column by column, only the voxels inside its [bottom, top]: those above the detail's
        // reach and past both soft edges hold one value per column (what densityAt gives there,
        // bit for bit), the rest densityAt; the detail's points through one batch of its noise.
        double py[kLeafDim];
        for (int y = 0; y < kLeafDim; ++y) py[y] = (o.y + y) * vs_;
        int near[kLeafVoxels];
        const CloudDeck::Column* cols[kLeafVoxels];
        float dx[kLeafVoxels], dy[kLeafVoxels], dz[kLeafVoxels], lump[kLeafVoxels];
        int m = 0;
        for (int x = 0; x < kLeafDim; ++x)
            for (int z = 0; z < kLeafDim; ++z) {
                const CloudDeck::Column& c = columns_[size_t(o.x - x0_ + x) * nz_ + size_t(o.z - z0_ + z)];
                if (py[kLeafDim - 1] < c.bottom || py[0] > c.top) continue;  // the column misses this leaf
                float solid = -1;  // the column's value past both edges without detail, once known
                for (int y = 0; y < kLeafDim; ++y) {
                    if (py[y] < c.bottom || py[y] > c.top) continue;
                    const int v = leafOffset(x, y, z);
                    if (deck_.needsDetail(py[y], c)) {
                        deck_.detailCoords(Vec3{(o.x + x) * vs_, py[y], (o.z + z) * vs_}, dx[m], dy[m], dz[m]);
                        near[m] = v, cols[m] = &c;
                        ++m;
                    } else if ((py[y] - c.bottom) / c.edge >= 1 && (c.top - py[y]) / c.edge >= 1) {
                        if (solid < 0) solid = deck_.densityAt(py[y], c, 0.f);  // the same at every such voxel
                        values[v] += solid;
                    } else {
                        values[v] += deck_.densityAt(py[y], c, 0.f);
                    }
                }
            }
        if (m == 0) return;
        deck_.detailMany(dx, dy, dz, m, lump);
        for (int i = 0; i < m; ++i)
            values[near[i]] += deck_.densityAt(py[(near[i] / kLeafDim) % kLeafDim], *cols[i], lump[i]);  // = density(p)
    }

private:
    const CloudDeck& deck_;
    double vs_;
    int x0_ = 0, z0_ = 0, nx_ = 0, nz_ = 0;
    std::unique_ptr<CloudDeck::Column[]> columns_;
    std::vector<LeafOrigin> leaves_;
};

}  // namespace

std::unique_ptr<SourceBaker> CloudDeck::baker(double voxelMeters, double padMeters) const {
    return std::make_unique<DeckBaker>(*this, voxelMeters, padMeters);
}

// ---- the layer ------------------------------------------------------------------------------

namespace {

/// The preview's sample of the deck: where the ray first meets its underside (from below; its top
/// from above) by a march over the heights the surface can take, 12 steps, and 4 bisections of
/// the first step that crosses it (the wall cloud's steep sides are found at grazing angles,
/// where a fixed-point iteration on the height field overshoots them); then the opacity of a few
/// density samples through the slab past it, and where along the ray that opacity reaches half
/// its own. Without a plate its colour is shaded by the billows: lumps hanging lower darker.
LayerHit traceDeck(const CloudDeck& deck, const Vec3& o, const Vec3& d, float sigmaT) {
    LayerHit h;
    const BBox3& box = deck.bounds();
    const bool below = o.y < box.min.y, above = o.y > box.max.y;
    if (!(below && d.y > 1e-6) && !(above && d.y < -1e-6)) return h;  // inside the slab, or away from it
    const double billowMeters = deck.params().billowMeters;
    // The heights the surface can take: the underside lies in [lowest, base + 2 billows], the top
    // in [base, highest].
    const double base = deck.baseHeight();
    const double y0 = below ? box.min.y : box.max.y, y1 = below ? std::min(box.max.y, base + 2 * billowMeters) : base;
    const double tA = (y0 - o.y) / d.y, tB = (y1 - o.y) / d.y;
    double bottom = 0, top = 0;
    // f > 0: past the surface (inside the deck).
    const auto f = [&](double t) {
        const Vec3 p = o + d * t;
        deck.heights(p.x, p.z, bottom, top);
        return below ? p.y - bottom : top - p.y;
    };
    const auto outside = [&](double t) {
        const Vec3 p = o + d * t;
        return p.x < box.min.x || p.x > box.max.x || p.z < box.min.z || p.z > box.max.z;
    };
    constexpr int kSteps = 12;
    double ta = tA, tb = tA;
    bool crossed = false;
    for (int k = 1; k <= kSteps && !crossed; ++k) {
        ta = tb;
        tb = tA + (tB - tA) * k / kSteps;
        if (outside(tb) && outside(ta)) continue;
        crossed = f(tb) >= 0;
    }
    if (!crossed) return h;
    for (int k = 0; k < 4; ++k) {
        const double tm = 0.5 * (ta + tb);
        (f(tm) >= 0 ? tb : ta) = tm;
    }
    f(tb);  // the hit column's heights
    const double t = tb;
    // Midpoint samples through the slab's thickness in the hit column (its soft edges and side
    // fade give the opacity; its core is opaque from below, as in the render).
    constexpr int kSamples = 4;
    const double dt = std::max(top - bottom, 1.0) / kSamples / std::fabs(d.y);
    double tau = 0, taus[kSamples];
    for (int i = 0; i < kSamples; ++i) {
        taus[i] = deck.densityAt(o + d * (t + (i + 0.5) * dt), bottom, top) * dt;
        tau += taus[i];
    }
    h.alpha = float(1.0 - std::exp(-sigmaT * tau));
    h.point = o + d * t;
    h.shade = std::clamp(1.0 + 0.5 * (bottom - base) / std::max(1.0, billowMeters), 0.6, 1.4);
    // The depth the particles are drawn in front of or behind it: where its opacity reaches half
    // its own, each sample's optical depth spread evenly over its interval.
    h.middle = o + d * halfOpacityAt(taus, kSamples, t, dt, h.alpha, sigmaT);
    return h;
}

/// The storm base: a slab at the cloud base over the funnel's top, turning with its wind, with
/// the wall cloud the funnel merges into.
class DeckLayer final : public VolumeLayerOf<DeckParams> {
public:
    std::string name() const override { return "deck"; }
    std::string what() const override { return "the storm base above the funnel"; }
    const OptionTable<DeckParams>& paramsTable() const override { return deckTable(); }

    std::unique_ptr<DensitySource> makeSource(const SourceContext& c) const override {
        if (!c.density || !c.wind) return nullptr;
        FunnelTop t = funnelTopOf(*c.shape);
        // The wall cloud anchored where the funnel's density ends: its underside then meets the
        // fitted top, and the density's fade above it is inside the cloud (followed into the
        // cloud, the fade is below the top and the cloud starts there).
        t.centre.y = funnelDensityTop(*c.shape, *c.density, c.inCloudFraction > 0);
        std::optional<TopView> view;
        if (const auto& eye = c.shape->viewEye())
            view = TopView{c.shape->topRowPoint(), c.shape->sections().back().radius, *eye};
        return std::make_unique<CloudDeck>(params(*c.layers), t.centre, t.radius, c.density->topFadeFraction,
                                           c.wind->sign(), c.timeSeconds, c.inCloudFraction, view);
    }
    LayerHit previewHit(const DensitySource& source, const Vec3& o, const Vec3& d, float sigmaT) const override {
        return traceDeck(dynamic_cast<const CloudDeck&>(source), o, d, sigmaT);
    }
    Vec3 lookColour(const PlateLook& look) const override { return look.deck.linear; }
    PlateGain plateGain() const override { return PlateGain::Own; }
    // The storm base as the footage shows it: its light in the plate is what a model of it would
    // have to reproduce (the sun through kilometres of cloud), so the plate's own is shown.
    bool plateRadiance() const override { return true; }
};

}  // namespace

const VolumeLayer& deckLayer() {
    static const DeckLayer layer;
    return layer;
}

DeckParams& deckParams(LayerSettings& s) { return s.get<DeckParams>("deck"); }
const DeckParams& deckParams(const LayerSettings& s) { return s.get<DeckParams>("deck"); }
bool deckHidesFitTop(const LayerSettings& s) { return deckParams(s).enabled; }

}  // namespace tornado
