#pragma once
/// \file log.h
/// Logging and progress on stderr; stdout stays for data and final summaries.

#include <atomic>
#include <chrono>
#include <mutex>
#include <string>
#include <thread>

namespace tornado {

/// Global log settings (set once by the CLI).
struct LogConfig {
    static bool& quiet();    ///< suppress info/progress (warnings and errors still print)
    static bool& verbose();  ///< print debug lines
};

void logInfo(const std::string& msg);
void logWarn(const std::string& msg);
void logDebug(const std::string& msg);

/// "1 jump", "2 jumps": a count and its noun, plural unless one (`plural` when not noun + "s").
inline std::string countOf(long long n, const std::string& noun, const std::string& plural = "") {
    return std::to_string(n) + " " + (n == 1 ? noun : plural.empty() ? noun + "s" : plural);
}

/// Progress over a known number of items. On a TTY one thread redraws a bar at most every
/// 250 ms from an atomic counter; elsewhere each `done()` prints one line (e.g. one per frame).
class Progress {
public:
    Progress(std::string title, size_t total);
    ~Progress();
    Progress(const Progress&) = delete;
    Progress& operator=(const Progress&) = delete;

    /// Marks one item finished; `note` (e.g. "frame 61 iou 0.981") is printed on non-TTY output.
    void done(const std::string& note = "");
    /// Stops the bar and prints the elapsed time.
    void finish();

private:
    void drawLoop();
    std::string title_;
    size_t total_;
    std::atomic<size_t> count_{0};
    std::atomic<bool> stop_{false};
    bool tty_ = false, finished_ = false;
    std::chrono::steady_clock::time_point start_;
    std::thread drawer_;
    std::mutex printMutex_;
};

}  // namespace tornado
