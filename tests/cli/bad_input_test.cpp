// The bad-input catalogue (docs/usage.md "Exit codes and messages", issue 6 "Hardening"): every
// subcommand fed missing, corrupt and truncated files, wrong and out-of-range values, absurd sizes,
// and outputs it cannot write. Each case must end in a clean failure (the documented exit code,
// below 128: never a signal), a message on stderr naming the problem (file, key or frame, and what
// was expected), and no output that looks finished: no final-named file that is incomplete, no
// temporary left behind.
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>

#include "../common/run_tool.h"
#include "../shape/synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/image_io.h"
#include "tornado/fit/fit_io.h"
#include "tornado/synth/synth_clip.h"

namespace fs = std::filesystem;
using tornado::test::contains;
using tornado::test::runTool;
using tornado::test::ToolLimits;
using tornado::test::ToolRun;

namespace {

/// Single-quoted for the shell (our paths never hold a quote).
std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

void writeFile(const fs::path& p, const std::string& bytes) {
    fs::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << bytes;
}

/// The first `fraction` of `src` (a file cut short, as by a crash or a full disk).
void writeTruncated(const fs::path& src, const fs::path& dst, double fraction) {
    const std::string all = slurp(src);
    writeFile(dst, all.substr(0, size_t(double(all.size()) * fraction)));
}

/// Every regular file under `dir` (none when it does not exist).
std::vector<fs::path> filesUnder(const fs::path& dir) {
    std::vector<fs::path> out;
    std::error_code ec;
    for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
        if (it->is_regular_file(ec)) out.push_back(it->path());
    return out;
}

std::string listing(const std::vector<fs::path>& files) {
    std::string s;
    for (const fs::path& f : files) s += "\n  " + f.string() + " (" + std::to_string(fs::file_size(f)) + " bytes)";
    return s;
}

/// Hidden names are the writers' temporaries (AtomicFile, write probes, synth's .frames.tmp).
bool hidden(const fs::path& p, const fs::path& root) {
    for (const fs::path& part : fs::relative(p, root))
        if (part.string().size() > 1 && part.string()[0] == '.') return true;
    return false;
}

/// The promises of a refused run: exit `code` (clean, < 128), stderr naming every `mention`,
/// and nothing at all written under `out`.
void expectRefused(const ToolRun& r, int code, const std::vector<std::string>& mentions, const fs::path& out) {
    EXPECT_TRUE(r.cleanFailure()) << "exit " << r.code << " is not a clean failure\n" << r.both;
    EXPECT_EQ(r.code, code) << r.both;
    for (const std::string& m : mentions) EXPECT_TRUE(contains(r.err, m)) << "stderr does not name '" << m << "':\n" << r.err;
    const std::vector<fs::path> left = filesUnder(out);
    EXPECT_TRUE(left.empty()) << "a refused run left files:" << listing(left);
}

class BadInput : public ::testing::Test {
protected:
    void SetUp() override {
        const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
        dir_ = fs::temp_directory_path() / ("tornado_bad_" + test + "_" + std::to_string(getpid()));
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override {
        for (auto it = mounts_.rbegin(); it != mounts_.rend(); ++it) umount2(it->c_str(), MNT_DETACH);
        fs::remove_all(dir_);
    }

    /// Runs the tool quietly (warnings and errors only on stderr).
    static ToolRun tool(const std::string& args, const ToolLimits& limits = {}) { return runTool("-q " + args, limits); }

    // ---- inputs, made on first use (each test is its own process under ctest) ----------------
    /// A 3-frame fit.json (480x360 image, 10 segments), written by the library's writer.
    fs::path fitJson() {
        const fs::path p = dir_ / "in" / "fit.json";
        if (!fs::exists(p)) {
            fs::create_directories(p.parent_path());
            tornado::writeFitJson(p.string(), tornado::testing::syntheticFit(3));
        }
        return p;
    }
    /// The fit.json as JSON, to break one field at a time.
    nlohmann::json fitDocument() { return nlohmann::json::parse(slurp(fitJson())); }
    /// A one-frame cache of fitJson(): in/cache/tornado.0001.vdb (density + vel).
    fs::path vdb() {
        const fs::path p = dir_ / "in" / "cache" / "tornado.0001.vdb";
        if (!fs::exists(p)) {
            const ToolRun r = tool("cache --fit " + q(fitJson()) + " --out " + q(p.parent_path()) +
                                   " --voxel-size 4 --frames 1");
            EXPECT_EQ(r.code, 0) << r.both;
        }
        return p;
    }
    /// A finished run's fit and cache (the writers' 3-frame scene, `run --only cache`), for export.
    fs::path runOutput(const fs::path& scene) {
        const fs::path d = dir_ / "in" / "run";
        if (!fs::exists(d / "cache" / "tornado.0003.vdb")) {
            const ToolRun r = tool("run " + q(scene) + " --out " + q(d) + " --only cache");
            EXPECT_EQ(r.code, 0) << r.both;
        }
        return d;
    }
    /// A one-frame preview EXR of fitJson() (the layout compare reads): in/exr/t.0001.exr.
    fs::path exr() {
        const fs::path p = dir_ / "in" / "exr" / "t.0001.exr";
        if (!fs::exists(p)) {
            const ToolRun r = tool("preview --fit " + q(fitJson()) + " --out " + q(p) + " --res 48x32 --frames 1");
            EXPECT_EQ(r.code, 0) << r.both;
        }
        return p;
    }
    /// Synthetic footage, 64x48, 3 frames: an mp4 (video) or a PNG sequence, with truth/.
    fs::path synth(bool video) {
        const fs::path d = dir_ / "in" / (video ? "movie" : "sequence");
        if (!fs::exists(d / "truth.json")) {
            tornado::SynthOptions o;
            o.width = 64;
            o.height = 48;
            o.frames = 3;
            o.video = video;
            tornado::writeSynthClip(d.string(), o);
        }
        return d;
    }
    fs::path clip() { return synth(true) / "clip.mp4"; }
    fs::path sequenceFrame(int f) { return synth(false) / "frames" / ("frame.000" + std::to_string(f) + ".png"); }
    std::string sequencePattern() { return (synth(false) / "frames" / "frame.####.png").string(); }
    /// A folder of silhouette.####.png (the synthetic truth).
    fs::path silhouettes() { return synth(false) / "truth"; }

    /// Copies the PNG sequence to `name` so one frame can be broken.
    fs::path copySequence(const std::string& name) {
        const fs::path d = dir_ / name;
        fs::create_directories(d);
        fs::copy(synth(false) / "frames", d, fs::copy_options::recursive);
        return d;
    }

    /// Mounts a tmpfs with `options` at dir_/name; false with the reason when not allowed here.
    bool mountTmpfs(const std::string& name, const std::string& options, fs::path& at, std::string& why) {
        at = dir_ / name;
        fs::create_directories(at);
        const unsigned long flags = contains(options, "ro") ? MS_RDONLY : 0;
        const std::string data = contains(options, "size=") ? options.substr(options.find("size=")) : "";
        if (mount("tmpfs", at.c_str(), "tmpfs", flags, data.c_str()) != 0) {
            why = std::string("cannot mount a tmpfs (") + std::strerror(errno) +
                  "): needs root with CAP_SYS_ADMIN, e.g. outside an unprivileged container";
            return false;
        }
        mounts_.push_back(at.string());
        return true;
    }

    /// A command for every subcommand that writes, given where its outputs go.
    struct Writer {
        std::string name;
        std::function<std::string(const fs::path& out)> args;
    };
    std::vector<Writer> writers() {
        const std::string fit = q(fitJson()), exrFile = q(exr()), vdbFile = q(vdb());
        const std::string movie = q(clip()), sil = q(silhouettes());
        const fs::path scene = dir_ / "in" / "scene.json";
        writeFile(scene, R"({"version": 1, "footage": {"synthetic": {"width": 64, "height": 48, "frames": 3}}})");
        return {
            {"synth", [](const fs::path& o) { return "synth --out " + q(o / "synth") + " --size 64 --height 48 --frames 2"; }},
            {"segment", [=](const fs::path& o) { return "segment " + movie + " --out " + q(o / "segment"); }},
            {"fit", [=](const fs::path& o) { return "fit --silhouettes " + sil + " --out " + q(o / "fit"); }},
            {"shape", [=](const fs::path& o) { return "shape " + fit + " --out " + q(o / "shape"); }},
            {"extend", [=](const fs::path& o) { return "extend " + fit + " --frames 40 --out " + q(o / "long.json"); }},
            {"cache", [=](const fs::path& o) { return "cache --fit " + fit + " --out " + q(o / "cache") + " --voxel-size 4 --frames 1"; }},
            {"render", [=](const fs::path& o) {
                 return "render --vdb " + vdbFile + " --out " + q(o / "render" / "t.0001.exr") + " --res 320x240 --spp 1";
             }},
            {"preview", [=](const fs::path& o) {
                 return "preview --fit " + fit + " --out " + q(o / "preview" / "t.0001.exr") + " --res 320x240 --frames 1";
             }},
            {"compare", [=](const fs::path& o) {
                 return "compare --preview " + exrFile + " --render " + exrFile + " --frames 1 --out " + q(o / "compare");
             }},
            {"run", [=](const fs::path& o) { return "run " + q(scene) + " --out " + q(o / "run"); }},
            {"plate", [=](const fs::path& o) { return "plate " + movie + " --out " + q(o / "plate"); }},
            {"export", [=, ran = runOutput(scene)](const fs::path& o) {
                 return "export " + q(scene) + " --set output=" + q(ran) + " --chan --json --out " + q(o / "export");
             }},
        };
    }

    fs::path dir_;
    std::vector<std::string> mounts_;
};

// ---- input files -------------------------------------------------------------------------

TEST_F(BadInput, SegmentAndFitRefuseMissingCorruptAndTruncatedClips) {
    const fs::path out = dir_ / "out";
    expectRefused(tool("segment " + q(dir_ / "nowhere" / "clip.mp4") + " --out " + q(out)), 3,
                  {"nowhere/clip.mp4", "no such file"}, out);
    writeFile(dir_ / "notes.mp4", "these are notes, not a movie\n");
    expectRefused(tool("segment " + q(dir_ / "notes.mp4") + " --out " + q(out)), 3, {"notes.mp4", "not a video"}, out);
    // Cut short (ffmpeg writes the index last: it is lost).
    writeTruncated(clip(), dir_ / "half.mp4", 0.5);
    expectRefused(tool("segment " + q(dir_ / "half.mp4") + " --out " + q(out)), 3, {"half.mp4", "truncated"}, out);
    expectRefused(tool("fit " + q(dir_ / "half.mp4") + " --out " + q(out)), 3, {"half.mp4", "truncated"}, out);
    // With the index first (faststart) a cut clip still opens, its last frames missing: those
    // must never reach libswscale, which aborts the process on them.
    const fs::path fast = dir_ / "fast.mp4";
    ASSERT_EQ(std::system(("ffmpeg -nostdin -loglevel error -y -i " + q(clip()) + " -c copy -movflags +faststart " +
                           q(fast)).c_str()), 0);
    for (double fraction : {0.3, 0.6, 0.9}) {
        SCOPED_TRACE(fraction);
        writeTruncated(fast, dir_ / "cut.mp4", fraction);
        expectRefused(tool("segment " + q(dir_ / "cut.mp4") + " --out " + q(out)), 3, {"cut.mp4", "truncated"}, out);
    }
}

// Issue 24: a clip with no tornado in it (the synthetic clip's storm cloud, cropped above its
// funnel) ends with exit 3 and a message, never a silent chunk; its report (complete, not a
// half-written output) says so frame by frame.
TEST_F(BadInput, SegmentOfAClipWithoutATornadoExitsThreeSayingSo) {
    const fs::path cloud = dir_ / "cloud_only.mp4";
    ASSERT_EQ(std::system(("ffmpeg -nostdin -loglevel error -y -i " + q(clip()) +
                           " -vf crop=iw:ih*0.22:0:0 -c:v libx264 -pix_fmt yuv420p " + q(cloud)).c_str()), 0);
    const fs::path out = dir_ / "out";
    const ToolRun r = tool("segment " + q(cloud) + " --out " + q(out));
    EXPECT_TRUE(r.cleanFailure()) << r.both;
    EXPECT_EQ(r.code, 3) << r.both;
    for (const char* m : {"cloud_only.mp4", "no funnel found", "segment_report.json"})
        EXPECT_TRUE(contains(r.err, m)) << "stderr does not name '" << m << "':\n" << r.err;
    std::ifstream in(out / "segment_report.json");
    ASSERT_TRUE(in) << "no report in " << out;
    const nlohmann::json report = nlohmann::json::parse(in);
    EXPECT_EQ(report.at("no_funnel_frames"), report.at("frame_count"));
    for (const auto& f : report.at("frames")) EXPECT_TRUE(f.contains("confidence"));
}

TEST_F(BadInput, SegmentRefusesBrokenFramesOfAnImageSequence) {
    const fs::path out = dir_ / "out";
    fs::path seq = copySequence("corrupt");
    writeFile(seq / "frame.0002.png", "not a png");
    expectRefused(tool("segment " + q(seq / "frame.####.png") + " --out " + q(out)), 3,
                  {"corrupt/frame.0002.png", "frame 2", "not a readable image"}, out);
    seq = copySequence("truncated");
    writeTruncated(sequenceFrame(2), seq / "frame.0002.png", 0.5);
    expectRefused(tool("segment " + q(seq / "frame.####.png") + " --out " + q(out)), 3,
                  {"truncated/frame.0002.png", "frame 2", "cannot be decoded"}, out);
    seq = copySequence("gap");
    fs::remove(seq / "frame.0002.png");
    expectRefused(tool("segment " + q(seq / "frame.####.png") + " --out " + q(out)), 3,
                  {"gap/frame.0002.png", "missing"}, out);
    expectRefused(tool("segment " + q(dir_ / "gap" / "shot.####.png") + " --out " + q(out)), 3,
                  {"shot.####.png", "no files match"}, out);
    expectRefused(tool("fit " + q(dir_ / "corrupt" / "frame.####.png") + " --out " + q(out)), 3,
                  {"frame.0002.png", "frame 2"}, out);
}

TEST_F(BadInput, FitRefusesBrokenSilhouetteFolders) {
    const fs::path out = dir_ / "out";
    expectRefused(tool("fit --silhouettes " + q(dir_ / "nowhere") + " --out " + q(out)), 3, {"nowhere", "not a folder"}, out);
    fs::create_directories(dir_ / "empty");
    expectRefused(tool("fit --silhouettes " + q(dir_ / "empty") + " --out " + q(out)), 3,
                  {"empty", "no silhouette.####.png"}, out);
    const fs::path sil = dir_ / "sil";
    fs::copy(silhouettes(), sil);
    writeFile(sil / "silhouette.0002.png", "not a png");
    expectRefused(tool("fit --silhouettes " + q(sil) + " --out " + q(out)), 3,
                  {"sil/silhouette.0002.png", "not a readable image"}, out);
    writeTruncated(silhouettes() / "silhouette.0002.png", sil / "silhouette.0002.png", 0.5);
    expectRefused(tool("fit --silhouettes " + q(sil) + " --out " + q(out)), 3, {"sil/silhouette.0002.png", "cannot decode"}, out);
    tornado::writeMask((sil / "silhouette.0002.png").string(), tornado::Mask(20, 10, 1));
    expectRefused(tool("fit --silhouettes " + q(sil) + " --out " + q(out)), 3, {"frame 2", "20x10", "64x48"}, out);
}

TEST_F(BadInput, EveryFitJsonReaderRefusesMissingCorruptTruncatedNanAndInf) {
    const std::string good = slurp(fitJson());
    struct Case {
        std::string file, content;
        std::vector<std::string> mentions;
        bool everyReader = false;  // run through all four readers (else `shape` only: one parser)
    };
    std::vector<Case> cases = {
        {"missing.json", "", {"missing.json", "no such file"}, true},
        {"notjson.json", "fit: yes\n", {"notjson.json", "not valid JSON"}},
        {"truncated.json", good.substr(0, good.size() / 2), {"truncated.json", "not valid JSON"}, true},
    };
    nlohmann::json j = fitDocument();
    j["frames"][1]["params"]["left"][3] = std::nan("");  // nlohmann writes NaN as null
    cases.push_back({"nan.json", j.dump(), {"nan.json", "frames[1] (frame 2).params.left[3]", "NaN", "finite number"}, true});
    std::string text = fitDocument().dump();
    text.replace(text.find("\"height\":"), 9, "\"height\":NaN,\"h\":");
    cases.push_back({"nanliteral.json", text, {"nanliteral.json", "not valid JSON"}});
    text = fitDocument().dump();
    text.replace(text.find("\"x\":"), 4, "\"x\":1e999,\"xx\":");
    cases.push_back({"inf.json", text, {"inf.json", "1e999"}, true});
    j = fitDocument();
    j["image_width"] = "wide";
    cases.push_back({"type.json", j.dump(), {"type.json", "image_width", "\"wide\"", "expected an image width"}});
    j = fitDocument();
    j["frames"][2]["params"]["height"] = -4;
    cases.push_back({"negative.json", j.dump(), {"negative.json", "frames[2] (frame 3).params.height", "-4", "> 0"}});
    j = fitDocument();
    j["frames"][2]["frame"] = 1;
    cases.push_back({"order.json", j.dump(), {"order.json", "frames[2].frame", "ascending"}});

    const fs::path out = dir_ / "out";
    for (const Case& c : cases) {
        const fs::path f = dir_ / "fits" / c.file;
        if (!c.content.empty()) writeFile(f, c.content);
        std::vector<std::string> commands = {"shape " + q(f) + " --out " + q(out)};
        if (c.everyReader)
            for (const std::string& cmd : {"extend " + q(f) + " --frames 10 --out " + q(out / "long.json"),
                                           "cache --fit " + q(f) + " --out " + q(out),
                                           "preview --fit " + q(f) + " --out " + q(out / "p.exr")})
                commands.push_back(cmd);
        for (const std::string& cmd : commands) {
            SCOPED_TRACE(cmd);
            expectRefused(tool(cmd), 3, c.mentions, out);
        }
    }
}

TEST_F(BadInput, CacheRefusesBrokenMotionFiles) {
    const fs::path out = dir_ / "out";
    const std::string cmd = "cache --fit " + q(fitJson()) + " --voxel-size 8 --out " + q(out) + " --motion ";
    expectRefused(tool(cmd + q(dir_ / "nomotion.json")), 3, {"nomotion.json", "no such file"}, out);
    writeFile(dir_ / "m1.json", R"({"path": {"keys": [{"frame": 1, "translate": [0, 0, 0]}, )");
    expectRefused(tool(cmd + q(dir_ / "m1.json")), 3, {"m1.json", "not valid JSON"}, out);
    writeFile(dir_ / "m2.json", R"({"path": {"keys": "fast"}})");
    expectRefused(tool(cmd + q(dir_ / "m2.json")), 3, {"m2.json", "path.keys", "\"fast\"", "expected an array"}, out);
    writeFile(dir_ / "m3.json", R"({"pth": {}})");
    expectRefused(tool(cmd + q(dir_ / "m3.json")), 3, {"m3.json", "pth", "did you mean"}, out);
}

TEST_F(BadInput, RenderRefusesMissingCorruptAndTruncatedVdbs) {
    const fs::path out = dir_ / "out";
    const auto render = [&](const fs::path& v) { return tool("render --vdb " + q(v) + " --out " + q(out / "t.exr") + " --res 32x24 --spp 1"); };
    expectRefused(render(dir_ / "missing.vdb"), 3, {"missing.vdb"}, out);
    writeFile(dir_ / "junk.vdb", "definitely not a VDB file, just some text\n");
    expectRefused(render(dir_ / "junk.vdb"), 3, {"junk.vdb", "not a VDB file"}, out);
    // Cut anywhere: in the header, in the first grid, in the last grid's leaves.
    for (double fraction : {0.001, 0.5, 0.9, 0.99}) {
        SCOPED_TRACE(fraction);
        writeTruncated(vdb(), dir_ / "short.vdb", fraction);
        const ToolRun r = render(dir_ / "short.vdb");
        expectRefused(r, 3, {"short.vdb"}, out);
        // OpenVDB reads garbage lengths past the end of a short file: the message stays short.
        EXPECT_LT(r.err.size(), 2000u);
    }
    expectRefused(tool("render --vdb " + q(dir_ / "none" / "t.####.vdb") + " --out " + q(out / "t.####.exr")), 3,
                  {"no VDB files match", "t.####.vdb"}, out);
}

// Only fog volumes are density: a level set (an SDF) named density would render as fog of its
// distances without a word, and a `density` of another type must not be passed over for
// another grid.
TEST_F(BadInput, RenderRefusesLevelSetsAndDensityGridsOfAnotherType) {
    const fs::path out = dir_ / "out";
    const auto render = [&](const fs::path& v) { return tool("render --vdb " + q(v) + " --out " + q(out / "t.exr") + " --res 32x24 --spp 1"); };
    openvdb::initialize();
    openvdb::FloatGrid::Ptr sdf = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(8.f, openvdb::Vec3f(0.f), 1.f);
    sdf->setName("density");
    openvdb::io::File(dir_.string() + "/sdf.vdb").write({sdf});
    expectRefused(render(dir_ / "sdf.vdb"), 3,
                  {"sdf.vdb grid 'density' is a level set (grid class 'level set': signed distances to a surface), not a "
                   "density; expected a fog volume (grid class 'fog volume' or 'unknown'): convert it first"},
                  out);
    // Named by --grid, or the only float grid: refused alike.
    sdf->setName("surface");
    openvdb::io::File(dir_.string() + "/surface.vdb").write({sdf});
    expectRefused(render(dir_ / "surface.vdb"), 3, {"surface.vdb grid 'surface' is a level set"}, out);
    // A density of another type is named with its type, not passed over for the other float grid.
    openvdb::Vec3SGrid::Ptr vec = openvdb::Vec3SGrid::create();
    vec->tree().setValue(openvdb::Coord(0), openvdb::Vec3s(1.f));
    vec->setName("density");
    openvdb::FloatGrid::Ptr fog = openvdb::FloatGrid::create();
    fog->tree().setValue(openvdb::Coord(0), 1.f);
    fog->setGridClass(openvdb::GRID_FOG_VOLUME);
    fog->setName("smoke");
    openvdb::io::File(dir_.string() + "/vec.vdb").write({vec, fog});
    expectRefused(render(dir_ / "vec.vdb"), 3, {"vec.vdb grid 'density' is a vec3s grid; expected a float fog volume"}, out);
    openvdb::Int32Grid::Ptr ints = openvdb::Int32Grid::create();
    ints->tree().setValue(openvdb::Coord(0), 1);
    ints->setName("density");
    openvdb::io::File(dir_.string() + "/int.vdb").write({ints});
    expectRefused(render(dir_ / "int.vdb"), 3, {"int.vdb grid 'density' is a int32 grid; expected a float fog volume"}, out);
}

// Another live run holds the whole folder: --no-wait refuses at once, naming the folder, the
// other run (pid, host, start, command) and what to do, and writes nothing.
TEST_F(BadInput, RunNoWaitRefusesWhileAnotherRunHoldsTheFolder) {
    const fs::path out = dir_ / "out";
    const fs::path scene = dir_ / "scene.json";
    writeFile(scene, R"({"version": 1, "footage": {"synthetic": {"width": 64, "height": 48, "frames": 3}}})");
    fs::create_directories(out);
    // This test process plays the other run: it is alive, on this host.
    const std::string host = tornado::hostTag(), pid = std::to_string(getpid());
    const fs::path claim = out / (".tornadovdb-run." + pid + "@" + host + ".json");
    const nlohmann::json other = {{"pid", getpid()}, {"host", host}, {"started", "2026-12-18 18:40:02 UTC"},
                                  {"command", "tornadovdb run scene.json"}, {"all_frames", true},
                                  {"frames", nlohmann::json::array()}, {"frame_spec", "all"}, {"scene", "0"}};
    writeFile(claim, other.dump());
    const ToolRun r = tool("run " + q(scene) + " --out " + q(out) + " --no-wait");
    EXPECT_EQ(r.code, 6) << r.both;
    EXPECT_TRUE(contains(r.err, "tornadovdb run: error: output folder " + out.string() +
                                    " is in use by another run: pid " + pid + " on host " + host +
                                    ", started 2026-12-18 18:40:02 UTC (tornadovdb run scene.json), "
                                    "frames all; it has the whole folder to itself (a run without --frames, or with "
                                    "--prepare). Wait for it to end (without --no-wait this run waits for it), stop it "
                                    "(kill " +
                                    pid + "), or give another --out"))
        << r.err;
    std::vector<fs::path> left = filesUnder(out);
    EXPECT_EQ(left, std::vector<fs::path>{claim}) << "a refused run wrote:" << listing(left);
    // A run of another host is named with its host, and when its claim counts as dead.
    fs::remove(claim);
    const fs::path remote = out / ".tornadovdb-run.4242@farmnode7.json";
    nlohmann::json far = other;
    far["pid"] = 4242;
    far["host"] = "farmnode7";
    far["all_frames"] = false;
    far["frames"] = {1, 2};
    far["frame_spec"] = "1-2";
    writeFile(remote, far.dump());
    const ToolRun f = tool("run " + q(scene) + " --out " + q(out) + " --no-wait --frames 2-3");
    EXPECT_EQ(f.code, 6) << f.both;
    EXPECT_TRUE(contains(f.err, "pid 4242 on host farmnode7, started 2026-12-18 18:40:02 UTC (tornadovdb run scene.json), "
                                "frames 1-2; it runs other settings (another scene or --set) in the same folder. Wait for "
                                "it to end (without --no-wait this run waits for it), stop it (kill 4242 on farmnode7), or "
                                "give another --out; if that run is gone, its claim " + remote.string() +
                                " counts as dead once 60 s pass without its heartbeat"))
        << f.err;
    left = filesUnder(out);
    EXPECT_EQ(left, std::vector<fs::path>{remote}) << "a refused run wrote:" << listing(left);
}

TEST_F(BadInput, CompareRefusesMissingCorruptAndTruncatedExrs) {
    const fs::path out = dir_ / "out";
    const auto compare = [&](const fs::path& render) {
        return tool("compare --preview " + q(exr()) + " --render " + q(render) + " --frames 1 --out " + q(out));
    };
    expectRefused(compare(dir_ / "r" / "missing.0001.exr"), 3, {"frame 1", "missing.0001.exr", "does not exist"}, out);
    writeFile(dir_ / "r" / "junk.0001.exr", "not an exr");
    expectRefused(compare(dir_ / "r" / "junk.0001.exr"), 3, {"frame 1", "junk.0001.exr", "cannot be read"}, out);
    writeTruncated(exr(), dir_ / "r" / "short.0001.exr", 0.4);
    expectRefused(compare(dir_ / "r" / "short.0001.exr"), 3, {"frame 1", "short.0001.exr"}, out);
    writeFile(dir_ / "notes.mp4", "not a movie");
    expectRefused(tool("compare --preview " + q(exr()) + " --render " + q(exr()) + " --frames 1 --footage " +
                       q(dir_ / "notes.mp4") + " --out " + q(out)),
                  3, {"notes.mp4", "not a video"}, out);
}

// `run CLIP` and `init CLIP` (issue 13): a missing or unreadable clip is named with what was
// found and what is expected, before any folder is made (not even ./<clip name>_tornado).
TEST_F(BadInput, RunAndInitOnAClipRefuseMissingAndUnreadableClips) {
    const fs::path out = dir_ / "out";
    const std::string expected = "expected a movie (mp4, mov, avi, gif";
    for (const char* cmd : {"run ", "init ", "plate "}) {
        expectRefused(tool(cmd + q(dir_ / "nowhere" / "storm.mov") + " --out " + q(out)), 3,
                      {"nowhere/storm.mov", "no such file", expected, "SCENE.json"}, out);
        writeFile(dir_ / "notes.avi", "these are notes, not a movie\n");
        expectRefused(tool(cmd + q(dir_ / "notes.avi") + " --out " + q(out)), 3, {"notes.avi", "not a video", expected},
                      out);
        writeTruncated(clip(), dir_ / "half.mp4", 0.5);
        expectRefused(tool(cmd + q(dir_ / "half.mp4") + " --out " + q(out)), 3, {"half.mp4", "truncated"}, out);
        expectRefused(tool(cmd + q(dir_ / "none" / "frame.####.png") + " --out " + q(out)), 3,
                      {"frame.####.png", "does not exist", expected}, out);
        // A bad --set is the command line's (no scene.json was written), before anything is.
        const ToolRun bad = tool(cmd + q(clip()) + " --out " + q(out) + " --set render.sampels=4");
        expectRefused(bad, 3,
                      {"the scene for " + clip().string() + " with the --set values (nothing written)",
                       "$.render.sampels", "did you mean \"samples\""},
                      out);
        EXPECT_FALSE(contains(bad.err, "scene.json")) << bad.err;
    }
    // No folder named after the clip appeared in the current directory either.
    EXPECT_FALSE(fs::exists("storm_tornado"));
    EXPECT_FALSE(fs::exists("notes_tornado"));
}

// `plate`: frames outside the clip or its shot are refused before any stage runs (nothing is
// written), naming the frames and the clip's; a scene without footage has no plate.
TEST_F(BadInput, PlateRefusesFramesOutsideTheClipAndScenesWithoutFootage) {
    const fs::path out = dir_ / "out";
    expectRefused(tool("plate " + q(clip()) + " --out " + q(out) + " --frames 2-9"), 3,
                  {"frame spec '2-9'", "frame 4", "3"}, out);
    expectRefused(tool("plate " + q(clip()) + " --out " + q(out) + " --frames 0"), 3, {"frame spec '0'"}, out);
    const fs::path vdbScene = dir_ / "in" / "vdb_scene.json";
    writeFile(vdbScene, R"({"version": 1, "render": {"vdb": "x.####.vdb", "frames": "1"}})");
    expectRefused(tool("plate " + q(vdbScene) + " --out " + q(out)), 3, {"vdb_scene.json", "no footage"}, out);
    expectRefused(tool("plate " + q(clip()) + " --out " + q(out) + " --set plate.margin=2"), 3,
                  {"plate.margin", "[0, 0.5]"}, out);
}

// ---- scenes --------------------------------------------------------------------------------

TEST_F(BadInput, SceneFilesMissingCorruptOrTruncatedAreRefused) {
    const fs::path out = dir_ / "out";
    expectRefused(tool("run " + q(dir_ / "none.json") + " --out " + q(out)), 3, {"none.json", "no such file"}, out);
    const std::string scene = R"({"version": 1, "footage": {"synthetic": {"width": 64, "height": 48, "frames": 3}}})";
    writeFile(dir_ / "cut.json", scene.substr(0, scene.size() / 2));
    expectRefused(tool("run " + q(dir_ / "cut.json") + " --out " + q(out)), 3, {"cut.json", "not valid JSON"}, out);
    writeFile(dir_ / "list.json", "[1, 2, 3]");
    expectRefused(tool("run " + q(dir_ / "list.json") + " --out " + q(out)), 3, {"list.json", "expected an object"}, out);
    // The stage forms read scenes the same way.
    for (const char* stage : {"cache", "render", "preview"}) {
        SCOPED_TRACE(stage);
        expectRefused(tool(std::string(stage) + " " + q(dir_ / "cut.json") + " --out " + q(out)), 3,
                      {"cut.json", "not valid JSON"}, out);
    }
}

TEST_F(BadInput, SceneWrongTypesAndOutOfRangeValuesAreAllReportedBeforeAnyWork) {
    const fs::path out = dir_ / "out";
    writeFile(dir_ / "bad.json", R"({"version": 1,
        "footage": {"synthetic": {"width": "wide", "height": 48, "frames": -3}},
        "cache": {"voxel_size_m": -1},
        "wind": {"model": "tornadic"},
        "render": {"width": 0, "samples": 2.5, "debris": {"count": true}},
        "preview": {"rise_m_per_s": -5, "sprites": 1000},
        "camera": {"fov_degrees": 40}})");
    const ToolRun r = tool("run " + q(dir_ / "bad.json") + " --out " + q(out));
    expectRefused(r, 3,
                  {"bad.json", "$.footage.synthetic.width", "\"wide\"", "$.footage.synthetic.frames", "-3",
                   "$.cache.voxel_size_m", "$.wind.model", "tornadic", "$.render.width", "$.render.samples",
                   "$.render.debris.count", "$.preview.rise_m_per_s", "$.preview.sprites", "$.camera.fov_degrees"},
                  out);
    EXPECT_FALSE(fs::exists(out)) << "nothing may be written before the scene is valid";
}

TEST_F(BadInput, SceneOverTheMemoryBudgetIsRefusedBeforeAnyStageRuns) {
    const std::string footage = R"("footage": {"synthetic": {"width": 64, "height": 48, "frames": 3}})";
    struct Case {
        std::string section, mention;
    };
    for (const Case& c : {Case{R"("render": {"width": 16000, "height": 16000})", "$.render"},
                          Case{R"("preview": {"width": 16000, "height": 16000})", "$.preview"},
                          Case{R"("extend": {"frames": 9000000})", "$.extend.frames"}}) {
        SCOPED_TRACE(c.section);
        writeFile(dir_ / "big.json", "{\"version\": 1, " + footage + ", " + c.section + "}");
        const fs::path out = dir_ / "out";
        expectRefused(tool("run " + q(dir_ / "big.json") + " --out " + q(out)), 5, {"big.json", c.mention, "GB", "budget"}, out);
        EXPECT_FALSE(fs::exists(out / "footage")) << "the footage stage ran before the refusal";
    }
}

// A run whose cache would outgrow the disk limit (ten times cache.disk_budget_gb) is refused
// before a frame is baked, with the estimate (voxels, bytes) and the keys that change it; the
// analysis stages before it are kept.
TEST_F(BadInput, RunWhoseCacheWouldOutgrowTheDiskLimitIsRefusedBeforeBaking) {
    writeFile(dir_ / "scene.json", R"({"version": 1, "footage": {"synthetic": {"width": 64, "height": 48, "frames": 3}},
        "cache": {"voxel_size_m": 4, "disk_budget_gb": 0.001}, "render": {"samples": 1}})");
    const fs::path out = dir_ / "out";
    const ToolRun r = tool("run " + q(dir_ / "scene.json") + " --out " + q(out));
    EXPECT_TRUE(r.cleanFailure()) << r.both;
    EXPECT_EQ(r.code, 5) << r.both;
    for (const char* m : {"the run's 3 cache frames would take about", "MB on disk", "density and", "vel voxels",
                          "past the limit of 10 MB (10x cache.disk_budget_gb = 1.0 MB)", "cache.voxel_size_m (now 4 m",
                          "cache.band_voxels (now 2)", "a larger cache.disk_budget_gb raises the limit"})
        EXPECT_TRUE(contains(r.err, m)) << "stderr does not name '" << m << "':\n" << r.err;
    EXPECT_TRUE(fs::exists(out / "fit" / "fit.json"));
    for (const fs::path& f : filesUnder(out / "cache")) EXPECT_EQ(f.filename().string(), ".stage.json") << f;
    for (const fs::path& f : filesUnder(out)) EXPECT_FALSE(contains(f.filename().string(), ".tmp")) << f;
}

// ---- sizes and counts ----------------------------------------------------------------------

TEST_F(BadInput, RenderRefusesZeroAndHugeSizesWithAnEstimate) {
    const fs::path out = dir_ / "out";
    const std::string base = "render --vdb " + q(vdb()) + " --out " + q(out / "t.exr");
    expectRefused(tool(base + " --res 0x0"), 2, {"0x0"}, out);
    expectRefused(tool(base + " --res 16000x16000"), 5, {"16000x16000", "GB", "budget"}, out);
    expectRefused(tool(base + " --res 100000x100000"), 2, {"100000x100000", "16384x16384", "GB"}, out);
    expectRefused(tool(base + " --res 32x24 --spp 0"), 2, {"samples 0", "[1, 65536]"}, out);
    expectRefused(tool(base + " --res 32x24 --spp 100000000"), 2, {"samples 100000000", "[1, 65536]"}, out);
}

TEST_F(BadInput, PreviewRefusesZeroAndHugeSizesWithAnEstimate) {
    const fs::path out = dir_ / "out";
    const std::string base = "preview --fit " + q(fitJson()) + " --out " + q(out / "t.exr") + " --frames 1";
    expectRefused(tool(base + " --res 0x0"), 2, {"0x0"}, out);
    expectRefused(tool(base + " --res 16000x16000"), 5, {"16000x16000", "GB", "budget"}, out);
    const ToolRun r = tool(base + " --res 100000x100000");
    expectRefused(r, 2, {"100000x100000", "16384x16384", "GB"}, out);
    EXPECT_EQ(r.err.find("16384x16384"), r.err.rfind("16384x16384")) << "reported twice:\n" << r.err;
    expectRefused(tool(base + " --res 32x24 --particles 100000000"), 2, {"particles.layers[0].count", "1e+08"}, out);
}

TEST_F(BadInput, ExtendCacheAndSynthRefuseAbsurdCounts) {
    const fs::path out = dir_ / "out";
    expectRefused(tool("extend " + q(fitJson()) + " --frames 9000000 --out " + q(out / "long.json")), 5,
                  {"9000000 frames", "GB", "budget"}, out);
    expectRefused(tool("extend " + q(fitJson()) + " --frames 0 --out " + q(out / "long.json")), 2, {"--frames", "0"}, out);
    expectRefused(tool("cache --fit " + q(fitJson()) + " --out " + q(out) + " --voxel-size 0.001"), 5,
                  {"frame 1", "GB", "--voxel-size"}, out);
    expectRefused(tool("cache --fit " + q(fitJson()) + " --out " + q(out) + " --voxel-size 0"), 2, {"voxel_size", "0"}, out);
    expectRefused(tool("synth --out " + q(out) + " --size 0 --height 0 --frames 2"), 2,
                  {"footage.synthetic.width 0", "footage.synthetic.height 0", "[32, 8192]", "--size", "--height"}, out);
    expectRefused(tool("synth --out " + q(out) + " --size 100000 --height 100000 --frames 2"), 2,
                  {"width 100000", "height 100000", "[32, 8192]"}, out);
}

// ---- outputs that cannot be written --------------------------------------------------------

TEST_F(BadInput, OutputBelowARegularFileExitsFourForEveryWriter) {
    const fs::path blocker = dir_ / "blocker";
    writeFile(blocker, "a file, not a folder");
    for (const Writer& w : writers()) {
        SCOPED_TRACE(w.name);
        const ToolRun r = tool(w.args(blocker / w.name));
        EXPECT_TRUE(r.cleanFailure()) << r.both;
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.err, blocker.string())) << r.err;
        EXPECT_EQ(slurp(blocker), "a file, not a folder");
    }
}

