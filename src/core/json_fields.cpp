#include "tornado/core/json_fields.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "tornado/core/error.h"

namespace tornado {

using nlohmann::json;

void JsonDiagnostics::error(const std::string& path, const std::string& message) {
    errors_.push_back(path + ": " + message);
}

void JsonDiagnostics::throwIfErrors() const {
    if (errors_.empty()) return;
    std::ostringstream os;
    os << file_ << ": " << errors_.size() << (errors_.size() == 1 ? " problem" : " problems");
    for (const auto& e : errors_) os << "\n  " << e;
    throw InputError(os.str());
}

JsonFields::JsonFields(const json* object, std::string path, JsonDiagnostics& diag)
    : obj_(object), path_(std::move(path)), diag_(diag) {
    if (obj_ && !obj_->is_object()) {
        diag_.error(path_, "expected an object, found " + obj_->dump());
        obj_ = nullptr;
    }
}

bool JsonFields::has(const std::string& key) const { return obj_ && obj_->contains(key); }

void JsonFields::markKnown(const std::string& key) { known_.push_back(key); }

const json* JsonFields::value(const std::string& key) {
    markKnown(key);
    if (!obj_) return nullptr;
    auto it = obj_->find(key);
    return it == obj_->end() ? nullptr : &*it;
}

void JsonFields::typeError(const std::string& key, const char* expected) {
    diag_.error(path_ + "." + key, std::string("expected ") + expected + ", found " + obj_->at(key).dump());
}

namespace {
// Whole numbers in full ("2147483647", not "2.14748e+09"), as Range::text (core/option_table.h).
std::string boundText(double v) {
    if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 1e15) return std::to_string((long long)v);
    std::ostringstream os;
    os << v;
    return os.str();
}
std::string rangeText(double lo, double hi) { return "a number in [" + boundText(lo) + ", " + boundText(hi) + "]"; }
}  // namespace

void JsonFields::get(const std::string& key, bool& out) {
    const json* v = value(key);
    if (!v) return;
    if (!v->is_boolean()) return typeError(key, "true or false");
    out = v->get<bool>();
}

void JsonFields::get(const std::string& key, int& out, double lo, double hi) {
    const json* v = value(key);
    if (!v) return;
    if (!v->is_number_integer()) return typeError(key, "an integer");
    const double d = v->get<double>();
    if (d < lo || d > hi) return diag_.error(path_ + "." + key, "expected " + rangeText(lo, hi) + ", found " + v->dump());
    out = v->get<int>();
}

void JsonFields::get(const std::string& key, uint64_t& out, double lo, double hi) {
    const json* v = value(key);
    if (!v) return;
    if (!v->is_number_unsigned() && !(v->is_number_integer() && v->get<int64_t>() >= 0))
        return typeError(key, "a non-negative integer");
    const double d = double(v->get<uint64_t>());
    if (d < lo || d > hi)
        return diag_.error(path_ + "." + key, "expected an integer in [" + boundText(lo) + ", " + boundText(hi) +
                                                  "], found " + v->dump());
    out = v->get<uint64_t>();
}

void JsonFields::get(const std::string& key, double& out, double lo, double hi) {
    const json* v = value(key);
    if (!v) return;
    if (!v->is_number()) return typeError(key, "a number");
    const double d = v->get<double>();
    if (!std::isfinite(d) || d < lo || d > hi)
        return diag_.error(path_ + "." + key, "expected " + rangeText(lo, hi) + ", found " + v->dump());
    out = d;
}

void JsonFields::get(const std::string& key, std::string& out) {
    const json* v = value(key);
    if (!v) return;
    if (!v->is_string()) return typeError(key, "a string");
    out = v->get<std::string>();
}

void JsonFields::get(const std::string& key, std::optional<double>& out, double lo, double hi) {
    if (!has(key)) return markKnown(key);
    if (obj_->at(key).is_null()) { markKnown(key); out.reset(); return; }
    double d = out.value_or(0);
    const size_t before = diag_.errors().size();
    get(key, d, lo, hi);
    if (diag_.errors().size() == before) out = d;
}

void JsonFields::get(const std::string& key, std::optional<int>& out, double lo, double hi) {
    if (!has(key)) return markKnown(key);
    if (obj_->at(key).is_null()) { markKnown(key); out.reset(); return; }
    int d = out.value_or(0);
    const size_t before = diag_.errors().size();
    get(key, d, lo, hi);
    if (diag_.errors().size() == before) out = d;
}

void JsonFields::get(const std::string& key, std::vector<int>& out, double lo, double hi) {
    const json* v = value(key);
    if (!v) return;
    if (!v->is_array()) return typeError(key, "an array of integers");
    std::vector<int> r;
    for (size_t i = 0; i < v->size(); ++i) {
        const json& e = (*v)[i];
        if (!e.is_number_integer() || e.get<double>() < lo || e.get<double>() > hi) {
            diag_.error(path_ + "." + key + "[" + std::to_string(i) + "]",
                        "expected an integer in [" + std::to_string(int64_t(lo)) + ", " + std::to_string(int64_t(hi)) +
                            "], found " + e.dump());
            return;
        }
        r.push_back(e.get<int>());
    }
    out = r;
}

