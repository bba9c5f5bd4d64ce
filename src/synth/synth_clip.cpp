#include "tornado/synth/synth_clip.h"

#include <tbb/parallel_for.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/log.h"

namespace fs = std::filesystem;

namespace tornado {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kTruthSegments = 20;
// The colours the clip is drawn with (display sRGB, before texture and noise, both of mean ~0):
// the sky runs linearly from Look::skyTop at the top of the frame to skyTop + skySlope at its
// bottom. The default look's (synth.preset "default").
constexpr double kSkyTop[3] = {0.56, 0.60, 0.68}, kSkySlope[3] = {0.30, 0.25, 0.14};
constexpr double kDeck[3] = {0.24, 0.26, 0.30}, kFunnel[3] = {0.29, 0.30, 0.33}, kGround[3] = {0.20, 0.24, 0.15};
// The tree line's crowns and the power poles (the treeline preset).
constexpr double kTrees[3] = {0.10, 0.13, 0.09}, kPole[3] = {0.12, 0.11, 0.10};
// twoColourFunnel: the funnel's halves, as dark as kFunnel (the same segmentation) but far apart in hue.
constexpr double kFunnelLeft[3] = {0.40, 0.27, 0.18}, kFunnelRight[3] = {0.18, 0.30, 0.44};
// The lighter cloud band under the storm base that a funnel with funnelInCloud > 0 goes up into:
// darker than the sky (so the global threshold calls it cloud), lighter than the funnel.
constexpr double kBand[3] = {0.37, 0.38, 0.41};
// The band reaches this far (fraction of the height) above the funnel's fade row, then turns into
// the deck over kBandEdgePx; the funnel fades over kFadePx around its fade row.
constexpr double kBandAboveFade = 0.05, kBandEdgePx = 6, kFadePx = 4;

uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}
uint64_t hash4(uint64_t a, uint64_t b, uint64_t c, uint64_t d) {
    return mix64(mix64(mix64(mix64(a) ^ b) ^ c) ^ d);
}
double toUnit(uint64_t h) { return double(h >> 11) * (1.0 / 9007199254740992.0); }

/// Smooth value noise in [-1,1] on an integer lattice, seeded.
double valueNoise(double x, double y, uint64_t seed) {
    const double fx = std::floor(x), fy = std::floor(y);
    const int64_t ix = int64_t(fx), iy = int64_t(fy);
    double tx = x - fx, ty = y - fy;
    tx = tx * tx * (3 - 2 * tx);
    ty = ty * ty * (3 - 2 * ty);
    auto v = [&](int64_t i, int64_t j) { return 2 * toUnit(hash4(seed, uint64_t(i), uint64_t(j), 77)) - 1; };
    const double a = v(ix, iy), b = v(ix + 1, iy), c = v(ix, iy + 1), d = v(ix + 1, iy + 1);
    return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}
double fbm(double x, double y, uint64_t seed, int octaves) {
    double sum = 0, amp = 0.5, norm = 0;
    for (int o = 0; o < octaves; ++o) {
        sum += amp * valueNoise(x, y, seed + uint64_t(o) * 1013);
        norm += amp;
        x *= 2.03;
        y *= 2.03;
        amp *= 0.5;
    }
    return sum / norm;
}

/// What a preset draws (SynthPreset): colours, where the cloud base and the ground lie, the
/// funnel's size, and what stands between the camera and the funnel.
struct Look {
    double skyTop[3], skySlope[3], deck[3], funnel[3], ground[3];
    double groundFrac = 0.76;  ///< mean ground row (fraction of the height) ...
    double groundJitter = 0.04;  ///< ... plus up to this much, by seed
    double cloudFrac = 0.20;   ///< mean cloud-base row (fraction of the height)
    double rBottom = 0.014, rTop = 0.12;  ///< funnel radius at its foot and top (fraction of the width)
    double sway = 0.06;        ///< sway amplitude when SynthOptions::swayPixels is 0 (fraction of the width)
    /// A lowering under the cloud base over the funnel's top: its depth below the base (fraction
    /// of the height) and its half width (fraction of the width); 0: none.
    double lowering = 0, loweringWidth = 0;
    /// A rain curtain in front of sky, cloud and funnel (behind the ground): its mean opacity and colour.
    double rain = 0, rainColour[3] = {0, 0, 0};
    double trees = 0;          ///< tree crowns up to this high above the ground line (fraction of the height)
    bool poles = false;        ///< power poles standing on the ground line
};

