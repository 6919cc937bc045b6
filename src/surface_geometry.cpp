// Exact geometry of a union of balls: neighbour lists, exposed arcs of the intersection
// circles, nearest boundary point. See docs/surfaces.md.
#include "surface_geometry.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>

#include "csr.hpp"
#include "threads.hpp"

namespace molmra::detail {

namespace {
// Arcs of the intersection circles are kept in pseudo-angles: a monotone stand-in for
// atan2(y, x) in [0, 4), one unit per quarter turn. The bookkeeping of covered and exposed
// arcs only compares and adds angles, so the set-up needs no trigonometry.
constexpr double kTurn = 4.0;
// Sorted, merged covering intervals of a circle (pseudo-angles, ends up to two turns): the
// last one is extended by the first ones that wrap round into it. Returns the index of the
// first interval not absorbed; the circle is covered whole if the last one then spans a turn.
std::size_t wrap_cover(std::vector<std::pair<double, double>>& merged) {
    std::size_t f = 0;
    const std::size_t last = merged.size() - 1;
    while (f < last && merged[f].first + kTurn <= merged.back().second) {
        merged.back().second = std::max(merged.back().second, merged[f].second + kTurn);
        ++f;
    }
    return f;
}
bool covers_turn(const std::pair<double, double>& interval) {
    return interval.second - interval.first >= kTurn;
}
// The 64 sectors of a turn (16 per pseudo-angle unit, taken modulo a turn) that lie wholly in
// the interval [a, b] (0 <= a <= b), as a bit mask. A full union of such masks proves that
// the union of the intervals covers the turn (each sector lies in one of them), with no sort.
std::uint64_t sector_mask(double a, double b) {
    constexpr double kPerUnit = 64.0 / kTurn;  // a power of two: the products are exact
    const double s0 = std::ceil(a * kPerUnit), s1 = std::floor(b * kPerUnit);
    if (s1 - s0 >= 64.0) return ~std::uint64_t{0};
    if (s1 <= s0) return 0;
    const int count = static_cast<int>(s1 - s0);
    return std::rotl((std::uint64_t{1} << count) - 1, static_cast<int>(s0) & 63);
}
double pseudo_angle(double x, double y) {
    if (y >= 0.0) return x >= 0.0 ? y / (x + y) : 1.0 - x / (y - x);
    return x < 0.0 ? 2.0 + y / (x + y) : 3.0 + x / (x - y);
}
// The unit direction of a pseudo-angle (any real: taken modulo a turn).
void pseudo_direction(double p, double& x, double& y) {
    p = std::fmod(p, kTurn);
    if (p < 0.0) p += kTurn;
    const int q = std::min(3, static_cast<int>(p));
    const double t = p - q;
    switch (q) {
        case 0:
            x = 1.0 - t, y = t;
            break;
        case 1:
            x = -t, y = 1.0 - t;
            break;
        case 2:
            x = t - 1.0, y = -t;
            break;
        default:
            x = t, y = t - 1.0;
            break;
    }
    const double inv = 1.0 / std::sqrt(x * x + y * y);
    x *= inv;
    y *= inv;
}
}  // namespace

void CellList::build(const std::vector<Vec3>& points, double cell) {
    Vec3 lo = Vec3::Constant(0.0), hi = Vec3::Constant(0.0);
    if (!points.empty()) {
        lo = hi = points[0];
        for (const Vec3& p : points) {
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
        }
    }
    cell_ = cell > 0 ? cell : 1.0;
    // Keep the dense table within a few cells per point (elongated or sparse inputs).
    for (;;) {
        double total = 1.0;
        for (int a = 0; a < 3; ++a) total *= std::floor((hi[a] - lo[a]) / cell_) + 1.0;
        if (total <= 8.0 * static_cast<double>(points.size()) + 4096.0) break;
        cell_ *= 1.25;
    }
    origin_ = lo;
    for (int a = 0; a < 3; ++a) n_[a] = static_cast<int>(std::floor((hi[a] - lo[a]) / cell_)) + 1;
    const std::size_t ncell = static_cast<std::size_t>(n_[0]) * n_[1] * n_[2];
    std::vector<std::size_t> idx(points.size());
    for (std::size_t p = 0; p < points.size(); ++p) {
        int c[3];
        for (int a = 0; a < 3; ++a)
            c[a] = clampi(static_cast<int>(std::floor((points[p][a] - origin_[a]) / cell_)), n_[a]);
        idx[p] = cell_index(c[0], c[1], c[2]);
    }
    build_rows(
        ncell,
        [&](auto&& emit) {
            for (std::size_t p = 0; p < points.size(); ++p)
                emit(idx[p], static_cast<std::uint32_t>(p));
        },
        start_, items_);
}

std::vector<std::array<double, 4>> CellList::packed(const std::vector<Vec3>& points,
                                                    const std::vector<double>& radii) const {
    std::vector<std::array<double, 4>> out(items_.size());
    for (std::size_t s = 0; s < out.size(); ++s) {
        const std::uint32_t j = items_[s];
        out[s] = {points[j].x(), points[j].y(), points[j].z(), radii[j]};
    }
    return out;
}

UnionOfBalls::UnionOfBalls(std::vector<Vec3> centres, std::vector<double> radii, int threads)
    : c_(std::move(centres)), r_(std::move(radii)) {
    for (double r : r_) rmax_ = std::max(rmax_, r);
    // Cell edge 1.5 r_max: measured (instruction counts of SES runs) against 0.6 / 1 / 2 / 3.
    cells_.build(c_, std::max(1.5 * rmax_, 1e-3));
    drop_contained_balls(threads);
    const std::size_t n = c_.size();

    // Neighbour lists: balls that intersect, sorted (each thread lists a run of balls).
    const std::vector<std::array<double, 4>> packed = cells_.packed(c_, r_);
    build_rows_in_runs(
        n,
        [&](std::size_t i, std::vector<std::uint32_t>& list) {
            const std::size_t b = list.size();
            const double x = c_[i].x(), y = c_[i].y(), z = c_[i].z(), ri = r_[i];
            cells_.query_slots(c_[i], ri + rmax_, [&](std::size_t slot) {
                const std::array<double, 4>& q = packed[slot];
                const double dx = q[0] - x, dy = q[1] - y, dz = q[2] - z, s = ri + q[3];
                if (dx * dx + dy * dy + dz * dz < s * s) {
                    const std::uint32_t j = cells_.item(slot);
                    if (j != i) list.push_back(j);
                }
            });
            std::sort(list.begin() + static_cast<std::ptrdiff_t>(b), list.end());
        },
        nbr_start_, nbr_, threads);
    // Per ball, its neighbours largest cap first (CSR by nbr_start_), for the set-up of the
    // circles below and the order of caps_.
    FillVector<std::uint32_t> by_cap(nbr_start_[n]);
#pragma omp parallel num_threads(threads)
    {
        // (distance of the cap's plane from c_i, ball): smaller distance, larger cap, first;
        // ties in ball order.
        std::vector<std::pair<double, std::uint32_t>> order;
#pragma omp for schedule(dynamic, 256)
        for (std::size_t i = 0; i < n; ++i) {
            order.clear();
            for (std::uint32_t s = nbr_start_[i]; s < nbr_start_[i + 1]; ++s) {
                const std::uint32_t k = nbr_[s];
                const double w2 = (c_[k] - c_[i]).squaredNorm();
                order.emplace_back((0.5 * (w2 + r_[i] * r_[i] - r_[k] * r_[k])) / std::sqrt(w2), k);
            }
            std::sort(order.begin(), order.end());
            for (std::size_t q = 0; q < order.size(); ++q)
                by_cap[nbr_start_[i] + q] = order[q].second;
        }
    }

    // Exposed arcs of the intersection circles (pairs i < j).
    std::vector<std::vector<Circle>> circ(n);
    std::vector<std::vector<std::pair<double, double>>> arcs(n);
#pragma omp parallel num_threads(threads)
    {
        std::vector<std::pair<double, double>> cover, merged;
        // Sorts and merges `cover` into `merged` (overlapping intervals joined).
        auto merge_cover = [&]() -> std::vector<std::pair<double, double>>& {
            std::sort(cover.begin(), cover.end());
            merged.clear();
            merged.push_back(cover[0]);
            for (std::size_t q = 1; q < cover.size(); ++q) {
                if (cover[q].first <= merged.back().second)
                    merged.back().second = std::max(merged.back().second, cover[q].second);
                else
                    merged.push_back(cover[q]);
            }
            return merged;
        };
#pragma omp for schedule(dynamic, 64)
        for (std::size_t i = 0; i < n; ++i) {
            const double ri = r_[i];
            // Third balls with the largest caps on sphere i first (by_cap): they cover most
            // of its circles, whose covering is checked as it grows (most circles are covered
            // whole).
            for (std::uint32_t s = nbr_start_[i]; s < nbr_start_[i + 1]; ++s) {
                const std::uint32_t j = nbr_[s];
                if (j < i) continue;
                const Vec3 dv = c_[j] - c_[i];
                const double d = dv.norm();
                const double rj = r_[j];
                if (d <= std::abs(ri - rj) || d >= ri + rj || d <= 0.0) continue;
                Circle C;
                C.n = dv / d;
                const double a = (d * d + ri * ri - rj * rj) / (2.0 * d);
                const double rho2 = ri * ri - a * a;
                if (rho2 <= 1e-18) continue;
                C.rho = std::sqrt(rho2);
                C.c = c_[i] + a * C.n;
                C.ac = C.c;  // the exposed arcs' ball, narrowed below
                C.ar = C.rho;
                C.u = C.n.unitOrthogonal();
                C.v = C.n.cross(C.u);
                C.i = static_cast<std::uint32_t>(i);
                C.j = j;
                cover.clear();
                bool buried = false;
                std::uint64_t sectors = 0;  // covered whole so far (sector_mask)
                for (std::uint32_t t = nbr_start_[i]; t < nbr_start_[i + 1] && !buried; ++t) {
                    const std::uint32_t k = by_cap[t];
                    if (k == j) continue;
                    const Vec3 w = c_[k] - C.c;
                    const double wu = w.dot(C.u), wv = w.dot(C.v);
                    const double m2 = wu * wu + wv * wv;
                    const double q = C.rho * C.rho + w.squaredNorm() - r_[k] * r_[k];
                    // Ball k misses the circle (q >= 2 rho m, the common case): no trigonometry.
                    if (q > 0.0 && q * q >= 4.0 * C.rho * C.rho * m2) continue;
                    const double m = std::sqrt(m2);
                    if (m < 1e-12 * C.rho) {
                        if (q < 0) buried = true;
                        continue;
                    }
                    const double sc = q / (2.0 * C.rho * m);
                    if (sc >= 1.0) continue;
                    if (sc <= -1.0) {
                        buried = true;
                        continue;
                    }
                    // Covered: directions within acos(sc) of (wu, wv) / m; its ends are that
                    // direction turned by -/+ the half-angle (cosine sc, sine sn).
                    const double pu = wu / m, pv = wv / m, sn = std::sqrt(1.0 - sc * sc);
                    const double st = pseudo_angle(pu * sc + pv * sn, pv * sc - pu * sn);
                    double len = pseudo_angle(pu * sc - pv * sn, pv * sc + pu * sn) - st;
                    if (len < 0.0) len += kTurn;
                    // Rounding can wrap a nearly empty or nearly full arc round the circle
                    // (an arc of at most half a turn has sc >= 0).
                    if (sc >= 0.0 && len > 0.75 * kTurn) len = 0.0;
                    if (sc < 0.0 && len < 0.25 * kTurn) len = kTurn;
                    cover.emplace_back(st, st + len);
                    sectors |= sector_mask(st, st + len);
                    buried = sectors == ~std::uint64_t{0};  // covered whole already
                }
                if (buried) continue;
                const std::uint32_t first_arc = static_cast<std::uint32_t>(arcs[i].size());
                if (cover.empty()) {
                    arcs[i].emplace_back(0.0, kTurn);
                } else {
                    merge_cover();
                    const std::size_t f = wrap_cover(merged);
                    const std::size_t last = merged.size() - 1;
                    if (covers_turn(merged.back())) continue;
                    for (std::size_t q = f; q < last; ++q) {
                        const double len = merged[q + 1].first - merged[q].second;
                        if (len > 0) arcs[i].emplace_back(std::fmod(merged[q].second, kTurn), len);
                    }
                    const double wrap = merged[f].first + kTurn - merged.back().second;
                    if (wrap > 0)
                        arcs[i].emplace_back(std::fmod(merged.back().second, kTurn), wrap);
                    if (arcs[i].size() == first_arc) continue;
                }
                C.arc_begin = first_arc;
                C.arc_end = static_cast<std::uint32_t>(arcs[i].size());
                circ[i].push_back(C);
            }
        }
    }
    circ_start_.assign(n + 1, 0);
    for (std::size_t i = 0; i < n; ++i)
        circ_start_[i + 1] = circ_start_[i] + static_cast<std::uint32_t>(circ[i].size());
    circles_.reserve(circ_start_[n]);
    for (std::size_t i = 0; i < n; ++i) {
        const std::uint32_t off = static_cast<std::uint32_t>(arcs_.size());
        for (Circle C : circ[i]) {
            C.arc_begin += off;
            C.arc_end += off;
            circles_.push_back(C);
        }
        arcs_.insert(arcs_.end(), arcs[i].begin(), arcs[i].end());
    }
    // A sphere with neighbours has boundary points only if some circle on it keeps an
    // exposed arc (its exposed region, if any, is bounded by such arcs); the others are
    // buried whole and never carry a nearest point.
    exposed_.assign(n, 0);
    for (std::size_t i = 0; i < n; ++i)
        if (nbr_start_[i] == nbr_start_[i + 1]) exposed_[i] = 1;
    for (const Circle& C : circles_) exposed_[C.i] = exposed_[C.j] = 1;
    // The caps of buried(), for the exposed spheres only: no query looks at a point of the
    // others.
    cap_start_.assign(n + 1, 0);
    for (std::size_t i = 0; i < n; ++i)
        cap_start_[i + 1] = cap_start_[i] + (exposed_[i] ? nbr_start_[i + 1] - nbr_start_[i] : 0);
    caps_.resize(cap_start_[n]);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (std::size_t i = 0; i < n; ++i) {
        if (!exposed_[i]) continue;
        const std::uint32_t count = cap_start_[i + 1] - cap_start_[i];
        for (std::uint32_t q = 0; q < count; ++q) {
            const std::uint32_t k = by_cap[nbr_start_[i] + q];
            const Vec3 w = c_[k] - c_[i];
            caps_[cap_start_[i] + q] =
                Cap{w.x(), w.y(), w.z(), 0.5 * (w.squaredNorm() - r_[k] * r_[k] * (1.0 - 1e-12))};
        }
    }
    arc_frames_.resize(arcs_.size());
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::size_t a = 0; a < arcs_.size(); ++a) {
        const auto [st, len] = arcs_[a];
        ArcFrame& f = arc_frames_[a];
        pseudo_direction(st, f.su, f.sv);
        pseudo_direction(st + len, f.eu, f.ev);
        // The middle direction: the bisector of start and end, turned round for arcs over half
        // a turn (and the start turned a quarter for exactly half a turn).
        const double bu = f.su + f.eu, bv = f.sv + f.ev, b2 = bu * bu + bv * bv;
        if (b2 < 1e-24) {
            f.mu = -f.sv;
            f.mv = f.su;
        } else {
            const double sgn = (len < 0.5 * kTurn ? 1.0 : -1.0) / std::sqrt(b2);
            f.mu = bu * sgn;
            f.mv = bv * sgn;
        }
        f.cos_half = len >= kTurn ? -2.0 : f.mu * f.su + f.mv * f.sv;
    }
    // A ball holding a circle's exposed arcs, for the distance bounds of nearest(): an arc of
    // at most half a turn lies in the ball on its chord (it sees the chord at an angle of at
    // least 90 degrees); the ball enclosing those of all arcs, if smaller than the circle's
    // own bounding ball.
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::size_t k = 0; k < circles_.size(); ++k) {
        Circle& C = circles_[k];
        Vec3 bc = Vec3::Zero();
        double br = -1.0;
        for (std::uint32_t q = C.arc_begin; q < C.arc_end && br < C.rho; ++q) {
            if (arcs_[q].second > 0.5 * kTurn) {
                br = C.rho;
                break;
            }
            const ArcFrame& f = arc_frames_[q];
            const Vec3 s = C.c + C.rho * (f.su * C.u + f.sv * C.v);
            const Vec3 e = C.c + C.rho * (f.eu * C.u + f.ev * C.v);
            const Vec3 c2 = 0.5 * (s + e);
            const double r2 = 0.5 * (s - e).norm();
            if (br < 0.0) {
                bc = c2;
                br = r2;
                continue;
            }
            const double d = (c2 - bc).norm();
            if (d + r2 <= br) continue;
            if (d + br <= r2) {
                bc = c2;
                br = r2;
                continue;
            }
            const double r = 0.5 * (d + br + r2);
            bc += (c2 - bc) * ((r - br) / d);
            br = r;
        }
        if (br < 0.0 || br >= C.rho) continue;  // keep the circle's ball
        C.ac = bc;
        C.ar = br * (1.0 + 1e-12) + 1e-12 * C.rho;
    }
    find_exposed_caps(threads);
}

