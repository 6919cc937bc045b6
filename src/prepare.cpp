// Input preparation: welding, degenerate/duplicate face removal, non-manifold repair,
// consistent and outward orientation, component selection, compaction.
//
// Everything is linear or n log n: hashing, radix and counting sorts, union-find;
// no step compares all pairs of anything.
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <molmra/error.hpp>
#include <molmra/prepare.hpp>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "edge_map.hpp"
#include "union_find.hpp"

namespace molmra {

namespace {

// ---------------------------------------------------------------------------------------
// Small tools

std::uint64_t mix64(std::uint64_t x) {
    // splitmix64 finaliser
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebULL;
    x ^= x >> 31;
    return x;
}

std::uint64_t hash3(std::uint64_t a, std::uint64_t b, std::uint64_t c) {
    return mix64(a + mix64(b + mix64(c + 0x9e3779b97f4a7c15ULL)));
}

// Hint that *p will be read soon (for gathers through index arrays).
inline void prefetch(const void* p) {
    __builtin_prefetch(p);
}

using detail::UnionFind;

// ---------------------------------------------------------------------------------------
// Half-edges: h = 3 f + i runs from corner i of face f to corner (i + 1) % 3.

Index from(const std::vector<Face>& F, Index h) {
    return F[h / 3][h % 3];
}
Index to(const std::vector<Face>& F, Index h) {
    return F[h / 3][(h % 3 + 1) % 3];
}
Index next_he(Index h) {
    return h - h % 3 + (h % 3 + 1) % 3;
}

// Half-edges grouped by undirected edge (groups in edge order; inside a group, by id).
using EdgeGroups = detail::HalfEdgeOrder;

EdgeGroups group_edges(const std::vector<Face>& F, Index num_vertices) {
    return detail::sort_half_edges(F, num_vertices);
}

// Flips face (a, b, c) -> (a, c, b). Its half-edges 0 and 2 swap edges (flipped_he()
// renames half-edge ids of tables built before the flip).
void flip_face(Face& f) {
    std::swap(f[1], f[2]);
}
Index flipped_he(Index h) {
    const Index i = h % 3;
    return i == 1 ? h : h - i + (2 - i);
}

// Corner of face f at vertex v (as a half-edge id, the one leaving v).
Index corner_at(const std::vector<Face>& F, Index f, Index v) {
    const Face& t = F[f];
    return 3 * f + (t[0] == v ? 0u : t[1] == v ? 1u : 2u);
}

// ---------------------------------------------------------------------------------------
// Welding

class Welder {
public:
    Welder(const std::vector<double>& pos, Index nv) : pos_(pos), nv_(nv) {}

    // After exact() and near(): rep[v] is the vertex v is merged into (rep[v] <= v,
    // rep[rep[v]] == rep[v]).
    // Exactly coincident positions: hash, sort, resolve runs (hash collisions included).
    void exact(std::vector<Index>& rep) const {
        rep.resize(nv_);
        // (32-bit hash << 32 | index): one 8-byte word per vertex, sorted on the hash half
        // only (4 radix passes; the index half is already in order and the sort is stable).
        // The rare hash collisions are resolved below.
        std::vector<std::uint64_t> keys(nv_);
        for (Index v = 0; v < nv_; ++v) {
            const std::size_t i = static_cast<std::size_t>(v) * 3;
            const std::uint64_t h = hash3(bits(pos_[i]), bits(pos_[i + 1]), bits(pos_[i + 2]));
            keys[v] = (h & 0xffffffff00000000ULL) | v;
        }
        detail::radix_sort_by_key(keys, [](std::uint64_t k) { return k & 0xffffffff00000000ULL; });
        auto idx = [&](std::size_t k) { return static_cast<Index>(keys[k] & 0xffffffffu); };
        auto hash_of = [&](std::size_t k) { return keys[k] >> 32; };
        std::vector<Index> run;
        for (std::size_t i = 0; i < keys.size();) {
            if (i + 16 < keys.size()) prefetch(&pos_[static_cast<std::size_t>(idx(i + 16)) * 3]);
            std::size_t j = i + 1;
            while (j < keys.size() && hash_of(j) == hash_of(i)) ++j;
            const Index first = idx(i);  // smallest index of the run
            rep[first] = first;
            if (j - i > 1) {
                const Vec3 q = p(first);
                bool same = true;
                for (std::size_t k = i + 1; k < j && same; ++k) same = p(idx(k)) == q;
                if (same) {
                    for (std::size_t k = i + 1; k < j; ++k) rep[idx(k)] = first;
                } else {  // a hash collision: sort the run by position, then index
                    run.clear();
                    for (std::size_t k = i; k < j; ++k) run.push_back(idx(k));
                    std::sort(run.begin(), run.end(), [&](Index a, Index b) {
                        const Vec3 pa = p(a), pb = p(b);
                        for (int c = 0; c < 3; ++c)
                            if (pa[c] != pb[c]) return pa[c] < pb[c];
                        return a < b;
                    });
                    for (std::size_t k = 0; k < run.size(); ++k)
                        rep[run[k]] =
                            (k > 0 && p(run[k]) == p(run[k - 1])) ? rep[run[k - 1]] : run[k];
                }
            }
            i = j;
        }
    }

