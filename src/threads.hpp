// Internal: the one rule for the `threads` field of the options structs.
#pragma once

#include <omp.h>

namespace molmra::detail {

/// Threads to use for an option value: @p requested if positive, else all cores (0 means
/// all cores throughout the library).
inline int thread_count(int requested) {
    return requested > 0 ? requested : omp_get_max_threads();
}

}  // namespace molmra::detail
