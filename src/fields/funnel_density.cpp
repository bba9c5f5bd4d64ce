#include "tornado/fields/funnel_density.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define TORNADO_AVX2_KERNELS 1
#endif

#include "tornado/core/error.h"

#include "tornado/shape/funnel_shape.h"

namespace tornado {

std::vector<DensityLayer> DensityParams::defaultLayers() {
    // The wall's outline is the fitted funnel's: where a matched render's funnel is half opaque
    // it lies on the footage's silhouette. The wall's soft skin and its fBm reach past its radius
    // (about a pixel on the real clip's 15-40 px radii), so the wall sits 0.04 radii in and the
    // faint sheath on the fit's radius (measured: docs/benchmarks.md, the look one change at a
    // time).
    // The wall's depth is what fills the grid at the wide top (the renderer scales the density
    // to the wall's optical depth, so its opacity does not follow it).
    DensityLayer wall;  // the condensation funnel: dense skin, hollow beyond an eighth of the radius
    wall.offsetRadii = -0.04;
    wall.thicknessRadii = 0.12;
    wall.displacementRadii = 0.06;
    wall.featureMeters = 24;
    wall.density = 1;
    wall.gain = 0.6;
    wall.detailRadii = 0.25;
    DensityLayer sheath;  // thin, faint, wispy outer dust sheath with finer, larger displacement
    sheath.offsetRadii = 0;
    sheath.thicknessRadii = 0.12;
    sheath.displacementRadii = 0.15;
    sheath.featureMeters = 14;
    sheath.density = 0.15;
    sheath.bias = 0.35;
    sheath.detailRadii = 0.45;
    return {wall, sheath};
}

const OptionTable<FbmParams>& fbmTable() {
    static const OptionTable<FbmParams> t = [] {
        OptionTable<FbmParams> t("fbm");
        t.value("octaves", &FbmParams::octaves, "fBm octaves (a fraction weights the last)", {1, 12}, "--octaves");
        t.value("lacunarity", &FbmParams::lacunarity, "fBm frequency ratio", {1.01, 4}, "--lacunarity");
        t.value("gain", &FbmParams::gain, "fBm amplitude ratio", {0.01, 0.99}, "--gain");
        return t;
    }();
    return t;
}

const OptionTable<DensityLayer>& densityLayerTable() {
    static const OptionTable<DensityLayer> t = [] {
        using L = DensityLayer;
        OptionTable<L> t("layer");
        t.value("offset_radii", &L::offsetRadii, "surface offset from the funnel wall (funnel radii, + outward)",
                {-0.9, 5});
        t.value("thickness_radii", &L::thicknessRadii, "inward fade depth (shell radii)", {0.001, 2});
        t.value("displacement_radii", &L::displacementRadii, "fBm displacement amplitude (shell radii)", {0, 2});
        t.value("feature_m", &L::featureMeters, "first fBm octave's feature size (m)", {0.01, 1e4});
        t.value("density", &L::density, "peak density", {0, 1e3});
        t.value("bias", &L::bias, "Perlin bias (0.5 = identity)", {0.001, 0.999});
        t.value("gain", &L::gain, "Perlin gain (0.5 = identity, > 0.5 sharper skin)", {0.001, 0.999});
        t.value("detail_radii", &L::detailRadii, "3-D detail's displacement amplitude (shell radii; density.detail)",
                {0, 2});
        return t;
    }();
    return t;
}

const OptionTable<DustSkirt>& dustSkirtTable() {
    static const OptionTable<DustSkirt> t = [] {
        using K = DustSkirt;
        OptionTable<K> t("skirt");
        t.value("enabled", &K::enabled, "a dust skirt where the funnel meets the ground");
        t.value("radius_scale", &K::radiusScale, "skirt radius / funnel radius at the ground", {0.01, 20});
        t.value("height_fraction", &K::heightFraction, "skirt height / funnel height", {0.001, 1});
        t.value("thickness_radii", &K::thicknessRadii, "inward fade depth (skirt radii)", {0.001, 1});
        t.value("displacement_radii", &K::displacementRadii, "fBm displacement amplitude (skirt radii)", {0, 1});
        t.value("feature_m", &K::featureMeters, "first fBm octave's feature size (m)", {0.01, 1e4});
        t.value("density", &K::density, "peak density", {0, 1e3});
        return t;
    }();
    return t;
}

const OptionTable<FunnelDetail>& funnelDetailTable() {
    static const OptionTable<FunnelDetail> t = [] {
        using K = FunnelDetail;
        OptionTable<K> t("detail");
        t.value("enabled", &K::enabled, "3-D turbulent detail in the layers, swirling and rising with the vortex",
                {}, "--funnel-detail");
        t.value("feature_m", &K::featureMeters, "the detail's first octave, horizontal size (m)", {0.01, 1e4},
                "--detail-feature");
        t.value("stretch", &K::stretch, "the detail's height / width (vertical striation)", {1, 50});
        t.value("warp", &K::warp, "vertical domain warp of the detail (first-octave features)", {0, 10});
        t.value("clamp_fraction", &K::clampFraction, "the detail's clamp, fraction of its fBm's bound", {0.05, 1});
        t.value("density_variation", &K::densityVariation, "how much the density follows the detail", {0, 1});
        t.value("limb_damping", &K::limbDamping,
                "the detail's strength is 1 - this at the funnel's +-X sides, the matched view's outline (camera on +Z)",
                {0, 1});
        t.section("fbm", &K::fbm, fbmTable(), "detail");
        return t;
    }();
    return t;
}

const OptionTable<DensityParams>& densityTable() {
    static const OptionTable<DensityParams> t = [] {
        using D = DensityParams;
        OptionTable<D> t("density");
        // "layers": an array of 1 to 8 layer objects; a given array replaces the default layers
        // (entry i starts from default layer i, so a partial object changes only what it names).
        OptionTable<D>::Entry layers;
        layers.key = "layers";
        layers.doc = "shell layers (1 to 8)";
        layers.read = [](JsonFields& f, D& o) {
            const nlohmann::json* arr = f.raw("layers");
            if (!arr) return;
            if (!arr->is_array() || arr->empty() || arr->size() > 8) {
                f.error("layers", "expected an array of 1 to 8 layer objects, found " + arr->dump().substr(0, 80));
                return;
            }
            std::vector<DensityLayer> out;
            for (size_t i = 0; i < arr->size(); ++i) {
                DensityLayer l = i < o.layers.size() ? o.layers[i] : DensityLayer{};
                densityLayerTable().read(f.element("layers", i), l);
                out.push_back(l);
            }
            o.layers = out;
        };
        layers.write = [](nlohmann::json& j, const D& o) {
            nlohmann::json a = nlohmann::json::array();
            for (const DensityLayer& l : o.layers) a.push_back(densityLayerTable().toJson(l));
            j["layers"] = a;
        };
        layers.validate = [](const D& o, const std::string& path, std::vector<std::string>& e) {
            if (o.layers.empty() && !o.skirt.enabled) e.push_back(path + ".layers is empty and the skirt is off: nothing to bake");
            if (o.layers.size() > 8) e.push_back(path + ".layers has " + std::to_string(o.layers.size()) + " layers, at most 8");
            for (size_t k = 0; k < o.layers.size(); ++k)
                densityLayerTable().validateInto(o.layers[k], path + ".layers[" + std::to_string(k) + "]", e);
        };
        layers.describe = [](const D& o, const std::string& path, std::vector<KeyDoc>& out) {
            out.push_back({OptionTable<D>::join(path, "layers"), "[{...}, ...]", nlohmann::json(nullptr), "1 to 8 objects", "",
                           "shell layers; a given array replaces the default layers, entry i starting from default layer i"});
            densityLayerTable().describeInto(o.layers.empty() ? DensityLayer{} : o.layers.front(),
                                             OptionTable<D>::join(path, "layers[]"), out);
        };
        t.custom(layers);
        t.section("skirt", &D::skirt, dustSkirtTable());
        t.section("fbm", &D::fbm, fbmTable());
        t.section("detail", &D::detail, funnelDetailTable());
        t.value("rise_m_per_s", &D::riseMetersPerSecond, "upward drift of the dust texture (m/s)", {-1e3, 1e3},
                "--rise-speed");
        t.value("swirl_scale", &D::swirlScale, "multiplier on the vortex's angular speed for the texture", {0, 100});
        t.value("edge_radii", &D::edgeRadii, "soft skin width (funnel radii)", {0, 0.99});
        t.value("edge_voxels", &D::edgeVoxels, "minimum skin width (voxels)", {0.5, 100});
        t.value("top_fade_fraction", &D::topFadeFraction, "fraction of the height over which the top fades",
                {0.001, 1});
        t.value("cutoff", &D::cutoff, "voxels below this density are pruned", {1e-6, 0.99}, "--cutoff");
        t.value("seed", &D::seed, "noise seed", {}, "--seed");
        return t;
    }();
    return t;
}

std::vector<std::string> DensityParams::validate(const std::string& prefix) const {
    return densityTable().validate(*this, prefix);
}

namespace {

constexpr double kTwoPi = 6.28318530717958647692;
// Padding of the per-block noise bounds (noise units): covers the bilinear interpolation's
// rounding (about 1e-7) many times over.
constexpr float kNoisePad = 1e-4f;
// Padding of boxBand's angle range (rad): fastAtan2's error is about 1e-5 rad.
constexpr double kAngleMargin = 1e-3;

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
/// sin and cos of x by range reduction to [-pi, pi) and Taylor polynomials to degree 15 and 16
/// (error below 1e-6): the same operations as the AVX2 kernel's, so both give the same bits.
inline void sinCosPoly(double x, double& s, double& c) {
    const double turns = x * (1 / kTwoPi) + 0.5;
    int k = int(turns);
    if (turns < k) --k;
    const double a = x - double(k) * kTwoPi, a2 = a * a;
    s = a * (1 + a2 * (-1.0 / 6 + a2 * (1.0 / 120 + a2 * (-1.0 / 5040 + a2 * (1.0 / 362880 + a2 * (-1.0 / 39916800 +
        a2 * (1.0 / 6227020800 + a2 * (-1.0 / 1307674368000))))))));
    c = 1 + a2 * (-0.5 + a2 * (1.0 / 24 + a2 * (-1.0 / 720 + a2 * (1.0 / 40320 + a2 * (-1.0 / 3628800 +
        a2 * (1.0 / 479001600 + a2 * (-1.0 / 87178291200 + a2 * (1.0 / 20922789888000))))))));
}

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
struct FunnelDensity::NoiseTable {
    int nTheta = 0, nRows = 0, nBlocks = 0;
    double dy = 1, invDy = 1;
    std::vector<float> v, rowMax;
    /// Per row pair j (rows j, j + 1; j < nRows - 1) and block b: the range of v over columns
    /// b kNoiseBlock ... (b + 1) kNoiseBlock (the next block's first column included, wrapping),
    /// padded by kNoisePad; pairLo/pairHi over the whole row pair.
    std::vector<float> blockLo, blockHi, pairLo, pairHi;
    /// The row pair that rowsAt(y) interpolates between.
    int pairAt(double y) const {
        const double u = std::clamp(y * invDy, 0.0, double(nRows - 1));
        return std::min(int(u), nRows - 2);
    }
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

double funnelDensityTop(const FunnelShape& shape, const DensityParams& params, bool followedIntoCloud) {
    if (shape.sections().empty()) return 0;
    return followedIntoCloud ? shape.topY() : shape.topY() * (1 + params.topFadeFraction);
}

FunnelDensity::FunnelDensity(const DensityParams& params, const WindModel& wind, const FunnelShape& shape,
                           double timeSeconds, double voxelMeters, bool tabulate, DensityEval eval,
                           bool followedIntoCloud)
    : params_(params), eval_(eval), avx2_(eval == DensityEval::Culled && avx2Kernels()), wind_(wind), shape_(shape),
      time_(timeSeconds), voxel_(voxelMeters) {
    height_ = shape.sections().empty() ? 0 : shape.topY();
    top_ = funnelDensityTop(shape, params, followedIntoCloud);
    fade_ = params.topFadeFraction * height_;
    rf0_ = shape.sections().empty() ? 0 : shape.radiusAt(0);
    for (size_t k = 0; k < params.layers.size(); ++k) {
        const DensityLayer& l = params.layers[k];
        shells_.push_back({false, l.offsetRadii, l.thicknessRadii, l.displacementRadii, l.featureMeters, l.density,
                           l.bias, l.gain, l.detailRadii, 1 / l.bias - 2, 1 / (1 - l.gain) - 2, std::make_unique<Fbm>(params.fbm, hashMix(params.seed * 31 + k)),
                           latticeOffset(params.seed, k), nullptr});
    }
    const DustSkirt& sk = params.skirt;
    if (sk.enabled)
        shells_.push_back({true, 0, sk.thicknessRadii, sk.displacementRadii, sk.featureMeters, sk.density, 0.5, 0.5, 0.0, 0.0, 0.0,
                           std::make_unique<Fbm>(params.fbm, hashMix(params.seed * 31 + 1000)),
                           latticeOffset(params.seed, 1000), nullptr});
    const FunnelDetail& d = params.detail;
    const bool detailed = std::any_of(params.layers.begin(), params.layers.end(),
                                      [](const DensityLayer& l) { return l.detailRadii > 0; });
    if (d.enabled && (detailed || d.densityVariation > 0) && !params.layers.empty()) {
        detail_ = std::make_unique<Fbm>(d.fbm, hashMix(params.seed * 31 + 2000));
        warp_ = std::make_unique<Fbm>(FbmParams{1, 2.02, 0.5}, hashMix(params.seed * 31 + 3000));
        detailBound_ = d.clampFraction * detail_->amplitudeBound();
        detailInvF_ = 1 / d.featureMeters;
        detailInvFy_ = 1 / (d.featureMeters * d.stretch);
        detailWarp_ = d.warp;
        detailVar_ = d.densityVariation;
        detailLimb_ = d.limbDamping;
        detailOffset_ = latticeOffset(params.seed, 2000);
    }
    // Omega(r, R) = g(r / R) / R for both profiles: tabulate g on [0, kOmegaMaxX].
    omega_.resize(kOmegaSamples + 1);
    for (int i = 0; i <= kOmegaSamples; ++i) omega_[size_t(i)] = angularSpeed(wind, kOmegaMaxX * i / kOmegaSamples, 1.0);
    bool up = true, down = true;
    for (int i = 0; i < kOmegaSamples; ++i) {
        up = up && omega_[size_t(i) + 1] >= omega_[size_t(i)];
        down = down && omega_[size_t(i) + 1] <= omega_[size_t(i)];
    }
    omegaMonotone_ = up || down;
    if (tabulate && top_ > 0)
        for (Shell& sh : shells_) sh.table = buildTable(sh);
}

FunnelDensity::~FunnelDensity() = default;

double FunnelDensity::skirtHeight() const { return params_.skirt.heightFraction * height_; }

double FunnelDensity::shellRadius(const Shell& sh, double y, double rf) const {
    if (!sh.skirt) return rf * (1 + sh.offset);
    const double h = skirtHeight();
    if (y < 0 || y > h || h <= 0) return 0;
    return params_.skirt.radiusScale * rf0_ * (1 - 0.4 * y / h);
}

std::unique_ptr<FunnelDensity::NoiseTable> FunnelDensity::buildTable(const Shell& sh) const {
    auto t = std::make_unique<NoiseTable>();
    const double top = sh.skirt ? skirtHeight() : top_;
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
        float* row = t->v.data() + size_t(j) * t->nTheta;
        if (eval_ == DensityEval::Baseline) {
            for (int i = 0; i < t->nTheta; ++i) {
                const float n = (*sh.fbm)(float(R * cosT[size_t(i)] * inv + sh.offsetLattice.x),
                                          float((y - rise) * inv + sh.offsetLattice.y),
                                          float(-R * sinT[size_t(i)] * inv + sh.offsetLattice.z));
                row[i] = n;
                m = std::max(m, std::abs(n));
            }
        } else {  // the same lattice points, evaluated as a batch
            const size_t n = size_t(t->nTheta);
            std::vector<float> xs(n), ys(n, float((y - rise) * inv + sh.offsetLattice.y)), zs(n);
            for (size_t i = 0; i < n; ++i) {
                xs[i] = float(R * cosT[i] * inv + sh.offsetLattice.x);
                zs[i] = float(-R * sinT[i] * inv + sh.offsetLattice.z);
            }
            sh.fbm->evalMany(xs.data(), ys.data(), zs.data(), t->nTheta, row);
            for (size_t i = 0; i < n; ++i) m = std::max(m, std::abs(row[i]));
        }
        t->rowMax[size_t(j)] = m;
    });
    // Per-angle bounds for the culls: noise range per block of columns over each row pair.
    const int nT = t->nTheta, nB = (nT + kNoiseBlock - 1) / kNoiseBlock, pairs = t->nRows - 1;
    t->nBlocks = nB;
    t->blockLo.assign(size_t(pairs) * nB, 0.f);
    t->blockHi.assign(size_t(pairs) * nB, 0.f);
    t->pairLo.assign(size_t(pairs), 0.f);
    t->pairHi.assign(size_t(pairs), 0.f);
    tbb::parallel_for(0, pairs, [&](int j) {
        const float* r0 = t->v.data() + size_t(j) * nT;
        const float* r1 = r0 + nT;
        float pLo = 1e30f, pHi = -1e30f;
        for (int b = 0; b < nB; ++b) {
            float lo = 1e30f, hi = -1e30f;
            const int c1 = std::min((b + 1) * kNoiseBlock, nT);
            for (int c = b * kNoiseBlock; c <= c1; ++c) {
                const int i = c == nT ? 0 : c;
                lo = std::min({lo, r0[i], r1[i]});
                hi = std::max({hi, r0[i], r1[i]});
            }
            t->blockLo[size_t(j) * nB + b] = lo - kNoisePad;
            t->blockHi[size_t(j) * nB + b] = hi + kNoisePad;
            pLo = std::min(pLo, lo);
            pHi = std::max(pHi, hi);
        }
        t->pairLo[size_t(j)] = pLo - kNoisePad;
        t->pairHi[size_t(j)] = pHi + kNoisePad;
    });
    return t;
}

double FunnelDensity::omegaAt(double r, double R, double invR) const {
    const double x = r * invR;
    if (x >= kOmegaMaxX) return angularSpeed(wind_, r, R);
    const double u = x * (kOmegaSamples / kOmegaMaxX);
    const int i = std::min(int(u), kOmegaSamples - 1);
    return (omega_[size_t(i)] + (u - i) * (omega_[size_t(i) + 1] - omega_[size_t(i)])) * invR;
}

double FunnelDensity::displacementBound(const Shell& sh, double y) const {
    return sh.table ? sh.table->maxNear(y) : sh.fbm->amplitudeBound();
}

double FunnelDensity::detailReach(const Shell& sh, double R) const {
    return detail_ && !sh.skirt ? sh.detail * R * detailBound_ : 0;
}

float FunnelDensity::detailAt(double dx, double dz, double phi, const DensityRow& row) const {
    if (!detail_) return 0;
    double sn, cs;
    sinCosPoly(phi, sn, cs);
    // (dx, dz) turned back by the swirl: the point's place in the vortex's frame at t = 0.
    const double qx = (dx * cs - dz * sn) * detailInvF_ + detailOffset_.x;
    const double qz = (dz * cs + dx * sn) * detailInvF_ + detailOffset_.z;
    const float w = (*warp_)(float(0.5 * qx), float(0.5 * row.detailY), float(0.5 * qz));
    const float n = (*detail_)(float(qx), float(row.detailY + detailWarp_ * double(w)), float(qz));
    const float b = float(detailBound_);
    return n < -b ? -b : (n > b ? b : n);
}

DensityRow FunnelDensity::row(double y, const Vec3& c, double rf) const {
    DensityRow row;
    row.y = y;
    row.c = c;
    row.rf = rf;
    row.windRadius = std::max(wind_.coreRadiusScale * rf, 1e-3);
    row.invWindRadius = 1 / row.windRadius;
    row.detailY = (y - params_.riseMetersPerSecond * time_) * detailInvFy_ + detailOffset_.y;
    if (y < 0 || y >= top_) return row;
    // Fade into the cloud base (smoothstep) over fade_ up to top_: opaque up to the fitted top,
    // whose circle the matched view sees on the fit's top row, gone topFadeFraction higher up,
    // inside the wall cloud (CloudDeck, anchored on top()); followed into the cloud, gone at it.
    const double t = fade_ > 0 ? std::clamp((top_ - y) / fade_, 0.0, 1.0) : 1.0;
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
        r.detailAmp = detail_ && !sh.skirt ? sh.detail * R : 0;
        r.mulA = 1;
        r.mulB = detail_ && !sh.skirt ? detailVar_ / detailBound_ : 0;
        row.detail = row.detail || r.detailAmp != 0 || r.mulB != 0;
        const double reach = detailReach(sh, R);
        const double bound = r.amp * displacementBound(sh, y) + reach;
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
        r.blockLo = r.blockHi = nullptr;
        r.pairLo = -1e30f;
        r.pairHi = 1e30f;
        r.tableFrac = 0;
        r.nTheta = 0;
        r.thetaScale = 0;
        // Exactly 0 outside (R + amp n - depth, R + amp n + w/2); the margin covers the rounding
        // of u = r - R - amp n and of its products with invW / invDepth.
        const double eps = 1e-7 * (R + r.amp + reach + w + depth);
        r.zeroLo = R - depth - reach - eps;
        r.zeroHi = R + 0.5 * w + reach + eps;
        if (sh.table) {
            sh.table->rowsAt(y, r.table0, r.table1, r.tableFrac);
            r.nTheta = sh.table->nTheta;
            r.thetaScale = sh.table->nTheta / kTwoPi;
            const int j = sh.table->pairAt(y);
            r.blockLo = sh.table->blockLo.data() + size_t(j) * sh.table->nBlocks;
            r.blockHi = sh.table->blockHi.data() + size_t(j) * sh.table->nBlocks;
            r.pairLo = sh.table->pairLo[size_t(j)];
            r.pairHi = sh.table->pairHi[size_t(j)];
        }
        row.band.rMin = std::min(row.band.rMin, r.rLo);
        row.band.rMax = std::max(row.band.rMax, r.rHi);
    }
    if (row.n == 0) row.band = {};
    row.band.rMin = std::max(row.band.rMin, 0.0);
    return row;
}

