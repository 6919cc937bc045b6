// Molecular surfaces (SES, SAS, vdW, Gaussian) as closed triangle meshes.
//
// Pipeline (docs/surfaces.md): a sparse grid of 8^3-cell blocks visited only near the surface;
// per block, the field is sampled at the lattice points and contoured with marching
// tetrahedra (Kuhn subdivision of each cube into six tetrahedra: no ambiguous cases, so the
// output is a closed 2-manifold); vertices are shared exactly through the key of their grid
// edge; every vertex is then projected onto the exact surface (nearest point of the union of
// balls: spherical patches, exposed arcs of intersection circles, arc end points; SES: offset
// of that nearest point by the probe radius); SAS and vdW creases are refined by splitting
// edges that straddle a crease at its exact point; a clean-up pass collapses short edges and
// flips edges to remove slivers, keeping every vertex where it was (on the surface).
#include <omp.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <limits>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/surface.hpp>
#include <string>
#include <tuple>
#include <unordered_map>
#include <utility>
#include <vector>

#include "csr.hpp"
#include "fill_vector.hpp"
#include "parallel_sort.hpp"
#include "surface_geometry.hpp"
#include "surface_mesh_edit.hpp"
#include "threads.hpp"
#include "union_find.hpp"

namespace molmra {

namespace {

using detail::build_rows;
using detail::CellList;
using detail::even_cuts;
using detail::Feature;
using detail::MeshEditor;
using detail::NearestPoint;
using detail::parallel_sort;
using detail::sort_pairs;
using detail::UnionOfBalls;

constexpr int kB = 8;  // cells per block edge
constexpr int kBP = kB + 1;
// Index of lattice point (i, j, k) in a block's arrays of kBP^3 points.
constexpr int lattice_index(int i, int j, int k) {
    return i + kBP * (j + kBP * k);
}
// Index of corner c (bits x = 1, y = 2, z = 4) of the cell whose lowest corner has index l.
constexpr int corner_index(int l, int c) {
    return l + lattice_index(c & 1, (c >> 1) & 1, (c >> 2) & 1);
}
constexpr double kPi = 3.14159265358979323846;

// Kuhn subdivision: tetrahedron (0, a, a|b, 7) for each permutation (a, b, c) of the axis
// bits; the first three permutations are even (positively oriented).
constexpr int kPerm[6][2] = {{1, 2}, {2, 4}, {4, 1}, {1, 4}, {4, 2}, {2, 1}};
// Even permutations of (0,1,2,3) starting with a given vertex / a given pair.
constexpr int kFirst[4][4] = {{0, 1, 2, 3}, {1, 0, 3, 2}, {2, 3, 0, 1}, {3, 2, 1, 0}};

// The lattice values at the eight corners of cell (i, j, k) of a block (corner c has bits
// x = 1, y = 2, z = 4); returns how many are negative (inside).
int cell_values(const std::vector<double>& vals, int i, int j, int k, double cv[8]) {
    int neg = 0;
    for (int c = 0; c < 8; ++c) {
        cv[c] = vals[static_cast<std::size_t>(corner_index(lattice_index(i, j, k), c))];
        neg += cv[c] < 0;
    }
    return neg;
}

// Calls f(i, j, k, cv) for each cell (i, j, k) of a block of n cells per axis whose corner
// values cv (cell_values()) change sign.
template <class F>
void for_each_crossing_cell(const int n[3], const std::vector<double>& vals, F&& f) {
    for (int k = 0; k < n[2]; ++k)
        for (int j = 0; j < n[1]; ++j)
            for (int i = 0; i < n[0]; ++i) {
                double cv[8];
                const int neg = cell_values(vals, i, j, k, cv);
                if (neg != 0 && neg != 8) f(i, j, k, cv);
            }
}

// The resident and peak resident memory of the process (debug output; empty where
// /proc/self/status is not there).
std::string memory_status() {
    std::FILE* f = std::fopen("/proc/self/status", "r");
    if (f == nullptr) return {};
    std::string r;
    char line[256];
    while (std::fgets(line, sizeof line, f) != nullptr) {
        long kb = 0;
        if (std::sscanf(line, "VmRSS: %ld", &kb) == 1)
            r += "rss " + std::to_string(kb >> 10) + " MiB ";
        if (std::sscanf(line, "VmHWM: %ld", &kb) == 1)
            r += "peak " + std::to_string(kb >> 10) + " MiB ";
    }
    std::fclose(f);
    // Page faults of the process and huge pages the kernel handed out (system-wide): first
    // touches of fresh memory are costly on virtual machines.
    if (std::FILE* g = std::fopen("/proc/self/stat", "r")) {
        unsigned long long minflt = 0;
        if (std::fscanf(g, "%*d %*s %*c %*d %*d %*d %*d %*d %*u %llu", &minflt) == 1)
            r += "faults " + std::to_string(minflt) + " ";
        std::fclose(g);
    }
    if (std::FILE* g = std::fopen("/proc/vmstat", "r")) {
        while (std::fgets(line, sizeof line, g) != nullptr) {
            unsigned long long thp = 0;
            if (std::sscanf(line, "thp_fault_alloc %llu", &thp) == 1)
                r += "thp " + std::to_string(thp);
        }
        std::fclose(g);
    }
    return r;
}

// User and system time of the process, in seconds (debug output).
double cpu_seconds() {
    rusage u{};
    if (getrusage(RUSAGE_SELF, &u) != 0) return 0.0;
    return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
           1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// Triangles by minimum angle in bins of 10 degrees (SurfaceReport::min_angle_histogram).
using AngleBins = std::array<std::size_t, 6>;

// Faces, area, enclosed volume and minimum-angle bins of each component (comp_of: per
// vertex), in parallel: summed per run of kRun faces, then over the runs in order, so that the
// sums do not depend on the number of threads. In the same pass, the crossings of @p rays
// (one per component) with the faces of the other components, in @p hits and @p doubt.
void add_face_sums(const MeshEditor& ed, const std::vector<Index>& comp_of,
                   const detail::RayParity& rays, std::vector<SurfaceComponent>& comps,
                   std::vector<AngleBins>& bins, std::vector<std::uint32_t>& hits,
                   std::vector<char>& doubt, int threads) {
    constexpr std::size_t kRun = std::size_t{1} << 16;
    struct Sum {
        Index comp;
        std::size_t faces;
        double area, volume;
        AngleBins bins;
    };
    // Bins by the sine of the minimum angle (at most 60 degrees, where the sine increases).
    double bound[5];
    for (int b = 0; b < 5; ++b) bound[b] = std::sin((b + 1) * 10.0 * kPi / 180.0);
    const std::size_t runs = (ed.F.size() + kRun - 1) / kRun;
    std::vector<std::vector<Sum>> sums(runs);
    std::vector<std::vector<std::uint32_t>> thread_hits(static_cast<std::size_t>(threads));
    std::vector<std::vector<char>> thread_doubt(static_cast<std::size_t>(threads));
#pragma omp parallel num_threads(threads)
    {
        std::vector<std::int32_t> slot(comps.size(), -1);  // a component's place in the run
        std::vector<std::uint32_t>& my_hits =
            thread_hits[static_cast<std::size_t>(omp_get_thread_num())];
        std::vector<char>& my_doubt = thread_doubt[static_cast<std::size_t>(omp_get_thread_num())];
        my_hits.assign(rays.size(), 0);
        my_doubt.assign(rays.size(), 0);
#pragma omp for schedule(dynamic, 4)
        for (std::size_t r = 0; r < runs; ++r) {
            std::vector<Sum>& mine = sums[r];
            const std::size_t end = std::min(ed.F.size(), (r + 1) * kRun);
            for (std::size_t f = r * kRun; f < end; ++f) {
                const Face& t = ed.F[f];
                const Index c = comp_of[t[0]];
                if (slot[c] < 0) {
                    slot[c] = static_cast<std::int32_t>(mine.size());
                    mine.push_back({c, 0, 0.0, 0.0, {}});
                }
                Sum& s = mine[static_cast<std::size_t>(slot[c])];
                const Vec3 &a = ed.P[t[0]], &b = ed.P[t[1]], &d = ed.P[t[2]];
                s.faces++;
                s.area += 0.5 * (b - a).cross(d - a).norm();
                s.volume += a.dot(b.cross(d)) / 6.0;
                const double sn = detail::triangle_min_sine(a, b, d);
                std::size_t bin = 0;
                while (bin < 5 && sn >= bound[bin]) ++bin;
                s.bins[bin]++;
                rays.face(a, b, d, c, my_hits.data(), my_doubt.data());
            }
            for (const Sum& s : mine) slot[s.comp] = -1;
        }
    }
    bins.assign(comps.size(), AngleBins{});
    for (const std::vector<Sum>& run : sums)
        for (const Sum& s : run) {
            for (std::size_t b = 0; b < 6; ++b) bins[s.comp][b] += s.bins[b];
            comps[s.comp].faces += s.faces;
            comps[s.comp].area += s.area;
            comps[s.comp].volume += s.volume;
        }
    hits.assign(rays.size(), 0);
    doubt.assign(rays.size(), 0);
    for (std::size_t t = 0; t < thread_hits.size(); ++t)
        for (std::size_t r = 0; r < rays.size(); ++r) {
            hits[r] += thread_hits[t][r];
            doubt[r] = static_cast<char>(doubt[r] | thread_doubt[t][r]);
        }
}

// A quad of the dual mesh: the dual vertices of the four cells around a crossing lattice edge
// and that edge (key * 2 + whether its lower end is inside). 24 bytes: there is about one per
// dual vertex (5.4 million on the ribosome).
struct DualQuad {
    std::uint32_t v[4];
    std::uint64_t code;
    std::uint64_t ekey() const { return code >> 1; }
    bool low_inside() const { return (code & 1) != 0; }
};

struct BlockOut {
    std::vector<std::uint64_t> key;
    std::vector<Vec3> pos;
    std::vector<std::array<std::uint32_t, 3>> tri;
    // Dual contouring: per dual vertex (one per marching-cubes polygon of a cell) the mean of
    // its polygon's crossing points, projected; per crossing cell edge on a block face a record
    // (lattice edge key * 8 + position of the cell around the edge * 2 + whether the edge's lower
    // end is inside) with the block-local dual vertex; per cell face crossed twice by one polygon
    // its key (global lattice point * 3 + normal axis).
    std::vector<std::uint64_t> dface;
    std::vector<Vec3> dpos;
    std::vector<std::pair<std::uint64_t, std::uint32_t>> rec;
    // Quads of the lattice edges whose four cells are all in one block, made in the block
    // (block-local dual vertices, counter-clockwise about +a). Records are kept for the other
    // edges only.
    std::vector<DualQuad> quad;
    // Dual vertices are projected in their block (the balls near it are in cache): the
    // largest distance left. (They carry no features: the dual mesher is for SES and Gaussian
    // surfaces, whose projection gives none.)
    double max_err = 0.0;
    // Room for `share` blocks at the rate of the `done` blocks so far, and a quarter more:
    // the arrays then grow once early instead of doubling all along (each doubling copies
    // them and touches fresh memory).
    void reserve_for(std::size_t share, std::size_t done) {
        const double scale = 1.25 * static_cast<double>(share) / static_cast<double>(done);
        auto room = [scale](auto& v) {
            const auto want = static_cast<std::size_t>(static_cast<double>(v.size()) * scale);
            if (want > v.capacity()) v.reserve(want);
        };
        room(key);
        room(pos);
        room(tri);
        room(dface);
        room(dpos);
        room(rec);
        room(quad);
    }
};

class Surfacer {
public:
    Surfacer(const Structure& s, const SurfaceOptions& o) : s_(s), o_(o) {}
    Mesh run(SurfaceReport* report);
    // "FILE: surface" (or "surface"), the start of the messages about the input.
    std::string where() const {
        return s_.source.empty() ? std::string("surface") : s_.source + ": surface";
    }

private:
    void check_cancel(double f, const char* stage) const {
        if (o_.progress && !o_.progress(f, stage))
            fail<Cancelled>("surface: cancelled during ", stage);
    }
    // Writes a query's witness and feature for value() and centre_value().
    void pass_on(const NearestPoint& q, Vec3* witness, Feature* feature) const;
    // Field value of a lattice point, given the atoms (indices into the union / Gaussian
    // arrays) that can matter for the block.
    // SES: @p among, if given, holds every exposed ball whose sphere passes within p + clamp
    // of x (UnionOfBalls::exposed(); the others carry no boundary point).
    // SES: @p witness, if given, receives a SAS boundary point closer than p to x when the
    // (positive) value comes from one, and is left alone otherwise; @p feature, if given, the
    // feature of the boundary point an exact query found.
    double value(const Vec3& x, const std::vector<std::uint32_t>& near,
                 const std::vector<std::uint32_t>* among = nullptr, Vec3* witness = nullptr,
                 Feature* feature = nullptr) const;
    // @p among, if given, holds every ball within hd + p + 1 of x (see BlockContour::start).
    // SES: @p witness, if given, receives the SAS boundary point found when it is closer
    // than p to x, and is left alone otherwise.
    double centre_value(const Vec3& x, double hd, const std::vector<std::uint32_t>* among = nullptr,
                        Vec3* witness = nullptr, Feature* feature = nullptr) const;
    // Contours one block of the lattice (defined below).
    class BlockContour;
    // Dual contouring of the cells of one block (local lattice values @p vals); @p cells
    // receives the local index of each new dual vertex's cell (its lower corner's point),
    // @p edges one of its polygon's crossing lattice edges (for the projection's fallback).
    void dual_cells(const std::int64_t o[3], const int n[3], const std::vector<double>& vals,
                    BlockOut& out, std::vector<std::int32_t>& cells,
                    std::vector<std::uint64_t>& edges) const;
    // The ball lists of a block (BlockContour::start), for the SES queries of points near it:
    // `shell` holds every ball whose sphere passes within hd + p + max(clamp, 1) of the
    // centre, `near` every ball within hd + clamp of it.
    struct BlockBalls {
        Vec3 centre;
        double hd;
        const std::vector<std::uint32_t>* shell;
        const std::vector<std::uint32_t>* near;
    };
    Vec3 project(const Vec3& x, Feature& feat, double& err, const Vec3* edge = nullptr,
                 const BlockBalls* balls = nullptr) const;
    // The global index of lattice point (x, y, z), x fastest: the keys of lattice edges
    // (index * 8 + direction bits) and faces (index * 3 + normal axis) are made from it.
    std::uint64_t lattice_key(std::int64_t x, std::int64_t y, std::int64_t z) const {
        const std::uint64_t NX = static_cast<std::uint64_t>(ncell_[0] + 1),
                            NY = static_cast<std::uint64_t>(ncell_[1] + 1);
        return static_cast<std::uint64_t>(x) +
               NX * (static_cast<std::uint64_t>(y) + NY * static_cast<std::uint64_t>(z));
    }
    // The end points of the lattice edge with key point index * 8 + direction.
    void edge_ends(std::uint64_t key, Vec3 edge[2]) const {
        const std::uint64_t NX = static_cast<std::uint64_t>(ncell_[0] + 1),
                            NY = static_cast<std::uint64_t>(ncell_[1] + 1);
        const std::uint64_t g = key / 8, d = key % 8;
        edge[0] = lo_ + h_ * Vec3(static_cast<double>(g % NX), static_cast<double>((g / NX) % NY),
                                  static_cast<double>(g / (NX * NY)));
        edge[1] = edge[0] + h_ * Vec3(static_cast<double>(d & 1), static_cast<double>((d >> 1) & 1),
                                      static_cast<double>((d >> 2) & 1));
    }
    // @p feature, if given, receives the feature of the nearest SAS boundary point y. With
    // @p balls, points close enough to the block are queried among its lists (the same
    // result as with the cell list, with fewer balls to look at).
    double ses_value(const Vec3& x, Vec3& y, double& D, bool& inside, Feature* feature = nullptr,
                     const BlockBalls* balls = nullptr) const;
    // Returns the largest distance from the exact surface of a position it moved a vertex to.
    double relax(MeshEditor& ed, std::vector<Feature>& feat, int iterations) const;
    void set_tags(MeshEditor& ed, const std::vector<Feature>& feat) const {
        for (std::size_t v = 0; v < feat.size(); ++v) {
            if (feat[v].kind == Feature::Sphere)
                ed.tag[v] = {feat[v].id, feat[v].id};
            else if (feat[v].kind == Feature::Circle) {
                const auto [i, j] = U_->circle_balls(feat[v].id);
                ed.tag[v] = {i, j};
            } else
                ed.tag[v] = {kInvalid, kInvalid};
        }
    }
    // The point y of the intersection circle of balls i and j where segment a-b crosses its
    // plane, moved radially onto the circle; false if the segment does not cross the plane or
    // y is inside a third ball.
    bool crease_under_edge(std::uint32_t i, std::uint32_t j, const Vec3& a, const Vec3& b,
                           Vec3& y) const {
        const Vec3 ci = U_->centre(i), d = U_->centre(j) - ci;
        const double dist = d.norm(), Ri = U_->radius(i), Rj = U_->radius(j);
        if (!(dist > 0.0)) return false;
        const Vec3 n = d / dist;
        const double off = (dist * dist + Ri * Ri - Rj * Rj) / (2.0 * dist);
        const double rho2 = Ri * Ri - off * off;
        if (!(rho2 > 0.0)) return false;
        const Vec3 c = ci + off * n;
        const double sa = (a - c).dot(n), sb = (b - c).dot(n);
        if (!(sa * sb < 0.0)) return false;
        const Vec3 q = a + (sa / (sa - sb)) * (b - a);
        Vec3 r = q - c;
        r -= n * n.dot(r);
        const double rn = r.norm();
        if (!(rn > 0.0)) return false;
        y = c + (std::sqrt(rho2) / rn) * r;
        return !U_->buried(y, i);
    }
    double gaussian(const Vec3& x, Vec3* grad) const;

    const Structure& s_;
    const SurfaceOptions& o_;
    SurfaceType type_ = SurfaceType::SES;
    double h_ = 0.5, p_ = 0.0, clamp_ = 1.0;
    int threads_ = 1;
    bool dual_ = true;
    std::unique_ptr<UnionOfBalls> U_;
    // Gaussian
    std::vector<Vec3> gc_;
    std::vector<double> gr2_, gcut_;
    double gcutmax_ = 0.0;
    CellList gcells_;
    // Grid
    Vec3 lo_ = Vec3::Zero();
    std::int64_t ncell_[3] = {0, 0, 0}, nblock_[3] = {0, 0, 0};
};

double Surfacer::gaussian(const Vec3& x, Vec3* grad) const {
    double sum = 0.0;
    Vec3 g = Vec3::Zero();
    const double k = o_.gaussian_decay;
    gcells_.query(x, gcutmax_, [&](std::uint32_t i) {
        const Vec3 d = x - gc_[i];
        const double d2 = d.squaredNorm();
        if (d2 >= gcut_[i] * gcut_[i]) return;
        const double e = std::exp(-k * (d2 / gr2_[i] - 1.0));
        sum += e;
        if (grad) g += e * (-2.0 * k / gr2_[i]) * d;
    });
    if (grad) *grad = -g;  // gradient of (level - sum)
    return o_.gaussian_level - sum;
}

// SES: what a query found, for the caller of value() and centre_value(): a boundary point
// closer than p is a witness (the probe there reaches x: x is outside), and its feature is a
// candidate for placing dual vertices.
void Surfacer::pass_on(const NearestPoint& q, Vec3* witness, Feature* feature) const {
    if (!q.found) return;
    if (witness && q.dist < p_) *witness = q.y;
    if (feature) *feature = q.feature;
}

double Surfacer::value(const Vec3& x, const std::vector<std::uint32_t>& near,
                       const std::vector<std::uint32_t>* among, Vec3* witness,
                       Feature* feature) const {
    double v;
    if (type_ == SurfaceType::Gaussian) {
        const double k = o_.gaussian_decay;
        double sum = 0.0;
        for (std::uint32_t i : near) {
            const double d2 = (x - gc_[i]).squaredNorm();
            if (d2 < gcut_[i] * gcut_[i]) sum += std::exp(-k * (d2 / gr2_[i] - 1.0));
        }
        v = o_.gaussian_level - sum;
    } else {
        double f = clamp_;
        for (std::uint32_t i : near) f = std::min(f, (x - U_->centre(i)).norm() - U_->radius(i));
        if (type_ != SurfaceType::SES) {
            v = f;
        } else if (f >= 0.0) {
            v = std::min(clamp_, p_ + f);
        } else if (-f > p_ + clamp_) {
            v = -clamp_;
        } else if (dual_ && -f > p_) {
            // Inside the van der Waals ball of the nearest atom, hence inside the SES by at
            // least its depth r - |x - c| = -(f + p): a lower bound of |value|, which is all
            // the dual mesher needs (it takes only signs and sign proofs from the lattice).
            v = f + p_;
        } else {
            // Only the sign must be exact (vertices are projected afterwards): stop at the
            // first boundary point closer than p. |v| is a lower bound of the true |value|
            // (the dual mesher proves the signs of neighbours with it), exact inside up to
            // `reach`.
            const double reach = dual_ ? 0.75 * clamp_ : clamp_;
            // x is inside the SAS ball of its nearest atom (f < 0): only exposed balls matter.
            const NearestPoint q = U_->nearest(x, {p_ + reach, p_, among, true});
            v = q.found ? std::clamp(p_ - q.dist, -clamp_, clamp_) : -reach;
            pass_on(q, witness, feature);
        }
    }
    if (v == 0.0) v = 1e-12 * h_;  // zero counts as outside, consistently
    return v;
}

// A value at the block centre with |v| exact up to hd (1-Lipschitz fields only).
double Surfacer::centre_value(const Vec3& x, double hd, const std::vector<std::uint32_t>* among,
                              Vec3* witness, Feature* feature) const {
    if (type_ == SurfaceType::SES && among) {
        // One query: `among` holds every ball containing x (see BlockContour::start), so the
        // inside flag is exact; outside the union the distance to it gives p + D. Inside, a
        // boundary point closer than p - hd proves the box positive at once.
        const double dmax = p_ + hd + 1e-9;
        const NearestPoint q = U_->nearest(x, {dmax, std::max(0.0, p_ - hd), among});
        pass_on(q, witness, feature);
        if (!q.inside) return p_ + (q.found ? q.dist : dmax);
        if (!q.found) return -(hd + 1.0);
        return p_ - q.dist;
    }
    const double f = U_->field(x, hd + p_ + 1.0, among);
    if (type_ != SurfaceType::SES) return f;
    if (f >= 0.0) return p_ + f;
    if (-f - p_ > hd) return -(hd + 1.0);
    const NearestPoint q = U_->nearest(x, {p_ + hd + 1e-9, 0.0, among});
    pass_on(q, witness, feature);
    if (!q.found) return -(hd + 1.0);
    return p_ - q.dist;
}

// The contouring of one block of the lattice: the block's ball lists, the signs and
// values of its lattice points with the proofs behind them, and its part of the mesh. One per
// thread, reused from block to block (its arrays keep their room).
class Surfacer::BlockContour {
public:
    explicit BlockContour(const Surfacer& s)
        : S(s), vals(kBP * kBP * kBP), lmap(kBP * kBP * kBP * 8) {
        reach_known.fill(-1.0);
    }
    void run(std::uint64_t block, BlockOut& out);

private:
    // A box of cells lo .. hi (points lo .. hi inclusive) of the sign proofs.
    struct Box {
        int lo[3], hi[3];
        double centre_value;
        std::int32_t witness;  // SES: index into bwit of the centre's witness, or -1
        Feature feature;       // SES: feature of the boundary point the centre's query found
        // SES: the balls its points' queries look at (index into `sublists`, -1: the
        // block's `shell`), see split().
        std::int32_t balls = -1;
    };
    // A lattice point from its global index, so that blocks sharing it compute the same
    // bits (corner + h (i, j, k) would differ in the last bit between neighbouring blocks,
    // and which block's copy of a shared vertex survives the merge depends on the threads).
    Vec3 lattice(int i, int j, int k) const {
        return Vec3(S.lo_ + S.h_ * Vec3(static_cast<double>(o[0] + i),
                                        static_cast<double>(o[1] + j),
                                        static_cast<double>(o[2] + k)));
    }
    // The centre and half diagonal of a box.
    Vec3 box_centre(const Box& b) const {
        return corner + 0.5 * S.h_ * Vec3(b.lo[0] + b.hi[0], b.lo[1] + b.hi[1], b.lo[2] + b.hi[2]);
    }
    double box_half_diagonal(const Box& b) const {
        const int d0 = b.hi[0] - b.lo[0], d1 = b.hi[1] - b.lo[1], d2 = b.hi[2] - b.lo[2];
        return 0.5 * S.h_ * std::sqrt(double(d0 * d0 + d1 * d1 + d2 * d2));
    }
    bool start(std::uint64_t block);
    void set_sign(const Box& b, signed char sg);
    int children(const Box& box, Box out[8]) const;
    double reach_needed(const Box& box);
    const std::vector<std::uint32_t>& balls_of(std::int32_t id) const {
        return id < 0 ? shell : sublists[static_cast<std::size_t>(id)];
    }
    void split(const Box& box);
    void box_lists();
    template <class Pred>
    int first_neighbour(int i, int j, int k, Pred&& pred) const;
    void evaluated(int l, double v);
    void lazy_point(int i, int j, int k);
    void evaluate_boxes();
    bool finish_values();
    void place_dual_vertices(BlockOut& out, std::size_t first);
    void marching_tetrahedra(BlockOut& out);

    const Surfacer& S;
    // The block: its first lattice point, cells per axis, lower corner, centre and half
    // diagonal; the kind of contouring.
    std::int64_t o[3] = {0, 0, 0};
    int n[3] = {0, 0, 0};
    Vec3 corner = Vec3::Zero(), bc = Vec3::Zero();
    double hd = 0.0;
    bool ses = false, lazy = false, witnesses = false;
    // Ball lists (see start()), and those of the box whose points are being evaluated.
    std::vector<std::uint32_t> near, shell, boxlist, boxnear;
    // SES: the balls of the boxes that are split further (split()); a deque keeps the lists
    // in place as more are added.
    std::deque<std::vector<std::uint32_t>> sublists;
    std::size_t nsub = 0;
    // reach_needed() by box extent (cells per axis, 0 .. kB each); -1: not computed yet.
    std::array<double, kBP * kBP * kBP> reach_known{};
    const std::vector<std::uint32_t>* bnear = nullptr;  // value()'s balls for the box
    const std::vector<std::uint32_t>* list = nullptr;   // SES: its exposed balls
    const Box* pending = nullptr;                       // the box whose lists are not made yet
    // SES: SAS boundary points found closer than p to some point of the block (witnesses:
    // every point closer than p to one is outside).
    std::vector<Vec3> bwit;
    // Per lattice point of the block (lattice_index()).
    std::vector<double> vals;
    std::vector<std::int32_t> lmap;  // marching tetrahedra: vertex per lattice edge
    std::vector<signed char> sign;   // 0 to evaluate, else its sign
    std::vector<unsigned char> known;
    std::vector<float> proof;  // radius of the sign proof of an evaluated point
    // SES: a SAS boundary point closer than p (a probe position that reaches the point: it
    // is outside), when one is known; NaN otherwise.
    std::vector<Vec3> wit;
    // SES: the feature of a boundary point near the point (from its own query, or from the
    // neighbour that proved its sign): candidates for projecting the dual vertices.
    std::vector<Feature> pfeat;
    std::vector<Box> mixed;            // boxes whose points are all evaluated
    std::vector<std::int32_t> dcell;   // per dual vertex of the block: its cell
    std::vector<std::uint64_t> dedge;  // and one of its crossing lattice edges
};

// Block geometry and ball lists; false if the block holds no surface.
bool Surfacer::BlockContour::start(std::uint64_t block) {
    const std::int64_t bx =
        static_cast<std::int64_t>(block % static_cast<std::uint64_t>(S.nblock_[0]));
    const std::int64_t byz =
        static_cast<std::int64_t>(block / static_cast<std::uint64_t>(S.nblock_[0]));
    const std::int64_t by = byz % S.nblock_[1], bz = byz / S.nblock_[1];
    o[0] = bx * kB;
    o[1] = by * kB;
    o[2] = bz * kB;
    for (int a = 0; a < 3; ++a)
        n[a] = static_cast<int>(std::min<std::int64_t>(kB, S.ncell_[a] - o[a]));
    if (n[0] <= 0 || n[1] <= 0 || n[2] <= 0) return false;
    corner = S.lo_ + S.h_ * Vec3(static_cast<double>(o[0]), static_cast<double>(o[1]),
                                 static_cast<double>(o[2]));
    bc = corner + 0.5 * S.h_ * Vec3(n[0], n[1], n[2]);
    hd = 0.5 * S.h_ * std::sqrt(double(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]));
    ses = S.type_ == SurfaceType::SES;
    const bool lipschitz = S.type_ != SurfaceType::Gaussian;
    // Dual contouring needs only the signs of the lattice points (its vertices come from the
    // projection), so a sign proven by a box stays, and each evaluated point proves the sign
    // of its neighbours closer than |value| (a lower bound of the 1-Lipschitz field); the
    // box centre, known from the proof attempt, comes first. Marching tetrahedra
    // interpolate: every point of a box with a possible sign change is evaluated.
    lazy = S.dual_ && lipschitz;
    witnesses = lazy && ses;
    near.clear();
    bwit.clear();
    const UnionOfBalls* U = S.U_.get();
    if (S.type_ == SurfaceType::Gaussian) {
        S.gcells_.query(bc, hd + S.gcutmax_, [&](std::uint32_t i) {
            if ((bc - S.gc_[i]).norm() < hd + S.gcut_[i]) near.push_back(i);
        });
    } else {
        Vec3 w;
        const double cv = S.centre_value(bc, hd, nullptr, &w);
        if (std::abs(cv) > hd * 1.0001 + 1e-9) return false;
        if (ses && cv > 0.0 && cv < S.p_) bwit.push_back(w);
        U->cells().query(bc, hd + S.clamp_ + U->max_radius(), [&](std::uint32_t i) {
            if ((bc - U->centre(i)).norm() - U->radius(i) < hd + S.clamp_) near.push_back(i);
        });
    }
    // The exact queries of the block look only at the balls whose sphere passes within
    // hd + p + max(clamp, 1) of its centre (cell-list order, so results are bit for bit those
    // of the cell-list queries): that covers every ball within reach of the queries of
    // centre_value() and value() for any point of the block. Balls containing the centre
    // deeper than that cannot exist here: the block's centre value would have proven it
    // inside.
    if (near.empty()) return false;
    if (ses) {
        const double reach = S.p_ + std::max(S.clamp_, 1.0) + 1e-9 * S.h_;
        shell.clear();
        U->cells().query(bc, hd + reach + U->max_radius(), [&](std::uint32_t i) {
            if (std::abs((bc - U->centre(i)).norm() - U->radius(i)) < hd + reach)
                shell.push_back(i);
        });
    }
    return true;
}

void Surfacer::BlockContour::run(std::uint64_t block, BlockOut& out) {
    if (!start(block)) return;
    // The lattice values matter only on grid edges that cross the surface; elsewhere only
    // their signs do. The 1-Lipschitz fields (all but Gaussian) prove the sign of a whole
    // box of cells from its centre value (as for the block above); such a box contains no
    // crossing edge, so its points get a value of the right sign without a query, unless a
    // box with a possible sign change shares them. The block is halved recursively down to
    // boxes of 2^3 cells, which are evaluated point by point. Every edge of the Kuhn
    // tetrahedra lies in one cell, hence in one box: the contour is the same as with every
    // point evaluated (compared bit for bit on proteins).
    sign.assign(static_cast<std::size_t>(kBP) * kBP * kBP, 0);
    mixed.clear();
    // Without a Lipschitz bound every point is evaluated (all signs stay 0).
    nsub = 0;
    if (S.type_ != SurfaceType::Gaussian)
        split(Box{{0, 0, 0}, {n[0], n[1], n[2]}, 0.0, -1, {}, -1});
    evaluate_boxes();
    if (!finish_values()) return;
    if (S.dual_) {
        const std::size_t first = out.dpos.size();
        dcell.clear();
        dedge.clear();
        S.dual_cells(o, n, vals, out, dcell, dedge);
        place_dual_vertices(out, first);
        return;
    }
    marching_tetrahedra(out);
}

// Gives every point of box b the sign sg (0: to evaluate).
void Surfacer::BlockContour::set_sign(const Box& b, signed char sg) {
    for (int k = b.lo[2]; k <= b.hi[2]; ++k)
        for (int j = b.lo[1]; j <= b.hi[1]; ++j)
            for (int i = b.lo[0]; i <= b.hi[0]; ++i)
                sign[static_cast<std::size_t>(lattice_index(i, j, k))] = sg;
}

// The halves of a box along every axis of at least two cells (1, 2, 4 or 8 of them).
int Surfacer::BlockContour::children(const Box& box, Box out[8]) const {
    int cuts[3][3], halves[3];
    for (int a = 0; a < 3; ++a) {
        halves[a] = box.hi[a] - box.lo[a] >= 2 ? 2 : 1;
        cuts[a][0] = box.lo[a];
        cuts[a][1] = halves[a] == 2 ? box.lo[a] + (box.hi[a] - box.lo[a]) / 2 : box.hi[a];
        cuts[a][2] = box.hi[a];
    }
    int m = 0;
    for (int c = 0; c < halves[2]; ++c)
        for (int b = 0; b < halves[1]; ++b)
            for (int a = 0; a < halves[0]; ++a)
                out[m++] = Box{{cuts[0][a], cuts[1][b], cuts[2][c]},
                               {cuts[0][a + 1], cuts[1][b + 1], cuts[2][c + 1]},
                               0.0,
                               -1,
                               {},
                               -1};
    return m;
}

namespace {
constexpr int kLeaf = 2;  // boxes of at most this many cells per axis are not split
bool is_leaf(const int lo[3], const int hi[3]) {
    return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}) <= kLeaf;
}
}  // namespace

