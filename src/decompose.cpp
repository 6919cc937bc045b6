#include <omp.h>

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/halfedge.hpp>
#include <string>

#include "edge_map.hpp"
#include "threads.hpp"
#include "weights.hpp"

namespace molmra {

namespace {

constexpr double kPi = 3.14159265358979323846;
// Loops shorter than this run on one thread: spawning threads costs more than it saves.
constexpr std::ptrdiff_t kParallelMin = 16384;
// Larger than every cost.
constexpr double kInfiniteCost = std::numeric_limits<double>::infinity();
// Stands for the valence of a border vertex in the valence-3 rule (which ignores them).
constexpr Index kBorderValence = Index{1} << 30;
// Candidates looked ahead in the collapse pass (prefetch).
constexpr Index kPrefetch = 8;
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

// The faces of one vertex's fan as structure-of-arrays lanes, so that the per-face
// arithmetic vectorizes (4 doubles per AVX2 register). Face j is (v, a, b) with
// a = ring[j], b = ring[j + 1 mod k]. Three arrays of lanes, all `stride` entries long:
// the points (input), the per-face quantities (computed once per fan) and per-parent
// scratch. For closed fans the lanes AX..AZ and OX..LE are stored twice (entries k..2k-1
// repeat 0..k-1), so that b of face j is entry j + 1 of the A lanes and the faces of any
// parent are contiguous.
constexpr std::size_t kLanes = 4;
// clang-format off
enum PointLane : std::size_t {
    AX, AY, AZ,  // position of ring[j] (so b of face j is entry j + 1 of these lanes)
    CX, CY, CZ,  // position of the vertex across (a, b), or a's if there is no face there
    kPointLanes
};
enum FaceLane : std::size_t {
    OX, OY, OZ,  // unit normal of (v, a, b), or zero
    UX, UY, UZ,  // unit normal of the face across (a, b), or zero
    LAB,         // |a - b| if the face across (a, b) exists and is not degenerate, else 0
    LE,          // |a - b|^2
    CA, CB,      // the face's cotangent contributions to a and to b
    OK,          // 1 if the face is not degenerate for the cotangent weights, else 0
    kFaceLanes
};
// clang-format on
// Per-parent results: the dihedral cost, and 1 if no new face flips or gets a corner angle
// below the minimum (0 otherwise).
enum ScratchLane : std::size_t { COST, VALID, kScratchLanes };

inline std::size_t round_lanes(std::size_t n) {
    return (n + kLanes - 1) / kLanes * kLanes;
}

// Four lanes in one value (GCC vector extension: two SSE2 or one AVX2 register). Only used
// inside always-inlined kernels, so the ABI of passing it (-Wpsabi) never matters; GCC
// reports that warning at the end of the file, so it stays off to the end.
#pragma GCC diagnostic ignored "-Wpsabi"
using V4 = double __attribute__((vector_size(32)));
[[gnu::always_inline]] inline V4 load4(const double* p) {
    V4 r;
    std::memcpy(&r, p, sizeof r);
    return r;
}
[[gnu::always_inline]] inline void store4(double* p, const V4& x) {
    std::memcpy(p, &x, sizeof x);
}
[[gnu::always_inline]] inline V4 sqrt4(const V4& x) {
    V4 r;
    for (int l = 0; l < 4; ++l) r[l] = std::sqrt(x[l]);
    return r;
}
// x . y in the summation order of Eigen's Vec3::dot ((x0 y0 + x1 y1) + x2 y2), so that
// these kernels give the same bits as Vec3 arithmetic.
[[gnu::always_inline]] inline V4 dot3(const V4& x0, const V4& x1, const V4& x2, const V4& y0,
                                      const V4& y1, const V4& y2) {
    return (x0 * y0 + x1 * y1) + x2 * y2;
}

// Face lanes of faces [0, n) around the vertex at (vx, vy, vz), from the point lanes
// @p P; n is a multiple of kLanes.
[[gnu::always_inline]] inline void face_lanes_kernel(const double* P, double* F, std::size_t stride,
                                                     std::size_t n, double vx, double vy,
                                                     double vz) {
    const V4 zero = {0.0, 0.0, 0.0, 0.0}, one = {1.0, 1.0, 1.0, 1.0};
    for (std::size_t j = 0; j < n; j += kLanes) {
        const V4 ax = load4(P + AX * stride + j), ay = load4(P + AY * stride + j),
                 az = load4(P + AZ * stride + j);
        const V4 bx = load4(P + AX * stride + j + 1), by = load4(P + AY * stride + j + 1),
                 bz = load4(P + AZ * stride + j + 1);
        // u = a - v, w = b - v, e = b - a, n = u x w
        const V4 u0 = ax - vx, u1 = ay - vy, u2 = az - vz;
        const V4 w0 = bx - vx, w1 = by - vy, w2 = bz - vz;
        const V4 e0 = bx - ax, e1 = by - ay, e2 = bz - az;
        const V4 n0 = u1 * w2 - u2 * w1, n1 = u2 * w0 - u0 * w2, n2 = u0 * w1 - u1 * w0;
        const V4 area2 = dot3(n0, n1, n2, n0, n1, n2);
        const V4 lu = dot3(u0, u1, u2, u0, u1, u2), lw = dot3(w0, w1, w2, w0, w1, w2),
                 le = dot3(e0, e1, e2, e0, e1, e2);
        // The angle at b is opposite edge (v, a), the angle at a is opposite edge (v, b);
        // degenerate when a corner's sine is below 1e-10.
        const auto ok =
            (area2 > 1e-20 * lu * lw) & (area2 > 1e-20 * lu * le) & (area2 > 1e-20 * lw * le);
        const V4 nn = sqrt4(area2);
        const V4 inv = 1.0 / nn;
        store4(F + OK * stride + j, ok ? one : zero);
        store4(F + CA * stride + j, dot3(w0, w1, w2, e0, e1, e2) * inv);
        store4(F + CB * stride + j, dot3(u0, u1, u2, e0, e1, e2) * inv);
        const V4 io = nn > 0.0 ? inv : zero;
        store4(F + OX * stride + j, n0 * io);
        store4(F + OY * stride + j, n1 * io);
        store4(F + OZ * stride + j, n2 * io);
        // The face across (a, b) is (b, a, c): normal (a - b) x (c - b).
        const V4 s0 = -e0, s1 = -e1, s2 = -e2;
        const V4 t0 = load4(P + CX * stride + j) - bx, t1 = load4(P + CY * stride + j) - by,
                 t2 = load4(P + CZ * stride + j) - bz;
        const V4 m0 = s1 * t2 - s2 * t1, m1 = s2 * t0 - s0 * t2, m2 = s0 * t1 - s1 * t0;
        const V4 nno = sqrt4(dot3(m0, m1, m2, m0, m1, m2));
        const V4 io2 = nno > 0.0 ? 1.0 / nno : zero;
        store4(F + UX * stride + j, m0 * io2);
        store4(F + UY * stride + j, m1 * io2);
        store4(F + UZ * stride + j, m2 * io2);
        store4(F + LAB * stride + j, nno > 0.0 ? sqrt4(le) : zero);
        store4(F + LE * stride + j, le);
    }
}

// For the parents ring[0 .. np), into scratch lanes COST and VALID: the dihedral cost
// (1e30 where a new face would be degenerate), for parent i the sum over the m faces
// i + 1 .. i + m of (1 - n_new . n_outer) |a - b| + (1 - n_new . n_old) |p - a| with n_new
// the unit normal of (p, a, b); and whether the collapse keeps the geometry valid: no new
// face flips against the face it replaces and none has a corner whose sine squared is below
// @p min_sin2. The lanes must hold faces up to np + m + kLanes.
[[gnu::always_inline]] inline void parent_kernel(const double* P, const double* F, double* S,
                                                 std::size_t stride, std::size_t np, std::size_t m,
                                                 double min_sin2) {
    const V4 zero = {0.0, 0.0, 0.0, 0.0};
    const V4 iota = {0.0, 1.0, 2.0, 3.0};
    for (std::size_t i = 0; i < np; ++i) {
        const double x0 = P[AX * stride + i], x1 = P[AY * stride + i], x2 = P[AZ * stride + i];
        V4 sum = zero, degenerate = zero, invalid = zero;
        for (std::size_t j = 0; j < m; j += kLanes) {
            const std::size_t q = i + 1 + j;
            const V4 d0 = load4(P + AX * stride + q) - x0, d1 = load4(P + AY * stride + q) - x1,
                     d2 = load4(P + AZ * stride + q) - x2;
            const V4 g0 = load4(P + AX * stride + q + 1) - x0,
                     g1 = load4(P + AY * stride + q + 1) - x1,
                     g2 = load4(P + AZ * stride + q + 1) - x2;
            const V4 n0 = d1 * g2 - d2 * g1, n1 = d2 * g0 - d0 * g2, n2 = d0 * g1 - d1 * g0;
            const V4 a2 = dot3(n0, n1, n2, n0, n1, n2);
            const V4 nn = sqrt4(a2);
            const V4 inv = 1.0 / nn;
            const V4 dot_old = dot3(n0, n1, n2, load4(F + OX * stride + q),
                                    load4(F + OY * stride + q), load4(F + OZ * stride + q));
            const V4 cos_outer = inv * dot3(n0, n1, n2, load4(F + UX * stride + q),
                                            load4(F + UY * stride + q), load4(F + UZ * stride + q));
            const V4 l0 = dot3(d0, d1, d2, d0, d1, d2), l1 = dot3(g0, g1, g2, g0, g1, g2),
                     l2 = load4(F + LE * stride + q);
            const V4 term =
                (1.0 - cos_outer) * load4(F + LAB * stride + q) + (1.0 - inv * dot_old) * sqrt4(l0);
            const auto in = iota < static_cast<double>(m - j);
            sum += in ? term : zero;
            degenerate = (in & ~(nn > 0.0)) ? degenerate + 1.0 : degenerate;
            // sin^2 of each corner angle = |n|^2 / (|u|^2 |v|^2)
            const auto ok = (dot_old > 0.0) & ~(a2 < min_sin2 * l0 * l1) &
                            ~(a2 < min_sin2 * l0 * l2) & ~(a2 < min_sin2 * l1 * l2);
            invalid = (in & ~ok) ? invalid + 1.0 : invalid;
        }
        const double total = ((sum[0] + sum[1]) + sum[2]) + sum[3];
        const double ndeg = ((degenerate[0] + degenerate[1]) + degenerate[2]) + degenerate[3];
        const double nbad = ((invalid[0] + invalid[1]) + invalid[2]) + invalid[3];
        S[COST * stride + i] = ndeg > 0.0 ? 1e30 : total;
        S[VALID * stride + i] = nbad > 0.0 ? 0.0 : 1.0;
    }
}

// x[k .. 2k) = x[0 .. k), written in blocks of kLanes (up to x[k + round_lanes(k))).
inline void repeat_lane(double* x, std::size_t k) {
    for (std::size_t j = 0; j < k; j += kLanes) store4(x + k + j, load4(x + j));
}

// Each kernel twice: for the baseline ISA and for AVX2 (without FMA, so that both give the
// same bits), chosen once at run time.
using FaceLanesFn = void (*)(const double*, double*, std::size_t, std::size_t, double, double,
                             double);
using ParentFn = void (*)(const double*, const double*, double*, std::size_t, std::size_t,
                          std::size_t, double);
void face_lanes_base(const double* __restrict P, double* __restrict F, std::size_t st,
                     std::size_t n, double x, double y, double z) {
    face_lanes_kernel(P, F, st, n, x, y, z);
}
void parent_base(const double* __restrict P, const double* __restrict F, double* __restrict S,
                 std::size_t st, std::size_t np, std::size_t m, double min_sin2) {
    parent_kernel(P, F, S, st, np, m, min_sin2);
}
#if defined(__x86_64__) && defined(__GNUC__)
[[gnu::target("avx2")]] void face_lanes_avx2(const double* __restrict P, double* __restrict F,
                                             std::size_t st, std::size_t n, double x, double y,
                                             double z) {
    face_lanes_kernel(P, F, st, n, x, y, z);
}
[[gnu::target("avx2")]] void parent_avx2(const double* __restrict P, const double* __restrict F,
                                         double* __restrict S, std::size_t st, std::size_t np,
                                         std::size_t m, double min_sin2) {
    parent_kernel(P, F, S, st, np, m, min_sin2);
}
#endif
struct FanKernels {
    FaceLanesFn face_lanes;
    ParentFn parents;
};
FanKernels fan_kernels() {
#if defined(__x86_64__) && defined(__GNUC__)
    if (__builtin_cpu_supports("avx2")) return {face_lanes_avx2, parent_avx2};
#endif
    return {face_lanes_base, parent_base};
}

struct Candidate {
    double cost;
    Index v;
    Index h;  // the half-edge v -> parent
    std::uint8_t penalty;
    Index row = 0;  // v's row in the level (where its ring is stored)
};

class Decomposer {
public:
    Decomposer(const Mesh& mesh, const DecomposeOptions& opt)
        : opt_(opt),
          mesh_(mesh),
          n_(mesh.num_vertices()),
          ncomp_(mesh.num_components()),
          C_(mesh.num_vertices(), mesh.faces()) {
        threads_ = detail::thread_count(opt.threads);
        const double s = std::sin(opt.min_angle_degrees * kPi / 180.0);
        min_sin2_ = s * s;
        P_.resize(n_);
        for (Index v = 0; v < n_; ++v) P_[v] = mesh.position(v);
        // All components interleaved per vertex; a mesh with positions only has them so.
        if (mesh.attributes().size() == 1) {
            vals_ = mesh.positions().data();
        } else {
            values_.resize(static_cast<std::size_t>(n_) * ncomp_);
            int off = 0;
            for (const auto& a : mesh.attributes()) {
                for (Index v = 0; v < n_; ++v)
                    for (int c = 0; c < a.width; ++c)
                        values_[static_cast<std::size_t>(v) * ncomp_ + off + c] =
                            a.data[static_cast<std::size_t>(v) * a.width + c];
                off += a.width;
            }
            vals_ = values_.data();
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
            const Index o0 = C_.opposite(Connectivity::halfedge(f, 0)),
                        o1 = C_.opposite(Connectivity::halfedge(f, 1)),
                        o2 = C_.opposite(Connectivity::halfedge(f, 2));
            if (o0 != kInvalid && o1 != kInvalid && o2 != kInvalid &&
                Connectivity::face_of(o0) == Connectivity::face_of(o1) &&
                Connectivity::face_of(o1) == Connectivity::face_of(o2))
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
        Buffer<Index> live;
        live.reserve(n_);
        for (Index v = 0; v < n_; ++v)
            if (C_.is_alive(v)) live.push_back(v);
        Buffer<Candidate> cands;
        for (int level = 0; opt_.max_levels == 0 || level < opt_.max_levels; ++level) {
            auto t0 = std::chrono::steady_clock::now();
            Level L;
            assign_blocks();
            analyze_level(live, L, cands);
            auto t1 = std::chrono::steady_clock::now();
            if (cands.empty()) break;
            auto t2 = t1;  // sorting is part of the collapse pass
            collapse_blocks(cands, L);
            auto t3 = std::chrono::steady_clock::now();
            if (L.removed.empty()) break;

            remove_from_live(live, L.removed);
            const std::size_t nremoved = L.removed.size();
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
        h.base_vertices.assign(live.begin(), live.end());
        h.base_faces = C_.live_faces();
        h.base_values.resize(live.size() * ncomp_);
        for (std::size_t i = 0; i < live.size(); ++i)
            std::copy_n(vals_ + static_cast<std::ptrdiff_t>(live[i]) * ncomp_, ncomp_,
                        h.base_values.begin() + static_cast<std::ptrdiff_t>(i) * ncomp_);
        return h;
    }

private:
    // Components, and per component the minimal vertex count its genus and borders allow.
    void label_components() {
        comp_.assign(n_, kInvalid);
        Buffer<char> on_loop(n_, 0);
        Buffer<Index> members;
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
                // The neighbours along v's outgoing half-edges (at a border vertex all but
                // the last, which its face's other vertex reaches).
                C_.for_each_outgoing(v, [&](Index h) {
                    const Index w = C_.to(h);
                    if (comp_[w] == kInvalid) {
                        comp_[w] = id;
                        members.push_back(w);
                    }
                });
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
            comp_faces_.push_back(static_cast<Index>(F));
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

    // Everything one traversal of v's fan gathers.
    struct Fan {
        std::vector<Index> ring;  // ordered ccw 1-ring (as Connectivity::ring), k entries
        std::vector<Vec3> pos;    // positions of ring
        std::vector<Index> out;   // outgoing half-edges, out[j] points to ring[j]
        std::vector<double> cot;  // cotangent weights (closed fans, Cotangent scheme only)
        std::vector<Index> iv;    // valence of ring[j], kBorderValence for a border vertex
        std::vector<double> points, face, scratch;  // lanes of stride entries (PointLane...)
        std::size_t stride = 0;
        std::size_t k = 0;     // ring size
        std::size_t nout = 0;  // k for a closed fan, k - 1 for a border fan
        bool closed = true;
        bool cot_ok = false;  // cot holds usable, unnormalized cotangent weights
        double* point(PointLane l) { return points.data() + l * stride; }
        double* lane(FaceLane l) { return face.data() + l * stride; }
        double* lane(ScratchLane l) { return scratch.data() + l * stride; }
    };

    // Gathers v's fan; with @p rows, also its unnormalized cotangent weights (closed fans).
    void gather(Index v, Fan& f, bool rows) const {
        const std::size_t cap = C_.valence(v) + 1;
        if (f.ring.size() < cap) {
            f.ring.resize(cap);
            f.pos.resize(cap);
            f.out.resize(cap);
            f.cot.resize(cap);
            f.iv.resize(cap);
            f.stride = round_lanes(2 * cap + kLanes);
            f.points.assign(kPointLanes * f.stride, 0.0);
            f.face.assign(kFaceLanes * f.stride, 0.0);
            f.scratch.assign(kScratchLanes * f.stride, 0.0);
        }
        double* a[3] = {f.point(AX), f.point(AY), f.point(AZ)};
        double* c[3] = {f.point(CX), f.point(CY), f.point(CZ)};
        const Index start = C_.outgoing(v);
        Index h = start, last = start;
        std::size_t k = 0;
        do {
            f.out[k] = h;
            const Index r = C_.to(h);
            f.ring[k] = r;
            const Vec3& p = P_[r];
            f.pos[k] = p;
            f.iv[k] = interior_valence(r);
            // The vertex across ring edge (a, b), i.e. opposite(next(h)).
            const Index o = C_.opposite(Connectivity::next(h));
            const Vec3& q = P_[o != kInvalid ? C_.to(Connectivity::next(o)) : r];
            for (int d = 0; d < 3; ++d) {
                a[d][k] = p[d];
                c[d][k] = q[d];
            }
            ++k;
            last = h;
            h = C_.rotate_ccw(h);
        } while (h != kInvalid && h != start);
        f.nout = k;
        f.closed = h != kInvalid;
        if (!f.closed) {
            const Index r = C_.from(Connectivity::prev(last));
            f.ring[k] = r;
            f.pos[k] = P_[r];
            f.iv[k] = interior_valence(r);
            for (int d = 0; d < 3; ++d) a[d][k] = f.pos[k][d];
            ++k;
        }
        f.k = k;
        // Closed fans repeat their point lanes: face j's b is entry j + 1, and the faces of
        // every parent are contiguous (in blocks of kLanes: short copies, which memcpy calls
        // would make slower).
        if (f.closed)
            for (std::size_t l = AX; l <= AZ; ++l) repeat_lane(f.points.data() + l * f.stride, k);
        const bool cot = rows && f.closed && opt_.weights == WeightScheme::Cotangent;
        f.cot_ok = cot;
        const Vec3& xv = P_[v];
        kernels_.face_lanes(f.points.data(), f.face.data(), f.stride, round_lanes(f.nout), xv.x(),
                            xv.y(), xv.z());
        if (f.closed)
            for (std::size_t l = OX; l <= LE; ++l) repeat_lane(f.face.data() + l * f.stride, k);
        if (cot) {
            const double* ca = f.lane(CA);
            const double* cb = f.lane(CB);
            const double* ok = f.lane(OK);
            std::fill_n(f.cot.begin(), k, 0.0);
            for (std::size_t j = 0; j < f.nout; ++j) {
                if (ok[j] == 0.0) {
                    f.cot_ok = false;
                    continue;
                }
                f.cot[j] += ca[j];
                f.cot[j + 1 == k ? 0 : j + 1] -= cb[j];
            }
        }
    }

    // For each possible parent ring[j] of v (every j < nout of a closed fan, j = 0 of a
    // border fan): whether collapsing v into it keeps the geometry valid (fan.lane(VALID),
    // see parent_kernel(); positions never change and v's fan is the same until v is
    // locked, so this holds for the whole level) and its cost (fan.lane(COST)). Dihedral:
    // the integrated bending of the re-triangulated neighbourhood of p after v -> p, i.e.
    // for every new face (p, a, b), (1 - n_new . n_outer) |a - b| across the ring edge plus
    // (1 - n_new . n_old) |p - a| against the face it replaces, plus 1e-9 |v - p| to prefer
    // the nearer parent among equals.
    void parent_costs(Index v, Fan& f) const {
        const std::size_t np = num_parents(f);
        // The faces without p = ring[i]: i + 1 .. i + k - 2 (mod k) of a closed fan (the
        // lanes repeat, see PointLane), 1 .. nout - 1 of a border fan.
        const std::size_t m = f.closed ? f.k - 2 : f.nout - 1;
        kernels_.parents(f.points.data(), f.face.data(), f.scratch.data(), f.stride, np, m,
                         min_sin2_);
        const Vec3& xv = P_[v];
        double* cost = f.lane(COST);
        switch (opt_.cost) {
            case CollapseCost::Edge:
                for (std::size_t j = 0; j < np; ++j)
                    cost[j] = (xv - f.pos[j]).squaredNorm();  // monotone in |v - p|
                return;
            case CollapseCost::Quadric:
                for (std::size_t j = 0; j < np; ++j) {
                    Quadric q = Q_[v];
                    q += Q_[f.ring[j]];
                    cost[j] =
                        std::max(0.0, q.eval(f.pos[j])) + 1e-12 * (xv - f.pos[j]).squaredNorm();
                }
                return;
            case CollapseCost::Dihedral:
                for (std::size_t j = 0; j < np; ++j)
                    if (cost[j] < 1e30) cost[j] += 1e-9 * (xv - f.pos[j]).norm();
                return;
        }
    }

    // Possible parents of a gathered fan: ring[0 .. num_parents) (a border vertex collapses
    // only along the border, into ring[0]).
    static std::size_t num_parents(const Fan& f) {
        return f.closed ? f.nout : std::min<std::size_t>(f.nout, 1);
    }

    // Valence of an interior vertex; kBorderValence for a border vertex (matches no rule).
    Index interior_valence(Index v) const { return border_[v] ? kBorderValence : C_.valence(v); }

    // 1 if collapsing v into ring[j] of its gathered fan creates an interior vertex of
    // valence 3: the left vertex ring[j + 1] or the right vertex ring[j - 1] (closed fans; a
    // border vertex's edge has no right vertex) losing a neighbour at valence 4, or the
    // parent getting valence(p) + valence(v) - 4 = 3.
    static std::uint8_t penalty(const Fan& f, std::size_t j, Index valence_v) {
        const std::size_t k = f.k;
        const Index left = f.iv[j + 1 == k ? 0 : j + 1];
        const bool right4 = f.closed && f.iv[j == 0 ? k - 1 : j - 1] == 4;
        return static_cast<std::uint8_t>(left == 4 || right4 || f.iv[j] + valence_v == 7);
    }

    // The parents of v in the current mesh that keep the geometry valid, ordered by
    // (penalty, cost), into out.
    void parents(Index v, std::vector<Candidate>& out) const {
        out.clear();
        thread_local Fan fan;
        gather(v, fan, false);
        parent_costs(v, fan);
        for (std::size_t j = 0; j < num_parents(fan); ++j) {
            if (fan.lane(VALID)[j] == 0.0) continue;
            out.push_back({fan.lane(COST)[j], v, fan.out[j], penalty(fan, j, C_.valence(v))});
        }
        std::sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) {
            return a.penalty < b.penalty || (a.penalty == b.penalty && a.cost < b.cost);
        });
    }

    // The cheapest parent of v by (penalty, cost) among those that keep the geometry valid,
    // given its gathered fan, the first in ccw order among equals (h == kInvalid if v has
    // none).
    Candidate best_parent(Index v, Fan& fan) const {
        parent_costs(v, fan);
        const double* cost = fan.lane(COST);
        const double* valid = fan.lane(VALID);
        Candidate best{kInfiniteCost, v, kInvalid, 255};
        const Index valence_v = C_.valence(v);
        for (std::size_t j = 0; j < num_parents(fan); ++j) {
            if (valid[j] == 0.0) continue;
            const std::uint8_t pen = penalty(fan, j, valence_v);
            if (pen < best.penalty || (pen == best.penalty && cost[j] < best.cost))
                best = {std::max(cost[j], 0.0), v, fan.out[j], pen};
        }
        return best;
    }

    // One pass over the live vertices (rows in live order): relaxation weights and details
    // of every row, and every live vertex's cheapest collapse into @p cands. Validity is checked
    // when a candidate is visited (collapse_set), which skips the checks of the many candidates
    // that a neighbour's collapse locks first.
    void analyze_level(const Buffer<Index>& live, Level& L, Buffer<Candidate>& cands) {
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
                // Weights in double precision (in place of the cotangents), stored rounded
                // to float; the details use the rounded values (Level::weights).
                double* w = fan.cot.data();
                bool done = false;
                if (fan.cot_ok) {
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
                float* wf = L.weights.data() + o;
                for (std::size_t j = 0; j < k; ++j) {
                    wf[j] = static_cast<float>(w[j]);
                    w[j] = wf[j];
                }
                L.closed[i] = fan.closed ? 1 : 0;
                // Positions (components 0-2) come from the gathered fan, the other
                // components from vals_; each component sees the same operations in the
                // same order either way.
                double* d = L.details.data() + static_cast<std::size_t>(i) * ncomp_;
                const double* fv = vals_ + static_cast<std::size_t>(v) * ncomp_;
                for (int c = 0; c < 3; ++c) d[c] = P_[v][c];
                for (int c = 3; c < ncomp_; ++c) d[c] = fv[c];
                for (std::size_t j = 0; j < k; ++j) {
                    const double wj = w[j];
                    const Vec3& pj = fan.pos[j];
                    for (int c = 0; c < 3; ++c) d[c] -= wj * pj[c];
                    if (ncomp_ == 3) continue;
                    const double* fj = vals_ + static_cast<std::size_t>(fan.ring[j]) * ncomp_;
                    for (int c = 3; c < ncomp_; ++c) d[c] -= wj * fj[c];
                }
                cands[i] = {0.0, v, kInvalid, 0};
                if (comp_count_[comp_[v]] > comp_min_[comp_[v]]) cands[i] = best_parent(v, fan);
                cands[i].row = static_cast<Index>(i);
            }
        }
        cands.erase(std::remove_if(cands.begin(), cands.end(),
                                   [](const Candidate& c) { return c.h == kInvalid; }),
                    cands.end());
    }