    // Greedy clustering of the remaining distinct positions within tol, in index order: a
    // vertex joins the nearest earlier cluster representative within tol, or starts a
    // cluster. Hash grid of cell size 16 tol: a point only probes a neighbouring cell along
    // an axis when it lies within tol of that side of its own cell (about 1.5 cells on
    // average instead of 27). Tolerances are tiny against the vertex spacing, so cells
    // hold very few points.
    void near(std::vector<Index>& rep, double tol) const {
        const double cell = 16.0 * tol;
        Vec3 lo = Vec3::Constant(INFINITY);
        for (Index v = 0; v < nv_; ++v) lo = lo.cwiseMin(p(v));
        using Cell = std::array<std::int64_t, 3>;
        struct CellRec {
            Cell c;
            Index head;  // first cluster (by rank) in the cell
        };
        Index nreps = 0;
        for (Index v = 0; v < nv_; ++v) nreps += rep[v] == v;
        // Clusters are numbered by rank (creation order).
        std::vector<Index> cluster_vertex;
        cluster_vertex.reserve(nreps);
        std::vector<Index> chain;  // next cluster in the same cell
        chain.reserve(nreps);
        std::vector<CellRec> cells;
        cells.reserve(nreps);
        // Open addressing over cell record ids; at most nreps cells, so no regrowth.
        std::vector<Index> table(
            std::bit_ceil(std::max<std::size_t>(1024, 2 * static_cast<std::size_t>(nreps))),
            kInvalid);
        auto hash = [](const Cell& c) {
            return hash3(static_cast<std::uint64_t>(c[0]), static_cast<std::uint64_t>(c[1]),
                         static_cast<std::uint64_t>(c[2]));
        };
        auto find_slot = [&](const Cell& c) {
            std::size_t s = hash(c) & (table.size() - 1);
            while (table[s] != kInvalid) {
                const Cell& t = cells[table[s]].c;
                if (t[0] == c[0] && t[1] == c[1] && t[2] == c[2]) break;
                s = (s + 1) & (table.size() - 1);
            }
            return s;
        };
        bool merged = false;
        const double tol2 = tol * tol;
        for (Index v = 0; v < nv_; ++v) {
            if (rep[v] != v) continue;
            const Vec3 q = p(v);
            const Vec3 g = (q - lo) / cell;
            Cell c;
            int lo_n[3], hi_n[3];
            for (int k = 0; k < 3; ++k) {
                const double fl = std::floor(g[k]);
                c[k] = static_cast<std::int64_t>(fl);
                const double frac = g[k] - fl;
                lo_n[k] =
                    frac < 0.07 ? -1 : 0;  // within tol (1/16 cell) of the lower side, with margin
                hi_n[k] = frac > 0.93 ? 1 : 0;
            }
            Index best = kInvalid;
            double best_d2 = tol2;
            auto probe = [&](const Cell& cc) {
                const std::size_t s = find_slot(cc);
                if (table[s] == kInvalid) return;
                for (Index r = cells[table[s]].head; r != kInvalid; r = chain[r]) {
                    const double d2 = (p(cluster_vertex[r]) - q).squaredNorm();
                    // Strictly closer than tol; ties go to the earlier cluster.
                    if (d2 < best_d2 || (d2 == best_d2 && best != kInvalid && r < best)) {
                        best_d2 = d2;
                        best = r;
                    }
                }
            };
            for (int dx = lo_n[0]; dx <= hi_n[0]; ++dx)
                for (int dy = lo_n[1]; dy <= hi_n[1]; ++dy)
                    for (int dz = lo_n[2]; dz <= hi_n[2]; ++dz)
                        probe({c[0] + dx, c[1] + dy, c[2] + dz});
            if (best != kInvalid) {
                rep[v] = cluster_vertex[best];  // v was its own exact representative
                merged = true;
                continue;
            }
            const std::size_t s = find_slot(c);
            if (table[s] == kInvalid) {
                table[s] = static_cast<Index>(cells.size());
                cells.push_back({c, kInvalid});
            }
            const Index rank = static_cast<Index>(cluster_vertex.size());
            cluster_vertex.push_back(v);
            chain.push_back(cells[table[s]].head);
            cells[table[s]].head = rank;
        }
        // Exact duplicates follow their representative (which is earlier, so already final).
        if (merged)
            for (Index v = 0; v < nv_; ++v) rep[v] = rep[rep[v]];
    }

private:
    Vec3 p(Index v) const {
        const std::size_t i = static_cast<std::size_t>(v) * 3;
        return {pos_[i], pos_[i + 1], pos_[i + 2]};
    }
    static std::uint64_t bits(double x) {
        x += 0.0;  // -0 -> +0
        return std::bit_cast<std::uint64_t>(x);
    }

