#include "tornado/core/child_process.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <string>

using namespace tornado;

namespace {

/// Everything the child writes on its stdout.
std::string readAll(int fd) {
    std::string s;
    char buf[256];
    for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) s.append(buf, size_t(n));
    return s;
}

}  // namespace

TEST(ChildProcess, PipesStdoutAndReportsSuccess) {
    std::string error;
    auto child = ChildProcess::start({"sh", "-c", "printf 'frame bytes'"}, ChildProcess::Pipe::FromStdout, "sh", error);
    ASSERT_TRUE(child) << error;
    EXPECT_EQ(readAll(child->fd()), "frame bytes");
    EXPECT_EQ(child->wait(), "");
    // The child's CPU time is collected when it is reaped.
    auto busy = ChildProcess::start({"sh", "-c", "i=0; while [ $i -lt 300000 ]; do i=$((i+1)); done"},
                                    ChildProcess::Pipe::FromStdout, "sh", error);
    ASSERT_TRUE(busy) << error;
    EXPECT_EQ(busy->cpuSeconds(), 0.0);
    EXPECT_EQ(busy->wait(), "");
    EXPECT_GT(busy->cpuSeconds(), 0.05);
}

TEST(ChildProcess, PipesStdinThrough) {
    // The child copies its stdin to stderr; what we wrote comes back in the failure message.
    std::string error;
    auto child = ChildProcess::start({"sh", "-c", "cat >&2; exit 3"}, ChildProcess::Pipe::ToStdin, "copier", error);
    ASSERT_TRUE(child) << error;
    const std::string text = "line one\nline two\n";
    ASSERT_EQ(write(child->fd(), text.data(), text.size()), ssize_t(text.size()));
    EXPECT_EQ(child->wait(), "copier failed (exit status 3): line one line two");
}

TEST(ChildProcess, MissingProgramKilledChildAndLongMessages) {
    std::string error;
    EXPECT_FALSE(ChildProcess::start({"/nonexistent/tornadovdb-helper"}, ChildProcess::Pipe::FromStdout, "helper", error));
    EXPECT_FALSE(error.empty());
    auto sleeper = ChildProcess::start({"sleep", "30"}, ChildProcess::Pipe::FromStdout, "sleep", error);
    ASSERT_TRUE(sleeper) << error;
    sleeper->kill();
    EXPECT_EQ(sleeper->wait(), "sleep was killed by signal 9");
    // Only the end of a long stderr is kept, on one line.
    auto chatty = ChildProcess::start({"sh", "-c", "i=0; while [ $i -lt 200 ]; do echo message $i >&2; i=$((i+1)); done; exit 1"},
                                      ChildProcess::Pipe::FromStdout, "chatty", error);
    ASSERT_TRUE(chatty) << error;
    const std::string msg = chatty->wait();
    EXPECT_NE(msg.find("message 199"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("message 0 "), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    EXPECT_LT(msg.size(), 700u) << msg;
}
