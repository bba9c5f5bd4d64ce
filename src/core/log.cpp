#include "tornado/core/log.h"

#include <unistd.h>

#include <cstdio>

namespace tornado {

bool& LogConfig::quiet() {
    static bool q = false;
    return q;
}
bool& LogConfig::verbose() {
    static bool v = false;
    return v;
}

namespace {
std::mutex& logMutex() {
    static std::mutex m;
    return m;
}
void emit(const char* tag, const std::string& msg) {
    std::lock_guard<std::mutex> lock(logMutex());
    std::fprintf(stderr, "%s%s\n", tag, msg.c_str());
    std::fflush(stderr);
}
}  // namespace

void logInfo(const std::string& msg) {
    if (!LogConfig::quiet()) emit("", msg);
}
void logWarn(const std::string& msg) { emit("warning: ", msg); }
void logDebug(const std::string& msg) {
    if (LogConfig::verbose()) emit("debug: ", msg);
}

Progress::Progress(std::string title, size_t total)
    : title_(std::move(title)), total_(total), start_(std::chrono::steady_clock::now()) {
    tty_ = !LogConfig::quiet() && isatty(fileno(stderr));
    if (tty_) drawer_ = std::thread([this] { drawLoop(); });
}

Progress::~Progress() {
    stop_ = true;
    if (drawer_.joinable()) drawer_.join();
}

void Progress::done(const std::string& note) {
    const size_t n = ++count_;
    if (tty_ || LogConfig::quiet()) return;
    std::lock_guard<std::mutex> lock(printMutex_);
    std::fprintf(stderr, "%s [%zu/%zu]%s%s\n", title_.c_str(), n, total_, note.empty() ? "" : " ",
                 note.c_str());
    std::fflush(stderr);
}

void Progress::drawLoop() {
    // Redraw from the atomic counter at most every 250 ms; only this thread writes the bar.
    while (!stop_) {
        const size_t n = count_.load();
        const double frac = total_ ? double(n) / double(total_) : 1.0;
        const double secs =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        const int width = 30, filled = int(frac * width + 0.5);
        std::string bar(size_t(filled), '#');
        bar.resize(size_t(width), '.');
        {
            std::lock_guard<std::mutex> lock(logMutex());
            std::fprintf(stderr, "\r%s [%s] %zu/%zu %.1fs ", title_.c_str(), bar.c_str(), n, total_, secs);
            std::fflush(stderr);
        }
        for (int i = 0; i < 5 && !stop_; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
}

void Progress::finish() {
    if (finished_) return;
    finished_ = true;
    stop_ = true;
    if (drawer_.joinable()) drawer_.join();
    if (LogConfig::quiet()) return;
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    std::lock_guard<std::mutex> lock(logMutex());
    std::fprintf(stderr, "%s%s: %zu/%zu done in %.2f s\n", tty_ ? "\r" : "", title_.c_str(),
                 count_.load(), total_, secs);
    std::fflush(stderr);
}

}  // namespace tornado