// SES: how far beyond |x - c| - R from the centre x of a box that is split further the balls
// of its list must reach, so that the list holds every ball its own query and those of the
// boxes and points inside it look at: its centre's query (dmax p + half diagonal), those of
// its sub-boxes from their own lists, and for its leaves the queries of their points
// (box_lists(): spheres within half diagonal + p + clamp of the leaf's centre). Every ball
// containing a point of the box is within reach too (|x - c| - R < 0).
// It depends only on the box's extent (cells per axis): computed once per extent, with the
// children's offsets in exact half cells.
double Surfacer::BlockContour::reach_needed(const Box& box) {
    const int e[3] = {box.hi[0] - box.lo[0], box.hi[1] - box.lo[1], box.hi[2] - box.lo[2]};
    double& memo = reach_known[static_cast<std::size_t>(e[0] + kBP * (e[1] + kBP * e[2]))];
    if (memo >= 0.0) return memo;
    Box sub[8];
    const int m = children(box, sub);
    double need = S.p_ + box_half_diagonal(box);
    for (int q = 0; q < m; ++q) {
        double off2 = 0.0;  // (2 x offset in cells)^2
        for (int a = 0; a < 3; ++a) {
            const int d = sub[q].lo[a] + sub[q].hi[a] - box.lo[a] - box.hi[a];
            off2 += double(d * d);
        }
        const double off = 0.5 * S.h_ * std::sqrt(off2);
        need = std::max(
            need, off + (is_leaf(sub[q].lo, sub[q].hi) ? box_half_diagonal(sub[q]) + S.p_ + S.clamp_
                                                       : reach_needed(sub[q])));
    }
    memo = need;
    return need;
}

