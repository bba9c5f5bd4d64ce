// The key reference: every key a scene resolves to is documented, and docs/keys.md is current.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/scene/scene.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {

const fs::path kSourceDir = fs::path(TORNADO_TEST_DATA_DIR).parent_path().parent_path();

/// The leaf paths of a resolved scene: objects recurse, arrays of objects recurse as "key[]",
/// any other value (numbers, strings, lists of numbers, empty arrays) is a leaf.
void leaves(const nlohmann::json& j, const std::string& path, std::set<std::string>& out) {
    if (j.is_object()) {
        for (const auto& [k, v] : j.items()) leaves(v, path.empty() ? k : path + "." + k, out);
        return;
    }
    if (j.is_array() && !j.empty() && j.front().is_object()) {
        out.insert(path);
        for (const auto& e : j) leaves(e, path + "[]", out);
        return;
    }
    out.insert(path);
}

std::set<std::string> documentedKeys() {
    std::set<std::string> keys;
    for (const KeyDoc& k : sceneKeyDocs()) keys.insert(k.key);
    return keys;
}

}  // namespace

TEST(KeyReference, EveryResolvedKeyOfTheBundledScenesIsDocumented) {
    const std::set<std::string> docs = documentedKeys();
    for (const char* name : {"default.json", "cone_static.json", "motion_path.json", "render_vdb.json"}) {
        const Scene s = loadScene((kSourceDir / "scenes" / name).string());
        std::set<std::string> found;
        leaves(s.toJson(), "", found);
        EXPECT_GT(found.size(), 150u) << name;
        for (const std::string& leaf : found)
            EXPECT_TRUE(docs.count(leaf))
                << name << ": " << leaf << " is in scene.resolved.json but not in the key reference";
    }
}

TEST(KeyReference, EveryKeyHasADocATypeAndNoDuplicate) {
    std::set<std::string> seen;
    for (const KeyDoc& k : sceneKeyDocs()) {
        EXPECT_FALSE(k.doc.empty()) << k.key;
        EXPECT_FALSE(k.type.empty()) << k.key;
        EXPECT_TRUE(seen.insert(k.key).second) << k.key << " is listed twice";
    }
    EXPECT_GT(seen.size(), 200u);
}

TEST(KeyReference, KnownKeysCarryTheirDefaultRangeUnitAndFlag) {
    const auto find = [](const std::string& key) {
        for (const KeyDoc& k : sceneKeyDocs())
            if (k.key == key) return k;
        ADD_FAILURE() << key << " not in the reference";
        return KeyDoc{};
    };
    const KeyDoc spp = find("render.samples");
    EXPECT_EQ(spp.flag, "--spp");
    EXPECT_EQ(spp.range.substr(0, 4), "[1, ");
    const Scene defaults;
    EXPECT_EQ(spp.defaultValue, nlohmann::json(defaults.render.samples));
    EXPECT_EQ(keyUnit(find("cache.voxel_size_m")), "m");
    EXPECT_EQ(keyUnit(find("camera.fov_deg")), "degrees");
    EXPECT_EQ(keyUnit(find("camera.film_width_mm")), "mm");
    EXPECT_NE(find("wind.model").type.find("burgers_rott"), std::string::npos);
    EXPECT_FALSE(find("density.layers[].thickness_radii").doc.empty());
    EXPECT_EQ(find("density.fbm.octaves").flag, "--octaves");
    EXPECT_EQ(find("deck.fbm.octaves").flag, "--deck-octaves");  // a section's prefixed flags
}

TEST(KeyReference, DocsKeysMdIsTheGeneratedReference) {
    const fs::path file = kSourceDir / "docs" / "keys.md";
    ASSERT_TRUE(fs::exists(file)) << file;
    EXPECT_TRUE(readTextFile(file.string()) == sceneKeysMarkdown())
        << "docs/keys.md is stale: regenerate it with `build/tornadovdb keys --markdown > docs/keys.md`";
}
