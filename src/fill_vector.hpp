// Internal: a vector whose resize() leaves new elements of trivially constructible types
// uninitialised, for large arrays that are filled completely right after, often in parallel.
// std::vector's resize() value-initialises: on hundreds of megabytes that is one sequential
// pass of zeroing, and with it the first touch of every fresh page, before the parallel fill
// writes the same bytes again.
#pragma once

#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace molmra::detail {

template <class T>
struct DefaultInitAllocator : std::allocator<T> {
    template <class U>
    struct rebind {
        using other = DefaultInitAllocator<U>;
    };
    DefaultInitAllocator() noexcept = default;
    template <class U>
    DefaultInitAllocator(const DefaultInitAllocator<U>& other) noexcept
        : std::allocator<T>(other) {}
    /// Default-initialises (for trivial types: leaves the bytes as they are).
    template <class U>
    void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};

/// std::vector with default- instead of value-initialising resize().
template <class T>
using FillVector = std::vector<T, DefaultInitAllocator<T>>;

}  // namespace molmra::detail