    const std::vector<double>& pos_;
    Index nv_;
};

// ---------------------------------------------------------------------------------------

class Preparer {
public:
    Preparer(Mesh& mesh, const PrepareOptions& options)
        : mesh_(mesh), opt_(options), nv0_(mesh.num_vertices()) {}

    PrepareReport run() {
        check_input();
        diag_ = mesh_.bbox_diagonal();
        centre_ = bbox_centre();
        // Work on a copy: on an exception the mesh is left as it was.
        F_ = mesh_.faces();
        base_ = mesh_.positions().data();
        nbase_ = nv0_;

        weld();
        phase("weld: near duplicates");
        remove_degenerate_and_duplicate();
        if (F_.empty())
            fail<MeshError>(opt_.source, ": no faces left (all ", degenerate_removed_,
                            " faces are degenerate)");
        compact_early();
        phase("degenerate and duplicate faces");

        // Round 1: orient through manifold edges, pair faces around non-manifold edges,
        // split vertices into fans.
        EdgeGroups e = group_edges(F_, nv_);
        orient_consistently(e);
        phase("edges and orientation");
        const Index nonmanifold = count_nonmanifold(e);
        if (nonmanifold) {
            r_.nonmanifold_edges_cut = nonmanifold;
            if (opt_.orient_outward) preorient_outward(e);
            pair_nonmanifold_edges(e);
        }
        split_fans(true);
        phase("non-manifold repair");
        // Round 2 (only after non-manifold edges): faces around a cut edge whose end
        // points stayed shared are detached.
        if (nonmanifold) {
            const EdgeGroups e2 = group_edges(F_, nv_);
            if (detach_leftovers(e2)) split_fans(false);
        }

        select_components();
        if (opt_.orient_outward) orient_outward();
        phase("components");
        compact();
        phase("compaction");
        report();
        validate(mesh_);
        phase("validation");
        return r_;
    }

private:
    // -- (1) input checks -------------------------------------------------------------
    void check_input() {
        for (const Attribute& a : mesh_.attributes())
            if (a.data.size() != static_cast<std::size_t>(nv0_) * a.width)
                fail<MeshError>(opt_.source, ": attribute '", a.name, "' holds ", a.data.size(),
                                " values, expected ", static_cast<std::size_t>(nv0_) * a.width);
        Index nonfinite = 0, bad = 0;
        for (Index v = 0; v < nv0_; ++v)
            if (!mesh_.position(v).allFinite()) ++nonfinite;
        for (const Face& f : mesh_.faces())
            if (f[0] >= nv0_ || f[1] >= nv0_ || f[2] >= nv0_) ++bad;
        if (nonfinite || bad) {
            std::string what;
            if (nonfinite)
                what += detail::concat(nonfinite, " vertices with NaN or infinite positions");
            if (bad)
                what +=
                    detail::concat(nonfinite ? "; " : "", bad,
                                   " faces with vertex indices out of range (", nv0_, " vertices)");
            fail<MeshError>(opt_.source, ": ", what);
        }
        if (mesh_.faces().empty()) fail<MeshError>(opt_.source, ": the mesh has no faces");
        if (mesh_.faces().size() > (kInvalid - 3) / 3)
            fail<MeshError>(opt_.source, ": too many faces for 32-bit indices");
    }

    Vec3 bbox_centre() const {
        if (nv0_ == 0) return Vec3::Zero();
        Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
        for (Index v = 0; v < nv0_; ++v) {
            lo = lo.cwiseMin(mesh_.position(v));
            hi = hi.cwiseMax(mesh_.position(v));
        }
        return 0.5 * (lo + hi);
    }

    // Position of current vertex v.
    Vec3 pos(Index v) const {
        const double* p = v < nbase_ ? base_ + static_cast<std::size_t>(v) * 3
                                     : extra_pos_.data() + static_cast<std::size_t>(v - nbase_) * 3;
        return {p[0], p[1], p[2]};
    }

    // -- (2) welding ------------------------------------------------------------------
    void weld() {
        if (opt_.weld_tolerance < 0.0) return;
        double tol = opt_.weld_tolerance * diag_;
        // Below 1e-15 of the diagonal a tolerance cannot be told from rounding: exact mode.
        if (!(tol > diag_ * 1e-15) || !std::isfinite(tol)) tol = 0.0;
        Welder welder(mesh_.positions(), nv0_);
        welder.exact(rep_);
        phase("weld: exact duplicates");  // (the near pass is timed by the caller)
        if (tol > 0.0) welder.near(rep_, tol);
        for (Index v = 0; v < nv0_; ++v) r_.welded_vertices += rep_[v] != v;
        if (r_.welded_vertices)
            for (Face& f : F_)
                for (Index& v : f) v = rep_[v];
        else
            rep_.clear();
    }

