// `tornadovdb run` for render farms: --list-frames, --prepare, --frames chunks with --only, and a
// frame whose files are incomplete counting as missing. (Kill-and-resume and the SLURM scripts
// are tested end to end by kill_resume_test.sh and slurm_farm_test.sh beside this file.)
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

namespace fs = std::filesystem;

namespace {

struct RunResult {
    int code = -1;
    std::string out;  // stdout and stderr together
};

RunResult run(const std::string& args, const std::string& env = "") {
    const std::string cmd = env + std::string(TORNADOVDB_EXE) + " " + args + " 2>&1";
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
                          "cache/deck.0005.vdb", "cache/dust.0004.vdb", "cache/dust.0005.vdb",
                          "render/tornado.0004.exr", "render/tornado.0005.png"})
        EXPECT_TRUE(fs::exists(out / f)) << f;
    EXPECT_EQ(frameFiles(out / "cache"), 6u) << "the funnel's and each layer's VDB of each frame";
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

/// The number of frames of `clip` as the ffmpeg tool counts them by decoding (-1 if it cannot).
static int decodedFrames(const fs::path& clip) {
    const std::string cmd = "ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames "
                            "-of csv=p=0 '" + clip.string() + "' 2>/dev/null";
    FILE* p = popen(cmd.c_str(), "r");
    char buf[64] = {};
    const bool read = std::fgets(buf, sizeof buf, p) != nullptr;
    pclose(p);
    return read ? std::atoi(buf) : -1;
}

/// Cuts `p` to the first `fraction` of its bytes (a file cut short).
static void truncateFile(const fs::path& p, double fraction) {
    fs::resize_file(p, uintmax_t(double(fs::file_size(p)) * fraction));
}

// A stage's stamp is trusted only when its outputs are whole: a short clip, a missing look.json,
// a truncated VDB, EXR or PNG are redone, each with a warning that says what was wrong.
TEST(Run, StagesWhoseOutputsAreNotWholeAreRedoneWithAWarning) {
    const fs::path dir = sceneFolder("whole", R"({"version": 1, "name": "whole",
        "footage": {"synthetic": {"width": 160, "height": 120, "frames": 4, "seed": 5}},
        "cache": {"voxel_size_m": 8},
        "render": {"width": 48, "height": 32, "samples": 1, "debris": {"count": 0}, "aovs": {"png": true}},
        "preview": {"enabled": false}})");
    const std::string scene = (dir / "scene.json").string();
    const fs::path out = dir / "out";
    RunResult r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    // A clip shorter than its settings (two racing runs once left 22 of 48 frames, marked done).
    const fs::path clip = out / "footage" / "clip.mp4";
    const fs::path shortDir = dir / "short";
    r = run("-q synth --out " + shortDir.string() + " --size 160 --height 120 --frames 2");
    ASSERT_EQ(r.code, 0) << r.out;
    fs::copy_file(shortDir / "clip.mp4", clip, fs::copy_options::overwrite_existing);
    r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "warning: stage footage is marked done, but " + clip.string() +
                                    " has 2 frames, its settings ask for 4 (footage.synthetic.frames); the stage is redone"))
        << r.out;
    EXPECT_EQ(decodedFrames(clip), 4);
    // The clip's look, a silhouette cut short.
    fs::remove(out / "segment" / "look.json");
    r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "warning: stage segment is marked done, but " + (out / "segment" / "look.json").string() +
                                    " is missing; the stage is redone"))
        << r.out;
    EXPECT_TRUE(fs::exists(out / "segment" / "look.json"));
    truncateFile(out / "segment" / "silhouette.0003.png", 0.5);
    r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "warning: stage segment is marked done, but " +
                                    (out / "segment" / "silhouette.0003.png").string() +
                                    ": the PNG has no end chunk (the file was cut short) (frame 3); the stage is redone"))
        << r.out;
    // Per-frame files cut short: only their frames are redone.
    const auto untouched = fs::last_write_time(out / "render" / "tornado.0001.exr");
    truncateFile(out / "cache" / "tornado.0002.vdb", 0.5);
    truncateFile(out / "render" / "tornado.0003.exr", 0.6);
    truncateFile(out / "render" / "tornado.0004.png", 0.5);
    r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    const std::string vdb = (out / "cache" / "tornado.0002.vdb").string();
    EXPECT_TRUE(contains(r.out, "warning: stage cache: " + vdb + ": truncated or corrupt VDB: ")) << r.out;
    EXPECT_TRUE(contains(r.out, "; frame 2 is redone")) << r.out;
    EXPECT_TRUE(contains(r.out, "warning: stage render: " + (out / "render" / "tornado.0003.exr").string() +
                                    ": chunks of its pixels are missing (the file was cut short); frame 3 is redone"))
        << r.out;
    EXPECT_TRUE(contains(r.out, "warning: stage render: " + (out / "render" / "tornado.0004.png").string() +
                                    ": the PNG has no end chunk (the file was cut short); frame 4 is redone"))
        << r.out;
    EXPECT_EQ(fs::last_write_time(out / "render" / "tornado.0001.exr"), untouched);
    // Whole again: nothing is redone, nothing is warned about.
    r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_FALSE(contains(r.out, "warning")) << r.out;
    fs::remove_all(dir);
}

