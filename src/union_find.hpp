// Internal: union-find (disjoint sets) over indices, with path halving.
#pragma once

#include <algorithm>
#include <atomic>
#include <molmra/mesh.hpp>
#include <numeric>
#include <vector>

namespace molmra::detail {

/// Disjoint sets over 0..n-1; the representative of a set is its smallest element.
struct UnionFind {
    std::vector<Index> parent;
    explicit UnionFind(std::size_t n) : parent(n) {
        std::iota(parent.begin(), parent.end(), Index{0});
    }
    Index find(Index x) {
        while (parent[x] != x) {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        return x;
    }
    void unite(Index a, Index b) {
        a = find(a);
        b = find(b);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
    /// unite() that many threads may call at once (lock-free: a root is linked under the
    /// smaller one by compare-and-swap, and paths are halved to ancestors only). The sets,
    /// and their representatives, are those of the same unions made one by one; find() is
    /// safe again once the threads are joined.
    void unite_concurrent(Index a, Index b) {
        for (;;) {
            a = find_concurrent(a);
            b = find_concurrent(b);
            if (a == b) return;
            if (a < b) std::swap(a, b);
            Index root = a;
            if (std::atomic_ref<Index>(parent[a]).compare_exchange_weak(
                    root, b, std::memory_order_acq_rel, std::memory_order_acquire))
                return;
        }
    }
    /// find() that many threads may call at once, also during unite_concurrent().
    Index find_concurrent(Index x) {
        for (;;) {
            std::atomic_ref<Index> px(parent[x]);
            const Index p = px.load(std::memory_order_acquire);
            if (p == x) return x;
            const Index g = std::atomic_ref<Index>(parent[p]).load(std::memory_order_acquire);
            // g is an ancestor of x: a valid parent whatever the other threads did meanwhile.
            Index seen = p;
            if (g != p) px.compare_exchange_weak(seen, g, std::memory_order_acq_rel);
            x = g;
        }
    }
};

}  // namespace molmra::detail
