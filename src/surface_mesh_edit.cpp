// Edge collapse / flip on a closed oriented manifold for the surface clean-up.
#include "surface_mesh_edit.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

#include "csr.hpp"

namespace molmra::detail {

void MeshEditor::build() {
    fdead_.assign(F.size(), 0);
    vdead_.assign(P.size(), 0);
    if (prio.size() != P.size()) prio.assign(P.size(), 0);
    if (tag.size() != P.size()) tag.assign(P.size(), {kInvalid, kInvalid});
    vf_.build(F, P.size(), 2, threads);  // room for a few edits
    built_ = true;
}

double MeshEditor::min_sine(Index f) const {
    return triangle_min_sine(P[F[f][0]], P[F[f][1]], P[F[f][2]]);
}

bool MeshEditor::has_edge(Index a, Index b) const {
    for (Index f : vf_[a]) {
        const Face& t = F[f];
        if (t[0] == b || t[1] == b || t[2] == b) return true;
    }
    return false;
}

Index MeshEditor::other_face(Index f, Index u, Index v) const {
    for (Index g : vf_[u]) {
        if (g == f) continue;
        const Face& t = F[g];
        if (t[0] == v || t[1] == v || t[2] == v) return g;
    }
    return kInvalid;
}

void FaceLists::build(const std::vector<Face>& faces, std::size_t nv, std::uint32_t spare,
                      int threads) {
    // Room for the lists that edits move to the end (reserve()): the pool is not copied to a
    // fresh block of twice its size at the first move (pages of the room are touched only
    // when used).
    const std::size_t total = 3 * faces.size() + spare * nv;
    pool_.clear();
    pool_.reserve(total + total / 4);
    std::vector<std::uint32_t> start;
    build_rows(
        nv,
        [&](auto&& emit) {
            for (Index f = 0; f < faces.size(); ++f)
                for (Index v : faces[f]) emit(v, f);
        },
        start, pool_, threads, spare);
    n_.resize(nv);
    off_.resize(nv);
    cap_.resize(nv);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::size_t v = 0; v < nv; ++v) {
        off_[v] = start[v];
        cap_[v] = start[v + 1] - start[v];
        n_[v] = cap_[v] - spare;
    }
}

void FaceLists::reserve(Index v, std::uint32_t n) {
    if (n <= cap_[v]) return;
    const std::size_t at = pool_.size();
    pool_.resize(at + n);
    std::copy(pool_.begin() + static_cast<std::ptrdiff_t>(off_[v]),
              pool_.begin() + static_cast<std::ptrdiff_t>(off_[v] + n_[v]),
              pool_.begin() + static_cast<std::ptrdiff_t>(at));
    off_[v] = at;
    cap_[v] = n;
}

void FaceLists::remove(Index v, Index f) {
    Index* b = pool_.data() + off_[v];
    Index* e = b + n_[v];
    Index* it = std::find(b, e, f);
    if (it != e) {
        *it = *(e - 1);
        --n_[v];
    }
}

void MeshEditor::remove_from(Index v, Index f) {
    vf_.remove(v, f);
}

bool MeshEditor::collapse(Index a, Index b, double min_angle_after) {
    ensure_built();
    if (vdead_[a] || vdead_[b] || a == b) return false;
    const double min_sine_after = min_angle_after > 0.0 ? std::sin(min_angle_after) : 0.0;
    Index shared[2];
    int ns = 0;
    for (Index f : vf_[a]) {
        const Face& t = F[f];
        if (t[0] == b || t[1] == b || t[2] == b) {
            if (ns == 2) return false;
            shared[ns++] = f;
        }
    }
    if (ns != 2) return false;
    if (vf_[a].size() <= 3 && vf_[b].size() <= 3) return false;
    auto third = [&](Index f) {
        const Face& t = F[f];
        for (Index v : t)
            if (v != a && v != b) return v;
        return kInvalid;
    };
    const Index o1 = third(shared[0]), o2 = third(shared[1]);
    if (o1 == o2) return false;
    // Link condition: the common neighbours of a and b are exactly o1 and o2.
    std::vector<Index> na;
    na.reserve(vf_[a].size() * 2);
    for (Index f : vf_[a])
        for (Index v : F[f])
            if (v != a) na.push_back(v);
    std::sort(na.begin(), na.end());
    na.erase(std::unique(na.begin(), na.end()), na.end());
    for (Index f : vf_[b])
        for (Index v : F[f]) {
            if (v == b || v == o1 || v == o2) continue;
            if (std::binary_search(na.begin(), na.end(), v)) return false;
        }
    // Geometry: faces of a that survive must not flip or become too thin.
    for (Index f : vf_[a]) {
        if (f == shared[0] || f == shared[1]) continue;
        Face t = F[f];
        for (Index v : t)
            if (v != a && !compatible(b, v)) return false;
        const Vec3 n0 = normal(t[0], t[1], t[2]);
        for (Index& v : t)
            if (v == a) v = b;
        const Vec3 n1 = normal(t[0], t[1], t[2]);
        const double l0 = n0.norm(), l1 = n1.norm();
        // A face of zero area may stay so (coincident vertices, e.g. several projected onto
        // one corner, are merged one collapse at a time); no other face may become one.
        if (l1 <= 0.0) {
            if (l0 > 0.0) return false;
            continue;
        }
        if (l0 > 0.0 && n0.dot(n1) < 0.5 * l0 * l1) return false;
        if (triangle_min_sine(P[t[0]], P[t[1]], P[t[2]]) < min_sine_after) return false;
    }
    // Apply.
    for (int s = 0; s < 2; ++s) {
        fdead_[shared[s]] = 1;
        for (Index v : F[shared[s]])
            if (v != a) remove_from(v, shared[s]);
    }
    // Room first: b's list must not move while a's is read.
    vf_.reserve(b, vf_.size(b) + vf_.size(a));
    for (Index f : vf_[a]) {
        if (f == shared[0] || f == shared[1]) continue;
        for (Index& v : F[f])
            if (v == a) v = b;
        vf_.push_back(b, f);
    }
    if (touched)
        for (Index f : vf_[a])
            if (f != shared[0] && f != shared[1]) touch_around(f);
    vf_.clear(a);
    vdead_[a] = 1;
    prio[b] = std::max(prio[a], prio[b]);
    return true;
}

