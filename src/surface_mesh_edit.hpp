// Internal: triangle-mesh editing for the surface clean-up (edge collapse, edge flip, edge
// split) on a closed, oriented 2-manifold, with vertex positions kept as given (on the exact
// surface) and face/vertex adjacency lists.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <molmra/mesh.hpp>
#include <molmra/surface.hpp>
#include <vector>

#include "fill_vector.hpp"

namespace molmra::detail {

/// Per-vertex face lists in one pool (no allocation per vertex): each list has a slot with
/// room for a few more faces; a list that outgrows its slot moves to the end of the pool.
class FaceLists {
public:
    struct Range {
        const Index *b, *e;
        const Index* begin() const { return b; }
        const Index* end() const { return e; }
        std::size_t size() const { return static_cast<std::size_t>(e - b); }
    };
    /// Lists of the faces around each of @p nv vertices (in face order), each with room for
    /// @p spare more; built by @p threads threads.
    void build(const std::vector<Face>& faces, std::size_t nv, std::uint32_t spare, int threads);
    Range operator[](Index v) const {
        const Index* b = pool_.data() + off_[v];
        return {b, b + n_[v]};
    }
    std::uint32_t size(Index v) const { return n_[v]; }
    /// Makes room for @p n faces in v's list (pointers into other lists stay valid only
    /// until the next reserve() or push_back() that needs room).
    void reserve(Index v, std::uint32_t n);
    void push_back(Index v, Index f) {
        if (n_[v] == cap_[v]) reserve(v, 2 * cap_[v] + 4);
        pool_[off_[v] + n_[v]++] = f;
    }
    /// Removes f from v's list (the last face takes its place).
    void remove(Index v, Index f);
    void clear(Index v) { n_[v] = 0; }
    void release() { *this = FaceLists{}; }

private:
    // Filled completely by build(), in parallel (no zeroing pass before).
    FillVector<std::size_t> off_;
    FillVector<std::uint32_t> n_, cap_;
    FillVector<Index> pool_;
};

class MeshEditor {
public:
    std::vector<Vec3> P;
    std::vector<Face> F;
    /// Vertex priority: a collapse removes the lower-priority end point (crease vertices
    /// have priority 1 so that creases survive).
    std::vector<std::uint8_t> prio;
    /// Up to two sphere ids a vertex lies on (kInvalid: unknown, compatible with all). No edit
    /// creates an edge between vertices on disjoint sets of spheres (it would cut a crease).
    std::vector<std::array<std::uint32_t, 2>> tag;
    bool compatible(Index a, Index b) const {
        const auto &x = tag[a], &y = tag[b];
        if (x[0] == kInvalid || y[0] == kInvalid) return true;
        return x[0] == y[0] || x[0] == y[1] || x[1] == y[0] || x[1] == y[1];
    }

    /// If set (one byte per face), collapse() and flip() set to 0xff the bytes of every face
    /// that shares a vertex with a face whose corners they change: the faces whose own
    /// shape, or whose neighbourhood (on which a collapse or flip of theirs depends),
    /// changed. A sweep can then skip faces that failed before and are unchanged since.
    std::vector<unsigned char>* touched = nullptr;
    /// Threads of build() (the edits themselves are sequential).
    int threads = 1;

