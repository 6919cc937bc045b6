#include <omp.h>

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/halfedge.hpp>
#include <string>

#include "edge_map.hpp"
#include "weights.hpp"

namespace molmra {

namespace {

constexpr double kPi = 3.14159265358979323846;
// Loops shorter than this run on one thread: spawning threads costs more than it saves.
constexpr std::ptrdiff_t kParallelMin = 16384;
// A cost bound that never stops a cost evaluation early.
constexpr double kNoBound = std::numeric_limits<double>::infinity();
// Live vertices per spatial block of the collapse pass (collapse_blocks()).
constexpr std::size_t kBlockSize = 8192;

// Symmetric 4x4 quadric (a11 a12 a13 a14 a22 a23 a24 a33 a34 a44).
struct Quadric {
    std::array<double, 10> q{};
    void add_plane(const Vec3& n, double d, double w) {
        const double a = n.x(), b = n.y(), c = n.z();
        q[0] += w * a * a;
        q[1] += w * a * b;
        q[2] += w * a * c;
        q[3] += w * a * d;
        q[4] += w * b * b;
        q[5] += w * b * c;
        q[6] += w * b * d;
        q[7] += w * c * c;
        q[8] += w * c * d;
        q[9] += w * d * d;
    }
    void operator+=(const Quadric& o) {
        for (int i = 0; i < 10; ++i) q[i] += o.q[i];
    }
    double eval(const Vec3& p) const {
        const double x = p.x(), y = p.y(), z = p.z();
        return q[0] * x * x + 2 * q[1] * x * y + 2 * q[2] * x * z + 2 * q[3] * x + q[4] * y * y +
               2 * q[5] * y * z + 2 * q[6] * y + q[7] * z * z + 2 * q[8] * z + q[9];
    }
};

// Smallest number of vertices of a triangulation of the closed orientable surface of genus g
// (Jungerman and Ringel; 10 for genus 2).
Index min_triangulation_vertices(long long genus) {
    if (genus <= 0) return 4;
    if (genus == 2) return 10;
    const double v = (7.0 + std::sqrt(1.0 + 48.0 * static_cast<double>(genus))) / 2.0;
    return static_cast<Index>(std::ceil(v - 1e-9));
}

struct Candidate {
    double cost;
    Index v;
    Index h;
    std::uint8_t penalty;
};

class Decomposer {
public:
    Decomposer(const Mesh& mesh, const DecomposeOptions& opt)
        : opt_(opt),
          mesh_(mesh),
          n_(mesh.num_vertices()),
          ncomp_(mesh.num_components()),
          C_(mesh.num_vertices(), mesh.faces()) {
        threads_ = opt.threads > 0 ? opt.threads : omp_get_max_threads();
        const double s = std::sin(opt.min_angle_degrees * kPi / 180.0);
        min_sin2_ = s * s;
        P_.resize(n_);
        for (Index v = 0; v < n_; ++v) P_[v] = mesh.position(v);
        values_.resize(static_cast<std::size_t>(n_) * ncomp_);
        int off = 0;
        for (const auto& a : mesh.attributes()) {
            for (Index v = 0; v < n_; ++v)
                for (int c = 0; c < a.width; ++c)
                    values_[static_cast<std::size_t>(v) * ncomp_ + off + c] =
                        a.data[static_cast<std::size_t>(v) * a.width + c];
            off += a.width;
        }
        locked_.assign(n_, 0);
        // Border status never changes under half-edge collapses (border vertices move only
        // along the border), so it is computed once.
        border_.assign(n_, 0);
        for (Index v = 0; v < n_; ++v) border_[v] = C_.is_border(v) ? 1 : 0;
        label_components();
        if (opt.cost == CollapseCost::Quadric) init_quadrics();
        init_morton();
    }

    // Zero-area faces, isolated vertices and duplicate faces of opposite orientation (the
    // only duplicates that the connectivity accepts: a two-face "pillow").
    void check_input() const {
        Index zero = 0, isolated = 0, pillows = 0;
        const auto& faces = mesh_.faces();
        for (Index f = 0; f < faces.size(); ++f) {
            const Vec3& a = P_[faces[f][0]];
            if ((P_[faces[f][1]] - a).cross(P_[faces[f][2]] - a).squaredNorm() == 0.0) ++zero;
            const Index o0 = C_.opposite(3 * f), o1 = C_.opposite(3 * f + 1),
                        o2 = C_.opposite(3 * f + 2);
            if (o0 != kInvalid && o1 != kInvalid && o2 != kInvalid && o0 / 3 == o1 / 3 &&
                o1 / 3 == o2 / 3)
                ++pillows;
        }
        for (Index v = 0; v < n_; ++v)
            if (!C_.is_alive(v)) ++isolated;
        if (zero || isolated || pillows)
            fail<MeshError>("decompose: invalid mesh (run prepare() first): ", zero,
                            " degenerate faces, ", pillows, " duplicate faces, ", isolated,
                            " isolated vertices");
    }