[[gnu::always_inline]] inline float FunnelDensity::densityOffset(double dx, double dz, const DensityRow& row) const {
    const double r = std::sqrt(dx * dx + dz * dz);
    // Cheap rejection before any lookup: outside every shell's reach the density is 0.
    if (r < row.band.rMin || r > row.band.rMax) return 0;
    // The texture at angle theta now is the one that stood at theta - phi at t = 0:
    // phi = swirlScale * Omega(r, R_max wind) * t (signed: CCW positive seen from above).
    const double phi = params_.swirlScale * omegaAt(r, row.windRadius, row.invWindRadius) * time_;
    const double theta0 = fastAtan2(-dz, dx) - phi;
    const int turns = wholeTurns(theta0);
    const double n = row.detail ? double(detailAt(dx, dz, phi, row)) * (1 - detailLimb_ * (dx * dx) / (r * r + 1e-12)) : 0.0;
    double sum = 0;
    for (int k = 0; k < row.n; ++k) {
        const DensityRow::ShellRow& s = row.s[k];
        if (r < s.rLo || r > s.rHi) continue;
        TORNADO_CHECK(s.table0 != nullptr);
        const double u = r - s.R - s.amp * double(sampleRow(s, theta0, turns)) - s.detailAmp * n;
        sum += s.weight * shape01(shellProfile(u, s.invW, s.invDepth), s.bias, s.gain, s.kBias, s.kGain) *
               (s.mulA + s.mulB * n);
    }
    return sum > 0 ? float(sum * row.fade) : 0.f;
}