TEST_F(BadInput, ReadOnlyOutputFolderExitsFourForEveryWriter) {
    fs::path ro;
    std::string why;
    if (!mountTmpfs("ro", "ro,size=64k", ro, why)) GTEST_SKIP() << why;
    for (const Writer& w : writers()) {
        SCOPED_TRACE(w.name);
        const ToolRun r = tool(w.args(ro / w.name));
        EXPECT_TRUE(r.cleanFailure()) << r.both;
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.err, (ro / w.name).string())) << r.err;
        EXPECT_TRUE(contains(r.err, "Read-only file system")) << r.err;
    }
}

TEST_F(BadInput, FullDiskExitsFourAndLeavesNoFinishedLookingFile) {
    fs::path full;
    std::string why;
    if (!mountTmpfs("full", "size=64k", full, why)) GTEST_SKIP() << why;
    // The writers whose one output is larger than the 64 KB disk.
    for (const Writer& w : writers()) {
        if (w.name != "cache" && w.name != "render" && w.name != "preview" && w.name != "extend" && w.name != "shape")
            continue;
        SCOPED_TRACE(w.name);
        const std::string args = w.name == "extend" ? "extend " + q(fitJson()) + " --frames 2000 --out " + q(full / "long.json")
                                                    : w.args(full / w.name);
        const ToolRun r = tool(args);
        EXPECT_TRUE(r.cleanFailure()) << r.both;
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.err, "No space left on device")) << r.err;
        EXPECT_TRUE(contains(r.err, full.string())) << r.err;
        const std::vector<fs::path> left = filesUnder(full);
        EXPECT_TRUE(left.empty()) << "a failed write left files:" << listing(left);
        for (const fs::path& f : left) fs::remove(f);
    }
}