    // -- (3) degenerate and duplicate faces -------------------------------------------
    void remove_degenerate_and_duplicate() {
        const double min_area2 = opt_.degenerate_area * diag_ * diag_ * 2.0;  // on |cross| = 2 area
        std::vector<Face> kept;
        kept.reserve(F_.size());
        for (const Face& f : F_) {
            bool bad = f[0] == f[1] || f[1] == f[2] || f[0] == f[2];
            if (!bad) {
                const Vec3 a = pos(f[0]), b = pos(f[1]), c = pos(f[2]);
                const double cross = (b - a).cross(c - a).norm();
                bad = !(cross > min_area2);
            }
            if (bad)
                ++degenerate_removed_;
            else
                kept.push_back(f);
        }
        F_.swap(kept);

        // Duplicates: same vertex set in any order; the first face is kept. Faces are sorted
        // by a 32-bit hash of their sorted triple packed with the face index (8 bytes each);
        // runs of equal hashes are checked exactly.
        std::vector<std::uint64_t> keys(F_.size());
        auto sorted = [&](Index i) {
            Face k = F_[i];
            std::sort(k.begin(), k.end());
            return k;
        };
        for (Index i = 0; i < F_.size(); ++i) {
            const Face k = sorted(i);
            keys[i] = (hash3(k[0], k[1], k[2]) & 0xffffffff00000000ULL) | i;
        }
        detail::radix_sort_by_key(keys, [](std::uint64_t k) { return k & 0xffffffff00000000ULL; });
        std::vector<char> dup(F_.size(), 0);
        std::vector<std::pair<Face, Index>> run;
        for (std::size_t i = 0; i < keys.size();) {
            std::size_t j = i + 1;
            while (j < keys.size() && (keys[j] >> 32) == (keys[i] >> 32)) ++j;
            if (j - i > 1) {
                run.clear();
                for (std::size_t k = i; k < j; ++k) {
                    const Index f = static_cast<Index>(keys[k] & 0xffffffffu);
                    run.emplace_back(sorted(f), f);
                }
                std::sort(run.begin(), run.end());
                for (std::size_t k = 1; k < run.size(); ++k)
                    if (run[k].first == run[k - 1].first) dup[run[k].second] = 1;
            }
            i = j;
        }
        kept.clear();
        for (Index i = 0; i < F_.size(); ++i) {
            if (dup[i])
                ++r_.duplicate_faces_removed;
            else
                kept.push_back(F_[i]);
        }
        F_.swap(kept);
        r_.degenerate_faces_removed = degenerate_removed_;
    }

    // -- (7, early) unreferenced vertices ----------------------------------------------
    // Counts the isolated vertices (unreferenced and not welded away) and renumbers the
    // referenced ones 0..n-1 in index order, so that everything after works on the compact
    // set (welding leaves most of a triangle soup's vertices unreferenced).
    void compact_early() {
        std::vector<char> used(nv0_, 0);
        for (const Face& f : F_)
            for (Index v : f) used[v] = 1;
        Index n = 0;
        for (Index v = 0; v < nv0_; ++v) {
            n += used[v];
            if (!used[v] && (rep_.empty() || rep_[v] == v)) ++r_.isolated_vertices_removed;
        }
        rep_ = {};
        if (n == nv0_) {  // nothing to remove: identity
            origin_.resize(nv0_);
            std::iota(origin_.begin(), origin_.end(), Index{0});
            nv_ = nv0_;
            early_identity_ = true;
            return;
        }
        std::vector<Index> newid(nv0_, kInvalid);
        origin_.reserve(n);
        compact_pos_.resize(static_cast<std::size_t>(n) * 3);
        for (Index v = 0; v < nv0_; ++v)
            if (used[v]) {
                newid[v] = static_cast<Index>(origin_.size());
                std::memcpy(compact_pos_.data() + origin_.size() * 3,
                            base_ + static_cast<std::size_t>(v) * 3, 3 * sizeof(double));
                origin_.push_back(v);
            }
        for (Face& f : F_)
            for (Index& v : f) v = newid[v];
        base_ = compact_pos_.data();
        nbase_ = n;
        nv_ = n;
    }

