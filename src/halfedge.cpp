#include <algorithm>
#include <cstdint>
#include <molmra/error.hpp>
#include <molmra/halfedge.hpp>

#include "edge_map.hpp"

namespace molmra {

Connectivity::Connectivity(Index num_vertices, const std::vector<Face>& faces)
    : out_(num_vertices, kInvalid) {
    if (faces.size() >= kInvalid / 4)
        fail<MeshError>("connectivity: too many faces for 32-bit half-edge indices");
    corner_.resize(4 * faces.size());
    opp_.assign(4 * faces.size(), kInvalid);
    for (Index f = 0; f < faces.size(); ++f) {
        for (int i = 0; i < 3; ++i) {
            const Index a = faces[f][i], b = faces[f][(i + 1) % 3];
            if (a >= num_vertices || b >= num_vertices)
                fail<MeshError>("connectivity: face ", f, " has an index out of range");
            if (a == b) fail<MeshError>("connectivity: face ", f, " is degenerate");
            corner_[4 * f + i] = a;
        }
        corner_[4 * f + 3] = kInvalid;
    }
    // sort_half_edges() numbers half-edges 3 f + i.
    const auto ours = [](Index h3) { return halfedge(h3 / 3, static_cast<int>(h3 % 3)); };
    const detail::HalfEdgeOrder order = detail::sort_half_edges(faces, num_vertices);
    for (Index g = 0; g < order.num_groups(); ++g) {
        const Index n = order.count(g);
        const Index h0 = ours(order.he[order.start[g]]);
        if (n == 2) {
            const Index h1 = ours(order.he[order.start[g] + 1]);
            if (from(h0) == from(h1))
                fail<MeshError>("connectivity: inconsistent orientation at edge (", from(h0), ", ",
                                to(h0), ")");
            link(h0, h1);
        } else if (n > 2) {
            fail<MeshError>("connectivity: non-manifold edge (", from(h0), ", ", to(h0), ") with ",
                            n, " faces");
        }
    }
    // One outgoing half-edge per vertex; the border one where it exists.
    for (Index h = 0; h < opp_.size(); ++h) {
        if ((h & 3) == 3) continue;
        const Index v = from(h);
        if (out_[v] == kInvalid || opp_[h] == kInvalid) out_[v] = h;
        if (opp_[h] == kInvalid) closed_ = false;
    }
    // Every vertex must be a single fan: count corners reached by rotation.
    Buffer<Index> corners(num_vertices, 0);
    for (const Face& f : faces)
        for (Index c : f) ++corners[c];
    for (Index v = 0; v < num_vertices; ++v) {
        if (out_[v] == kInvalid) continue;
        Index n = 0;
        for_each_outgoing(v, [&](Index) { ++n; });
        if (n != corners[v])
            fail<MeshError>("connectivity: non-manifold vertex ", v, " (", corners[v], " faces, ",
                            n, " in its first fan)");
    }
    val_.assign(num_vertices, 0);
    for (Index v = 0; v < num_vertices; ++v)
        if (out_[v] != kInvalid) val_[v] = corners[v] + (is_border(v) ? 1 : 0);
}

std::vector<Face> Connectivity::live_faces() const {
    std::vector<Face> out;
    out.reserve(num_face_slots());
    for (Index f = 0; f < num_face_slots(); ++f)
        if (face_alive(f)) out.push_back(face(f));
    return out;
}

bool Connectivity::ring(Index v, std::vector<Index>& r) const {
    r.clear();
    ring_any(v, [&](Index w) {
        r.push_back(w);
        return false;
    });
    return !is_border(v);
}

Index Connectivity::find_halfedge(Index v, Index p) const {
    const Index start = out_[v];
    if (start == kInvalid) return kInvalid;
    Index h = start;
    do {
        if (to(h) == p) return h;
        h = rotate_ccw(h);
    } while (h != kInvalid && h != start);
    return kInvalid;
}

bool Connectivity::collapse_ok(Index h, std::span<const Index> ring_of_v) const {
    if (h == kInvalid || (h & 3) == 3 || h >= opp_.size() || !face_alive(face_of(h))) return false;
    const Index v = from(h), p = to(h);
    const Index ho = opp_[h];
    const bool v_border = is_border(v);
    const bool edge_border = ho == kInvalid;
    // A border vertex moves only along the border; an interior edge between two border
    // vertices would pinch the surface.
    if (v_border && !edge_border) return false;
    if (!v_border && edge_border) return false;  // cannot happen on a manifold
    const Index l = to(next(h));
    const Index r = edge_border ? kInvalid : to(next(ho));
    if (l == r) return false;
    // Valences after the collapse: l and r lose one neighbour.
    const Index vl = valence(l);
    if (is_border(l) ? vl <= 2 : vl <= 3) return false;
    if (r != kInvalid) {
        const Index vr = valence(r);
        if (is_border(r) ? vr <= 2 : vr <= 3) return false;
    }
    // Link condition: the common neighbours of v and p are exactly l (and r). p's ring is
    // walked in place (this runs for every collapse tried).
    thread_local std::vector<Index> rv_local;
    std::span<const Index> rv = ring_of_v;
    if (rv.empty()) {
        ring(v, rv_local);
        rv = rv_local;
    }
    const auto shared = [&](Index b) {
        return b != v && b != l && b != r && std::find(rv.begin(), rv.end(), b) != rv.end();
    };
    return !ring_any(p, shared);
}

void Connectivity::set_outgoing(Index v, Index hint) {
    if (hint == kInvalid) {
        out_[v] = kInvalid;
        return;
    }
    // Without borders (collapses and splits keep a closed mesh closed) every half-edge is
    // interior and the rotation below would end back at hint.
    if (closed_) {
        out_[v] = hint;
        return;
    }
    // Rotate clockwise from hint until a border half-edge or back to hint.
    Index h = hint;
    for (;;) {
        const Index o = opp_[h];
        if (o == kInvalid) {
            out_[v] = h;
            return;
        }
        const Index n = next(o);
        if (n == hint) {
            out_[v] = hint;
            return;
        }
        h = n;
    }
}

Connectivity::Collapse Connectivity::collapse(Index h, bool recycle) {
    const Index v = from(h), p = to(h);
    const Index ho = opp_[h];
    const Index f0 = face_of(h);
    const Index f1 = ho == kInvalid ? kInvalid : face_of(ho);
    Collapse c;
    c.v = v;
    c.p = p;
    c.left = to(next(h));
    c.right = ho == kInvalid ? kInvalid : to(next(ho));

    // Rename v -> p in every other face of v.
    {
        const Index start = out_[v];
        Index hv = start;
        do {
            const Index f = face_of(hv);
            if (f != f0 && f != f1) corner_[hv] = p;
            hv = rotate_ccw(hv);
        } while (hv != kInvalid && hv != start);
    }
    // Glue across the dead faces.
    const Index a0 = next(h), b0 = prev(h);
    const Index oa0 = opp_[a0], ob0 = opp_[b0];
    link(oa0, ob0);
    Index oa1 = kInvalid, ob1 = kInvalid;
    if (f1 != kInvalid) {
        const Index a1 = next(ho), b1 = prev(ho);
        oa1 = opp_[a1];
        ob1 = opp_[b1];
        link(oa1, ob1);
    }
    for (Index f : {f0, f1}) {
        if (f == kInvalid) continue;
        for (int i = 0; i < 3; ++i) {
            corner_[4 * f + i] = kInvalid;
            opp_[4 * f + i] = kInvalid;
        }
        if (recycle) free_faces_.push_back(f);
    }
    out_[v] = kInvalid;
    val_[p] = val_[p] + val_[v] - (f1 == kInvalid ? 3 : 4);
    --val_[c.left];
    if (c.right != kInvalid) --val_[c.right];
    val_[v] = 0;
    // New outgoing half-edges for p, left and right.
    // left: oa0 is left->p (outgoing from left) if it exists, else next(ob0).
    set_outgoing(c.left, oa0 != kInvalid ? oa0 : (ob0 != kInvalid ? next(ob0) : kInvalid));
    if (c.right != kInvalid)
        set_outgoing(c.right, oa1 != kInvalid ? oa1 : (ob1 != kInvalid ? next(ob1) : kInvalid));
    // p: ob0 was v->left, renamed p->left.
    Index hp = kInvalid;
    if (ob0 != kInvalid)
        hp = ob0;
    else if (ob1 != kInvalid)
        hp = ob1;
    else if (oa0 != kInvalid)
        hp = next(oa0);
    else if (oa1 != kInvalid)
        hp = next(oa1);
    set_outgoing(p, hp);
    return c;
}

void Connectivity::split(const Collapse& c, const std::vector<Index>& ring, bool closed) {
    const Index v = c.v, p = c.p;
    if (v >= out_.size() || p >= out_.size()) fail<MeshError>("vertex split: index out of range");
    if (out_[v] != kInvalid) fail<MeshError>("vertex split: vertex ", v, " is present already");
    if (out_[p] == kInvalid) fail<MeshError>("vertex split: parent ", p, " is not present");
    const std::size_t n = ring.size();
    std::size_t ip = n;
    for (std::size_t i = 0; i < n; ++i)
        if (ring[i] == p) ip = i;
    if (ip == n || n < 2) fail<MeshError>("vertex split: parent ", p, " is not in the ring of ", v);
    const Index l = ring[(ip + 1) % n];
    if (l != c.left) fail<MeshError>("vertex split: left vertex mismatch for ", v);
    if (closed && ring[(ip + n - 1) % n] != c.right)
        fail<MeshError>("vertex split: right vertex mismatch for ", v);
    if (!closed && (ip != 0 || c.right != kInvalid))
        fail<MeshError>("vertex split: border record mismatch for ", v);

    // Faces (p, a, b) for ring pairs (a, b) not containing p become (v, a, b).
    const std::size_t npairs = closed ? n : n - 1;
    std::vector<Index> renamed;  // half-edge from v (after renaming) in each renamed face
    renamed.reserve(npairs);
    Index first_vl = kInvalid, last_rv = kInvalid;
    for (std::size_t i = 0; i < npairs; ++i) {
        const Index a = ring[i], b = ring[(i + 1) % n];
        if (a == p || b == p) continue;
        const Index hab = find_halfedge(a, b);
        if (hab == kInvalid) fail<MeshError>("vertex split: edge (", a, ", ", b, ") not found");
        const Index hc = next(hab);  // b -> third
        if (to(hc) != p)
            fail<MeshError>("vertex split: face (", a, ", ", b, ") does not contain ", p);
        const Index hpv = prev(hab);  // third -> a, from p
        renamed.push_back(hpv);
        if (a == l) first_vl = hpv;      // v -> l
        if (b == c.right) last_rv = hc;  // r -> v
    }
    for (Index hpv : renamed) corner_[hpv] = v;

    auto new_face = [&](Index a, Index b, Index d) {
        Index f;
        if (!free_faces_.empty()) {
            f = free_faces_.back();
            free_faces_.pop_back();
        } else {
            f = num_face_slots();
            corner_.resize(corner_.size() + 4, kInvalid);
            opp_.resize(opp_.size() + 4, kInvalid);
        }
        corner_[4 * f] = a;
        corner_[4 * f + 1] = b;
        corner_[4 * f + 2] = d;
        for (int i = 0; i < 3; ++i) opp_[4 * f + i] = kInvalid;
        return f;
    };
    // f0 = (v, p, l): e0 = v->p, e1 = p->l, e2 = l->v.
    const Index f0 = new_face(v, p, l);
    const Index e0 = halfedge(f0, 0), e1 = e0 + 1, e2 = e0 + 2;
    // e2 pairs with the renamed face's v->l; e1 with that half-edge's former opposite (l->p).
    if (first_vl != kInvalid) {
        const Index olp = opp_[first_vl];
        link(e2, first_vl);
        if (olp != kInvalid) link(e1, olp);
    } else {
        // no renamed face after l (border ear): p->l's opposite is the half-edge l->p.
        const Index hlp = find_halfedge(l, p);
        // find_halfedge may return e-half-edges of the new face itself only for p->l; l->p
        // lies in another face.
        if (hlp != kInvalid && face_of(hlp) != f0) link(e1, hlp);
    }
    if (closed) {
        const Index r = c.right;
        const Index f1 = new_face(p, v, r);
        const Index g0 = halfedge(f1, 0), g1 = g0 + 1, g2 = g0 + 2;  // p->v, v->r, r->p
        link(e0, g0);
        if (last_rv == kInvalid)
            fail<MeshError>("vertex split: no face before the right vertex of ", v);
        const Index opr = opp_[last_rv];
        link(g1, last_rv);
        if (opr != kInvalid) link(g2, opr);
        set_outgoing(r, g2);
    }
    set_outgoing(v, e0);
    set_outgoing(p, e1);
    set_outgoing(l, e2);
    val_[v] = static_cast<Index>(n);
    val_[p] = val_[p] + 1 - static_cast<Index>(n) + (closed ? 3 : 2);
    ++val_[l];
    if (closed) ++val_[c.right];
}

}  // namespace molmra