    // The best valid collapse of v (kInvalid if none), given v's ring; @p first is the
    // cheapest geometrically valid parent found when the level started (v's fan has not
    // changed since, so only the topology needs checking again).
    Index best_valid(Index v, Index first, std::span<const Index> ring_v) {
        if (C_.collapse_ok(first, ring_v)) return first;  // its geometry was checked already
        thread_local std::vector<Candidate> others;
        parents(v, others);
        for (const Candidate& c : others)
            if (c.h != first && C_.collapse_ok(c.h, ring_v)) return c.h;
        return kInvalid;
    }

    // Orders candidates [first, first + n) by (penalty, cost), stably; @p tmp holds n.
    static void sort_candidates(Candidate* first, std::size_t n, Candidate* tmp) {
        // Radix sort on (penalty, cost): costs are non-negative, so their bit patterns order
        // like their values and the sign bit is free for the penalty.
        detail::radix_sort_by_key(first, n, tmp, [](const Candidate& c) {
            return (std::uint64_t{c.penalty} << 63) | std::bit_cast<std::uint64_t>(c.cost);
        });
    }

    // The ring of the candidate's vertex as the level stored it: a vertex that is not locked
    // has the same ring as when the level started, since a collapse changes only the rings
    // of the removed vertex's neighbours, and locks them.
    static std::span<const Index> stored_ring(const Level& L, const Candidate& c) {
        return {L.ring.data() + L.offsets[c.row], L.offsets[c.row + 1] - L.offsets[c.row]};
    }

