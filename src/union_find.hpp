// Internal: union-find (disjoint sets) over indices, with path halving.
#pragma once

#include <algorithm>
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
};

}  // namespace molmra::detail