void UnionOfBalls::find_exposed_caps(int threads) {
    // The boundary of the exposed region E of sphere i (the points of the sphere inside no
    // other ball) lies on the exposed arcs of the circles on it. If all those arcs lie in a
    // cap C, the rest of the sphere, an open cap without boundary points of E, lies wholly
    // in E or wholly outside it: one point of it (the antipode of C's axis) tells which. If
    // it is buried, E lies in C. The axis: the mean direction of the arcs' middles, weighted
    // by their lengths; the half-angle: the largest angle of an arc point from it.
    const std::size_t n = c_.size();
    exposed_cap_.assign(n, ExposedCap{});
    std::vector<std::uint32_t> start, on;  // the circles on each sphere
    build_rows(
        n,
        [&](auto&& emit) {
            for (std::uint32_t k = 0; k < circles_.size(); ++k) {
                emit(circles_[k].i, k);
                emit(circles_[k].j, k);
            }
        },
        start, on);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (std::size_t i = 0; i < n; ++i) {
        if (!exposed_[i] || start[i] == start[i + 1]) continue;
        const double R = r_[i];
        Vec3 sum = Vec3::Zero();
        for (std::uint32_t q = start[i]; q < start[i + 1]; ++q) {
            const Circle& C = circles_[on[q]];
            for (std::uint32_t a = C.arc_begin; a < C.arc_end; ++a) {
                const ArcFrame& f = arc_frames_[a];
                sum += arcs_[a].second * (C.c + C.rho * (f.mu * C.u + f.mv * C.v) - c_[i]);
            }
        }
        const double len = sum.norm();
        if (!(len > 1e-9 * R)) continue;
        const Vec3 axis = sum / len;
        // The smallest axis component of an arc point: on circle c + rho (cos t u + sin t v)
        // it is axis.(c - c_i) + rho A cos(t - t0); the arc's minimum is at t0 + half a turn
        // if the arc holds that direction, else at an end.
        double lowest = R;
        for (std::uint32_t q = start[i]; q < start[i + 1]; ++q) {
            const Circle& C = circles_[on[q]];
            const double base = axis.dot(C.c - c_[i]);
            const double au = axis.dot(C.u), av = axis.dot(C.v);
            const double A = std::sqrt(au * au + av * av);
            for (std::uint32_t a = C.arc_begin; a < C.arc_end; ++a) {
                const ArcFrame& f = arc_frames_[a];
                const double low =
                    A > 1e-15 && -(au * f.mu + av * f.mv) >= f.cos_half * A
                        ? base - C.rho * A
                        : base + C.rho * std::min(au * f.su + av * f.sv, au * f.eu + av * f.ev);
                lowest = std::min(lowest, low);
            }
        }
        const double cos = lowest / R - 1e-9;  // a margin for the rounding of the arcs
        if (!(cos > -0.999)) continue;         // nearly the whole sphere: no gain
        if (!buried(c_[i] - R * axis, static_cast<std::uint32_t>(i))) continue;
        exposed_cap_[i] = {axis, cos, std::sqrt(std::max(0.0, 1.0 - cos * cos))};
    }
}

