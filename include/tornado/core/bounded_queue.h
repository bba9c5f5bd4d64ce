#pragma once
/// \file bounded_queue.h
/// A first-in first-out queue of at most `capacity` items between threads (a decoder and its
/// consumer, a drawing thread and its producer): push() waits while it is full, pop() while it
/// is empty, so whatever runs ahead holds a bounded number of items.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <mutex>
#include <optional>

namespace tornado {

/// close() ends the queue: push() then returns false, pop() returns what is left, then nothing.
template <class T>
class BoundedQueue {
public:
    explicit BoundedQueue(size_t capacity) : capacity_(capacity) {}
    bool push(T item) {
        std::unique_lock<std::mutex> lock(m_);
        notFull_.wait(lock, [&] { return closed_ || items_.size() < capacity_; });
        if (closed_) return false;
        items_.push_back(std::move(item));
        notEmpty_.notify_one();
        return true;
    }
    std::optional<T> pop() {
        std::unique_lock<std::mutex> lock(m_);
        notEmpty_.wait(lock, [&] { return closed_ || !items_.empty(); });
        if (items_.empty()) return std::nullopt;
        T item = std::move(items_.front());
        items_.pop_front();
        notFull_.notify_one();
        return item;
    }
    /// Ends the queue; `drop` also discards the items not taken yet.
    void close(bool drop = false) {
        std::lock_guard<std::mutex> lock(m_);
        closed_ = true;
        if (drop) items_.clear();
        notFull_.notify_all();
        notEmpty_.notify_all();
    }

private:
    std::mutex m_;
    std::condition_variable notFull_, notEmpty_;
    std::deque<T> items_;
    size_t capacity_;
    bool closed_ = false;
};

}  // namespace tornado
