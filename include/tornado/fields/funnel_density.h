#pragma once
/// \file funnel_density.h
/// The tornado's `density`: a procedural fBm hypertexture (Perlin & Hoffert 1989) around the
/// funnel surface, in several layers plus a dust skirt at the ground, swirling with the vortex.
/// No OpenVDB: the VDB module evaluates it per voxel.
///
/// For a point p at height y with spine centre c(y), funnel radius rf(y), horizontal distance
/// r = |p - c|_xz and angle theta = atan2(-z, x) (counter-clockwise seen from +Y), each shell
/// (layer k, radius R = rf (1 + offset_k)) has the displaced distance
///     u = r - R - displacement_k R fBm_k(theta - phi, y)        (metres, negative inside)
/// with fBm_k sampled on the shell's cylinder (pvr's pyro2D: true radial displacement) at
/// (R cos theta', y - rise t, -R sin theta') / featureMeters, and its density is
///     D_k = density_k * gain(g_k, bias(b_k, edge(u) * fade(u)))
///     edge(u) = clamp(0.5 - u / w, 0, 1),  w = max(edgeRadii R, edgeVoxels voxel)   (soft skin)
///     fade(u) = clamp(1 + u / (thickness_k R), 0, 1)                                (hollow core)
/// The skirt is the same profile around a squat cone of radius R = radiusScale rf(0) (1 - 0.4 y/h)
/// for 0 <= y <= h, weighted by (1 - y/h)^2. Shells add; above the shape's top (the fitted top,
/// its radius held) the sum fades to 0 over `topFadeFraction` of the funnel height (it merges into
/// the wall cloud, anchored on top(); a top followed into the cloud fades below the fitted top)
/// and is 0 below Y = 0.
/// The documented reach: outside [R - bound - thickness R, R + bound + w/2] of every shell the
/// density is exactly 0, bound = displacement R max|fBm| (band()).
///
/// Motion: phi = swirlScale * Omega(r) * t with Omega = v_theta/r of the wind model at the
/// voxel's radius (counter-clockwise seen from above by default, faster near the core), and the
/// noise drifts up at riseMetersPerSecond: consecutive frames show the same dust turned and
/// lifted. Noise is a pure function of (position, seed, time). Per frame the fBm is tabulated on
/// a (theta, y) grid of about one voxel per shell and interpolated (bilinear).
///
/// Culling (DensityEval::Culled, the default): each table also keeps the noise range of every
/// block of kNoiseBlock columns (over the two rows the interpolation uses), so a shell whose
/// displaced distance cannot reach (-thickness R, w/2) at a voxel's angle is skipped before its
/// table lookup, and boxBand() gives the radial support of a whole box of voxels from the noise
/// range over the box's angles (swirl included). Only shells and voxels that are exactly 0 are
/// skipped: the values are bit-identical to DensityEval::Baseline, the reference evaluation.

#include <cstdint>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif
#include <memory>
#include <string>
#include <vector>

#include "tornado/core/option_table.h"
#include "tornado/core/vec.h"
#include "tornado/fields/density_source.h"
#include "tornado/fields/noise.h"
#include "tornado/fields/wind_model.h"

