// Internal: compressed rows (CSR), the one build of "items grouped by row" in the library.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace molmra::detail {

/// Groups items by row: row r's items end up in items[start[r] .. start[r + 1]), in the
/// order in which they were given. @p pairs is called twice (to count, then to fill) with an
/// `emit(row, item)` callback, and must emit the same pairs in the same order both times;
/// every row must be below @p rows. @p start gets rows + 1 entries.
template <class Item, class Pairs>
void build_rows(std::size_t rows, Pairs&& pairs, std::vector<std::uint32_t>& start,
                std::vector<Item>& items) {
    start.assign(rows + 1, 0);
    pairs([&](std::size_t row, const Item&) { ++start[row + 1]; });
    for (std::size_t r = 0; r < rows; ++r) start[r + 1] += start[r];
    items.resize(start[rows]);
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    pairs([&](std::size_t row, const Item& item) { items[fill[row]++] = item; });
}

}  // namespace molmra::detail
