#pragma once
/// \file background_writer.h
/// File writes (PNG encoding mostly) run on TBB's worker threads while the caller goes on with
/// the next frame. At most `maxPending` writes wait or run at once: beyond that submit() waits,
/// so memory stays bounded however long the sequence. Files are written atomically by the jobs
/// themselves; which thread writes a file never changes its bytes. Submit and wait from one
/// thread, the one that made the writer, or a thread of its own that waits before it ends (with
/// --threads 1 there are no worker threads: the writes run when that thread waits).

#include <atomic>
#include <cstddef>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>

namespace tornado {

class BackgroundWriter {
public:
    explicit BackgroundWriter(size_t maxPending = 32);
    /// Waits for the writes still running; their errors are dropped (call wait() to get them).
    ~BackgroundWriter();
    BackgroundWriter(const BackgroundWriter&) = delete;
    BackgroundWriter& operator=(const BackgroundWriter&) = delete;

    /// Queues `write`. Throws the first error of an earlier write, if any (an OutputError for a
    /// full disk stops the sequence at the next frame, not at its end).
    void submit(std::function<void()> write);
    /// Returns when every write submitted has finished; throws the first error among them.
    void wait();
    /// Seconds the writes took, summed over the threads that ran them.
    double busySeconds() const;

private:
    struct Group;
    std::unique_ptr<Group> group_;
    size_t maxPending_;
    std::atomic<size_t> pending_{0};
    std::atomic<long long> busyNanoseconds_{0};
    std::mutex errorMutex_;
    std::exception_ptr error_;
    void rethrow();
};

}  // namespace tornado
