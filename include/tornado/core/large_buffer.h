#pragma once
// Large per-frame working arrays (dense voxel blocks, light caches, film layers: tens to hundreds of
// MB) written once. std::vector<T>(n) value-initialises, a full write pass over memory that the
// next pass overwrites anyway, and it is the pass that takes every page fault. LargeAllocator hands
// out zeroed memory from calloc (fresh anonymous pages for large blocks: no memset) and
// default-initialises on resize, so `LargeVector<float> v(n)` is all zeros with no extra pass and
// the pages fault in where they are first written (in parallel, by the threads that fill them).
// Transparent huge pages (MADV_HUGEPAGE) are not requested: they save faults, but direct
// compaction makes system time worse and unsteady on small machines (docs/benchmarks.md).
#include <cstddef>
#include <cstdlib>
#include <new>
#include <utility>
#include <vector>

namespace tornado {

template <class T>
struct LargeAllocator {
    using value_type = T;

    LargeAllocator() noexcept = default;
    template <class U>
    LargeAllocator(const LargeAllocator<U>&) noexcept {}

    T* allocate(size_t n) {
        if (n > size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
        void* p = std::calloc(n ? n : 1, sizeof(T));  // 16-byte aligned: enough for SSE lanes
        if (!p) throw std::bad_alloc();
        return static_cast<T*>(p);
    }
    void deallocate(T* p, size_t) noexcept { std::free(p); }

    /// Default-initialise (the memory from allocate() is already zero); everything else as usual.
    template <class U>
    void construct(U* p) noexcept {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }

    template <class U>
    bool operator==(const LargeAllocator<U>&) const noexcept { return true; }
    template <class U>
    bool operator!=(const LargeAllocator<U>&) const noexcept { return false; }
};

/// A vector whose sizing of fresh storage costs no write pass (the zeros come from calloc). Size
/// it once from empty: elements exposed again after a shrink are not re-zeroed by resize().
template <class T>
using LargeVector = std::vector<T, LargeAllocator<T>>;

}  // namespace tornado
