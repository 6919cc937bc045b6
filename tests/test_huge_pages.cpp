// The programs' allocation policy (apps/huge_pages.cpp, linked into the tests as into the CLI):
// large blocks are advised for transparent huge pages, and blocks of any size still work.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

namespace {

// The VmFlags of the mapping of /proc/self/smaps that holds address a ("" if none).
[[maybe_unused]] std::string vm_flags_at(std::uintptr_t a) {
    std::ifstream in("/proc/self/smaps");
    std::string line;
    bool inside = false;
    while (std::getline(in, line)) {
        std::uintptr_t lo = 0, hi = 0;
        char dash = 0;
        std::istringstream head(line);
        if (head >> std::hex >> lo >> dash >> hi && dash == '-' &&
            line.find(':') > line.find(' ')) {
            inside = a >= lo && a < hi;
            continue;
        }
        if (inside && line.rfind("VmFlags:", 0) == 0) return line.substr(8);
    }
    return "";
}

}  // namespace

TEST(HugePages, LargeBlocksAreAdvisedAndAllBlocksWork) {
    // Blocks from 0 bytes to 64 MiB hold what is written to them.
    for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{4096}, std::size_t{8} << 20,
                          std::size_t{64} << 20}) {
        std::vector<std::uint32_t> v(n / 4);
        std::iota(v.begin(), v.end(), 0u);
        for (std::size_t i = 0; i < v.size(); i += 4099) ASSERT_EQ(v[i], i);
        auto* arr = new std::uint8_t[n + 1];
        arr[n] = 7;
        EXPECT_EQ(arr[n], 7);
        delete[] arr;
    }
#if defined(__SANITIZE_ADDRESS__)
    GTEST_SKIP() << "the policy is not built under AddressSanitizer";
#else
    if (!std::filesystem::exists("/sys/kernel/mm/transparent_hugepage/enabled"))
        GTEST_SKIP() << "this kernel has no transparent huge pages";
    // A 64 MiB block: the mapping holding its middle is advised ("hg" in VmFlags).
    std::vector<char> big(std::size_t{64} << 20, 1);
    const std::string flags =
        vm_flags_at(reinterpret_cast<std::uintptr_t>(big.data()) + big.size() / 2);
    ASSERT_FALSE(flags.empty()) << "no mapping found in /proc/self/smaps";
    EXPECT_NE(flags.find(" hg"), std::string::npos) << "VmFlags:" << flags;
#endif
}