// compare on part of the frames: the configured frames inside the range, else the range's first,
// middle and last, and the log says which (a --frames 1-6 run of the default scene, which
// compares 1,24,48, must not end in exit 3).
TEST(Run, ComparePartOfTheFramesComparesTheFramesInTheRange) {
    const fs::path dir = sceneFolder("partial", R"({"version": 1, "name": "partial",
        "footage": {"synthetic": {"width": 160, "height": 120, "frames": 8, "seed": 5}},
        "cache": {"voxel_size_m": 8},
        "render": {"width": 48, "height": 32, "samples": 1, "debris": {"count": 0}},
        "preview": {"width": 48, "height": 32},
        "compare": {"frames": "1,8"}})");
    const std::string scene = (dir / "scene.json").string();
    const fs::path out = dir / "out";
    const auto compared = [&] {
        std::ifstream in(out / "compare" / "summary.json");
        std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        std::string frames;
        for (size_t p = s.find("\"frame\": "); p != std::string::npos; p = s.find("\"frame\": ", p + 1))
            frames += (frames.empty() ? "" : ",") + std::to_string(std::atoi(s.c_str() + p + 9));
        return frames;
    };
    RunResult r = run("run " + scene + " --out " + out.string() + " --frames 3-6");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "compare: none of compare.frames 1,8 is in this run's frames 3-6; comparing its first, "
                                "middle and last frames instead: 3,5-6"))
        << r.out;
    EXPECT_EQ(compared(), "3,5,6");
    r = run("run " + scene + " --out " + out.string() + " --frames 1-4");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "compare: frames 1 of compare.frames 1,8 (the others are not in this run's frames 1-4)"))
        << r.out;
    EXPECT_EQ(compared(), "1");
    fs::remove_all(dir);
}