float FunnelDensity::densityAt(const Vec3& p, const DensityRow& row) const {
    if (row.n == 0 || row.fade <= 0) return 0;
    return densityOffset(p.x - row.c.x, p.z - row.c.z, row);
}

// densityOffset for n <= kChunk voxels of a z run, with the same operations in the same order
// (hence the same values), except that only the shells whose noise block (and `shells`, when
// given) allows a non-zero value are looked up: a skipped shell would have added exactly 0.
void FunnelDensity::densityChunk(const DensityRow& row, const RadialBand* shells, double dx, int iz0, int n,
                                double step, float* out) const {
    for (int k = 0; k < row.n; ++k) TORNADO_CHECK(row.s[k].table0 != nullptr);
    const double rMin = row.band.rMin, rMax = row.band.rMax, swirl = params_.swirlScale;
    for (int i = 0; i < n; ++i) {
        const double dz = (iz0 + i) * step - row.c.z;
        const double ri = std::sqrt(dx * dx + dz * dz);
        if (ri < rMin || ri > rMax) {
            out[i] = 0;
            continue;
        }
        const double phi = swirl * omegaAt(ri, row.windRadius, row.invWindRadius) * time_;
        const double theta0 = fastAtan2(-dz, dx) - phi;
        const int turns = wholeTurns(theta0);
        const double nd =
            row.detail ? double(detailAt(dx, dz, phi, row)) * (1 - detailLimb_ * (dx * dx) / (ri * ri + 1e-12)) : 0.0;
        double sum = 0;
        for (int k = 0; k < row.n; ++k) {
            const DensityRow::ShellRow& s = row.s[k];
            const double lo = shells ? shells[k].rMin : s.rLo, hi = shells ? shells[k].rMax : s.rHi;
            if (ri < lo || ri > hi) continue;
            const int nTheta = s.nTheta;
            double t = theta0 * s.thetaScale;  // sampleRow, with the block test after the column
            t -= double(turns) * nTheta;
            int i0 = std::max(int(t), 0);
            const float ft = float(t - i0);
            i0 = std::min(i0, nTheta - 1);
            const int blk = i0 / kNoiseBlock;
            if (ri <= s.zeroLo + s.amp * double(s.blockLo[blk]) || ri >= s.zeroHi + s.amp * double(s.blockHi[blk]))
                continue;
            const int i1 = i0 + 1 == nTheta ? 0 : i0 + 1;
            const float* r0 = s.table0;
            const float* r1 = s.table1;
            const float a = r0[i0] + ft * (r0[i1] - r0[i0]), b = r1[i0] + ft * (r1[i1] - r1[i0]);
            const double u = ri - s.R - s.amp * double(a + s.tableFrac * (b - a)) - s.detailAmp * nd;
            sum += s.weight * shape01(shellProfile(u, s.invW, s.invDepth), s.bias, s.gain, s.kBias, s.kGain) *
                   (s.mulA + s.mulB * nd);
        }
        out[i] = sum > 0 ? float(sum * row.fade) : 0.f;
    }
}