Look lookOf(SynthPreset preset) {
    Look k;
    const auto set = [](double (&dst)[3], double a, double b, double c) { dst[0] = a, dst[1] = b, dst[2] = c; };
    const auto copy = [](double (&dst)[3], const double (&src)[3]) { std::copy(src, src + 3, dst); };
    copy(k.skyTop, kSkyTop), copy(k.skySlope, kSkySlope), copy(k.deck, kDeck), copy(k.funnel, kFunnel);
    copy(k.ground, kGround);
    switch (preset) {
        case SynthPreset::Default: break;
        case SynthPreset::Lowering:  // backlit: a dark cone widening into a lowering that fills the top
            set(k.skyTop, 0.66, 0.67, 0.70), set(k.skySlope, 0.18, 0.15, 0.10), set(k.deck, 0.30, 0.30, 0.33);
            set(k.funnel, 0.21, 0.21, 0.24), set(k.ground, 0.14, 0.15, 0.11);
            k.cloudFrac = 0.36, k.groundFrac = 0.91, k.groundJitter = 0.02, k.lowering = 0.12, k.loweringWidth = 0.2;
            k.rBottom = 0.02, k.rTop = 0.17, k.sway = 0.03;
            break;
        case SynthPreset::Wedge:  // a dark wedge wider than it is tall, rain-grey sky behind it
            set(k.skyTop, 0.55, 0.57, 0.60), set(k.skySlope, 0.20, 0.19, 0.17), set(k.deck, 0.23, 0.24, 0.27);
            set(k.funnel, 0.17, 0.18, 0.21), set(k.ground, 0.14, 0.15, 0.11);
            k.cloudFrac = 0.42, k.groundFrac = 0.80, k.groundJitter = 0.02, k.rBottom = 0.17, k.rTop = 0.26, k.sway = 0.015;
            break;
        case SynthPreset::Rope:  // a white rope under a bright cumulus base against blue sky
            set(k.skyTop, 0.26, 0.44, 0.78), set(k.skySlope, 0.22, 0.18, 0.08), set(k.deck, 0.86, 0.86, 0.88);
            set(k.funnel, 0.94, 0.94, 0.95), set(k.ground, 0.20, 0.24, 0.15);
            k.rBottom = 0.008, k.rTop = 0.02, k.sway = 0.08;
            break;
        case SynthPreset::FrontLit:  // a sunlit tan cone against a dark storm
            set(k.skyTop, 0.26, 0.28, 0.34), set(k.skySlope, 0.12, 0.12, 0.10), set(k.deck, 0.17, 0.18, 0.22);
            set(k.funnel, 0.80, 0.68, 0.52), set(k.ground, 0.33, 0.29, 0.19);
            k.cloudFrac = 0.30, k.rBottom = 0.03, k.rTop = 0.13, k.sway = 0.03;
            break;
        case SynthPreset::RainWrapped:  // the funnel through a rain curtain: low, uneven contrast
            set(k.skyTop, 0.58, 0.60, 0.63), set(k.skySlope, 0.12, 0.12, 0.10), set(k.deck, 0.30, 0.31, 0.34);
            set(k.funnel, 0.33, 0.34, 0.37), set(k.ground, 0.16, 0.18, 0.13);
            k.rain = 0.45, set(k.rainColour, 0.63, 0.65, 0.68), k.cloudFrac = 0.28, k.rBottom = 0.03, k.sway = 0.03;
            break;
        case SynthPreset::TreeLine:  // the funnel's foot behind a tree line with power poles
            k.trees = 0.05, k.poles = true, k.groundFrac = 0.80, k.groundJitter = 0.02;
            break;
    }
    return k;
}

