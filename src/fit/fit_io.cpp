// fit.json: writing and validated reading.
#include "tornado/fit/fit_io.h"

#include <cmath>
#include <sstream>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"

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
                          {"held", f.held}});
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
    return f;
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
    return seq;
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
