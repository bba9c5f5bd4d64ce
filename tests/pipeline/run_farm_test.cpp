// `tornadovdb run` for render farms: --list-frames, --prepare, --frames chunks with --only, and a
// frame whose files are incomplete counting as missing. (Kill-and-resume and the SLURM scripts
// are tested end to end by kill_resume_test.sh and slurm_farm_test.sh beside this file.)
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

struct RunResult {
    int code = -1;
    std::string out;  // stdout and stderr together
};

RunResult run(const std::string& args) {
    const std::string cmd = std::string(TORNADOVDB_EXE) + " " + args + " 2>&1";
    RunResult r;
    FILE* p = popen(cmd.c_str(), "r");
    char buf[4096];
    while (size_t n = std::fread(buf, 1, sizeof buf, p)) r.out.append(buf, n);
    const int status = pclose(p);
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return r;
}

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

/// A fresh folder named for the test and this process, holding scene.json with `json`.
fs::path sceneFolder(const std::string& name, const std::string& json) {
    const fs::path dir = fs::temp_directory_path() / ("tornadovdb_run_" + name + "_" + std::to_string(getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::ofstream(dir / "scene.json") << json;
    return dir;
}

}  // namespace

TEST(Run, ListsPreparesAndRunsFarmChunks) {
    const fs::path dir = sceneFolder("farm", R"({"version": 1, "name": "farm",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 6, "seed": 3}},
        "extend": {"frames": 9},
        "cache": {"voxel_size_m": 6},
        "camera": {"match_footage": true},
        "render": {"samples": 1, "aovs": {"png": true}},
        "preview": {"enabled": false}})");
    const std::string scene = (dir / "scene.json").string();
    const fs::path out = dir / "out";
    const auto frameFiles = [](const fs::path& d) {  // outputs, not stamps
        size_t n = 0;
        for (const auto& e : fs::directory_iterator(d)) n += e.path().filename().string()[0] != '.';
        return n;
    };
    // The frames are planned from the scene alone: nothing runs, nothing is written.
    RunResult r = run("--quiet run " + scene + " --out " + out.string() + " --list-frames --frames 2-4,8-");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_EQ(r.out, "2\n3\n4\n8\n9\n");
    EXPECT_FALSE(fs::exists(out));
    // --prepare: the analysis stages and the per-frame folders' stamps, not one frame.
    r = run("run " + scene + " --out " + out.string() + " --prepare");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(fs::exists(out / "extend" / "long.json"));
    for (const char* stage : {"cache", "render"}) {
        EXPECT_TRUE(fs::exists(out / stage / ".stage.json")) << stage;
        EXPECT_EQ(frameFiles(out / stage), 0u) << stage;
    }
    // A chunk of cache + render only; a lost PNG makes its frame count as missing.
    r = run("run " + scene + " --out " + out.string() + " --frames 4-5 --only cache,render");
    ASSERT_EQ(r.code, 0) << r.out;
    for (const char* f : {"cache/tornado.0004.vdb", "cache/tornado.0005.vdb", "cache/deck.0004.vdb",
                          "cache/deck.0005.vdb", "render/tornado.0004.exr", "render/tornado.0005.png"})
        EXPECT_TRUE(fs::exists(out / f)) << f;
    EXPECT_EQ(frameFiles(out / "cache"), 4u) << "the funnel's and the deck's VDB of each frame";
    EXPECT_FALSE(fs::exists(out / "compare"));
    fs::remove(out / "render" / "tornado.0005.png");
    r = run("run " + scene + " --out " + out.string() + " --frames 4-5 --only render");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(fs::exists(out / "render" / "tornado.0005.png"));
    EXPECT_TRUE(contains(r.out, "stage cache: up to date")) << r.out;
    EXPECT_EQ(run("run " + scene + " --only compare").code, 2);
    fs::remove_all(dir);
}


// A run killed after the cache's last mesh but before control_points.json was rebuilt leaves every
// frame done: the next run sees the file missing (or not listing every frame) and redoes one frame,
// which rebuilds it; the other frames stay untouched.
TEST(Run, MissingControlPointsAreRebuiltOnResume) {
    const fs::path dir = sceneFolder("cp", R"({"version": 1, "name": "cp",
        "footage": {"synthetic": {"width": 160, "height": 120, "frames": 4, "seed": 5}},
        "cache": {"voxel_size_m": 8, "mesh": true},
        "camera": {"match_footage": true},
        "render": {"enabled": false}, "preview": {"enabled": false}})");
    const std::string scene = (dir / "scene.json").string();
    const fs::path out = dir / "out", cp = out / "cache" / "control_points.json";
    RunResult r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    ASSERT_TRUE(fs::exists(cp));
    const auto listed = [&] {
        std::ifstream in(cp);
        std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        size_t n = 0;
        for (size_t p = s.find("\"frame\":"); p != std::string::npos; p = s.find("\"frame\":", p + 1)) ++n;
        return n;
    };
    const size_t frames = listed();
    ASSERT_GE(frames, 4u);
    const auto firstVdb = out / "cache" / "tornado.0001.vdb";
    const auto before = fs::last_write_time(firstVdb);
    fs::remove(cp);
    r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    ASSERT_TRUE(fs::exists(cp)) << r.out;
    EXPECT_EQ(listed(), frames);
    EXPECT_EQ(fs::last_write_time(firstVdb), before);  // one frame redone, not the stage
    // Up to date now: nothing is redone.
    r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "stage cache: up to date")) << r.out;
    fs::remove_all(dir);
}
