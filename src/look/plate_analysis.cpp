#include "tornado/look/plate_analysis.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <regex>

#include "tornado/core/color.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"
#include "tornado/footage/footage.h"
#include "tornado/segment/morphology.h"

namespace tornado {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double luminance(const Vec3& c) { return rec709Luminance(c.x, c.y, c.z); }

double median(std::vector<double> v) {
    if (v.empty()) return kNaN;
    const size_t m = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + long(m), v.end());
    if (v.size() % 2) return v[m];
    const double hi = v[m];
    return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + long(m)));
}

/// Per-channel pixel samples of one region.
struct Samples {
    std::array<std::vector<double>, 3> c;
    size_t size() const { return c[0].size(); }
    void add(const float* p) {
        for (int k = 0; k < 3; ++k) c[size_t(k)].push_back(p[k]);
    }
    Vec3 median() const { return {tornado::median(c[0]), tornado::median(c[1]), tornado::median(c[2])}; }
};

/// Median per channel of a list of colours.
Vec3 medianColour(const std::vector<Vec3>& v) {
    std::vector<double> r, g, b;
    for (const Vec3& c : v) r.push_back(c.x), g.push_back(c.y), b.push_back(c.z);
    return {median(r), median(g), median(b)};
}

/// What one frame shows (a region's flag is false when it has too few pixels).
struct FrameStats {
    bool sky = false, ground = false, deck = false, funnel = false;
    Vec3 skyHorizon, skyZenith, groundColour, deckColour, funnelColour;
    double horizonRow = -1, zenithRow = -1;
    double leftRightLog = kNaN, funnelToSky = kNaN;
    std::vector<Vec3> profile, left, right;
    std::vector<bool> filled;
};

/// The funnel's per-row statistics: the profile per height fraction and the left/right ratio.
void funnelRows(const ImageF& lin, const Mask& mask, int bins, FrameStats& s) {
    const int W = lin.width(), H = lin.height();
    int top = H, foot = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (mask.at(x, y)) top = std::min(top, y), foot = std::max(foot, y);
    s.profile.assign(size_t(bins), Vec3{});
    s.left = s.right = s.profile;
    s.filled.assign(size_t(bins), false);
    if (foot < 0) return;
    std::vector<double> counts(size_t(bins), 0.0), countsL(size_t(bins), 0.0), countsR(size_t(bins), 0.0), logRatios;
    for (int y = top; y <= foot; ++y) {
        int x0 = W, x1 = -1;
        for (int x = 0; x < W; ++x)
            if (mask.at(x, y)) x0 = std::min(x0, x), x1 = std::max(x1, x);
        if (x1 < 0) continue;
        const double mid = 0.5 * (x0 + x1);
        const int bin = std::min(bins - 1, int((foot - y) / double(std::max(1, foot - top)) * bins));
        const size_t b = size_t(bin);
        Vec3 sumL, sumR;
        int nL = 0, nR = 0;
        for (int x = x0; x <= x1; ++x) {
            if (!mask.at(x, y)) continue;
            const Vec3 c{lin.at(x, y, 0), lin.at(x, y, 1), lin.at(x, y, 2)};
            s.profile[b] += c;
            counts[b] += 1;
            if (x < mid) sumL += c, ++nL;
            if (x > mid) sumR += c, ++nR;
        }
        if (nL) s.left[b] += sumL / nL, countsL[b] += 1;
        if (nR) s.right[b] += sumR / nR, countsR[b] += 1;
        // Rows narrower than 4 pixels are mostly edge: their halves say little about the light.
        if (nL >= 2 && nR >= 2) {
            const double l = luminance(sumL / nL), r = luminance(sumR / nR);
            if (l > 0 && r > 0) logRatios.push_back(std::log(l / r));
        }
    }
    for (size_t b = 0; b < size_t(bins); ++b) {
        s.filled[b] = counts[b] > 0;
        if (counts[b] > 0) s.profile[b] = s.profile[b] / counts[b];
        s.left[b] = countsL[b] > 0 ? s.left[b] / countsL[b] : s.profile[b];
        s.right[b] = countsR[b] > 0 ? s.right[b] / countsR[b] : s.profile[b];
    }
    s.leftRightLog = median(logRatios);
}