#if defined(TORNADO_AVX2_KERNELS)
// detailAt for the 8 lanes of an AVX2 chunk: sinCosPoly and the turn in 4-wide doubles (the same
// operations), the two fBm through Fbm::evalMany (bit-identical to the pointwise calls).
__attribute__((target("avx2"))) void FunnelDensity::detailMany(const DensityRow& row, double dx, const __m256d* dz,
                                                               const __m256d* phi, __m256d* out) const {
    alignas(32) double qx[8], qz[8];
    const __m256d vdx = _mm256_set1_pd(dx), one = _mm256_set1_pd(1.0), twoPi = _mm256_set1_pd(kTwoPi);
    for (int q = 0; q < 2; ++q) {
        const __m256d turns = _mm256_add_pd(_mm256_mul_pd(phi[q], _mm256_set1_pd(1 / kTwoPi)), _mm256_set1_pd(0.5));
        const __m256d k0 = _mm256_cvtepi32_pd(_mm256_cvttpd_epi32(turns));
        const __m256d k = _mm256_sub_pd(k0, _mm256_and_pd(_mm256_cmp_pd(turns, k0, _CMP_LT_OQ), one));
        const __m256d a = _mm256_sub_pd(phi[q], _mm256_mul_pd(k, twoPi)), a2 = _mm256_mul_pd(a, a);
        static const double kSin[8] = {1, -1.0 / 6, 1.0 / 120, -1.0 / 5040, 1.0 / 362880, -1.0 / 39916800,
                                       1.0 / 6227020800, -1.0 / 1307674368000};
        static const double kCos[9] = {1, -0.5, 1.0 / 24, -1.0 / 720, 1.0 / 40320, -1.0 / 3628800, 1.0 / 479001600,
                                       -1.0 / 87178291200, 1.0 / 20922789888000};
        __m256d sp = _mm256_set1_pd(kSin[7]), cs = _mm256_set1_pd(kCos[8]);
        for (int i = 6; i >= 0; --i) sp = _mm256_add_pd(_mm256_set1_pd(kSin[i]), _mm256_mul_pd(a2, sp));
        for (int i = 7; i >= 0; --i) cs = _mm256_add_pd(_mm256_set1_pd(kCos[i]), _mm256_mul_pd(a2, cs));
        const __m256d sn = _mm256_mul_pd(a, sp);
        const __m256d invF = _mm256_set1_pd(detailInvF_);
        _mm256_store_pd(qx + 4 * q, _mm256_add_pd(_mm256_mul_pd(_mm256_sub_pd(_mm256_mul_pd(vdx, cs), _mm256_mul_pd(dz[q], sn)), invF),
                                                  _mm256_set1_pd(detailOffset_.x)));
        _mm256_store_pd(qz + 4 * q, _mm256_add_pd(_mm256_mul_pd(_mm256_add_pd(_mm256_mul_pd(dz[q], cs), _mm256_mul_pd(vdx, sn)), invF),
                                                  _mm256_set1_pd(detailOffset_.z)));
    }
    alignas(32) float x[8], y[8], z[8], w[8], n[8];
    for (int i = 0; i < 8; ++i) {
        x[i] = float(0.5 * qx[i]);
        y[i] = float(0.5 * row.detailY);
        z[i] = float(0.5 * qz[i]);
    }
    warp_->evalMany(x, y, z, 8, w);
    for (int i = 0; i < 8; ++i) {
        x[i] = float(qx[i]);
        y[i] = float(row.detailY + detailWarp_ * double(w[i]));
        z[i] = float(qz[i]);
    }
    detail_->evalMany(x, y, z, 8, n);
    const float b = float(detailBound_);
    for (int i = 0; i < 8; ++i) n[i] = n[i] < -b ? -b : (n[i] > b ? b : n[i]);
    out[0] = _mm256_cvtps_pd(_mm_load_ps(n));
    out[1] = _mm256_cvtps_pd(_mm_load_ps(n + 4));
}

