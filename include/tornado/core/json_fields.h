#pragma once
/// \file json_fields.h
/// Reading a JSON object into option structs while collecting every problem at once: each
/// message names the JSON path, the value found and the value expected; unknown keys are errors
/// with a "did you mean" suggestion (Mitsuba, vdb_tool).

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tornado {

/// Collected problems of one document.
class JsonDiagnostics {
public:
    explicit JsonDiagnostics(std::string file) : file_(std::move(file)) {}
    void error(const std::string& path, const std::string& message);
    bool ok() const { return errors_.empty(); }
    const std::vector<std::string>& errors() const { return errors_; }
    const std::string& file() const { return file_; }
    /// Throws InputError listing every problem (no-op when there are none).
    void throwIfErrors() const;
    /// Every key path the document may hold ("$.density.fbm.octaves"): an unknown key with no
    /// close name at its own level is matched against them (JsonFields::finish).
    void setKnownPaths(std::vector<std::string> paths) { knownPaths_ = std::move(paths); }
    const std::vector<std::string>& knownPaths() const { return knownPaths_; }

private:
    std::string file_;
    std::vector<std::string> errors_;
    std::vector<std::string> knownPaths_;
};

/// One JSON object at a path. Getters leave the target untouched when the key is absent, record
/// a diagnostic (and leave it untouched) when the value has the wrong type or range, and mark
/// the key as known. `finish()` reports the keys nobody asked for.
class JsonFields {
public:
    JsonFields(const nlohmann::json* object, std::string path, JsonDiagnostics& diag);
    ~JsonFields() = default;

    bool has(const std::string& key) const;
    /// True when the key is present with the value null (an optional left unset).
    bool isNull(const std::string& key) const { return has(key) && obj_->at(key).is_null(); }
    const std::string& path() const { return path_; }

    void get(const std::string& key, bool& out);
    void get(const std::string& key, int& out, double lo = -1e18, double hi = 1e18);
    void get(const std::string& key, uint64_t& out, double lo = 0, double hi = 1.8446744073709552e19);
    void get(const std::string& key, double& out, double lo = -1e300, double hi = 1e300);
    void get(const std::string& key, std::string& out);
    void get(const std::string& key, std::optional<double>& out, double lo = -1e300, double hi = 1e300);
    void get(const std::string& key, std::optional<int>& out, double lo = -1e18, double hi = 1e18);
    void get(const std::string& key, std::vector<int>& out, double lo = -1e18, double hi = 1e18);
    void get(const std::string& key, std::vector<std::string>& out);
    template <size_t N>
    void get(const std::string& key, std::optional<std::array<int, N>>& out) {
        std::vector<int> v;
        if (!has(key) || isNull(key)) { markKnown(key); return; }
        const size_t before = diag_.errors().size();
        get(key, v);
        if (diag_.errors().size() != before) return;
        if (v.size() != N) {
            diag_.error(path_ + "." + key, "expected an array of " + std::to_string(N) + " integers");
            return;
        }
        std::array<int, N> a{};
        for (size_t i = 0; i < N; ++i) a[i] = v[i];
        out = a;
    }
    /// Reads an array of exactly `n` finite numbers (e.g. a position or a colour).
    void getNumbers(const std::string& key, std::vector<double>& out, size_t n);
    /// Reads a string that must be one of `choices`; returns its index or -1 when absent/bad.
    int getEnum(const std::string& key, const std::vector<std::string>& choices);
    /// A nested object (absent: an empty object, so defaults apply).
    JsonFields object(const std::string& key);
    /// Element i of the array at `key` (which the caller checked), as an object.
    JsonFields element(const std::string& key, size_t i);
    /// The raw value at `key` (marked known), or null when absent: for hand-written readers.
    const nlohmann::json* raw(const std::string& key) { return value(key); }
    /// This object itself (null when absent or not an object), for readers that parse it whole.
    const nlohmann::json* self() const { return obj_; }
    /// Marks every key of the object as known (a reader that parses it whole reports its own).
    void markAllKnown() {
        if (obj_)
            for (auto it = obj_->begin(); it != obj_->end(); ++it) known_.push_back(it.key());
    }
    /// Records a problem with the object itself.
    void errorHere(const std::string& message) { diag_.error(path_, message); }
    /// Records a problem with the value at `key`.
    void error(const std::string& key, const std::string& message) { diag_.error(path_ + "." + key, message); }
    /// Marks a key as known without reading it (read elsewhere).
    void markKnown(const std::string& key);
    /// Records unknown keys (with suggestions). Call once all getters ran.
    void finish();

private:
    const nlohmann::json* value(const std::string& key);
    void typeError(const std::string& key, const char* expected);
    const nlohmann::json* obj_;
    std::string path_;
    JsonDiagnostics& diag_;
    std::vector<std::string> known_;
};

/// Levenshtein distance, for suggestions.
int editDistance(const std::string& a, const std::string& b);
/// The closest of `candidates` to `word`, or "" when none is reasonably close.
std::string closestMatch(const std::string& word, const std::vector<std::string>& candidates);
/// The known key path nearest to the unknown `path` ("$.density.octaves"): one ending in the same
/// key (or one close to it) under the same section, the shortest first ("$.density.fbm.octaves"),
/// else any path that ends so, else the closest whole path; "" when none is close.
std::string closestPath(const std::string& path, const std::vector<std::string>& known);
/// Every path of the objects in `j` under `root` ("$.a", "$.a.b", ...; arrays are leaves).
std::vector<std::string> keyPaths(const nlohmann::json& j, const std::string& root = "$");

}  // namespace tornado