    Hierarchy run() {
        Hierarchy h;
        h.num_vertices = n_;
        h.cost = opt_.cost;
        h.weights = opt_.weights;
        for (const auto& a : mesh_.attributes()) h.attributes.push_back({a.name, a.width, a.type});
        std::vector<Index> live;
        live.reserve(n_);
        for (Index v = 0; v < n_; ++v)
            if (C_.is_alive(v)) live.push_back(v);
        std::vector<Candidate> cands;
        for (int level = 0; opt_.max_levels == 0 || level < opt_.max_levels; ++level) {
            auto t0 = std::chrono::steady_clock::now();
            Level L;
            assign_blocks();
            analyze_level(live, L, cands);
            auto t1 = std::chrono::steady_clock::now();
            if (cands.empty()) break;
            sort_candidates(cands);
            auto t2 = std::chrono::steady_clock::now();
            Buffer<Index> removed = collapse_blocks(cands, L);
            auto t3 = std::chrono::steady_clock::now();
            if (removed.empty()) break;

            remove_from_live(live, removed);
            const std::size_t nremoved = removed.size();
            L.removed = std::move(removed);
            h.levels.push_back(std::move(L));
            auto t4 = std::chrono::steady_clock::now();
            tm_[0] += std::chrono::duration<double>(t1 - t0).count();
            tm_[1] += std::chrono::duration<double>(t2 - t1).count();
            tm_[2] += std::chrono::duration<double>(t3 - t2).count();
            tm_[3] += std::chrono::duration<double>(t4 - t3).count();
            log_message(opt_.log, LogLevel::Info,
                        "level " + std::to_string(level) + ": " +
                            std::to_string(live.size() + nremoved) + " vertices, removed " +
                            std::to_string(nremoved));
            if (opt_.progress &&
                !opt_.progress(1.0 - static_cast<double>(live.size()) / n_, "decompose"))
                fail<Cancelled>("decompose: cancelled");
        }
        if (opt_.log) {
            char buf[256];
            std::snprintf(
                buf, sizeof buf,
                "decompose phases (s): rows and candidates %.3f, sorting %.3f, "
                "collapses %.3f (%lld of %lld block candidates deferred), bookkeeping %.3f",
                tm_[0], tm_[1], tm_[2], deferred_, blocked_, tm_[3]);
            opt_.log(LogLevel::Debug, buf);
        }
        h.base_vertices = live;
        h.base_faces = C_.live_faces();
        h.base_values.resize(live.size() * ncomp_);
        for (std::size_t i = 0; i < live.size(); ++i)
            std::copy_n(values_.begin() + static_cast<std::ptrdiff_t>(live[i]) * ncomp_, ncomp_,
                        h.base_values.begin() + static_cast<std::ptrdiff_t>(i) * ncomp_);
        return h;
    }

private:
    // Components, and per component the minimal vertex count its genus and borders allow.
    void label_components() {
        comp_.assign(n_, kInvalid);
        std::vector<char> on_loop(n_, 0);
        std::vector<Index> members, nb;
        for (Index s = 0; s < n_; ++s) {
            if (comp_[s] != kInvalid || !C_.is_alive(s)) continue;
            const Index id = static_cast<Index>(comp_count_.size());
            // A vertex has valence - 1 outgoing half-edges on the border (one of them a border
            // half-edge) and valence of them inside.
            long long half_edges = 0, border_half = 0;
            members.assign(1, s);
            comp_[s] = id;
            for (std::size_t i = 0; i < members.size(); ++i) {
                const Index v = members[i];
                half_edges += C_.valence(v) - border_[v];
                border_half += border_[v];
                C_.ring(v, nb);
                for (Index w : nb)
                    if (comp_[w] == kInvalid) {
                        comp_[w] = id;
                        members.push_back(w);
                    }
            }
            // Border loops: follow outgoing border half-edges from vertex to vertex.
            long long loops = 0;
            for (Index v : members) {
                if (!border_[v] || on_loop[v]) continue;
                ++loops;
                Index w = v;
                do {
                    on_loop[w] = 1;
                    w = C_.to(C_.outgoing(w));
                } while (!on_loop[w]);
            }
            const long long F = half_edges / 3;
            const long long E = (half_edges + border_half) / 2;
            const long long chi = static_cast<long long>(members.size()) - E + F;
            const long long genus = std::max(0LL, (2 - chi - loops) / 2);
            comp_count_.push_back(static_cast<Index>(members.size()));
            comp_min_.push_back(std::max(opt_.min_vertices, min_triangulation_vertices(genus) +
                                                                static_cast<Index>(2 * loops)));
        }
    }