/// The smooth funnel of one frame, in pixels. s in [0,1] runs from the ground contact (0) to the
/// top of the funnel inside the cloud (1).
struct FunnelShape {
    double W, H;
    double xBottom, xTop, bend, yBottom, yTop;
    double rBottom, rTop, breathe, phase;
    double cloudBase(double x) const;
    double spineX(double s) const { return xBottom + (xTop - xBottom) * s + bend * std::sin(kPi * s); }
    double radius(double s) const {
        const double base = rBottom + (rTop - rBottom) * s * s;
        return base * (1 + breathe * std::sin(phase + 2.2 * s));
    }
    double rowToS(double y) const { return (yBottom - y) / (yBottom - yTop); }
    /// The mean s over the funnel's pixels up to sMax (each row weighted by its width).
    double meanS(double sMax) const {
        double sw = 0, w = 0;
        for (int i = 0; i <= 200; ++i) {
            const double s = std::clamp(sMax, 0.0, 1.0) * i / 200.0, r = radius(s);
            sw += s * r, w += r;
        }
        return w > 0 ? sw / w : 0.5;
    }
};

struct Scene {
    FunnelShape funnel;
    double groundA, groundB, cloudA, cloudB, cloudWave;
    double meanS = 0.5;    ///< FunnelShape::meanS(): where the funnel's shade is its mean colour
    double fadeRow = -1;   ///< with a cloud band: the row where the funnel fades inside it
    double bandTop = -1;   ///< with a cloud band: its top row (the deck above)
    uint64_t seed;
    Look look;
    double lowerX = 0;     ///< the lowering's centre column (over the funnel's top)
    double groundRow(double x) const { return groundA + groundB * (x / funnel.W - 0.5); }
    double cloudRow(double x) const {
        const double base =
            cloudA + cloudB * (x / funnel.W - 0.5) + cloudWave * std::sin(2 * kPi * x / funnel.W * 0.8 + 0.7);
        if (look.lowering <= 0) return base;
        // Flat-bottomed (a wall cloud hanging from the base), its flanks rising over a few rows.
        const double u = (x - lowerX) / (look.loweringWidth * funnel.W);
        return base + look.lowering * funnel.H * std::exp(-0.5 * u * u * u * u);
    }
    /// The top of what stands on the ground at column x: the ground line, or the tree crowns on it.
    double occluderRow(double x) const {
        if (look.trees <= 0) return groundRow(x);
        const double crown = std::clamp(0.55 + 1.3 * fbm(x / 9.0, 3.3, seed + 51, 3), 0.0, 1.0);
        return groundRow(x) - look.trees * funnel.H * crown;
    }
    /// Whether scene point (px, py) lies on a power pole or its cross-arm (Look::poles): five
    /// poles spread over the width, each on the ground line.
    bool pole(double px, double py) const {
        if (!look.poles) return false;
        const double W = funnel.W, H = funnel.H, half = std::max(1.0, 0.002 * W);
        for (int k = 0; k < 5; ++k) {
            const double xk = W * (0.08 + 0.21 * k + 0.05 * toUnit(hash4(seed, uint64_t(k), 13, 17)));
            const double top = groundRow(xk) - 0.15 * H, arm = top + 0.012 * H;
            if (py < top || py > groundRow(xk) + 1) continue;
            if (std::abs(px - xk) < half) return true;
            if (std::abs(px - xk) < 0.02 * W && py >= arm && py < arm + std::max(1.5, 0.005 * H)) return true;
        }
        return false;
    }
};

Scene makeScene(const SynthOptions& o, int frame) {
    const double W = o.width, H = o.height;
    const double t = (frame - 1) / o.fps;
    Scene sc;
    sc.seed = o.seed;
    sc.look = lookOf(o.preset);
    const Look& k = sc.look;
    const double rnd = toUnit(hash4(o.seed, 1, 2, 3));
    sc.groundA = H * (k.groundFrac + k.groundJitter * rnd);
    sc.groundB = H * 0.015;
    sc.cloudA = H * (k.cloudFrac + 0.03 * toUnit(hash4(o.seed, 4, 5, 6)));
    sc.cloudB = -H * 0.02;
    sc.cloudWave = H * 0.008;
    FunnelShape& f = sc.funnel;
    f.W = W;
    f.H = H;
    const double sway = o.swayPixels > 0 ? o.swayPixels : k.sway * W;
    const double drift = 0.04 * W * std::sin(2 * kPi * t / 9.0);
    f.xTop = W * (0.45 + 0.1 * toUnit(hash4(o.seed, 7, 8, 9))) + drift;
    f.xBottom = f.xTop + sway * std::sin(2 * kPi * t / 3.1 + 0.4);
    f.bend = 0.35 * sway * std::sin(2 * kPi * t / 2.3 + 1.1);
    f.yBottom = sc.groundA + sc.groundB * (f.xBottom / W - 0.5);
    f.yTop = sc.cloudA - 0.08 * H;
    if (o.funnelInCloud > 0) {
        sc.fadeRow = sc.cloudA - o.funnelInCloud * H;
        sc.bandTop = sc.fadeRow - kBandAboveFade * H;
        f.yTop = std::min(f.yTop, sc.fadeRow - 0.05 * H);  // the funnel's shape goes on past its fade
    }
    f.rBottom = k.rBottom * W;
    f.rTop = k.rTop * W;
    sc.lowerX = f.xTop;
    f.breathe = o.breathe * std::sin(2 * kPi * t / 1.7);
    f.phase = 2 * kPi * t / 1.3;
    sc.meanS = f.meanS(f.rowToS(sc.fadeRow >= 0 ? sc.fadeRow : sc.cloudA));  // the part the clip shows
    return sc;
}

