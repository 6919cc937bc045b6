// Internal: compressed rows (CSR), the one build of "items grouped by row" in the library.
#pragma once

#include <omp.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "fill_vector.hpp"
#include "threads.hpp"

namespace molmra::detail {

/// Groups items by row: row r's items end up in items[start[r] .. start[r + 1]), in the
/// order in which they were given. @p pairs is called to count, then to fill, with an
/// `emit(row, item)` callback, and must emit the same pairs in the same order every time;
/// every row must be below @p rows. @p start gets rows + 1 entries. With @p spare > 0 each row
/// also gets that many unfilled slots after its items (room to grow in place).
///
/// With @p threads > 1 each thread owns a run of rows and calls @p pairs itself (twice),
/// keeping the pairs of its rows: @p pairs must then be safe to call from several threads at
/// once (read-only). The result is the same for any number of threads.
template <class Item, class Pairs, class ItemAlloc>
void build_rows(std::size_t rows, Pairs&& pairs, std::vector<std::uint32_t>& start,
                std::vector<Item, ItemAlloc>& items, int threads = 1, std::uint32_t spare = 0) {
    start.resize(rows + 1);
    start[0] = 0;
    const int nt = rows < 4096 ? 1 : std::max(threads, 1);
    const std::vector<std::size_t> cut = even_cuts(rows, nt);
    FillVector<std::uint32_t> fill(rows);
#pragma omp parallel num_threads(nt)
    {
        const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
        const std::size_t lo = cut[t], hi = cut[t + 1];
        std::fill(start.begin() + static_cast<std::ptrdiff_t>(lo) + 1,
                  start.begin() + static_cast<std::ptrdiff_t>(hi) + 1, 0u);
#pragma omp barrier
        pairs([&](std::size_t row, const Item&) {
            if (row >= lo && row < hi) ++start[row + 1];
        });
#pragma omp barrier
        // By the calling thread (not any one, as `single` would): the items then come from
        // its heap, where memory freed by the earlier stages of a pipeline waits to be
        // reused, rather than from fresh pages mapped for another thread (the first touch of
        // fresh pages costs microseconds each on virtual machines).
#pragma omp master
        {
            for (std::size_t r = 0; r < rows; ++r) start[r + 1] += start[r] + spare;
            items.resize(start[rows]);
        }
#pragma omp barrier
        std::copy(start.begin() + static_cast<std::ptrdiff_t>(lo),
                  start.begin() + static_cast<std::ptrdiff_t>(hi),
                  fill.begin() + static_cast<std::ptrdiff_t>(lo));
        pairs([&](std::size_t row, const Item& item) {
            if (row >= lo && row < hi) items[fill[row]++] = item;
        });
    }
}

/// Groups items by row in one pass, for rows whose items are found by a query (each row
/// worked out once; build_rows() would call its pairs twice per thread). Each thread calls
/// @p fill(row, out) for the rows of its run, in order, and fill appends that row's items to
/// `out` (a std::vector<Item> of the thread's own, which may already hold earlier rows); the
/// runs are then copied into place. Row r's items end up in items[start[r] .. start[r + 1]),
/// in the order fill gave them; the result is the same for any number of threads.
template <class Item, class Fill, class ItemAlloc>
void build_rows_in_runs(std::size_t rows, Fill&& fill, std::vector<std::uint32_t>& start,
                        std::vector<Item, ItemAlloc>& items, int threads) {
    const int parts = std::max(threads, 1);
    const std::vector<std::size_t> cut = even_cuts(rows, parts);
    std::vector<std::vector<Item>> part(static_cast<std::size_t>(parts));
    start.assign(rows + 1, 0);
#pragma omp parallel for schedule(static, 1) num_threads(parts)
    for (int t = 0; t < parts; ++t) {
        std::vector<Item>& out = part[static_cast<std::size_t>(t)];
        for (std::size_t r = cut[static_cast<std::size_t>(t)];
             r < cut[static_cast<std::size_t>(t) + 1]; ++r) {
            const std::size_t before = out.size();
            fill(r, out);
            start[r + 1] = static_cast<std::uint32_t>(out.size() - before);  // count for now
        }
    }
    for (std::size_t r = 0; r < rows; ++r) start[r + 1] += start[r];
    items.resize(start[rows]);
#pragma omp parallel for schedule(static, 1) num_threads(parts)
    for (int t = 0; t < parts; ++t) {
        const std::vector<Item>& out = part[static_cast<std::size_t>(t)];
        std::copy(out.begin(), out.end(), items.begin() + start[cut[static_cast<std::size_t>(t)]]);
    }
}

}  // namespace molmra::detail
