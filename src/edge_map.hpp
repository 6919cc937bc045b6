// Internal: an undirected edge table built by sorting half-edges.
#pragma once

#include <algorithm>
#include <cstdint>
#include <iterator>
#include <molmra/buffer.hpp>
#include <molmra/mesh.hpp>
#include <span>
#include <vector>

namespace molmra::detail {

/// Stable sort of a[0 .. n) by the 64-bit key `key(element)`: LSD radix sort on 8-bit
/// digits (digits equal in every key are skipped), std::stable_sort for small inputs.
/// @p tmp is scratch space for n elements.
template <class T, class Key>
void radix_sort_by_key(T* a, std::size_t n, T* tmp, Key&& key) {
    if (n < 256) {
        std::stable_sort(a, a + n, [&](const T& x, const T& y) { return key(x) < key(y); });
        return;
    }
    std::uint64_t any = 0, all = ~std::uint64_t{0};
    for (std::size_t i = 0; i < n; ++i) {
        any |= key(a[i]);
        all &= key(a[i]);
    }
    const std::uint64_t varying = any ^ all;
    T *src = a, *dst = tmp;
    std::size_t count[256];
    for (int shift = 0; shift < 64; shift += 8) {
        if (((varying >> shift) & 0xff) == 0) continue;
        std::fill(std::begin(count), std::end(count), std::size_t{0});
        for (std::size_t i = 0; i < n; ++i) ++count[(key(src[i]) >> shift) & 0xff];
        std::size_t sum = 0;
        for (auto& c : count) {
            const std::size_t k = c;
            c = sum;
            sum += k;
        }
        for (std::size_t i = 0; i < n; ++i) dst[count[(key(src[i]) >> shift) & 0xff]++] = src[i];
        std::swap(src, dst);
    }
    if (src != a) std::copy_n(src, n, a);
}

/// The same for a whole vector.
template <class T, class A, class Key>
void radix_sort_by_key(std::vector<T, A>& a, Key&& key) {
    std::vector<T, A> tmp(a.size());
    radix_sort_by_key(a.data(), a.size(), tmp.data(), key);
}

/// Half-edges grouped by undirected edge, see sort_half_edges().
struct HalfEdgeOrder {
    Buffer<Index> he;     ///< half-edge ids, grouped by edge
    Buffer<Index> start;  ///< group g is he[start[g] .. start[g + 1])
    Index num_groups() const { return static_cast<Index>(start.size() - 1); }
    Index count(Index g) const { return start[g + 1] - start[g]; }
};

/// The half-edges h = 3 f + i (from corner i of face f to corner (i + 1) % 3) of @p faces,
/// except those with equal end points, ordered by undirected edge (lower end point, then
/// higher end point) and, within an edge, by h. A counting sort on the lower end point
/// followed by tiny per-vertex sorts: two passes over the data instead of a full sort.
/// Precondition: every index is below @p num_vertices.
inline HalfEdgeOrder sort_half_edges(std::span<const Face> faces, Index num_vertices) {
    Buffer<Index> start(static_cast<std::size_t>(num_vertices) + 1, 0);
    for (const Face& f : faces)
        for (int i = 0; i < 3; ++i) {
            const Index a = f[i], b = f[(i + 1) % 3];
            if (a != b) ++start[std::min(a, b) + 1];
        }
    for (Index v = 0; v < num_vertices; ++v) start[v + 1] += start[v];
    struct Entry {
        Index other, h;
    };
    Buffer<Entry> bucket(start[num_vertices]);
    for (Index f = 0; f < faces.size(); ++f)
        for (Index i = 0; i < 3; ++i) {
            const Index a = faces[f][i], b = faces[f][(i + 1) % 3];
            if (a == b) continue;
            // start[lower] is used as the fill pointer here and restored below.
            bucket[start[std::min(a, b)]++] = {std::max(a, b), 3 * f + i};
        }
    for (Index v = num_vertices; v > 0; --v) start[v] = start[v - 1];
    start[0] = 0;
    HalfEdgeOrder out;
    out.he.reserve(bucket.size());
    out.start.reserve(bucket.size() / 2 + 2);
    // Within a vertex's bucket (a handful of entries), stable insertion sort by the other
    // end point; h order is kept for equal end points.
    for (Index v = 0; v < num_vertices; ++v) {
        Entry* first = bucket.data() + start[v];
        Entry* last = bucket.data() + start[v + 1];
        if (last - first > 32) {
            std::stable_sort(first, last,
                             [](const Entry& x, const Entry& y) { return x.other < y.other; });
        } else {
            for (Entry* i = first + 1; i < last; ++i) {
                const Entry e = *i;
                Entry* j = i;
                for (; j > first && (j - 1)->other > e.other; --j) *j = *(j - 1);
                *j = e;
            }
        }
        for (Entry* i = first; i < last; ++i) {
            if (i == first || i->other != (i - 1)->other)
                out.start.push_back(static_cast<Index>(out.he.size()));
            out.he.push_back(i->h);
        }
    }
    out.start.push_back(static_cast<Index>(out.he.size()));
    return out;
}

/// The half-edges of a face list, grouped by undirected edge. Keeps a reference to the
/// faces, which must outlive the table.
class EdgeTable {
public:
    struct HalfEdge {
        std::uint64_t key;  // (min << 32) | max
        Index face;
        bool forward;  // from min to max
    };

    explicit EdgeTable(const std::vector<Face>& faces) : faces_(faces) {
        Index nv = 0;
        for (const Face& f : faces) nv = std::max({nv, f[0] + 1, f[1] + 1, f[2] + 1});
        order_ = sort_half_edges(faces, nv);
    }

    static std::uint64_t make_key(Index a, Index b) {
        if (a > b) std::swap(a, b);
        return (static_cast<std::uint64_t>(a) << 32) | b;
    }

    Index num_edges() const { return order_.num_groups(); }
    Index count_with(std::uint32_t n) const {
        Index c = 0;
        for (Index g = 0; g < order_.num_groups(); ++g) c += order_.count(g) == n;
        return c;
    }
    Index count_more_than(std::uint32_t n) const {
        Index c = 0;
        for (Index g = 0; g < order_.num_groups(); ++g) c += order_.count(g) > n;
        return c;
    }
    /// Edges with two faces whose half-edges run the same way.
    Index count_inconsistent() const {
        Index c = 0;
        for (Index g = 0; g < order_.num_groups(); ++g)
            if (order_.count(g) == 2 &&
                half_edge(order_.start[g]).forward == half_edge(order_.start[g] + 1).forward)
                ++c;
        return c;
    }
    /// Calls f(half_edge_0, half_edge_1) for every edge with exactly two faces.
    template <class F>
    void for_each_manifold_edge(F&& f) const {
        for (Index g = 0; g < order_.num_groups(); ++g)
            if (order_.count(g) == 2) f(half_edge(order_.start[g]), half_edge(order_.start[g] + 1));
    }
    /// Calls f(face0, face1) for every edge with exactly two faces.
    template <class F>
    void for_each_manifold_pair(F&& f) const {
        for_each_manifold_edge([&](const HalfEdge& x, const HalfEdge& y) { f(x.face, y.face); });
    }
    /// The grouping itself.
    const HalfEdgeOrder& order() const { return order_; }

private:
    HalfEdge half_edge(Index k) const {
        const Index h = order_.he[k], f = h / 3, i = h % 3;
        const Index a = faces_[f][i], b = faces_[f][(i + 1) % 3];
        return {make_key(a, b), f, a < b};
    }

    const std::vector<Face>& faces_;
    HalfEdgeOrder order_;
};

}  // namespace molmra::detail