FrameStats analyseFrame(const PlateFrame& f, const PlateOptions& o) {
    const ImageF& img = *f.image;
    const Mask& mask = *f.silhouette;
    if (img.width() != mask.width() || img.height() != mask.height())
        throw InputError(o.what + ": frame " + std::to_string(f.frame) + " is " + std::to_string(img.width()) + "x" +
                         std::to_string(img.height()) + " but its silhouette is " + std::to_string(mask.width()) + "x" +
                         std::to_string(mask.height()) + " (expected the same working size)");
    const int W = img.width(), H = img.height();
    const ImageF lin = decodeSrgbImage(img);
    const Mask near = dilate(mask, std::max(2, int(std::lround(0.01 * W))));
    const Mask* overlay = f.overlay && f.overlay->width() == W && f.overlay->height() == H ? f.overlay : nullptr;
    const int mv = plateRegionMarginRows(H);
    const int band = std::max(3, int(std::lround(0.05 * H)));
    const size_t minPixels = std::max<size_t>(50, size_t(0.002 * W * H));
    const int c = f.cloudBaseRow >= 0 ? int(std::lround(f.cloudBaseRow)) : -1;
    const int g = f.groundRow >= 0 ? int(std::lround(f.groundRow)) : -1;
    const int skyTop = c >= 0 ? c + mv : 0, skyEnd = g >= 0 ? g - mv : H;
    // Every region's pixels in one pass over the rows.
    Samples sky, horizon, zenith, ground, deck, funnel, skyBeside;
    const int hTop = std::max(skyTop, skyEnd - band), zEnd = std::min(skyEnd, skyTop + band);
    int funnelTop = H, funnelFoot = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (mask.at(x, y)) funnelTop = std::min(funnelTop, y), funnelFoot = std::max(funnelFoot, y);
    for (int y = 0; y < H; ++y) {
        const float* row = lin.row(y);
        for (int x = 0; x < W; ++x) {
            const float* p = row + size_t(x) * 3;
            if (overlay && overlay->at(x, y)) continue;
            if (mask.at(x, y)) funnel.add(p);
            if (near.at(x, y)) continue;
            if (y >= skyTop && y < skyEnd) {
                sky.add(p);
                if (y >= hTop) horizon.add(p);
                if (y < zEnd) zenith.add(p);
                if (y >= funnelTop && y <= funnelFoot) skyBeside.add(p);
            }
            if (g >= 0 && y >= g + mv) ground.add(p);
            if (c >= 0 && y < c - mv) deck.add(p);
        }
    }
    FrameStats s;
    const size_t minBand = std::max<size_t>(20, minPixels / 4);
    s.sky = sky.size() >= minPixels && horizon.size() >= minBand && zenith.size() >= minBand;
    if (s.sky) {
        s.skyHorizon = horizon.median();
        s.skyZenith = zenith.median();
        s.horizonRow = 0.5 * (hTop + skyEnd - 1);
        s.zenithRow = 0.5 * (skyTop + zEnd - 1);
    }
    s.ground = ground.size() >= minPixels;
    if (s.ground) s.groundColour = ground.median();
    s.deck = deck.size() >= minPixels;
    if (s.deck) s.deckColour = deck.median();
    s.funnel = funnel.size() >= minPixels / 4;
    if (s.funnel) {
        s.funnelColour = funnel.median();
        funnelRows(lin, mask, o.profileBins, s);
        const Vec3 beside = skyBeside.size() >= minBand ? skyBeside.median() : (s.sky ? sky.median() : Vec3{});
        if (luminance(beside) > 0) s.funnelToSky = luminance(s.funnelColour) / luminance(beside);
    }
    return s;
}

