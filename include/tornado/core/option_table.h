#pragma once
/// \file option_table.h
/// Options declared once. An OptionTable<T> lists the settings of one options struct T; for each:
/// its scene key, where it lives in T, its range or enum names, a one-line doc and, when it has
/// one, its command-line flag. That one table drives
///  - the scene reader (JsonFields: every problem at once, with JSON path and did-you-mean),
///  - the effective JSON (scene.resolved.json, and through it the stage stamps),
///  - range validation of values set in code or on the command line (validate()),
///  - the CLI flags and their help (tools/tornadovdb/option_flags.h).
/// A range is stated once, here; an enum is spelled once, in its EnumNames.
///
/// Sections nest (`section`: a JSON object of its own) or merge (`merge`: another table's keys at
/// this level); both reuse the other table's entries through an accessor, so a struct shared by
/// two owners (the camera of the render and of the preview) has one table.

#include <array>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <algorithm>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/error.h"
#include "tornado/core/json_fields.h"
#include "tornado/core/vec.h"

namespace tornado {

namespace detail {
/// The shortest spelling of v; whole numbers in full ("100000000", not "1e+08").
inline std::string showNumber(double v) {
    if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 1e15) return std::to_string((long long)v);
    std::ostringstream os;
    os << v;
    return os.str();
}
}  // namespace detail

/// A closed numeric range [lo, hi] (an open bound is written as the nearest allowed value).
struct Range {
    double lo = -1e300, hi = 1e300;
    bool bounded() const { return lo > -1e299 || hi < 1e299; }
    bool contains(double v) const { return v >= lo && v <= hi; }  // NaN is outside
    /// "[lo, hi]", each bound as detail::showNumber spells it ("2147483647", not "2.14748e+09").
    std::string text() const { return "[" + detail::showNumber(lo) + ", " + detail::showNumber(hi) + "]"; }
};

/// The names of an enum's values, in the enum's order: the one spelling of each value in
/// scenes, on the command line, in file metadata and in messages.
class EnumNames {
public:
    EnumNames(std::string what, std::vector<std::string> names) : what_(std::move(what)), names_(std::move(names)) {}
    const std::vector<std::string>& names() const { return names_; }
    const std::string& name(int value) const { return names_.at(size_t(value)); }
    template <class E>
    const std::string& operator()(E value) const {
        return name(int(value));
    }
    /// Index of `s`, or -1.
    int find(const std::string& s) const {
        for (size_t i = 0; i < names_.size(); ++i)
            if (names_[i] == s) return int(i);
        return -1;
    }
    /// "a, b, c".
    std::string list() const {
        std::string out;
        for (const std::string& n : names_) out += (out.empty() ? "" : ", ") + n;
        return out;
    }

    /// The value named `s`; throws UsageError "<context> 's' is not one of: a, b, c".
    template <class E>
    E parse(const std::string& s, const std::string& context) const {
        const int i = find(s);
        if (i < 0) {
            const std::string near = closestMatch(s, names_);
            throw UsageError(context + " '" + s + "' is not one of: " + list() +
                             (near.empty() ? "" : " (did you mean '" + near + "'?)"));
        }
        return E(i);
    }

private:
    std::string what_;
    std::vector<std::string> names_;
};

/// How a value type is read from a scene, written to JSON, parsed from and shown as text.
/// Specialised below for the types options use; other modules add their own (render::Vec3f).
template <class M, class Enable = void>
struct OptionValue;

namespace detail {
inline double parseDouble(const std::string& text, const std::string& flag) {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(v)) throw UsageError(flag + " '" + text + "' is not a number");
    return v;
}
inline long long parseInteger(const std::string& text, const std::string& flag) {
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno == ERANGE) throw UsageError(flag + " '" + text + "' is not an integer");
    return v;
}
/// Splits "a,b,c".
inline std::vector<std::string> splitList(const std::string& text) {
    std::vector<std::string> out;
    std::stringstream ss(text);
    std::string item;
    while (std::getline(ss, item, ',')) out.push_back(item);
    return out;
}
}  // namespace detail