    void init_quadrics() {
        Q_.assign(n_, Quadric{});
        for (const Face& f : mesh_.faces()) {
            const Vec3 a = P_[f[0]], b = P_[f[1]], c = P_[f[2]];
            Vec3 nrm = (b - a).cross(c - a);
            const double area2 = nrm.norm();
            if (!(area2 > 0.0)) continue;
            nrm /= area2;
            const double d = -nrm.dot(a);
            for (Index v : f) Q_[v].add_plane(nrm, d, 0.5 * area2);
        }
    }

    // True if no face around v flips or becomes too thin when v moves onto p.
    bool geometry_ok(Index v, Index p) const {
        const Vec3& x = P_[p];
        const Vec3& xv = P_[v];
        bool ok = true;
        C_.for_each_outgoing(v, [&](Index h) {
            if (!ok) return;
            const Index a = C_.to(h), b = C_.to(Connectivity::next(h));
            if (a == p || b == p) return;
            const Vec3& pa = P_[a];
            const Vec3& pb = P_[b];
            const Vec3 n_old = (pa - xv).cross(pb - xv);
            const Vec3 e0 = pa - x, e1 = pb - x, e2 = pb - pa;
            const Vec3 n_new = e0.cross(e1);
            if (!(n_old.dot(n_new) > 0.0)) {
                ok = false;
                return;
            }
            const double a2 = n_new.squaredNorm();
            const double l0 = e0.squaredNorm(), l1 = e1.squaredNorm(), l2 = e2.squaredNorm();
            // sin^2 of each corner angle = |n|^2 / (|u|^2 |v|^2)
            if (a2 < min_sin2_ * l0 * l1 || a2 < min_sin2_ * l0 * l2 || a2 < min_sin2_ * l1 * l2)
                ok = false;
        });
        return ok;
    }

    // The faces around v with what the dihedral cost needs of them, computed once per vertex
    // and shared by all its candidate parents.
    struct FanFace {
        Index a, b;
        Vec3 pa, pb;    // positions of a and b
        Vec3 n_old;     // unit normal of (v, a, b)
        Vec3 n_outer;   // unit normal of the face across (a, b), or zero
        double len_ab;  // |a - b| if the face across (a, b) exists and is not degenerate, else 0
    };
    // Everything one traversal of v's fan gathers.
    struct Fan {
        std::vector<Index> ring;     // ordered ccw 1-ring (as Connectivity::ring), k entries
        std::vector<Vec3> pos;       // positions of ring
        std::vector<Index> out;      // outgoing half-edges, out[j] points to ring[j]
        std::vector<FanFace> faces;  // face (v, ring[j], ring[j+1]) of out[j] (dihedral cost only)
        std::vector<double> cot;     // cotangent weights (closed fans, Cotangent scheme only)
        std::size_t nout = 0;        // k for a closed fan, k - 1 for a border fan
        bool closed = true;
        bool cot_ok = false;  // cot holds usable, unnormalized cotangent weights
    };

