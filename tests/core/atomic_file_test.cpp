#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {
fs::path freshDir(const std::string& name) {
    fs::path d = fs::temp_directory_path() / ("tornadovdb_test_" + name + "_" + std::to_string(getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}
}  // namespace

TEST(AtomicFile, UncommittedWriteLeavesNothing) {
    const fs::path d = freshDir("atomic");
    const std::string target = (d / "out.json").string();
    {
        AtomicFile f(target);
        FILE* fp = std::fopen(f.tempPath().c_str(), "wb");
        ASSERT_NE(fp, nullptr);
        std::fputs("partial", fp);
        std::fclose(fp);
        EXPECT_TRUE(fs::exists(f.tempPath()));
        EXPECT_EQ(fs::path(f.tempPath()).extension(), ".json");
    }  // destroyed without commit, as when an exception unwinds
    EXPECT_FALSE(fs::exists(target));
    EXPECT_TRUE(fs::is_empty(d));
    fs::remove_all(d);
}

TEST(AtomicFile, CommitRenamesIntoPlace) {
    const fs::path d = freshDir("atomic2");
    const std::string target = (d / "a.txt").string();
    writeTextFileAtomic(target, "hello\n");
    EXPECT_EQ(readTextFile(target), "hello\n");
    writeTextFileAtomic(target, "second\n");
    EXPECT_EQ(readTextFile(target), "second\n");
    EXPECT_EQ(std::distance(fs::directory_iterator(d), fs::directory_iterator()), 1);
    fs::remove_all(d);
}

TEST(AtomicFile, FramePathPadsToFourDigits) {
    EXPECT_EQ(framePath("out", "silhouette", 61, "png"), "out/silhouette.0061.png");
    EXPECT_EQ(framePath("o", "model", 12345, "png"), "o/model.12345.png");
}

TEST(AtomicFile, UnwritableOutputFolderIsAnOutputError) {
    const fs::path d = freshDir("ro");
    const fs::path file = d / "plain_file";
    writeTextFileAtomic(file.string(), "x");
    // A path below a regular file can never be created, even as root.
    EXPECT_THROW(ensureOutputDir((file / "sub").string()), OutputError);
    EXPECT_THROW(ensureOutputDir(file.string()), OutputError);
    EXPECT_THROW(readTextFile((d / "missing.json").string()), InputError);
    fs::remove_all(d);
}

TEST(AtomicFile, StaleTemporariesOfDeadProcessesAreRemovedOthersKept) {
    const fs::path d = freshDir("stale");
    fs::create_directories(d / "sub");
    // A process that has exited: its pid is free (until reused, which a test run will not see).
    const pid_t child = fork();
    if (child == 0) _exit(0);
    ASSERT_GT(child, 0);
    int status = 0;
    waitpid(child, &status, 0);
    // The temporary names this process would use, then the same names owned by the dead child
    // and by a process of another machine.
    AtomicFile mine((d / "sub" / "tornado.0001.vdb").string());
    const std::string own = fs::path(mine.tempPath()).filename().string();  // .tornado.0001.tmp<pid>@<host>.vdb
    const std::string pidText = std::to_string(getpid());
    std::string dead = own;
    dead.replace(dead.find(".tmp" + pidText) + 4, pidText.size(), std::to_string(child));
    std::string otherHost = dead;
    otherHost.replace(otherHost.find('@') + 1, otherHost.rfind('.') - otherHost.find('@') - 1, "elsewhere");
    for (const std::string& name : {own, dead, otherHost, std::string(".stage.json"), std::string("tornado.0002.vdb")})
        writeTextFileAtomic((d / "sub" / name).string(), "x");
    EXPECT_EQ(removeStaleTemporaries(d.string()), 1u);
    EXPECT_FALSE(fs::exists(d / "sub" / dead));
    for (const std::string& name : {own, otherHost, std::string(".stage.json"), std::string("tornado.0002.vdb")})
        EXPECT_TRUE(fs::exists(d / "sub" / name)) << name;
    EXPECT_EQ(removeStaleTemporaries((d / "missing").string()), 0u);
    fs::remove_all(d);
}