template <>
struct OptionValue<bool> {
    static constexpr const char* kType = "BOOL";
    static void read(JsonFields& f, const std::string& key, bool& v, const Range&) { f.get(key, v); }
    static nlohmann::json write(bool v) { return v; }
    static bool parse(const std::string& t, const std::string& flag) {
        if (t == "true" || t == "1" || t == "on") return true;
        if (t == "false" || t == "0" || t == "off") return false;
        throw UsageError(flag + " '" + t + "' is not true or false");
    }
    static std::string show(bool v) { return v ? "true" : "false"; }
    static bool number(bool, double&) { return false; }
};

template <>
struct OptionValue<int> {
    static constexpr const char* kType = "INT";
    static void read(JsonFields& f, const std::string& key, int& v, const Range& r) { f.get(key, v, r.lo, r.hi); }
    static nlohmann::json write(int v) { return v; }
    static int parse(const std::string& t, const std::string& flag) {
        const long long v = detail::parseInteger(t, flag);
        if (v < INT32_MIN || v > INT32_MAX) throw UsageError(flag + " '" + t + "' is out of the integer range");
        return int(v);
    }
    static std::string show(int v) { return std::to_string(v); }
    static bool number(int v, double& d) { return d = v, true; }
};

template <>
struct OptionValue<uint64_t> {
    static constexpr const char* kType = "UINT";
    static void read(JsonFields& f, const std::string& key, uint64_t& v, const Range& r) { f.get(key, v, r.lo, r.hi); }
    static nlohmann::json write(uint64_t v) { return v; }
    static uint64_t parse(const std::string& t, const std::string& flag) {
        char* end = nullptr;
        errno = 0;
        const unsigned long long v = std::strtoull(t.c_str(), &end, 10);
        if (t.empty() || t[0] == '-' || *end != '\0' || errno == ERANGE)
            throw UsageError(flag + " '" + t + "' is not a non-negative integer");
        return uint64_t(v);
    }
    static std::string show(uint64_t v) { return std::to_string(v); }
    /// As a double for range checks (exact up to 2^53, which every bounded range here is within).
    static bool number(uint64_t v, double& d) { return d = double(v), true; }
};

template <>
struct OptionValue<double> {
    static constexpr const char* kType = "NUMBER";
    static void read(JsonFields& f, const std::string& key, double& v, const Range& r) { f.get(key, v, r.lo, r.hi); }
    static nlohmann::json write(double v) { return v; }
    static double parse(const std::string& t, const std::string& flag) { return detail::parseDouble(t, flag); }
    static std::string show(double v) { return detail::showNumber(v); }
    static bool number(double v, double& d) { return d = v, true; }
};

/// A float setting, read and checked as a double (the scene's number), stored as float.
template <>
struct OptionValue<float> {
    static constexpr const char* kType = "NUMBER";
    static void read(JsonFields& f, const std::string& key, float& v, const Range& r) {
        double d = v;
        f.get(key, d, r.lo, r.hi);
        v = float(d);
    }
    static nlohmann::json write(float v) { return v; }
    static float parse(const std::string& t, const std::string& flag) { return float(detail::parseDouble(t, flag)); }
    static std::string show(float v) { return detail::showNumber(v); }
    static bool number(float v, double& d) { return d = v, true; }
};

template <>
struct OptionValue<std::string> {
    static constexpr const char* kType = "TEXT";
    static void read(JsonFields& f, const std::string& key, std::string& v, const Range&) { f.get(key, v); }
    static nlohmann::json write(const std::string& v) { return v; }
    static std::string parse(const std::string& t, const std::string&) { return t; }
    static std::string show(const std::string& v) { return v; }
    static bool number(const std::string&, double&) { return false; }
};

