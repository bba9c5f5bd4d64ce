// fit.json: writing and validated reading.
#include "tornado/fit/fit_io.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"

#ifndef TORNADO_VERSION
#define TORNADO_VERSION "unknown"
#endif

namespace tornado {

using nlohmann::json;

json fitToJson(const FitSequence& seq) {
    json j;
    j["format"] = FitSequence::kFormat;
    j["version"] = FitSequence::kVersion;
    j["tool"] = std::string("tornadovdb ") + TORNADO_VERSION;
    j["image_width"] = seq.imageWidth;
    j["image_height"] = seq.imageHeight;
    j["fps"] = seq.fps;
    j["segments"] = seq.segments;
    j["source_clip"] = seq.sourceClip;
    j["silhouette_dir"] = seq.silhouetteDir;
    j["options"] = seq.options;
    json frames = json::array();
    for (const FitFrame& f : seq.frames) {
        json p = {{"x", f.params.x}, {"y", f.params.y}, {"height", f.params.height},
                  {"left", f.params.left}, {"right", f.params.right}};
        frames.push_back({{"frame", f.frame}, {"params", p}, {"cost", f.cost}, {"iou", f.iou},
                          {"seconds", f.seconds}, {"evaluations", f.evaluations},
                          {"warm_started", f.warmStarted}, {"no_funnel", f.noFunnel},
                          {"held", f.held},
                          {"confidence", f.confidence >= 0 ? json(f.confidence) : json(nullptr)},
                          {"low_confidence", f.lowConfidence}});
        if (!seq.shots.empty()) {
            const auto& m = f.toReference.m;
            frames.back()["camera"] = {{"to_reference", {{m[0], m[1], m[2]}, {m[3], m[4], m[5]}}},
                                       {"correlation_previous", f.correlationPrevious},
                                       {"correlation_reference", f.correlationReference}};
        }
    }
    if (!seq.shots.empty()) {
        json shots = json::array();
        for (const Shot& s : seq.shots) shots.push_back({{"first", s.first}, {"last", s.last}, {"reference", s.reference}});
        j["shots"] = shots;
    }
    j["frames"] = frames;
    return j;
}

namespace {

// Reads keys of one JSON object, naming the file and the JSON path in every error.
class Reader {
public:
    Reader(const json& j, std::string file, std::string where)
        : j_(j), file_(std::move(file)), where_(std::move(where)) {}