    // Gathers v's fan; with @p rows, also its unnormalized cotangent weights (closed fans).
    void gather(Index v, Fan& f, bool rows) const {
        const std::size_t cap = C_.valence(v) + 1;
        if (f.ring.size() < cap) {
            f.ring.resize(cap);
            f.pos.resize(cap);
            f.out.resize(cap);
            f.faces.resize(cap);
            f.cot.resize(cap);
        }
        const Index start = C_.outgoing(v);
        Index h = start, last = start;
        std::size_t k = 0;
        do {
            f.out[k] = h;
            f.ring[k++] = C_.to(h);
            last = h;
            h = C_.rotate_ccw(h);
        } while (h != kInvalid && h != start);
        f.nout = k;
        f.closed = h != kInvalid;
        if (!f.closed) f.ring[k++] = C_.from(Connectivity::prev(last));
        for (std::size_t j = 0; j < k; ++j) f.pos[j] = P_[f.ring[j]];
        const bool dihedral = opt_.cost == CollapseCost::Dihedral;
        const bool cot = rows && f.closed && opt_.weights == WeightScheme::Cotangent;
        f.cot_ok = cot;
        if (!dihedral && !cot) return;
        if (cot) std::fill_n(f.cot.begin(), k, 0.0);
        const Vec3& xv = P_[v];
        for (std::size_t j = 0; j < f.nout; ++j) {
            const std::size_t jb = j + 1 == k ? 0 : j + 1;
            const Vec3& pa = f.pos[j];
            const Vec3& pb = f.pos[jb];
            const Vec3 u = pa - xv, w = pb - xv;
            const Vec3 n = u.cross(w);
            const double area2 = n.squaredNorm();
            if (cot) {
                // Triangle (v, a, b): the angle at b is opposite edge (v, a), the angle at a
                // is opposite edge (v, b); degenerate when a corner's sine is below 1e-10.
                const Vec3 e = pb - pa;
                const double lu = u.squaredNorm(), lw = w.squaredNorm(), le = e.squaredNorm();
                if (!(area2 > 1e-20 * lu * lw) || !(area2 > 1e-20 * lu * le) ||
                    !(area2 > 1e-20 * lw * le)) {
                    f.cot_ok = false;
                } else {
                    const double inv = 1.0 / std::sqrt(area2);
                    f.cot[j] += w.dot(e) * inv;
                    f.cot[jb] -= u.dot(e) * inv;
                }
            }
            if (!dihedral) continue;
            FanFace& F = f.faces[j];
            F.a = f.ring[j];
            F.b = f.ring[jb];
            F.pa = pa;
            F.pb = pb;
            const double nn = std::sqrt(area2);
            F.n_old = nn > 0.0 ? Vec3(n * (1.0 / nn)) : Vec3::Zero();
            F.n_outer = Vec3::Zero();
            F.len_ab = 0.0;
            const Index o = C_.opposite(Connectivity::next(f.out[j]));
            if (o != kInvalid) {
                const Vec3& q = P_[C_.from(o)];
                const Vec3 no = (P_[C_.to(o)] - q).cross(P_[C_.to(Connectivity::next(o))] - q);
                const double nno = no.norm();
                if (nno > 0.0) {
                    F.n_outer = no * (1.0 / nno);
                    F.len_ab = (pa - pb).norm();
                }
            }
        }
    }

    // Integrated bending of the re-triangulated neighbourhood of p after v -> p: for every
    // new face (p, a, b), (1 - n_new . n_outer) |a - b| across the ring edge plus
    // (1 - n_new . n_old) |p - a| against the face it replaces. Every term is non-negative,
    // so the sum stops early (returning a value above @p bound) once it exceeds @p bound.
    double dihedral_cost(Index v, Index p, const Fan& fan, double bound) const {
        const Vec3& x = P_[p];
        double cost = 0.0;
        for (std::size_t j = 0; j < fan.nout; ++j) {
            const FanFace& f = fan.faces[j];
            if (f.a == p || f.b == p) continue;
            const Vec3 da = f.pa - x;
            const Vec3 n_new = da.cross(f.pb - x);
            const double nn = n_new.norm();
            if (!(nn > 0.0)) return 1e30;
            const double inv = 1.0 / nn;
            cost += (1.0 - inv * n_new.dot(f.n_outer)) * f.len_ab +
                    (1.0 - inv * n_new.dot(f.n_old)) * da.norm();
            if (cost > bound) return cost;
        }
        return cost + 1e-9 * (P_[v] - x).norm();
    }

    double cost(Index v, Index p, const Fan& fan, double bound) const {
        switch (opt_.cost) {
            case CollapseCost::Edge:
                return (P_[v] - P_[p]).squaredNorm();  // monotone in |v - p|
            case CollapseCost::Quadric: {
                Quadric q = Q_[v];
                q += Q_[p];
                return std::max(0.0, q.eval(P_[p])) + 1e-12 * (P_[v] - P_[p]).squaredNorm();
            }
            case CollapseCost::Dihedral:
                return dihedral_cost(v, p, fan, bound);
        }
        return 0.0;
    }