namespace tornado {

class FunnelShape;

/// How a FunnelDensity evaluates (both give bit-identical densities).
enum class DensityEval : int {
    Culled,    ///< per-angle noise bounds skip exact zeros; batched noise tables (the default)
    Baseline,  ///< the reference evaluation: row-wide noise bound only, scalar noise tables (benchmarks, tests)
};

/// Columns per block of the per-angle noise bounds.
inline constexpr int kNoiseBlock = 8;

/// One shell of the hypertexture (lengths as fractions of the shell radius R = rf (1 + offset),
/// the offset itself as a fraction of the funnel radius rf).
struct DensityLayer {
    double offsetRadii = 0;          ///< surface offset from the funnel wall (+ outward)
    double thicknessRadii = 0.3;     ///< inward fade depth of the shell (> 0)
    double displacementRadii = 0.15; ///< fBm displacement amplitude (>= 0)
    double featureMeters = 24;       ///< size of the first fBm octave, metres (> 0)
    double density = 1;              ///< peak density (unitless, about 1)
    double bias = 0.5;               ///< Perlin bias in (0, 1); 0.5 = identity
    double gain = 0.5;               ///< Perlin gain in (0, 1); 0.5 = identity, > 0.5 sharper skin
    double detailRadii = 0;          ///< the 3-D detail's displacement amplitude (shell radii, >= 0; FunnelDetail)
};

/// The layers' 3-D detail (the `density.detail` section): turbulence inside the shells, not only
/// on their surface. At a voxel (dx, dz from the spine, height y, time t) the detail is
///     n = clamp(fBm(q + warp w(q / 2) e_y), -c B, c B),  B = the fBm's amplitude bound,
///     q = (Rot(-phi) (dx, dz) / featureMeters, (y - rise t) / (stretch featureMeters))
/// in the vortex's frame: phi = swirlScale Omega(r) t as the surface noise's, so the detail swirls
/// and rises with it (frame t + dt's is frame t's moved by the texture's velocity: not re-seeded),
/// features `stretch` times taller than wide (the striation along the flow), w a one-octave noise
/// that warps the domain up and down (billows). Each layer's displaced distance loses
/// detailRadii R n (ragged, translucent edges and holes where it is thin) and its density is
/// scaled by 1 + densityVariation n / (c B) (its mean kept: the wall stays as opaque). The clamp makes the reach exact (the
/// limbs' damping below only shrinks |n|).
struct FunnelDetail {
    bool enabled = true;
    double featureMeters = 30;     ///< the first octave's horizontal size (m, > 0)
    double stretch = 5;            ///< vertical / horizontal feature size (>= 1: vertical striation)
    double warp = 0.6;             ///< the domain warp's amplitude (vertical, in first-octave features)
    double clampFraction = 0.35;   ///< |n| is clamped at this fraction of the fBm's bound, in (0, 1]
    double densityVariation = 0.5; ///< how much the density follows the detail, in [0, 1]
    /// The matched camera sits on the funnel's +Z side, so the footage's outline is the funnel's
    /// +-X sides: there the detail is n (1 - limbDamping dx^2 / r^2), keeping the fitted outline
    /// in that view while every other view sees the detail whole at its own outline.
    double limbDamping = 0.8;
    FbmParams fbm{5, 2.02, 0.5};
};

/// The dust/debris cloud where the funnel meets the ground.
struct DustSkirt {
    bool enabled = true;
    double radiusScale = 1.8;        ///< skirt radius at the ground / funnel radius at the ground (> 0)
    double heightFraction = 0.1;     ///< skirt height / funnel height, in (0, 1]
    double thicknessRadii = 0.6;     ///< inward fade depth, fraction of the skirt radius (> 0)
    double displacementRadii = 0.25; ///< fBm displacement amplitude, fraction of the skirt radius
    double featureMeters = 14;       ///< first-octave feature size, metres (> 0)
    double density = 0.6;            ///< peak density
};

/// All density settings (a scene parser fills these; validate() reports bad values).
struct DensityParams {
    std::vector<DensityLayer> layers = defaultLayers();
    DustSkirt skirt;
    FbmParams fbm;                     ///< shared by layers and skirt
    FunnelDetail detail;               ///< the layers' 3-D detail
    double riseMetersPerSecond = 8;    ///< upward drift of the noise (m/s)
    double swirlScale = 1;             ///< multiplier on the vortex angular speed for the texture (>= 0)
    double edgeRadii = 0.04;           ///< soft skin width as a fraction of rf
    double edgeVoxels = 1.0;           ///< minimum skin width in voxels (antialiasing, pvr's filter width)
    /// Fraction of the height over which the density fades at the top (into the wall cloud). Short:
    /// the funnel's top outline is the fit's top row (a longer fade clipped the flare's top corners).
    double topFadeFraction = 0.04;
    double cutoff = 0.01;              ///< voxels below this density are pruned (inactive)
    uint64_t seed = 1;