namespace {

// densityChunk on 4 lanes per instruction: IEEE double and float operations give the same
// results packed as scalar (no FMA is enabled), each branch of the scalar code becomes a blend
// that picks what the branch would have computed, table reads become gathers.
#define TORNADO_AVX2 __attribute__((target("avx2")))

struct ChunkContext {
    const double* omega;  // FunnelDensity::omega_
    int omegaLast;        // kOmegaSamples - 1
    double omegaPerX, omegaMaxX, swirl, time;
    const WindModel* wind;
    const FunnelDensity* field;  // detailMany
    double limb;                 // FunnelDetail::limbDamping (0 without the detail)
};

TORNADO_AVX2 inline __m256d pick(__m256d m, __m256d a, __m256d b) { return _mm256_blendv_pd(b, a, m); }
TORNADO_AVX2 inline __m256d lt(__m256d a, __m256d b) { return _mm256_cmp_pd(a, b, _CMP_LT_OQ); }
TORNADO_AVX2 inline __m256d le(__m256d a, __m256d b) { return _mm256_cmp_pd(a, b, _CMP_LE_OQ); }
/// std::clamp(v, 0, 1): v < 0 ? 0 : (1 < v ? 1 : v).
TORNADO_AVX2 inline __m256d clamp01x4(__m256d v) {
    const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
    return pick(lt(v, zero), zero, pick(lt(one, v), one, v));
}
/// shape01 of t in [0, 1] (the gain's two branches share one division: x = 2t or 2 - 2t).
TORNADO_AVX2 inline __m256d shape01x4(__m256d t, const DensityRow::ShellRow& s) {
    const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), half = _mm256_set1_pd(0.5), two = _mm256_set1_pd(2.0);
    __m256d v = t;
    if (s.bias != 0.5) v = _mm256_div_pd(v, _mm256_add_pd(_mm256_mul_pd(_mm256_set1_pd(s.kBias), _mm256_sub_pd(one, v)), one));
    if (s.gain != 0.5) {
        const __m256d low = lt(v, half);
        const __m256d x = pick(low, _mm256_mul_pd(two, v), _mm256_sub_pd(two, _mm256_mul_pd(two, v)));
        const __m256d g = _mm256_mul_pd(half, _mm256_div_pd(x, _mm256_add_pd(_mm256_mul_pd(_mm256_set1_pd(s.kGain), _mm256_sub_pd(one, x)), one)));
        v = pick(low, g, _mm256_sub_pd(one, g));
    }
    return pick(le(t, zero), zero, pick(_mm256_cmp_pd(t, one, _CMP_GE_OQ), one, v));
}