/// An optional number: JSON null (or absent) leaves it unset.
template <class N>
struct OptionValue<std::optional<N>, std::enable_if_t<std::is_arithmetic_v<N>>> {
    static constexpr const char* kType = OptionValue<N>::kType;
    static void read(JsonFields& f, const std::string& key, std::optional<N>& v, const Range& r) {
        f.get(key, v, r.lo, r.hi);
    }
    static nlohmann::json write(const std::optional<N>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); }
    static std::optional<N> parse(const std::string& t, const std::string& flag) {
        return OptionValue<N>::parse(t, flag);
    }
    static std::string show(const std::optional<N>& v) { return v ? OptionValue<N>::show(*v) : "none"; }
    static bool number(const std::optional<N>& v, double& d) { return v ? (d = double(*v), true) : false; }
};

/// A list of integers (each in the range), "5,10,20" on the command line.
template <>
struct OptionValue<std::vector<int>> {
    static constexpr const char* kType = "INT,...";
    static void read(JsonFields& f, const std::string& key, std::vector<int>& v, const Range& r) {
        f.get(key, v, r.lo, r.hi);
    }
    static nlohmann::json write(const std::vector<int>& v) { return v; }
    static std::vector<int> parse(const std::string& t, const std::string& flag) {
        std::vector<int> out;
        for (const std::string& s : detail::splitList(t)) out.push_back(OptionValue<int>::parse(s, flag));
        if (out.empty()) throw UsageError(flag + " '" + t + "' is not a comma-separated list of integers");
        return out;
    }
    static std::string show(const std::vector<int>& v) {
        std::string s;
        for (int i : v) s += (s.empty() ? "" : ",") + std::to_string(i);
        return s;
    }
    static bool number(const std::vector<int>&, double&) { return false; }
};

/// A list of strings (file names): a JSON array of strings, "a,b" as text.
template <>
struct OptionValue<std::vector<std::string>> {
    static constexpr const char* kType = "FILE,...";
    static void read(JsonFields& f, const std::string& key, std::vector<std::string>& v, const Range&) {
        f.get(key, v);
    }
    static nlohmann::json write(const std::vector<std::string>& v) { return v; }
    static std::vector<std::string> parse(const std::string& t, const std::string&) { return detail::splitList(t); }
    static std::string show(const std::vector<std::string>& v) {
        std::string s;
        for (const std::string& i : v) s += (s.empty() ? "" : ",") + i;
        return s;
    }
    static bool number(const std::vector<std::string>&, double&) { return false; }
};

/// An optional fixed-size integer tuple (a box, a pixel): null when unset, "a,b,c,d" as text.
template <size_t N>
struct OptionValue<std::optional<std::array<int, N>>> {
    static constexpr const char* kType = N == 2 ? "X,Y" : "INT,...";
    static void read(JsonFields& f, const std::string& key, std::optional<std::array<int, N>>& v, const Range&) {
        f.get(key, v);
    }
    static nlohmann::json write(const std::optional<std::array<int, N>>& v) {
        return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
    }
    static std::optional<std::array<int, N>> parse(const std::string& t, const std::string& flag) {
        const std::vector<std::string> parts = detail::splitList(t);
        if (parts.size() != N)
            throw UsageError(flag + ": expected " + std::to_string(N) + " comma-separated integers, found '" + t + "'");
        std::array<int, N> a{};
        for (size_t i = 0; i < N; ++i) a[i] = OptionValue<int>::parse(parts[i], flag);
        return a;
    }
    static std::string show(const std::optional<std::array<int, N>>& v) {
        if (!v) return "none";
        std::string s;
        for (int i : *v) s += (s.empty() ? "" : ",") + std::to_string(i);
        return s;
    }
    static bool number(const std::optional<std::array<int, N>>&, double&) { return false; }
};

