#include <gtest/gtest.h>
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