TORNADO_AVX2 void densityChunkAvx2(const DensityRow& row, const ChunkContext& c, const RadialBand* shells, double dx,
                                   int iz0, int n, double step, float* out) {
    const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), sign = _mm256_set1_pd(-0.0);
    const __m256d vdx = _mm256_set1_pd(dx), ax = _mm256_set1_pd(std::fabs(dx)), vstep = _mm256_set1_pd(step);
    const __m256d vcz = _mm256_set1_pd(row.c.z), rMin = _mm256_set1_pd(row.band.rMin), rMax = _mm256_set1_pd(row.band.rMax);
    const __m256d invWR = _mm256_set1_pd(row.invWindRadius);
    __m256d vr[2] = {zero, zero}, vth[2] = {zero, zero}, vturns[2] = {zero, zero}, vsum[2] = {zero, zero},
            vlive[2] = {zero, zero}, vphi[2] = {zero, zero}, vdz[2] = {zero, zero}, vn[2] = {zero, zero};
    int any = 0;
    for (int q = 0; q < 2; ++q) {
        const int valid = n - 4 * q;
        if (valid <= 0) break;
        const __m256d iz = _mm256_cvtepi32_pd(_mm_add_epi32(_mm_set1_epi32(iz0 + 4 * q), _mm_setr_epi32(0, 1, 2, 3)));
        const __m256d dz = _mm256_sub_pd(_mm256_mul_pd(iz, vstep), vcz);
        const __m256d r = _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(vdx, vdx), _mm256_mul_pd(dz, dz)));
        const __m256d inLanes = _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_set1_epi64x(valid), _mm256_setr_epi64x(0, 1, 2, 3)));
        const __m256d live = _mm256_andnot_pd(_mm256_or_pd(lt(r, rMin), lt(rMax, r)), inLanes);
        if (!_mm256_movemask_pd(live)) continue;
        any = 1;
        vlive[q] = live;
        vr[q] = r;
        // fastAtan2(-dz, dx).
        const __m256d y = _mm256_xor_pd(dz, sign), ay = _mm256_andnot_pd(sign, y);
        const __m256d mx = pick(lt(ax, ay), ay, ax), mn = pick(lt(ay, ax), ay, ax);
        const __m256d a = _mm256_div_pd(mn, mx), s = _mm256_mul_pd(a, a);
        __m256d t = _mm256_add_pd(_mm256_mul_pd(_mm256_set1_pd(-0.0134804), s), _mm256_set1_pd(0.0574773));
        t = _mm256_sub_pd(_mm256_mul_pd(t, s), _mm256_set1_pd(0.1212390));
        t = _mm256_add_pd(_mm256_mul_pd(t, s), _mm256_set1_pd(0.1956359));
        t = _mm256_sub_pd(_mm256_mul_pd(t, s), _mm256_set1_pd(0.3329946));
        t = _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(t, s), a), a);
        t = pick(lt(ax, ay), _mm256_sub_pd(_mm256_set1_pd(1.57079632679489662), t), t);
        if (dx < 0) t = _mm256_sub_pd(_mm256_set1_pd(3.14159265358979324), t);
        t = pick(lt(y, zero), _mm256_xor_pd(t, sign), t);
        t = pick(_mm256_cmp_pd(mx, zero, _CMP_EQ_OQ), zero, t);
        // omegaAt(r, windRadius, invWindRadius); beyond the table's end, the formula.
        const __m256d xw = _mm256_mul_pd(r, invWR), u = _mm256_mul_pd(xw, _mm256_set1_pd(c.omegaPerX));
        const __m128i iu = _mm_min_epi32(_mm_max_epi32(_mm256_cvttpd_epi32(u), _mm_setzero_si128()), _mm_set1_epi32(c.omegaLast));
        const __m256d all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));  // (the masked form: no -Wmaybe-uninitialized)
        const __m256d o0 = _mm256_mask_i32gather_pd(zero, c.omega, iu, all, 8);
        const __m256d o1 = _mm256_mask_i32gather_pd(zero, c.omega + 1, iu, all, 8);
        __m256d om = _mm256_mul_pd(_mm256_add_pd(o0, _mm256_mul_pd(_mm256_sub_pd(u, _mm256_cvtepi32_pd(iu)), _mm256_sub_pd(o1, o0))), invWR);
        if (const int far = _mm256_movemask_pd(_mm256_and_pd(_mm256_cmp_pd(xw, _mm256_set1_pd(c.omegaMaxX), _CMP_GE_OQ), live))) {
            alignas(32) double rr[4], oo[4];
            _mm256_store_pd(rr, r);
            _mm256_store_pd(oo, om);
            for (int l = 0; l < 4; ++l)
                if (far >> l & 1) oo[l] = angularSpeed(*c.wind, rr[l], row.windRadius);
            om = _mm256_load_pd(oo);
        }
        const __m256d phi = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(c.swirl), om), _mm256_set1_pd(c.time));
        const __m256d th0 = _mm256_sub_pd(t, phi);
        vth[q] = th0;
        vphi[q] = phi;
        vdz[q] = dz;
        // wholeTurns(theta0), as a double.
        const __m256d turns = _mm256_mul_pd(th0, _mm256_set1_pd(1 / kTwoPi));
        const __m256d k = _mm256_cvtepi32_pd(_mm256_cvttpd_epi32(turns));
        vturns[q] = _mm256_sub_pd(k, _mm256_and_pd(lt(turns, k), one));
    }
    if (any && row.detail) {
        c.field->detailMany(row, dx, vdz, vphi, vn);
        // Weaker toward the matched view's limbs (FunnelDetail::limbDamping).
        const __m256d dx2 = _mm256_mul_pd(vdx, vdx), limb = _mm256_set1_pd(c.limb);
        for (int q = 0; q < 2; ++q) {
            const __m256d rr = _mm256_add_pd(_mm256_mul_pd(vr[q], vr[q]), _mm256_set1_pd(1e-12));
            vn[q] = _mm256_mul_pd(vn[q], _mm256_sub_pd(one, _mm256_div_pd(_mm256_mul_pd(limb, dx2), rr)));
        }
    }
    if (any)
        for (int k = 0; k < row.n; ++k) {
            const DensityRow::ShellRow& s = row.s[k];
            const double sLo = shells ? shells[k].rMin : s.rLo, sHi = shells ? shells[k].rMax : s.rHi;
            if (sHi < sLo) continue;
            const __m256d lo = _mm256_set1_pd(sLo), hi = _mm256_set1_pd(sHi), amp = _mm256_set1_pd(s.amp);
            const __m128i last = _mm_set1_epi32(s.nTheta - 1), wrap = _mm_set1_epi32(s.nTheta);
            const bool twoRows = s.tableFrac != 0.f;  // else a + 0 (b - a) = a: row 1 not needed
            for (int q = 0; q < 2; ++q) {
                const __m256d r = vr[q];
                __m256d m = _mm256_andnot_pd(_mm256_or_pd(lt(r, lo), lt(hi, r)), vlive[q]);
                if (!_mm256_movemask_pd(m)) continue;
                // sampleRow: the column, then the block test, then the bilinear lookup.
                const __m256d t = _mm256_sub_pd(_mm256_mul_pd(vth[q], _mm256_set1_pd(s.thetaScale)),
                                                _mm256_mul_pd(vturns[q], _mm256_set1_pd(double(s.nTheta))));
                const __m128i ti = _mm_max_epi32(_mm256_cvttpd_epi32(t), _mm_setzero_si128());
                const __m128 ft = _mm256_cvtpd_ps(_mm256_sub_pd(t, _mm256_cvtepi32_pd(ti)));
                const __m128i ci = _mm_min_epi32(ti, last), blk = _mm_srli_epi32(ci, 3);
                static_assert(kNoiseBlock == 8, "blk = column >> 3");
                const __m256d bLo = _mm256_cvtps_pd(_mm_i32gather_ps(s.blockLo, blk, 4));
                const __m256d bHi = _mm256_cvtps_pd(_mm_i32gather_ps(s.blockHi, blk, 4));
                m = _mm256_andnot_pd(_mm256_or_pd(le(r, _mm256_add_pd(_mm256_set1_pd(s.zeroLo), _mm256_mul_pd(amp, bLo))),
                                                  le(_mm256_add_pd(_mm256_set1_pd(s.zeroHi), _mm256_mul_pd(amp, bHi)), r)),
                                     m);
                if (!_mm256_movemask_pd(m)) continue;
                __m128i di = _mm_add_epi32(ci, _mm_set1_epi32(1));
                di = _mm_andnot_si128(_mm_cmpeq_epi32(di, wrap), di);
                const __m128 a0 = _mm_i32gather_ps(s.table0, ci, 4), a1 = _mm_i32gather_ps(s.table0, di, 4);
                __m128 nz = _mm_add_ps(a0, _mm_mul_ps(ft, _mm_sub_ps(a1, a0)));
                if (twoRows) {
                    const __m128 b0 = _mm_i32gather_ps(s.table1, ci, 4), b1 = _mm_i32gather_ps(s.table1, di, 4);
                    const __m128 b = _mm_add_ps(b0, _mm_mul_ps(ft, _mm_sub_ps(b1, b0)));
                    nz = _mm_add_ps(nz, _mm_mul_ps(_mm_set1_ps(s.tableFrac), _mm_sub_ps(b, nz)));
                }
                const __m256d u = _mm256_sub_pd(_mm256_sub_pd(_mm256_sub_pd(r, _mm256_set1_pd(s.R)), _mm256_mul_pd(amp, _mm256_cvtps_pd(nz))),
                                                _mm256_mul_pd(_mm256_set1_pd(s.detailAmp), vn[q]));
                const __m256d edge = clamp01x4(_mm256_sub_pd(_mm256_set1_pd(0.5), _mm256_mul_pd(u, _mm256_set1_pd(s.invW))));
                const __m256d fade = clamp01x4(_mm256_add_pd(one, _mm256_mul_pd(u, _mm256_set1_pd(s.invDepth))));
                const __m256d add = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(s.weight), shape01x4(_mm256_mul_pd(edge, fade), s)),
                                                  _mm256_add_pd(_mm256_set1_pd(s.mulA), _mm256_mul_pd(_mm256_set1_pd(s.mulB), vn[q])));
                vsum[q] = pick(m, _mm256_add_pd(vsum[q], add), vsum[q]);
            }
        }
    const __m256d rowFade = _mm256_set1_pd(row.fade);
    for (int q = 0; q < 2; ++q) {
        const int valid = n - 4 * q;
        if (valid <= 0) break;
        alignas(16) float f[4];
        _mm_store_ps(f, _mm256_cvtpd_ps(_mm256_mul_pd(vsum[q], rowFade)));  // sum > 0 ? float(sum fade) : 0
        const int pos = _mm256_movemask_pd(_mm256_cmp_pd(vsum[q], zero, _CMP_GT_OQ));
        for (int l = 0; l < valid && l < 4; ++l) out[4 * q + l] = pos >> l & 1 ? f[l] : 0.f;
    }
}

}  // namespace
#endif