// Halves a box along every axis of at least two cells; a half whose sign the centre value
// proves gets it, the others are halved again down to kLeaf cells. SES: a half that is
// split further gets its own list of balls, taken from its parent's (`box.balls`): the
// queries inside it look at fewer balls, with the same results (each list keeps the order
// of the cell list and holds every ball that the queries inside it look at).
void Surfacer::BlockContour::split(const Box& box) {
    Box sub[8];
    const int m = children(box, sub);
    const UnionOfBalls* U = S.U_.get();
    for (int q = 0; q < m; ++q) {
        Box& s = sub[q];
        const Vec3 sc = box_centre(s);
        const double shd = box_half_diagonal(s);
        // A witness closer than p - shd to the centre proves the box outside (the
        // latest found first: nearest in the recursion).
        bool proven = false;
        for (std::size_t w = bwit.size(); w-- > 0 && !proven;)
            proven = (sc - bwit[w]).norm() + shd * 1.0001 < S.p_;
        if (proven) {
            set_sign(s, 1);
            continue;
        }
        const bool leaf = is_leaf(s.lo, s.hi);
        s.balls = box.balls;
        if (ses && !leaf) {
            // Its own list: the parent's balls within reach (a margin for rounding).
            const double lim = reach_needed(s) + 1e-6 * S.h_;
            if (nsub == sublists.size()) sublists.emplace_back();
            std::vector<std::uint32_t>& own = sublists[nsub];
            own.clear();
            for (std::uint32_t i : balls_of(box.balls)) {
                const double reach = U->radius(i) + lim;
                if ((sc - U->centre(i)).squaredNorm() < reach * reach) own.push_back(i);
            }
            s.balls = static_cast<std::int32_t>(nsub++);
        }
        Vec3 w;
        const double v = S.centre_value(sc, shd, ses ? &balls_of(s.balls) : nullptr,
                                        ses ? &w : nullptr, ses ? &s.feature : nullptr);
        if (ses && v > 0.0 && v < S.p_) {
            s.witness = static_cast<std::int32_t>(bwit.size());
            bwit.push_back(w);
        }
        if (std::abs(v) > shd * 1.0001 + 1e-9)
            set_sign(s, v < 0 ? -1 : 1);
        else if (leaf) {
            s.centre_value = v;
            mixed.push_back(s);
        } else
            split(s);
    }
}

// The short lists of balls of the pending box, made when its first query needs them.
void Surfacer::BlockContour::box_lists() {
    if (!pending) return;
    const Box& b = *pending;
    pending = nullptr;
    const Vec3 sc = box_centre(b);
    const double shd = box_half_diagonal(b);
    const UnionOfBalls* U = S.U_.get();
    // The balls within reach of the box's points for value(): |x - c| - R < clamp.
    bnear = &near;
    list = nullptr;
    if (S.type_ != SurfaceType::Gaussian) {
        boxnear.clear();
        for (std::uint32_t i : near)
            if ((sc - U->centre(i)).norm() - U->radius(i) < shd + S.clamp_ + 1e-9 * S.h_)
                boxnear.push_back(i);
        bnear = &boxnear;
    }
    if (ses) {
        const double lim = shd + S.p_ + S.clamp_ + 1e-9 * S.h_;
        boxlist.clear();
        // For value()'s queries, inside the union: the exposed balls only.
        for (std::uint32_t i : balls_of(b.balls))
            if (U->exposed(i) && std::abs((sc - U->centre(i)).norm() - U->radius(i)) < lim)
                boxlist.push_back(i);
        list = &boxlist;
    }
}

namespace {
// The 26 neighbours of a lattice point in a block's arrays, in the order of first_neighbour():
// index offset and squared distance in cells.
struct NeighbourTable {
    int offset[26], d2[26];
};
constexpr NeighbourTable make_neighbour_table() {
    NeighbourTable t{};
    int q = 0;
    for (int dk = -1; dk <= 1; ++dk)
        for (int dj = -1; dj <= 1; ++dj)
            for (int di = -1; di <= 1; ++di) {
                if ((di | dj | dk) == 0) continue;
                t.offset[q] = di + kBP * (dj + kBP * dk);
                t.d2[q] = di * di + dj * dj + dk * dk;
                ++q;
            }
    return t;
}
constexpr NeighbourTable kNeighbours = make_neighbour_table();
}  // namespace

// The first of the 26 neighbours (a, b, c) of point (i, j, k) in the block for which
// pred(m, d2) holds (m its index, d2 its squared distance in cells), or -1.
template <class Pred>
int Surfacer::BlockContour::first_neighbour(int i, int j, int k, Pred&& pred) const {
    if (i > 0 && j > 0 && k > 0 && i < n[0] && j < n[1] && k < n[2]) {
        // Inside the block: every neighbour exists (the same order as below).
        const int l = lattice_index(i, j, k);
        for (int q = 0; q < 26; ++q)
            if (pred(l + kNeighbours.offset[q], kNeighbours.d2[q]))
                return l + kNeighbours.offset[q];
        return -1;
    }
    for (int dk = -1; dk <= 1; ++dk)
        for (int dj = -1; dj <= 1; ++dj)
            for (int di = -1; di <= 1; ++di) {
                const int a = i + di, b = j + dj, c = k + dk;
                if ((di | dj | dk) == 0 || a < 0 || b < 0 || c < 0 || a > n[0] || b > n[1] ||
                    c > n[2])
                    continue;
                const int m = lattice_index(a, b, c);
                if (pred(m, di * di + dj * dj + dk * dk)) return m;
            }
    return -1;
}

// An evaluated point: its value, sign and the radius of the sign proof it gives.
void Surfacer::BlockContour::evaluated(int l, double v) {
    known[l] = 1;
    vals[l] = v;
    sign[l] = v < 0 ? -1 : 1;
    // float rounds; keep the proof radius below the double value.
    proof[l] = static_cast<float>(std::abs(v) * (1.0 - 1e-6));
}

// A point of a box: proven by an evaluated neighbour, or evaluated.
void Surfacer::BlockContour::lazy_point(int i, int j, int k) {
    const int l = lattice_index(i, j, k);
    if (known[l] || sign[l] != 0) return;
    known[l] = 1;
    const std::size_t ls = static_cast<std::size_t>(l);
    const double step[4] = {0.0, S.h_, S.h_ * std::sqrt(2.0), S.h_ * std::sqrt(3.0)};
    double dist = 0.0;
    const int m = first_neighbour(i, j, k, [&](int q, int d2) {
        dist = step[d2];
        return proof[q] > dist * (1.0 + 1e-9);
    });
    if (m >= 0) {
        sign[l] = sign[m];
        vals[l] = sign[m] * std::max(double(proof[m]) - dist, 1e-3 * S.h_);
        if (witnesses) pfeat[ls] = pfeat[static_cast<std::size_t>(m)];
        return;
    }
    const Vec3 x = lattice(i, j, k);
    if (witnesses) {
        // A neighbour's boundary point closer than p to x: the probe there reaches x, so x is
        // outside, by at least p - |x - y| (a lower bound of p - D).
        double d = 0.0;
        const double lim = S.p_ * (1.0 - 1e-9);
        // Squared distances beyond this one are surely not below lim (no square root).
        const double far2 = lim * lim * (1.0 + 1e-12);
        const int w = first_neighbour(i, j, k, [&](int q, int) {
            const Vec3& y = wit[static_cast<std::size_t>(q)];
            if (std::isnan(y[0])) return false;
            const double d2 = (x - y).squaredNorm();
            if (d2 >= far2) return false;
            d = std::sqrt(d2);
            return d < lim;
        });
        if (w >= 0) {
            wit[ls] = wit[static_cast<std::size_t>(w)];
            pfeat[ls] = pfeat[static_cast<std::size_t>(w)];
            evaluated(l, std::max(S.p_ - d, 1e-3 * S.h_));
            return;
        }
    }
    box_lists();
    evaluated(l, S.value(x, *bnear, list, witnesses ? &wit[ls] : nullptr,
                         witnesses ? &pfeat[ls] : nullptr));
}

// Points of boxes with a possible sign change are evaluated, also where a neighbouring proven
// box set their sign, each box with its own short list of balls (SES: the exposed ones whose
// sphere passes within p + clamp of some point of the box).
void Surfacer::BlockContour::evaluate_boxes() {
    constexpr std::size_t kPoints = static_cast<std::size_t>(kBP) * kBP * kBP;
    if (!lazy)
        for (const Box& b : mixed) set_sign(b, 0);
    known.assign(kPoints, 0);
    if (lazy) proof.assign(kPoints, 0.0f);
    if (witnesses) {
        wit.assign(kPoints, Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
        pfeat.assign(kPoints, Feature{});
    }
    bnear = &near;
    list = nullptr;
    pending = nullptr;
    for (const Box& b : mixed) {
        pending = &b;
        if (lazy) {
            const int ci = b.lo[0] + b.hi[0], cj = b.lo[1] + b.hi[1], ck = b.lo[2] + b.hi[2];
            if (ci % 2 == 0 && cj % 2 == 0 && ck % 2 == 0 && b.centre_value != 0.0) {
                // The centre is a lattice point whose exact value the proof attempt found.
                const int l = lattice_index(ci / 2, cj / 2, ck / 2);
                if (!known[l] && sign[l] == 0) {
                    evaluated(l, b.centre_value);
                    if (witnesses && b.witness >= 0)
                        wit[static_cast<std::size_t>(l)] =
                            bwit[static_cast<std::size_t>(b.witness)];
                    if (witnesses) pfeat[static_cast<std::size_t>(l)] = b.feature;
                }
            }
            // Nearer the centre first: face centres, edge midpoints, corners.
            for (int ring = 1; ring <= 3; ++ring)
                for (int k = b.lo[2]; k <= b.hi[2]; ++k)
                    for (int j = b.lo[1]; j <= b.hi[1]; ++j)
                        for (int i = b.lo[0]; i <= b.hi[0]; ++i) {
                            const int r = (2 * i != ci) + (2 * j != cj) + (2 * k != ck);
                            if (r == ring || (ring == 3 && r == 0)) lazy_point(i, j, k);
                        }
            continue;
        }
        for (int k = b.lo[2]; k <= b.hi[2]; ++k)
            for (int j = b.lo[1]; j <= b.hi[1]; ++j)
                for (int i = b.lo[0]; i <= b.hi[0]; ++i) {
                    const int l = lattice_index(i, j, k);
                    if (known[l]) continue;
                    known[l] = 1;
                    box_lists();
                    vals[l] = S.value(lattice(i, j, k), *bnear, list);
                }
    }
}

// Values of the points left: the proven sign, or evaluated (no Lipschitz bound). False if
// the block has points of one sign only.
bool Surfacer::BlockContour::finish_values() {
    int nneg = 0, npos = 0;
    for (int k = 0; k <= n[2]; ++k)
        for (int j = 0; j <= n[1]; ++j)
            for (int i = 0; i <= n[0]; ++i) {
                const int l = lattice_index(i, j, k);
                if (!known[l])
                    vals[l] = sign[l] != 0
                                  ? (sign[l] < 0 ? -S.h_ : S.h_)
                                  : S.value(lattice(i, j, k), near, ses ? &shell : nullptr);
                (vals[l] < 0 ? nneg : npos)++;
            }
    return nneg != 0 && npos != 0;
}

// The dual vertices made from `first` on, moved onto the exact surface.
void Surfacer::BlockContour::place_dual_vertices(BlockOut& out, std::size_t first) {
    // Dual vertices are placed through the corners' features when that moves them at most
    // kReach h (else by the exact projection).
    constexpr double kReach = 0.87;
    const BlockBalls balls{bc, hd, &shell, &near};
    for (std::size_t v = first; v < out.dpos.size(); ++v) {
        if (witnesses) {
            // The features found near the cell's corners each give a point of the SES near
            // the start point without a query (UnionOfBalls::offset_point_via); the nearest
            // one within kReach h is taken. For a start point with D >= p whose nearest
            // feature is among them this is its exact projection.
            Feature cand[8];
            int nc = 0;
            const int c0 = dcell[v - first];
            for (int q = 0; q < 8; ++q) {
                const Feature& f = pfeat[static_cast<std::size_t>(corner_index(c0, q))];
                if (f.kind == Feature::None) continue;
                bool seen = false;
                for (int r = 0; r < nc && !seen; ++r)
                    seen = cand[r].kind == f.kind && cand[r].id == f.id;
                if (!seen) cand[nc++] = f;
            }
            const Vec3 x0 = out.dpos[v];
            double best = kReach * S.h_;
            bool got = false;
            Vec3 zb;
            for (int r = 0; r < nc; ++r) {
                Vec3 z;
                if (!S.U_->offset_point_via(cand[r], x0, S.p_, z)) continue;
                const double d = (z - x0).norm();
                if (d <= best) {
                    best = d;
                    zb = z;
                    got = true;
                }
            }
            if (got) {
                out.dpos[v] = zb;
                continue;
            }
        }
        Vec3 edge[2];
        S.edge_ends(dedge[v - first], edge);
        Feature f;
        double e;
        out.dpos[v] = S.project(out.dpos[v], f, e, edge, ses ? &balls : nullptr);
        out.max_err = std::max(out.max_err, e);
    }
}

// Marching tetrahedra (Kuhn subdivision) of the block's cells: vertices on crossing lattice
// edges by linear interpolation (projected after the merge), keyed by global lattice edge.
void Surfacer::BlockContour::marching_tetrahedra(BlockOut& out) {
    std::fill(lmap.begin(), lmap.end(), -1);
    // Vertex on the lattice edge from local point (i,j,k) + lo-corner in direction d.
    auto vertex = [&](int i, int j, int k, int m_lo, int m_hi) -> std::uint32_t {
        const int d = m_hi ^ m_lo;
        const int pi = i + (m_lo & 1), pj = j + ((m_lo >> 1) & 1), pk = k + ((m_lo >> 2) & 1);
        const int slot = lattice_index(pi, pj, pk) * 8 + d;
        if (lmap[slot] >= 0) return static_cast<std::uint32_t>(lmap[slot]);
        const int qi = pi + (d & 1), qj = pj + ((d >> 1) & 1), qk = pk + ((d >> 2) & 1);
        const double va = vals[lattice_index(pi, pj, pk)], vb = vals[lattice_index(qi, qj, qk)];
        const double t = va / (va - vb);
        const Vec3 pa = lattice(pi, pj, pk), pb = lattice(qi, qj, qk);
        const std::uint64_t g = S.lattice_key(o[0] + pi, o[1] + pj, o[2] + pk);
        out.key.push_back(g * 8 + static_cast<std::uint64_t>(d));
        out.pos.push_back(pa + t * (pb - pa));
        const std::uint32_t id = static_cast<std::uint32_t>(out.pos.size() - 1);
        lmap[slot] = static_cast<std::int32_t>(id);
        return id;
    };
    for_each_crossing_cell(n, vals, [&](int i, int j, int k, const double cv[8]) {
        for (int t = 0; t < 6; ++t) {
            const int a = kPerm[t][0], ab = kPerm[t][0] | kPerm[t][1];
            int m[4] = {0, a, ab, 7};
            if (t >= 3) std::swap(m[2], m[3]);
            int mask = 0, cnt = 0;
            for (int q = 0; q < 4; ++q)
                if (cv[m[q]] < 0) {
                    mask |= 1 << q;
                    ++cnt;
                }
            if (cnt == 0 || cnt == 4) continue;
            auto E = [&](int qa, int qb) {
                const int ma = m[qa], mb = m[qb];
                return (ma & mb) == ma ? vertex(i, j, k, ma, mb) : vertex(i, j, k, mb, ma);
            };
            if (cnt == 1 || cnt == 3) {
                int lone = 0;
                for (int q = 0; q < 4; ++q)
                    if (((mask >> q) & 1) == (cnt == 1 ? 1 : 0)) lone = q;
                const int* pr = kFirst[lone];
                const std::uint32_t e1 = E(pr[0], pr[1]), e2 = E(pr[0], pr[2]),
                                    e3 = E(pr[0], pr[3]);
                if (cnt == 1)
                    out.tri.push_back({e1, e2, e3});
                else
                    out.tri.push_back({e1, e3, e2});
            } else {
                int qa = -1, qb = -1;
                for (int q = 0; q < 4; ++q)
                    if ((mask >> q) & 1) (qa < 0 ? qa : qb) = q;
                static constexpr int kPair[4][4][4] = {
                    {{0, 0, 0, 0}, {0, 1, 2, 3}, {0, 2, 3, 1}, {0, 3, 1, 2}},
                    {{0, 0, 0, 0}, {0, 0, 0, 0}, {1, 2, 0, 3}, {1, 3, 2, 0}},
                    {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {2, 3, 0, 1}},
                    {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}}};
                const int* pr = kPair[qa][qb];
                const std::uint32_t eac = E(pr[0], pr[2]), ead = E(pr[0], pr[3]),
                                    ebd = E(pr[1], pr[3]), ebc = E(pr[1], pr[2]);
                const double d1 = (out.pos[eac] - out.pos[ebd]).squaredNorm();
                const double d2 = (out.pos[ead] - out.pos[ebc]).squaredNorm();
                if (d1 <= d2) {
                    out.tri.push_back({eac, ead, ebd});
                    out.tri.push_back({eac, ebd, ebc});
                } else {
                    out.tri.push_back({eac, ead, ebc});
                    out.tri.push_back({ead, ebd, ebc});
                }
            }
        }
    });
}