/// A point or direction in metres: an array of 3 numbers, "x,y,z" as text.
template <>
struct OptionValue<Vec3> {
    static constexpr const char* kType = "X,Y,Z";
    static void read(JsonFields& f, const std::string& key, Vec3& v, const Range&) {
        std::vector<double> n;
        f.getNumbers(key, n, 3);
        if (n.size() == 3) v = {n[0], n[1], n[2]};
    }
    static nlohmann::json write(const Vec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); }
    static Vec3 parse(const std::string& t, const std::string& flag) {
        const std::vector<std::string> p = detail::splitList(t);
        if (p.size() != 3) throw UsageError(flag + " '" + t + "' is not x,y,z");
        return {detail::parseDouble(p[0], flag), detail::parseDouble(p[1], flag), detail::parseDouble(p[2], flag)};
    }
    static std::string show(const Vec3& v) {
        return detail::showNumber(v.x) + "," + detail::showNumber(v.y) + "," + detail::showNumber(v.z);
    }
    static bool number(const Vec3&, double&) { return false; }
};

/// One scene key as the key reference (`tornadovdb keys`) documents it.
struct KeyDoc {
    std::string key;  ///< dotted path from the scene's root ("cache.voxel_size_m", "density.layers[].width")
    std::string type;  ///< what its value looks like (NUMBER, X,Y,Z, an enum's names, ...)
    nlohmann::json defaultValue;  ///< the built-in default
    std::string range;  ///< "[lo, hi]" for bounded numbers, "" otherwise
    std::string flag;  ///< command-line flag(s), "" when it has none
    std::string doc;
};

/// The table of one options struct T.
template <class T>
class OptionTable {
public:
    /// One setting (or a nested section), type-erased over its value type.
    struct Entry {
        std::string key;  ///< scene key (snake_case); "" for entries merged from another table
        std::string flag;  ///< command-line flag ("--voxel-size"), "" when it has none
        std::string doc;  ///< one line for --help and docs/keys.md
        Range range;  ///< for numbers (unbounded otherwise)
        const EnumNames* names = nullptr;  ///< for enums
        std::string type = "TEXT";  ///< what a flag's value looks like in --help
        bool isFlagOnly = false;  ///< a bool flag that takes no value (--png sets true)
        std::function<void(JsonFields&, T&)> read;
        std::function<void(nlohmann::json&, const T&)> write;  ///< adds its key(s) to an object
        std::function<void(const T&, const std::string& path, std::vector<std::string>&)> validate;
        std::function<void(T&, const std::string&)> parse;  ///< from text (a flag's value)
        std::function<std::string(const T&)> show;  ///< as text (a flag's default)
        /// Adds the key reference's rows of this entry (values of `o` as defaults) under `path`;
        /// a custom entry without one is documented as one key with its write() value.
        std::function<void(const T& o, const std::string& path, std::vector<KeyDoc>&)> describe;
        /// For sections: the flag-bearing entries of the nested table, wrapped to act on T.
        std::vector<Entry> flagEntries;
    };

    /// `name` is the dotted path that messages start with ("render", "cache.density").
    explicit OptionTable(std::string name = "") : name_(std::move(name)) {}