/// "frames 3, 9, 15" for a few frames, "frames 1-241 (12 sampled frames)" for many.
std::string framesText(const std::vector<int>& f) {
    if (f.size() == 1) return "frame " + std::to_string(f[0]);
    if (f.size() <= 6) {
        std::string s = "frames ";
        for (size_t i = 0; i < f.size(); ++i) s += (i ? ", " : "") + std::to_string(f[i]);
        return s;
    }
    return "frames " + std::to_string(f.front()) + "-" + std::to_string(f.back()) + " (" + std::to_string(f.size()) +
           " sampled frames)";
}

std::string colourText(const Vec3& c) {
    char b[96];
    std::snprintf(b, sizeof b, "linear (%.3f, %.3f, %.3f)", c.x, c.y, c.z);
    return b;
}

/// Median of a region's per-frame colours, or the default with one warning when no frame had it.
void combine(const std::vector<FrameStats>& stats, const std::vector<int>& frames, bool FrameStats::*has,
             const std::vector<std::pair<Vec3 FrameStats::*, RegionColour*>>& outputs, const std::string& region,
             const std::string& why, const PlateOptions& o) {
    std::vector<int> missing;
    std::vector<std::vector<Vec3>> colours(outputs.size());
    for (size_t i = 0; i < stats.size(); ++i) {
        if (!(stats[i].*has)) {
            missing.push_back(frames[i]);
            continue;
        }
        for (size_t k = 0; k < outputs.size(); ++k) colours[k].push_back(stats[i].*(outputs[k].first));
    }
    const int found = int(stats.size() - missing.size());
    for (size_t k = 0; k < outputs.size(); ++k) {
        RegionColour& r = *outputs[k].second;
        r.frames = found;
        r.estimated = found > 0;
        if (found > 0) r.linear = medianColour(colours[k]);
    }
    if (missing.empty()) return;
    if (found == 0)
        logWarn(o.what + ": no " + region + " region (" + why + ") in " + framesText(missing) + "; using the default " +
                region + " colour " + colourText(outputs[0].second->linear));
    else
        logWarn(o.what + ": no " + region + " region (" + why + ") in " + framesText(missing) + "; the " + region +
                " colour comes from the other " + std::to_string(found) + " sampled frames");
}

Vec3 readColour(const nlohmann::json& j, const std::string& key, const std::string& what) {
    if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() || !j[2].is_number())
        throw InputError(what + ": '" + key + "' must be 3 numbers (linear RGB), found " + j.dump());
    return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

const nlohmann::json& member(const nlohmann::json& j, const std::string& key, const std::string& what) {
    if (!j.is_object() || !j.contains(key)) throw InputError(what + ": missing key '" + key + "'");
    return j.at(key);
}

double number(const nlohmann::json& j, const std::string& key, const std::string& what) {
    const nlohmann::json& v = member(j, key, what);
    if (!v.is_number()) throw InputError(what + ": '" + key + "' must be a number, found " + v.dump());
    return v.get<double>();
}

/// Five decimals: a linear value to 1e-5 is far below an 8-bit step, and look.json stays readable.
double round5(double v) { return std::round(v * 1e5) / 1e5; }

nlohmann::json colourJson(const Vec3& c) { return {round5(c.x), round5(c.y), round5(c.z)}; }

nlohmann::json profileJson(const std::vector<Vec3>& p) {
    nlohmann::json a = nlohmann::json::array();
    for (const Vec3& c : p) a.push_back(colourJson(c));
    return a;
}

std::vector<Vec3> readProfile(const nlohmann::json& j, const std::string& key, const std::string& what) {
    const nlohmann::json& a = member(j, key, what);
    if (!a.is_array()) throw InputError(what + ": '" + key + "' must be an array of colours, found " + a.dump());
    std::vector<Vec3> p;
    for (size_t i = 0; i < a.size(); ++i) p.push_back(readColour(a[i], key + "[" + std::to_string(i) + "]", what));
    return p;
}

}  // namespace

ImageF decodeSrgbImage(const ImageF& display) {
    ImageF lin(display.width(), display.height(), 3);
    const int nc = display.channels();
    for (size_t i = 0; i < display.pixelCount(); ++i)
        for (int c = 0; c < 3; ++c)
            lin.data()[i * 3 + size_t(c)] = srgbDecode(display.data()[i * size_t(nc) + size_t(nc >= 3 ? c : 0)]);
    return lin;
}