void FunnelDensity::densityRun(const DensityRow& row, double x, int iz0, int n, double step, float* out,
                              const RadialBand* shells) const {
    if (row.n == 0 || row.fade <= 0) {
        std::fill(out, out + std::max(n, 0), 0.f);
        return;
    }
    const double dx = x - row.c.x;
    if (eval_ == DensityEval::Baseline) {
        for (int i = 0; i < n; ++i) out[i] = densityOffset(dx, (iz0 + i) * step - row.c.z, row);
        return;
    }
#if defined(TORNADO_AVX2_KERNELS)
    if (avx2_) {
        TORNADO_CHECK(row.s[0].table0 != nullptr);  // a field's shells are all tabulated or none is
        const ChunkContext c{omega_.data(), kOmegaSamples - 1, kOmegaSamples / kOmegaMaxX, kOmegaMaxX,
                             params_.swirlScale, time_, &wind_, this, detailLimb_};
        for (int i = 0; i < n; i += kChunk) densityChunkAvx2(row, c, shells, dx, iz0 + i, std::min(kChunk, n - i), step, out + i);
        return;
    }
#endif
    for (int i = 0; i < n; i += kChunk) densityChunk(row, shells, dx, iz0 + i, std::min(kChunk, n - i), step, out + i);
}

void FunnelDensity::noiseRange(const DensityRow::ShellRow& s, double theta0Lo, double theta0Hi, float& lo,
                              float& hi) const {
    const int nT = s.nTheta;
    const double t0 = theta0Lo * s.thetaScale, t1 = theta0Hi * s.thetaScale;
    lo = s.pairLo;
    hi = s.pairHi;
    if (!(t1 - t0 < nT - 2) || !s.blockLo) return;
    const long long c0 = (long long)std::floor(t0), span = (long long)std::floor(t1) - c0;
    const int c0m = int(((c0 % nT) + nT) % nT);
    const int c1m = c0m + int(span);
    float l = 1e30f, h = -1e30f;
    auto scan = [&](int a, int b) {
        for (int blk = a / kNoiseBlock; blk <= b / kNoiseBlock; ++blk) {
            l = std::min(l, s.blockLo[blk]);
            h = std::max(h, s.blockHi[blk]);
        }
    };
    if (c1m < nT) {
        scan(c0m, c1m);
    } else {
        scan(c0m, nT - 1);
        scan(0, c1m - nT);
    }
    lo = l;
    hi = h;
}

