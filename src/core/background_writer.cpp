#include "tornado/core/background_writer.h"

#include <tbb/task_group.h>

#include <chrono>

namespace tornado {

struct BackgroundWriter::Group {
    tbb::task_group tasks;
};

BackgroundWriter::BackgroundWriter(size_t maxPending)
    : group_(std::make_unique<Group>()), maxPending_(maxPending ? maxPending : 1) {}

BackgroundWriter::~BackgroundWriter() { group_->tasks.wait(); }

void BackgroundWriter::rethrow() {
    std::lock_guard<std::mutex> lock(errorMutex_);
    if (error_) {
        std::exception_ptr e = error_;
        error_ = nullptr;
        std::rethrow_exception(e);
    }
}

void BackgroundWriter::submit(std::function<void()> write) {
    rethrow();
    // Full: let the queued writes finish (on this thread too when there are no workers, as with
    // --threads 1).
    if (pending_ >= maxPending_) group_->tasks.wait();
    rethrow();
    ++pending_;
    group_->tasks.run([this, write = std::move(write)] {
        const auto t0 = std::chrono::steady_clock::now();
        try {
            write();
        } catch (...) {
            std::lock_guard<std::mutex> lock(errorMutex_);
            if (!error_) error_ = std::current_exception();
        }
        busyNanoseconds_ += std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
        --pending_;
    });
}

void BackgroundWriter::wait() {
    group_->tasks.wait();
    rethrow();
}

double BackgroundWriter::busySeconds() const { return double(busyNanoseconds_.load()) * 1e-9; }

}  // namespace tornado