std::optional<Vec3> sunFromPlate(const PlateLook& look, const Vec3& sceneDirection, double elevationDegrees) {
    if (look.sunSide == SunSide::Unknown && look.sunFacing == SunFacing::Unknown) return std::nullopt;
    const double hx = std::hypot(sceneDirection.x, sceneDirection.z);
    double x = hx > 0 ? sceneDirection.x / hx : 0, z = hx > 0 ? sceneDirection.z / hx : 0;
    if (look.sunSide != SunSide::Unknown) x = look.sunSide == SunSide::Left ? -1 : 1;
    if (look.sunFacing != SunFacing::Unknown) z = look.sunFacing == SunFacing::Back ? -1 : 1;
    const double h = std::hypot(x, z), el = elevationDegrees * (3.14159265358979323846 / 180);
    if (!(h > 0)) return Vec3{0, 1, 0};
    return Vec3{std::cos(el) * x / h, std::sin(el), std::cos(el) * z / h};
}

const char* sunSideName(SunSide s) { return s == SunSide::Left ? "left" : s == SunSide::Right ? "right" : "unknown"; }
const char* sunFacingName(SunFacing s) {
    return s == SunFacing::Front ? "front" : s == SunFacing::Back ? "back" : "unknown";
}

PlateLook analysePlate(const std::vector<PlateFrame>& frames, const PlateOptions& o) {
    if (o.profileBins < 1 || o.profileBins > 1024) throw UsageError("plate analysis: profile bins must be in [1, 1024]");
    PlateLook look = defaultPlateLook();
    if (frames.empty()) throw UsageError(o.what + ": the plate analysis needs at least one frame");
    look.width = frames[0].image->width();
    look.height = frames[0].image->height();
    std::vector<FrameStats> stats;
    for (const PlateFrame& f : frames) {
        if (f.image->width() != look.width || f.image->height() != look.height)
            throw InputError(o.what + ": frame " + std::to_string(f.frame) + " is " + std::to_string(f.image->width()) +
                             "x" + std::to_string(f.image->height()) + ", expected " + std::to_string(look.width) +
                             "x" + std::to_string(look.height) + " like frame " + std::to_string(frames[0].frame));
        look.frames.push_back(f.frame);
        stats.push_back(analyseFrame(f, o));
    }
    const std::vector<int>& fr = look.frames;
    combine(stats, fr, &FrameStats::sky, {{&FrameStats::skyHorizon, &look.skyHorizon}, {&FrameStats::skyZenith, &look.skyZenith}},
            "sky", "sky pixels between the cloud base and the ground, outside the funnel", o);
    combine(stats, fr, &FrameStats::ground, {{&FrameStats::groundColour, &look.ground}}, "ground",
            "pixels below the ground row, outside the funnel", o);
    combine(stats, fr, &FrameStats::deck, {{&FrameStats::deckColour, &look.deck}}, "storm-base",
            "pixels above the cloud-base row, outside the funnel", o);
    combine(stats, fr, &FrameStats::funnel, {{&FrameStats::funnelColour, &look.funnel}}, "funnel",
            "silhouette pixels", o);
    std::vector<double> hRows, zRows, lr, f2s;
    for (const FrameStats& s : stats) {
        if (s.sky) hRows.push_back(s.horizonRow), zRows.push_back(s.zenithRow);
        if (std::isfinite(s.leftRightLog)) lr.push_back(s.leftRightLog);
        if (std::isfinite(s.funnelToSky)) f2s.push_back(s.funnelToSky);
    }
    if (look.skyHorizon.estimated) look.skyHorizon.row = median(hRows), look.skyZenith.row = median(zRows);
    look.leftRightLogRatio = lr.empty() ? 0 : median(lr);
    const double side = std::log(1.1);
    look.sunSide = look.leftRightLogRatio > side ? SunSide::Left
                   : look.leftRightLogRatio < -side ? SunSide::Right : SunSide::Unknown;
    look.funnelToSky = f2s.empty() ? 0 : median(f2s);
    look.sunFacing = f2s.empty() ? SunFacing::Unknown
                     : look.funnelToSky >= 1 ? SunFacing::Front
                     : look.funnelToSky <= 0.5 ? SunFacing::Back : SunFacing::Unknown;
    const double skyY = luminance(look.skyHorizon.linear);
    look.deckToSky = look.deck.estimated && look.skyHorizon.estimated && skyY > 0 ? luminance(look.deck.linear) / skyY : 0;
    // The profile: per bin the median over the frames that filled it.
    const size_t bins = size_t(o.profileBins);
    look.funnelProfile.assign(bins, look.funnel.linear);
    look.funnelProfileLeft = look.funnelProfileRight = look.funnelProfile;
    for (size_t b = 0; b < bins; ++b) {
        std::vector<Vec3> all, left, right;
        for (const FrameStats& s : stats)
            if (s.funnel && s.filled[b]) all.push_back(s.profile[b]), left.push_back(s.left[b]), right.push_back(s.right[b]);
        if (all.empty()) continue;
        look.funnelProfile[b] = medianColour(all);
        look.funnelProfileLeft[b] = medianColour(left);
        look.funnelProfileRight[b] = medianColour(right);
    }
    return look;
}

