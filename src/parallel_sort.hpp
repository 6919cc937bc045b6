// Internal: sorting large arrays with threads (the merge stages of surface()).
#pragma once

#include <omp.h>

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

#include "threads.hpp"

namespace molmra::detail {

// std::sort on `threads` chunks in parallel, then pairwise merges (the same result as
// std::sort for a strict total order).
template <class T>
void parallel_sort(std::vector<T>& v, int threads) {
    const std::size_t n = v.size();
    const int parts = std::min(threads, 16);
    if (parts < 2 || n < 65536) {
        std::sort(v.begin(), v.end());
        return;
    }
    const std::vector<std::size_t> cut = even_cuts(n, parts);
    const auto at = [&](int c) {
        return v.begin() +
               static_cast<std::ptrdiff_t>(cut[static_cast<std::size_t>(std::min(c, parts))]);
    };
#pragma omp parallel for schedule(static, 1) num_threads(parts)
    for (int c = 0; c < parts; ++c) std::sort(at(c), at(c + 1));
    for (int w = 1; w < parts; w *= 2) {
#pragma omp parallel for schedule(static, 1) num_threads(parts)
        for (int c = 0; c < parts; c += 2 * w)
            if (c + w < parts) std::inplace_merge(at(c), at(c + w), at(c + 2 * w));
    }
}

// A (key, value) pair ordered as std::pair, but trivial: a FillVector of them is left
// uninitialised by resize() (std::pair's constructor zeroes it), for arrays filled in parallel.
struct KeyValue {
    std::uint64_t first;
    std::uint32_t second;
    friend bool operator<(const KeyValue& a, const KeyValue& b) {
        return a.first < b.first || (a.first == b.first && a.second < b.second);
    }
};

// Sorts (key, value) pairs (std::pair<std::uint64_t, std::uint32_t> or KeyValue, in any
// vector) into the order of std::sort: least-significant-digit radix passes of 11 bits over
// the key bits that vary (stable, each part of the array counted and scattered by its own
// thread), then runs of equal keys by value.
template <class Pairs>
void sort_pairs(Pairs& v, int threads) {
    using Pair = typename Pairs::value_type;
    static_assert(std::is_same_v<decltype(Pair::first), std::uint64_t> &&
                  std::is_same_v<decltype(Pair::second), std::uint32_t>);
    const std::size_t n = v.size();
    const int parts = std::max(1, std::min(threads, 16));
    if (n < 65536) {
        std::sort(v.begin(), v.end());
        return;
    }
    std::uint64_t lo = ~std::uint64_t{0}, hi = 0;
#pragma omp parallel for schedule(static) num_threads(parts) reduction(min : lo) reduction(max : hi)
    for (std::size_t q = 0; q < n; ++q) {
        lo = std::min(lo, v[q].first);
        hi = std::max(hi, v[q].first);
    }
    constexpr int kBits = 11;
    constexpr std::size_t kDigits = std::size_t{1} << kBits;
    const int passes = (static_cast<int>(std::bit_width(hi - lo)) + kBits - 1) / kBits;
    const std::vector<std::size_t> cut = even_cuts(n, parts);
    // The passes go back and forth between v and a scratch array that is never initialised
    // (each pass constructs every element in place before the next reads it; Pair is
    // trivially destructible, so nothing is to be destroyed). Its pages are first touched
    // by the parallel scatter.
    static_assert(std::is_trivially_destructible_v<Pair>);
    struct Free {
        void operator()(Pair* p) const { std::free(p); }
    };
    const std::unique_ptr<Pair, Free> scratch(static_cast<Pair*>(std::malloc(n * sizeof(Pair))));
    if (!scratch) throw std::bad_alloc();
    Pair* src = v.data();
    Pair* dst = scratch.get();
    std::vector<std::size_t> at(static_cast<std::size_t>(parts) * kDigits);
    for (int pass = 0; pass < passes; ++pass) {
        const int shift = kBits * pass;
        auto digit = [&](const Pair& e) {
            return static_cast<std::size_t>(((e.first - lo) >> shift) & (kDigits - 1));
        };
        std::fill(at.begin(), at.end(), 0);
#pragma omp parallel for schedule(static, 1) num_threads(parts)
        for (int t = 0; t < parts; ++t) {
            std::size_t* count = at.data() + static_cast<std::size_t>(t) * kDigits;
            for (std::size_t q = cut[static_cast<std::size_t>(t)];
                 q < cut[static_cast<std::size_t>(t) + 1]; ++q)
                ++count[digit(src[q])];
        }
        // Where each part's run of each digit starts: by digit, then part.
        std::size_t sum = 0;
        for (std::size_t d = 0; d < kDigits; ++d)
            for (std::size_t t = 0; t < static_cast<std::size_t>(parts); ++t) {
                const std::size_t c = at[t * kDigits + d];
                at[t * kDigits + d] = sum;
                sum += c;
            }
#pragma omp parallel for schedule(static, 1) num_threads(parts)
        for (int t = 0; t < parts; ++t) {
            std::size_t* next = at.data() + static_cast<std::size_t>(t) * kDigits;
            for (std::size_t q = cut[static_cast<std::size_t>(t)];
                 q < cut[static_cast<std::size_t>(t) + 1]; ++q)
                ::new (static_cast<void*>(dst + next[digit(src[q])]++)) Pair(src[q]);
        }
        std::swap(src, dst);
    }
    if (src != v.data()) {  // an odd number of passes: the result is in the scratch array
#pragma omp parallel for schedule(static) num_threads(parts)
        for (std::size_t q = 0; q < n; ++q) v[q] = src[q];
    }
    for (std::size_t q = 0; q + 1 < n;) {
        std::size_t e = q + 1;
        while (e < n && v[e].first == v[q].first) ++e;
        if (e - q > 1)
            std::sort(v.begin() + static_cast<std::ptrdiff_t>(q),
                      v.begin() + static_cast<std::ptrdiff_t>(e));
        q = e;
    }
}

}  // namespace molmra::detail