// Dual contouring (docs/surfaces.md): the marching-cubes polygons of a cell are found from
// the signs of its corners (a face with four crossings separates its inside corners, a rule
// that depends on signs only and so agrees between the two cells sharing the face); each
// polygon gives one dual vertex, and each crossing lattice edge later gives one quad of the
// dual vertices of the four cells around it.
void Surfacer::dual_cells(const std::int64_t o[3], const int n[3], const std::vector<double>& vals,
                          BlockOut& out, std::vector<std::int32_t>& cells,
                          std::vector<std::uint64_t>& edges) const {
    // Cube edge e = 4 a + (bit b) + 2 (bit c) along axis a, b = a + 1, c = a + 2 (mod 3),
    // from corner lo (bit a clear) to lo | (1 << a); corners are bit masks x = 1, y = 2, z = 4.
    struct EdgeDef {
        int a, lo, hi;
    };
    static const auto kEdges = [] {
        std::array<EdgeDef, 12> E{};
        for (int a = 0; a < 3; ++a)
            for (int q = 0; q < 4; ++q) {
                const int b = (a + 1) % 3, c = (a + 2) % 3;
                const int lo = ((q & 1) << b) | (((q >> 1) & 1) << c);
                E[static_cast<std::size_t>(4 * a + q)] = {a, lo, lo | (1 << a)};
            }
        return E;
    }();
    auto edge_of = [](int c0, int c1) {
        const int d = c0 ^ c1, lo = c0 & c1;
        const int a = d == 1 ? 0 : (d == 2 ? 1 : 2);
        const int b = (a + 1) % 3, c = (a + 2) % 3;
        return 4 * a + ((lo >> b) & 1) + 2 * ((lo >> c) & 1);
    };
    // Faces (normal axis a, side s): corners in the cyclic order (0,0), (1,0), (1,1), (0,1)
    // of the other two axes in increasing order; edge q joins corners q and q + 1.
    struct FaceDef {
        int a, s, corner[4], edge[4];
    };
    static const auto kFaces = [&] {
        std::array<FaceDef, 6> F{};
        for (int a = 0; a < 3; ++a)
            for (int s = 0; s < 2; ++s) {
                const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
                FaceDef& f = F[static_cast<std::size_t>(2 * a + s)];
                f.a = a;
                f.s = s;
                const int base = s << a;
                f.corner[0] = base;
                f.corner[1] = base | (1 << u);
                f.corner[2] = base | (1 << u) | (1 << v);
                f.corner[3] = base | (1 << v);
                for (int q = 0; q < 4; ++q) f.edge[q] = edge_of(f.corner[q], f.corner[(q + 1) % 4]);
            }
        return F;
    }();
    // Block-local dual vertex of each crossing (cell, cube edge), for the in-block quads.
    auto cidx = [](int i, int j, int k) { return i + kB * (j + kB * k); };
    thread_local std::vector<std::int32_t> cev;
    cev.assign(static_cast<std::size_t>(kB) * kB * kB * 12, -1);
    for_each_crossing_cell(n, vals, [&](int i, int j, int k, const double cv[8]) {
        int par[12];
        bool cross[12];
        for (int e = 0; e < 12; ++e) {
            par[e] = e;
            cross[e] = (cv[kEdges[e].lo] < 0) != (cv[kEdges[e].hi] < 0);
        }
        auto find = [&](int x) {
            while (par[x] != x) x = par[x];
            return x;
        };
        auto unite = [&](int x, int y) {
            x = find(x);
            y = find(y);
            if (x != y) par[std::max(x, y)] = std::min(x, y);
        };
        int ambiguous = 0;  // bit mask of faces with four crossings
        for (int fi = 0; fi < 6; ++fi) {
            const FaceDef& f = kFaces[static_cast<std::size_t>(fi)];
            int cnt = 0, first = -1, second = -1;
            for (int q = 0; q < 4; ++q)
                if (cross[f.edge[q]]) {
                    (first < 0 ? first : second) = f.edge[q];
                    ++cnt;
                }
            if (cnt == 2) {
                unite(first, second);
            } else if (cnt == 4) {
                ambiguous |= 1 << fi;
                // Each inside corner gets its own segment (its two face edges).
                const int c0 = cv[f.corner[0]] < 0 ? 0 : 1;
                unite(f.edge[(c0 + 3) % 4], f.edge[c0]);
                unite(f.edge[(c0 + 1) % 4], f.edge[(c0 + 2) % 4]);
            }
        }
        int local[12];  // dual vertex (block-local) of each crossing edge's polygon
        int nlocal = static_cast<int>(out.dpos.size());
        Vec3 sum[12];
        int cnt[12];
        for (int e = 0; e < 12; ++e) {
            if (!cross[e]) continue;
            const int r = find(e);
            if (r == e) {
                local[e] = nlocal++;
                sum[e] = Vec3::Zero();
                cnt[e] = 0;
            } else {
                local[e] = local[r];
            }
            // Crossing point by linear interpolation of the lattice values.
            const EdgeDef& ed = kEdges[static_cast<std::size_t>(e)];
            const double va = cv[ed.lo], vb = cv[ed.hi];
            const double t = va / (va - vb);
            const std::int64_t p0 = o[0] + i + (ed.lo & 1), p1 = o[1] + j + ((ed.lo >> 1) & 1),
                               p2 = o[2] + k + ((ed.lo >> 2) & 1);
            Vec3 pa = lo_ + h_ * Vec3(static_cast<double>(p0), static_cast<double>(p1),
                                      static_cast<double>(p2));
            pa[ed.a] += t * h_;
            sum[r] += pa;
            ++cnt[r];
            const std::uint64_t g = lattice_key(p0, p1, p2);
            const std::uint64_t ekey = g * 8 + (std::uint64_t{1} << ed.a);
            if (r == e) edges.push_back(ekey);
            // Position of the cell around the edge: (bit b, bit c) of the edge's lower
            // corner (1,1) -> 0, (0,1) -> 1, (0,0) -> 2, (1,0) -> 3 (counter-clockwise
            // about +a).
            const int b = (ed.a + 1) % 3, c = (ed.a + 2) % 3;
            const int bb = (ed.lo >> b) & 1, bc = (ed.lo >> c) & 1;
            const int q = bb ? (bc ? 0 : 3) : (bc ? 1 : 2);
            cev[static_cast<std::size_t>(cidx(i, j, k) * 12 + e)] = local[e];
            // The cell at position 0 around the edge, and whether all four cells
            // are in this block (then the block makes the quad itself).
            const int cc[3] = {i, j, k};
            const int ob = cc[b] - (1 - bb), oc = cc[c] - (1 - bc);
            if (ob >= 0 && ob + 1 < n[b] && oc >= 0 && oc + 1 < n[c]) continue;
            out.rec.emplace_back(
                ((ekey * 4 + static_cast<std::uint64_t>(q)) << 1) | (va < 0 ? 1u : 0u),
                static_cast<std::uint32_t>(local[e]));
        }
        for (int e = 0; e < 12; ++e)
            if (cross[e] && find(e) == e) {
                out.dpos.push_back(sum[e] / static_cast<double>(cnt[e]));
                cells.push_back(lattice_index(i, j, k));
            }
        // A face whose two segments belong to one polygon: if the cell across it says
        // the same, the two dual vertices would be joined by two edges (mended later).
        for (int fi = 0; fi < 6; ++fi) {
            if (!((ambiguous >> fi) & 1)) continue;
            const FaceDef& f = kFaces[static_cast<std::size_t>(fi)];
            if (find(f.edge[0]) != find(f.edge[2])) continue;
            const std::uint64_t g =
                lattice_key(o[0] + i + (f.corner[0] & 1), o[1] + j + ((f.corner[0] >> 1) & 1),
                            o[2] + k + ((f.corner[0] >> 2) & 1));
            out.dface.push_back(g * 3 + static_cast<std::uint64_t>(f.a));
        }
    });
    // Quads of the lattice edges inside the block, from the cell at position 0 (the edge at
    // its corner with bits b and c set: cube edge 4 a + 3); the other three cells are at +b
    // (cube edge 4 a + 2), +b +c (4 a) and +c (4 a + 1).
    for (int k = 0; k < n[2]; ++k)
        for (int j = 0; j < n[1]; ++j)
            for (int i = 0; i < n[0]; ++i)
                for (int a = 0; a < 3; ++a) {
                    const int e0 = 4 * a + 3;
                    const std::int32_t v0 = cev[static_cast<std::size_t>(cidx(i, j, k) * 12 + e0)];
                    if (v0 < 0) continue;
                    const int b = (a + 1) % 3, c = (a + 2) % 3;
                    int cb[3] = {i, j, k}, cc[3] = {i, j, k}, cbc[3] = {i, j, k};
                    cb[b] += 1;
                    cc[c] += 1;
                    cbc[b] += 1;
                    cbc[c] += 1;
                    if (cbc[b] >= n[b] || cbc[c] >= n[c]) continue;  // made from records
                    DualQuad qd;
                    qd.v[0] = static_cast<std::uint32_t>(v0);
                    qd.v[1] = static_cast<std::uint32_t>(
                        cev[static_cast<std::size_t>(cidx(cb[0], cb[1], cb[2]) * 12 + 4 * a + 2)]);
                    qd.v[2] = static_cast<std::uint32_t>(
                        cev[static_cast<std::size_t>(cidx(cbc[0], cbc[1], cbc[2]) * 12 + 4 * a)]);
                    qd.v[3] = static_cast<std::uint32_t>(
                        cev[static_cast<std::size_t>(cidx(cc[0], cc[1], cc[2]) * 12 + 4 * a + 1)]);
                    // The edge's lower end: corner (bits b, c set) of the position-0 cell.
                    const int lo = (1 << b) | (1 << c);
                    const int pi = i + (lo & 1), pj = j + ((lo >> 1) & 1), pk = k + ((lo >> 2) & 1);
                    const bool low_inside = vals[lattice_index(pi, pj, pk)] < 0;
                    const std::uint64_t g = lattice_key(o[0] + pi, o[1] + pj, o[2] + pk);
                    qd.code = ((g * 8 + (std::uint64_t{1} << a)) << 1) | (low_inside ? 1u : 0u);
                    out.quad.push_back(qd);
                }
}

// SES: g = p - D (D = distance to the SAS boundary inside the SAS union), > 0 outside.
double Surfacer::ses_value(const Vec3& x, Vec3& y, double& D, bool& inside, Feature* feature,
                           const BlockBalls* balls) const {
    Feature own;
    Feature& ft = feature ? *feature : own;
    inside = true;
    auto take = [&](const NearestPoint& q) {
        D = q.dist;
        if (q.found) {
            y = q.y;
            ft = q.feature;
        }
        return q.found;
    };
    // The block's lists serve points within hd + 0.4 h of its centre: a sphere within
    // p + 0.6 h of such a point is within hd + p + h of the centre (in `shell`), and a ball
    // containing it is within hd + h (in `near`, which then gives the inside flag).
    if (balls && (x - balls->centre).norm() <= balls->hd + 0.4 * h_) {
        bool in = false;
        for (std::uint32_t i : *balls->near)
            if ((x - U_->centre(i)).squaredNorm() < U_->radius(i) * U_->radius(i)) {
                in = true;
                break;
            }
        if (take(U_->nearest(x, {p_ + 0.6 * h_, 0.0, balls->shell, true}))) {
            inside = in;
            return inside ? p_ - D : p_ + D;
        }
    }
    NearestPoint q = U_->nearest(x, {p_ + 0.6 * h_});
    if (!q.found) q = U_->nearest(x, {p_ + 3.0 * h_});  // a wider search
    inside = q.inside;
    if (!take(q)) {
        D = p_ + 3.0 * h_;
        return inside ? -3.0 * h_ : 3.0 * h_;
    }
    return inside ? p_ - D : p_ + D;
}

Vec3 Surfacer::project(const Vec3& x0, Feature& feat, double& err, const Vec3* edge,
                       const BlockBalls* balls) const {
    feat = {};
    err = 0.0;
    if (type_ == SurfaceType::Gaussian) {
        Vec3 x = x0;
        for (int it = 0; it < 8; ++it) {
            Vec3 g;
            const double v = gaussian(x, &g);
            const double g2 = g.squaredNorm();
            if (g2 < 1e-30) break;
            Vec3 step = (v / g2) * g;
            if (step.norm() > h_) step *= h_ / step.norm();
            x -= step;
            if (step.norm() < 1e-10 * h_) break;
        }
        Vec3 g;
        const double v = gaussian(x, &g);
        err = g.norm() > 0 ? std::abs(v) / g.norm() : 0.0;
        if ((x - x0).norm() > 2.0 * h_) return x0;  // Newton went astray: keep the contour point
        return x;
    }
    Vec3 y;
    double D;
    if (type_ != SurfaceType::SES) {
        const NearestPoint q = U_->nearest(x0, {3.0 * h_});
        if (q.found) {
            feat = q.feature;
            return q.y;
        }
        err = std::abs(U_->field(x0, 3.0 * h_));
        return x0;
    }
    // A point with D >= p moved towards its nearest SAS boundary point y to distance p from y
    // is exactly on the SES (y stays its nearest point along that segment). Points with D < p
    // are moved away from y and re-checked; if that does not converge (SES creases where two
    // probe positions meet), bisection on the grid edge brackets the surface first.
    Vec3 x = x0;
    err = 3.0 * h_;
    for (int it = 0; it < 6; ++it) {
        bool inside;
        Feature ft;
        const double g = ses_value(x, y, D, inside, &ft, balls);
        if (D > p_ + 2.9 * h_) break;
        if (inside && g <= 0.0) {
            const Vec3 dir = x - y;
            const double len = dir.norm();
            if (len < 1e-12) break;
            x = y + dir * (p_ / len);
            err = 0.0;
            break;
        }
        err = std::abs(g);
        if (err < 1e-9 * h_) break;
        const Vec3 dir = x - y;
        const double len = dir.norm();
        if (len < 1e-12) break;
        x = inside ? Vec3(y + dir * (p_ / len)) : Vec3(y - dir * (p_ / len));
        // y is the radial point of an exposed SAS sphere patch: x is now on the atom's van
        // der Waals sphere, where the probe at y touches it, hence on the SES (no valid probe
        // position is closer than p to a point of a van der Waals sphere). On an arc or at an
        // arc end, the ball of radius p around x lies in the union when the ray from y
        // through x meets the hull of the touching balls' centres beyond x: then x is at
        // distance p from the SAS, on the SES, with no second query.
        if (ft.kind == Feature::Sphere || (inside && U_->inner_ball_fits(y, ft, dir / len, p_))) {
            err = 0.0;
            break;
        }
    }
    if (err > 1e-6 * h_ && edge) {
        Vec3 a = edge[0], b = edge[1];
        bool ins;
        if (ses_value(a, y, D, ins) > 0.0) std::swap(a, b);
        // Dual vertices of the cells around one lattice edge share it: bracketing from the
        // start point keeps their positions apart.
        if (dual_) (ses_value(x0, y, D, ins) > 0.0 ? b : a) = x0;
        for (int it = 0; it < 40 && (a - b).norm() > 1e-7 * h_; ++it) {
            const Vec3 m = 0.5 * (a + b);
            (ses_value(m, y, D, ins) <= 0.0 ? a : b) = m;
        }
        const double g = ses_value(a, y, D, ins);
        const Vec3 dir = a - y;
        const double len = dir.norm();
        if (g <= 0.0 && ins && len > 1e-12) {
            x = y + dir * (p_ / len);
            err = 0.0;
        }
    }
    if ((x - x0).norm() > 2.0 * h_) {  // should not happen: keep the contour point
        return x0;
    }
    return x;
}

