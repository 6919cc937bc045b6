#include <sys/mman.h>

#include <cstdint>
#include <molmra/buffer.hpp>
#include <new>

namespace molmra::detail {

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;
std::size_t mapped_size(std::size_t bytes) {
    return (bytes + kHugePage - 1) & ~(kHugePage - 1);
}
}  // namespace

void* large_allocate(std::size_t bytes) {
    if (bytes < kLargeBlockBytes) return ::operator new(bytes);
    const std::size_t size = mapped_size(bytes);
    // Over-map by one huge page and trim, so that the block starts on a huge-page boundary.
    const std::size_t len = size + kHugePage;
    void* raw = mmap(nullptr, len, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED) throw std::bad_alloc();
    const auto begin = reinterpret_cast<std::uintptr_t>(raw);
    const std::uintptr_t start = (begin + kHugePage - 1) & ~(kHugePage - 1);
    if (start > begin) munmap(raw, start - begin);
    const std::uintptr_t tail = begin + len - (start + size);
    if (tail > 0) munmap(reinterpret_cast<void*>(start + size), tail);
    void* p = reinterpret_cast<void*>(start);
    // Both are hints: kernels without them leave ordinary, lazily faulted pages.
    madvise(p, size, MADV_HUGEPAGE);
#ifdef MADV_POPULATE_WRITE
    madvise(p, size, MADV_POPULATE_WRITE);
#endif
    return p;
}

void large_deallocate(void* p, std::size_t bytes) noexcept {
    if (p == nullptr) return;
    if (bytes < kLargeBlockBytes) {
        ::operator delete(p);
        return;
    }
    munmap(p, mapped_size(bytes));
}

}  // namespace molmra::detail
