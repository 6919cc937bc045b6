// Internal: large arrays backed by transparent huge pages where the kernel allows it.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace molmra::detail {

/// Resizes @p v to @p n elements; for large arrays the storage is first reserved and advised
/// as huge-page memory (MADV_HUGEPAGE) before it is touched, which cuts the page faults of
/// the first touch by up to 512x on kernels with transparent huge pages in "madvise" mode.
/// Purely a performance hint: nothing changes where the kernel refuses it.
template <class T>
void resize_huge(std::vector<T>& v, std::size_t n) {
    constexpr std::size_t kHuge = std::size_t{2} << 20;
    if (n * sizeof(T) >= 2 * kHuge && v.capacity() < n) {
        v.clear();
        v.shrink_to_fit();
        v.reserve(n);
        const auto begin = reinterpret_cast<std::uintptr_t>(v.data());
        const std::uintptr_t start = (begin + kHuge - 1) & ~(kHuge - 1);
        const std::uintptr_t end = (begin + n * sizeof(T)) & ~(kHuge - 1);
        if (end > start) madvise(reinterpret_cast<void*>(start), end - start, MADV_HUGEPAGE);
    }
    v.resize(n);
}

}  // namespace molmra::detail