// Tangential Laplacian relaxation with re-projection onto the exact surface; crease vertices
// (priority 1) stay fixed; a vertex whose move would flip or crush one of its faces stays put.
double Surfacer::relax(MeshEditor& ed, std::vector<Feature>& feat, int iterations) const {
    ed.ensure_built();
    const std::size_t nv = ed.P.size();
    std::vector<std::uint32_t> start, nb;  // each vertex's neighbours, in face order
    build_rows(
        nv,
        [&](auto&& emit) {
            for (const Face& t : ed.F)
                for (int e = 0; e < 3; ++e) emit(t[e], t[(e + 1) % 3]);
        },
        start, nb, threads_);
    std::vector<Vec3> np(nv);
    std::vector<char> moved(nv), active(nv, 0);
    const double sin25 = std::sin(25.0 * kPi / 180.0), sin_keep = std::sin(0.15);
    // Only the neighbourhoods of poor triangles are relaxed (two rings).
    for (const Face& t : ed.F)
        if (detail::triangle_min_sine(ed.P[t[0]], ed.P[t[1]], ed.P[t[2]]) < sin25)
            for (Index v : t) active[v] = 1;
    for (int ring = 0; ring < 2; ++ring) {
        std::vector<char> next = active;
        for (std::size_t v = 0; v < nv; ++v)
            if (active[v])
                for (std::uint32_t k = start[v]; k < start[v + 1]; ++k) next[nb[k]] = 1;
        active.swap(next);
    }
    if (std::getenv("MOLMRA_SURFACE_DEBUG"))
        std::fprintf(stderr, "surface: relax %zu of %zu vertices active\n",
                     static_cast<std::size_t>(std::count(active.begin(), active.end(), 1)), nv);
    double worst = 0.0;
    for (int it = 0; it < iterations; ++it) {
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads_) reduction(max : worst)
        for (std::size_t v = 0; v < nv; ++v) {
            np[v] = ed.P[v];
            moved[v] = 0;
            if (!active[v] || start[v] == start[v + 1]) continue;
            const bool on_crease = ed.prio[v] && feat[v].kind == Feature::Circle;
            if (ed.prio[v] && !on_crease) continue;
            Vec3 c = Vec3::Zero();
            for (std::uint32_t k = start[v]; k < start[v + 1]; ++k) c += ed.P[nb[k]];
            c /= static_cast<double>(start[v + 1] - start[v]);
            Vec3 n = Vec3::Zero();
            for (Index f : ed.faces_of(static_cast<Index>(v))) {
                const Face& t = ed.F[f];
                n += (ed.P[t[1]] - ed.P[t[0]]).cross(ed.P[t[2]] - ed.P[t[0]]);
            }
            if (n.squaredNorm() == 0.0) continue;
            n.normalize();
            Vec3 d = c - ed.P[v];
            d -= n * n.dot(d);
            if (on_crease) {  // slide along the crease circle
                Vec3 q;
                bool corner = false;
                if (U_->nearest_on_circle(feat[v].id, ed.P[v] + d, q, corner) && !corner) {
                    np[v] = q;
                    moved[v] = 1;
                }
                continue;
            }
            Feature ft;
            double err;
            const Vec3 q = project(ed.P[v] + d, ft, err);
            if (err > 1e-6 * h_) continue;
            // SAS / vdW: a vertex stays on its sphere (creases are kept by their own vertices).
            if (feat[v].kind != Feature::None && (ft.kind != feat[v].kind || ft.id != feat[v].id))
                continue;
            np[v] = q;
            moved[v] = 1;
            worst = std::max(worst, err);
        }
        // Revert vertices around faces that would flip or become much worse.
        for (int round = 0; round < 3; ++round) {
            std::size_t reverted = 0;
            for (const Face& t : ed.F) {
                if (!moved[t[0]] && !moved[t[1]] && !moved[t[2]]) continue;
                const Vec3 n0 = (ed.P[t[1]] - ed.P[t[0]]).cross(ed.P[t[2]] - ed.P[t[0]]);
                const Vec3 n1 = (np[t[1]] - np[t[0]]).cross(np[t[2]] - np[t[0]]);
                const double q1 = detail::triangle_min_sine(np[t[0]], np[t[1]], np[t[2]]);
                if (n1.dot(n0) > 0.5 * n0.norm() * n1.norm() &&
                    (q1 > sin_keep ||
                     q1 >= detail::triangle_min_sine(ed.P[t[0]], ed.P[t[1]], ed.P[t[2]])))
                    continue;
                for (Index v : t)
                    if (moved[v]) {
                        moved[v] = 0;
                        np[v] = ed.P[v];
                        ++reverted;
                    }
            }
            if (!reverted) break;
        }
        ed.P.swap(np);
    }
    return worst;
}

Mesh Surfacer::run(SurfaceReport* report) {
    const double t0 = now();
    const bool debug = std::getenv("MOLMRA_SURFACE_DEBUG") != nullptr;
    double tlast = t0, clast = cpu_seconds();
    auto stamp = [&](const char* what) {
        if (!debug) return;
        const double t = now(), c = cpu_seconds();
        std::fprintf(stderr, "surface: %-24s %.3f s (cpu %.2f)  %s\n", what, t - tlast,
                     (c - clast) / std::max(t - tlast, 1e-9), memory_status().c_str());
        tlast = t;
        clast = c;
    };
    stamp("start");
    if (s_.atoms.empty()) fail<InvalidArgument>(where(), ": the structure has no atoms");
    if (!(o_.probe >= 0.0) || !std::isfinite(o_.probe))
        fail<InvalidArgument>("surface: probe radius must be >= 0 (got ", o_.probe, ")");
    if (!(o_.spacing >= 0.0) || o_.spacing > 10.0 || !std::isfinite(o_.spacing))
        fail<InvalidArgument>("surface: spacing must be 0 (default) or in (0, 10] Angstrom (got ",
                              o_.spacing, ")");
    if (o_.type == SurfaceType::Gaussian &&
        (!(o_.gaussian_decay >= 0.1 && o_.gaussian_decay <= 50.0) ||
         !(o_.gaussian_level >= 1e-3 && o_.gaussian_level <= 1e3)))
        fail<InvalidArgument>(
            "surface: Gaussian decay must be in [0.1, 50] and level in [0.001, 1000] (got "
            "decay ",
            o_.gaussian_decay, ", level ", o_.gaussian_level, ")");
    if (o_.threads < 0) fail<InvalidArgument>("surface: threads must be >= 0");
    for (const Atom& a : s_.atoms) {
        if (!(a.radius >= 0.0) || !std::isfinite(a.radius) || a.radius > 100.0)
            fail<InvalidArgument>(where(), ": atom ", a.serial, " has an invalid radius ",
                                  a.radius);
        if (!a.position.allFinite())
            fail<InvalidArgument>(where(), ": atom ", a.serial, " has non-finite coordinates");
    }
    type_ = o_.type;
    p_ = o_.probe;
    if (type_ == SurfaceType::SES && p_ == 0.0) type_ = SurfaceType::VdW;
    // Defaults (docs/surfaces.md): chosen so that SAS and vdW areas are within 0.5 % of
    // FreeSASA's Lee-Richards on the test proteins; SES and Gaussian at the usual 0.5 A.
    h_ = o_.spacing > 0
             ? o_.spacing
             : (type_ == SurfaceType::SAS ? 0.25 : (type_ == SurfaceType::VdW ? 0.3 : 0.5));
    threads_ = detail::thread_count(o_.threads);
    // SAS and vdW keep marching tetrahedra: their creases lose first-order area with the
    // coarser dual mesh (docs/surfaces.md, measured against FreeSASA).
    if (o_.mesher == SurfaceMesher::Dual &&
        (type_ == SurfaceType::SAS || type_ == SurfaceType::VdW))
        fail<InvalidArgument>(
            "surface: the dual mesher is for SES and Gaussian surfaces only (SAS and vdW "
            "vertices projected onto a corner where three spheres meet can coincide); use the "
            "auto or tetra mesher");
    dual_ = o_.mesher == SurfaceMesher::Dual ||
            (o_.mesher == SurfaceMesher::Auto && type_ == SurfaceType::SES);
    clamp_ = h_;

    const std::size_t na = s_.atoms.size();
    std::vector<Vec3> centres(na);
    std::vector<double> radii(na);
    double rmax = 0.0, radius_sum2 = 0.0;
    // Gaussian: each atom's sum is cut where its term falls below e^-9 min(level, 1).
    const double gaussian_cut = 9.0 + std::max(0.0, -std::log(o_.gaussian_level));
    for (std::size_t i = 0; i < na; ++i) {
        centres[i] = s_.atoms[i].position;
        double r = s_.atoms[i].radius;
        if (type_ == SurfaceType::SAS || type_ == SurfaceType::SES) r += p_;
        if (type_ == SurfaceType::Gaussian)
            r = s_.atoms[i].radius * std::sqrt(1.0 + gaussian_cut / o_.gaussian_decay);
        radii[i] = r;
        rmax = std::max(rmax, r);
        radius_sum2 += r * r;
    }
    if (!(rmax > 0.0)) fail<InvalidArgument>(where(), ": every atom radius is zero");

    // Grid extent and memory estimate before any allocation.
    Vec3 bmin = centres[0], bmax = centres[0];
    for (std::size_t i = 0; i < na; ++i) {
        bmin = bmin.cwiseMin(centres[i] - Vec3::Constant(radii[i]));
        bmax = bmax.cwiseMax(centres[i] + Vec3::Constant(radii[i]));
    }
    const double pad = 2.0 * h_;
    lo_ = bmin - Vec3::Constant(pad);
    double lattice = 1.0;
    for (int a = 0; a < 3; ++a) {
        const double nc = std::ceil((bmax[a] - bmin[a] + 2.0 * pad) / h_);
        lattice *= nc + 1.0;
        if (nc > 1e8)
            fail<InvalidArgument>(where(), ": grid of ", nc,
                                  " cells along an axis: spacing too small");
        ncell_[a] = static_cast<std::int64_t>(nc);
        nblock_[a] = (ncell_[a] + kB - 1) / kB;
    }
    if (lattice > 1e17)
        fail<InvalidArgument>(where(), ": grid too large (", lattice, " points): the atoms span ",
                              (bmax - bmin).maxCoeff(), " A; use a larger spacing");
    double limit = o_.max_memory_bytes;
    if (!(limit > 0.0)) {
        const double pages = static_cast<double>(sysconf(_SC_PHYS_PAGES));
        const double psize = static_cast<double>(sysconf(_SC_PAGE_SIZE));
        limit = pages > 0 && psize > 0 ? 0.8 * pages * psize : 8e9;
    }
    const double bw = kB * h_;
    double mark_entries = 0.0;
    for (std::size_t i = 0; i < na; ++i)
        mark_entries += std::pow((2.0 * radii[i] + 2.0 * h_) / bw + 2.0, 3.0);
    // Upper bound of the mesh size: the union's area is at most the sum of sphere areas.
    const double area_bound = 4.0 * kPi * radius_sum2;
    const double est_bytes_pre = mark_entries * 16.0;
    if (est_bytes_pre > limit)
        fail<InvalidArgument>(where(), ": the grid at spacing ", h_, " A would need about ",
                              est_bytes_pre / 1e9, " GB for its block table (limit ", limit / 1e9,
                              " GB); use a larger spacing");
    check_cancel(0.0, "surface: setup");

    // Geometry.
    if (type_ == SurfaceType::Gaussian) {
        gc_ = centres;
        gr2_.resize(na);
        gcut_.resize(na);
        for (std::size_t i = 0; i < na; ++i) {
            const double r = std::max(s_.atoms[i].radius, 1e-3);
            gr2_[i] = r * r;
            gcut_[i] = radii[i];
            gcutmax_ = std::max(gcutmax_, radii[i]);
        }
        gcells_.build(gc_, std::max(gcutmax_, 1e-3));
    } else {
        U_ = std::make_unique<UnionOfBalls>(centres, radii, threads_);
    }
    check_cancel(0.1, "surface: geometry");
    stamp("surface: geometry");

    // Candidate blocks: those overlapped by an atom's box.
    std::vector<std::uint64_t> blocks;
    blocks.reserve(static_cast<std::size_t>(std::min(mark_entries, 1e9)));
    for (std::size_t i = 0; i < na; ++i) {
        std::int64_t lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor(
                                                  (centres[i][a] - radii[i] - h_ - lo_[a]) / bw)));
            hi[a] = std::min<std::int64_t>(
                nblock_[a] - 1, static_cast<std::int64_t>(
                                    std::floor((centres[i][a] + radii[i] + h_ - lo_[a]) / bw)));
        }
        for (std::int64_t z = lo[2]; z <= hi[2]; ++z)
            for (std::int64_t y = lo[1]; y <= hi[1]; ++y)
                for (std::int64_t x = lo[0]; x <= hi[0]; ++x)
                    blocks.push_back(
                        static_cast<std::uint64_t>(x + nblock_[0] * (y + nblock_[1] * z)));
    }
    parallel_sort(blocks, threads_);
    blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
    {
        // The contoured surface has at most ~3 * 8^2 * 2 vertices per block it crosses and at
        // most about 2 vertices per h^2 of area; each vertex costs about 400 bytes at peak.
        const double v_est = std::min(static_cast<double>(blocks.size()) * 3.0 * kB * kB * 2.0,
                                      2.5 * area_bound / (h_ * h_));
        const double bytes = v_est * 400.0;
        if (bytes > limit)
            fail<InvalidArgument>(where(), ": the mesh at spacing ", h_,
                                  " A would need up to about ", bytes / 1e9, " GB (limit ",
                                  limit / 1e9, " GB); use a larger spacing");
    }
    check_cancel(0.15, "surface: blocks");
    stamp("surface: blocks");

    // Contouring, block by block in parallel.
    const double tf0 = now();
    std::vector<BlockOut> outs(static_cast<std::size_t>(threads_));
    // Per block: the thread that contoured it and its dual vertices in that thread's output.
    std::vector<int> blk_thread(blocks.size(), 0);
    std::vector<std::size_t> blk_start(blocks.size(), 0), blk_count(blocks.size(), 0);
    std::vector<std::size_t> blk_qstart(blocks.size(), 0), blk_qcount(blocks.size(), 0);
    std::atomic<bool> cancelled{false};
    std::atomic<std::size_t> done{0};