RadialBand FunnelDensity::boxBand(const DensityRow& row, double dx0, double dx1, double dz0, double dz1,
                                 RadialBand* shells) const {
    if (shells) std::fill(shells, shells + row.n, RadialBand{});
    if (row.n == 0 || row.fade <= 0 || row.band.empty()) return {};
    const double nx = std::max({dx0, 0.0, -dx1}), nz = std::max({dz0, 0.0, -dz1});
    const double fx = std::max(std::abs(dx0), std::abs(dx1)), fz = std::max(std::abs(dz0), std::abs(dz1));
    // Padded for the rounding of the per-voxel sqrt(dx^2 + dz^2).
    const double rNear = std::sqrt(nx * nx + nz * nz) * (1 - 1e-12), rFar = std::sqrt(fx * fx + fz * fz) * (1 + 1e-12);
    if (rNear > row.band.rMax || rFar < row.band.rMin) return {};
    // The range of theta0 = theta - phi(r) over the box: theta from the corners (a box that misses
    // the spine spans less than a half turn), phi from the radius range (Omega is monotone).
    bool full = true;
    double lo = 0, hi = 0;
    if (rNear > 0 && omegaMonotone_ && rFar * row.invWindRadius < kOmegaMaxX) {
        const double kPi = 0.5 * kTwoPi, thc = fastAtan2(-0.5 * (dz0 + dz1), 0.5 * (dx0 + dx1));
        double dMin = 0, dMax = 0;
        for (const double cx : {dx0, dx1})
            for (const double cz : {dz0, dz1}) {
                double d = fastAtan2(-cz, cx) - thc;
                if (d > kPi) d -= kTwoPi;
                if (d < -kPi) d += kTwoPi;
                dMin = std::min(dMin, d);
                dMax = std::max(dMax, d);
            }
        const double p0 = params_.swirlScale * omegaAt(rNear, row.windRadius, row.invWindRadius) * time_;
        const double p1 = params_.swirlScale * omegaAt(rFar, row.windRadius, row.invWindRadius) * time_;
        lo = thc + dMin - std::max(p0, p1) - kAngleMargin;
        hi = thc + dMax - std::min(p0, p1) + kAngleMargin;
        full = !(hi - lo < kTwoPi);
    }
    double bLo = 1e300, bHi = -1e300;
    for (int k = 0; k < row.n; ++k) {
        const DensityRow::ShellRow& s = row.s[k];
        float nLo = s.pairLo, nHi = s.pairHi;
        if (!full) noiseRange(s, lo, hi, nLo, nHi);
        const double sLo = std::max(s.rLo, s.zeroLo + s.amp * double(nLo));
        const double sHi = std::min(s.rHi, s.zeroHi + s.amp * double(nHi));
        if (sLo > sHi) continue;
        if (shells) shells[k] = {std::max(sLo, rNear), std::min(sHi, rFar)};
        bLo = std::min(bLo, sLo);
        bHi = std::max(bHi, sHi);
    }
    const RadialBand b{std::max({bLo, row.band.rMin, rNear}), std::min({bHi, row.band.rMax, rFar})};
    if (b.empty() && shells) std::fill(shells, shells + row.n, RadialBand{});
    return b.empty() ? RadialBand{} : b;
}

float FunnelDensity::densityAt(const Vec3& p, const Vec3& c, double rf) const {
    return densityAt(p, row(p.y, c, rf));
}

float FunnelDensity::density(const Vec3& p) const {
    if (shape_.sections().empty()) return 0;
    return densityAt(p, shape_.centreAt(p.y), shape_.radiusAt(p.y));
}

RadialBand FunnelDensity::band(double y, double rf) const { return band(y, rf, 1.0); }

RadialBand FunnelDensity::band(double y, double rf, double detailShare) const {
    RadialBand b{1e300, -1e300};
    if (y < 0 || y >= top_) return {};
    for (const Shell& sh : shells_) {
        const double R = shellRadius(sh, y, rf);
        if (R <= 0) continue;
        const double bound = sh.displacement * R * displacementBound(sh, y) + detailShare * detailReach(sh, R);
        const double w = std::max(params_.edgeRadii * R, params_.edgeVoxels * voxel_);
        b.rMin = std::min(b.rMin, R - bound - std::max(sh.thickness * R, voxel_));
        b.rMax = std::max(b.rMax, R + bound + 0.5 * w);
    }
    if (b.rMax < b.rMin) return {};
    b.rMin = std::max(b.rMin, 0.0);
    return b;
}

BBox3 FunnelDensity::bounds() const {
    BBox3 box;
    if (shape_.sections().empty() || top_ <= 0) return box;
    // Sample the band's reach at many heights; pad by the largest change between samples.
    const int n = 1024;
    double maxStep = 0, prev = -1;
    for (int i = 0; i < n; ++i) {
        const double y = top_ * i / n;
        const Vec3 c = shape_.centreAt(y);
        const RadialBand b = band(y, shape_.radiusAt(y));
        if (b.empty()) continue;
        box.expand(Vec3{c.x - b.rMax, y, c.z - b.rMax});
        box.expand(Vec3{c.x + b.rMax, y, c.z + b.rMax});
        if (prev >= 0) maxStep = std::max(maxStep, std::abs(b.rMax - prev));
        prev = b.rMax;
    }
    box.max.y = top_;
    box.min.x -= maxStep;
    box.min.z -= maxStep;
    box.max.x += maxStep;
    box.max.z += maxStep;
    return box;
}

double FunnelDensity::densityScaleHint() const {
    double mean = 0;
    for (const CrossSection& s : shape_.sections()) mean += s.radius / double(shape_.sections().size());
    const double t = params_.layers.empty() ? 0.3 : params_.layers.front().thicknessRadii;
    return mean > 0 ? 3.0 / (t * mean) : 1.0;
}

}  // namespace tornado
