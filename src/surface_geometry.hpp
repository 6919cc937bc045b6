// Internal: exact geometry of a union of balls (cell list, exposed intersection arcs, nearest
// boundary point) used by surface.cpp. Lengths in Angstrom.
#pragma once

#include <array>
#include <cstdint>
#include <molmra/mesh.hpp>
#include <utility>
#include <vector>

#include "fill_vector.hpp"

namespace molmra::detail {

/// A uniform cell list over points; query() visits the items of every cell overlapping the
/// cube of half-width @p radius around a point.
class CellList {
public:
    void build(const std::vector<Vec3>& points, double cell);
    template <class F>
    void query(const Vec3& x, double radius, F&& f) const {
        query_slots(x, radius, [&](std::size_t s) { f(items_[s]); });
    }
    /// Like query(), but gives the slot s of each point (its place in cell order, below
    /// size()); item(s) is the point.
    template <class F>
    void query_slots(const Vec3& x, double radius, F&& f) const {
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] =
                clampi(static_cast<int>(std::floor((x[a] - radius - origin_[a]) / cell_)), n_[a]);
            hi[a] =
                clampi(static_cast<int>(std::floor((x[a] + radius - origin_[a]) / cell_)), n_[a]);
        }
        const double r2 = radius * radius;
        for (int k = lo[2]; k <= hi[2]; ++k) {
            const double dz = axis_gap(x[2], k, 2);
            for (int j = lo[1]; j <= hi[1]; ++j) {
                const double dy = axis_gap(x[1], j, 1);
                if (dz + dy > r2) continue;
                for (int i = lo[0]; i <= hi[0]; ++i) {
                    if (dz + dy + axis_gap(x[0], i, 0) > r2) continue;  // cell outside the ball
                    const std::size_t c = cell_index(i, j, k);
                    for (std::size_t s = start_[c]; s < start_[c + 1]; ++s) f(s);
                }
            }
        }
    }

    std::size_t size() const { return items_.size(); }
    std::uint32_t item(std::size_t s) const { return items_[s]; }
    /// The points with their radii in slot order, packed as (x, y, z, radius): scans over
    /// query_slots() read them in runs rather than from all over the arrays. points and radii
    /// are those given to build() (radii of the same size).
    std::vector<std::array<double, 4>> packed(const std::vector<Vec3>& points,
                                              const std::vector<double>& radii) const;

private:
    // Squared distance along axis a from coordinate v to cell slab c (0 inside). The first and
    // last cells extend to infinity (points outside the box are clamped into them).
    double axis_gap(double v, int c, int a) const {
        const double lo = origin_[a] + c * cell_, hi = lo + cell_;
        double d = 0.0;
        if (v < lo && c > 0) d = lo - v;
        if (v > hi && c < n_[a] - 1) d = v - hi;
        return d * d;
    }
    static int clampi(int v, int n) { return v < 0 ? 0 : (v >= n ? n - 1 : v); }
    std::size_t cell_index(int i, int j, int k) const {
        return static_cast<std::size_t>(i) +
               static_cast<std::size_t>(n_[0]) *
                   (static_cast<std::size_t>(j) + static_cast<std::size_t>(n_[1]) * k);
    }
    Vec3 origin_ = Vec3::Zero();
    double cell_ = 1.0;
    int n_[3] = {1, 1, 1};
    std::vector<std::uint32_t> start_, items_;
};

/// Which part of the boundary of the union a nearest point lies on.
struct Feature {
    enum Kind : std::uint8_t { Sphere = 0, Circle = 1, Corner = 2, None = 3 };
    Kind kind = None;
    std::uint32_t id = 0;  ///< ball index (Sphere) or circle index (Circle, Corner)
};