#pragma omp parallel num_threads(threads_)
    {
        BlockOut& out = outs[static_cast<std::size_t>(omp_get_thread_num())];
        BlockContour block(*this);
        // The output arrays are sized from this thread's first 1/64, 1/16 and 1/4 of its
        // share of the blocks.
        const std::size_t share = blocks.size() / static_cast<std::size_t>(threads_) + 1;
        std::size_t mine = 0, check = std::max<std::size_t>(64, share / 64);
#pragma omp for schedule(dynamic, 4)
        for (std::size_t b = 0; b < blocks.size(); ++b) {
            if (cancelled.load(std::memory_order_relaxed)) continue;
            const std::size_t d0 = out.dpos.size(), q0 = out.quad.size();
            block.run(blocks[b], out);
            if (++mine == check) {
                out.reserve_for(share, mine);
                check *= 4;
            }
            blk_thread[b] = omp_get_thread_num();
            blk_start[b] = d0;
            blk_count[b] = out.dpos.size() - d0;
            blk_qstart[b] = q0;
            blk_qcount[b] = out.quad.size() - q0;
            const std::size_t d = ++done;
            if (omp_get_thread_num() == 0 && o_.progress && (d & 255) == 0 &&
                !o_.progress(
                    0.15 + 0.5 * static_cast<double>(d) / static_cast<double>(blocks.size()),
                    "surface: contouring"))
                cancelled = true;
        }
    }
    if (cancelled) fail<Cancelled>("surface: cancelled during contouring");
    const double tf1 = now();
    stamp("contouring");

    // Vertices and faces. Marching tetrahedra: positions before projection and the lattice
    // edge each vertex comes from (`vkey`). Dual contouring: vertices already projected in
    // their blocks; faces made from `polys` after the mending below.
    std::vector<Vec3> P;
    std::vector<std::uint64_t> vkey;
    std::vector<Face> F;
    // Dual contouring: one quad per crossing lattice edge (the dual vertices of the four
    // cells around it, counter-clockwise seen from outside). Where two quads would share two
    // edges, a vertex is inserted: those few become polygons, kept apart (`grown`).
    struct Poly {
        Index v[8];  // the four cells' vertices, and up to one inserted vertex per side
        int n;
    };
    detail::FillVector<DualQuad> polys;               // resize() leaves them to the parallel fill
    std::vector<std::pair<std::size_t, Poly>> grown;  // by quad index, once mended
    std::vector<std::uint64_t> doubled;  // faces crossed twice by one polygon on both sides
    std::size_t doubled_split = 0;
    std::vector<Feature> feat;  // per vertex: the feature of the exact surface it lies on
    double max_err = 0.0;       // largest distance of a vertex from the exact surface
    if (!dual_) {
        // Merge the vertices of all blocks by grid-edge key.
        std::size_t nv_raw = 0, nf = 0;
        for (const BlockOut& b : outs) {
            nv_raw += b.pos.size();
            nf += b.tri.size();
        }
        if (nv_raw >= static_cast<std::size_t>(kInvalid) ||
            nf >= static_cast<std::size_t>(kInvalid))
            fail<InvalidArgument>(where(), ": more than 2^32 vertices; use a larger spacing");
        std::vector<std::pair<std::uint64_t, std::uint32_t>> keys;
        keys.reserve(nv_raw);
        for (const BlockOut& b : outs)
            for (std::size_t v = 0; v < b.key.size(); ++v)
                keys.emplace_back(b.key[v], static_cast<std::uint32_t>(keys.size()));
        sort_pairs(keys, threads_);
        std::vector<Index> remap(nv_raw);
        std::vector<Vec3> raw_pos(nv_raw);
        {
            std::size_t q = 0;
            for (const BlockOut& b : outs)
                for (const Vec3& p : b.pos) raw_pos[q++] = p;
        }
        P.reserve(nv_raw / 2 + 1);
        for (std::size_t q = 0; q < keys.size(); ++q) {
            if (q == 0 || keys[q].first != keys[q - 1].first) {
                P.push_back(raw_pos[keys[q].second]);
                vkey.push_back(keys[q].first);
            }
            remap[keys[q].second] = static_cast<Index>(P.size() - 1);
        }
        F.reserve(nf);
        {
            std::size_t off = 0;
            for (BlockOut& b : outs) {
                for (const auto& t : b.tri)
                    F.push_back({remap[off + t[0]], remap[off + t[1]], remap[off + t[2]]});
                off += b.pos.size();
                b = BlockOut{};
            }
        }
        // Canonical face order (independent of the thread count): smallest index first, sorted.
        for (Face& t : F) {
            while (t[0] > t[1] || t[0] > t[2]) t = {t[1], t[2], t[0]};
        }
        parallel_sort(F, threads_);
        keys.clear();
        keys.shrink_to_fit();
        raw_pos.clear();
        raw_pos.shrink_to_fit();
    } else {
        std::size_t nd = 0, nr = 0;
        for (const BlockOut& b : outs) {
            nd += b.dpos.size();
            nr += b.rec.size();
        }
        if (nd >= static_cast<std::size_t>(kInvalid) / 2 ||
            nr / 2 >= static_cast<std::size_t>(kInvalid))
            fail<InvalidArgument>(where(), ": more than 2^31 vertices; use a larger spacing");
        // Canonical vertex order, whatever the threads: by block, then in the block's own
        // order (cells, then polygons); neighbours in space stay near in memory.
        std::vector<std::size_t> toff(outs.size() + 1, 0);
        for (std::size_t t = 0; t < outs.size(); ++t) toff[t + 1] = toff[t] + outs[t].dpos.size();
        std::vector<Index> remap(nd);
        {
            Index next = 0;
            for (std::size_t b = 0; b < blocks.size(); ++b) {
                const std::size_t from =
                    toff[static_cast<std::size_t>(blk_thread[b])] + blk_start[b];
                for (std::size_t q = 0; q < blk_count[b]; ++q) remap[from + q] = next++;
            }
        }
        P.resize(nd);
        feat.assign(nd, Feature{});  // none on SES and Gaussian surfaces (see BlockOut)
        std::size_t nq = 0;
        for (const BlockOut& b : outs) nq += b.quad.size();
        polys.reserve(nq + nr / 4);
        stamp("merge: remap");
        // In-block quads first, in block order (each block's at its own offset, in
        // parallel).
        {
            std::vector<std::size_t> qoff(blocks.size() + 1, 0);
            for (std::size_t b = 0; b < blocks.size(); ++b) qoff[b + 1] = qoff[b] + blk_qcount[b];
            polys.resize(nq);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads_)
            for (std::size_t b = 0; b < blocks.size(); ++b) {
                const std::size_t t = static_cast<std::size_t>(blk_thread[b]);
                const std::vector<DualQuad>& qs = outs[t].quad;
                for (std::size_t q = 0; q < blk_qcount[b]; ++q) {
                    const DualQuad& qd = qs[blk_qstart[b] + q];
                    DualQuad& pl = polys[qoff[b] + q];
                    pl.code = qd.code;
                    for (int c = 0; c < 4; ++c)
                        pl.v[qd.low_inside() ? c : 3 - c] = remap[toff[t] + qd.v[c]];
                }
            }
        }
        stamp("merge: in-block quads");
        // Vertices to their places and the records of block-face edges, per thread output
        // in parallel.
        detail::FillVector<detail::KeyValue> recs(nr);  // filled in parallel below
        {
            std::size_t roff = 0;
            for (std::size_t t = 0; t < outs.size(); ++t) {
                const BlockOut& b = outs[t];
                const std::size_t off = toff[t];
#pragma omp parallel for schedule(static) num_threads(threads_)
                for (std::size_t v = 0; v < b.dpos.size(); ++v) P[remap[off + v]] = b.dpos[v];
#pragma omp parallel for schedule(static) num_threads(threads_)
                for (std::size_t r = 0; r < b.rec.size(); ++r)
                    recs[roff + r] = {b.rec[r].first, remap[off + b.rec[r].second]};
                roff += b.rec.size();
            }
            for (BlockOut& b : outs) {
                max_err = std::max(max_err, b.max_err);
                doubled.insert(doubled.end(), b.dface.begin(), b.dface.end());
                b = BlockOut{};
            }
        }
        stamp("merge: vertices and records");
        sort_pairs(recs, threads_);
        // Every lattice edge crossing a block face has the records of its four cells: one
        // quad per run of four (checked, in parallel).
        const std::size_t nq0 = polys.size(), nrq = recs.size() / 4;
        std::size_t bad_edges = recs.size() % 4;
        polys.resize(nq0 + nrq);