    std::uint8_t penalty(Index v, Index h) const {
        // Creates an interior vertex of valence 3 (left, right, or the parent).
        const Index p = C_.to(h);
        const Index l = C_.to(Connectivity::next(h));
        if (!border_[l] && C_.valence(l) == 4) return 1;
        const Index ho = C_.opposite(h);
        if (ho != kInvalid) {
            const Index r = C_.to(Connectivity::next(ho));
            if (!border_[r] && C_.valence(r) == 4) return 1;
        }
        if (!border_[p] && C_.valence(p) + C_.valence(v) == 7) return 1;
        return 0;
    }

    // All parents of v in the current mesh ordered by (penalty, cost), into out.
    void parents(Index v, std::vector<Candidate>& out) const {
        out.clear();
        thread_local Fan fan;
        gather(v, fan, false);
        const bool border = !fan.closed;
        for (std::size_t j = 0; j < fan.nout; ++j) {
            const Index h = fan.out[j];
            if (border && C_.opposite(h) != kInvalid) continue;
            out.push_back({cost(v, C_.to(h), fan, kNoBound), v, h, penalty(v, h)});
        }
        std::sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) {
            return a.penalty < b.penalty || (a.penalty == b.penalty && a.cost < b.cost);
        });
    }

    // The cheapest parent of v by (penalty, cost) given its gathered fan, the first in ccw
    // order among equals (h == kInvalid if v has none). Costs stop early once they exceed
    // the best so far.
    Candidate best_parent(Index v, const Fan& fan) const {
        const bool border = !fan.closed;
        Candidate best{kNoBound, v, kInvalid, 255};
        for (std::size_t j = 0; j < fan.nout; ++j) {
            const Index h = fan.out[j];
            if (border && C_.opposite(h) != kInvalid) continue;
            const std::uint8_t pen = penalty(v, h);
            if (pen > best.penalty) continue;
            const double bound = pen == best.penalty ? best.cost : kNoBound;
            const double c = cost(v, C_.to(h), fan, bound);
            if (pen < best.penalty || c < best.cost) best = {std::max(c, 0.0), v, h, pen};
        }
        return best;
    }

    // One pass over the live vertices (rows in live order): relaxation weights and details
    // of every row, and every live vertex's cheapest collapse into @p cands. Validity is checked
    // when a candidate is visited (collapse_set), which skips the checks of the many candidates
    // that a neighbour's collapse locks first.
    void analyze_level(const std::vector<Index>& live, Level& L, std::vector<Candidate>& cands) {
        const std::size_t m = live.size();
        L.rows.assign(live.begin(), live.end());
        L.offsets.resize(m + 1);
        L.offsets[0] = 0;
        for (std::size_t i = 0; i < m; ++i) L.offsets[i + 1] = L.offsets[i] + C_.valence(live[i]);
        const std::size_t nnz = L.offsets[m];
        L.ring.resize(nnz);
        L.weights.resize(nnz);
        L.closed.resize(m);
        L.scheme.resize(m);
        L.details.resize(m * ncomp_);
        cands.resize(m);
        const std::ptrdiff_t sm = static_cast<std::ptrdiff_t>(m);
#pragma omp parallel num_threads(threads_) if (sm > kParallelMin)
        {
            Fan fan;
#pragma omp for schedule(dynamic, 2048)
            for (std::ptrdiff_t i = 0; i < sm; ++i) {
                const Index v = live[i];
                gather(v, fan, true);
                const std::size_t k = L.offsets[i + 1] - L.offsets[i];
                std::uint8_t inside = 1;
                for (std::size_t j = 0; j < k; ++j)
                    inside = static_cast<std::uint8_t>(inside & (blk_[fan.ring[j]] == blk_[v]));
                uni1_[v] = inside;
                const std::size_t o = L.offsets[i];
                std::copy_n(fan.ring.begin(), k, L.ring.begin() + static_cast<std::ptrdiff_t>(o));
                double* w = L.weights.data() + o;
                bool done = false;
                if (fan.cot_ok) {
                    std::copy_n(fan.cot.begin(), k, w);
                    done = detail::normalize_weights(k, w);
                    if (done) L.scheme[i] = static_cast<std::uint8_t>(WeightScheme::Cotangent);
                }
                if (!done) {
                    // The fallbacks (docs/algorithms.md): mean-value for unusable cotangent
                    // weights, chord length on borders.
                    const bool cot = fan.closed && opt_.weights == WeightScheme::Cotangent;
                    const WeightScheme asked = cot ? WeightScheme::MeanValue : opt_.weights;
                    L.scheme[i] = static_cast<std::uint8_t>(
                        detail::relaxation_weights(P_[v], fan.pos.data(), k, fan.closed, asked, w));
                }
                L.closed[i] = fan.closed ? 1 : 0;
                double* d = L.details.data() + static_cast<std::size_t>(i) * ncomp_;
                const double* fv = values_.data() + static_cast<std::size_t>(v) * ncomp_;
                for (int c = 0; c < ncomp_; ++c) d[c] = fv[c];
                for (std::size_t j = 0; j < k; ++j) {
                    const double* fj =
                        values_.data() + static_cast<std::size_t>(fan.ring[j]) * ncomp_;
                    const double wj = w[j];
                    for (int c = 0; c < ncomp_; ++c) d[c] -= wj * fj[c];
                }
                cands[i] = {0.0, v, kInvalid, 0};
                if (comp_count_[comp_[v]] > comp_min_[comp_[v]]) cands[i] = best_parent(v, fan);
            }
        }
        cands.erase(std::remove_if(cands.begin(), cands.end(),
                                   [](const Candidate& c) { return c.h == kInvalid; }),
                    cands.end());
    }