    // -- (5) consistent orientation through manifold edges -----------------------------
    // Breadth-first over edges with exactly two faces. Within a component the orientation
    // that needs fewer flips wins. Updates @p e for the flips.
    void orient_consistently(EdgeGroups& e) {
        const Index nf = static_cast<Index>(F_.size());
        // Links across manifold edges (edges with exactly two faces).
        opp_.assign(static_cast<std::size_t>(nf) * 3, kInvalid);
        for (Index g = 0; g < e.num_groups(); ++g)
            if (e.count(g) == 2) {
                const Index h1 = e.he[e.start[g]], h2 = e.he[e.start[g] + 1];
                opp_[h1] = h2;
                opp_[h2] = h1;
            }
        const std::vector<Index>& other = opp_;
        auto forward = [&](Index h) { return from(F_, h) < to(F_, h); };
        std::vector<signed char> flip(nf, -1);  // -1 unvisited, 0 keep, 1 flip
        comp_of_face_.assign(nf, kInvalid);
        std::vector<Index> queue;
        queue.reserve(nf);
        Index conflicts = 0;
        Index comp = 0;
        for (Index seed = 0; seed < nf; ++seed) {
            if (flip[seed] != -1) continue;
            const std::size_t begin = queue.size();
            flip[seed] = 0;
            comp_of_face_[seed] = comp;
            queue.push_back(seed);
            Index nflipped = 0;
            for (std::size_t qi = begin; qi < queue.size(); ++qi) {
                const Index f = queue[qi];
                for (Index i = 0; i < 3; ++i) {
                    const Index h = 3 * f + i, o = other[h];
                    if (o == kInvalid) continue;
                    const Index g = o / 3;
                    // Consistent iff the two half-edges run in opposite directions.
                    const signed char want =
                        static_cast<signed char>(flip[f] ^ (forward(h) == forward(o) ? 1 : 0));
                    if (flip[g] == -1) {
                        flip[g] = want;
                        comp_of_face_[g] = comp;
                        nflipped += static_cast<Index>(want);
                        queue.push_back(g);
                    } else if (flip[g] != want && h < o) {
                        ++conflicts;
                    }
                }
            }
            const std::size_t size = queue.size() - begin;
            if (2 * static_cast<std::size_t>(nflipped) > size) {
                for (std::size_t qi = begin; qi < queue.size(); ++qi)
                    flip[queue[qi]] = static_cast<signed char>(1 - flip[queue[qi]]);
                nflipped = static_cast<Index>(size) - nflipped;
            }
            r_.faces_flipped += nflipped;
            ++comp;
        }
        num_manifold_comps_ = comp;
        if (conflicts)
            fail<MeshError>(opt_.source, ": cannot orient the surface consistently: ", conflicts,
                            " edges with conflicting orientation (a non-orientable component, such "
                            "as a Moebius strip)");
        if (r_.faces_flipped) apply_flips(flip, e);
    }

    // Flips the faces marked in @p flip, renaming their half-edges in @p e and opp_.
    void apply_flips(const std::vector<signed char>& flip, EdgeGroups& e) {
        for (Index f = 0; f < F_.size(); ++f)
            if (flip[f] == 1) flip_face(F_[f]);
        for (Index& h : e.he)
            if (flip[h / 3] == 1) h = flipped_he(h);
        std::vector<Index> renamed(opp_.size(), kInvalid);
        for (Index h = 0; h < opp_.size(); ++h) {
            const Index o = opp_[h];
            if (o == kInvalid) continue;
            renamed[flip[h / 3] == 1 ? flipped_he(h) : h] = flip[o / 3] == 1 ? flipped_he(o) : o;
        }
        opp_.swap(renamed);
    }

    Index count_nonmanifold(const EdgeGroups& e) const {
        Index n = 0;
        for (Index g = 0; g < e.num_groups(); ++g) n += e.count(g) > 2;
        return n;
    }

    // -- (4a) before pairing: components that are closed except along non-manifold edges
    // are turned outward, so that the pairing below separates solids touching along an
    // edge (rather than fusing them through it).
    void preorient_outward(EdgeGroups& e) {
        const Index nc = num_manifold_comps_;
        std::vector<char> touches(nc, 0), open(nc, 0);
        for (Index g = 0; g < e.num_groups(); ++g) {
            const Index c = e.count(g);
            for (Index k = e.start[g]; k < e.start[g + 1]; ++k) {
                const Index comp = comp_of_face_[e.he[k] / 3];
                if (c > 2) touches[comp] = 1;
                if (c == 1) open[comp] = 1;
            }
        }
        std::vector<double> volume(nc, 0.0);
        for (Index f = 0; f < F_.size(); ++f) {
            const Index comp = comp_of_face_[f];
            if (touches[comp] && !open[comp]) volume[comp] += signed_volume6(F_[f]);
        }
        std::vector<signed char> flip(F_.size(), 0);
        bool any = false;
        for (Index f = 0; f < F_.size(); ++f) {
            const Index comp = comp_of_face_[f];
            if (touches[comp] && !open[comp] && volume[comp] < 0.0) {
                flip[f] = 1;
                any = true;
            }
        }
        if (!any) return;
        for (Index c = 0; c < nc; ++c)
            if (touches[c] && !open[c] && volume[c] < 0.0) ++r_.components_flipped;
        apply_flips(flip, e);
    }

