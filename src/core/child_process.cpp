// Child processes: posix_spawnp with a pipe and stderr in a memfd (an anonymous file that
// vanishes with its last descriptor, so nothing is ever left on disk).
#include "tornado/core/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

extern char** environ;

namespace tornado {

std::unique_ptr<ChildProcess> ChildProcess::start(const std::vector<std::string>& args, Pipe pipe,
                                                 const std::string& name, std::string& error) {
    if (args.empty()) {
        error = "no program given";
        return nullptr;
    }
    std::unique_ptr<ChildProcess> child(new ChildProcess());
    child->name_ = name;
    child->logFd_ = memfd_create("tornadovdb-child-stderr", MFD_CLOEXEC);
    if (child->logFd_ < 0) {
        error = std::string("cannot create a log for its messages: ") + std::strerror(errno);
        return nullptr;
    }
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) {
        error = std::string("cannot create a pipe: ") + std::strerror(errno);
        return nullptr;
    }
    // The child's end: fds[0] (read end) as its stdin, or fds[1] (write end) as its stdout.
    const bool toStdin = pipe == Pipe::ToStdin;
    const int childEnd = toStdin ? fds[0] : fds[1], ourEnd = toStdin ? fds[1] : fds[0];
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, childEnd, toStdin ? 0 : 1);
    posix_spawn_file_actions_addopen(&actions, toStdin ? 1 : 0, "/dev/null", toStdin ? O_WRONLY : O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, child->logFd_, 2);
    std::vector<std::string> copy = args;
    std::vector<char*> argv;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = -1;
    const int rc = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    close(childEnd);
    if (rc != 0) {
        close(ourEnd);
        error = std::strerror(rc);
        return nullptr;
    }
    child->pid_ = pid;
    child->fd_ = ourEnd;
    return child;
}

void ChildProcess::closePipe() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
}

void ChildProcess::kill() {
    if (pid_ > 0) ::kill(pid_, SIGKILL);
}

std::string ChildProcess::wait() {
    closePipe();
    if (pid_ < 0) return "";
    int status = 0;
    struct rusage usage {};
    while (wait4(pid_, &status, 0, &usage) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    cpuSeconds_ = double(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                  1e-6 * double(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return "";
    std::string what;
    if (WIFSIGNALED(status)) what = name_ + " was killed by signal " + std::to_string(WTERMSIG(status));
    else if (WIFEXITED(status) && WEXITSTATUS(status) == 127) what = name_ + " could not be run (exit status 127)";
    else what = name_ + " failed (exit status " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")";
    const std::string msg = stderrText();
    return msg.empty() ? what : what + ": " + msg;
}

std::string ChildProcess::stderrText() const {
    if (logFd_ < 0) return "";
    std::string s;
    char buf[4096];
    for (off_t at = 0;;) {
        const ssize_t n = pread(logFd_, buf, sizeof buf, at);
        if (n <= 0) break;
        s.append(buf, size_t(n));
        at += n;
    }
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    if (s.size() > 600) s = "..." + s.substr(s.size() - 600);
    for (char& c : s)
        if (c == '\n' || c == '\r') c = ' ';
    return s;
}

ChildProcess::~ChildProcess() {
    closePipe();
    if (pid_ > 0) {
        ::kill(pid_, SIGKILL);
        int status = 0;
        while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
        }
    }
    if (logFd_ >= 0) close(logFd_);
}

}  // namespace tornado
