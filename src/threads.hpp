// Internal: the one rule for the `threads` field of the options structs.
#pragma once

#include <omp.h>

#include <cstddef>
#include <vector>

namespace molmra::detail {

/// Threads to use for an option value: @p requested if positive, else all cores (0 means
/// all cores throughout the library).
inline int thread_count(int requested) {
    return requested > 0 ? requested : omp_get_max_threads();
}

/// @p parts runs of @p n items as equal as can be: run t is [cut[t], cut[t + 1]).
inline std::vector<std::size_t> even_cuts(std::size_t n, int parts) {
    std::vector<std::size_t> cut(static_cast<std::size_t>(parts) + 1);
    for (std::size_t t = 0; t < cut.size(); ++t) cut[t] = n * t / static_cast<std::size_t>(parts);
    return cut;
}

}  // namespace molmra::detail
