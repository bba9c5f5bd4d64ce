// Rigid path and spine control: keyframe interpolation, application to a funnel, JSON.
#include "tornado/motion/motion.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include "tornado/core/error.h"

namespace tornado {

using nlohmann::json;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Cubic Hermite through (times[k], value(k)) with Catmull-Rom tangents
// (v[k+1] - v[k-1]) / (t[k+1] - t[k-1]), one-sided at the ends; constant outside the keys.
double interpolateKeys(const std::vector<double>& times, const std::function<double(size_t)>& value,
                       double x) {
    const size_t n = times.size();
    if (n == 1 || x <= times.front()) return value(0);
    if (x >= times.back()) return value(n - 1);
    const size_t k = size_t(std::upper_bound(times.begin(), times.end(), x) - times.begin()) - 1;
    auto tangent = [&](size_t i) {
        const size_t a = i == 0 ? 0 : i - 1, b = i + 1 == n ? i : i + 1;
        return (value(b) - value(a)) / (times[b] - times[a]);
    };
    const double h = times[k + 1] - times[k], t = (x - times[k]) / h;
    const double t2 = t * t, t3 = t2 * t;
    return (2 * t3 - 3 * t2 + 1) * value(k) + (t3 - 2 * t2 + t) * h * tangent(k) +
           (-2 * t3 + 3 * t2) * value(k + 1) + (t3 - t2) * h * tangent(k + 1);
}

template <class Key>
std::vector<double> keyTimes(const std::vector<Key>& keys) {
    std::vector<double> t;
    for (const Key& k : keys) t.push_back(k.frame);
    return t;
}

size_t editDistance(const std::string& a, const std::string& b) {
    std::vector<size_t> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        size_t diag = row[0];
        row[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            const size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] != b[j - 1])});
            diag = up;
        }
    }
    return row[b.size()];
}

std::string describe(const json& v) {
    std::string s = v.dump();
    return s.size() > 40 ? s.substr(0, 40) + "..." : s;
}

// "did you mean" for an unknown key: the closest known key within 2 edits or sharing a prefix,
// otherwise the list of known keys.
std::string suggestion(const std::string& key, const std::vector<std::string>& allowed) {
    std::string best, list;
    size_t bestDistance = 3;
    for (const std::string& a : allowed) {
        list += (list.empty() ? "" : ", ") + a;
        const bool prefix = key.size() >= 3 && (a.rfind(key, 0) == 0 || key.rfind(a, 0) == 0);
        const size_t d = prefix ? 0 : editDistance(key, a);
        if (d < bestDistance) {
            bestDistance = d;
            best = a;
        }
    }
    return best.empty() ? "one of: " + list : "\"" + best + "\" (did you mean it?)";
}

// Reads one JSON object, naming the JSON path in every error; unknown keys are errors.
class ObjectReader {
public:
    ObjectReader(const json& j, std::string where, std::vector<std::string> allowed)
        : j_(j), where_(std::move(where)) {
        if (!j.is_object()) fail("", describe(j), "an object");
        for (const auto& [key, value] : j.items()) {
            (void)value;
            if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
            fail(key, "an unknown key", suggestion(key, allowed));
        }
    }
    [[noreturn]] void fail(const std::string& key, const std::string& found, const std::string& expected) const {
        throw InputError(where_ + key + ": found " + found + ", expected " + expected);
    }
    bool has(const std::string& key) const { return j_.contains(key); }
    const json& get(const std::string& key) const {
        if (!j_.contains(key)) fail(key, "nothing (missing key)", "a value");
        return j_.at(key);
    }
    double number(const std::string& key, const std::string& expected) const {
        const json& v = get(key);
        if (!v.is_number() || !std::isfinite(v.get<double>())) fail(key, describe(v), expected);
        return v.get<double>();
    }
    std::vector<double> numbers(const std::string& key, const json& v, size_t count, const std::string& expected) const {
        if (!v.is_array() || v.size() != count) fail(key, describe(v), expected);
        std::vector<double> out;
        for (const json& e : v) {
            if (!e.is_number() || !std::isfinite(e.get<double>())) fail(key, describe(v), expected);
            out.push_back(e.get<double>());
        }
        return out;
    }
    Vec3 vec3(const std::string& key) const {
        const std::vector<double> v = numbers(key, get(key), 3, "an array of 3 finite numbers (metres)");
        return {v[0], v[1], v[2]};
    }
    const json& array(const std::string& key, const std::string& expected) const {
        const json& v = get(key);
        if (!v.is_array()) fail(key, describe(v), expected);
        return v;
    }
    const std::string& where() const { return where_; }

private:
    const json& j_;
    std::string where_;
};

std::string keyWhere(const std::string& where, size_t i) { return where + "keys[" + std::to_string(i) + "]."; }

void checkAscending(const ObjectReader& r, double frame, double previous, size_t index) {
    if (index > 0 && !(frame > previous))
        r.fail("frame", describe(json(frame)),
               "a frame > " + describe(json(previous)) + " (keys in strictly increasing frame order)");
}

RigidPath pathFromJson(const json& j, const std::string& where) {
    ObjectReader r(j, where, {"pivot", "keys"});
    RigidPath path;
    if (r.has("pivot")) path.pivot = r.vec3("pivot");
    const json& keys = r.array("keys", "an array of {\"frame\", \"translate\", \"rotate_y_deg\"} keys");
    for (size_t i = 0; i < keys.size(); ++i) {
        ObjectReader k(keys[i], keyWhere(where, i), {"frame", "translate", "rotate_y_deg"});
        PathKey key;
        key.frame = k.number("frame", "a finite frame number");
        checkAscending(k, key.frame, path.keys.empty() ? 0 : path.keys.back().frame, i);
        if (k.has("translate")) key.translate = k.vec3("translate");
        if (k.has("rotate_y_deg")) key.rotateYDeg = k.number("rotate_y_deg", "a finite angle in degrees");
        path.keys.push_back(key);
    }
    return path;
}