    /// Builds the vertex-face adjacency (all faces and vertices alive).
    void build();
    /// build() if compact() left the adjacency out of date (collapse() and flip() call it).
    void ensure_built() {
        if (!built_) build();
    }
    bool alive_face(Index f) const { return !fdead_[f]; }
    bool alive_vertex(Index v) const { return !vdead_[v]; }
    /// Collapses edge (a, b) into b (b keeps its position). Checks the link condition and
    /// that no face flips or falls below @p min_angle_after (radians). Returns success.
    bool collapse(Index a, Index b, double min_angle_after);
    /// Flips the edge opposite corner @p corner of face @p f if it improves the minimum angle
    /// of the two faces and does not fold them more than @p max_fold (cosine of the largest
    /// allowed angle between the new normals: flip only if dot >= min(old dot, max_fold)).
    bool flip(Index f, int edge, double min_dot);
    /// Whether flip(f, edge, min_dot) would flip, without changing anything (so threads may
    /// ask at once); false before build().
    bool can_flip(Index f, int edge, double min_dot) const;
    /// triangle_min_sine() of face f.
    double min_sine(Index f) const;
    /// Compacts: removes dead faces and vertices; @p keep receives old -> new vertex
    /// (kInvalid for removed; keep[v] <= v, the order is kept). In place: no new arrays. The
    /// adjacency is rebuilt when next needed (often never).
    void compact(std::vector<Index>& keep);
    std::size_t num_alive_faces() const;
    /// Faces around v (after ensure_built()).
    FaceLists::Range faces_of(Index v) const { return vf_[v]; }

private:
    Vec3 normal(Index a, Index b, Index c) const { return (P[b] - P[a]).cross(P[c] - P[a]); }
    bool has_edge(Index a, Index b) const;
    /// The checks of flip(): true if it would flip, with the face g across the edge and the
    /// corner z of g opposite it.
    bool flip_target(Index f, int edge, double min_dot, Index& g, Index& z) const;
    Index other_face(Index f, Index u, Index v) const;
    void remove_from(Index v, Index f);
    void touch_around(Index f) {
        for (Index v : F[f])
            for (Index g : vf_[v]) (*touched)[g] = 0xff;
    }
    FaceLists vf_;
    std::vector<char> fdead_, vdead_;
    bool built_ = false;
};

/// Sine of the minimum angle of the triangle (a, b, c); 0 for a degenerate one. The minimum
/// angle is at most 60 degrees, so the sine orders triangles as the angle does (comparisons
/// with thresholds take the threshold's sine: no inverse trigonometry per face).
/// (Inline: it is called about ten times per face of a surface.)
inline double triangle_min_sine(const Vec3& a, const Vec3& b, const Vec3& c) {
    const double l0 = (b - a).squaredNorm(), l1 = (c - b).squaredNorm(), l2 = (a - c).squaredNorm();
    const double area2 = (b - a).cross(c - a).norm();  // twice the area
    if (area2 <= 0.0) return 0.0;
    // The smallest angle is opposite the shortest edge: sin = 2A / (product of the others).
    double prod;
    if (l0 <= l1 && l0 <= l2)
        prod = l1 * l2;
    else if (l1 <= l2)
        prod = l0 * l2;
    else
        prod = l0 * l1;
    return std::min(1.0, area2 / std::sqrt(prod));
}

/// Rays from given origins along one fixed oblique direction (no lattice or coordinate plane
/// holds it), and their crossings with faces, for mark_enclosed(). The origins are binned in a
/// grid across the direction (cells of twice @p scale, the mesh's edge length, at most about
/// 4M), so that a face meets only the rays in the cells of its shadow.
class RayParity {
public:
    RayParity(const std::vector<Vec3>& origins, double scale);
    /// Adds face (a, b, c)'s crossings to @p hits (per ray) and marks in @p doubt the rays
    /// that pass within rounding of one of its edges; ray @p skip is left out (the face's own
    /// component's). Safe to call from several threads with their own arrays.
    void face(const Vec3& a, const Vec3& b, const Vec3& c, std::uint32_t skip, std::uint32_t* hits,
              char* doubt) const;
    std::size_t size() const { return o_.size(); }

private:
    std::int64_t cell_of(double x, std::size_t a) const {  // -1 and n: outside the grid
        const double n = static_cast<double>(a == 0 ? nu_ : nv_);
        const double i = std::floor((x - lo_[a]) / cell_);
        return static_cast<std::int64_t>(std::clamp(i, -1.0, n));
    }
    Vec3 d_, e1_, e2_;
    double cell_;
    double lo_[2] = {1e300, 1e300}, hi_[2] = {-1e300, -1e300};
    std::int64_t nu_ = 0, nv_ = 0;
    std::vector<std::array<double, 3>> o_;    // origins across the ray and along it
    std::vector<std::uint32_t> start_, ray_;  // rays per grid cell (CSR)
};

/// Components that are not cavities by their volume but lie inside the others: tiny voids
/// between atoms whose mesh came out with a positive volume (found on 1ubq's vdW surface, a
/// piece of 0.04 A^2 between two atoms, 0.25 A under the outer surface), which would otherwise
/// count as outer parts. A ray from a vertex of component c crosses the faces of all the other
/// components an odd number of times exactly when c lies inside the solid they bound; a
/// ligand's surface in a closed pocket crosses the pocket's wall and the outer surface (even)
/// and stays outer. The largest component is outer by definition; a ray that passed within
/// rounding of an edge leaves its component as it was. @p hits and @p doubt: per component,
/// of the ray from one of its vertices (RayParity, component c's ray skipping c's faces).
void mark_enclosed(const std::vector<std::uint32_t>& hits, const std::vector<char>& doubt,
                   std::vector<SurfaceComponent>& comps);

}  // namespace molmra::detail
