// The dust and debris cloud at the funnel's foot (dust_cloud.h), and its volume layer.
#include "tornado/fields/dust_cloud.h"

#include <algorithm>
#include <cmath>

#include "tornado/fields/funnel_density.h"
#include "tornado/fields/volume_layer.h"
#include "tornado/fields/wind_model.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

namespace {

inline double smooth01(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3 - 2 * t);
}

/// The ring's radius at height fraction u (before its ragged edge).
inline double ringRadius(double r0, double spread, double u) {
    return r0 * (1 + (spread - 1) * std::pow(std::clamp(u, 0.0, 1.0), 0.6));
}

constexpr double kGroundRampMeters = 2;
constexpr double kEdgeScale = 2.5;  // the edge's fBm: this many lump features

}  // namespace

const OptionTable<DustCloudParams>& dustCloudTable() {
    static const OptionTable<DustCloudParams> t = [] {
        using D = DustCloudParams;
        OptionTable<D> t("dust");
        t.value("enabled", &D::enabled, "bake the dust and debris cloud round the funnel's foot (dust.####.vdb)");
        t.value("voxel_size_m", &D::voxelSizeMeters, "its voxel (m)", {0.1, 50}, "--dust-voxel-size");
        t.value("radius_scale", &D::radiusScale, "its radius at the ground / the funnel's mean radius over its lowest tenth",
                {0.5, 20}, "--dust-radius");
        t.value("spread", &D::spread, "its radius at its top / at the ground (flung outwards)", {0.5, 5});
        t.value("height_fraction", &D::heightFraction, "its height / the funnel's height", {0.01, 1},
                "--dust-height");
        t.value("density", &D::density, "peak density (the render's medium for layers: ~1.4 optical depths per m)",
                {0, 10}, "--dust-density");
        t.value("floor", &D::floor, "its density inside the funnel's foot radius / in the ring", {0, 1});
        t.value("feature_m", &D::featureMeters, "the lumps' first octave (m)", {0.5, 1e4});
        t.value("ragged", &D::ragged, "the edge's fBm displacement / its radius", {0, 2});
        t.value("lumps", &D::lumps, "the inside's fBm contrast", {0, 4});
        t.value("edge_m", &D::edgeMeters, "soft edges (m)", {0.1, 1e3});
        t.value("spin_rad_per_s", &D::spinRadPerSecond, "the lumps' swirl with the vortex (rad/s)", {0, 10});
        t.value("rise_m_per_s", &D::riseMetersPerSecond, "the lumps' rise (m/s)", {0, 100});
        t.value("outflow_m_per_s", &D::outflowMetersPerSecond, "the lumps' outward drift (m/s)", {0, 100});
        t.section("fbm", &D::fbm, fbmTable(), "dust");
        t.value("seed", &D::seed, "noise seed", {}, "--dust-seed");
        return t;
    }();
    return t;
}

DustCloud::DustCloud(const DustCloudParams& params, const Vec3& foot, double footRadius, double funnelHeight,
                     double sign, double timeSeconds)
    : p_(params),
      foot_(foot),
      footRadius_(std::max(footRadius, 0.0)),
      height_(std::max(1.0, params.heightFraction * funnelHeight)),
      radius0_(std::max(1.0, params.radiusScale * std::max(footRadius, 1.0))),
      sign_(sign),
      time_(timeSeconds) {
    FbmParams edgeFbm = p_.fbm;
    edgeFbm.octaves = std::min(3.0, edgeFbm.octaves);
    edge_ = std::make_unique<Fbm>(edgeFbm, p_.seed);
    lumps_ = std::make_unique<Fbm>(p_.fbm, p_.seed + 1);
    maxRadius_ = ringRadius(radius0_, std::max(1.0, p_.spread), 1) * (1 + p_.ragged * edge_->amplitudeBound()) +
                 p_.edgeMeters;
    bounds_.expand(Vec3{foot_.x - maxRadius_, foot_.y, foot_.z - maxRadius_});
    bounds_.expand(Vec3{foot_.x + maxRadius_, foot_.y + height_, foot_.z + maxRadius_});
}

DustCloud::~DustCloud() = default;

void DustCloud::flowCoords(const Vec3& p, double featureMeters, float& x, float& y, float& z) const {
    const double dx = p.x - foot_.x, dz = p.z - foot_.z;
    const double r = std::sqrt(dx * dx + dz * dz) - p_.outflowMetersPerSecond * time_;
    // Counter-clockwise from above turns +x toward -z (the wind's tangent y x r): the pattern's
    // angle atan2(z, x) falls with time.
    const double a = std::atan2(dz, dx) + sign_ * p_.spinRadPerSecond * time_;
    const double h = p.y - foot_.y - p_.riseMetersPerSecond * time_;
    x = float(r * std::cos(a) / featureMeters);
    y = float(h / featureMeters);
    z = float(r * std::sin(a) / featureMeters);
}

Vec3 DustCloud::advectedBack(const Vec3& p, double dt) const {
    const double dx = p.x - foot_.x, dz = p.z - foot_.z;
    const double r = std::sqrt(dx * dx + dz * dz) - p_.outflowMetersPerSecond * dt;
    const double a = std::atan2(dz, dx) + sign_ * p_.spinRadPerSecond * dt;
    return Vec3{foot_.x + r * std::cos(a), p.y - p_.riseMetersPerSecond * dt, foot_.z + r * std::sin(a)};
}