    /// A value of type M at `member`. `range` (numbers) is checked by read() and validate().
    template <class M>
    OptionTable& value(const std::string& key, M T::*member, const std::string& doc, Range range = {},
                       const std::string& flag = "") {
        return value<M>(
            key, [member](T& o) -> M& { return o.*member; }, doc, range, flag);
    }
    /// The same through an accessor (for values nested in T, or in T's other members).
    template <class M>
    OptionTable& value(const std::string& key, std::function<M&(T&)> at, const std::string& doc, Range range = {},
                       const std::string& flag = "") {
        using V = OptionValue<M>;
        Entry e;
        e.key = key;
        e.flag = flag;
        e.doc = doc;
        e.range = range;
        e.isFlagOnly = std::is_same_v<M, bool>;
        e.type = V::kType;
        e.read = [at, key, range](JsonFields& f, T& o) { V::read(f, key, at(o), range); };
        e.write = [at, key](nlohmann::json& j, const T& o) { j[key] = V::write(at(const_cast<T&>(o))); };
        e.validate = [at, key, range, flag](const T& o, const std::string& path, std::vector<std::string>& out) {
            double d = 0;
            if (!range.bounded() || !V::number(at(const_cast<T&>(o)), d) || range.contains(d)) return;
            out.push_back(join(path, key) + " " + detail::showNumber(d) + " is outside " + range.text() +
                          (flag.empty() ? "" : " (" + flag + ")"));
        };
        e.parse = [at, flag](T& o, const std::string& text) { at(o) = V::parse(text, flag); };
        e.show = [at](const T& o) { return V::show(at(const_cast<T&>(o))); };
        e.describe = [at, key, range, flag, doc](const T& o, const std::string& path, std::vector<KeyDoc>& out) {
            out.push_back({join(path, key), V::kType, V::write(at(const_cast<T&>(o))),
                           range.bounded() ? range.text() : "", flag, doc});
        };
        entries_.push_back(std::move(e));
        return *this;
    }
    /// An enum at `member`, spelled by `names`.
    template <class E>
    OptionTable& choice(const std::string& key, E T::*member, const EnumNames& names, const std::string& doc,
                        const std::string& flag = "") {
        return choice<E>(
            key, [member](T& o) -> E& { return o.*member; }, names, doc, flag);
    }
    template <class E>
    OptionTable& choice(const std::string& key, std::function<E&(T&)> at, const EnumNames& names,
                        const std::string& doc, const std::string& flag = "") {
        Entry e;
        e.key = key;
        e.flag = flag;
        e.doc = doc + " (" + names.list() + ")";
        e.names = &names;
        e.type = "NAME";
        const EnumNames* n = &names;
        e.read = [at, key, n](JsonFields& f, T& o) {
            const int i = f.getEnum(key, n->names());
            if (i >= 0) at(o) = E(i);
        };
        e.write = [at, key, n](nlohmann::json& j, const T& o) { j[key] = n->name(int(at(const_cast<T&>(o)))); };
        e.validate = [](const T&, const std::string&, std::vector<std::string>&) {};
        e.parse = [at, n, flag](T& o, const std::string& text) { at(o) = n->parse<E>(text, flag); };
        e.show = [at, n](const T& o) { return n->name(int(at(const_cast<T&>(o)))); };
        e.describe = [at, key, n, flag, doc = e.doc](const T& o, const std::string& path, std::vector<KeyDoc>& out) {
            out.push_back({join(path, key), n->list(), n->name(int(at(const_cast<T&>(o)))), "", flag, doc});
        };
        entries_.push_back(std::move(e));
        return *this;
    }
    /// A nested JSON object `key` holding `table`'s settings of the S at `member`. With
    /// `flagPrefix` ("deck") the nested flags are renamed (--octaves -> --deck-octaves, short
    /// names dropped), so a table used twice in one command keeps its flags apart.
    template <class S>
    OptionTable& section(const std::string& key, S T::*member, const OptionTable<S>& table,
                         const std::string& flagPrefix = "") {
        return section<S>(
            key, [member](T& o) -> S& { return o.*member; }, table, flagPrefix);
    }
    template <class S>
    OptionTable& section(const std::string& key, std::function<S&(T&)> at, const OptionTable<S>& table,
                         const std::string& flagPrefix = "") {
        Entry e;
        e.key = key;
        e.doc = table.name();
        const OptionTable<S>* t = &table;
        e.read = [at, key, t](JsonFields& f, T& o) { t->read(f.object(key), at(o)); };
        e.write = [at, key, t](nlohmann::json& j, const T& o) { j[key] = t->toJson(at(const_cast<T&>(o))); };
        e.validate = [at, key, t](const T& o, const std::string& path, std::vector<std::string>& out) {
            t->validateInto(at(const_cast<T&>(o)), join(path, key), out);
        };
        e.describe = [at, key, t, flagPrefix](const T& o, const std::string& path, std::vector<KeyDoc>& out) {
            const size_t first = out.size();
            t->describeInto(at(const_cast<T&>(o)), join(path, key), out);
            if (!flagPrefix.empty())  // the flags as this owner's commands spell them
                for (size_t i = first; i < out.size(); ++i)
                    if (!out[i].flag.empty()) out[i].flag = prefixedFlag(out[i].flag, flagPrefix);
        };
        for (const auto& sub : table.flagEntries()) {
            e.flagEntries.push_back(wrap<S>(at, sub));
            e.flagEntries.back().key = join(key, sub.key);  // the dotted path from this table ("fbm.octaves")
            if (!flagPrefix.empty()) e.flagEntries.back().flag = prefixedFlag(sub.flag, flagPrefix);
        }
        entries_.push_back(std::move(e));
        return *this;
    }
    /// "--a,-b" with prefix "p" -> "--p-a".
    static std::string prefixedFlag(const std::string& flags, const std::string& prefix) {
        std::string out;
        size_t start = 0;
        while (start <= flags.size()) {
            const size_t comma = std::min(flags.find(',', start), flags.size());
            const std::string name = flags.substr(start, comma - start);
            if (name.rfind("--", 0) == 0) out += (out.empty() ? "" : ",") + ("--" + prefix + "-" + name.substr(2));
            start = comma + 1;
        }
        return out;
    }
    /// `table`'s settings of the S at `at`, at this level (its keys join this object).
    template <class S>
    OptionTable& merge(std::function<S&(T&)> at, const OptionTable<S>& table) {
        for (const auto& sub : table.entries()) entries_.push_back(wrap<S>(at, sub));
        return *this;
    }
    /// A hand-written entry (arrays of objects, custom parsers): `read` and `write` required.
    OptionTable& custom(Entry e) {
        if (!e.validate) e.validate = [](const T&, const std::string&, std::vector<std::string>&) {};
        if (!e.describe && !e.key.empty())
            e.describe = [key = e.key, doc = e.doc, write = e.write](const T& o, const std::string& path,
                                                                    std::vector<KeyDoc>& out) {
                nlohmann::json j = nlohmann::json::object();
                write(j, o);
                out.push_back({join(path, key), "JSON", j.value(key, nlohmann::json()), "", "", doc});
            };
        entries_.push_back(std::move(e));
        return *this;
    }
    /// The last entry's range applies to reading only: a cross-field check reports its values
    /// (width and height, checked together with the memory they need).
    OptionTable& rangeCheckedElsewhere() {
        Entry& e = entries_.back();
        e.validate = [](const T&, const std::string&, std::vector<std::string>&) {};
        return *this;
    }
    /// The last entry (a text one that holds numbers: a frame spec, a shot number) also reads a
    /// JSON integer as its digits and an array of integers as the list "a,b,c": the forms
    /// `--set shape.shot=2` and `--set footage.frames=[1,40]` give, as a scene writes them too.
    OptionTable& textFromNumbers() {
        Entry& e = entries_.back();
        e.read = [read = e.read, parse = e.parse, key = e.key](JsonFields& f, T& o) {
            const nlohmann::json* v = f.has(key) ? f.raw(key) : nullptr;
            std::string text;
            if (v && v->is_number_integer()) {
                text = v->dump();
            } else if (v && v->is_array() && !v->empty() &&
                       std::all_of(v->begin(), v->end(), [](const nlohmann::json& x) { return x.is_number_integer(); })) {
                for (const nlohmann::json& x : *v) text += (text.empty() ? "" : ",") + x.dump();
            } else {
                return read(f, o);
            }
            try {
                parse(o, text);
            } catch (const UsageError& ex) {
                f.error(key, ex.what());
            }
        };
        return *this;
    }
    /// A cross-field check of the struct (e.g. position != look-at): returns problems.
    OptionTable& check(std::function<void(const T&, const std::string& path, std::vector<std::string>&)> c) {
        checks_.push_back(std::move(c));
        return *this;
    }