std::vector<size_t> plateSampleIndices(size_t count, int sampleFrames) {
    // Evenly spaced indices, first and last included.
    const size_t n = std::min(count, size_t(std::max(1, sampleFrames)));
    std::vector<size_t> pick;
    for (size_t i = 0; i < n; ++i)
        pick.push_back(n == 1 ? 0 : size_t(std::lround(double(i) * double(count - 1) / double(n - 1))));
    return pick;
}

PlateLook analysePlate(Footage& footage, const std::vector<int>& frames, const std::vector<Mask>& silhouettes,
                       const std::vector<SegmentFrameInfo>& infos, const PlateOptions& o) {
    if (frames.size() != silhouettes.size() || frames.size() != infos.size())
        throw UsageError("plate analysis: " + std::to_string(frames.size()) + " frames but " +
                         std::to_string(silhouettes.size()) + " silhouettes and " + std::to_string(infos.size()) +
                         " segmentation reports (expected one of each per frame)");
    if (frames.empty()) throw UsageError(o.what + ": the plate analysis needs at least one frame");
    if (o.sampleFrames < 1) throw UsageError("plate analysis: sample frames must be at least 1");
    const std::vector<size_t> pick = plateSampleIndices(frames.size(), o.sampleFrames);
    const size_t n = pick.size();
    std::vector<ImageF> images;
    images.reserve(n);
    for (size_t i : pick) images.push_back(footage.read(frames[i]));
    std::vector<PlateFrame> pf;
    for (size_t k = 0; k < n; ++k) {
        const size_t i = pick[k];
        pf.push_back({frames[i], &images[k], &silhouettes[i], infos[i].cloudBaseRow, infos[i].groundRow});
    }
    PlateOptions named = o;
    if (named.what == PlateOptions{}.what) named.what = "'" + footage.path() + "'";
    return analysePlate(pf, named);
}

nlohmann::json plateLookToJson(const PlateLook& l) {
    const auto region = [](const RegionColour& r) {
        nlohmann::json j = {{"linear", colourJson(r.linear)},
                            {"srgb8", {srgbEncode8(float(r.linear.x)), srgbEncode8(float(r.linear.y)), srgbEncode8(float(r.linear.z))}},
                            {"estimated", r.estimated},
                            {"frames", r.frames}};
        if (r.row >= 0) j["row"] = round5(r.row);
        return j;
    };
    return {{"format", "tornadovdb-look"},
            {"version", 1},
            {"width", l.width},
            {"height", l.height},
            {"frames", l.frames},
            {"sky_horizon", region(l.skyHorizon)},
            {"sky_zenith", region(l.skyZenith)},
            {"ground", region(l.ground)},
            {"deck", region(l.deck)},
            {"funnel", region(l.funnel)},
            {"sun", {{"side", sunSideName(l.sunSide)},
                     {"left_right_log_ratio", round5(l.leftRightLogRatio)},
                     {"facing", sunFacingName(l.sunFacing)},
                     {"funnel_to_sky", round5(l.funnelToSky)}}},
            {"deck_to_sky", round5(l.deckToSky)},
            {"funnel_profile", profileJson(l.funnelProfile)},
            {"funnel_profile_left", profileJson(l.funnelProfileLeft)},
            {"funnel_profile_right", profileJson(l.funnelProfileRight)}};
}