#pragma omp parallel for schedule(static) num_threads(threads_) reduction(+ : bad_edges)
        for (std::size_t g = 0; g < nrq; ++g) {
            const std::size_t q = 4 * g;
            const std::uint64_t ekey = recs[q].first >> 3;
            bool ok = (recs[q + 3].first >> 3) == ekey &&
                      (q + 4 == recs.size() || (recs[q + 4].first >> 3) != ekey);
            DualQuad& pl = polys[nq0 + g];
            const bool low_inside = (recs[q].first & 1) != 0;
            pl.code = (ekey << 1) | (low_inside ? 1u : 0u);
            for (int c = 0; c < 4; ++c)
                pl.v[low_inside ? c : 3 - c] = recs[q + static_cast<std::size_t>(c)].second;
            bad_edges += ok ? 0 : 1;
        }
        if (bad_edges)
            fail<Error>(where(), ": internal error: ", bad_edges,
                        " lattice edges without exactly 4 cells; please report this structure");
        std::sort(doubled.begin(), doubled.end());
        std::vector<std::uint64_t> both;
        for (std::size_t q = 0; q + 1 < doubled.size(); ++q)
            if (doubled[q] == doubled[q + 1]) both.push_back(doubled[q]);
        doubled.swap(both);
        if (debug)
            std::fprintf(stderr, "surface: dual: %zu vertices, %zu quads, %zu doubled faces\n",
                         P.size(), polys.size(), doubled.size());
    }
    check_cancel(0.7, "surface: projection");
    stamp("surface: projection");

    // Projection onto the exact surface.
    const std::uint64_t NX = static_cast<std::uint64_t>(ncell_[0] + 1),
                        NY = static_cast<std::uint64_t>(ncell_[1] + 1);
    const std::size_t nv = P.size();
    if (!dual_) {  // dual vertices were projected in their blocks
        feat.assign(nv, Feature{});
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads_) reduction(max : max_err)
        for (std::size_t v = 0; v < nv; ++v) {
            double e;
            Vec3 edge[2];
            edge_ends(vkey[v], edge);
            P[v] = project(P[v], feat[v], e, edge);
            max_err = std::max(max_err, e);
        }
    }
    vkey.clear();
    vkey.shrink_to_fit();
    stamp("projection loop");
    if (dual_) {
        // Two cells whose polygons both cross their common face twice: their dual vertices
        // u, w would be joined by two edges (each shared by two quads). One of the two is
        // split by a new vertex on the surface, inserted between u and w in its two quads
        // (those of the face's two lattice edges around one inside corner).
        // The polygons of the lattice edges of the doubled faces (polygons are not sorted by
        // edge key: in-block quads come first).
        // Lattice edges 0 = (g, u), 1 = (g + e_u, v), 3 = (g, v) of the face with key
        // g * 3 + normal axis (u < v the other two axes).
        auto face_edges = [&](std::uint64_t fk, std::uint64_t e[3]) {
            const std::uint64_t g = fk / 3;
            const int a = static_cast<int>(fk % 3);
            const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
            const std::uint64_t step[3] = {1, NX, NX * NY};
            e[0] = g * 8 + (1u << u);
            e[1] = (g + step[u]) * 8 + (1u << v);
            e[2] = g * 8 + (1u << v);
        };
        std::vector<std::uint64_t> need;
        for (std::uint64_t fk : doubled) {
            std::uint64_t e[3];
            face_edges(fk, e);
            need.insert(need.end(), e, e + 3);
        }
        std::sort(need.begin(), need.end());
        need.erase(std::unique(need.begin(), need.end()), need.end());
        std::vector<std::pair<std::uint64_t, std::size_t>> where;
        if (!need.empty())
            for (std::size_t q = 0; q < polys.size(); ++q)
                if (std::binary_search(need.begin(), need.end(), polys[q].ekey()))
                    where.emplace_back(polys[q].ekey(), q);
        std::sort(where.begin(), where.end());
        // The quad of a lattice edge, or kNone.
        constexpr std::size_t kNone = ~std::size_t{0};
        auto quad_of = [&](std::uint64_t ekey) {
            auto it =
                std::lower_bound(where.begin(), where.end(), std::make_pair(ekey, std::size_t{0}));
            return it != where.end() && it->first == ekey ? it->second : kNone;
        };
        // The polygon of quad q: its copy in `grown`, made when it is first mended.
        grown.reserve(2 * doubled.size());  // no reallocation: polygon() gives pointers
        auto polygon = [&](std::size_t q) -> Poly* {
            for (auto& [g, pl] : grown)
                if (g == q) return &pl;
            Poly pl{};
            pl.n = 4;
            std::copy(polys[q].v, polys[q].v + 4, pl.v);
            grown.emplace_back(q, pl);
            return &grown.back().second;
        };
        for (std::uint64_t fk : doubled) {
            std::uint64_t fe[3];
            face_edges(fk, fe);
            const std::uint64_t e0 = fe[0], e1 = fe[1], e3 = fe[2];
            const std::size_t a = quad_of(e0);
            const std::size_t b =
                a == kNone ? kNone : quad_of(polys[a].low_inside() ? e3 : e1);  // f00 / f10
            if (b == kNone)
                fail<Error>(Surfacer::where(),
                            ": internal error: a face crossed twice has no quads; please "
                            "report this structure");
            Poly* q0 = polygon(a);
            Poly* q1 = polygon(b);
            Index shared[2];
            int ns = 0;
            for (int c = 0; c < q0->n; ++c)
                for (int d = 0; d < q1->n; ++d)
                    if (q0->v[c] == q1->v[d] && ns < 2) shared[ns++] = q0->v[c];
            if (ns != 2)
                fail<Error>(Surfacer::where(),
                            ": internal error: cannot mend a double edge of the dual mesh; "
                            "please report this structure");
            Feature ft;
            double e;
            Vec3 edge[2];
            edge_ends(e0, edge);
            const Vec3 m = project(0.5 * (P[shared[0]] + P[shared[1]]), ft, e, edge);
            max_err = std::max(max_err, e);
            const Index mid = static_cast<Index>(P.size());
            ++doubled_split;
            P.push_back(m);
            feat.push_back(ft);
            for (Poly* pl : {q0, q1}) {
                bool put = false;
                for (int c = 0; c < pl->n && !put; ++c) {
                    const Index x = pl->v[c], y = pl->v[(c + 1) % pl->n];
                    if ((x == shared[0] && y == shared[1]) || (x == shared[1] && y == shared[0])) {
                        for (int d = pl->n; d > c + 1; --d) pl->v[d] = pl->v[d - 1];
                        pl->v[c + 1] = mid;
                        ++pl->n;
                        put = true;
                    }
                }
                if (!put)
                    fail<Error>(Surfacer::where(),
                                ": internal error: double edge of the dual mesh not found; "
                                "please report this structure");
            }
        }
        // Quads split along the diagonal that gives the better triangles, facing outward
        // (the normal along the lattice edge from its inside to its outside end).
        // Each quad gives 2 faces, each polygon n - 2, at its own offset (in parallel, same
        // order): quad q's faces start at 2 q plus the extra faces of the polygons before it.
        std::sort(grown.begin(), grown.end(),
                  [](const auto& a, const auto& b) { return a.first < b.first; });
        std::vector<std::size_t> extra(grown.size() + 1, 0);  // before each polygon
        for (std::size_t g = 0; g < grown.size(); ++g)
            extra[g + 1] = extra[g] + static_cast<std::size_t>(grown[g].second.n - 4);
        F.resize(2 * polys.size() + extra.back());
        constexpr std::size_t kRun = 4096;
        const std::size_t runs = (polys.size() + kRun - 1) / kRun;
#pragma omp parallel for schedule(static) num_threads(threads_)
        for (std::size_t r = 0; r < runs; ++r) {
            const std::size_t qend = std::min(polys.size(), (r + 1) * kRun);
            std::size_t g = static_cast<std::size_t>(
                std::lower_bound(grown.begin(), grown.end(), r * kRun,
                                 [](const auto& a, std::size_t q) { return a.first < q; }) -
                grown.begin());
            for (std::size_t q = r * kRun; q < qend; ++q) {
                Face* out = F.data() + 2 * q + extra[g];
                if (g < grown.size() && grown[g].first == q) {
                    // A fan from the first inserted vertex.
                    const Poly& pl = grown[g++].second;
                    int c = 0;
                    while (pl.v[c] < static_cast<Index>(nv)) ++c;
                    for (int t = 1; t + 1 < pl.n; ++t)
                        out[t - 1] = {pl.v[c], pl.v[(c + t) % pl.n], pl.v[(c + t + 1) % pl.n]};
                    continue;
                }
                const DualQuad& pl = polys[q];
                const std::uint64_t dir = pl.ekey() % 8;
                const int axis = dir == 1 ? 0 : (dir == 2 ? 1 : 2);
                const bool low_inside = pl.low_inside();
                auto score = [&](Index x, Index y, Index z) {
                    const Vec3 nrm = (P[y] - P[x]).cross(P[z] - P[x]);
                    const double s = detail::triangle_min_sine(P[x], P[y], P[z]);
                    return (low_inside ? nrm[axis] : -nrm[axis]) > 0 ? s : s - 2.0;
                };
                {
                    const Index* w = pl.v;
                    const double s1 = std::min(score(w[0], w[1], w[2]), score(w[0], w[2], w[3]));
                    const double s2 = std::min(score(w[0], w[1], w[3]), score(w[1], w[2], w[3]));
                    if (s1 >= s2) {
                        out[0] = {w[0], w[1], w[2]};
                        out[1] = {w[0], w[2], w[3]};
                    } else {
                        out[0] = {w[0], w[1], w[3]};
                        out[1] = {w[1], w[2], w[3]};
                    }
                }
            }
        }
        stamp("dual faces");
        // The faces are in quad order (by lattice edge), whatever the threads.
        polys.clear();
        polys.shrink_to_fit();
    }

    MeshEditor ed;
    ed.threads = threads_;
    ed.P = std::move(P);
    ed.F = std::move(F);
    ed.prio.assign(ed.P.size(), 0);

    // Crease refinement (SAS, vdW): split edges whose end points lie on disjoint sets of
    // spheres at the exact crease point nearest to the edge midpoint.
    if (o_.creases && (type_ == SurfaceType::SAS || type_ == SurfaceType::VdW)) {
        for (std::size_t v = 0; v < feat.size(); ++v)
            if (feat[v].kind == Feature::Circle || feat[v].kind == Feature::Corner) ed.prio[v] = 1;
        // Edges whose split the previous pass dropped (it would fold a face): their nearer end
        // point is moved onto the crease instead, where that folds nothing.
        std::vector<std::uint64_t> dropped;
        for (int pass = 0; pass < 4; ++pass) {
            auto balls = [&](Index v, std::uint32_t& a, std::uint32_t& b) {
                const Feature& f = feat[v];
                if (f.kind == Feature::Sphere) {
                    a = b = f.id;
                    return true;
                }
                if (f.kind == Feature::Circle) {
                    std::tie(a, b) = U_->circle_balls(f.id);
                    return true;
                }
                return false;  // corner or unknown: compatible with all
            };
            std::vector<std::uint64_t> cand;
            for (const Face& t : ed.F)
                for (int e = 0; e < 3; ++e) {
                    const Index u = t[e], w = t[(e + 1) % 3];
                    if (u > w) continue;
                    std::uint32_t a1, b1, a2, b2;
                    if (!balls(u, a1, b1) || !balls(w, a2, b2)) continue;
                    if (a1 == a2 || a1 == b2 || b1 == a2 || b1 == b2) continue;
                    cand.push_back((static_cast<std::uint64_t>(u) << 32) | w);
                }
            if (cand.empty()) break;
            std::vector<Vec3> sp(cand.size());
            std::vector<Feature> sf(cand.size());
            std::vector<char> ok(cand.size(), 0);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads_)
            for (std::size_t c = 0; c < cand.size(); ++c) {
                const Index u = static_cast<Index>(cand[c] >> 32),
                            w = static_cast<Index>(cand[c] & 0xffffffffu);
                const Vec3 m = 0.5 * (ed.P[u] + ed.P[w]);
                const double len = (ed.P[u] - ed.P[w]).norm();
                std::uint32_t su[2], sw[2];
                balls(u, su[0], su[1]);
                balls(w, sw[0], sw[1]);
                double bestd = 3.0 * len;
                Vec3 y = m;
                Feature f;
                for (int x = 0; x < 2; ++x)
                    for (int z = 0; z < 2; ++z) {
                        if (su[x] == sw[z]) continue;
                        const long k = U_->find_circle(su[x], sw[z]);
                        if (k < 0) continue;
                        Vec3 yk;
                        bool corner = false;
                        // The crease point under the edge: where the edge crosses the plane
                        // of the circle, moved radially onto it (the nearest point of the
                        // circle to the midpoint can lie beside the edge, and the split
                        // would fold); the nearest point if that one is buried.
                        if (!crease_under_edge(su[x], sw[z], ed.P[u], ed.P[w], yk) &&
                            !U_->nearest_on_circle(static_cast<std::uint32_t>(k), m, yk, corner))
                            continue;
                        const double dk = (yk - m).norm();
                        if (dk < bestd) {
                            bestd = dk;
                            y = yk;
                            f = {corner ? Feature::Corner : Feature::Circle,
                                 static_cast<std::uint32_t>(k)};
                        }
                    }
                if (f.kind != Feature::Circle && f.kind != Feature::Corner) continue;
                sp[c] = y;
                sf[c] = f;
                const double du = (y - ed.P[u]).norm(), dw = (y - ed.P[w]).norm();
                // Close to an end point: move that end point onto the crease instead.
                const bool was_dropped =
                    std::binary_search(dropped.begin(), dropped.end(), cand[c]);
                ok[c] = std::min(du, dw) < 0.3 * len || was_dropped ? (du < dw ? 2 : 3) : 1;
            }
            {
                // Snap end points onto the crease where no face around them would flip.
                std::vector<std::uint32_t> vstart(ed.P.size() + 1, 0), vfaces;
                for (const Face& t : ed.F)
                    for (Index v : t) ++vstart[v + 1];
                for (std::size_t v = 0; v < ed.P.size(); ++v) vstart[v + 1] += vstart[v];
                vfaces.resize(vstart.back());
                std::vector<std::uint32_t> fill(vstart.begin(), vstart.end() - 1);
                for (Index f = 0; f < ed.F.size(); ++f)
                    for (Index v : ed.F[f]) vfaces[fill[v]++] = f;
                for (std::size_t c = 0; c < cand.size(); ++c) {
                    if (ok[c] < 2) continue;
                    const Index u = static_cast<Index>(cand[c] >> 32),
                                w = static_cast<Index>(cand[c] & 0xffffffffu);
                    const Index e = ok[c] == 2 ? u : w;
                    ok[c] = 0;
                    if (ed.prio[e]) continue;
                    const Vec3 old = ed.P[e];
                    bool fine = true;
                    for (std::uint32_t q = vstart[e]; q < vstart[e + 1] && fine; ++q) {
                        const Face& t = ed.F[vfaces[q]];
                        const Vec3 n0 = (ed.P[t[1]] - ed.P[t[0]]).cross(ed.P[t[2]] - ed.P[t[0]]);
                        ed.P[e] = sp[c];
                        const Vec3 n1 = (ed.P[t[1]] - ed.P[t[0]]).cross(ed.P[t[2]] - ed.P[t[0]]);
                        ed.P[e] = old;
                        if (!(n1.dot(n0) > 0.3 * n0.norm() * n1.norm())) fine = false;
                    }
                    if (!fine) continue;
                    ed.P[e] = sp[c];
                    feat[e] = sf[c];
                    ed.prio[e] = 1;
                }
            }
            std::unordered_map<std::uint64_t, Index> split;
            split.reserve(cand.size() * 2);
            for (std::size_t c = 0; c < cand.size(); ++c) {
                if (ok[c] != 1) continue;
                split.emplace(cand[c], static_cast<Index>(ed.P.size()));
                ed.P.push_back(sp[c]);
                feat.push_back(sf[c]);
                ed.prio.push_back(1);
            }
            if (split.empty()) break;
            dropped.clear();
            // Drop splits that would fold a face (crease point beside the edge).
            for (const Face& t : ed.F) {
                const Vec3 n0 = (ed.P[t[1]] - ed.P[t[0]]).cross(ed.P[t[2]] - ed.P[t[0]]);
                for (int e = 0; e < 3; ++e) {
                    const Index u = t[e], w = t[(e + 1) % 3], o = t[(e + 2) % 3];
                    const std::uint64_t k = u < w ? ((static_cast<std::uint64_t>(u) << 32) | w)
                                                  : ((static_cast<std::uint64_t>(w) << 32) | u);
                    auto it = split.find(k);
                    if (it == split.end()) continue;
                    const Vec3& y = ed.P[it->second];
                    const Vec3 n1 = (y - ed.P[u]).cross(ed.P[o] - ed.P[u]);
                    const Vec3 n2 = (ed.P[w] - y).cross(ed.P[o] - y);
                    if (n1.dot(n0) <= 0.2 * n1.norm() * n0.norm() ||
                        n2.dot(n0) <= 0.2 * n2.norm() * n0.norm()) {
                        dropped.push_back(k);
                        split.erase(it);
                    }
                }
            }
            std::sort(dropped.begin(), dropped.end());
            auto mid = [&](Index u, Index w) -> Index {
                const std::uint64_t k = u < w ? ((static_cast<std::uint64_t>(u) << 32) | w)
                                              : ((static_cast<std::uint64_t>(w) << 32) | u);
                auto it = split.find(k);
                return it == split.end() ? kInvalid : it->second;
            };
            std::vector<Face> nfaces;
            nfaces.reserve(ed.F.size() + split.size() * 3);
            for (const Face& t : ed.F) {
                Index s[3];
                int cnt = 0;
                for (int e = 0; e < 3; ++e) {
                    s[e] = mid(t[e], t[(e + 1) % 3]);
                    cnt += s[e] != kInvalid;
                }
                if (cnt == 0) {
                    nfaces.push_back(t);
                } else if (cnt == 1) {
                    int e = s[0] != kInvalid ? 0 : (s[1] != kInvalid ? 1 : 2);
                    const Index v0 = t[e], v1 = t[(e + 1) % 3], v2 = t[(e + 2) % 3];
                    nfaces.push_back({v0, s[e], v2});
                    nfaces.push_back({s[e], v1, v2});
                } else if (cnt == 2) {
                    // Rotate so that the unsplit edge is (v2, v0).
                    int e = 0;
                    while (!(s[e] != kInvalid && s[(e + 1) % 3] != kInvalid)) ++e;
                    const Index v0 = t[e], v1 = t[(e + 1) % 3], v2 = t[(e + 2) % 3];
                    const Index s01 = s[e], s12 = s[(e + 1) % 3];
                    nfaces.push_back({s01, v1, s12});
                    if ((ed.P[v0] - ed.P[s12]).squaredNorm() <=
                        (ed.P[s01] - ed.P[v2]).squaredNorm()) {
                        nfaces.push_back({v0, s01, s12});
                        nfaces.push_back({v0, s12, v2});
                    } else {
                        nfaces.push_back({v0, s01, v2});
                        nfaces.push_back({s01, s12, v2});
                    }
                } else {
                    nfaces.push_back({t[0], s[0], s[2]});
                    nfaces.push_back({s[0], t[1], s[1]});
                    nfaces.push_back({s[2], s[1], t[2]});
                    nfaces.push_back({s[0], s[1], s[2]});
                }
            }
            ed.F.swap(nfaces);
        }
    }
    check_cancel(0.8, "surface: clean-up");
    stamp("surface: clean-up");

    // Clean-up: remove near-zero edges, then slivers (collapse short edges, flip long ones).
    ed.tag.assign(ed.P.size(), {kInvalid, kInvalid});
    if (type_ == SurfaceType::SAS || type_ == SurfaceType::VdW) set_tags(ed, feat);
    ed.build();
    stamp("editor adjacency");
    {
        const double tiny = 1e-4 * h_;
        // Faces with an edge shorter than `tiny`, found in parallel (there are few).
        std::vector<unsigned char> has_tiny(ed.F.size(), 0);
#pragma omp parallel for schedule(static) num_threads(threads_)
        for (std::size_t f = 0; f < ed.F.size(); ++f)
            for (int e = 0; e < 3; ++e)
                if ((ed.P[ed.F[f][e]] - ed.P[ed.F[f][(e + 1) % 3]]).norm() < tiny) has_tiny[f] = 1;
        for (Index f = 0; f < ed.F.size(); ++f) {
            if (!has_tiny[f] || !ed.alive_face(f)) continue;
            for (int e = 0; e < 3 && ed.alive_face(f); ++e) {
                const Index a = ed.F[f][e], b = ed.F[f][(e + 1) % 3];
                if ((ed.P[a] - ed.P[b]).norm() < tiny) {
                    if (ed.prio[a] <= ed.prio[b]) {
                        if (!ed.collapse(a, b, 0.0)) ed.collapse(b, a, 0.0);
                    } else if (!ed.collapse(b, a, 0.0)) {
                        ed.collapse(a, b, 0.0);
                    }
                }
            }
        }
    }
    auto improve = [&](int iterations) {
        const double target = 15.0 * kPi / 180.0;
        const double sin_target = std::sin(target);
        const double min_dot = std::cos(30.0 * kPi / 180.0);
        // Positions do not change here, so whether an edit of face f succeeds depends only
        // on the faces around f's corners; the editor marks them when it changes any (bits 1
        // and 2 of `dirty`: try again in the first, the second sweep). A face whose edits
        // failed, or that is not poor, is skipped until it is marked: the sweeps make the
        // same edits in the same order as full sweeps would, without retrying every poor
        // face in every iteration.
        // Faces of 30 degrees or more are skipped by both sweeps until an edit marks them;
        // found in parallel, so that the sequential sweeps visit the poor faces only.
        std::vector<unsigned char> dirty(ed.F.size(), 0);
#pragma omp parallel for schedule(static) num_threads(threads_)
        for (std::size_t f = 0; f < ed.F.size(); ++f)
            if (ed.alive_face(static_cast<Index>(f)) && ed.min_sine(static_cast<Index>(f)) < 0.5)
                dirty[f] = 3;
        ed.touched = &dirty;
        // Each sweep's decision for a face depends only on the face and its neighbourhood, so
        // the decisions are found in parallel first (plan) and the sequential sweep takes a
        // face's planned one unless an edit of this sweep touched the face (dirty 0xff; the
        // plan pass turns older 0xff into 3, the same bits): the same edits as a sequential
        // sweep, in the same order.
        // Dead faces leave both sweeps (kClear); the decide functions take live ones.
        constexpr signed char kClear = -2;
        auto judge = [&](Index f, auto&& decide) -> signed char {
            return ed.alive_face(f) ? decide(f) : kClear;
        };
        std::vector<signed char> plan(ed.F.size(), 0);
        // The first face from f on whose dirty byte has the bit (0xff has all), or the end:
        // after the first sweeps few faces are dirty, and whole words of clean ones are
        // skipped.
        auto next_dirty = [&](Index f, unsigned char bit) -> Index {
            const Index n = static_cast<Index>(dirty.size());
            const std::uint64_t mask = 0x0101010101010101ull * bit;
            while (f < n && (f & 7) != 0 && !(dirty[f] & bit)) ++f;
            if (f >= n || (dirty[f] & bit)) return f;
            for (; f + 8 <= n; f += 8) {
                std::uint64_t w;
                std::memcpy(&w, dirty.data() + f, 8);
                if (w & mask) break;
            }
            while (f < n && !(dirty[f] & bit)) ++f;
            return f;
        };
        auto make_plan = [&](unsigned char bit, auto&& decide) {
#pragma omp parallel for schedule(dynamic, 65536) num_threads(threads_)
            for (std::size_t f = 0; f < ed.F.size(); ++f) {
                if (dirty[f] == 0xff) dirty[f] = 3;
                if (dirty[f] & bit) plan[f] = judge(static_cast<Index>(f), decide);
            }
        };
        // (Faces that die in an edit are not always touched, hence judge() again.)
        auto decision = [&](Index f, auto&& decide) -> signed char {
            return dirty[f] == 0xff || !ed.alive_face(f) ? judge(f, decide) : plan[f];
        };
        // Sweep 1: faces of 30 degrees or more leave both sweeps (kClear), faces of 15 to 30
        // degrees only the first (kFlipOnly), poorer ones get an edit.
        constexpr signed char kFlipOnly = -1, kPoor = 0;
        auto decide_edit = [&](Index f) -> signed char {
            const double q = ed.min_sine(f);
            return q >= 0.5 ? kClear : q >= sin_target ? kFlipOnly : kPoor;
        };
        // Sweep 2: kClear, the first edge whose flip succeeds, or kNoFlip.
        constexpr signed char kNoFlip = -1;
        auto decide_flip = [&](Index f) -> signed char {
            if (ed.min_sine(f) >= 0.5) return kClear;  // 30 degrees
            for (int e = 0; e < 3; ++e) {
                const Index a = ed.F[f][e], b = ed.F[f][(e + 1) % 3];
                if (!(ed.prio[a] && ed.prio[b]) && ed.can_flip(f, e, min_dot))
                    return static_cast<signed char>(e);
            }
            return kNoFlip;
        };
        for (int iter = 0; iter < iterations; ++iter) {
            std::size_t changes = 0;
            make_plan(1, decide_edit);
            for (Index f = 0; f < ed.F.size(); f = next_dirty(f + 1, 1)) {
                if (!(dirty[f] & 1)) continue;
                const signed char d = decision(f, decide_edit);
                if (d == kClear) {
                    dirty[f] = 0;
                    continue;
                }
                if (d == kFlipOnly) {
                    // Not poor enough for this sweep until its corners change; the flip
                    // sweep below still tries it.
                    dirty[f] &= 2;
                    continue;
                }
                dirty[f] &= 2;  // marked again when an edit changes its neighbourhood
                const Face t = ed.F[f];
                double l[3];
                for (int e = 0; e < 3; ++e) l[e] = (ed.P[t[e]] - ed.P[t[(e + 1) % 3]]).norm();
                int es = 0, el = 0;
                for (int e = 1; e < 3; ++e) {
                    if (l[e] < l[es]) es = e;
                    if (l[e] > l[el]) el = e;
                }
                const int emid = 3 - es - el;
                bool done_one = false;
                if (l[es] < 0.6 * l[emid]) {
                    const Index a = t[es], b = t[(es + 1) % 3];
                    const double after = 0.3 * target;
                    if (ed.prio[a] <= ed.prio[b]) done_one = ed.collapse(a, b, after);
                    if (!done_one && ed.prio[b] <= ed.prio[a]) done_one = ed.collapse(b, a, after);
                }
                if (!done_one) {
                    const Index a = t[el], b = t[(el + 1) % 3];
                    if (!(ed.prio[a] && ed.prio[b])) done_one = ed.flip(f, el, min_dot);
                }
                if (!done_one) {
                    // A cap whose long edge cannot flip (a crease edge): collapse the apex
                    // into the nearer end of the long edge.
                    const Index a = t[el], b = t[(el + 1) % 3], c = t[(el + 2) % 3];
                    const Index near_end =
                        (ed.P[c] - ed.P[a]).norm() < (ed.P[c] - ed.P[b]).norm() ? a : b;
                    if (ed.prio[c] <= ed.prio[near_end])
                        done_one = ed.collapse(c, near_end, 0.3 * target);
                }
                changes += done_one;
            }
            // Flips that raise the minimum angle of poor triangles.
            make_plan(2, decide_flip);
            for (Index f = 0; f < ed.F.size(); f = next_dirty(f + 1, 2)) {
                if (!(dirty[f] & 2)) continue;
                const signed char d = decision(f, decide_flip);
                if (d == kClear) {
                    dirty[f] = 0;
                    continue;
                }
                dirty[f] &= 1;
                // The planned edge flips (the earlier ones fail, their neighbourhood being
                // unchanged); the later ones are tried should it not.
                for (int e = std::max<int>(d, 0); d != kNoFlip && e < 3; ++e) {
                    const Index a = ed.F[f][e], b = ed.F[f][(e + 1) % 3];
                    if (ed.prio[a] && ed.prio[b]) continue;
                    if (ed.flip(f, e, min_dot)) {
                        ++changes;
                        break;
                    }
                }
            }
            if (changes == 0) break;
        }
        ed.touched = nullptr;
    };
    stamp("tiny edges");
    if (o_.cleanup) improve(8);
    stamp("collapses and flips");
    // Drops dead faces and unused vertices, and keeps the features with their vertices.
    auto compact = [&]() {
        std::vector<Index> keep;
        ed.compact(keep);
        for (std::size_t v = 0; v < keep.size(); ++v)  // in place: keep[v] <= v
            if (keep[v] != kInvalid) feat[keep[v]] = feat[v];
        feat.resize(ed.P.size());
    };
    compact();
    stamp("compact");
    if (o_.cleanup) {
        stamp("before relax");
        // Relaxation (the costliest clean-up step) only where collapses and flips left more
        // than 0.5 % of the triangles under 10 degrees.
        std::size_t poor = 0;
        const double sin10 = std::sin(10.0 * kPi / 180.0);
#pragma omp parallel for schedule(static) num_threads(threads_) reduction(+ : poor)
        for (std::size_t f = 0; f < ed.F.size(); ++f) {
            const Face& t = ed.F[f];
            poor += detail::triangle_min_sine(ed.P[t[0]], ed.P[t[1]], ed.P[t[2]]) < sin10;
        }
        if (debug)
            std::fprintf(stderr, "surface: before relaxation %.3f %% under 10 degrees\n",
                         100.0 * static_cast<double>(poor) / static_cast<double>(ed.F.size()));
        if (static_cast<double>(poor) > 0.007 * static_cast<double>(ed.F.size())) {
            max_err = std::max(max_err, relax(ed, feat, 2));
            stamp("relax");
            improve(6);
            compact();
        }
    }
    // Safety net: faces of (numerically) zero area are collapsed or flipped away. They are
    // found in parallel (there are usually none), then mended in order.
    const double tiny_area2 = 1e-24 * h_ * h_ * h_ * h_;
    auto zero_area = [&](Index f) {
        const Face& t = ed.F[f];
        return (ed.P[t[1]] - ed.P[t[0]]).cross(ed.P[t[2]] - ed.P[t[0]]).squaredNorm() <= tiny_area2;
    };
    for (int round = 0; round < 4; ++round) {
        std::size_t bad = 0;
        std::vector<std::vector<Index>> found(static_cast<std::size_t>(threads_));
#pragma omp parallel num_threads(threads_)
        {
            std::vector<Index>& mine = found[static_cast<std::size_t>(omp_get_thread_num())];
#pragma omp for schedule(static)
            for (Index f = 0; f < ed.F.size(); ++f)
                if (ed.alive_face(f) && zero_area(f)) mine.push_back(f);
        }
        for (const std::vector<Index>& part : found)  // thread order: increasing faces
            for (Index f : part) {
                if (!ed.alive_face(f) || !zero_area(f)) continue;  // mended by an earlier edit
                const Face t = ed.F[f];
                ++bad;
                double l[3];
                for (int e = 0; e < 3; ++e) l[e] = (ed.P[t[e]] - ed.P[t[(e + 1) % 3]]).norm();
                const int es = static_cast<int>(std::min_element(l, l + 3) - l);
                const int el = static_cast<int>(std::max_element(l, l + 3) - l);
                const Index a = t[es], b = t[(es + 1) % 3];
                if (ed.collapse(a, b, 0.0) || ed.collapse(b, a, 0.0)) continue;
                ed.flip(f, el, -1.0);
            }
        if (bad == 0) break;
        compact();
    }
    if (debug) {
        std::size_t bad = 0, all = 0, nsph = 0, ncirc = 0, ncorner = 0, nnone = 0;
        for (const Face& t : ed.F)
            for (int e = 0; e < 3; ++e) {
                ++all;
                if (!ed.compatible(t[e], t[(e + 1) % 3])) ++bad;
            }
        for (const Feature& f : feat) {
            if (f.kind == Feature::Sphere)
                ++nsph;
            else if (f.kind == Feature::Circle)
                ++ncirc;
            else if (f.kind == Feature::Corner)
                ++ncorner;
            else
                ++nnone;
        }
        std::fprintf(stderr,
                     "surface: crossing half-edges %zu of %zu; vertices sphere %zu circle %zu "
                     "corner %zu none %zu\n",
                     bad, all, nsph, ncirc, ncorner, nnone);
    }
    check_cancel(0.9, "surface: components");
    stamp("surface: components");

    // Components (union-find over faces, in parallel), cavities.
    const std::size_t nv2 = ed.P.size();
    std::vector<Index> comp_of(nv2), comp_first;  // component of each vertex; first vertex
    std::vector<SurfaceComponent> comps;
    {
        detail::UnionFind sets(nv2);
#pragma omp parallel for schedule(static) num_threads(threads_)
        for (std::size_t f = 0; f < ed.F.size(); ++f) {
            sets.unite_concurrent(ed.F[f][0], ed.F[f][1]);
            sets.unite_concurrent(ed.F[f][0], ed.F[f][2]);
        }
#pragma omp parallel for schedule(static) num_threads(threads_)
        for (std::size_t v = 0; v < nv2; ++v)
            comp_of[v] = sets.find_concurrent(static_cast<Index>(v));
        // A set's representative is its smallest vertex: components in order of their first
        // vertex.
        for (std::size_t v = 0; v < nv2; ++v) {
            if (comp_of[v] == v) {
                comp_of[v] = static_cast<Index>(comps.size());
                comps.emplace_back();
                comp_first.push_back(static_cast<Index>(v));
            } else {
                comp_of[v] = comp_of[comp_of[v]];
            }
            comps[comp_of[v]].vertices++;
        }
    }
    std::vector<AngleBins> comp_bins;
    // One ray per component (from its first vertex), for the enclosed ones (mark_enclosed()).
    std::vector<Vec3> ray_origins;
    for (Index v : comp_first) ray_origins.push_back(ed.P[v]);
    const detail::RayParity rays(comps.size() > 1 ? ray_origins : std::vector<Vec3>{}, h_);
    std::vector<std::uint32_t> ray_hits;
    std::vector<char> ray_doubt;
    add_face_sums(ed, comp_of, rays, comps, comp_bins, ray_hits, ray_doubt, threads_);
    std::size_t dropped = 0;
    std::vector<char> keep_comp(comps.size(), 1);
    // Inner walls have negative volume; components flatter than 1/1000 of the spacing (tiny
    // voids between spheres, flattened by the projection) count as cavities too, and so do
    // those inside the others (mark_enclosed()).
    for (SurfaceComponent& c : comps) c.cavity = c.volume < 1e-3 * h_ * c.area;
    if (comps.size() > 1) detail::mark_enclosed(ray_hits, ray_doubt, comps);
    for (std::size_t c = 0; c < comps.size(); ++c) {
        comps[c].euler = static_cast<long long>(comps[c].vertices) -
                         static_cast<long long>(comps[c].faces) * 3 / 2 +
                         static_cast<long long>(comps[c].faces);
        if (comps[c].cavity && !o_.cavities) {
            keep_comp[c] = 0;
            ++dropped;
        }
    }

    // Output mesh: the kept vertices (copied in parallel) and faces, in their order.
    Mesh mesh;
    std::vector<Index> out_index(nv2, kInvalid);
    Index nout = 0;
    for (std::size_t v = 0; v < nv2; ++v)
        if (keep_comp[comp_of[v]]) out_index[v] = nout++;
    mesh.resize_vertices(nout);
