#include <Eigen/Geometry>  // cross()
#include <algorithm>
#include <cmath>
#include <molmra/error.hpp>
#include <molmra/mesh.hpp>
#include <numeric>
#include <sstream>

#include "csr.hpp"
#include "edge_map.hpp"
#include "threads.hpp"
#include "union_find.hpp"

namespace molmra {

std::string_view ply_type_name(ScalarType t) {
    switch (t) {
        case ScalarType::Int8:
            return "char";
        case ScalarType::UInt8:
            return "uchar";
        case ScalarType::Int16:
            return "short";
        case ScalarType::UInt16:
            return "ushort";
        case ScalarType::Int32:
            return "int";
        case ScalarType::UInt32:
            return "uint";
        case ScalarType::Float32:
            return "float";
        case ScalarType::Float64:
            return "double";
    }
    return "double";
}

Mesh::Mesh() {
    attributes_.push_back(Attribute{"position", 3, ScalarType::Float64, {}});
}

Index Mesh::add_vertex(const Vec3& p) {
    if (num_vertices_ == kInvalid - 1)
        fail<MeshError>("mesh: too many vertices for 32-bit indices");
    resize_vertices(num_vertices_ + 1);
    set_position(num_vertices_ - 1, p);
    return num_vertices_ - 1;
}

void Mesh::resize_vertices(Index n) {
    num_vertices_ = n;
    for (auto& a : attributes_) a.data.resize(static_cast<std::size_t>(n) * a.width, 0.0);
}

Attribute& Mesh::add_attribute(std::string name, int width, ScalarType type) {
    if (name.empty()) fail<InvalidArgument>("mesh: attribute name is empty");
    if (width < 1 || width > 64)
        fail<InvalidArgument>("mesh: attribute '", name, "' has width ", width, " (must be 1..64)");
    if (has_attribute(name)) fail<InvalidArgument>("mesh: attribute '", name, "' exists already");
    Attribute a{std::move(name), width, type, {}};
    a.data.assign(static_cast<std::size_t>(num_vertices_) * width, 0.0);
    attributes_.push_back(std::move(a));
    return attributes_.back();
}

bool Mesh::has_attribute(std::string_view name) const {
    return std::any_of(attributes_.begin(), attributes_.end(),
                       [&](const Attribute& a) { return a.name == name; });
}

Attribute& Mesh::attribute(std::string_view name) {
    for (auto& a : attributes_)
        if (a.name == name) return a;
    fail<InvalidArgument>("mesh: no attribute '", name, "'");
}

const Attribute& Mesh::attribute(std::string_view name) const {
    for (const auto& a : attributes_)
        if (a.name == name) return a;
    fail<InvalidArgument>("mesh: no attribute '", name, "'");
}

void Mesh::remove_attribute(std::string_view name) {
    if (name == "position")
        fail<InvalidArgument>("mesh: the attribute 'position' cannot be removed");
    auto it = std::find_if(attributes_.begin(), attributes_.end(),
                           [&](const Attribute& a) { return a.name == name; });
    if (it == attributes_.end()) fail<InvalidArgument>("mesh: no attribute '", name, "'");
    attributes_.erase(it);
}

int Mesh::num_components() const {
    int n = 0;
    for (const auto& a : attributes_) n += a.width;
    return n;
}

std::vector<Vec3> vertex_normals(const Mesh& mesh) {
    const Index nv = mesh.num_vertices();
    std::vector<Vec3> nrm(nv, Vec3::Zero());
    for (const Face& f : mesh.faces()) {
        if (f[0] >= nv || f[1] >= nv || f[2] >= nv)
            fail<InvalidArgument>("vertex normals: a face index is not below the vertex count ",
                                  nv);
        const Vec3 a = mesh.position(f[0]), b = mesh.position(f[1]), c = mesh.position(f[2]);
        const Vec3 n = (b - a).cross(c - a);
        for (const Index v : f) nrm[v] += n;
    }
    for (Vec3& n : nrm) {
        const double l = n.norm();
        n = l > 0.0 && std::isfinite(l) ? Vec3(n / l) : Vec3::Zero();
    }
    return nrm;
}

double Mesh::bbox_diagonal() const {
    if (num_vertices_ == 0) return 0.0;
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    for (Index v = 0; v < num_vertices_; ++v) {
        const Vec3 p = position(v);
        if (!p.allFinite()) continue;
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    if (!lo.allFinite()) return 0.0;
    return (hi - lo).norm();
}

namespace {

using DisjointSets = detail::UnionFind;

}  // namespace

TopologyReport analyze(const Mesh& mesh) {
    TopologyReport r;
    const Index nv = mesh.num_vertices();
    r.vertices = nv;
    for (Index v = 0; v < nv; ++v)
        if (!mesh.position(v).allFinite()) ++r.nonfinite_vertices;

    // Faces with valid indices only take part in the topology (copied only if some are bad).
    for (const Face& f : mesh.faces())
        if (f[0] >= nv || f[1] >= nv || f[2] >= nv) ++r.bad_indices;
    std::vector<Face> valid_faces;
    if (r.bad_indices) {
        valid_faces.reserve(mesh.num_faces() - r.bad_indices);
        for (const Face& f : mesh.faces())
            if (f[0] < nv && f[1] < nv && f[2] < nv) valid_faces.push_back(f);
    }
    const std::vector<Face>& faces = r.bad_indices ? valid_faces : mesh.faces();
    r.faces = static_cast<Index>(faces.size());

    // Degenerate and duplicate faces. Duplicates have equal sorted vertex triples: faces are
    // radix-sorted by a 32-bit hash of the triple (packed with the face index into one
    // word), and runs of equal hashes are compared exactly.
    {
        auto sorted = [&](Index i) {
            std::array<Index, 3> k = faces[i];
            std::sort(k.begin(), k.end());
            return k;
        };
        auto hash = [](const std::array<Index, 3>& k) {
            std::uint64_t h =
                (static_cast<std::uint64_t>(k[0]) << 32 | k[1]) * 0x9e3779b97f4a7c15ULL;
            h ^= h >> 29;
            h += k[2];
            h *= 0xbf58476d1ce4e5b9ULL;
            h ^= h >> 32;
            h *= 0x94d049bb133111ebULL;
            return h;
        };
        std::vector<std::uint64_t> keys(faces.size());
        for (Index i = 0; i < faces.size(); ++i) {
            const Face& f = faces[i];
            bool degenerate = f[0] == f[1] || f[1] == f[2] || f[0] == f[2];
            if (!degenerate) {
                const Vec3 a = mesh.position(f[0]), b = mesh.position(f[1]),
                           c = mesh.position(f[2]);
                degenerate = (b - a).cross(c - a).squaredNorm() == 0.0;
            }
            if (degenerate) ++r.degenerate_faces;
            keys[i] = (hash(sorted(i)) & 0xffffffff00000000ULL) | i;
        }
        detail::radix_sort_by_key(keys, [](std::uint64_t k) { return k & 0xffffffff00000000ULL; });
        std::vector<std::array<Index, 3>> run;
        for (std::size_t i = 0; i < keys.size();) {
            std::size_t j = i + 1;
            while (j < keys.size() && (keys[j] >> 32) == (keys[i] >> 32)) ++j;
            if (j - i > 1) {
                run.clear();
                for (std::size_t k = i; k < j; ++k)
                    run.push_back(sorted(static_cast<Index>(keys[k] & 0xffffffffu)));
                std::sort(run.begin(), run.end());
                for (std::size_t k = 1; k < run.size(); ++k)
                    if (run[k] == run[k - 1]) ++r.duplicate_faces;
            }
            i = j;
        }
    }

    // Edges: half-edges grouped by undirected edge.
    const detail::EdgeTable edges(faces);
    r.edges = edges.num_edges();
    r.border_edges = edges.count_with(1);
    r.nonmanifold_edges = edges.count_more_than(2);
    r.inconsistent_edges = edges.count_inconsistent();

    // Isolated vertices and components.
    std::vector<char> used(nv, 0);
    DisjointSets ds(nv);
    for (const Face& f : faces) {
        used[f[0]] = used[f[1]] = used[f[2]] = 1;
        ds.unite(f[0], f[1]);
        ds.unite(f[1], f[2]);
    }
    for (Index v = 0; v < nv; ++v) {
        if (!used[v])
            ++r.isolated_vertices;
        else if (ds.find(v) == v)
            ++r.components;
    }

    // Non-manifold vertices: the faces around a vertex must form a single fan through
    // manifold edges. Corners are joined across every manifold edge (at both of its end
    // points); a vertex whose corners fall into more than one class has several fans.
    {
        DisjointSets corners(static_cast<Index>(faces.size() * 3));
        auto corner = [&](Index f, Index v) {
            const Face& t = faces[f];
            return 3 * f + (t[0] == v ? 0u : t[1] == v ? 1u : 2u);
        };
        edges.for_each_manifold_edge(
            [&](const detail::EdgeTable::HalfEdge& x, const detail::EdgeTable::HalfEdge& y) {
                const Index a = static_cast<Index>(x.key >> 32),
                            b = static_cast<Index>(x.key & 0xffffffffu);
                corners.unite(corner(x.face, a), corner(y.face, a));
                corners.unite(corner(x.face, b), corner(y.face, b));
            });
        std::vector<Index> fan(nv, kInvalid);
        std::vector<char> several(nv, 0);
        for (Index c = 0; c < faces.size() * 3; ++c) {
            const Index v = faces[c / 3][c % 3];
            const Index root = corners.find(c);
            if (fan[v] == kInvalid)
                fan[v] = root;
            else if (fan[v] != root && !several[v]) {
                several[v] = 1;
                ++r.nonmanifold_vertices;
            }
        }
    }
    return r;
}

namespace {

// The largest valence that certify_closed_manifold() checks itself (it scans a vertex's
// half-edges pairwise): higher valences, rare on meshes that pass, go to the full analysis.
constexpr Index kMaxValence = 64;

// Vertex v of certify_closed_manifold(): finite, and its link one cycle of length at least 3,
// from v's own faces only. The walk b -> c (each entry: face (v, b, c)) from the first
// entry's b, taking the first entry whose b is the current vertex, must first come back after
// exactly n steps (n entries). Then the n vertices it passes are distinct (a repeat would trap
// the walk in a loop without the start), so the n entries have distinct b's: v -> b occurs
// once. Their c's are the same vertices: b -> v (held by the face (v, c, b), which holds v) also
// occurs once among v's faces, and every face with the edge b -> v holds v. So every half-edge
// at v has exactly one twin, and v's faces form one fan.
bool vertex_link_ok(const Mesh& mesh, const std::vector<Index>& start,
                    const detail::FillVector<Index>& around, Index v) {
    if (!mesh.position(v).allFinite()) return false;
    const Index s = start[v], n = start[v + 1] - s;
    if (n == 0) return true;
    if (n < 3) return false;
    // The entries (b, c) of v's faces (v, b, c), at most kMaxValence of them.
    std::array<Index, 2> he[kMaxValence];
    for (Index k = 0; k < n; ++k) {
        const Face& f = mesh.faces()[around[s + k]];
        const int e = f[0] == v ? 0 : (f[1] == v ? 1 : 2);
        he[k] = {f[(e + 1) % 3], f[(e + 2) % 3]};
    }
    const Index first = he[0][0];
    Index cur = first, steps = 0;
    do {
        Index next = kInvalid;
        for (Index k = 0; k < n; ++k)
            if (he[k][0] == cur) {
                next = he[k][1];
                break;
            }
        if (next == kInvalid) return false;
        cur = next;
        ++steps;
    } while (cur != first && steps <= n);
    return steps == n;
}

// A certificate that a mesh is a closed, consistently oriented 2-manifold without degenerate
// or duplicate faces or non-finite positions, in O(F) without sorting (the common case of
// validate(), which then needs no full analyze()). Per vertex, its faces in CSR form (4 bytes
// per corner: the mesh's largest array but one, on the ribosome's 10 million faces, so the
// smallest form). The link of each vertex (b -> c for each face
// (a, b, c)) must be one cycle (one fan) of length at least 3 (a 2-cycle is a pair of opposite
// faces on the same three vertices, a duplicate); then every directed half-edge a->b occurs
// once and its twin b->a occurs (closed, manifold, consistent edges; see vertex_link_ok()).
// Returns false if any of this fails, or for a vertex of valence over 64 (validate() then runs
// the full analysis, which gives the message).
bool certify_closed_manifold(const Mesh& mesh, bool require_no_isolated, int threads) {
    const Index nv = mesh.num_vertices();
    const std::vector<Face>& faces = mesh.faces();
    if (faces.empty() || faces.size() >= kInvalid) return false;  // face ids are Index
    for (const Face& f : faces)
        if (f[0] >= nv || f[1] >= nv || f[2] >= nv) return false;
    // Per vertex, its faces.
    const int nt = detail::thread_count(threads);
    std::vector<Index> start;
    detail::FillVector<Index> around;
    detail::build_rows(
        nv,
        [&](auto&& emit) {
            for (std::size_t k = 0; k < faces.size(); ++k)
                for (int e = 0; e < 3; ++e) emit(faces[k][e], static_cast<Index>(k));
        },
        start, around, nt);
    for (Index v = 0; v < nv; ++v) {
        const Index valence = start[v + 1] - start[v];
        if ((valence == 0 && require_no_isolated) || valence > kMaxValence) return false;
    }
    bool ok = true;
    // Faces with repeated corners, non-finite corners or zero area.
#pragma omp parallel for schedule(static) num_threads(nt) reduction(&& : ok)
    for (std::size_t k = 0; k < faces.size(); ++k) {
        const Face& f = faces[k];
        if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) {
            ok = false;
            continue;
        }
        const Vec3 a = mesh.position(f[0]), b = mesh.position(f[1]), c = mesh.position(f[2]);
        if (!a.allFinite() || !b.allFinite() || !c.allFinite() ||
            (b - a).cross(c - a).squaredNorm() == 0.0)
            ok = false;
    }
    if (!ok) return false;
        // Each vertex's half-edges and link, independently of the others.
#pragma omp parallel for schedule(static, 4096) num_threads(nt) reduction(&& : ok)
    for (Index v = 0; v < nv; ++v)
        if (ok && !vertex_link_ok(mesh, start, around, v)) ok = false;
    return ok;
}

}  // namespace

void validate(const Mesh& mesh, const ValidateOptions& options) {
    if (options.threads < 0)
        fail<InvalidArgument>("validate: threads must be >= 0 (got ", options.threads, ")");
    std::ostringstream problems;
    int nproblems = 0;
    auto problem = [&](auto&&... parts) {
        if (nproblems++) problems << "; ";
        ((problems << parts), ...);
    };
    const auto& attrs = mesh.attributes();
    if (attrs.empty() || attrs[0].name != "position" || attrs[0].width != 3)
        fail<MeshError>("invalid mesh: attribute 0 must be 'position' of width 3");
    for (const auto& a : attrs)
        if (a.data.size() != static_cast<std::size_t>(mesh.num_vertices()) * a.width)
            problem("attribute '", a.name, "' holds ", a.data.size(), " values, expected ",
                    static_cast<std::size_t>(mesh.num_vertices()) * a.width);
    if (nproblems) fail<MeshError>("invalid mesh: ", problems.str());

    if (!options.check_topology) {
        Index nonfinite = 0, bad = 0;
        for (Index v = 0; v < mesh.num_vertices(); ++v)
            if (!mesh.position(v).allFinite()) ++nonfinite;
        for (const Face& f : mesh.faces())
            if (f[0] >= mesh.num_vertices() || f[1] >= mesh.num_vertices() ||
                f[2] >= mesh.num_vertices())
                ++bad;
        if (nonfinite) problem(nonfinite, " vertices with NaN or infinite positions");
        if (bad) problem(bad, " faces with indices out of range");
        if (nproblems) fail<MeshError>("invalid mesh: ", problems.str());
        return;
    }

    // Closed meshes, the common case, are certified without the full analysis.
    if (options.require_closed &&
        certify_closed_manifold(mesh, options.require_no_isolated, options.threads))
        return;
    const TopologyReport r = analyze(mesh);
    if (r.nonfinite_vertices)
        problem(r.nonfinite_vertices, " vertices with NaN or infinite positions");
    if (r.bad_indices) problem(r.bad_indices, " faces with indices out of range");
    if (r.degenerate_faces) problem(r.degenerate_faces, " degenerate faces");
    if (r.duplicate_faces) problem(r.duplicate_faces, " duplicate faces");
    if (r.nonmanifold_edges) problem(r.nonmanifold_edges, " non-manifold edges");
    if (r.inconsistent_edges) problem(r.inconsistent_edges, " edges with inconsistent orientation");
    if (r.nonmanifold_vertices) problem(r.nonmanifold_vertices, " non-manifold vertices");
    if (options.require_no_isolated && r.isolated_vertices)
        problem(r.isolated_vertices, " isolated vertices");
    if (options.require_closed && r.border_edges) problem(r.border_edges, " border edges");
    if (nproblems) fail<MeshError>("invalid mesh: ", problems.str());
}

}  // namespace molmra