/// Fraction of pixel (x,y) covered by the funnel, from 4x4 stratified samples; `centre` gets the
/// pixel-centre test used for the truth mask. `cam` maps frame to scene pixels (null: the same).
/// Pixel (x, y)'s coverage from `inside(px, j)`, sample column px on sample row j (0: the pixel
/// centre's row, 1..4: the 4 x 4 samples' rows): 16 samples, `centre` the pixel centre's.
template <class Inside>
double coverageOf(const Inside& inside, int x, bool& centre) {
    centre = inside(x + 0.5, 0);
    int n = 0;
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) n += inside(x + (i + 0.5) / 4, 1 + j);
    return n / 16.0;
}
/// Sample row j's y in pixel row y (coverageOf's numbering).
double sampleRowY(int y, int j) { return j == 0 ? y + 0.5 : y + (j - 1 + 0.5) / 4; }

double funnelCoverage(const FunnelShape& f, int x, int y, bool& centre, const Affine2* cam = nullptr) {
    auto inside = [&](double px, int j) {
        double py = sampleRowY(y, j);
        if (cam) {
            const Point2 q = (*cam)({px, py});
            px = q.x, py = q.y;
        }
        const double s = f.rowToS(py);
        if (s < 0 || s > 1) return false;
        return std::abs(px - f.spineX(s)) <= f.radius(s);
    };
    return coverageOf(inside, x, centre);
}

/// The funnel's span on one sample row of a still camera: the spine and radius there, which
/// funnelCoverage would otherwise recompute for every pixel of the row.
struct RowSpan {
    bool valid = false;
    double spine = 0, radius = 0;
};
RowSpan rowSpan(const FunnelShape& f, double py) {
    RowSpan r;
    const double s = f.rowToS(py);
    if (s < 0 || s > 1) return r;
    return {true, f.spineX(s), f.radius(s)};
}
/// funnelCoverage() for a still camera from row y's spans: [0] the pixel centre's row, [1..4] the
/// 4 x 4 samples' rows. The same samples and tests, so the same coverage.
double funnelCoverage(const RowSpan (&rows)[5], int x, bool& centre) {
    auto inside = [&](double px, int j) {
        const RowSpan& row = rows[j];
        return row.valid && std::abs(px - row.spine) <= row.radius;
    };
    return coverageOf(inside, x, centre);
}

double smoothstep(double e0, double e1, double x) {
    const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
    return t * t * (3 - 2 * t);
}