SpineControl spineFromJson(const json& j, const std::string& where) {
    ObjectReader r(j, where, {"keys"});
    SpineControl spine;
    const json& keys = r.array("keys", "an array of {\"frame\", \"offsets\"} keys");
    for (size_t i = 0; i < keys.size(); ++i) {
        ObjectReader k(keys[i], keyWhere(where, i), {"frame", "offsets"});
        SpineKey key;
        key.frame = k.number("frame", "a finite frame number");
        checkAscending(k, key.frame, spine.keys.empty() ? 0 : spine.keys.back().frame, i);
        const size_t want = spine.keys.empty() ? 0 : spine.keys.front().offsets.size();
        const std::string expected = want ? "an array of " + std::to_string(want) +
                                                " [dx, dz] pairs (the same count as keys[0])"
                                          : "a non-empty array of [dx, dz] pairs (metres)";
        const json& offsets = k.array("offsets", expected);
        if (offsets.empty() || (want && offsets.size() != want)) k.fail("offsets", describe(offsets), expected);
        for (size_t e = 0; e < offsets.size(); ++e) {
            const std::vector<double> v = k.numbers("offsets[" + std::to_string(e) + "]", offsets[e], 2,
                                                    "[dx, dz], 2 finite numbers (metres)");
            key.offsets.push_back({v[0], v[1]});
        }
        spine.keys.push_back(std::move(key));
    }
    return spine;
}

}  // namespace

PathKey RigidPath::at(double frame) const {
    if (keys.empty()) return {frame, Vec3{}, 0};
    const std::vector<double> t = keyTimes(keys);
    PathKey k;
    k.frame = frame;
    k.translate.x = interpolateKeys(t, [&](size_t i) { return keys[i].translate.x; }, frame);
    k.translate.y = interpolateKeys(t, [&](size_t i) { return keys[i].translate.y; }, frame);
    k.translate.z = interpolateKeys(t, [&](size_t i) { return keys[i].translate.z; }, frame);
    k.rotateYDeg = interpolateKeys(t, [&](size_t i) { return keys[i].rotateYDeg; }, frame);
    return k;
}

Vec3 SpineControl::offsetAt(double s, double frame) const {
    if (keys.empty()) return {};
    const std::vector<double> t = keyTimes(keys);
    const size_t n = keys.front().offsets.size();
    // Linear in s between the evenly spaced offsets, then Hermite in time.
    const double u = n == 1 ? 0 : std::clamp(s, 0.0, 1.0) * double(n - 1);
    const size_t a = std::min(size_t(u), n == 1 ? 0 : n - 2), b = std::min(a + 1, n - 1);
    const double w = u - double(a);
    Vec3 out;
    for (int c = 0; c < 2; ++c) {
        const double v = interpolateKeys(
            t, [&](size_t i) { return (1 - w) * keys[i].offsets[a][c] + w * keys[i].offsets[b][c]; }, frame);
        (c == 0 ? out.x : out.z) = v;
    }
    return out;
}

FunnelShape applyMotion(const FunnelShape& shape, const Motion& motion, double frame) {
    if (motion.empty()) return shape;
    const PathKey key = motion.path.at(frame);
    const double a = key.rotateYDeg * kPi / 180, ca = std::cos(a), sa = std::sin(a);
    const double y0 = shape.bottomY(), span = shape.topY() - shape.bottomY();
    std::vector<CrossSection> out = shape.sections();
    for (CrossSection& c : out) {
        const double s = span > 0 ? (c.centre.y - y0) / span : 0;
        const Vec3 local = c.centre + motion.spine.offsetAt(s, frame) - motion.path.pivot;
        // Right-handed rotation about +Y: x' = x cos + z sin, z' = -x sin + z cos.
        const Vec3 rotated{local.x * ca + local.z * sa, local.y, -local.x * sa + local.z * ca};
        c.centre = rotated + motion.path.pivot + key.translate;
    }
    FunnelShape moved = FunnelShape::fromSections(std::move(out));
    moved.setView(shape.viewEye(), shape.topRowPoint());  // the camera stays where it was
    return moved;
}

Motion motionFromJson(const json& j, const std::string& where) {
    ObjectReader r(j, where, {"path", "spine"});
    Motion m;
    if (r.has("path")) m.path = pathFromJson(r.get("path"), where + "path.");
    if (r.has("spine")) m.spine = spineFromJson(r.get("spine"), where + "spine.");
    return m;
}

json motionToJson(const Motion& m) {
    json path = {{"pivot", {m.path.pivot.x, m.path.pivot.y, m.path.pivot.z}}, {"keys", json::array()}};
    for (const PathKey& k : m.path.keys)
        path["keys"].push_back({{"frame", k.frame},
                                {"translate", {k.translate.x, k.translate.y, k.translate.z}},
                                {"rotate_y_deg", k.rotateYDeg}});
    json spine = {{"keys", json::array()}};
    for (const SpineKey& k : m.spine.keys) {
        json offsets = json::array();
        for (const auto& o : k.offsets) offsets.push_back({o[0], o[1]});
        spine["keys"].push_back({{"frame", k.frame}, {"offsets", offsets}});
    }
    return {{"path", path}, {"spine", spine}};
}

void from_json(const json& j, Motion& m) { m = motionFromJson(j, "motion."); }
void to_json(json& j, const Motion& m) { j = motionToJson(m); }

}  // namespace tornado