    double signed_volume6(const Face& f) const {
        const Vec3 a = pos(f[0]) - centre_, b = pos(f[1]) - centre_, c = pos(f[2]) - centre_;
        return a.dot(b.cross(c));
    }

    // -- (4b) pairing around non-manifold edges ---------------------------------------
    // The faces around the edge (a, b) are sorted by angle about it. A face running b -> a
    // has its back towards the next face counter-clockwise, a face running a -> b towards
    // the previous one; a backward face followed (ccw) by a forward face thus bound a wedge
    // of interior, and are paired (like matching brackets around the circle). Faces left
    // over are cut off along the edge.
    void pair_nonmanifold_edges(const EdgeGroups& e) {
        struct Around {
            double angle;
            Index h;
            bool fwd;
        };
        std::vector<Around> around;
        std::vector<Index> stack;
        for (Index g = 0; g < e.num_groups(); ++g) {
            if (e.count(g) <= 2) continue;
            const Index h0 = e.he[e.start[g]];
            const Index a = std::min(from(F_, h0), to(F_, h0)),
                        b = std::max(from(F_, h0), to(F_, h0));
            const Vec3 pa = pos(a), d = (pos(b) - pa).normalized();
            // An orthonormal frame (e1, e2 = d x e1) around the edge.
            Vec3 e1 = d.unitOrthogonal();
            const Vec3 e2 = d.cross(e1);
            around.clear();
            for (Index k = e.start[g]; k < e.start[g + 1]; ++k) {
                const Index h = e.he[k];
                const Index c = F_[h / 3][(h % 3 + 2) % 3];  // the third corner
                const Vec3 w = pos(c) - pa;
                around.push_back({std::atan2(w.dot(e2), w.dot(e1)), h, from(F_, h) == a});
            }
            std::sort(around.begin(), around.end(), [](const Around& x, const Around& y) {
                return x.angle < y.angle || (x.angle == y.angle && x.h < y.h);
            });
            const std::size_t n = around.size();
            std::vector<char> paired(n, 0);
            stack.clear();
            for (std::size_t step = 0; step < 2 * n; ++step) {
                const std::size_t i = step % n;
                if (paired[i]) continue;
                if (!around[i].fwd) {
                    if (step < n) stack.push_back(static_cast<Index>(i));
                } else if (!stack.empty()) {
                    const Index j = stack.back();
                    stack.pop_back();
                    if (paired[j]) continue;
                    paired[i] = paired[j] = 1;
                    opp_[around[i].h] = around[j].h;
                    opp_[around[j].h] = around[i].h;
                }
            }
            for (std::size_t i = 0; i < n; ++i)
                if (!paired[i]) opp_[around[i].h] = kInvalid;
            for (Index v : {a, b}) nonmanifold_edge_vertex_.push_back(v);
        }
        std::sort(nonmanifold_edge_vertex_.begin(), nonmanifold_edge_vertex_.end());
    }

    // -- (6) split vertices into fans -------------------------------------------------
    // Corners are joined across every linked edge; each class of corners at a vertex is a
    // fan. The fan met first (in face order) keeps the vertex, the others get copies.
    // Splits are counted as non-manifold vertices if @p count and the vertex is not an end
    // point of a cut edge (those splits are part of cutting the edge).
    void split_fans(bool count) {
        const Index nc = static_cast<Index>(F_.size() * 3);
        UnionFind uf(nc);
        for (Index h = 0; h < nc; ++h) {
            const Index o = opp_[h];
            if (o == kInvalid || o < h) continue;
            const Index x = from(F_, h), y = to(F_, h);
            uf.unite(h, corner_at(F_, o / 3, x));
            uf.unite(next_he(h), corner_at(F_, o / 3, y));
        }
        std::vector<Index> root_vertex(nc, kInvalid);
        // Per vertex: bit 0 = its index is taken by a fan, bit 1 = it was split.
        std::vector<std::uint8_t> state(nv_, 0);
        const Index limit = kInvalid - 1 - nc;
        if (nv_ > limit) fail<MeshError>(opt_.source, ": too many vertices for 32-bit indices");
        for (Index c = 0; c < nc; ++c) {
            const Index r = uf.find(c);
            Index& v = F_[c / 3][c % 3];
            if (root_vertex[r] == kInvalid) {
                if (!(state[v] & 1u)) {
                    state[v] |= 1u;
                    root_vertex[r] = v;
                } else {
                    state[v] |= 2u;
                    origin_.push_back(origin_[v]);
                    const Vec3 p = pos(v);
                    extra_pos_.insert(extra_pos_.end(), {p.x(), p.y(), p.z()});
                    root_vertex[r] = nv_++;
                }
            }
            v = root_vertex[r];
        }
        if (!count) return;
        for (Index v = 0; v < state.size(); ++v)
            if ((state[v] & 2u) && !std::binary_search(nonmanifold_edge_vertex_.begin(),
                                                       nonmanifold_edge_vertex_.end(), v))
                ++r_.nonmanifold_vertices_split;
    }