/// The scene's colour at scene point (px, py) with funnel coverage `cov` (sky, cloud base,
/// funnel, ground), before sensor noise.
void shade(const Scene& sc, const SynthOptions& o, int frame, double px, double py, double cov, double& r, double& g,
           double& b) {
    const double H = o.height;
    // Sky: brighter and warmer toward the horizon, with soft large-scale cloud texture.
    const double v = py / H;
    const double tex = 0.05 * fbm(px / 60.0, py / 40.0, sc.seed + 11, 3);
    const Look& k = sc.look;
    r = k.skyTop[0] + k.skySlope[0] * v + tex, g = k.skyTop[1] + k.skySlope[1] * v + tex,
    b = k.skyTop[2] + k.skySlope[2] * v + tex;
    // Cloud base: dark, textured (drifting with cloudDrift), with a soft 2 px edge.
    const double cloudTex = 0.05 * fbm((px - o.cloudDrift * (frame - 1)) / 25.0, py / 12.0, sc.seed + 23, 4);
    const double cloud = 1 - smoothstep(sc.cloudRow(px) - 1.5, sc.cloudRow(px) + 1.5, py);
    const double cr = k.deck[0] + cloudTex, cg = k.deck[1] + cloudTex, cb = k.deck[2] + cloudTex;
    // Funnel: dark grey with vertical streaks, antialiased coverage.
    const double streak = 0.04 * fbm(px / 3.0, py / 40.0, sc.seed + 31, 3);
    const double* funnel = k.funnel;
    if (o.twoColourFunnel) {
        const double s = std::clamp(sc.funnel.rowToS(py), 0.0, 1.0);
        funnel = px < sc.funnel.spineX(s) ? kFunnelLeft : kFunnelRight;
    }
    // Lighter toward the foot, darker under the cloud, about the pixels' mean height.
    const double shade = streak + o.funnelShade * (sc.meanS - std::clamp(sc.funnel.rowToS(py), 0.0, 1.0));
    const double fr = funnel[0] + shade, fg = funnel[1] + shade, fb = funnel[2] + shade;
    if (sc.fadeRow < 0) {  // the cloud hides the funnel
        r += (fr - r) * cov; g += (fg - g) * cov; b += (fb - b) * cov;
        r += (cr - r) * cloud; g += (cg - g) * cloud; b += (cb - b) * cloud;
    } else {  // the funnel in front of the cloud band, fading at fadeRow
        const double band = smoothstep(sc.bandTop - kBandEdgePx / 2, sc.bandTop + kBandEdgePx / 2, py);
        const double kr = cr + (kBand[0] - k.deck[0]) * band, kg = cg + (kBand[1] - k.deck[1]) * band,
                     kb = cb + (kBand[2] - k.deck[2]) * band;
        r += (kr - r) * cloud; g += (kg - g) * cloud; b += (kb - b) * cloud;
        const double a = cov * smoothstep(sc.fadeRow - kFadePx / 2, sc.fadeRow + kFadePx / 2, py);
        r += (fr - r) * a; g += (fg - g) * a; b += (fb - b) * a;
    }
    // A rain curtain in front: uneven in large sheets, with fine slanted streaks.
    if (k.rain > 0) {
        const double a = std::clamp(k.rain * (1 + 0.35 * fbm(px / 70.0, 0.5, sc.seed + 61, 2)) +
                                        0.06 * fbm((px + 0.4 * py) / 2.0, py / 30.0, sc.seed + 67, 2),
                                    0.0, 0.9);
        r += (k.rainColour[0] - r) * a; g += (k.rainColour[1] - g) * a; b += (k.rainColour[2] - b) * a;
    }
    // Ground below the horizon (and the trees on it): dark green-brown, textured; covers the
    // funnel's foot. Poles stand in front of everything.
    const double top = sc.occluderRow(px);
    const double ground = smoothstep(top - 0.5, top + 0.5, py);
    const double gtex = 0.05 * fbm(px / 8.0, py / 4.0, sc.seed + 41, 3);
    const double* gc = k.trees > 0 && py < sc.groundRow(px) ? kTrees : k.ground;
    r += (gc[0] + gtex - r) * ground; g += (gc[1] + gtex - g) * ground; b += (gc[2] + gtex - b) * ground;
    if (sc.pole(px, py)) r = kPole[0], g = kPole[1], b = kPole[2];
}

/// The options of the shot holding `frame`: each shot its own seed, so its own scene.
SynthOptions shotOptions(const SynthOptions& o, int frame) {
    SynthOptions s = o;
    if (o.cutEvery > 0) s.seed = o.seed + 7919 * uint64_t(synthShotOf(o, frame));
    return s;
}

}  // namespace

int synthShotOf(const SynthOptions& o, int frame) { return o.cutEvery > 0 ? (frame - 1) / o.cutEvery : 0; }

