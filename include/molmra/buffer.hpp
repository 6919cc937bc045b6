/// @file buffer.hpp
/// @brief molmra::Buffer, the vector type of molmra's large arrays.
///
/// A Buffer is a std::vector whose large blocks (1 MiB and more) are mapped directly from
/// the kernel, backed by transparent huge pages where the kernel allows it, and prefaulted
/// in one system call. On virtual machines a first touch of a 4 KiB page can cost several
/// microseconds; a 1M-vertex hierarchy touches about 100,000 of them. Small blocks come from
/// the ordinary heap. Contents and semantics are those of std::vector.
#pragma once

#include <cstddef>
#include <vector>

namespace molmra {

namespace detail {
/// Blocks of at least this many bytes are mapped directly.
inline constexpr std::size_t kLargeBlockBytes = std::size_t{1} << 20;
/// Allocates @p bytes (mapped and prefaulted when large); throws std::bad_alloc.
void* large_allocate(std::size_t bytes);
/// Frees a block from large_allocate(@p bytes).
void large_deallocate(void* p, std::size_t bytes) noexcept;
}  // namespace detail

/// Allocator of molmra::Buffer (stateless; all instances are equal).
template <class T>
struct LargeAllocator {
    using value_type = T;
    LargeAllocator() noexcept = default;
    template <class U>
    LargeAllocator(const LargeAllocator<U>&) noexcept {}
    T* allocate(std::size_t n) { return static_cast<T*>(detail::large_allocate(n * sizeof(T))); }
    void deallocate(T* p, std::size_t n) noexcept { detail::large_deallocate(p, n * sizeof(T)); }
    template <class U>
    bool operator==(const LargeAllocator<U>&) const noexcept {
        return true;
    }
};

/// A std::vector for large arrays (see the file comment).
template <class T>
using Buffer = std::vector<T, LargeAllocator<T>>;

}  // namespace molmra