    // -- (4c) leftovers: faces on an edge with more than two faces, or on a two-face edge
    // that was not paired, are detached from the rest (they lose their links). Returns
    // whether anything changed.
    bool detach_leftovers(const EdgeGroups& e) {
        Index detached_edges = 0;
        for (Index g = 0; g < e.num_groups(); ++g) {
            const Index n = e.count(g);
            if (n == 1) continue;
            const Index h0 = e.he[e.start[g]];
            if (n == 2 && opp_[h0] == e.he[e.start[g] + 1]) continue;
            // Keep one linked pair (or the first face), detach the others.
            Index keep1 = h0, keep2 = kInvalid;
            for (Index k = e.start[g]; k < e.start[g + 1]; ++k) {
                const Index h = e.he[k];
                if (opp_[h] != kInvalid) {
                    keep1 = h;
                    keep2 = opp_[h];
                    break;
                }
            }
            for (Index k = e.start[g]; k < e.start[g + 1]; ++k) {
                const Index h = e.he[k];
                if (h == keep1 || h == keep2) continue;
                // Unlink every edge of the face: it is cut off along this edge, and its
                // vertices on this edge are duplicated (the fan split then does the rest).
                const Index f = h / 3;
                for (Index i = 0; i < 3; ++i) {
                    const Index hh = 3 * f + i;
                    if (opp_[hh] != kInvalid) {
                        opp_[opp_[hh]] = kInvalid;
                        opp_[hh] = kInvalid;
                    }
                }
            }
            ++detached_edges;
        }
        return detached_edges > 0;
    }

    // -- (9) components ---------------------------------------------------------------
    void select_components() {
        UnionFind uf(nv_);
        for (const Face& f : F_) {
            uf.unite(f[0], f[1]);
            uf.unite(f[1], f[2]);
        }
        std::vector<Index> label(nv_, kInvalid);
        std::vector<Index> faces_in;
        face_comp_.resize(F_.size());
        for (Index i = 0; i < F_.size(); ++i) {
            const Index r = uf.find(F_[i][0]);
            if (label[r] == kInvalid) {
                label[r] = static_cast<Index>(faces_in.size());
                faces_in.push_back(0);
            }
            face_comp_[i] = label[r];
            ++faces_in[label[r]];
        }
        num_comps_ = static_cast<Index>(faces_in.size());
        r_.components = num_comps_;
        if (!opt_.largest_component || num_comps_ <= 1) return;
        const Index best = static_cast<Index>(std::max_element(faces_in.begin(), faces_in.end()) -
                                              faces_in.begin());
        std::vector<Index> newface(F_.size(), kInvalid);
        Index n = 0;
        for (Index i = 0; i < F_.size(); ++i)
            if (face_comp_[i] == best) {
                newface[i] = n;
                F_[n++] = F_[i];
            }
        dropped_faces_ = static_cast<Index>(F_.size()) - n;
        F_.resize(n);
        // Links of the kept faces, renamed (links never cross components).
        std::vector<Index> opp(static_cast<std::size_t>(n) * 3, kInvalid);
        for (Index h = 0; h < opp_.size(); ++h) {
            const Index nf = newface[h / 3];
            if (nf != kInvalid && opp_[h] != kInvalid)
                opp[3 * nf + h % 3] = 3 * newface[opp_[h] / 3] + opp_[h] % 3;
        }
        opp_.swap(opp);
        r_.components_dropped = num_comps_ - 1;
        face_comp_.assign(F_.size(), 0);
        num_comps_ = 1;
    }

    // -- (8) closed components face outward --------------------------------------------
    // A component is closed when none of its half-edges is left without a partner.
    void orient_outward() {
        std::vector<char> open(num_comps_, 0);
        for (Index h = 0; h < opp_.size(); ++h)
            if (opp_[h] == kInvalid) open[face_comp_[h / 3]] = 1;
        std::vector<double> volume(num_comps_, 0.0);
        for (Index f = 0; f < F_.size(); ++f)
            if (!open[face_comp_[f]]) volume[face_comp_[f]] += signed_volume6(F_[f]);
        bool any = false;
        for (Index c = 0; c < num_comps_; ++c)
            if (!open[c] && volume[c] < 0.0) {
                ++r_.components_flipped;
                any = true;
            }
        if (!any) return;
        for (Index f = 0; f < F_.size(); ++f)
            if (!open[face_comp_[f]] && volume[face_comp_[f]] < 0.0) flip_face(F_[f]);
    }