    /// Reads every entry from the object `f`, then reports unknown keys.
    void read(JsonFields f, T& o) const {
        for (const Entry& e : entries_) e.read(f, o);
        f.finish();
    }
    nlohmann::json toJson(const T& o) const {
        nlohmann::json j = nlohmann::json::object();
        for (const Entry& e : entries_) e.write(j, o);
        return j;
    }
    /// Every value outside its range and every cross-field problem, each naming the setting
    /// (dotted path under `path`, or this table's name) and, where it has one, its flag:
    /// "render.samples 0 is outside [1, 65536] (--spp)".
    std::vector<std::string> validate(const T& o, const std::string& path) const {
        std::vector<std::string> out;
        validateInto(o, path, out);
        return out;
    }
    std::vector<std::string> validate(const T& o) const { return validate(o, name_); }
    void validateInto(const T& o, const std::string& path, std::vector<std::string>& out) const {
        for (const Entry& e : entries_) e.validate(o, path, out);
        for (const auto& c : checks_) c(o, path, out);
    }
    /// The key reference's rows of every entry, nested sections included, with `o`'s values as
    /// the defaults, under `path` (this table's name when omitted).
    std::vector<KeyDoc> describe(const T& o, const std::string& path) const {
        std::vector<KeyDoc> out;
        describeInto(o, path, out);
        return out;
    }
    void describeInto(const T& o, const std::string& path, std::vector<KeyDoc>& out) const {
        for (const Entry& e : entries_)
            if (e.describe) e.describe(o, path, out);
    }
    const std::vector<Entry>& entries() const { return entries_; }
    /// Every entry with a flag, nested sections included (wrapped to act on T, their key the
    /// dotted path from this table: "fbm.octaves"), in table order.
    std::vector<Entry> flagEntries() const {
        std::vector<Entry> out;
        for (const Entry& e : entries_) {
            if (!e.flag.empty()) out.push_back(e);
            for (const Entry& s : e.flagEntries) out.push_back(s);
        }
        return out;
    }
    const std::string& name() const { return name_; }

