// The volume-layer registry: a layer registered in one file (haze_layer.cpp, this binary's only)
// becomes scene keys and flags, and `run` bakes, renders and previews it with no change elsewhere.
#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "../common/scratch_dir.h"
#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/image_io.h"
#include "tornado/fields/cloud_deck.h"
#include "tornado/fields/volume_layer.h"
#include "tornado/pipeline/pipeline.h"
#include "tornado/scene/scene.h"

namespace fs = std::filesystem;
using namespace tornado;

namespace {

std::vector<std::string> layerNames() {
    std::vector<std::string> n;
    for (const VolumeLayer* l : volumeLayers()) n.push_back(l->name());
    return n;
}

std::string problemsOf(const std::string& text) {
    try {
        parseScene(text, "/s/x.json");
    } catch (const InputError& e) {
        return e.what();
    }
    return "";
}

/// Mean |a - b| over the RGB of two images of one size.
double meanDifference(const ImageF& a, const ImageF& b) {
    EXPECT_EQ(a.width(), b.width());
    EXPECT_EQ(a.height(), b.height());
    double d = 0;
    const size_t n = size_t(a.width()) * size_t(a.height()) * size_t(a.channels());
    for (size_t i = 0; i < n; ++i) d += std::fabs(a.data()[i] - b.data()[i]);
    return d / double(n);
}

}  // namespace

TEST(VolumeLayers, TheRegistryListsTheBuiltInLayersThenTheRegisteredOnes) {
    EXPECT_EQ(layerNames(), (std::vector<std::string>{"deck", "dust", "haze"}));
    EXPECT_EQ(findVolumeLayer("haze")->filePattern(), "haze.####.vdb");
    EXPECT_EQ(findVolumeLayer("tornado"), nullptr);
    // The registry has been read: a late registration is refused, naming the layer.
    struct Late final : VolumeLayerOf<DeckParams> {
        std::string name() const override { return "late"; }
        std::string what() const override { return "late"; }
        const OptionTable<DeckParams>& paramsTable() const override { return deckTable(); }
        std::unique_ptr<DensitySource> makeSource(const SourceContext&) const override { return nullptr; }
    };
    try {
        registerVolumeLayer(std::make_unique<Late>());
        FAIL() << "a registration after the registry was read is accepted";
    } catch (const InternalError& e) {
        EXPECT_NE(std::string(e.what()).find("'late'"), std::string::npos) << e.what();
    }
}

TEST(VolumeLayers, ALayersSettingsAreASceneSectionWithRangesShareByCacheAndPreview) {
    const std::string bad = problemsOf(R"({"version": 1, "footage": {"path": "a.mp4"}, "haze": {"density": 20}})");
    EXPECT_NE(bad.find("haze.density"), std::string::npos) << bad;
    EXPECT_NE(bad.find("[0, 10]"), std::string::npos) << bad;
    const std::string unknown = problemsOf(R"({"version": 1, "footage": {"path": "a.mp4"}, "haze": {"radius": 5}})");
    EXPECT_NE(unknown.find("radius_m"), std::string::npos) << "did you mean: " << unknown;

    const Scene s = parseScene(R"({"version": 1, "footage": {"path": "a.mp4"}, "haze": {"radius_m": 55}})", "/s/x.json");
    const VolumeLayer& haze = *findVolumeLayer("haze");
    EXPECT_EQ(s.toJson()["haze"]["radius_m"], 55);
    EXPECT_EQ(haze.table().toJson(s.cache.layers)["radius_m"], 55);
    EXPECT_EQ(haze.table().toJson(s.preview.layers)["radius_m"], 55) << "the preview draws the cache's layer";
    // The key reference documents it, with its flag.
    bool documented = false;
    for (const KeyDoc& k : sceneKeyDocs())
        if (k.key == "haze.density") documented = k.flag == "--haze-density" && k.range == "[0, 10]";
    EXPECT_TRUE(documented);
    // Its stamp: the cache's and the preview's outputs depend on it.
    const auto cacheSections = sceneSectionsOf("cache"), previewSections = sceneSectionsOf("preview");
    EXPECT_NE(std::find(cacheSections.begin(), cacheSections.end(), "haze"), cacheSections.end());
    EXPECT_NE(std::find(previewSections.begin(), previewSections.end(), "haze"), previewSections.end());
}

// `run` on a small synthetic scene with and without the layer: its VDB sequence is baked beside
// the funnel's, with its name and plate gain recorded; the render takes it (the summary's layer
// patterns) and the preview draws it, both changing where the haze lies.
TEST(VolumeLayers, ARegisteredLayerIsBakedRenderedAndPreviewedByRun) {
    openvdb::initialize();
    test::ScratchDir dir("tornado_layer_test");
    const auto runWith = [&](bool haze) {
        const std::string out = dir.path() + (haze ? "/with" : "/without");
        const std::string text = R"({"version": 1, "name": "layers", "output": ")" + out + R"(",
            "footage": {"synthetic": {"width": 160, "height": 120, "frames": 3, "seed": 5}},
            "cache": {"voxel_size_m": 4},
            "deck": {"enabled": false},
            "dust": {"enabled": false},
            "haze": {"enabled": )" + (haze ? "true" : "false") + R"(, "density": 1},
            "render": {"width": 160, "height": 120, "samples": 1, "debris": {"count": 0}},
            "preview": {"width": 160, "height": 120},
            "compare": {"enabled": false}})";
        RunOptions ro;
        ro.frames = "1";
        return runScene(parseScene(text, dir.path() + "/scene.json"), ro);
    };
    const RunSummary with = runWith(true), without = runWith(false);

    ASSERT_EQ(with.layerPatterns.size(), 1u);
    EXPECT_EQ(with.layerPatterns[0].first, "haze");
    EXPECT_TRUE(without.layerPatterns.empty());
    const std::string vdb = render::expandFramePattern(with.layerPatterns[0].second, 1);
    ASSERT_TRUE(fs::exists(vdb)) << vdb;
    EXPECT_FALSE(fs::exists(fs::path(without.cacheDir) / "haze.0001.vdb"));
    openvdb::io::File file(vdb);
    file.open();
    const openvdb::MetaMap::Ptr meta = file.getMetadata();
    EXPECT_EQ(meta->metaValue<std::string>("volume"), "haze");
    EXPECT_EQ(meta->metaValue<std::string>("plate_gain"), "funnel");
    const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("density"));
    file.close();
    ASSERT_TRUE(grid);
    EXPECT_GT(grid->activeVoxelCount(), 1000u);
    EXPECT_NEAR(grid->transform().voxelSize()[0], 4.0, 1e-9) << "the layer's own voxel";

    const double render = meanDifference(readImageRGB(render::expandFramePattern(with.renderPattern, 1)),
                                         readImageRGB(render::expandFramePattern(without.renderPattern, 1)));
    const double preview = meanDifference(readImageRGB(render::expandFramePattern(with.previewPattern, 1)),
                                          readImageRGB(render::expandFramePattern(without.previewPattern, 1)));
    EXPECT_GT(render, 1e-3) << "the render shows the layer";
    EXPECT_GT(preview, 1e-3) << "the preview draws the layer";
}