double UnionOfBalls::exposed_gap(std::uint32_t i, const Vec3& x, double d2, double d) const {
    const double gap = std::abs(d - r_[i]);
    const ExposedCap& e = exposed_cap_[i];
    if (e.sin < 0.0) return gap;
    // x at angle alpha from the axis, beyond the half-angle theta: the nearest point of the
    // cap is on its rim, in the plane of x and the axis, at distance
    // sqrt(d^2 + R^2 - 2 d R cos(alpha - theta)).
    const double ca = e.axis.dot(x - c_[i]);  // d cos(alpha)
    if (ca >= e.cos * d) return gap;
    const double sa = std::sqrt(std::max(0.0, d2 - ca * ca));  // d sin(alpha)
    const double R = r_[i];
    const double rim2 = d2 + R * R - 2.0 * R * (ca * e.cos + sa * e.sin);
    return std::max(gap, std::sqrt(std::max(0.0, rim2)));
}

void UnionOfBalls::drop_contained_balls(int threads) {
    // Ball i lies in ball j when |c_i - c_j| + r_i <= r_j; of identical balls the first is
    // kept. Such balls add nothing to the union, and an identical copy would put its sphere
    // patch on the boundary twice (both copies pass buried() against each other).
    const std::size_t n = c_.size();
    std::vector<std::uint8_t> keep(n, 1);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (std::size_t i = 0; i < n; ++i) {
        cells_.query(c_[i], rmax_, [&](std::uint32_t j) {
            if (j == i || !keep[i]) return;
            const double d = (c_[j] - c_[i]).norm();
            const bool i_in_j = d + r_[i] <= r_[j];
            const bool j_in_i = d + r_[j] <= r_[i];
            if (i_in_j && !(j_in_i && i < j)) keep[i] = 0;
        });
    }
    std::size_t m = 0;
    for (std::size_t i = 0; i < n; ++i)
        if (keep[i]) {
            c_[m] = c_[i];
            r_[m] = r_[i];
            ++m;
        }
    if (m == n) return;
    c_.resize(m);
    r_.resize(m);
    cells_.build(c_, std::max(1.5 * rmax_, 1e-3));
}