bool MeshEditor::flip_target(Index f, int edge, double min_dot, Index& g, Index& z) const {
    if (fdead_[f]) return false;
    const Index u = F[f][edge], v = F[f][(edge + 1) % 3], w = F[f][(edge + 2) % 3];
    g = other_face(f, u, v);
    if (g == kInvalid) return false;
    z = kInvalid;
    for (Index q : F[g])
        if (q != u && q != v) z = q;
    if (z == kInvalid || z == w) return false;
    // The conditions, the most selective first (few flips raise the minimum angle).
    const double old_q = std::min(min_sine(f), min_sine(g));
    const double new_q =
        std::min(triangle_min_sine(P[u], P[z], P[w]), triangle_min_sine(P[z], P[v], P[w]));
    if (!(new_q > old_q * 1.0001)) return false;
    if (vf_[u].size() <= 3 || vf_[v].size() <= 3) return false;
    if (has_edge(w, z) || !compatible(w, z)) return false;
    const Vec3 nf = normal(u, v, w), ng = normal(v, u, z);
    const Vec3 n1 = normal(u, z, w), n2 = normal(z, v, w);
    const double l1 = n1.norm(), l2 = n2.norm();
    if (l1 <= 0.0 || l2 <= 0.0) return false;
    const Vec3 avg = nf.normalized() + ng.normalized();
    if (n1.dot(avg) <= 0.0 || n2.dot(avg) <= 0.0) return false;
    const double old_dot = nf.normalized().dot(ng.normalized());
    return n1.dot(n2) / (l1 * l2) >= std::min(old_dot, min_dot);
}

bool MeshEditor::can_flip(Index f, int edge, double min_dot) const {
    Index g = kInvalid, z = kInvalid;
    return built_ && flip_target(f, edge, min_dot, g, z);
}

bool MeshEditor::flip(Index f, int edge, double min_dot) {
    ensure_built();
    Index g = kInvalid, z = kInvalid;
    if (!flip_target(f, edge, min_dot, g, z)) return false;
    const Index u = F[f][edge], v = F[f][(edge + 1) % 3], w = F[f][(edge + 2) % 3];
    F[f] = {u, z, w};
    F[g] = {z, v, w};

    remove_from(u, g);
    remove_from(v, f);
    vf_.push_back(w, g);
    vf_.push_back(z, f);
    if (touched) {
        touch_around(f);
        touch_around(g);
    }
    return true;
}

std::size_t MeshEditor::num_alive_faces() const {
    return static_cast<std::size_t>(std::count(fdead_.begin(), fdead_.end(), 0));
}

void MeshEditor::compact(std::vector<Index>& keep) {
    // In place and in order (no new arrays): the vertices of the live faces move to the
    // front (keep[v] <= v), then the live faces, renumbered.
    constexpr Index kUsed = 0;
    keep.assign(P.size(), kInvalid);
    for (std::size_t f = 0; f < F.size(); ++f)
        if (!fdead_[f])
            for (Index v : F[f]) keep[v] = kUsed;
    Index n = 0;
    for (Index v = 0; v < P.size(); ++v)
        if (keep[v] == kUsed) {
            keep[v] = n;
            P[n] = P[v];
            prio[n] = prio[v];
            tag[n] = tag[v];
            ++n;
        }
    P.resize(n);
    prio.resize(n);
    tag.resize(n);
    std::size_t m = 0;
    for (std::size_t f = 0; f < F.size(); ++f)
        if (!fdead_[f]) {
            const Face t = F[f];
            F[m++] = {keep[t[0]], keep[t[1]], keep[t[2]]};
        }
    F.resize(m);
    fdead_.assign(F.size(), 0);
    vdead_.assign(P.size(), 0);
    vf_.release();
    built_ = false;
}

