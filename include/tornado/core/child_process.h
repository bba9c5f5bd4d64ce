#pragma once
/// \file child_process.h
/// A helper program (the ffmpeg tool) run as a child process: started with posix_spawnp (no
/// shell, so paths need no quoting), with one end of a pipe to its stdin or from its stdout, and
/// its stderr kept in an anonymous in-memory file for the error message. Used by MovieWriter
/// (frames piped in) and the footage decoder (frames piped out).

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

namespace tornado {

/// One running child process. Destroying it before wait() kills the child (SIGKILL) and reaps it.
class ChildProcess {
public:
    enum class Pipe { ToStdin, FromStdout };

    /// Starts argv[0] (looked up on the PATH) with `argv`. The pipe's other end is the child's
    /// stdin (ToStdin; its stdout goes to /dev/null) or stdout (FromStdout; its stdin is
    /// /dev/null). `name` is how messages call it ("ffmpeg"). Returns null with `error` set
    /// (strerror) when the program cannot be started.
    static std::unique_ptr<ChildProcess> start(const std::vector<std::string>& argv, Pipe pipe,
                                               const std::string& name, std::string& error);
    ~ChildProcess();
    ChildProcess(const ChildProcess&) = delete;
    ChildProcess& operator=(const ChildProcess&) = delete;

    /// Our end of the pipe (write to it for ToStdin, read from it for FromStdout); -1 once closed.
    int fd() const { return fd_; }
    /// Closes our end of the pipe (the child then sees end of file, or a broken pipe).
    void closePipe();
    /// Closes the pipe and waits for the child. Returns "" when it exited with status 0, else
    /// what happened ("<name> failed (exit status 1)", "... was killed by signal 9", "... could
    /// not be run (exit status 127)") followed by the last lines it printed on stderr.
    std::string wait();
    /// CPU seconds (user + system) the child used; known once wait() has returned, else 0.
    double cpuSeconds() const { return cpuSeconds_; }
    /// The last lines the child printed on stderr, on one line (at most ~600 characters).
    std::string stderrText() const;
    /// Sends SIGKILL (the child is reaped by wait() or the destructor).
    void kill();

private:
    ChildProcess() = default;
    std::string name_;
    pid_t pid_ = -1;
    int fd_ = -1;
    int logFd_ = -1;
    double cpuSeconds_ = 0;
};

}  // namespace tornado