    /// "path.key", or whichever of the two is not empty.
    static std::string join(const std::string& path, const std::string& key) {
        return path.empty() ? key : key.empty() ? path : path + "." + key;
    }

private:
    template <class S>
    static Entry wrap(std::function<S&(T&)> at, const typename OptionTable<S>::Entry& sub) {
        Entry e;
        e.key = sub.key;
        e.flag = sub.flag;
        e.doc = sub.doc;
        e.range = sub.range;
        e.names = sub.names;
        e.type = sub.type;
        e.isFlagOnly = sub.isFlagOnly;
        e.read = [at, f = sub.read](JsonFields& j, T& o) { f(j, at(o)); };
        e.write = [at, f = sub.write](nlohmann::json& j, const T& o) { f(j, at(const_cast<T&>(o))); };
        e.validate = [at, f = sub.validate](const T& o, const std::string& path, std::vector<std::string>& out) {
            f(at(const_cast<T&>(o)), path, out);
        };
        if (sub.parse) e.parse = [at, f = sub.parse](T& o, const std::string& text) { f(at(o), text); };
        if (sub.show) e.show = [at, f = sub.show](const T& o) { return f(at(const_cast<T&>(o))); };
        if (sub.describe)
            e.describe = [at, f = sub.describe](const T& o, const std::string& path, std::vector<KeyDoc>& out) {
                f(at(const_cast<T&>(o)), path, out);
            };
        for (const auto& s : sub.flagEntries) e.flagEntries.push_back(wrap<S>(at, s));
        return e;
    }

    std::string name_;
    std::vector<Entry> entries_;
    std::vector<std::function<void(const T&, const std::string&, std::vector<std::string>&)>> checks_;
};

}  // namespace tornado