float DustCloud::lumpsAt(const Vec3& p) const {
    float x, y, z;
    flowCoords(p, p_.featureMeters, x, y, z);
    return (*lumps_)(x, y, z);
}

float DustCloud::density(const Vec3& p) const {
    const double h = p.y - foot_.y;
    if (h < 0 || h > height_) return 0.f;
    const double dx = p.x - foot_.x, dz = p.z - foot_.z;
    const double r = std::sqrt(dx * dx + dz * dz);
    if (r > maxRadius_) return 0.f;
    const double u = h / height_;
    const double vertical = (1 - smooth01((u - 0.25) / 0.75)) * smooth01(h / kGroundRampMeters);
    if (!(vertical > 0)) return 0.f;
    float ex, ey, ez;
    flowCoords(p, kEdgeScale * p_.featureMeters, ex, ey, ez);
    const double outer = ringRadius(radius0_, p_.spread, u) * (1 + p_.ragged * double((*edge_)(ex, ey, ez)));
    const double e = p_.edgeMeters;
    const double radial =
        smooth01((outer - r) / e) * (p_.floor + (1 - p_.floor) * smooth01((r - footRadius_) / e));
    if (!(radial > 0)) return 0.f;
    const double lumps = std::clamp(0.4 + p_.lumps * double(lumpsAt(p)), 0.0, 1.6);
    return float(p_.density * radial * vertical * lumps);
}

float DustCloud::maxDensity(const BBox3& box) const {
    if (box.max.y < foot_.y || box.min.y > foot_.y + height_) return 0.f;
    // The box's nearest horizontal distance from the axis, against the widest the ring can be
    // at the box's highest point (the ring widens as it rises).
    const double nx = std::clamp(foot_.x, box.min.x, box.max.x) - foot_.x;
    const double nz = std::clamp(foot_.z, box.min.z, box.max.z) - foot_.z;
    const double u = std::clamp((box.max.y - foot_.y) / height_, 0.0, 1.0);
    const double reach = ringRadius(radius0_, std::max(1.0, p_.spread), u) * (1 + p_.ragged * edge_->amplitudeBound()) +
                         p_.edgeMeters;
    if (nx * nx + nz * nz > reach * reach) return 0.f;
    return float(p_.density * 1.6);
}

double DustCloud::estimateGridBytes(double voxelMeters, double padMeters) const {
    BBox3 b = bounds_;
    b.pad(padMeters);
    const Vec3 e = b.max - b.min;
    // The ring fills about pi/4 of its box; 4 bytes a voxel and the leaves' masks.
    return 0.8 * 4.5 * e.x * e.y * e.z / (voxelMeters * voxelMeters * voxelMeters);
}

std::unique_ptr<SourceBaker> DustCloud::baker(double voxelMeters, double padMeters) const {
    return std::make_unique<BoundsBaker>(*this, voxelMeters, padMeters);
}

// ---- the layer ------------------------------------------------------------------------------

namespace {

class DustCloudLayer final : public VolumeLayerOf<DustCloudParams> {
public:
    std::string name() const override { return "dust"; }
    std::string what() const override { return "the dust and debris cloud round the funnel's foot"; }
    const OptionTable<DustCloudParams>& paramsTable() const override { return dustCloudTable(); }
    std::unique_ptr<DensitySource> makeSource(const SourceContext& c) const override {
        const double bottom = c.shape->bottomY(), height = c.shape->topY() - bottom;
        // The foot as the lowest tenth of the funnel shows it: its mean radius, centred on the
        // radius-weighted mean of its centres (a fit's lowest level can be a sliver to one side).
        constexpr int kSamples = 8;
        double radius = 0, w = 0;
        Vec3 centre{0, bottom, 0};
        for (int i = 0; i <= kSamples; ++i) {
            const double y = bottom + 0.1 * height * i / kSamples, r = c.shape->radiusAt(y);
            const Vec3 at = c.shape->centreAt(y);
            radius += r / (kSamples + 1);
            centre.x += r * at.x, centre.z += r * at.z, w += r;
        }
        if (w > 0) centre.x /= w, centre.z /= w;
        else centre = c.shape->centreAt(bottom);
        centre.y = bottom;
        return std::make_unique<DustCloud>(params(*c.layers), centre, radius, height, c.wind ? c.wind->sign() : 1.0,
                                           c.timeSeconds);
    }
    /// Seen on the silhouette's lowest rows, where the footage's dust is.
    bool colourAsFunnel() const override { return true; }
    Vec3 lookColour(const PlateLook& look) const override {
        return look.funnelProfile.empty() ? look.funnel.linear : look.funnelProfile.front();
    }
    /// Lit as the funnel is (the same sun and the same plate).
    PlateGain plateGain() const override { return PlateGain::Funnel; }
};

}  // namespace

const VolumeLayer& dustCloudLayer() {
    static const DustCloudLayer layer;
    return layer;
}

DustCloudParams& dustCloudParams(LayerSettings& s) { return s.get<DustCloudParams>("dust"); }

}  // namespace tornado
