// Internal: an undirected edge table built by sorting half-edges.
#pragma once

#include <molmra/mesh.hpp>

#include <algorithm>
#include <cstdint>
#include <iterator>
#include <vector>

namespace molmra::detail {

/// Stable sort of @p a by the 64-bit key `key(element)`: LSD radix sort on 8-bit digits
/// (digits equal in every key are skipped), std::stable_sort for small inputs.
template <class T, class Key>
void radix_sort_by_key(std::vector<T>& a, Key&& key) {
    if (a.size() < 256) {
        std::stable_sort(a.begin(), a.end(), [&](const T& x, const T& y) { return key(x) < key(y); });
        return;
    }
    std::uint64_t any = 0, all = ~std::uint64_t{0};
    for (const T& x : a) {
        any |= key(x);
        all &= key(x);
    }
    const std::uint64_t varying = any ^ all;
    std::vector<T> tmp(a.size());
    std::size_t count[256];
    for (int shift = 0; shift < 64; shift += 8) {
        if (((varying >> shift) & 0xff) == 0) continue;
        std::fill(std::begin(count), std::end(count), std::size_t{0});
        for (const T& x : a) ++count[(key(x) >> shift) & 0xff];
        std::size_t sum = 0;
        for (auto& c : count) {
            const std::size_t n = c;
            c = sum;
            sum += n;
        }
        for (const T& x : a) tmp[count[(key(x) >> shift) & 0xff]++] = x;
        a.swap(tmp);
    }
}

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
        // Stable: inside a group, half-edges stay in face order.
        radix_sort_by_key(hes_, [](const HalfEdge& h) { return h.key; });
        groups_.reserve(hes_.size() / 2 + 1);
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
    /// Calls f(half_edge_0, half_edge_1) for every edge with exactly two faces.
    template <class F>
    void for_each_manifold_edge(F&& f) const {
        for (const auto& g : groups_)
            if (g.count == 2) f(hes_[g.first], hes_[g.first + 1]);
    }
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
