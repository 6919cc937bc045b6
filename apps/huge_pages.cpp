// Large blocks of the molmra programs on transparent huge pages.
//
// A surface of a large assembly fills a few gigabytes of fresh memory, stage after stage
// (lattice blocks, vertices, faces, the clean-up's lists, the output mesh). On this kind of
// machine (a virtual machine with transparent huge pages in "madvise" mode) the first touch of
// each 4 KiB page costs a page fault, and those faults took a sixth of the time of a ribosome
// SES. Asking for huge pages on large blocks takes one fault per 2 MiB instead (the same as
// glibc's `glibc.malloc.hugetlb=1` tunable, which only takes effect from the environment).
//
// This replaces the global operator new and delete of the programs that link it (the CLI and
// the benchmarks; not the library, which leaves the allocation policy to its user). Blocks come
// from malloc as before; only the advice is added, so memory use is unchanged. Skipped under
// AddressSanitizer, which has its own allocator and its own new/delete checks.
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>

namespace molmra::app {

void use_huge_page_heap(char** argv) {
#if !defined(__SANITIZE_ADDRESS__)
    // glibc's malloc asks for huge pages for its heap (and its own mappings) only with the
    // tunable glibc.malloc.hugetlb=1, read from the environment at start-up: set it and start
    // again, once. Reading a 165k-atom mmCIF file allocates some 250 MB in small blocks; on
    // 4 KiB pages that took 0.4-0.7 s of page faults on this kind of machine, 0.3 s with huge
    // pages. A failed exec (no /proc) just goes on.
    const char* old = std::getenv("GLIBC_TUNABLES");
    if (old && std::strstr(old, "glibc.malloc.hugetlb")) return;  // set (by us or the user)
    std::string value = old && *old ? std::string(old) + ":" : std::string();
    value += "glibc.malloc.hugetlb=1";
    if (setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
    execv("/proc/self/exe", argv);
#else
    (void)argv;
#endif
}

}  // namespace molmra::app

#if !defined(__SANITIZE_ADDRESS__)

namespace {

constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
constexpr std::size_t kAdviseFrom = std::size_t{8} << 20;  // blocks of 8 MiB and more

void* allocate(std::size_t n) {
    for (;;) {
        if (void* p = std::malloc(n == 0 ? 1 : n)) {
            if (n >= kAdviseFrom) {
                // The whole huge pages inside the block (malloc does not align it to 2 MiB).
                const auto at = reinterpret_cast<std::uintptr_t>(p);
                const std::uintptr_t lo = (at + kHugePage - 1) & ~(kHugePage - 1);
                const std::uintptr_t hi = (at + n) & ~(kHugePage - 1);
                if (hi > lo) madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
                // A refusal (no THP support) leaves ordinary pages: nothing to report.
            }
            return p;
        }
        std::new_handler handler = std::get_new_handler();
        if (!handler) throw std::bad_alloc();
        handler();
    }
}

}  // namespace

void* operator new(std::size_t n) {
    return allocate(n);
}
void* operator new[](std::size_t n) {
    return allocate(n);
}
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete[](void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
    std::free(p);
}

#endif