double UnionOfBalls::field(const Vec3& x, double cutoff,
                           const std::vector<std::uint32_t>* among) const {
    double f = cutoff;
    visit(x, cutoff, among, [&](std::uint32_t i) {
        const double d = (x - c_[i]).norm() - r_[i];
        if (d < f) f = d;
    });
    return f;
}

bool UnionOfBalls::buried(const Vec3& y, std::uint32_t self) const {
    const double ux = y.x() - c_[self].x(), uy = y.y() - c_[self].y(), uz = y.z() - c_[self].z();
    const double half_u2 = 0.5 * (ux * ux + uy * uy + uz * uz);
    const Cap* cap = caps_.data() + cap_start_[self];
    const Cap* end = caps_.data() + cap_start_[self + 1];
    for (; cap != end; ++cap)
        if (ux * cap->wx + uy * cap->wy + uz * cap->wz > cap->t + half_u2) return true;
    return false;
}

bool UnionOfBalls::inner_ball_fits(const Vec3& y, const Feature& f, const Vec3& u, double t) const {
    // For balls m whose spheres pass through y and convex weights l_m, the function
    // g(z) = sum_m l_m (|z - c_m|^2 - R_m^2) is |z - c|^2 - |y - c|^2 with c = sum_m l_m c_m
    // (g(y) = 0). Where g < 0 some term is negative: z lies inside one of the balls. If the
    // ray y + s u meets such a c at s >= t, the ball B(y + t u, t) lies in B(c, s), where
    // g < 0, hence inside the union.
    if (f.kind != Feature::Circle && f.kind != Feature::Corner) return false;
    const Circle& C = circles_[f.id];
    const double rel = 1e-12;
    if (f.kind == Feature::Circle) {
        // c on the segment [c_i, c_j], i.e. on the circle's axis: in the meridian plane of y
        // (u has no component along the circle's tangent, up to rounding).
        Vec3 e = y - C.c;
        const double rho = e.norm();
        if (!(rho > 0.0)) return false;
        e /= rho;
        const double ua = u.dot(C.n), ur = u.dot(e), ut = u.dot(C.n.cross(e));
        if (!(ur < 0.0) || std::abs(ut) > 1e-9) return false;
        const double s = rho / -ur, a = s * ua;  // where the ray meets the axis
        const double ai = (c_[C.i] - C.c).dot(C.n), aj = (c_[C.j] - C.c).dot(C.n);
        return s >= t * (1.0 + rel) && a >= ai && a <= aj;
    }
    // Arc end: the third ball is the neighbour of ball i whose sphere passes through y.
    std::uint32_t m = kInvalid;
    double best = 1e-10;
    for (std::uint32_t q = nbr_start_[C.i]; q < nbr_start_[C.i + 1]; ++q) {
        const std::uint32_t k = nbr_[q];
        if (k == C.j) continue;
        const double pw = std::abs((y - c_[k]).squaredNorm() - r_[k] * r_[k]) / (r_[k] * r_[k]);
        if (pw < best) {
            best = pw;
            m = k;
        }
    }
    if (m == kInvalid) return false;
    // The ray against the triangle (c_i, c_j, c_m) (Moller-Trumbore).
    const Vec3 e1 = c_[C.j] - c_[C.i], e2 = c_[m] - c_[C.i];
    const Vec3 P = u.cross(e2);
    const double det = e1.dot(P);
    if (!(std::abs(det) > 1e-9 * e1.norm() * e2.norm())) return false;
    const Vec3 T = y - c_[C.i];
    const double b = T.dot(P) / det;
    const Vec3 Q = T.cross(e1);
    const double g = u.dot(Q) / det, s = e2.dot(Q) / det;
    return b >= 0.0 && g >= 0.0 && b + g <= 1.0 && s >= t * (1.0 + rel);
}