    // Collapses v into its best valid parent (the level's candidate @p first tried first) and
    // locks v and its 1-ring @p nb (filled by the caller); false if no parent is valid.
    bool collapse_vertex(Index v, Index first, std::span<const Index> nb,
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
    // Appends one accepted collapse to the level's records (scratch_.split, reused from
    // level to level; finish_level() copies them out at their exact size).
    void record(Index v, const Connectivity::Collapse& c) {
        scratch_.split.push_back({v, c.p, c.left, c.right});
        --comp_count_[comp_[v]];
        comp_faces_[comp_[v]] -= c.right == kInvalid ? 1 : 2;  // the faces the collapse removed
    }

    // Moves the level's records into L (removed, parent, left, right) and clears the locks.
    void finish_level(Level& L) {
        const auto& s = scratch_.split;
        L.removed.resize(s.size());
        L.parent.resize(s.size());
        L.left.resize(s.size());
        L.right.resize(s.size());
        for (std::size_t i = 0; i < s.size(); ++i) {
            L.removed[i] = s[i].v;
            L.parent[i] = s[i].p;
            L.left[i] = s[i].left;
            L.right[i] = s[i].right;
        }
        scratch_.split.clear();
        for (const Index v : L.rows) locked_[v] = 0;
    }

    // Greedy maximal independent set of collapses in order of (penalty, cost, index), into
    // L.removed (in collapse order), L.parent, L.left and L.right.
    void collapse_set(Buffer<Candidate>& cands, Level& L) {
        Buffer<Candidate>& tmp = scratch_.by_block;  // reused, as in collapse_blocks()
        tmp.resize(cands.size());
        sort_candidates(cands.data(), cands.size(), tmp.data());
        for (const Candidate& c : cands) {
            const Index v = c.v;
            if (locked_[v]) continue;
            const Index comp = comp_[v];
            if (comp_count_[comp] <= comp_min_[comp]) continue;
            Connectivity::Collapse rec;
            if (collapse_vertex(v, c.h, stored_ring(L, c), rec)) record(v, rec);
        }
        finish_level(L);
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
        Buffer<std::uint64_t> key(n_, 0);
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
    bool far_from_minimum(const Buffer<Candidate>& cands) const {
        const std::size_t nc = comp_count_.size();
        std::vector<Index> n(nc, 0);
        for (const Candidate& c : cands) ++n[comp_[c.v]];
        for (std::size_t k = 0; k < nc; ++k) {
            const Index most = std::min({n[k], comp_faces_[k] / 3, comp_count_[k]});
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
    void collapse_blocks(Buffer<Candidate>& cands, Level& L) {
        if (nblocks_ <= 1 || !far_from_minimum(cands)) {
            collapse_set(cands, L);
            return;
        }
        // Candidates grouped by block, in index order within a block (a stable counting
        // sort); each block is then sorted on its own, so that visiting block b in its order
        // is visiting the level's (penalty, cost, index) order restricted to b.
        // The scratch arrays are members, reused from level to level: fresh memory costs a
        // page fault per 4 KiB on first touch.
        const std::size_t nc = cands.size();
        std::vector<Index>& start = scratch_.start;
        start.assign(nblocks_ + 1, 0);
        for (const Candidate& c : cands) ++start[blk_[c.v] + 1];
        for (std::size_t b = 0; b < nblocks_; ++b) start[b + 1] += start[b];
        Buffer<Candidate>& by_block = scratch_.by_block;
        by_block.resize(nc);
        {
            std::vector<Index>& fill = scratch_.fill;
            fill.assign(start.begin(), start.end() - 1);
            for (const Candidate& c : cands) by_block[fill[blk_[c.v]]++] = c;
        }
        Buffer<Candidate>& tmp = cands;  // not needed any more: the sorts' scratch space
        // Per candidate (in by_block order): 0 skipped, 1 collapsed in its block, 2 deferred.
        Buffer<std::uint8_t>& state = scratch_.state;
        state.assign(nc, 0);
        Buffer<Connectivity::Collapse>& rec = scratch_.rec;
        rec.resize(nc);
        const std::ptrdiff_t nb_blocks = static_cast<std::ptrdiff_t>(nblocks_);
#pragma omp parallel for num_threads(threads_) schedule(dynamic, 1)
        for (std::ptrdiff_t b = 0; b < nb_blocks; ++b) {
            sort_candidates(by_block.data() + start[b], start[b + 1] - start[b],
                            tmp.data() + start[b]);
            for (Index t = start[b]; t < start[b + 1]; ++t) {
                // The candidates are visited in cost order, i.e. in random memory order
                // within the block: fetch ahead what the next ones look at first.
                if (t + kPrefetch < start[b + 1]) {
                    const Candidate& ahead = by_block[t + kPrefetch];
                    __builtin_prefetch(&locked_[ahead.v]);
                    __builtin_prefetch(&uni1_[ahead.v]);
                    __builtin_prefetch(&L.offsets[ahead.row]);
                }
                const Candidate& c = by_block[t];
                const Index v = c.v;
                if (locked_[v]) continue;
                const std::span<const Index> nb = stored_ring(L, c);
                bool inside = uni1_[v] != 0;
                for (std::size_t j = 0; inside && j < nb.size(); ++j)
                    inside = uni1_[nb[j]] != 0 && blk_[nb[j]] == static_cast<Index>(b);
                if (!inside) {
                    state[t] = 2;
                    continue;
                }
                if (collapse_vertex(v, c.h, nb, rec[t])) state[t] = 1;
            }
        }
        for (std::size_t t = 0; t < nc; ++t)
            if (state[t] == 1) record(by_block[t].v, rec[t]);
        blocked_ += static_cast<long long>(nc);
        // The deferred candidates, in the level's order: by (penalty, cost), then index.
        Buffer<Candidate>& deferred = scratch_.deferred;
        deferred.clear();
        for (std::size_t t = 0; t < nc; ++t)
            if (state[t] == 2) deferred.push_back(by_block[t]);
        // Back to row (= index) order, then stably by (penalty, cost): two radix sorts.
        detail::radix_sort_by_key(deferred.data(), deferred.size(), tmp.data(),
                                  [](const Candidate& c) { return std::uint64_t{c.row}; });
        sort_candidates(deferred.data(), deferred.size(), tmp.data());
        deferred_ += static_cast<long long>(deferred.size());
        for (const Candidate& c : deferred) {
            const Index v = c.v;
            if (locked_[v]) continue;
            Connectivity::Collapse cr;
            if (collapse_vertex(v, c.h, stored_ring(L, c), cr)) record(v, cr);
        }
        finish_level(L);
    }

    // Removes the level's removed vertices from the live list (which stays increasing).
    void remove_from_live(Buffer<Index>& live, const Buffer<Index>& removed) {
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
    FanKernels kernels_ = fan_kernels();
    Connectivity C_;
    Buffer<Vec3> P_;
    Buffer<double> values_;         // the components of every vertex (when not positions only)
    const double* vals_ = nullptr;  // values_, or the mesh's positions
    Buffer<std::uint8_t> locked_;
    Buffer<std::uint8_t> border_;
    Buffer<Index> order_;        // live vertices in Morton order of their positions
    Buffer<Index> blk_;          // spatial block of every live vertex
    Buffer<std::uint8_t> uni1_;  // 1 if the vertex's 1-ring lies in its block
    std::size_t nblocks_ = 0;
    struct CollapseScratch {
        std::vector<Index> start, fill;
        Buffer<Candidate> by_block, deferred;
        Buffer<std::uint8_t> state;
        Buffer<Connectivity::Collapse> rec;
        Buffer<Connectivity::Collapse> split;  // the level's accepted collapses (record())
    } scratch_;                                // collapse_blocks(), collapse_set()
    long long blocked_ = 0, deferred_ = 0;  // candidates of block passes, deferred ones (Debug log)
    double tm_[4] = {0, 0, 0, 0};
    Buffer<Index> comp_;
    std::vector<Index> comp_count_, comp_min_;
    std::vector<Index> comp_faces_;  // live faces per component (kept by record())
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
