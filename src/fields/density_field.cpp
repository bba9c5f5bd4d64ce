#include "tornado/fields/density_field.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "tornado/core/error.h"

#include "tornado/shape/funnel_shape.h"

namespace tornado {

std::vector<DensityLayer> DensityParams::defaultLayers() {
    DensityLayer wall;  // the condensation funnel: dense skin, hollow beyond a third of the radius
    wall.offsetRadii = 0;
    wall.thicknessRadii = 0.3;
    wall.displacementRadii = 0.12;
    wall.featureMeters = 24;
    wall.density = 1;
    wall.gain = 0.6;
    DensityLayer sheath;  // thin, wispy outer dust sheath with finer, larger displacement
    sheath.offsetRadii = 0.15;
    sheath.thicknessRadii = 0.12;
    sheath.displacementRadii = 0.2;
    sheath.featureMeters = 14;
    sheath.density = 0.35;
    sheath.bias = 0.35;
    return {wall, sheath};
}

std::vector<std::string> DensityParams::validate(const std::string& prefix) const {
    std::vector<std::string> e;
    auto bad = [&](const std::string& key, double v, const char* expected) {
        e.push_back(prefix + "." + key + " = " + std::to_string(v) + ", expected " + expected);
    };
    auto open01 = [](double v) { return v > 0 && v < 1; };
    if (layers.empty() && !skirt.enabled) e.push_back(prefix + ".layers is empty and the skirt is off: nothing to bake");
    if (layers.size() > 8) bad("layers (count)", double(layers.size()), "at most 8");
    for (size_t k = 0; k < layers.size(); ++k) {
        const DensityLayer& l = layers[k];
        const std::string p = "layers[" + std::to_string(k) + "].";
        if (!(l.offsetRadii > -0.9 && l.offsetRadii < 5)) bad(p + "offset", l.offsetRadii, "in (-0.9, 5)");
        if (!(l.thicknessRadii > 0 && l.thicknessRadii <= 2)) bad(p + "thickness", l.thicknessRadii, "in (0, 2]");
        if (!(l.displacementRadii >= 0 && l.displacementRadii <= 2)) bad(p + "displacement", l.displacementRadii, "in [0, 2]");
        if (!(l.featureMeters > 0 && l.featureMeters < 1e5)) bad(p + "feature_size", l.featureMeters, "in (0, 1e5) m");
        if (!(l.density >= 0 && l.density < 1e3)) bad(p + "density", l.density, "in [0, 1000)");
        if (!open01(l.bias)) bad(p + "bias", l.bias, "in (0, 1)");
        if (!open01(l.gain)) bad(p + "gain", l.gain, "in (0, 1)");
    }
    if (skirt.enabled) {
        if (!(skirt.radiusScale > 0 && skirt.radiusScale < 20)) bad("skirt.radius_scale", skirt.radiusScale, "in (0, 20)");
        if (!(skirt.heightFraction > 0 && skirt.heightFraction <= 1)) bad("skirt.height_fraction", skirt.heightFraction, "in (0, 1]");
        if (!(skirt.thicknessRadii > 0 && skirt.thicknessRadii <= 1)) bad("skirt.thickness", skirt.thicknessRadii, "in (0, 1]");
        if (!(skirt.displacementRadii >= 0 && skirt.displacementRadii <= 1)) bad("skirt.displacement", skirt.displacementRadii, "in [0, 1]");
        if (!(skirt.featureMeters > 0 && skirt.featureMeters < 1e5)) bad("skirt.feature_size", skirt.featureMeters, "in (0, 1e5) m");
        if (!(skirt.density >= 0 && skirt.density < 1e3)) bad("skirt.density", skirt.density, "in [0, 1000)");
    }
    if (!(fbm.octaves >= 1 && fbm.octaves <= 12)) bad("octaves", fbm.octaves, "in [1, 12]");
    if (!(fbm.lacunarity > 1 && fbm.lacunarity <= 4)) bad("lacunarity", fbm.lacunarity, "in (1, 4]");
    if (!open01(fbm.gain)) bad("gain", fbm.gain, "in (0, 1)");
    if (!(std::abs(riseMetersPerSecond) < 1e3)) bad("rise_speed", riseMetersPerSecond, "in (-1000, 1000) m/s");
    if (!(swirlScale >= 0 && swirlScale < 100)) bad("swirl_scale", swirlScale, "in [0, 100)");
    if (!(edgeRadii >= 0 && edgeRadii < 1)) bad("edge", edgeRadii, "in [0, 1)");
    if (!(edgeVoxels >= 0.5 && edgeVoxels < 100)) bad("edge_voxels", edgeVoxels, "in [0.5, 100)");
    if (!(topFadeFraction > 0 && topFadeFraction <= 1)) bad("top_fade", topFadeFraction, "in (0, 1]");
    if (!(cutoff > 0 && cutoff < 1)) bad("cutoff", cutoff, "in (0, 1)");
    return e;
}

namespace {

constexpr double kTwoPi = 6.28318530717958647692;

// Lattice offset in [0, 256)^3 from a seed and a stream index, so shells sample unrelated noise.
Vec3 latticeOffset(uint64_t seed, uint64_t stream) {
    const uint64_t h = hashMix(seed ^ hashMix(stream + 0x51ed27));
    return {double(h & 0xffff) / 256.0, double((h >> 16) & 0xffff) / 256.0, double((h >> 32) & 0xffff) / 256.0};
}

// Shell profile of the displaced distance u (m): soft skin of width w outside, fade over depth inside.
// (Inverse widths are passed: no division per voxel.)
inline double shellProfile(double u, double invW, double invDepth) {
    const double edge = std::clamp(0.5 - u * invW, 0.0, 1.0);
    const double fade = std::clamp(1 + u * invDepth, 0.0, 1.0);
    return edge * fade;
}

// Schlick bias with k = 1/b - 2 precomputed (biasCurve in noise.h).
inline double biasK(double k, double t) { return t / (k * (1 - t) + 1); }

inline double shape01(double t, double bias, double gain, double kBias, double kGain) {
    if (t <= 0) return 0;
    if (t >= 1) return 1;
    if (bias != 0.5) t = biasK(kBias, t);
    if (gain != 0.5) t = t < 0.5 ? 0.5 * biasK(kGain, 2 * t) : 1 - 0.5 * biasK(kGain, 2 - 2 * t);
    return t;
}

// atan2 by a minimax polynomial (max error about 1e-5 rad: millimetres at funnel radii), several
// times cheaper than libm's and deterministic.
inline double fastAtan2(double y, double x) {
    const double ax = std::abs(x), ay = std::abs(y), mx = std::max(ax, ay);
    if (mx == 0) return 0;
    const double a = std::min(ax, ay) / mx, s = a * a;
    double r = ((((-0.0134804 * s + 0.0574773) * s - 0.1212390) * s + 0.1956359) * s - 0.3329946) * s * a + a;
    if (ay > ax) r = 1.57079632679489662 - r;
    if (x < 0) r = 3.14159265358979324 - r;
    return y < 0 ? -r : r;
}

}  // namespace

/// fBm displacement sampled on the shell's cylinder at the frame's time, on a (theta, y) grid of
/// about one voxel (pvr's `pyro2D`: true radial displacement). theta = atan2(-z, x), i.e.
/// counter-clockwise seen from +Y.
struct DensityField::NoiseTable {
    int nTheta = 0, nRows = 0;
    double dy = 1, invDy = 1;
    std::vector<float> v, rowMax;
    float maxNear(double y) const {
        const double u = std::clamp(y / dy, 0.0, double(nRows - 1));
        const int j0 = std::min(int(u), nRows - 2);
        return std::max(rowMax[size_t(j0)], rowMax[size_t(j0) + 1]);
    }
    /// The two table rows bracketing height y and the interpolation weight between them.
    void rowsAt(double y, const float*& r0, const float*& r1, float& fu) const {
        const double u = std::clamp(y * invDy, 0.0, double(nRows - 1));
        const int j0 = std::min(int(u), nRows - 2);
        fu = float(u - j0);
        r0 = v.data() + size_t(j0) * nTheta;
        r1 = r0 + nTheta;
    }
};

namespace {

/// Whole turns in theta (floor of theta / 2 pi): theta stays within a few turns, so truncation +
/// one fix-up is enough (and avoids a libm floor call per voxel).
inline int wholeTurns(double theta) {
    const double turns = theta * (1 / kTwoPi);
    int k = int(turns);
    if (turns < k) --k;
    return k;
}

/// Bilinear lookup of a shell's noise table at angle theta (k = wholeTurns(theta)) between the
/// row pair of DensityRow::ShellRow.
inline float sampleRow(const DensityRow::ShellRow& s, double theta, int k) {
    const int nTheta = s.nTheta;
    double t = theta * s.thetaScale;
    t -= double(k) * nTheta;
    int i0 = std::max(int(t), 0);
    const float ft = float(t - i0);
    i0 = std::min(i0, nTheta - 1);
    const int i1 = i0 + 1 == nTheta ? 0 : i0 + 1;
    const float* r0 = s.table0;
    const float* r1 = s.table1;
    const float a = r0[i0] + ft * (r0[i1] - r0[i0]), b = r1[i0] + ft * (r1[i1] - r1[i0]);
    return a + s.tableFrac * (b - a);
}

}  // namespace

DensityField::DensityField(const DensityParams& params, const WindModel& wind, const FunnelShape& shape,
                           double timeSeconds, double voxelMeters, bool tabulate)
    : params_(params), wind_(wind), shape_(shape), time_(timeSeconds), voxel_(voxelMeters) {
    height_ = shape.sections().empty() ? 0 : shape.topY();
    rf0_ = shape.sections().empty() ? 0 : shape.radiusAt(0);
    for (size_t k = 0; k < params.layers.size(); ++k) {
        const DensityLayer& l = params.layers[k];
        shells_.push_back({false, l.offsetRadii, l.thicknessRadii, l.displacementRadii, l.featureMeters, l.density,
                           l.bias, l.gain, 1 / l.bias - 2, 1 / (1 - l.gain) - 2, std::make_unique<Fbm>(params.fbm, hashMix(params.seed * 31 + k)),
                           latticeOffset(params.seed, k), nullptr});
    }
    const DustSkirt& sk = params.skirt;
    if (sk.enabled)
        shells_.push_back({true, 0, sk.thicknessRadii, sk.displacementRadii, sk.featureMeters, sk.density, 0.5, 0.5, 0.0, 0.0,
                           std::make_unique<Fbm>(params.fbm, hashMix(params.seed * 31 + 1000)),
                           latticeOffset(params.seed, 1000), nullptr});
    // Omega(r, R) = g(r / R) / R for both profiles: tabulate g on [0, kOmegaMaxX].
    omega_.resize(kOmegaSamples + 1);
    for (int i = 0; i <= kOmegaSamples; ++i) omega_[size_t(i)] = angularSpeed(wind, kOmegaMaxX * i / kOmegaSamples, 1.0);
    if (tabulate && height_ > 0)
        for (Shell& sh : shells_) sh.table = buildTable(sh);
}

DensityField::~DensityField() = default;

double DensityField::skirtHeight() const { return params_.skirt.heightFraction * height_; }

double DensityField::shellRadius(const Shell& sh, double y, double rf) const {
    if (!sh.skirt) return rf * (1 + sh.offset);
    const double h = skirtHeight();
    if (y < 0 || y > h || h <= 0) return 0;
    return params_.skirt.radiusScale * rf0_ * (1 - 0.4 * y / h);
}

std::unique_ptr<DensityField::NoiseTable> DensityField::buildTable(const Shell& sh) const {
    auto t = std::make_unique<NoiseTable>();
    const double top = sh.skirt ? skirtHeight() : height_;
    t->dy = std::max(voxel_, top / 8192);
    t->invDy = 1 / t->dy;
    t->nRows = std::max(2, int(std::ceil(top / t->dy)) + 2);
    double rMax = 0;
    for (int j = 0; j < t->nRows; ++j) {
        const double y = std::min(j * t->dy, top);
        rMax = std::max(rMax, shellRadius(sh, y, shape_.radiusAt(y)));
    }
    t->nTheta = std::clamp(int(std::ceil(kTwoPi * rMax / voxel_)), 64, 8192);
    t->v.assign(size_t(t->nRows) * size_t(t->nTheta), 0.f);
    t->rowMax.assign(size_t(t->nRows), 0.f);
    const double inv = 1 / sh.featureMeters, rise = params_.riseMetersPerSecond * time_;
    std::vector<double> cosT(size_t(t->nTheta)), sinT(size_t(t->nTheta));  // shared by all rows
    for (int i = 0; i < t->nTheta; ++i) {
        const double th = kTwoPi * i / t->nTheta;
        cosT[size_t(i)] = std::cos(th);
        sinT[size_t(i)] = std::sin(th);
    }
    tbb::parallel_for(0, t->nRows, [&](int j) {
        const double y = j * t->dy, R = shellRadius(sh, std::min(y, top), shape_.radiusAt(std::min(y, top)));
        float m = 0;
        for (int i = 0; i < t->nTheta; ++i) {
            const float n = (*sh.fbm)(float(R * cosT[size_t(i)] * inv + sh.offsetLattice.x),
                                      float((y - rise) * inv + sh.offsetLattice.y),
                                      float(-R * sinT[size_t(i)] * inv + sh.offsetLattice.z));
            t->v[size_t(j) * t->nTheta + i] = n;
            m = std::max(m, std::abs(n));
        }
        t->rowMax[size_t(j)] = m;
    });
    return t;
}

double DensityField::omegaAt(double r, double R, double invR) const {
    const double x = r * invR;
    if (x >= kOmegaMaxX) return angularSpeed(wind_, r, R);
    const double u = x * (kOmegaSamples / kOmegaMaxX);
    const int i = std::min(int(u), kOmegaSamples - 1);
    return (omega_[size_t(i)] + (u - i) * (omega_[size_t(i) + 1] - omega_[size_t(i)])) * invR;
}

double DensityField::displacementBound(const Shell& sh, double y) const {
    return sh.table ? sh.table->maxNear(y) : sh.fbm->amplitudeBound();
}

DensityRow DensityField::row(double y, const Vec3& c, double rf) const {
    DensityRow row;
    row.y = y;
    row.c = c;
    row.rf = rf;
    row.windRadius = std::max(wind_.coreRadiusScale * rf, 1e-3);
    row.invWindRadius = 1 / row.windRadius;
    if (y < 0 || y >= height_) return row;
    // Fade into the cloud base over the top of the funnel (smoothstep).
    const double t = std::clamp((height_ - y) / (params_.topFadeFraction * height_), 0.0, 1.0);
    row.fade = t * t * (3 - 2 * t);
    row.band = {1e300, -1e300};
    for (size_t k = 0; k < shells_.size(); ++k) {
        const Shell& sh = shells_[k];
        const double R = shellRadius(sh, y, rf);
        if (R <= 0) continue;
        DensityRow::ShellRow& r = row.s[row.n++];
        r.shell = int(k);
        r.R = R;
        r.amp = sh.displacement * R;
        const double bound = r.amp * displacementBound(sh, y);
        const double w = std::max(params_.edgeRadii * R, params_.edgeVoxels * voxel_);
        const double depth = std::max(sh.thickness * R, voxel_);
        r.invW = 1 / w;
        r.invDepth = 1 / depth;
        r.rLo = R - bound - depth;
        r.rHi = R + bound + 0.5 * w;
        const double f = sh.skirt ? 1 - y / skirtHeight() : 1;
        r.weight = sh.density * f * f;
        r.bias = sh.bias;
        r.gain = sh.gain;
        r.kBias = sh.kBias;
        r.kGain = sh.kGain;
        r.table0 = r.table1 = nullptr;
        r.tableFrac = 0;
        r.nTheta = 0;
        r.thetaScale = 0;
        if (sh.table) {
            sh.table->rowsAt(y, r.table0, r.table1, r.tableFrac);
            r.nTheta = sh.table->nTheta;
            r.thetaScale = sh.table->nTheta / kTwoPi;
        }
        row.band.rMin = std::min(row.band.rMin, r.rLo);
        row.band.rMax = std::max(row.band.rMax, r.rHi);
    }
    if (row.n == 0) row.band = {};
    row.band.rMin = std::max(row.band.rMin, 0.0);
    return row;
}

[[gnu::always_inline]] inline float DensityField::densityOffset(double dx, double dz, const DensityRow& row) const {
    const double r = std::sqrt(dx * dx + dz * dz);
    // Cheap rejection before any lookup: outside every shell's reach the density is 0.
    if (r < row.band.rMin || r > row.band.rMax) return 0;
    // The texture at angle theta now is the one that stood at theta - phi at t = 0:
    // phi = swirlScale * Omega(r, R_max wind) * t (signed: CCW positive seen from above).
    const double theta0 = fastAtan2(-dz, dx) - params_.swirlScale * omegaAt(r, row.windRadius, row.invWindRadius) * time_;
    const int turns = wholeTurns(theta0);
    double sum = 0;
    for (int k = 0; k < row.n; ++k) {
        const DensityRow::ShellRow& s = row.s[k];
        if (r < s.rLo || r > s.rHi) continue;
        TORNADO_CHECK(s.table0 != nullptr);
        const double u = r - s.R - s.amp * double(sampleRow(s, theta0, turns));
        sum += s.weight * shape01(shellProfile(u, s.invW, s.invDepth), s.bias, s.gain, s.kBias, s.kGain);
    }
    return sum > 0 ? float(sum * row.fade) : 0.f;
}

float DensityField::densityAt(const Vec3& p, const DensityRow& row) const {
    if (row.n == 0 || row.fade <= 0) return 0;
    return densityOffset(p.x - row.c.x, p.z - row.c.z, row);
}

void DensityField::densityRun(const DensityRow& row, double x, int iz0, int n, double step, float* out) const {
    if (row.n == 0 || row.fade <= 0) {
        std::fill(out, out + std::max(n, 0), 0.f);
        return;
    }
    const double dx = x - row.c.x;
    for (int i = 0; i < n; ++i) out[i] = densityOffset(dx, (iz0 + i) * step - row.c.z, row);
}

float DensityField::densityAt(const Vec3& p, const Vec3& c, double rf) const {
    return densityAt(p, row(p.y, c, rf));
}

float DensityField::density(const Vec3& p) const {
    if (shape_.sections().empty()) return 0;
    return densityAt(p, shape_.centreAt(p.y), shape_.radiusAt(p.y));
}

RadialBand DensityField::band(double y, double rf) const {
    RadialBand b{1e300, -1e300};
    if (y < 0 || y >= height_) return {};
    for (const Shell& sh : shells_) {
        const double R = shellRadius(sh, y, rf);
        if (R <= 0) continue;
        const double bound = sh.displacement * R * displacementBound(sh, y);
        const double w = std::max(params_.edgeRadii * R, params_.edgeVoxels * voxel_);
        b.rMin = std::min(b.rMin, R - bound - std::max(sh.thickness * R, voxel_));
        b.rMax = std::max(b.rMax, R + bound + 0.5 * w);
    }
    if (b.rMax < b.rMin) return {};
    b.rMin = std::max(b.rMin, 0.0);
    return b;
}

BBox3 DensityField::bounds() const {
    BBox3 box;
    if (shape_.sections().empty() || height_ <= 0) return box;
    // Sample the band's reach at many heights; pad by the largest change between samples.
    const int n = 1024;
    double maxStep = 0, prev = -1;
    for (int i = 0; i < n; ++i) {
        const double y = height_ * i / n;
        const Vec3 c = shape_.centreAt(y);
        const RadialBand b = band(y, shape_.radiusAt(y));
        if (b.empty()) continue;
        box.expand(Vec3{c.x - b.rMax, y, c.z - b.rMax});
        box.expand(Vec3{c.x + b.rMax, y, c.z + b.rMax});
        if (prev >= 0) maxStep = std::max(maxStep, std::abs(b.rMax - prev));
        prev = b.rMax;
    }
    box.max.y = height_;
    box.min.x -= maxStep;
    box.min.z -= maxStep;
    box.max.x += maxStep;
    box.max.z += maxStep;
    return box;
}

double DensityField::densityScaleHint() const {
    double mean = 0;
    for (const CrossSection& s : shape_.sections()) mean += s.radius / double(shape_.sections().size());
    const double t = params_.layers.empty() ? 0.3 : params_.layers.front().thicknessRadii;
    return mean > 0 ? 3.0 / (t * mean) : 1.0;
}

}  // namespace tornado