/// What UnionOfBalls::nearest() looks for. Lengths in Angstrom.
struct NearestQuery {
    double dmax = 0.0;  ///< search radius: no boundary point farther than this is found
    /// > 0: inside the union, return the first boundary point closer than this (enough to
    /// decide whether the distance is below it). Outside the union it is ignored: the exact
    /// distance to the union is returned.
    double stop_below = 0.0;
    /// Only these balls are candidates (in their order). They must include every ball whose
    /// sphere passes within dmax of x; NearestPoint::inside is then reliable only if they also
    /// include every ball containing x.
    const std::vector<std::uint32_t>* among = nullptr;
    /// The caller knows that x is inside the union (with stop_below 0, any point: the result
    /// does not depend on it): only exposed balls are looked at (`among` need hold only the
    /// exposed ones, see UnionOfBalls::exposed()), and NearestPoint::inside is true.
    bool known_inside = false;
};

/// The answer of UnionOfBalls::nearest().
struct NearestPoint {
    bool found = false;     ///< a boundary point closer than dmax was found
    Vec3 y = Vec3::Zero();  ///< that point (when found)
    double dist = 0.0;      ///< its distance from x; dmax when none was found
    Feature feature;        ///< the part of the boundary it lies on (when found)
    bool inside = false;    ///< x is inside the union (see NearestQuery::among)
};

/// The boundary of a union of balls with its exposed intersection arcs. Balls that lie inside
/// another ball (identical copies included) are dropped when it is built.
class UnionOfBalls {
public:
    UnionOfBalls(std::vector<Vec3> centres, std::vector<double> radii, int threads);

    /// min_i |x - c_i| - R_i over balls passing within @p cutoff of x, clamped to cutoff.
    /// With @p among, only those balls are looked at (in their order): the caller promises
    /// that they include every ball within cutoff of x (a list gathered for a whole box).
    double field(const Vec3& x, double cutoff,
                 const std::vector<std::uint32_t>* among = nullptr) const;
    /// The nearest point of the boundary within distance NearestQuery::dmax of x (exact:
    /// spherical patches, exposed arcs of intersection circles and their end points);
    /// NearestPoint::found is false if there is none closer than dmax.
    NearestPoint nearest(const Vec3& x, const NearestQuery& query) const;
    /// Whether some of ball i's sphere is on the boundary (only such balls carry nearest
    /// points).
    bool exposed(std::size_t i) const { return exposed_[i] != 0; }
    /// Nearest point on exposed circle @p k to x; returns false if the circle is buried.
    bool nearest_on_circle(std::uint32_t k, const Vec3& x, Vec3& y, bool& corner) const;
    /// True if y, a point of sphere @p self, is strictly inside a ball other than @p self.
    /// Precondition: exposed(self) (only those spheres keep the caps that this tests; every
    /// sphere of an exposed circle is exposed).
    bool buried(const Vec3& y, std::uint32_t self) const;
    /// For a boundary point @p y on an exposed arc or at an arc end (@p f as nearest() gives
    /// it) and a unit vector @p u pointing into the union: true if the open ball of radius
    /// @p t centred at y + t u lies inside the union, so that its centre is at distance
    /// exactly t from the boundary (y being its nearest boundary point). Proven when the ray
    /// y + s u meets the segment (arc) or triangle (arc end) of the centres of the balls whose
    /// spheres pass through y at some s >= t (docs/surfaces.md, "Projection"); false when it
    /// cannot be shown this way (spindle tori, degenerate corners).
    bool inner_ball_fits(const Vec3& y, const Feature& f, const Vec3& u, double t) const;
    /// A point @p z at distance exactly @p t from the boundary, reached from x through one
    /// boundary feature @p f without a nearest-point query: Sphere i: z on the sphere of radius
    /// R_i - t, radially from x, if the radial point of sphere i is exposed (then the ball of
    /// radius t around z lies in ball i and touches the boundary there); Circle or Corner k:
    /// z = y + t (x - y) / |x - y| with y the nearest point of circle k's exposed arcs, if
    /// inner_ball_fits() proves it. Returns false when no proof is found.
    bool offset_point_via(const Feature& f, const Vec3& x, double t, Vec3& z) const;