    // The best valid collapse of v (kInvalid if none), given v's ring; @p first is the
    // cheapest candidate found when the level started (v's fan has not changed since).
    Index best_valid(Index v, Index first, const std::vector<Index>& ring_v) {
        if (C_.collapse_ok(first, &ring_v) && geometry_ok(v, C_.to(first))) return first;
        thread_local std::vector<Candidate> others;
        parents(v, others);
        for (const Candidate& c : others)
            if (c.h != first && C_.collapse_ok(c.h, &ring_v) && geometry_ok(v, C_.to(c.h)))
                return c.h;
        return kInvalid;
    }

    // Orders the candidates by (penalty, cost, index).
    static void sort_candidates(std::vector<Candidate>& cands) {
        // Stable radix sort on (penalty, cost): costs are non-negative, so their bit patterns
        // order like their values and the sign bit is free for the penalty; stability keeps
        // index order among equal keys.
        detail::radix_sort_by_key(cands, [](const Candidate& c) {
            return (std::uint64_t{c.penalty} << 63) | std::bit_cast<std::uint64_t>(c.cost);
        });
    }

    // Greedy maximal independent set of collapses; returns removed vertices in collapse order.
    // Collapses v into its best valid parent (the level's candidate @p first tried first) and
    // locks v and its 1-ring @p nb (filled by the caller); false if no parent is valid.
    bool collapse_vertex(Index v, Index first, const std::vector<Index>& nb,
                         Connectivity::Collapse& rec) {
        const Index h = best_valid(v, first, nb);
        if (h == kInvalid) return false;
        locked_[v] = 1;
        for (const Index w : nb) locked_[w] = 1;
        rec = C_.collapse(h, false);
        if (opt_.cost == CollapseCost::Quadric) Q_[rec.p] += Q_[v];
        return true;
    }

    // Appends the collapse of v to the level.
    void record(Level& L, Buffer<Index>& removed, Index v, const Connectivity::Collapse& c) {
        removed.push_back(v);
        L.parent.push_back(c.p);
        L.left.push_back(c.left);
        L.right.push_back(c.right);
        --comp_count_[comp_[v]];
    }

    // Greedy maximal independent set of collapses in cost order; returns removed vertices in
    // collapse order.
    Buffer<Index> collapse_set(const std::vector<Candidate>& cands, Level& L) {
        Buffer<Index> removed;
        std::vector<Index> nb;
        for (const Candidate& c : cands) {
            const Index v = c.v;
            if (locked_[v]) continue;
            const Index comp = comp_[v];
            if (comp_count_[comp] <= comp_min_[comp]) continue;
            C_.ring(v, nb);
            Connectivity::Collapse rec;
            if (collapse_vertex(v, c.h, nb, rec)) record(L, removed, v, rec);
        }
        for (const Index v : L.rows) locked_[v] = 0;
        return removed;
    }