TEST_F(BadInput, FileSizeLimitExitsFourWithoutASignalForEveryWriter) {
    // Under RLIMIT_FSIZE a write past the limit raises SIGXFSZ (fatal by default); the tool must
    // ignore it and fail the write. A file cut by the limit would be exactly kLimit bytes long.
    constexpr long long kLimit = 1024;
    for (const Writer& w : writers()) {
        SCOPED_TRACE(w.name);
        const fs::path out = dir_ / "limited" / w.name;
        fs::create_directories(out);
        const ToolRun r = tool(w.args(out), ToolLimits{kLimit});
        EXPECT_TRUE(r.cleanFailure()) << "exit " << r.code << "\n" << r.both;
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.err, out.string())) << r.err;
        EXPECT_TRUE(contains(r.err, "File too large")) << r.err;
        for (const fs::path& f : filesUnder(out)) {
            EXPECT_FALSE(hidden(f, out)) << "temporary left behind: " << f;
            EXPECT_LT(fs::file_size(f), uintmax_t(kLimit)) << "cut short but looks finished: " << f;
        }
    }
}

}  // namespace

// The issue's bad footage, through the commands: a clip that is one long whip pan (nothing
// registers from one frame to the next) fits, but its shots of one frame are refused for 3D with
// a message naming the frames (exit 3, nothing written); `--shot 7` on a clip of 3 shots is a
// usage error listing them (exit 2).
TEST_F(BadInput, WhipPanShotsAreRefusedFor3DAndAShotThatDoesNotExistListsTheShots) {
    ToolRun r = tool("synth --out " + q(dir_ / "whip") +
                     " --size 240 --height 136 --frames 5 --camera-pan-x 150 --png");
    ASSERT_EQ(r.code, 0) << r.both;
    r = tool("fit " + q(dir_ / "whip" / "frames" / "frame.####.png") + " --out " + q(dir_ / "whip_fit") + " --no-images");
    ASSERT_EQ(r.code, 0) << r.both;
    const fs::path whipFit = dir_ / "whip_fit" / "fit.json";
    EXPECT_EQ(nlohmann::json::parse(slurp(whipFit))["shots"].size(), 5u);
    for (const std::string& stage : std::vector<std::string>{"shape", "cache --fit"}) {
        const fs::path out = dir_ / ("whip_" + stage.substr(0, 5));
        r = tool(stage + " " + q(whipFit) + " --out " + q(out));
        expectRefused(r, 3, {"fit.json", "single frame", "frames 1, 2, 3, 4, 5", "whip pan"}, out);
    }
    r = tool("synth --out " + q(dir_ / "cuts") + " --size 240 --height 136 --frames 12 --cut-every 4 --png");
    ASSERT_EQ(r.code, 0) << r.both;
    r = tool("fit " + q(dir_ / "cuts" / "frames" / "frame.####.png") + " --out " + q(dir_ / "cuts_fit") + " --no-images");
    ASSERT_EQ(r.code, 0) << r.both;
    const fs::path cutsFit = dir_ / "cuts_fit" / "fit.json";
    EXPECT_EQ(nlohmann::json::parse(slurp(cutsFit))["shots"].size(), 3u);
    const fs::path out = dir_ / "cuts_shape";
    r = tool("shape " + q(cutsFit) + " --shot 7 --out " + q(out));
    expectRefused(r, 2,
                  {"--shot 7: there is no such shot", "1-3", "shot 1: frames 1-4", "shot 2: frames 5-8",
                   "shot 3: frames 9-12"},
                  out);
}