bool UnionOfBalls::offset_point_via(const Feature& f, const Vec3& x, double t, Vec3& z) const {
    if (f.kind == Feature::Sphere) {
        const std::uint32_t i = f.id;
        const Vec3 d = x - c_[i];
        const double dc = d.norm();
        if (!(dc > 1e-12) || !(r_[i] > t) || buried(c_[i] + d * (r_[i] / dc), i)) return false;
        z = c_[i] + d * ((r_[i] - t) / dc);
        return true;
    }
    if (f.kind != Feature::Circle && f.kind != Feature::Corner) return false;
    Vec3 y;
    bool corner = false;
    if (!nearest_on_circle(f.id, x, y, corner)) return false;
    const Vec3 d = x - y;
    const double len = d.norm();
    if (!(len > 1e-12)) return false;
    const Vec3 u = d / len;
    if (!inner_ball_fits(y, {corner ? Feature::Corner : Feature::Circle, f.id}, u, t)) return false;
    z = y + t * u;
    return true;
}

bool UnionOfBalls::nearest_on_circle(std::uint32_t k, const Vec3& x, Vec3& y, bool& corner) const {
    const Circle& C = circles_[k];
    if (C.arc_begin == C.arc_end) return false;
    const Vec3 w = x - C.c;
    double qu = w.dot(C.u), qv = w.dot(C.v);
    const double q2 = qu * qu + qv * qv;
    if (q2 > 1e-24) {
        const double inv = 1.0 / std::sqrt(q2);
        qu *= inv;
        qv *= inv;
    } else {  // x on the axis: every point is nearest; take the first arc's start
        qu = arc_frames_[C.arc_begin].su;
        qv = arc_frames_[C.arc_begin].sv;
    }
    // Inside an arc: the direction is within half its length of the arc's middle. Otherwise
    // the nearest arc end point (largest cosine to the direction).
    double bu = qu, bv = qv, best_dot = -3.0;
    corner = false;
    for (std::uint32_t a = C.arc_begin; a < C.arc_end; ++a) {
        const ArcFrame& f = arc_frames_[a];
        if (qu * f.mu + qv * f.mv >= f.cos_half) {
            bu = qu;
            bv = qv;
            corner = false;
            best_dot = 2.0;
            break;
        }
        const double ds = qu * f.su + qv * f.sv, de = qu * f.eu + qv * f.ev;
        if (ds > best_dot) {
            best_dot = ds;
            bu = f.su;
            bv = f.sv;
            corner = true;
        }
        if (de > best_dot) {
            best_dot = de;
            bu = f.eu;
            bv = f.ev;
            corner = true;
        }
    }
    y = C.c + C.rho * (bu * C.u + bv * C.v);
    return true;
}