    // Morton order of the vertices (21 bits per axis over the bounding box), computed once.
    void init_morton() {
        Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
        order_.clear();
        for (Index v = 0; v < n_; ++v) {
            if (!C_.is_alive(v)) continue;
            lo = lo.cwiseMin(P_[v]);
            hi = hi.cwiseMax(P_[v]);
            order_.push_back(v);
        }
        if (order_.empty()) return;
        const Vec3 ext = (hi - lo).cwiseMax(Vec3::Constant(1e-300));
        auto spread = [](std::uint64_t x) {
            x &= 0x1fffff;
            x = (x | x << 32) & 0x1f00000000ffffULL;
            x = (x | x << 16) & 0x1f0000ff0000ffULL;
            x = (x | x << 8) & 0x100f00f00f00f00fULL;
            x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
            x = (x | x << 2) & 0x1249249249249249ULL;
            return x;
        };
        std::vector<std::uint64_t> key(n_, 0);
        for (const Index v : order_) {
            const Vec3 q = (P_[v] - lo).cwiseQuotient(ext) * 2097151.0;
            key[v] = spread(static_cast<std::uint64_t>(q.x())) |
                     spread(static_cast<std::uint64_t>(q.y())) << 1 |
                     spread(static_cast<std::uint64_t>(q.z())) << 2;
        }
        detail::radix_sort_by_key(order_, [&](Index v) { return key[v]; });
        blk_.assign(n_, 0);
        uni1_.assign(n_, 0);
    }

    // Cuts the live vertices, in Morton order, into blocks of kBlockSize.
    void assign_blocks() {
        order_.erase(
            std::remove_if(order_.begin(), order_.end(), [&](Index v) { return !C_.is_alive(v); }),
            order_.end());
        for (std::size_t i = 0; i < order_.size(); ++i)
            blk_[order_[i]] = static_cast<Index>(i / kBlockSize);
        nblocks_ = (order_.size() + kBlockSize - 1) / kBlockSize;
    }

    // True if no component can reach its minimal size during this level, whatever
    // collapses: the vertices collapsed in one level are pairwise non-adjacent, so no two
    // share a face, and each has at least three faces, so a component with F faces loses
    // at most F / 3 vertices.
    bool far_from_minimum(const std::vector<Candidate>& cands) const {
        const std::size_t nc = comp_count_.size();
        std::vector<Index> n(nc, 0), faces(nc, 0);
        for (const Candidate& c : cands) ++n[comp_[c.v]];
        for (Index f = 0; f < C_.num_face_slots(); ++f)
            if (C_.face_alive(f)) ++faces[comp_[C_.face(f)[0]]];
        for (std::size_t k = 0; k < nc; ++k) {
            const Index most = std::min({n[k], faces[k] / 3, comp_count_[k]});
            if (n[k] > 0 && comp_count_[k] - most < comp_min_[k]) return false;
        }
        return true;
    }

    // The collapse pass over spatial blocks (docs/algorithms.md): the candidates whose
    // closed 2-ring lies in one block are visited block by block, each block in cost order
    // and the blocks concurrently; the others, in cost order, after all blocks. A
    // candidate's outcome depends only on the mesh within distance 2 of it, and a collapse
    // changes the mesh only within distance 1 and locks that 1-ring, so blocks do not
    // interact: the result depends on the blocks (fixed by the geometry), never on the
    // thread count. Levels where a component may reach its minimal size use the plain
    // sequential pass (collapse_set()).
    Buffer<Index> collapse_blocks(const std::vector<Candidate>& cands, Level& L) {
        if (nblocks_ <= 1 || !far_from_minimum(cands)) return collapse_set(cands, L);
        const std::size_t nc = cands.size();
        std::vector<Index> start(nblocks_ + 1, 0), idx(nc);
        for (const Candidate& c : cands) ++start[blk_[c.v] + 1];
        for (std::size_t b = 0; b < nblocks_; ++b) start[b + 1] += start[b];
        {
            std::vector<Index> fill(start.begin(), start.end() - 1);
            for (std::size_t r = 0; r < nc; ++r)
                idx[fill[blk_[cands[r].v]]++] = static_cast<Index>(r);
        }
        // Per candidate: 0 skipped, 1 collapsed in its block, 2 deferred.
        std::vector<std::uint8_t> state(nc, 0);
        std::vector<Connectivity::Collapse> rec(nc);
        const std::ptrdiff_t nb_blocks = static_cast<std::ptrdiff_t>(nblocks_);
#pragma omp parallel num_threads(threads_)
        {
            std::vector<Index> nb;
#pragma omp for schedule(dynamic, 1)
            for (std::ptrdiff_t b = 0; b < nb_blocks; ++b) {
                for (Index t = start[b]; t < start[b + 1]; ++t) {
                    const Index r = idx[t];
                    const Index v = cands[r].v;
                    if (locked_[v]) continue;
                    C_.ring(v, nb);
                    bool inside = uni1_[v] != 0;
                    for (std::size_t j = 0; inside && j < nb.size(); ++j)
                        inside = uni1_[nb[j]] != 0 && blk_[nb[j]] == static_cast<Index>(b);
                    if (!inside) {
                        state[r] = 2;
                        continue;
                    }
                    if (collapse_vertex(v, cands[r].h, nb, rec[r])) state[r] = 1;
                }
            }
        }
        Buffer<Index> removed;
        for (std::size_t t = 0; t < nc; ++t)
            if (state[idx[t]] == 1) record(L, removed, cands[idx[t]].v, rec[idx[t]]);
        blocked_ += static_cast<long long>(nc);
        std::vector<Index> nb;
        for (std::size_t r = 0; r < nc; ++r) {
            if (state[r] != 2) continue;
            ++deferred_;
            const Index v = cands[r].v;
            if (locked_[v]) continue;
            C_.ring(v, nb);
            Connectivity::Collapse c;
            if (collapse_vertex(v, cands[r].h, nb, c)) record(L, removed, v, c);
        }
        for (const Index v : L.rows) locked_[v] = 0;
        return removed;
    }