void JsonFields::get(const std::string& key, std::vector<std::string>& out) {
    const json* v = value(key);
    if (!v) return;
    if (!v->is_array()) return typeError(key, "an array of strings");
    std::vector<std::string> r;
    for (const json& e : *v) {
        if (!e.is_string()) return typeError(key, "an array of strings");
        r.push_back(e.get<std::string>());
    }
    out = r;
}

void JsonFields::getNumbers(const std::string& key, std::vector<double>& out, size_t n) {
    const json* v = value(key);
    if (!v) return;
    const std::string expected = "an array of " + std::to_string(n) + " numbers";
    if (!v->is_array() || v->size() != n) return typeError(key, expected.c_str());
    std::vector<double> r;
    for (const json& e : *v) {
        if (!e.is_number() || !std::isfinite(e.get<double>())) return typeError(key, expected.c_str());
        r.push_back(e.get<double>());
    }
    out = r;
}

int JsonFields::getEnum(const std::string& key, const std::vector<std::string>& choices) {
    const json* v = value(key);
    if (!v) return -1;
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "" : ", ") + ("\"" + c + "\"");
    if (!v->is_string()) {
        diag_.error(path_ + "." + key, "expected one of " + list + ", found " + v->dump());
        return -1;
    }
    const std::string s = v->get<std::string>();
    for (size_t i = 0; i < choices.size(); ++i)
        if (choices[i] == s) return int(i);
    const std::string near = closestMatch(s, choices);
    diag_.error(path_ + "." + key, "expected one of " + list + ", found \"" + s + "\"" +
                                       (near.empty() ? "" : " (did you mean \"" + near + "\"?)"));
    return -1;
}

JsonFields JsonFields::object(const std::string& key) {
    const json* v = value(key);
    return JsonFields(v, path_ + "." + key, diag_);
}

JsonFields JsonFields::element(const std::string& key, size_t i) {
    const json* v = value(key);
    return JsonFields(v && v->is_array() && i < v->size() ? &(*v)[i] : nullptr,
                      path_ + "." + key + "[" + std::to_string(i) + "]", diag_);
}

void JsonFields::finish() {
    if (!obj_) return;
    for (auto it = obj_->begin(); it != obj_->end(); ++it) {
        if (std::find(known_.begin(), known_.end(), it.key()) != known_.end()) continue;
        std::string near = closestMatch(it.key(), known_);
        // Not at this level: a key of a nested section, or of another ("density.octaves" is
        // "density.fbm.octaves"), named by its whole path as --set takes it.
        if (near.empty()) {
            near = closestPath(path_ + "." + it.key(), diag_.knownPaths());
            if (near.rfind("$.", 0) == 0) near = near.substr(2);
        }
        diag_.error(path_ + "." + it.key(),
                    "unknown key" + (near.empty() ? std::string() : " (did you mean \"" + near + "\"?)"));
    }
}

int editDistance(const std::string& a, const std::string& b) {
    std::vector<int> prev(b.size() + 1), cur(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) prev[j] = int(j);
    for (size_t i = 1; i <= a.size(); ++i) {
        cur[0] = int(i);
        for (size_t j = 1; j <= b.size(); ++j)
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

std::string closestMatch(const std::string& word, const std::vector<std::string>& candidates) {
    std::string best;
    int bestD = 1 << 30;
    for (const auto& c : candidates) {
        const int d = editDistance(word, c);
        if (d < bestD) { bestD = d; best = c; }
    }
    // Accept up to a third of the word's length in edits (at least 2), as vdb_tool does roughly.
    return bestD <= std::max<int>(2, int(word.size()) / 3) ? best : std::string();
}

std::string closestPath(const std::string& path, const std::vector<std::string>& known) {
    const auto lastOf = [](const std::string& p) { return p.substr(p.rfind('.') + 1); };
    const std::string key = lastOf(path);
    const std::string parent = path.substr(0, path.rfind('.'));
    const std::string section = path.substr(0, path.find('.', 2));  // "$.density"
    // A key of its own name or close to it: under the same parent, then the same section, then anywhere.
    std::vector<std::string> lasts;
    for (const std::string& k : known) lasts.push_back(lastOf(k));
    const std::string nearKey = closestMatch(key, lasts);
    if (!nearKey.empty()) {
        for (const std::string& scope : {parent + ".", section + ".", std::string("$.")}) {
            std::string best;
            for (const std::string& k : known)
                if (k != path && lastOf(k) == nearKey && k.rfind(scope, 0) == 0 && (best.empty() || k.size() < best.size()))
                    best = k;
            if (!best.empty()) return best;
        }
    }
    return closestMatch(path, known);
}

std::vector<std::string> keyPaths(const json& j, const std::string& root) {
    std::vector<std::string> out;
    if (!j.is_object()) return out;
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string p = root + "." + it.key();
        out.push_back(p);
        for (std::string& sub : keyPaths(*it, p)) out.push_back(std::move(sub));
    }
    return out;
}

}  // namespace tornado
