// Internal: an undirected edge table built by sorting half-edges.
#pragma once

#include <molmra/mesh.hpp>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace molmra::detail {

/// Sorted table of the directed half-edges of a face list, grouped by undirected edge.
class EdgeTable {
public:
    struct HalfEdge {
        std::uint64_t key;  // (min << 32) | max
        Index face;
        bool forward;  // from min to max
    };

    explicit EdgeTable(const std::vector<Face>& faces) {
        hes_.reserve(faces.size() * 3);
        for (Index f = 0; f < faces.size(); ++f)
            for (int i = 0; i < 3; ++i) {
                const Index a = faces[f][i], b = faces[f][(i + 1) % 3];
                if (a == b) continue;
                hes_.push_back({make_key(a, b), f, a < b});
            }
        std::sort(hes_.begin(), hes_.end(), [](const HalfEdge& x, const HalfEdge& y) {
            return x.key < y.key || (x.key == y.key && x.face < y.face);
        });
        for (std::size_t i = 0; i < hes_.size();) {
            std::size_t j = i;
            while (j < hes_.size() && hes_[j].key == hes_[i].key) ++j;
            groups_.push_back({static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j - i)});
            i = j;
        }
    }

    static std::uint64_t make_key(Index a, Index b) {
        if (a > b) std::swap(a, b);
        return (static_cast<std::uint64_t>(a) << 32) | b;
    }

    Index num_edges() const { return static_cast<Index>(groups_.size()); }
    Index count_with(std::uint32_t n) const {
        Index c = 0;
        for (const auto& g : groups_) c += g.count == n;
        return c;
    }
    Index count_more_than(std::uint32_t n) const {
        Index c = 0;
        for (const auto& g : groups_) c += g.count > n;
        return c;
    }
    Index count_inconsistent() const {
        Index c = 0;
        for (const auto& g : groups_)
            if (g.count == 2 && hes_[g.first].forward == hes_[g.first + 1].forward) ++c;
        return c;
    }
    /// Number of faces on the undirected edge (a, b); 0 if absent.
    std::uint32_t faces_on(Index a, Index b) const {
        const std::uint64_t k = make_key(a, b);
        auto it = std::lower_bound(groups_.begin(), groups_.end(), k,
                                   [&](const Group& g, std::uint64_t key) { return hes_[g.first].key < key; });
        if (it == groups_.end() || hes_[it->first].key != k) return 0;
        return it->count;
    }
    bool is_manifold(Index a, Index b) const { return faces_on(a, b) == 2; }
    /// Calls f(face0, face1) for every edge with exactly two faces.
    template <class F>
    void for_each_manifold_pair(F&& f) const {
        for (const auto& g : groups_)
            if (g.count == 2) f(hes_[g.first].face, hes_[g.first + 1].face);
    }
    /// Calls f(first, count) with the group's half-edge range for every edge.
    template <class F>
    void for_each_group(F&& f) const {
        for (const auto& g : groups_) f(&hes_[g.first], g.count);
    }

private:
    struct Group {
        std::uint32_t first, count;
    };
    std::vector<HalfEdge> hes_;
    std::vector<Group> groups_;
};

}  // namespace molmra::detail
