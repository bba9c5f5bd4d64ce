#include "tornado/pipeline/run_lock.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/log.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace tornado {

namespace {

constexpr const char* kClaimPrefix = ".tornadovdb-run.";
constexpr const char* kGuardName = ".tornadovdb-lock";
/// The guard is held for the milliseconds it takes to read the claims: older, its holder died.
constexpr double kGuardStaleSeconds = 10;
constexpr auto kPollInterval = std::chrono::milliseconds(500);

/// Process `pid`'s start time in clock ticks after boot (/proc/<pid>/stat field 22); 0 unknown.
long long processStartTicks(long pid) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
    const std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t close = s.rfind(')');  // the command name may hold spaces and parentheses
    if (close == std::string::npos || close + 2 > s.size()) return 0;
    std::istringstream fields(s.substr(close + 2));
    std::string field;
    for (int i = 3; i <= 22 && fields >> field; ++i)
        if (i == 22) return std::atoll(field.c_str());
    return 0;
}

/// This process's command line, for the other runs' messages (300 characters at most).
std::string commandLine() {
    std::ifstream in("/proc/self/cmdline", std::ios::binary);
    std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::replace(s.begin(), s.end(), '\0', ' ');
    while (!s.empty() && s.back() == ' ') s.pop_back();
    const size_t slash = s.find_last_of('/', s.find(' '));  // the executable's name, not its path
    if (slash != std::string::npos) s = s.substr(slash + 1);
    return s.size() > 300 ? s.substr(0, 300) + "..." : s;
}

std::string utcNow() {
    const std::time_t t = std::time(nullptr);
    std::tm utc{};
    gmtime_r(&t, &utc);
    char buf[64];
    std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", &utc);
    return buf;
}

/// Seconds since `p` was last modified (0 when it cannot be read, e.g. it just went away).
double secondsSinceModified(const fs::path& p) {
    std::error_code ec;
    const auto t = fs::last_write_time(p, ec);
    if (ec) return 0;
    return std::chrono::duration<double>(fs::file_time_type::clock::now() - t).count();
}

std::string seconds(double s) { return std::to_string(int(s + 0.5)) + " s"; }