#pragma omp parallel for schedule(static) num_threads(threads_)
    for (std::size_t v = 0; v < nv2; ++v)
        if (out_index[v] != kInvalid) mesh.set_position(out_index[v], ed.P[v]);
    {
        // Faces: the editor's array, taken over and compacted in place (the kept faces in
        // order, renumbered; no copy of the largest array).
        std::vector<Face>& out_faces = mesh.faces();
        out_faces = std::move(ed.F);
        std::size_t m = 0;
        for (const Face t : out_faces)
            if (out_index[t[0]] != kInvalid)
                out_faces[m++] = {out_index[t[0]], out_index[t[1]], out_index[t[2]]};
        out_faces.resize(m);
    }

    stamp("output");
    // Labels of the nearest atom.
    {
        // Add all three first: add_attribute may move the attributes already there.
        mesh.add_attribute("atom_serial", 1, ScalarType::Int32);
        mesh.add_attribute("residue_number", 1, ScalarType::Int32);
        mesh.add_attribute("chain_index", 1, ScalarType::Int32);
        Attribute& serial = mesh.attribute("atom_serial");
        Attribute& resnum = mesh.attribute("residue_number");
        Attribute& chain = mesh.attribute("chain_index");
        CellList atoms;
        double ramax = 0.0;
        std::vector<double> rl(na);
        for (std::size_t i = 0; i < na; ++i) {
            rl[i] = s_.atoms[i].radius + (type_ == SurfaceType::SAS ? p_ : 0.0);
            ramax = std::max(ramax, rl[i]);
        }
        // Cells of 3 r_max: fewer cells per query (measured on the ribosome against 1, 1.5,
        // 2, 2.5, 4, 5 and 6 r_max: 0.52 s against 0.53 to 0.90 s).
        atoms.build(centres, std::max(3.0 * ramax, 1.0));
        const std::vector<std::array<double, 4>> packed = atoms.packed(centres, rl);
        const double base =
            ramax + p_ + 2.0 * h_ + (type_ == SurfaceType::Gaussian ? gcutmax_ : 0.0);
        // Per atom h, the atoms k whose surfaces come within 2 kTouch of its own
        // (|c_k - c_h| <= r_h + r_k + 2 kTouch, and a margin for rounding). A vertex x at
        // d0 = |x - c_h| - r_h <= kTouch from the surface of its hint atom h has its nearest
        // atom among h and these: any other atom k has |x - c_k| >= |c_k - c_h| - |x - c_h| >
        // d0 + r_k. Vertices on the contact patch of the previous vertex's atom (d0 = 0; 37 %
        // of one thread's half of the ribosome's) then look at a few atoms instead of a cell
        // query.
        constexpr double kTouch = 0.05;
        std::vector<std::uint32_t> touch_start;
        detail::FillVector<std::uint32_t> touch;
        detail::build_rows_in_runs(
            na,
            [&](std::size_t i, std::vector<std::uint32_t>& list) {
                const double reach = rl[i] + 2.0 * kTouch + 1e-6;
                atoms.query_slots(centres[i], reach + ramax, [&](std::size_t slot) {
                    const std::array<double, 4>& a = packed[slot];
                    const double dx = centres[i].x() - a[0], dy = centres[i].y() - a[1],
                                 dz = centres[i].z() - a[2], r = reach + a[3];
                    const std::uint32_t k = atoms.item(slot);
                    if (k != i && dx * dx + dy * dy + dz * dz <= r * r) list.push_back(k);
                });
            },
            touch_start, touch, threads_);
        // Each thread takes one run of vertices (static schedule), neighbours in space: the
        // previous vertex's atom is a hint.
#pragma omp parallel num_threads(threads_)
        {
            std::uint32_t hint = kInvalid;
#pragma omp for schedule(static)
            for (Index v = 0; v < nout; ++v) {
                const Vec3 x = mesh.position(v);
                double best = 1e300;
                std::uint32_t bi = 0;
                auto visit = [&](std::size_t slot) {
                    const std::array<double, 4>& a = packed[slot];
                    const double dx = x.x() - a[0], dy = x.y() - a[1], dz = x.z() - a[2];
                    const double d2 = dx * dx + dy * dy + dz * dz, reach = best + a[3];
                    // Farther than the best by more than rounding (ties are kept as before).
                    if (reach > 0.0 && d2 > reach * reach * (1.0 + 1e-9)) return;
                    const double d = std::sqrt(d2) - a[3];
                    const std::uint32_t i = atoms.item(slot);
                    if (d < best || (d == best && i < bi)) {
                        best = d;
                        bi = i;
                    }
                };
                // An atom nearer than the hint's distance d0 by |x - c| - r has its centre within
                // d0 + ramax of x: one query finds the nearest of all. The small margin covers
                // the rounding of the cell test.
                const double d0 = hint == kInvalid ? 1e300 : (x - centres[hint]).norm() - rl[hint];
                if (d0 <= kTouch) {
                    best = d0;  // as below: the hint and its list hold the nearest atom
                    bi = hint;
                    auto look = [&](std::uint32_t k) {
                        const double dx = x.x() - centres[k].x(), dy = x.y() - centres[k].y(),
                                     dz = x.z() - centres[k].z();
                        const double d = std::sqrt(dx * dx + dy * dy + dz * dz) - rl[k];
                        if (d < best || (d == best && k < bi)) {
                            best = d;
                            bi = k;
                        }
                    };
                    look(hint);
                    for (std::uint32_t s = touch_start[hint]; s < touch_start[hint + 1]; ++s)
                        look(touch[s]);
                } else if (d0 <= p_ + 2.0 * h_) {
                    best = d0;  // the hint is among the atoms visited: the same minimum
                    bi = hint;
                    atoms.query_slots(x, std::max(d0, 0.0) + ramax + 1e-6, visit);
                } else {
                    // The nearest atom among those within rad is the nearest of all once that
                    // distance is at most rad - ramax (the others are further). Most vertices lie
                    // on a contact patch (distance about 0): a small first query.
                    for (double rad = ramax + 0.5 * p_ + h_;; rad = std::max(2.0 * rad, base)) {
                        atoms.query_slots(x, rad, visit);
                        if (best <= rad - ramax || rad > 1e7) break;
                        best = 1e300;
                    }
                }
                hint = bi;
                const Atom& a = s_.atoms[bi];
                serial.data[v] = a.serial;
                resnum.data[v] = a.residue_number;
                chain.data[v] = static_cast<double>(a.chain);
            }
        }
    }

    stamp("labels");
    if (report) {
        SurfaceReport r;
        r.spacing = h_;
        r.cavities_dropped = dropped;
        r.max_surface_error = max_err;
        r.blocks = blocks.size();
        r.doubled_edges_split = doubled_split;
        for (std::size_t c = 0; c < comps.size(); ++c)
            if (keep_comp[c]) {
                r.components.push_back(comps[c]);
                r.area += comps[c].area;
                r.volume += comps[c].volume;
            }
        std::stable_sort(r.components.begin(), r.components.end(),
                         [](const SurfaceComponent& a, const SurfaceComponent& b) {
                             if (a.cavity != b.cavity) return !a.cavity;
                             return a.area > b.area;
                         });
        for (std::size_t c = 0; c < comps.size(); ++c)
            if (keep_comp[c])
                for (std::size_t b = 0; b < 6; ++b) r.min_angle_histogram[b] += comp_bins[c][b];
        r.seconds_field = tf1 - tf0;
        r.seconds_total = now() - t0;
        *report = std::move(r);
    }
    stamp("report");
    if (mesh.num_vertices() == 0)
        log_message(o_.log, LogLevel::Warning,
                    detail::concat(
                        where(),
                        ": the mesh is empty (no grid point inside the surface at "
                        "spacing ",
                        h_, " A", dropped ? ", or every component dropped as a cavity" : "",
                        type_ == SurfaceType::Gaussian ? "; the Gaussian level may exceed the sum"
                                                       : "; atoms too small for the spacing?",
                        ")"));
    check_cancel(1.0, "surface: done");
    return mesh;
}

}  // namespace

Mesh surface(const Structure& structure, const SurfaceOptions& options, SurfaceReport* report) {
    Surfacer s(structure, options);
    Mesh mesh = s.run(report);
    // The promise of the pipeline: a closed 2-manifold, or an error (never a broken mesh).
    ValidateOptions vo;
    vo.require_closed = true;
    vo.threads = options.threads;
    const double tv = now();
    try {
        validate(mesh, vo);
        if (std::getenv("MOLMRA_SURFACE_DEBUG"))
            std::fprintf(stderr, "surface: validation            %.3f s\n", now() - tv);
    } catch (const MeshError& e) {
        fail<MeshError>(s.where(), ": the mesh is not a closed 2-manifold (", e.what(),
                        "); please report this structure");
    }
    return mesh;
}

}  // namespace molmra