// ---- what the output's name says (issue 28) ----------------------------------------------

/// The first bytes of `p`.
std::string magicOf(const fs::path& p, size_t n) { return slurp(p).substr(0, n); }

// `--out X/a.png` wrote OpenEXR data under a .png name: a .png is an 8-bit sRGB PNG, a .exr an
// OpenEXR, and any other extension is refused (exit 2) with the extensions written, leaving
// nothing behind.
TEST_F(BadInput, RenderAndPreviewWriteWhatTheOutputExtensionSaysOrRefuseIt) {
    const std::string fit = q(fitJson()), vdbFile = q(vdb());
    const std::vector<std::pair<std::string, std::function<std::string(const fs::path&)>>> commands = {
        {"render", [&](const fs::path& out) { return "render --vdb " + vdbFile + " --res 48x32 --spp 1 --out " + q(out); }},
        {"preview", [&](const fs::path& out) { return "preview --fit " + fit + " --res 48x32 --frames 1 --out " + q(out); }},
    };
    for (const auto& [name, command] : commands) {
        SCOPED_TRACE(name);
        const fs::path png = dir_ / (name + "_png") / "a.png";
        ToolRun r = tool(command(png));
        ASSERT_EQ(r.code, 0) << r.both;
        EXPECT_EQ(magicOf(png, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << png;
        const tornado::ImageF img = tornado::readImageRGB(png.string());
        EXPECT_EQ(img.width(), 48);
        EXPECT_EQ(img.height(), 32);
        EXPECT_EQ(filesUnder(png.parent_path()).size(), 1u) << listing(filesUnder(png.parent_path()));
        const fs::path exrFile = dir_ / (name + "_exr") / "a.exr";
        r = tool(command(exrFile));
        ASSERT_EQ(r.code, 0) << r.both;
        EXPECT_EQ(magicOf(exrFile, 4), std::string("\x76\x2f\x31\x01", 4)) << exrFile;
        for (const std::string bad : {"a.tif", "a"}) {
            const fs::path out = dir_ / (name + "_bad") / bad;
            r = tool(command(out));
            expectRefused(r, 2, {"--out", bad, ".exr", ".png", ".mp4", ".mov"}, out.parent_path());
        }
    }
}
