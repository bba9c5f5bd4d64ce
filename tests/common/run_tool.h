#pragma once
/// \file run_tool.h
/// Runs the tornadovdb executable (TORNADOVDB_EXE, set by tests/CMakeLists.txt) for the
/// end-to-end tests: exit code, stdout and stderr apart, optionally under a file-size limit.
/// Header-only, shared by every test binary that drives the CLI.

#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <string>

namespace tornado::test {

/// What a run of the tool left behind.
struct ToolRun {
    int code = -1;        ///< exit status; 128 + N when the process died of signal N
    std::string out;      ///< stdout
    std::string err;      ///< stderr
    std::string both;     ///< stdout and stderr interleaved as they arrived
    /// True when the tool exited by itself with a failure code: not 0, not a signal (< 128).
    bool cleanFailure() const { return code > 0 && code < 128; }
};

/// Limits applied to the child before it starts.
struct ToolLimits {
    long long fileSizeBytes = -1;  ///< RLIMIT_FSIZE (-1 = unlimited): writes past it fail with EFBIG
};

/// Runs `TORNADOVDB_EXE args` through /bin/sh, so `args` is shell syntax (quote '#' patterns
/// and paths with spaces). stdout and stderr go through pipes, which the file-size limit does
/// not touch.
inline ToolRun runTool(const std::string& args, const ToolLimits& limits = {}) {
    const std::string cmd = std::string(TORNADOVDB_EXE) + " " + args;
    int outPipe[2], errPipe[2];
    ToolRun r;
    if (pipe(outPipe) != 0 || pipe(errPipe) != 0) return r;
    const pid_t pid = fork();
    if (pid == 0) {
        // Child: only async-signal-safe calls between fork and exec.
        dup2(outPipe[1], 1);
        dup2(errPipe[1], 2);
        close(outPipe[0]);
        close(outPipe[1]);
        close(errPipe[0]);
        close(errPipe[1]);
        if (limits.fileSizeBytes >= 0) {
            const rlimit rl{rlim_t(limits.fileSizeBytes), rlim_t(limits.fileSizeBytes)};
            setrlimit(RLIMIT_FSIZE, &rl);
        }
        execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
        _exit(127);
    }
    close(outPipe[1]);
    close(errPipe[1]);
    pollfd fds[2] = {{outPipe[0], POLLIN, 0}, {errPipe[0], POLLIN, 0}};
    std::string* sinks[2] = {&r.out, &r.err};
    int open = 2;
    char buf[4096];
    while (open > 0) {
        if (poll(fds, 2, -1) < 0) {
            if (errno == EINTR) continue;
            break;
        }
        for (int i = 0; i < 2; ++i) {
            if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
            const ssize_t n = read(fds[i].fd, buf, sizeof buf);
            if (n > 0) {
                sinks[i]->append(buf, size_t(n));
                r.both.append(buf, size_t(n));
            } else if (n == 0 || errno != EINTR) {
                close(fds[i].fd);
                fds[i].fd = -1;
                --open;
            }
        }
    }
    int status = 0;
    if (pid < 0 || waitpid(pid, &status, 0) != pid) return r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return r;
}

/// `s` contains `what`.
inline bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

/// Runs `cmd` through popen with stderr joined to stdout (appended to `out`); its exit status,
/// 128 + N when it died of signal N. For external programs (Blender) and shell pipelines.
inline int shell(const std::string& cmd, std::string& out) {
    FILE* p = popen((cmd + " 2>&1").c_str(), "r");
    if (!p) return -1;
    char buf[4096];
    while (size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
    const int status = pclose(p);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace tornado::test