RayParity::RayParity(const std::vector<Vec3>& origins, double scale)
    : d_(Vec3(0.5773, 0.5779, 0.5770).normalized()),
      e1_(d_.cross(Vec3(0.0, 0.0, 1.0)).normalized()),
      e2_(d_.cross(e1_)),
      cell_(std::max(2.0 * scale, 1e-6)) {
    o_.resize(origins.size());
    for (std::size_t r = 0; r < origins.size(); ++r) {
        o_[r] = {origins[r].dot(e1_), origins[r].dot(e2_), origins[r].dot(d_)};
        for (std::size_t a = 0; a < 2; ++a) {
            lo_[a] = std::min(lo_[a], o_[r][a]);
            hi_[a] = std::max(hi_[a], o_[r][a]);
        }
    }
    if (o_.empty()) return;
    while ((hi_[0] - lo_[0]) / cell_ * (hi_[1] - lo_[1]) / cell_ > 4e6) cell_ *= 2.0;
    nu_ = static_cast<std::int64_t>((hi_[0] - lo_[0]) / cell_) + 1;
    nv_ = static_cast<std::int64_t>((hi_[1] - lo_[1]) / cell_) + 1;
    build_rows(
        static_cast<std::size_t>(nu_ * nv_),
        [&](auto&& emit) {
            for (std::size_t r = 0; r < o_.size(); ++r)
                emit(static_cast<std::size_t>(cell_of(o_[r][0], 0) + nu_ * cell_of(o_[r][1], 1)),
                     static_cast<std::uint32_t>(r));
        },
        start_, ray_);
}

void RayParity::face(const Vec3& pa, const Vec3& pb, const Vec3& pc, std::uint32_t skip,
                     std::uint32_t* hits, char* doubt) const {
    if (o_.empty()) return;
    // Across the ray direction first; the depths only for a hit.
    const double a[2] = {pa.dot(e1_), pa.dot(e2_)}, b[2] = {pb.dot(e1_), pb.dot(e2_)},
                 c[2] = {pc.dot(e1_), pc.dot(e2_)};
    const double ulo = std::min({a[0], b[0], c[0]}), uhi = std::max({a[0], b[0], c[0]});
    const double vlo = std::min({a[1], b[1], c[1]}), vhi = std::max({a[1], b[1], c[1]});
    const std::int64_t iu0 = std::max<std::int64_t>(cell_of(ulo, 0), 0),
                       iu1 = std::min<std::int64_t>(cell_of(uhi, 0), nu_ - 1),
                       iv0 = std::max<std::int64_t>(cell_of(vlo, 1), 0),
                       iv1 = std::min<std::int64_t>(cell_of(vhi, 1), nv_ - 1);
    for (std::int64_t iv = iv0; iv <= iv1; ++iv)
        for (std::int64_t iu = iu0; iu <= iu1; ++iu) {
            const std::size_t g = static_cast<std::size_t>(iu + nu_ * iv);
            for (std::uint32_t q = start_[g]; q < start_[g + 1]; ++q) {
                const std::uint32_t r = ray_[q];
                if (r == skip) continue;
                const double u = o_[r][0], v = o_[r][1];
                if (u < ulo || u > uhi || v < vlo || v > vhi) continue;
                // Signed areas of (origin, edge) across the ray.
                const double w0 = (b[0] - u) * (c[1] - v) - (b[1] - v) * (c[0] - u);
                const double w1 = (c[0] - u) * (a[1] - v) - (c[1] - v) * (a[0] - u);
                const double w2 = (a[0] - u) * (b[1] - v) - (a[1] - v) * (b[0] - u);
                const double sum = w0 + w1 + w2;
                const double eps = 1e-12 * (std::abs(w0) + std::abs(w1) + std::abs(w2));
                const bool inside =
                    (w0 > eps && w1 > eps && w2 > eps) || (w0 < -eps && w1 < -eps && w2 < -eps);
                const bool near_edge =
                    !inside && std::min({std::abs(w0), std::abs(w1), std::abs(w2)}) <= eps &&
                    ((w0 >= -eps && w1 >= -eps && w2 >= -eps) ||
                     (w0 <= eps && w1 <= eps && w2 <= eps));
                if (!inside && !near_edge) continue;
                if (!(std::abs(sum) > 0.0)) {
                    doubt[r] = 1;
                    continue;
                }
                const double depth = (w0 * pa.dot(d_) + w1 * pb.dot(d_) + w2 * pc.dot(d_)) / sum;
                if (depth <= o_[r][2]) continue;  // behind the origin
                if (near_edge)
                    doubt[r] = 1;
                else
                    ++hits[r];
            }
        }
}

void mark_enclosed(const std::vector<std::uint32_t>& hits, const std::vector<char>& doubt,
                   std::vector<SurfaceComponent>& comps) {
    std::size_t largest = 0;
    for (std::size_t c = 1; c < comps.size(); ++c)
        if (comps[c].area > comps[largest].area) largest = c;
    for (std::size_t c = 0; c < comps.size(); ++c)
        if (c != largest && !comps[c].cavity && !doubt[c] && hits[c] % 2 == 1)
            comps[c].cavity = true;
}

}  // namespace molmra::detail
