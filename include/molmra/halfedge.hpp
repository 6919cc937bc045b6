/// @file halfedge.hpp
/// @brief Compact half-edge connectivity over a Mesh's faces: fast 1-ring traversal,
/// half-edge collapse and its inverse, the vertex split.
///
/// Half-edge `h = 4 f + i` (i = 0, 1, 2) runs from corner i of face f to corner (i + 1) % 3;
/// slot 4 f + 3 is padding, so that navigation needs shifts and masks instead of divisions
/// by 3. The structure is a class because its state is reused across many operations.
#pragma once

#include <molmra/buffer.hpp>
#include <molmra/mesh.hpp>
#include <span>
#include <vector>

namespace molmra {

class Connectivity {
public:
    /// Builds the connectivity of @p faces over @p num_vertices vertices. Precondition: the
    /// faces form an oriented 2-manifold (validate()); throws MeshError otherwise.
    Connectivity(Index num_vertices, const std::vector<Face>& faces);

    Index num_vertices() const { return static_cast<Index>(out_.size()); }
    /// Face slots, including dead ones (collapsed faces are marked with kInvalid corners).
    Index num_face_slots() const { return static_cast<Index>(corner_.size() / 4); }
    Face face(Index f) const { return {corner_[4 * f], corner_[4 * f + 1], corner_[4 * f + 2]}; }
    bool face_alive(Index f) const { return corner_[4 * f] != kInvalid; }
    /// Live faces, in slot order.
    std::vector<Face> live_faces() const;

    // Half-edge navigation.
    /// The half-edge from corner @p i (0, 1 or 2) of face @p f.
    static Index halfedge(Index f, int i) { return 4 * f + static_cast<Index>(i); }
    static Index face_of(Index h) { return h >> 2; }
    // (a mask and a select: these run billions of times in a decomposition)
    static Index next(Index h) { return (h & 3) == 2 ? h - 2 : h + 1; }
    static Index prev(Index h) { return (h & 3) == 0 ? h + 2 : h - 1; }
    Index from(Index h) const { return corner_[h]; }
    Index to(Index h) const { return corner_[next(h)]; }
    Index opposite(Index h) const { return opp_[h]; }

    /// One outgoing half-edge of @p v (kInvalid for an isolated or removed vertex). For a
    /// border vertex it is the outgoing border half-edge, so that ccw rotation covers the fan.
    Index outgoing(Index v) const { return out_[v]; }
    bool is_alive(Index v) const { return out_[v] != kInvalid; }
    bool is_border(Index v) const { return out_[v] != kInvalid && opp_[out_[v]] == kInvalid; }
    /// Next outgoing half-edge counter-clockwise around from(h), or kInvalid at a border.
    Index rotate_ccw(Index h) const { return opp_[prev(h)]; }

    /// Calls f(h) for every outgoing half-edge of @p v in counter-clockwise order.
    template <class F>
    void for_each_outgoing(Index v, F&& f) const {
        const Index start = out_[v];
        if (start == kInvalid) return;
        Index h = start;
        do {
            f(h);
            h = rotate_ccw(h);
        } while (h != kInvalid && h != start);
    }

    /// Visits the ordered (ccw) 1-ring of @p v as ring() lists it, calling stop(w) for each
    /// neighbour w until it returns true; returns whether it did.
    template <class F>
    bool ring_any(Index v, F&& stop) const {
        const Index start = out_[v];
        if (start == kInvalid) return false;
        Index h = start, last = start;
        do {
            if (stop(to(h))) return true;
            last = h;
            h = rotate_ccw(h);
        } while (h != kInvalid && h != start);
        // A border vertex's ring ends with the far end of its last face.
        return h == kInvalid && stop(from(prev(last)));
    }

    /// Ordered (ccw) 1-ring of @p v into @p ring; returns true if it is closed (interior
    /// vertex), false for a border vertex (the ring then runs from the first to the last
    /// border neighbour).
    bool ring(Index v, std::vector<Index>& ring) const;
    /// Valence (number of 1-ring neighbours), maintained by collapse() and split(): O(1).
    Index valence(Index v) const { return val_[v]; }

    /// Outgoing half-edge v -> p, or kInvalid if they are not adjacent.
    Index find_halfedge(Index v, Index p) const;

    /// True if the half-edge collapse of from(h) into to(h) keeps a 2-manifold: the link
    /// condition holds, a border vertex moves only along the border, and the result is not
    /// smaller than a tetrahedron. Geometry is not checked. @p ring_of_v, if not empty, is the
    /// ring of from(h) as ring() returns it (saves recomputing it).
    bool collapse_ok(Index h, std::span<const Index> ring_of_v = {}) const;

    /// The record of a collapse, enough for split().
    struct Collapse {
        Index v = kInvalid, p = kInvalid, left = kInvalid, right = kInvalid;
    };
    /// Collapses from(h) into to(h). Precondition: collapse_ok(h). Faces (v, p, left) and
    /// (p, v, right) die; every other face of v now uses p.
    /// With @p recycle false the dead faces are not queued for reuse by split(), so that
    /// collapses whose 1-rings are far apart may run concurrently (decompose() does this).
    Collapse collapse(Index h, bool recycle = true);

    /// Inverse of collapse(): re-inserts the removed vertex c.v, given its ordered ccw ring
    /// in the fine mesh (closed or not) as recorded before the collapse. Throws MeshError
    /// if the record does not fit the current connectivity.
    void split(const Collapse& c, const std::vector<Index>& ring, bool closed);

private:
    void set_outgoing(Index v, Index hint);
    void link(Index a, Index b) {
        if (a != kInvalid) opp_[a] = b;
        if (b != kInvalid) opp_[b] = a;
    }
    Buffer<Index> corner_;  // 4 per face: the corners, then kInvalid
    Buffer<Index> opp_;     // 4 per face, like corner_
    Buffer<Index> out_;
    Buffer<Index> val_;
    std::vector<Index> free_faces_;
    bool closed_ = true;  // no border half-edge (then set_outgoing() needs no rotation)
};

}  // namespace molmra