std::string plateLookText(const PlateLook& look) {
    // nlohmann puts every array element on a line of its own; a colour reads better on one.
    static const std::regex triple(R"(\[\s*([-0-9.eE+]+),\s*([-0-9.eE+]+),\s*([-0-9.eE+]+)\s*\])");
    return std::regex_replace(plateLookToJson(look).dump(2), triple, "[$1, $2, $3]") + "\n";
}

PlateLook plateLookFromJson(const nlohmann::json& j, const std::string& what) {
    if (!j.is_object() || j.value("format", "") != "tornadovdb-look")
        throw InputError(what + ": not a look file (expected \"format\": \"tornadovdb-look\")");
    if (number(j, "version", what) != 1)
        throw InputError(what + ": version " + j.at("version").dump() + " is not supported (expected 1)");
    PlateLook l;
    l.width = int(number(j, "width", what));
    l.height = int(number(j, "height", what));
    const nlohmann::json& fr = member(j, "frames", what);
    if (!fr.is_array()) throw InputError(what + ": 'frames' must be an array of frame numbers, found " + fr.dump());
    for (const auto& f : fr) {
        if (!f.is_number_integer()) throw InputError(what + ": 'frames' must hold frame numbers, found " + f.dump());
        l.frames.push_back(f.get<int>());
    }
    const auto region = [&](const std::string& key, RegionColour& r) {
        const nlohmann::json& o = member(j, key, what);
        const std::string at = what + " '" + key + "'";
        r.linear = readColour(member(o, "linear", at), key + ".linear", what);
        const nlohmann::json& e = member(o, "estimated", at);
        if (!e.is_boolean()) throw InputError(at + ": 'estimated' must be true or false, found " + e.dump());
        r.estimated = e.get<bool>();
        r.frames = int(number(o, "frames", at));
        r.row = o.contains("row") ? number(o, "row", at) : -1;
    };
    region("sky_horizon", l.skyHorizon);
    region("sky_zenith", l.skyZenith);
    region("ground", l.ground);
    region("deck", l.deck);
    region("funnel", l.funnel);
    const nlohmann::json& sun = member(j, "sun", what);
    const auto name = [&](const std::string& key, const std::vector<std::string>& names) {
        const nlohmann::json& v = member(sun, key, what + " 'sun'");
        const std::string s = v.is_string() ? v.get<std::string>() : "";
        const auto it = std::find(names.begin(), names.end(), s);
        if (it == names.end())
            throw InputError(what + ": 'sun." + key + "' is " + v.dump() + ", expected one of " + names[0] + ", " +
                             names[1] + ", " + names[2]);
        return int(it - names.begin());
    };
    l.sunSide = SunSide(name("side", {"unknown", "left", "right"}));
    l.sunFacing = SunFacing(name("facing", {"unknown", "front", "back"}));
    l.leftRightLogRatio = number(sun, "left_right_log_ratio", what + " 'sun'");
    l.funnelToSky = number(sun, "funnel_to_sky", what + " 'sun'");
    l.deckToSky = number(j, "deck_to_sky", what);
    l.funnelProfile = readProfile(j, "funnel_profile", what);
    l.funnelProfileLeft = readProfile(j, "funnel_profile_left", what);
    l.funnelProfileRight = readProfile(j, "funnel_profile_right", what);
    return l;
}

}  // namespace tornado