    // -- (7) compaction: referenced vertices in index order, attributes follow ----------
    void compact() {
        std::vector<Index> newid(nv_, kInvalid);
        for (const Face& f : F_)
            for (Index v : f) newid[v] = 0;
        Index n = 0;
        for (Index v = 0; v < nv_; ++v)
            if (newid[v] == 0) newid[v] = n++;
        for (Face& f : F_)
            for (Index& v : f) v = newid[v];
        // Identity mapping (nothing removed, nothing added): leave the arrays alone.
        const bool identity = early_identity_ && n == nv0_ && nv_ == nv0_;
        if (!identity) {
            std::vector<Index> src(n);
            for (Index v = 0; v < nv_; ++v)
                if (newid[v] != kInvalid) src[newid[v]] = origin_[v];
            for (Attribute& a : mesh_.attributes()) {
                const std::size_t w = static_cast<std::size_t>(a.width);
                std::vector<double> data(static_cast<std::size_t>(n) * w);
                for (Index v = 0; v < n; ++v)
                    std::memcpy(data.data() + v * w,
                                a.data.data() + static_cast<std::size_t>(src[v]) * w,
                                w * sizeof(double));
                a.data.swap(data);
            }
            mesh_.resize_vertices(n);
        }
        mesh_.faces() = std::move(F_);
    }

    // -- (10) warnings ----------------------------------------------------------------
    void report() {
        auto warn = [&](Index count, auto&&... what) {
            if (count)
                log_message(opt_.log, LogLevel::Warning,
                            detail::concat(opt_.source, ": ", what...));
        };
        const Index w = r_.welded_vertices, dg = r_.degenerate_faces_removed,
                    du = r_.duplicate_faces_removed, ne = r_.nonmanifold_edges_cut,
                    nvs = r_.nonmanifold_vertices_split, ff = r_.faces_flipped,
                    cf = r_.components_flipped, iso = r_.isolated_vertices_removed,
                    cd = r_.components_dropped;
        warn(w, "welded ", w, " duplicate vertices");
        warn(dg, "removed ", dg, " degenerate faces");
        warn(du, "removed ", du, " duplicate faces");
        warn(ne, "cut ", ne, " non-manifold edges");
        warn(nvs, "split ", nvs, " non-manifold vertices");
        warn(ff, "flipped ", ff, " faces to orient the surface consistently");
        warn(cf, "flipped ", cf, " closed components to face outward");
        warn(iso, "removed ", iso, " isolated vertices");
        warn(cd, "kept the largest of ", r_.components, " components, dropped ", cd, " (",
             dropped_faces_, " faces)");
        if (mesh_.num_faces() == 0)
            fail<MeshError>(opt_.source, ": no faces left after preparation");
    }

    // Logs the time since the previous phase (LogLevel::Debug).
    void phase(const char* name) {
        const auto now = std::chrono::steady_clock::now();
        if (opt_.log)
            log_message(
                opt_.log, LogLevel::Debug,
                detail::concat(
                    opt_.source, ": prepare: ", name, " took ",
                    std::chrono::duration_cast<std::chrono::milliseconds>(now - last_).count(),
                    " ms"));
        last_ = now;
    }

    Mesh& mesh_;
    const PrepareOptions& opt_;
    std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
    PrepareReport r_;
    const Index nv0_;
    Index nv_ = 0;
    double diag_ = 0.0;
    Vec3 centre_ = Vec3::Zero();
    std::vector<Face> F_;
    std::vector<Index> rep_;        // weld target of every input vertex (empty: none)
    bool early_identity_ = false;   // compact_early() kept every vertex
    const double* base_ = nullptr;  // positions of vertices 0..nbase_-1
    Index nbase_ = 0;
    std::vector<double> compact_pos_;  // base_ after compact_early(), unless identity
    std::vector<double> extra_pos_;    // positions of split copies nbase_, nbase_ + 1, ...
    std::vector<Index> origin_;        // input vertex of every current vertex
    std::vector<Index> opp_;           // linked half-edge across each edge
    std::vector<Index> comp_of_face_;  // components through manifold edges (round 1)
    Index num_manifold_comps_ = 0;
    std::vector<Index> nonmanifold_edge_vertex_;
    std::vector<Index> face_comp_;
    Index num_comps_ = 0;
    Index degenerate_removed_ = 0;
    Index dropped_faces_ = 0;
};

}  // namespace

PrepareReport prepare(Mesh& mesh, const PrepareOptions& options) {
    if (!std::isfinite(options.weld_tolerance))
        fail<InvalidArgument>(options.source, ": weld_tolerance must be finite (got ",
                              options.weld_tolerance, "; negative: no welding)");
    if (!(options.degenerate_area >= 0.0))
        fail<InvalidArgument>(options.source, ": degenerate_area must be >= 0");
    return Preparer(mesh, options).run();
}

}  // namespace molmra