    [[noreturn]] void fail(const std::string& key, const std::string& found,
                           const std::string& expected) const {
        throw InputError(file_ + ": " + where_ + key + ": found " + found + ", expected " +
                         expected);
    }
    const json& get(const std::string& key) const {
        if (!j_.is_object()) fail("", std::string(j_.type_name()), "an object");
        auto it = j_.find(key);
        if (it == j_.end()) fail(key, "nothing (missing key)", "a value");
        return *it;
    }
    double number(const std::string& key, double lo, double hi, const std::string& expected) const {
        const json& v = get(key);
        if (!v.is_number()) fail(key, describe(v), expected);
        const double d = v.get<double>();
        if (!std::isfinite(d) || d < lo || d > hi) fail(key, describe(v), expected);
        return d;
    }
    int integer(const std::string& key, int lo, const std::string& expected) const {
        const json& v = get(key);
        if (!v.is_number_integer() || v.get<long long>() < lo || v.get<long long>() > 1000000000)
            fail(key, describe(v), expected);
        return v.get<int>();
    }
    std::string string(const std::string& key) const {
        const json& v = get(key);
        if (!v.is_string()) fail(key, describe(v), "a string");
        return v.get<std::string>();
    }
    bool boolean(const std::string& key) const {
        const json& v = get(key);
        if (!v.is_boolean()) fail(key, describe(v), "true or false");
        return v.get<bool>();
    }
    std::vector<double> numbers(const std::string& key, size_t count) const {
        const json& v = get(key);
        if (!v.is_array() || v.size() != count)
            fail(key, v.is_array() ? "an array of " + std::to_string(v.size()) : describe(v),
                 "an array of " + std::to_string(count) + " finite numbers (segments + 1)");
        std::vector<double> out;
        for (size_t i = 0; i < v.size(); ++i) {
            if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
                fail(key + "[" + std::to_string(i) + "]", describe(v[i]), "a finite number");
            out.push_back(v[i].get<double>());
        }
        return out;
    }
    static std::string describe(const json& v) {
        if (v.is_null()) return "null (NaN or missing value)";
        std::string s = v.dump();
        return s.size() > 40 ? s.substr(0, 40) + "..." : s;
    }

private:
    const json& j_;
    std::string file_, where_;
};

FitFrame readFrame(const json& jf, const std::string& file, size_t index, int segments) {
    Reader fr(jf, file, "frames[" + std::to_string(index) + "].");
    FitFrame f;
    f.frame = fr.integer("frame", 1, "a frame number >= 1");
    Reader pr(fr.get("params"), file,
              "frames[" + std::to_string(index) + "] (frame " + std::to_string(f.frame) + ").params.");
    f.params.x = pr.number("x", -HUGE_VAL, HUGE_VAL, "a finite number");
    f.params.y = pr.number("y", -HUGE_VAL, HUGE_VAL, "a finite number");
    f.params.height = pr.number("height", 1e-9, HUGE_VAL, "a finite number > 0");
    f.params.left = pr.numbers("left", size_t(segments + 1));
    f.params.right = pr.numbers("right", size_t(segments + 1));
    f.cost = fr.number("cost", 0, HUGE_VAL, "a finite number >= 0");
    f.iou = fr.number("iou", 0, 1, "a number in [0, 1]");
    f.seconds = fr.number("seconds", 0, HUGE_VAL, "a finite number >= 0");
    f.evaluations = fr.integer("evaluations", 0, "an integer >= 0");
    f.warmStarted = fr.boolean("warm_started");
    f.noFunnel = fr.boolean("no_funnel");
    f.held = fr.boolean("held");
    // Written from version 1's later files on: absent or null in the earlier ones.
    if (jf.contains("confidence") && !jf["confidence"].is_null()) f.confidence = fr.number("confidence", 0, 1, "a number in [0, 1]");
    if (jf.contains("low_confidence")) f.lowConfidence = fr.boolean("low_confidence");
    if (jf.contains("camera")) {
        const std::string where = "frames[" + std::to_string(index) + "] (frame " + std::to_string(f.frame) + ").camera.";
        Reader cr(fr.get("camera"), file, where);
        const json& t = cr.get("to_reference");
        const auto bad = [&] { cr.fail("to_reference", Reader::describe(t), "a 2x3 matrix [[a, b, c], [d, e, f]] of finite numbers, invertible"); };
        if (!t.is_array() || t.size() != 2) bad();
        for (size_t r = 0; r < 2; ++r) {
            if (!t[r].is_array() || t[r].size() != 3) bad();
            for (size_t c = 0; c < 3; ++c) {
                if (!t[r][c].is_number()) bad();
                f.toReference.m[r * 3 + c] = t[r][c].get<double>();
            }
        }
        if (!f.toReference.finite() || !(std::abs(f.toReference.determinant()) > 1e-9)) bad();
        f.correlationPrevious = cr.number("correlation_previous", -1, 1, "a number in [-1, 1]");
        f.correlationReference = cr.number("correlation_reference", -1, 1, "a number in [-1, 1]");
    }
    return f;
}

/// fit.json's "shots": ascending, disjoint, each first <= reference <= last, every frame in one.
std::vector<Shot> readShots(const json& j, const std::vector<FitFrame>& frames, const std::string& file) {
    std::vector<Shot> shots;
    if (!j.contains("shots")) return shots;
    Reader r(j, file, "");
    const json& a = r.get("shots");
    if (!a.is_array() || a.empty()) r.fail("shots", Reader::describe(a), "a non-empty array of {first, last, reference}");
    for (size_t i = 0; i < a.size(); ++i) {
        Reader sr(a[i], file, "shots[" + std::to_string(i) + "].");
        Shot s;
        s.first = sr.integer("first", 1, "a frame number >= 1");
        s.last = sr.integer("last", s.first, "a frame number >= first (" + std::to_string(s.first) + ")");
        const int ref = sr.integer("reference", 1, "a frame number");
        if (ref < s.first || ref > s.last)
            sr.fail("reference", std::to_string(ref), "a frame of the shot, " + std::to_string(s.first) + "-" + std::to_string(s.last));
        s.reference = ref;
        if (!shots.empty() && s.first <= shots.back().last)
            sr.fail("first", std::to_string(s.first), "a frame after the previous shot's last, " + std::to_string(shots.back().last));
        shots.push_back(s);
    }
    size_t k = 0;
    for (const FitFrame& f : frames) {
        while (k < shots.size() && shots[k].last < f.frame) ++k;
        if (k == shots.size() || f.frame < shots[k].first)
            r.fail("shots", "no shot holding frame " + std::to_string(f.frame), "shots covering every frame of frames[]");
    }
    return shots;
}

}  // namespace

FitSequence fitFromJson(const json& j, const std::string& file) {
    Reader r(j, file, "");
    FitSequence seq;
    const std::string format = r.string("format");
    if (format != FitSequence::kFormat)
        r.fail("format", "\"" + format + "\"", std::string("\"") + FitSequence::kFormat + "\"");
    const json& version = r.get("version");
    if (!version.is_number_integer() || version.get<long long>() != FitSequence::kVersion)
        r.fail("version", Reader::describe(version), std::to_string(FitSequence::kVersion));
    seq.imageWidth = r.integer("image_width", 1, "an image width >= 1");
    seq.imageHeight = r.integer("image_height", 1, "an image height >= 1");
    seq.fps = r.number("fps", 1e-9, HUGE_VAL, "a frame rate > 0");
    seq.segments = r.integer("segments", 1, "a segment count >= 1");
    seq.sourceClip = r.string("source_clip");
    seq.silhouetteDir = r.string("silhouette_dir");
    seq.options = r.get("options");
    const json& frames = r.get("frames");
    if (!frames.is_array() || frames.empty())
        r.fail("frames", Reader::describe(frames), "a non-empty array of frames");
    for (size_t i = 0; i < frames.size(); ++i) {
        FitFrame f = readFrame(frames[i], file, i, seq.segments);
        if (!seq.frames.empty() && f.frame <= seq.frames.back().frame)
            Reader(frames[i], file, "frames[" + std::to_string(i) + "].")
                .fail("frame", std::to_string(f.frame),
                      "a frame number > " + std::to_string(seq.frames.back().frame) +
                          " (ascending, unique)");
        seq.frames.push_back(std::move(f));
    }
    seq.shots = readShots(j, seq.frames, file);
    size_t k = 0;
    for (FitFrame& f : seq.frames) {
        while (k + 1 < seq.shots.size() && seq.shots[k].last < f.frame) ++k;
        f.shot = int(k);
    }
    return seq;
}

std::vector<Shot> shotsOf(const FitSequence& seq) {
    if (!seq.shots.empty() || seq.frames.empty()) return seq.shots;
    return {{seq.frames.front().frame, seq.frames.back().frame, seq.frames.front().frame}};
}

FunnelParams stabilisedParams(const FunnelParams& p, const Affine2& a) {
    if (a.isIdentity()) return p;
    const int ns = p.segments();
    const double zoom = a.scale();
    FunnelParams q = p;
    const Point2 base = a({p.x, p.y});
    const Point2 top = a({p.centreX(ns), p.levelY(ns)});
    const Point2 foot = a({p.centreX(0), p.levelY(0)});
    q.x = base.x;
    q.y = foot.y;
    q.height = std::max(foot.y - top.y, 1e-6);
    for (int k = 0; k <= ns; ++k) {
        const double c = a({p.centreX(k), p.levelY(k)}).x;
        const double half = 0.5 * zoom * p.width(k);
        q.left[size_t(k)] = c - half - q.x;
        q.right[size_t(k)] = c + half - q.x;
    }
    return q;
}

FitSequence selectShot(const FitSequence& seq, const std::string& choice, const std::string& file) {
    const std::vector<Shot> shots = shotsOf(seq);
    const size_t k = chooseShot(shots, choice, file);
    const Shot& shot = shots[k];
    // A fit of one frame makes a still funnel, as it always did; a shot cut down to one frame out
    // of a longer clip is what a whip pan or a run of cuts leaves, and nothing in it can move.
    const auto inShot = std::count_if(seq.frames.begin(), seq.frames.end(),
                                      [&](const FitFrame& f) { return f.frame >= shot.first && f.frame <= shot.last; });
    if (seq.frames.size() > 1 && inShot < 2) {
        bool allSingle = true;
        std::string singles;
        for (const Shot& s : shots) {
            allSingle = allSingle && s.frames() < 2;
            if (s.frames() < 2) singles += (singles.empty() ? "" : ", ") + std::to_string(s.first);
        }
        throw InputError(file + ": shot " + std::to_string(k + 1) + " (frame " + std::to_string(shot.first) +
                         ") is a single frame; the 3D stages need a shot of at least 2 frames to move the funnel" +
                         (allSingle ? std::string(": every shot is a single frame (frames ") + singles +
                                          ": the camera did not register from one frame to the next - a whip pan, a "
                                          "fade or cuts)"
                                    : std::string("; the shots are: ") + describeShots(shots)));
    }
    if (shots.size() > 1)
        logInfo(file + ": the 3D stages use shot " + std::to_string(k + 1) + " of " + std::to_string(shots.size()) +
                " (frames " + std::to_string(shot.first) + "-" + std::to_string(shot.last) + ", reference " +
                std::to_string(shot.reference) + (choice.empty() || choice == "longest" ? ", the longest" : "") + ")");
    FitSequence out = seq;
    out.frames.clear();
    for (const FitFrame& f : seq.frames) {
        if (f.frame < shot.first || f.frame > shot.last) continue;
        FitFrame g = f;
        if (!f.toReference.isIdentity()) g.params = stabilisedParams(f.params, f.toReference).withMinimumWidth();
        g.viewToReference = f.toReference;
        g.toReference = Affine2();
        g.shot = 0;
        out.frames.push_back(std::move(g));
    }
    out.shots = seq.shots.empty() ? std::vector<Shot>{} : std::vector<Shot>{shot};
    return out;
}

FitSequence readFitShot(const std::string& path, const std::string& choice) {
    return selectShot(readFitJson(path), choice, path);
}

void writeFitJson(const std::string& path, const FitSequence& seq) {
    writeTextFileAtomic(path, fitToJson(seq).dump(2) + "\n");
}

FitSequence readFitJson(const std::string& path) {
    const std::string text = readTextFile(path);
    json j;
    try {
        j = json::parse(text);
    } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers too large
        throw InputError(path + ": not valid JSON (" + e.what() + "), expected a tornadovdb-fit file");
    }
    return fitFromJson(j, path);
}

}  // namespace tornado