// A claim left by a run that is gone never blocks: one of this host whose process is not running
// is taken over at once, one of another host once its heartbeat is older than the stale age
// (TORNADO_LOCK_STALE_S); a live one of another host is waited for, with a message.
TEST(Run, ClaimsOfDeadRunsAreTakenOver) {
    const fs::path dir = sceneFolder("stale", R"({"version": 1, "name": "stale",
        "footage": {"synthetic": {"width": 64, "height": 48, "frames": 3, "seed": 5}},
        "render": {"enabled": false}, "preview": {"enabled": false}, "cache": {"enabled": false}})");
    const std::string scene = (dir / "scene.json").string();
    const fs::path out = dir / "out";
    fs::create_directories(out);
    const pid_t child = fork();  // a pid that was this host's and is no longer running
    if (child == 0) _exit(0);
    waitpid(child, nullptr, 0);
    char hostBuf[256] = {};
    gethostname(hostBuf, sizeof hostBuf - 1);
    std::string host;
    for (const char* c = hostBuf; *c && *c != '.'; ++c) host += (std::isalnum(static_cast<unsigned char>(*c)) || *c == '-' || *c == '_') ? *c : '_';
    const auto claim = [&](long pid, const std::string& h) {
        const fs::path p = out / (".tornadovdb-run." + std::to_string(pid) + "@" + h + ".json");
        std::ofstream(p) << R"({"pid": )" << pid << R"(, "host": ")" << h
                         << R"(", "started": "2026-12-18 18:40:02 UTC", "command": "tornadovdb run scene.json", )"
                         << R"("all_frames": true, "frames": [], "frame_spec": "all", "scene": "0"})";
        return p;
    };
    fs::path left = claim(child, host);
    RunResult r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "warning: " + out.string() + ": taking over from the run pid " + std::to_string(child) +
                                    " on host " + host + ", started 2026-12-18 18:40:02 UTC (tornadovdb run scene.json), "
                                    "frames all: no process " + std::to_string(child) + " is running on this host (it "
                                    "was killed or crashed); what it left unfinished is redone"))
        << r.out;
    EXPECT_FALSE(fs::exists(left));
    // Another host's, an hour without a heartbeat.
    left = claim(4242, "farmnode7");
    fs::last_write_time(left, fs::file_time_type::clock::now() - std::chrono::hours(1));
    r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "taking over from the run pid 4242 on host farmnode7")) << r.out;
    // The age is read when the run starts: 3600 s, or a second or two more on a slow (sanitizer) build.
    EXPECT_TRUE(std::regex_search(r.out, std::regex(": its heartbeat stopped 360[0-9] s ago \\(a live run renews it "
                                                    "every 15 s; after 60 s it counts as gone\\)")))
        << r.out;
    // One that cannot be read (another version's?) holds the folder until it is as old as a dead
    // heartbeat.
    left = out / ".tornadovdb-run.77@farmnode7.json";
    std::ofstream(left) << "{\"pid\": ";
    fs::last_write_time(left, fs::file_time_type::clock::now() - std::chrono::minutes(5));
    r = run("-q run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(std::regex_search(r.out, std::regex("taking over from the run \\.tornadovdb-run\\.77@farmnode7\\.json: its "
                                                    "claim cannot be read and has not changed for 30[0-9] s; what it "
                                                    "left unfinished is redone")))
        << r.out;
    EXPECT_FALSE(fs::exists(left));
    // A fresh one of another host is waited for, until its heartbeat stops (here after 2 s).
    left = claim(4242, "farmnode7");
    r = run("-q run " + scene + " --out " + out.string(), "TORNADO_LOCK_STALE_S=2 ");
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(contains(r.out, "warning: " + out.string() + ": waiting for another run of this output folder: pid 4242 "
                                "on host farmnode7")) << r.out;
    EXPECT_TRUE(contains(r.out, "This run goes on when it ends (--no-wait refuses instead of waiting)")) << r.out;
    EXPECT_TRUE(contains(r.out, "its heartbeat stopped")) << r.out;
    for (const auto& e : fs::directory_iterator(out))
        EXPECT_NE(e.path().filename().string().rfind(".tornadovdb", 0), 0u) << "left behind: " << e.path();
    fs::remove_all(dir);
}


// The funnel the silhouettes followed up into the cloud band (synth's funnel_in_cloud): `run`
// gives the preview the cache's fractions (computed once for both), so the preview's wall cloud
// leaves that top of the funnel uncovered too; a clip without the band gives none. (At synth's
// default size: at 320x240 the band's 5 % are too few rows to follow.)
TEST(Run, ThePreviewsDeckLeavesTheFunnelFollowedIntoTheCloudUncovered) {
    for (const double inCloud : {0.05, 0.0}) {
        const fs::path dir = sceneFolder("in_cloud", R"({"version": 1, "name": "in_cloud",
            "footage": {"synthetic": {"width": 480, "height": 360, "frames": 2, "seed": 3, "funnel_in_cloud": )" +
                                                         std::to_string(inCloud) + R"(}},
            "camera": {"match_footage": true},
            "render": {"enabled": false}, "compare": {"enabled": false}})");
        const RunResult r = run("run " + (dir / "scene.json").string() + " --out " + (dir / "out").string() +
                                " --only preview");
        ASSERT_EQ(r.code, 0) << r.out;
        const std::regex note("preview: the wall cloud leaves the funnel's top ([0-9.]+)-([0-9.]+) % uncovered on 2 of "
                              "2 frames \\(followed into the cloud\\)");
        std::smatch m;
        if (inCloud > 0) {
            ASSERT_TRUE(std::regex_search(r.out, m, note)) << r.out;
            EXPECT_GT(std::stod(m[1]), 1.0) << "a few % of the funnel's height";
            EXPECT_LT(std::stod(m[2]), 20.0);
        } else {
            EXPECT_FALSE(contains(r.out, "the wall cloud leaves")) << r.out;
        }
        fs::remove_all(dir);
    }
}
