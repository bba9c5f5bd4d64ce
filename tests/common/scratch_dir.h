#pragma once
/// \file scratch_dir.h
/// A test's own folder under the system temp dir (TMPDIR), removed when the test passes and kept,
/// its path printed, when it failed, so failures can be inspected and passing runs leave nothing.
/// Header-only, for any test binary.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

namespace tornado::test {

/// `<temp>/<prefix>_<pid>`, emptied and created on construction, removed on destruction unless
/// the current test has failed. Make it inside the test body (or a fixture's SetUp).
class ScratchDir {
public:
    explicit ScratchDir(const std::string& prefix)
        : path_((std::filesystem::temp_directory_path() / (prefix + "_" + std::to_string(::getpid()))).string()) {
        std::filesystem::remove_all(path_);
        std::filesystem::create_directories(path_);
    }
    ~ScratchDir() {
        if (::testing::Test::HasFailure()) {
            std::printf("test failed: its files are kept in %s\n", path_.c_str());
            return;
        }
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    ScratchDir(const ScratchDir&) = delete;
    ScratchDir& operator=(const ScratchDir&) = delete;

    const std::string& path() const { return path_; }

private:
    std::string path_;
};

}  // namespace tornado::test