NearestPoint UnionOfBalls::nearest(const Vec3& x, const NearestQuery& query) const {
    double stop_below = query.stop_below;  // 0 outside the union (below)
    NearestPoint r;
    // Candidate balls sorted by a lower bound of the distance to any boundary point on
    // their sphere (the distance to the sphere, or to the cap holding its exposed region):
    // the scan stops at the first ball whose bound exceeds the best distance found.
    // The candidates are taken in increasing order by repeated minimum selection (the scan
    // usually ends after one or two), switching to a sort if many are visited.
    thread_local std::vector<std::pair<double, std::uint32_t>> cand;
    cand.clear();
    bool in = query.known_inside;
    visit(x, query.dmax, query.among, [&](std::uint32_t i) {
        if (query.known_inside && !exposed_[i]) return;  // only the candidates matter
        const double d2 = (x - c_[i]).squaredNorm();
        const double R = r_[i];
        in |= d2 < R * R;
        if (!exposed_[i]) return;
        const double hi = R + query.dmax, lo = R - query.dmax;
        if (d2 >= hi * hi || (lo > 0.0 && d2 <= lo * lo)) return;
        const double d = std::sqrt(d2);
        if (std::abs(d - R) >= query.dmax) return;
        const double bound = exposed_gap(i, x, d2, d);
        if (bound < query.dmax) cand.emplace_back(bound, i);
    });
    r.inside = in;
    if (!in) stop_below = 0.0;  // outside the union the exact distance is wanted
    double best = query.dmax;
    std::size_t remaining = cand.size(), next = 0;
    bool sorted = false;
    while (remaining > 0) {
        std::pair<double, std::uint32_t> c;
        if (sorted) {
            c = cand[next++];
            --remaining;
        } else {
            std::size_t m = 0;
            for (std::size_t q = 1; q < remaining; ++q)
                if (cand[q] < cand[m]) m = q;
            c = cand[m];
            cand[m] = cand[--remaining];
            if (++next == 3) {  // many candidates visited: sort the rest once
                std::sort(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(remaining));
                sorted = true;
                next = 0;
            }
        }
        const double bound = c.first;
        const std::uint32_t i = c.second;
        if (bound >= best) break;
        const Vec3 d = x - c_[i];
        const double dc = d.norm();
        // The radial point; at the centre every point of the sphere is nearest: one along +x
        // (if buried, the exposed arcs below hold others as near).
        const bool centred = !(dc > 1e-12);
        const Vec3 yc =
            centred ? Vec3(c_[i] + Vec3(r_[i], 0.0, 0.0)) : Vec3(c_[i] + d * (r_[i] / dc));
        if (!buried(yc, i)) {
            best = centred ? (x - yc).norm() : std::abs(dc - r_[i]);  // >= bound (up to rounding)
            r.y = yc;
            r.feature = {Feature::Sphere, i};
            r.found = true;
            if (best < stop_below) break;
            continue;  // no point of this sphere is closer than its radial point
        }
        for (std::uint32_t k = circ_start_[i]; k < circ_start_[i + 1]; ++k) {
            const Circle& C = circles_[k];
            const Vec3 w = x - C.c;
            const double a = w.dot(C.n), w2 = w.squaredNorm(), b2 = best * best;
            // Cheap bounds first (distance to the ball holding the exposed arcs, to the
            // circle's plane, to its bounding sphere).
            const double arc_reach = best + C.ar;
            if ((x - C.ac).squaredNorm() >= arc_reach * arc_reach) continue;
            if (a * a >= b2) continue;
            const double reach = best + C.rho;
            if (w2 >= reach * reach) continue;
            const double rp = std::sqrt(std::max(0.0, w2 - a * a));
            if (a * a + (rp - C.rho) * (rp - C.rho) >= b2) continue;  // whole circle too far
            Vec3 yk;
            bool corner = false;
            if (!nearest_on_circle(k, x, yk, corner)) continue;
            const double dk = (x - yk).norm();
            if (dk < best) {
                best = dk;
                r.y = yk;
                r.feature = {corner ? Feature::Corner : Feature::Circle, k};
                r.found = true;
            }
        }
        if (best < stop_below) break;
    }
    r.dist = best;
    return r;
}

}  // namespace molmra::detail