    /// The two default layers: the condensation wall and a wispy outer sheath.
    static std::vector<DensityLayer> defaultLayers();
    /// Every problem (densityTable()'s ranges and the cross-field checks), naming the option
    /// under `prefix`; empty when valid.
    std::vector<std::string> validate(const std::string& prefix = "density") const;
};

/// Option tables (core/option_table.h) of the `density` section and its parts.
const OptionTable<FbmParams>& fbmTable();
const OptionTable<DensityLayer>& densityLayerTable();
const OptionTable<DustSkirt>& dustSkirtTable();
const OptionTable<FunnelDetail>& funnelDetailTable();
const OptionTable<DensityParams>& densityTable();

/// Radial support of the density at one height: zero unless rMin <= r <= rMax (metres from the spine).
struct RadialBand {
    double rMin = 0, rMax = -1;
    bool empty() const { return rMax < rMin; }
};

/// Per-height constants of FunnelDensity::densityAt (computed once per voxel row).
struct DensityRow {
    static constexpr int kMaxShells = 9;  ///< 8 layers + the skirt
    struct ShellRow {
        double R, amp, rLo, rHi, invW, invDepth, weight;
        double detailAmp;                 ///< the 3-D detail's displacement (m per unit of n; 0: none)
        double mulA, mulB;                ///< the density's factor mulA + mulB n (1, 0: none)
        double bias, gain, kBias, kGain;  ///< the shell's shaping (copied: no lookup per voxel)
        const float* table0;              ///< noise table rows bracketing y, and the weight between
        const float* table1;
        double thetaScale;                ///< table columns per radian
        /// Per-angle culling: the shell is exactly 0 at a voxel unless
        /// zeroLo + amp nLo < r < zeroHi + amp nHi, with [nLo, nHi] the (padded) noise range of the
        /// table block holding the voxel's column, blockLo/blockHi[column / kNoiseBlock].
        const float* blockLo;
        const float* blockHi;
        float pairLo, pairHi;             ///< padded noise range of the whole row pair
        double zeroLo, zeroHi;
        float tableFrac;
        int nTheta;
        int shell;
    };
    double y = 0, rf = 0, fade = 0, windRadius = 1, invWindRadius = 1;
    double detailY = 0;  ///< the detail's vertical lattice coordinate at y (before the warp)
    bool detail = false; ///< the row's shells use the 3-D detail
    Vec3 c;
    RadialBand band;
    ShellRow s[kMaxShells];
    int n = 0;
};

/// The funnel's density source for one frame: params + wind + shape + time, evaluated at points.
/// Its shells and the dust skirt are evaluated together, row by row on the funnel's spine, and
/// summed before the top fade and the rounding to float (splitting them would change the bits).
/// Keeps a reference to `shape`, which must outlive it. Thread-safe (const after construction).
class FunnelDensity : public DensitySource {
public:
    /// `voxelMeters` sets the antialiasing skin width and the noise tables' spacing;
    /// `timeSeconds` the swirl/rise phase. With `tabulate` false no noise is evaluated (fast, for
    /// estimates): band() then uses the fBm amplitude bound and density() must not be called.
    /// `followedIntoCloud` (the frame's inCloudFraction > 0: the footage shows the funnel's top
    /// going up into the cloud, the fitted top where it is lost): the top fades below the fitted
    /// top; else above it, inside the wall cloud that hangs over it (top()).
    FunnelDensity(const DensityParams& params, const WindModel& wind, const FunnelShape& shape,
                 double timeSeconds, double voxelMeters, bool tabulate = true,
                 DensityEval eval = DensityEval::Culled, bool followedIntoCloud = false);
    ~FunnelDensity() override;