Affine2 synthSceneFromFrame(const SynthOptions& o, int frame, double frameTime) {
    if (!o.movingCamera()) return Affine2();
    const int shot = synthShotOf(o, frame);
    const double i = frame - 1 - (o.cutEvery > 0 ? shot * o.cutEvery : 0) + frameTime;
    // Jitter: a pure function of seed and frame, uniform in [-j, j] each way.
    const uint64_t h = hash4(o.seed, uint64_t(frame), 91, 92);
    const double jx = o.cameraJitter * (2 * toUnit(h) - 1), jy = o.cameraJitter * (2 * toUnit(mix64(h)) - 1);
    const double scale = 1 / std::pow(1 + o.cameraZoom, i);
    return Affine2::similarity(scale, o.cameraRollDegrees * i * kPi / 180, o.cameraPanX * i + jx, o.cameraPanY * i + jy,
                               0.5 * o.width, 0.5 * o.height);
}

SynthFrame renderSynthFrame(const SynthOptions& options, int frame, bool withFunnel) {
    const SynthOptions o = shotOptions(options, frame);
    // The upper bound keeps a frame's float buffers (12 bytes per pixel, several at once) small.
    if (o.width < 32 || o.height < 32 || o.width % 2 || o.height % 2 || o.width > 8192 || o.height > 8192)
        throw UsageError("synthetic clip size must be even, at least 32x32 and at most 8192x8192, found " +
                         std::to_string(o.width) + "x" + std::to_string(o.height));
    const Scene sc = makeScene(o, frame);
    const FunnelShape& f = sc.funnel;
    SynthFrame out;
    out.image = ImageF(o.width, o.height, 3);
    out.truth = Mask(o.width, o.height, 1);
    const bool moving = o.movingCamera();
    const Affine2 cam = synthSceneFromFrame(o, frame);
    // The camera at each of the exposure's moments (motion blur), the middle one first.
    std::vector<Affine2> exposure{cam};
    for (int k = 0; moving && o.motionBlur > 1 && k < o.motionBlur; ++k)
        exposure.push_back(synthSceneFromFrame(o, frame, (k + 0.5) / o.motionBlur - 0.5));
    if (exposure.size() > 1) exposure.erase(exposure.begin());
    tbb::parallel_for(0, o.height, [&](int y) {
        RowSpan rows[5];
        if (!moving) {
            for (int j = 0; j < 5; ++j) rows[j] = rowSpan(f, sampleRowY(y, j));
        }
        for (int x = 0; x < o.width; ++x) {
            bool centre = false;
            double r = 0, g = 0, b = 0;
            if (!moving) {
                const double cov = funnelCoverage(rows, x, centre);
                shade(sc, o, frame, x + 0.5, y + 0.5, withFunnel ? cov : 0.0, r, g, b);
            } else {
                for (const Affine2& a : exposure) {
                    bool c = false;
                    const double cov = funnelCoverage(f, x, y, c, &a);
                    const Point2 q = a({x + 0.5, y + 0.5});
                    double rr, gg, bb;
                    shade(sc, o, frame, q.x, q.y, withFunnel ? cov : 0.0, rr, gg, bb);
                    r += rr / double(exposure.size()), g += gg / double(exposure.size()), b += bb / double(exposure.size());
                }
                funnelCoverage(f, x, y, centre, &cam);
            }
            // Sensor noise (Box-Muller from a per-pixel hash: a pure function of seed, frame, pixel).
            const uint64_t h = hash4(o.seed, uint64_t(frame), uint64_t(x), uint64_t(y));
            const double u1 = std::max(1e-12, toUnit(h)), u2 = toUnit(mix64(h));
            const double n = o.noiseSigma * std::sqrt(-2 * std::log(u1)) * std::cos(2 * kPi * u2);
            out.image.at(x, y, 0) = float(std::clamp(r + n, 0.0, 1.0));
            out.image.at(x, y, 1) = float(std::clamp(g + n, 0.0, 1.0));
            out.image.at(x, y, 2) = float(std::clamp(b + n, 0.0, 1.0));
            const Point2 q = moving ? cam({x + 0.5, y + 0.5}) : Point2{x + 0.5, y + 0.5};
            const double top = sc.fadeRow < 0 ? sc.cloudRow(q.x) : sc.fadeRow;
            const bool visible = centre && q.y > top && q.y < sc.occluderRow(q.x) && !sc.pole(q.x, q.y);
            out.truth.at(x, y) = visible ? 255 : 0;
        }
    });
    if (o.overlay.any()) {
        // Burnt in after the noise, as a broadcaster's are: what they hide is no funnel.
        drawSynthOverlay(out.image, o.overlay, frame);
        const Mask hidden = synthOverlayMask(o.overlay, o.width, o.height);
        for (size_t i = 0; i < hidden.data().size(); ++i)
            if (hidden.data()[i]) out.truth.data()[i] = 0;
    }
    // Truth parameters: the smooth funnel sampled at kTruthSegments levels over its visible span.
    SynthFrameTruth& info = out.info;
    info.frame = frame;
    info.sceneFromFrame = cam;
    info.shot = synthShotOf(o, frame);
    info.groundRow = int(std::lround(sc.groundRow(f.xBottom)));
    info.cloudBaseRow = int(std::lround(sc.cloudRow(f.spineX(0.9))));
    info.inCloudTopRow = sc.fadeRow;
    const double topRow = sc.fadeRow < 0 ? sc.cloudRow(f.spineX(0.9)) : sc.fadeRow;
    const double sTop = f.rowToS(topRow);
    FunnelParams& p = info.params;
    p.x = f.spineX(0);
    p.y = f.yBottom;
    p.height = f.yBottom - topRow;
    for (int k = 0; k <= kTruthSegments; ++k) {
        const double s = sTop * k / kTruthSegments;
        p.left.push_back(f.spineX(s) - f.radius(s) - p.x);
        p.right.push_back(f.spineX(s) + f.radius(s) - p.x);
    }
    return out;
}