    std::size_t size() const { return c_.size(); }
    const Vec3& centre(std::size_t i) const { return c_[i]; }
    double radius(std::size_t i) const { return r_[i]; }
    double max_radius() const { return rmax_; }
    const CellList& cells() const { return cells_; }
    std::pair<std::uint32_t, std::uint32_t> circle_balls(std::uint32_t k) const {
        return {circles_[k].i, circles_[k].j};
    }
    std::size_t num_circles() const { return circles_.size(); }
    /// Index of the exposed intersection circle of balls i and j, or -1.
    long find_circle(std::uint32_t i, std::uint32_t j) const {
        if (i > j) std::swap(i, j);
        for (std::uint32_t k = circ_start_[i]; k < circ_start_[i + 1]; ++k)
            if (circles_[k].j == j) return static_cast<long>(k);
        return -1;
    }

private:
    // Visits the balls that may pass within @p radius of x: those of the cell list, or the
    // given list.
    template <class F>
    void visit(const Vec3& x, double radius, const std::vector<std::uint32_t>* among, F&& f) const {
        if (among) {
            for (std::uint32_t i : *among) f(i);
        } else {
            cells_.query(x, rmax_ + radius, f);
        }
    }
    // Removes the balls that lie inside another one (docs/surfaces.md), before anything else.
    void drop_contained_balls(int threads);
    struct Circle {
        Vec3 c, n;   // centre and unit normal (c_j - c_i), then the radius and a ball
        double rho;  // (ac, ar) holding the exposed arcs: the distance bounds of nearest()
        Vec3 ac;     // read these first 88 bytes only
        double ar;
        std::uint32_t i, j;
        std::uint32_t arc_begin, arc_end;  // into arcs_: (start angle, length)
        Vec3 u, v;                         // in-plane frame
    };
    std::vector<Vec3> c_;
    std::vector<double> r_;
    double rmax_ = 0.0;
    CellList cells_;
    // CSR neighbour lists (FillVector: the large arrays are first touched by their parallel
    // fill, not zeroed by one thread before it).
    std::vector<std::uint32_t> nbr_start_;
    FillVector<std::uint32_t> nbr_;
    // Per neighbour k of an exposed ball i (CSR by cap_start_, empty rows for the balls that
    // are not exposed; largest cap on sphere i first): w = c_k - c_i and
    // t = (|w|^2 - r_k^2 (1 - 1e-12)) / 2, so that a point y of sphere i is inside ball k iff
    // (y - c_i).w > t + |y - c_i|^2 / 2 (buried(), only ever asked about exposed spheres).
    struct Cap {
        double wx, wy, wz, t;
    };
    std::vector<std::uint32_t> cap_start_;
    FillVector<Cap> caps_;
    std::vector<std::uint32_t> circ_start_;  // CSR: circles with i = min ball
    std::vector<Circle> circles_;
    std::vector<std::uint8_t> exposed_;  // per ball: some of its sphere is on the boundary
    std::vector<std::pair<double, double>> arcs_;  // (start angle, length) in the (u, v) frame
    // Per arc, for nearest_on_circle() without trigonometry: unit directions (in the circle's
    // (u, v) frame) of its middle, start and end, and cos(length / 2) (-2 for a full circle).
    struct ArcFrame {
        double mu, mv, cos_half, su, sv, eu, ev;
    };
    std::vector<ArcFrame> arc_frames_;
    // Per ball: a cap of its sphere holding all of its exposed region, for a lower bound of
    // the distance to it that is tighter than the distance to the sphere (nearest()):
    // unit axis and the cosine and sine of the half-angle; sine < 0 where none is known.
    struct ExposedCap {
        Vec3 axis = Vec3::Zero();
        double cos = -1.0, sin = -1.0;
    };
    std::vector<ExposedCap> exposed_cap_;
    void find_exposed_caps(int threads);
    // Lower bound of the distance from x to the exposed region of ball i's sphere, given
    // d2 = |x - c_i|^2 and its square root d.
    double exposed_gap(std::uint32_t i, const Vec3& x, double d2, double d) const;
};

}  // namespace molmra::detail