    std::string name() const override { return "funnel"; }
    /// Density at p (unitless, >= 0).
    float density(const Vec3& p) const override;
    /// The sum of the shells' peak densities (the layers' times 1 + the detail's density
    /// variation) where `box` meets bounds(), else 0.
    float maxDensity(const BBox3& box) const override;
    /// The band's annulus per voxel row, summed over rows, 4 bytes a voxel, with the waste of
    /// partly filled leaves (the bake's memory check).
    double estimateGridBytes(double voxelMeters, double padMeters) const override;
    /// Candidate leaves where a row's band annulus (padded) meets the leaf, and leaves filled by
    /// densityRun over the z runs the per-angle noise bounds allow (Culled) or the band allows
    /// (Baseline). Bit-identical either way, for any thread count.
    std::unique_ptr<SourceBaker> baker(double voxelMeters, double padMeters) const override;
    /// The same with the spine centre c and radius rf at p.y given (from `centreAt/radiusAt`).
    float densityAt(const Vec3& p, const Vec3& c, double rf) const;
    /// Row constants at height y for spine centre c and funnel radius rf (m).
    DensityRow row(double y, const Vec3& c, double rf) const;
    /// Density at p, whose height is row.y (bit-identical to densityAt(p, row.c, row.rf)).
    float densityAt(const Vec3& p, const DensityRow& row) const;
    /// densityAt at the n voxel centres (x, row.y, (iz0 + i) step), i < n, into out[0..n)
    /// (bit-identical to n densityAt calls, with the row checks and dx hoisted; Culled skips the
    /// shells that are exactly 0 at each voxel's angle and works on 8 voxels at a time).
    /// `shells` (optional, from boxBand over a box holding these voxels) narrows each shell's radii.
    void densityRun(const DensityRow& row, double x, int iz0, int n, double step, float* out,
                    const RadialBand* shells = nullptr) const;
    /// Radii outside which the density at height row.y is exactly 0 for every point whose offset
    /// from the spine (p.x - row.c.x, p.z - row.c.z) lies in [dx0, dx1] x [dz0, dz1]: row.band
    /// narrowed by the noise range over the box's angles (its swirl included). Conservative.
    /// With `shells` (row.n entries) also each shell's own support there (empty: 0 in the box).
    RadialBand boxBand(const DensityRow& row, double dx0, double dx1, double dz0, double dz1,
                       RadialBand* shells = nullptr) const;
    /// Radii outside which densityAt is exactly 0 at height y, for funnel radius rf (conservative,
    /// from the fBm amplitude bound). Empty outside [0, top()].
    RadialBand band(double y, double rf) const;
    /// Where the density ends (funnelDensityTop).
    double top() const { return top_; }
    /// World box outside which the density is 0 (shape bounds padded by the largest band reach).
    BBox3 bounds() const override;
    /// The 3-D detail n (FunnelDetail) at offset (dx, dz) from the spine on `row`, its swirl
    /// angle phi given (0 when the detail is off).
    float detailAt(double dx, double dz, double phi, const DensityRow& row) const;
#if defined(__x86_64__) || defined(__i386__)
    /// detailAt of the 8 voxels (dx, dz[q] lane l) with angles phi[q] lane l, as 2 x 4 doubles
    /// (the AVX2 kernel's; bit-identical to detailAt).
    __attribute__((target("avx2"))) void detailMany(const DensityRow& row, double dx, const __m256d* dz,
                                                    const __m256d* phi, __m256d* out) const;
#endif
    /// Whether the layers carry 3-D detail.
    bool hasDetail() const { return detail_ != nullptr; }
    /// Suggested extinction for renderers, 1/m: about 3 optical depths across the main wall.
    double densityScaleHint() const;
    const FunnelShape& shape() const { return shape_; }
    DensityEval eval() const { return eval_; }

private:
    struct NoiseTable;
    struct Shell {
        bool skirt;
        double offset, thickness, displacement, featureMeters, density, bias, gain, detail;
        double kBias, kGain;  // Schlick constants 1/bias - 2 and 1/(1 - gain) - 2
        std::unique_ptr<Fbm> fbm;
        Vec3 offsetLattice;
        std::unique_ptr<NoiseTable> table;
    };
    static constexpr int kOmegaSamples = 4096;
    static constexpr int kChunk = 8;  // voxels per densityChunk
    static constexpr double kOmegaMaxX = 16;
    std::unique_ptr<NoiseTable> buildTable(const Shell& sh) const;
    double shellRadius(const Shell& sh, double y, double rf) const;
    double skirtHeight() const;
    double omegaAt(double r, double R, double invR) const;
    double displacementBound(const Shell& sh, double y) const;
    double detailReach(const Shell& sh, double R) const;  // |detailAmp n| <= this
    RadialBand band(double y, double rf, double detailShare) const;  // with detailShare of the detail's reach
    float densityOffset(double dx, double dz, const DensityRow& row) const;  // dx, dz from the spine
    void densityChunk(const DensityRow& row, const RadialBand* shells, double dx, int iz0, int n, double step,
                      float* out) const;
    void noiseRange(const DensityRow::ShellRow& s, double theta0Lo, double theta0Hi, float& lo, float& hi) const;
    DensityParams params_;
    DensityEval eval_;
    bool avx2_;  // Culled with the AVX2 kernel (avx2Kernels() when the field was built)
    bool omegaMonotone_ = false;  // omega_ never increases or never decreases (swirl bounds from the ends)
    WindModel wind_;
    const FunnelShape& shape_;
    double time_ = 0, voxel_ = 0, height_ = 0, top_ = 0, fade_ = 0, rf0_ = 0;
    std::vector<Shell> shells_;
    std::unique_ptr<Fbm> detail_, warp_;  // the 3-D detail and its domain warp (null: off)
    double detailBound_ = 0;              // c B: |n| <= this
    double detailInvF_ = 0, detailInvFy_ = 0, detailWarp_ = 0, detailVar_ = 0, detailLimb_ = 0;
    Vec3 detailOffset_;
    std::vector<double> omega_;  // angularSpeed(wind, x, 1) for x in [0, kOmegaMaxX]
};

/// Where a frame's funnel density ends (FunnelDensity::top(), and what the deck's wall cloud is
/// anchored on): the shape's top (the fitted top, held open above it) plus its fade into the wall
/// cloud, topFadeFraction of the funnel height; the shape's top when the footage followed the
/// funnel into the cloud (the fade below it).
double funnelDensityTop(const FunnelShape& shape, const DensityParams& params, bool followedIntoCloud);

}  // namespace tornado