namespace {

nlohmann::json paramsJson(const FunnelParams& p) {
    return {{"x", p.x}, {"y", p.y}, {"height", p.height}, {"left", p.left}, {"right", p.right}};
}

/// One colour as drawn (display sRGB) and as linear RGB.
nlohmann::json colourJson(const double (&display)[3]) {
    return {{"display", {display[0], display[1], display[2]}},
            {"linear", {srgbDecode(float(display[0])), srgbDecode(float(display[1])), srgbDecode(float(display[2]))}}};
}

/// The drawn colours: the sky's gradient ends and its colour at the mean horizon and the mean
/// cloud-base rows (the lowest and highest sky the clip shows), the storm base, funnel and ground.
nlohmann::json truthColours(const SynthOptions& o) {
    const Scene sc = makeScene(o, 1);
    // At continuous image coordinate py (pixel row y has its centre at py = y + 0.5).
    const auto skyAt = [&](double py, double (&out)[3]) {
        const double v = py / o.height;
        for (int c = 0; c < 3; ++c) out[c] = sc.look.skyTop[c] + sc.look.skySlope[c] * v;
    };
    double horizon[3], high[3], bottom[3];
    skyAt(o.height, bottom);
    skyAt(sc.groundA, horizon);
    skyAt(sc.cloudA, high);
    return {{"note", "display = as drawn (sRGB, before texture and sensor noise, both of mean ~0); linear = decoded; "
                     "the sky runs linearly in display values: display(row) = sky_top + (sky_bottom - sky_top) (row + 0.5) / "
                     "height (sky_top at the frame's top edge, sky_bottom at its bottom edge); sky_horizon and "
                     "sky_below_cloud_base are its colours at the mean ground and cloud-base lines (*_y, in "
                     "continuous image coordinates)"},
            {"sky_top", colourJson(sc.look.skyTop)},
            {"sky_bottom", colourJson(bottom)},
            {"sky_horizon", colourJson(horizon)},
            {"sky_horizon_y", sc.groundA},
            {"sky_below_cloud_base", colourJson(high)},
            {"sky_below_cloud_base_y", sc.cloudA},
            {"deck", colourJson(sc.look.deck)},
            {"cloud_band", o.funnelInCloud > 0 ? colourJson(kBand) : nlohmann::json()},
            {"funnel", colourJson(sc.look.funnel)},
            {"funnel_left", o.twoColourFunnel ? colourJson(kFunnelLeft) : nlohmann::json()},
            {"funnel_right", o.twoColourFunnel ? colourJson(kFunnelRight) : nlohmann::json()},
            {"ground", colourJson(sc.look.ground)}};
}

void encodeVideo(const std::string& pattern, const std::string& clip, const SynthOptions& o) {
    AtomicFile out(clip);
    char cmd[4096];
    std::snprintf(cmd, sizeof cmd,
                  "ffmpeg -nostdin -loglevel error -y -framerate %g -i '%s' -c:v libx264 -preset veryfast "
                  "-crf %d -pix_fmt yuv420p -f mp4 '%s' 2>&1",
                  o.fps, pattern.c_str(), o.crf, out.tempPath().c_str());
    FILE* pipe = popen(cmd, "r");
    if (!pipe) throw OutputError("cannot start ffmpeg to encode " + clip);
    std::string log;
    char buf[512];
    while (std::fgets(buf, sizeof buf, pipe)) log += buf;
    const int rc = pclose(pipe);
    if (rc != 0)
        throw OutputError("ffmpeg failed to encode " + clip + " (is ffmpeg installed? tools/install_deps.sh): " + log);
    out.commit();
}

}  // namespace

