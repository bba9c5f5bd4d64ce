#include "tornado/core/interrupt.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <csignal>

namespace tornado {

namespace {

// Lock-free, so storing from the handler is async-signal-safe.
std::atomic<int> g_signal{0};
static_assert(std::atomic<int>::is_always_lock_free);

extern "C" void onInterrupt(int sig) {
    if (g_signal.load(std::memory_order_relaxed) != 0) {
        // Asked twice: stop now, as the default action would (the next run sweeps what is left).
        std::signal(sig, SIG_DFL);
        raise(sig);
        return;
    }
    g_signal.store(sig, std::memory_order_relaxed);
    static const char note[] = "tornadovdb: interrupted, stopping (signal again to stop at once)\n";
    const ssize_t ignored = write(2, note, sizeof note - 1);
    (void)ignored;
}

}  // namespace

Interrupted::Interrupted(int sig) : Error(ExitCode(128 + sig), "interrupted by " + signalName(sig)), signal(sig) {}

void installInterruptHandlers() {
    struct sigaction sa {};
    sa.sa_handler = onInterrupt;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;  // reads and writes go on; the loops notice the flag
    for (const int sig : {SIGINT, SIGTERM}) sigaction(sig, &sa, nullptr);
}

int interruptSignal() { return g_signal.load(std::memory_order_relaxed); }

void throwIfInterrupted() {
    if (const int sig = interruptSignal()) throw Interrupted(sig);
}

std::string signalName(int sig) {
    if (sig == SIGINT) return "SIGINT";
    if (sig == SIGTERM) return "SIGTERM";
    return "signal " + std::to_string(sig);
}

}  // namespace tornado