/// The claims' mutex: a folder made with mkdir (atomic on every filesystem, NFS included),
/// held while the claims are read and this run's is written.
class Guard {
public:
    explicit Guard(const fs::path& dir) : path_(dir / kGuardName) {
        for (;;) {
            if (mkdir(path_.c_str(), 0755) == 0) return;
            if (errno != EEXIST)
                throw OutputError("cannot lock output folder " + dir.string() + ": cannot create " + path_.string() +
                                  ": " + std::strerror(errno));
            if (secondsSinceModified(path_) > kGuardStaleSeconds) {
                // Left by a process that died holding it: moved aside first, so one taker wins.
                const std::string aside = path_.string() + "." + temporaryOwnerTag();
                if (std::rename(path_.c_str(), aside.c_str()) == 0) rmdir(aside.c_str());
                continue;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
    }
    ~Guard() { rmdir(path_.c_str()); }
    Guard(const Guard&) = delete;
    Guard& operator=(const Guard&) = delete;

private:
    fs::path path_;
};

/// One run's claim, as its file holds it.
struct Claim {
    fs::path file;
    long pid = 0;
    std::string host, started, command, frameSpec, sceneKey;
    long long startTicks = 0;
    bool all = true, folder = false;
    std::vector<int> frames;

    json toJson() const {
        return {{"pid", pid},           {"host", host},         {"start_ticks", startTicks},
                {"started", started},   {"command", command},   {"all_frames", all},
                {"frames", frames},     {"frame_spec", frameSpec}, {"scene", sceneKey},
                {"folder", folder}};
    }
    static Claim fromJson(const json& j, const fs::path& file) {
        Claim c;
        c.file = file;
        c.pid = j.at("pid").get<long>();
        c.host = j.at("host").get<std::string>();
        c.startTicks = j.value("start_ticks", 0LL);
        c.started = j.value("started", std::string("?"));
        c.command = j.value("command", std::string());
        c.all = j.at("all_frames").get<bool>();
        c.frames = j.at("frames").get<std::vector<int>>();
        c.frameSpec = j.value("frame_spec", std::string("?"));
        c.sceneKey = j.value("scene", std::string());
        c.folder = j.value("folder", false);
        return c;
    }
    /// "pid 4242 on host alpha, started 2026-12-18 18:40:02 UTC (tornadovdb run ...), frames 1-6"
    std::string describe() const {
        return "pid " + std::to_string(pid) + " on host " + host + ", started " + started +
               (command.empty() ? "" : " (" + command + ")") + ", frames " + frameSpec;
    }
};

/// Why `other` keeps `self` from going on ("" when it does not): for the folder section only
/// another section counts; for the claim, overlapping frames or other settings.
std::string conflictOf(const Claim& self, const Claim& other, bool folder) {
    if (folder) return other.folder ? "it is working on the folder as a whole (the analysis stages, a stage reset or compare)" : "";
    if (other.all) return "it has the whole folder to itself (a run without --frames, or with --prepare)";
    if (self.all) return "this run needs the whole folder (no --frames, or --prepare)";
    if (other.sceneKey != self.sceneKey) return "it runs other settings (another scene or --set) in the same folder";
    std::vector<int> both;
    std::set_intersection(self.frames.begin(), self.frames.end(), other.frames.begin(), other.frames.end(),
                          std::back_inserter(both));
    if (both.empty()) return "";
    return "it writes frames this run writes (frame " + std::to_string(both.front()) + " among them)";
}

/// Why `c`'s run is gone ("" when it may be alive): on this host its pid, elsewhere its heartbeat.
std::string deadReason(const Claim& c) {
    if (c.host == hostTag()) {
        if (!processIsRunning(c.pid))
            return "no process " + std::to_string(c.pid) + " is running on this host (it was killed or crashed)";
        const long long ticks = processStartTicks(c.pid);
        if (c.startTicks != 0 && ticks != 0 && ticks != c.startTicks)
            return "process " + std::to_string(c.pid) + " is another program now (the pid was reused)";
        return "";
    }
    const double age = secondsSinceModified(c.file), stale = lockStaleSeconds();
    if (age <= stale) return "";
    return "its heartbeat stopped " + seconds(age) + " ago (a live run renews it every " + seconds(stale / 4) +
           "; after " + seconds(stale) + " it counts as gone)";
}

}  // namespace

double lockStaleSeconds() {
    const char* env = std::getenv("TORNADO_LOCK_STALE_S");
    const double s = env ? std::strtod(env, nullptr) : 0;
    return s > 0 ? s : 60;
}

struct RunLock::Impl {
    fs::path dir;
    Claim self;
    bool wait = true;
    int sections = 0;
    bool written = false;
    std::mutex mutex;  // the claim file: its writes and the heartbeat
    std::condition_variable stopped;
    bool stop = false;
    std::thread heartbeat;

    /// The other runs' claims; those of dead runs are removed with a warning.
    std::vector<Claim> others() {
        std::vector<Claim> out;
        std::error_code ec;
        for (const auto& e : fs::directory_iterator(dir, ec)) {
            const std::string name = e.path().filename().string();
            if (name.rfind(kClaimPrefix, 0) != 0 || e.path().extension() != ".json" || e.path() == self.file) continue;
            std::string why;
            Claim c;
            try {
                c = Claim::fromJson(json::parse(readTextFile(e.path().string())), e.path());
                why = deadReason(c);
            } catch (const std::exception&) {
                // Not ours to read (another version's?): it holds the whole folder until its
                // file is as old as a dead heartbeat.
                c = Claim{};
                c.file = e.path();
                c.host = "?";
                c.started = c.frameSpec = "?";
                c.command = "its claim " + e.path().string() + " cannot be read";
                const double age = secondsSinceModified(e.path());
                if (age > lockStaleSeconds())
                    why = "its claim cannot be read and has not changed for " + seconds(age);
            }
            if (why.empty()) {
                out.push_back(c);
                continue;
            }
            std::error_code rec;
            fs::remove(e.path(), rec);
            logWarn(dir.string() + ": taking over from the run " + (c.pid ? c.describe() : e.path().filename().string()) +
                    ": " + why + "; what it left unfinished is redone");
        }
        return out;
    }

    void writeSelf() {
        std::lock_guard<std::mutex> lock(mutex);
        writeTextFileAtomic(self.file.string(), self.toJson().dump(1) + "\n");
        written = true;
    }