SynthOutputs writeSynthClip(const std::string& dir, const SynthOptions& o) {
    ensureOutputDir(dir);
    SynthOutputs outs;
    outs.truthDir = (fs::path(dir) / "truth").string();
    outs.truthJson = (fs::path(dir) / "truth.json").string();
    ensureOutputDir(outs.truthDir);
    // A video's frames go to a folder of this process's own (two writers of one folder never
    // share it; a killed writer's is removed by removeStaleTemporaries).
    const std::string framesDir =
        (fs::path(dir) / (o.video ? ".frames." + temporaryOwnerTag() : std::string("frames"))).string();
    ensureOutputDir(framesDir);
    // The PNGs behind a video are temporaries: removed however this ends (a failed write too).
    struct RemoveOnExit {
        std::string dir;
        ~RemoveOnExit() {
            std::error_code ec;
            if (!dir.empty()) fs::remove_all(dir, ec);
        }
    } framesGuard{o.video ? framesDir : std::string()};
    nlohmann::json truth = {{"format", "tornadovdb-synth-truth"},
                            {"version", 1},
                            {"width", o.width},
                            {"height", o.height},
                            {"fps", o.fps},
                            {"seed", o.seed},
                            {"preset", synthPresetNames()(o.preset)},
                            {"noise_sigma", o.noiseSigma},
                            {"funnel_in_cloud", o.funnelInCloud},
                            {"frames", nlohmann::json::array()}};
    truth["colours"] = truthColours(o);
    if (o.overlay.any()) writeMask((fs::path(outs.truthDir) / "overlay.png").string(), synthOverlayMask(o.overlay, o.width, o.height));
    Progress progress("synth", size_t(o.frames));
    for (int f = 1; f <= o.frames; ++f) {
        throwIfInterrupted();
        const SynthFrame fr = renderSynthFrame(o, f);
        writeImage8(framePath(framesDir, "frame", f, "png"), fr.image);
        writeMask(framePath(outs.truthDir, "silhouette", f, "png"), fr.truth);
        truth["frames"].push_back({{"frame", f},
                                   {"params", paramsJson(fr.info.params)},
                                   {"cloud_base_row", fr.info.cloudBaseRow},
                                   {"ground_row", fr.info.groundRow},
                                   {"in_cloud_top_row", fr.info.inCloudTopRow},
                                   {"area", maskArea(fr.truth)}});
        if (o.movingCamera() || o.cutEvery > 0) {
            const Affine2& a = fr.info.sceneFromFrame;
            truth["frames"].back()["camera"] = {{"scene_from_frame", {{a.m[0], a.m[1], a.m[2]}, {a.m[3], a.m[4], a.m[5]}}},
                                                {"shot", fr.info.shot + 1}};
        }
        progress.done("frame " + std::to_string(f));
    }
    progress.finish();
    const std::string pattern = (fs::path(framesDir) / "frame.%04d.png").string();
    if (o.video) {
        outs.clip = (fs::path(dir) / "clip.mp4").string();
        encodeVideo(pattern, outs.clip, o);
    } else {
        outs.clip = (fs::path(framesDir) / "frame.####.png").string();
    }
    truth["clip"] = outs.clip;
    writeTextFileAtomic(outs.truthJson, truth.dump(2) + "\n");
    return outs;
}

}  // namespace tornado
