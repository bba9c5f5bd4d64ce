// fitClip's plate analysis: look.json from the frames of its one decoding pass is the text the
// plate analysis gives over the same frames read again (as run's segment stage wrote it before),
// and the clip is decoded once.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "../common/scratch_dir.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/fit/fit_clip.h"
#include "tornado/footage/footage.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/synth/synth_clip.h"

using namespace tornado;
namespace fs = std::filesystem;

TEST(FitClip, PlateSampleIndicesAreAnalysePlatesEvenlySpacedFrames) {
    EXPECT_EQ(plateSampleIndices(28, 5), (std::vector<size_t>{0, 7, 14, 20, 27}));
    EXPECT_EQ(plateSampleIndices(3, 12), (std::vector<size_t>{0, 1, 2}));
    EXPECT_EQ(plateSampleIndices(1, 12), (std::vector<size_t>{0}));
    EXPECT_EQ(plateSampleIndices(40, 1), (std::vector<size_t>{0}));
    EXPECT_EQ(plateSampleIndices(373, 12).back(), 372u);
}

// Two ways through segmentation: (a) the whole selection waits for the calibration (the default
// hold), the movie and params.png drawn beside; (b) a hold of 10 frames, so some sampled frames
// are kept while they wait and the others as they are segmented, over a selection that does not
// start at frame 1, with 5 sampled frames and no pictures.
TEST(FitClip, LookJsonFromTheOnePassEqualsThePlateAnalysisOfTheSameFrames) {
    test::ScratchDir dir("tornadovdb_fit_clip_look");
    SynthOptions so;  // the default clip's look (480x360, H.264), fewer frames
    so.frames = 30;
    const SynthOutputs synth = writeSynthClip((fs::path(dir.path()) / "synth").string(), so);
    struct Case {
        const char* name;
        std::string frames;
        int sampleFrames;
        size_t holdFrames;  // 0 = the default hold
        bool pictures;
    };
    for (const Case& c : {Case{"default", "all", 12, 0, true}, Case{"hold10", "2-29", 5, 10, false}}) {
        SCOPED_TRACE(c.name);
        const fs::path out = fs::path(dir.path()) / c.name;
        FootageOptions fo;
        fo.frames = c.frames;
        Footage footage(synth.clip, fo);
        ClipFitJob job;
        job.footage = &footage;
        job.silhouetteDir = (out / "silhouettes").string();
        job.fitDir = (out / "fit").string();
        job.fps = footage.fps();
        job.sourceClip = synth.clip;
        if (!c.pictures) job.pictures = FitPictures{false, false, false};
        if (c.holdFrames)
            job.segmentOptions.calibrationHoldBytes = c.holdFrames * size_t(footage.width()) * size_t(footage.height()) * 7;
        job.plateLook = true;
        job.plateOptions.sampleFrames = c.sampleFrames;
        const ClipFitResult r = fitClip(job);
        // Decoded once: one pass, no frame read again.
        EXPECT_EQ(footage.decodeCounts().streams, 1);
        EXPECT_EQ(footage.decodeCounts().reads, 0);
        EXPECT_GT(r.times.look, 0);
        EXPECT_NE(r.times.summary().find(", look "), std::string::npos) << r.times.summary();
        const fs::path lookJson = out / "silhouettes" / "look.json";
        ASSERT_TRUE(fs::exists(lookJson));

        // What run's segment stage wrote on main: the plate analysis over the selection's
        // silhouettes and rows, its sampled frames read from the clip again.
        Footage again(synth.clip, fo);
        const std::vector<int>& frames = again.frameNumbers();
        ASSERT_EQ(r.report.frames.size(), frames.size());
        std::vector<Mask> masks;
        for (int f : frames) masks.push_back(readMask(framePath(job.silhouetteDir, "silhouette", f, "png")));
        PlateOptions po;
        po.sampleFrames = c.sampleFrames;
        const std::string want = plateLookText(analysePlate(again, frames, masks, r.report.frames, po));
        EXPECT_EQ(again.decodeCounts().reads, std::min(c.sampleFrames, int(frames.size())));
        EXPECT_EQ(readTextFile(lookJson.string()), want);
        const PlateLook look = plateLookFromJson(nlohmann::json::parse(want));
        ASSERT_EQ(look.frames.size(), size_t(std::min(c.sampleFrames, int(frames.size()))));
        EXPECT_EQ(look.frames.front(), frames.front());
        EXPECT_EQ(look.frames.back(), frames.back());
        EXPECT_TRUE(look.skyHorizon.estimated && look.ground.estimated && look.funnel.estimated && look.deck.estimated);
    }
}

// Without plateLook nothing is kept or written; a sample count below 1 is refused before the
// clip is decoded, as analysePlate refuses it.
TEST(FitClip, NoLookUnlessAskedAndBadSampleCountRefusedFirst) {
    test::ScratchDir dir("tornadovdb_fit_clip_nolook");
    SynthOptions so;
    so.width = 160;
    so.height = 120;
    so.frames = 6;
    const SynthOutputs synth = writeSynthClip((fs::path(dir.path()) / "synth").string(), so);
    Footage footage(synth.clip);
    ClipFitJob job;
    job.footage = &footage;
    job.silhouetteDir = (fs::path(dir.path()) / "s").string();
    job.fitDir = (fs::path(dir.path()) / "f").string();
    job.fps = footage.fps();
    job.pictures = FitPictures{false, false, false};
    const ClipFitResult r = fitClip(job);
    EXPECT_FALSE(fs::exists(fs::path(job.silhouetteDir) / "look.json"));
    EXPECT_EQ(r.times.look, 0);
    EXPECT_EQ(r.times.summary().find(", look "), std::string::npos) << r.times.summary();
    job.plateLook = true;
    job.plateOptions.sampleFrames = 0;
    Footage fresh(synth.clip);
    job.footage = &fresh;
    EXPECT_THROW(fitClip(job), UsageError);
    EXPECT_EQ(fresh.decodeCounts().streams, 0);
}