    /// Waits for (or, without `wait`, refuses on) the first live run in the way; then records
    /// the claim, or the folder section when `folder`.
    void acquire(bool folder) {
        const auto t0 = std::chrono::steady_clock::now();
        fs::path announced;
        for (;;) {
            Claim blocker;
            std::string why;
            {
                Guard guard(dir);
                for (const Claim& other : others()) {
                    why = conflictOf(self, other, folder);
                    if (!why.empty()) {
                        blocker = other;
                        break;
                    }
                }
                if (why.empty()) {
                    self.folder = self.folder || folder;
                    writeSelf();
                    break;
                }
            }
            const std::string whom = blocker.describe() + "; " + why;
            if (!wait) {
                const bool here = blocker.host == hostTag();
                throw BusyError(
                    "output folder " + dir.string() + " is in use by another run: " + whom +
                    ". Wait for it to end (without --no-wait this run waits for it), " +
                    (blocker.pid ? "stop it (kill " + std::to_string(blocker.pid) + (here ? "" : " on " + blocker.host) + ")"
                                 : "remove " + blocker.file.string() + " if no run uses the folder") +
                    ", or give another --out" +
                    (here ? "" : "; if that run is gone, its claim " + blocker.file.string() + " counts as dead once " +
                                     seconds(lockStaleSeconds()) + " pass without its heartbeat"));
            }
            if (blocker.file != announced) {
                logWarn(dir.string() + ": waiting for another run of this output folder: " + whom + ". This run goes on " +
                        (folder ? "when that is done" : "when it ends") + " (--no-wait refuses instead of waiting)");
                announced = blocker.file;
            }
            for (auto slept = std::chrono::milliseconds(0); slept < kPollInterval && !interrupted();
                 slept += std::chrono::milliseconds(50))
                std::this_thread::sleep_for(std::chrono::milliseconds(50));
            throwIfInterrupted();
        }
        if (!announced.empty())
            logInfo(dir.string() + ": going on after waiting " +
                    seconds(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()) +
                    " for the other run");
    }

    void leaveFolder() {
        try {
            Guard guard(dir);
            self.folder = false;
            writeSelf();
        } catch (const Error& e) {
            logWarn(std::string(e.what()));
        }
    }

    /// Renews the claim's modification time (and rewrites it, were it removed) every quarter
    /// of the stale age, so other hosts see this run alive.
    void beat() {
        const auto period = std::chrono::duration<double>(std::max(0.05, lockStaleSeconds() / 4));
        std::unique_lock<std::mutex> lock(mutex);
        while (!stopped.wait_for(lock, period, [this] { return stop; })) {
            if (utimensat(AT_FDCWD, self.file.c_str(), nullptr, 0) == 0 || errno != ENOENT) continue;
            try {
                writeTextFileAtomic(self.file.string(), self.toJson().dump(1) + "\n");
            } catch (const Error&) {
                // The folder went away or turned read-only: the run's own writes will say so.
            }
        }
    }
};

RunLock::RunLock(std::string dir, RunClaim claim, bool wait) : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.dir = fs::path(std::move(dir));
    m.wait = wait;
    Claim& c = m.self;
    c.pid = long(getpid());
    c.host = hostTag();
    c.file = m.dir / (kClaimPrefix + std::to_string(c.pid) + "@" + c.host + ".json");
    c.startTicks = processStartTicks(c.pid);
    c.started = utcNow();
    c.command = commandLine();
    c.all = claim.allFrames;
    c.frames = std::move(claim.frames);
    c.frameSpec = claim.allFrames ? "all" : claim.frameSpec;
    c.sceneKey = std::move(claim.sceneKey);
    m.acquire(false);
    m.heartbeat = std::thread([&m] { m.beat(); });
}

RunLock::~RunLock() {
    {
        std::lock_guard<std::mutex> lock(impl_->mutex);
        impl_->stop = true;
    }
    impl_->stopped.notify_all();
    if (impl_->heartbeat.joinable()) impl_->heartbeat.join();
    std::error_code ec;
    fs::remove(impl_->self.file, ec);
}

std::string RunLock::claimPath() const { return impl_->self.file.string(); }

RunLock::FolderSection::FolderSection(RunLock* lock) : lock_(lock) {
    if (lock_ && lock_->impl_->sections++ == 0) {
        try {
            lock_->impl_->acquire(true);
        } catch (...) {
            --lock_->impl_->sections;
            throw;
        }
    }
}

RunLock::FolderSection::~FolderSection() {
    if (lock_ && --lock_->impl_->sections == 0) lock_->impl_->leaveFolder();
}

}  // namespace tornado