    // Removes the level's removed vertices from the live list (which stays increasing).
    void remove_from_live(std::vector<Index>& live, const Buffer<Index>& removed) {
        for (Index v : removed) locked_[v] = 2;
        live.erase(
            std::remove_if(live.begin(), live.end(), [&](Index v) { return locked_[v] == 2; }),
            live.end());
        for (Index v : removed) locked_[v] = 0;
    }

    const DecomposeOptions& opt_;
    const Mesh& mesh_;
    Index n_;
    int ncomp_;
    int threads_ = 1;
    double min_sin2_ = 0.0;
    Connectivity C_;
    Buffer<Vec3> P_;
    Buffer<double> values_;
    std::vector<std::uint8_t> locked_;
    std::vector<std::uint8_t> border_;
    std::vector<Index> order_;        // live vertices in Morton order of their positions
    std::vector<Index> blk_;          // spatial block of every live vertex
    std::vector<std::uint8_t> uni1_;  // 1 if the vertex's 1-ring lies in its block
    std::size_t nblocks_ = 0;
    long long blocked_ = 0, deferred_ = 0;  // candidates of block passes, deferred ones (Debug log)
    double tm_[4] = {0, 0, 0, 0};
    std::vector<Index> comp_;
    std::vector<Index> comp_count_, comp_min_;
    std::vector<Quadric> Q_;
};

}  // namespace

Hierarchy decompose(const Mesh& mesh, const DecomposeOptions& options) {
    if (options.min_vertices < 4)
        fail<InvalidArgument>("decompose: min_vertices must be >= 4 (got ", options.min_vertices,
                              ")");
    if (options.max_levels < 0)
        fail<InvalidArgument>("decompose: max_levels must be >= 0 (got ", options.max_levels, ")");
    if (!(options.min_angle_degrees >= 0.0 && options.min_angle_degrees < 60.0))
        fail<InvalidArgument>("decompose: min_angle_degrees must be in [0, 60) (got ",
                              options.min_angle_degrees, ")");
    if (options.threads < 0) fail<InvalidArgument>("decompose: threads must be >= 0");
    // The conditions of validate(), checked in linear time: array sizes, finite positions
    // and index ranges here; manifold edges and vertices and consistent orientation by the
    // connectivity; degenerate faces, duplicate faces and isolated vertices below.
    validate(mesh,
             ValidateOptions{
                 .require_closed = false, .require_no_isolated = true, .check_topology = false});
    if (mesh.num_faces() == 0) fail<MeshError>("decompose: the mesh has no faces");
    std::unique_ptr<Decomposer> dp;
    try {
        dp = std::make_unique<Decomposer>(mesh, options);
    } catch (const MeshError& e) {
        fail<MeshError>("decompose: invalid mesh (run prepare() first): ", e.what());
    }
    Decomposer& d = *dp;
    d.check_input();
    return d.run();
}

}  // namespace molmra
