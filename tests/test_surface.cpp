// Tests of molmra::surface (issue 3): exact areas and volumes of one, two and three spheres,
// SES closed forms, manifoldness, cavities, labels, triangle quality, bad options, and
// FreeSASA comparisons on real proteins.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <molmra/error.hpp>
#include <molmra/shapes.hpp>
#include <molmra/surface.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../src/surface_geometry.hpp"
#include "../src/surface_mesh_edit.hpp"

using namespace molmra;

namespace {

constexpr double kPi = 3.14159265358979323846;

Structure make(const std::vector<std::pair<Vec3, double>>& balls) {
    Structure s;
    s.source = "test";
    s.chains = {"A", "B"};
    int serial = 1;
    for (const auto& [c, r] : balls) {
        Atom a;
        a.position = c;
        a.radius = r;
        a.serial = serial * 10;
        a.residue_number = serial + 100;
        a.chain = static_cast<Index>(serial % 2);
        a.element = "C";
        a.atom_name = "C";
        a.residue_name = "ALA";
        s.atoms.push_back(a);
        ++serial;
    }
    return s;
}

Mesh run(const Structure& s, SurfaceType type, double probe, SurfaceReport& rep,
         double spacing = 0.0, bool cavities = false) {
    SurfaceOptions o;
    o.type = type;
    o.probe = probe;
    o.spacing = spacing;
    o.cavities = cavities;
    Mesh m = surface(s, o, &rep);
    ValidateOptions vo;
    vo.require_closed = true;
    EXPECT_NO_THROW(validate(m, vo));
    return m;
}

double sphere_area(double r) {
    return 4.0 * kPi * r * r;
}
double sphere_volume(double r) {
    return 4.0 / 3.0 * kPi * r * r * r;
}

// Union of two balls: area and volume from the spherical caps.
void two_balls(double r1, double r2, double d, double& area, double& volume) {
    const double a = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    const double h1 = r1 - a, h2 = r2 - (d - a);
    area = sphere_area(r1) + sphere_area(r2) - 2.0 * kPi * (r1 * h1 + r2 * h2);
    const double lens =
        kPi * h1 * h1 * (3.0 * r1 - h1) / 3.0 + kPi * h2 * h2 * (3.0 * r2 - h2) / 3.0;
    volume = sphere_volume(r1) + sphere_volume(r2) - lens;
}

// Exposed area of a union of balls by dense Fibonacci sampling of each sphere (reference for
// configurations without a closed form); accurate to about 0.05 % with 400k points.
double sampled_area(const std::vector<std::pair<Vec3, double>>& balls, int n = 400000) {
    double area = 0.0;
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    for (std::size_t i = 0; i < balls.size(); ++i) {
        int exposed = 0;
        for (int k = 0; k < n; ++k) {
            const double z = 1.0 - (2.0 * k + 1.0) / n, rr = std::sqrt(1.0 - z * z), t = golden * k;
            const Vec3 p =
                balls[i].first + balls[i].second * Vec3(rr * std::cos(t), rr * std::sin(t), z);
            bool buried = false;
            for (std::size_t j = 0; j < balls.size() && !buried; ++j)
                if (j != i && (p - balls[j].first).norm() < balls[j].second) buried = true;
            exposed += !buried;
        }
        area += sphere_area(balls[i].second) * exposed / n;
    }
    return area;
}

double rel(double a, double b) {
    return std::abs(a - b) / std::abs(b);
}

// Largest | D(x) - p | over the vertices of an SES mesh, with D the exact distance to the
// boundary of the union of the balls of radius r + p, from a fresh nearest-point query (not
// the projection's own bookkeeping or its shortcuts); vertices outside that union count as
// off by their distance plus p. The report's max_surface_error must bound it.
double ses_vertex_error(const Structure& s, const Mesh& m, double p) {
    std::vector<Vec3> c;
    std::vector<double> r;
    for (const Atom& a : s.atoms) {
        c.push_back(a.position);
        r.push_back(a.radius + p);
    }
    const detail::UnionOfBalls U(c, r, 1);
    double worst = 0.0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const detail::NearestPoint q = U.nearest(m.position(v), {p + 5.0});
        if (!q.found) return 1e9;
        worst = std::max(worst, q.inside ? std::abs(q.dist - p) : q.dist + p);
    }
    return worst;
}

}  // namespace

TEST(Surface, SingleSphereAllTypes) {
    const Structure s = make({{Vec3(0.3, -0.2, 0.1), 1.8}});
    for (SurfaceType t : {SurfaceType::VdW, SurfaceType::SAS, SurfaceType::SES}) {
        // SES of small atoms: the inscribed-mesh (chord) deficit is second order, about 1.6 %
        // for r = 1.8 at the default 0.5 A with the dual mesher (docs/surfaces.md); 0.2 A
        // brings it under 0.5 %.
        SurfaceReport rep;
        Mesh m = run(s, t, 1.4, rep, t == SurfaceType::SES ? 0.2 : 0.0);
        const double r = t == SurfaceType::SAS ? 3.2 : 1.8;
        ASSERT_EQ(rep.components.size(), 1u);
        EXPECT_EQ(rep.components[0].euler, 2);
        EXPECT_LT(rel(rep.area, sphere_area(r)), 0.005)
            << static_cast<int>(t) << " area " << rep.area;
        EXPECT_LT(rel(rep.volume, sphere_volume(r)), 0.01) << static_cast<int>(t);
        for (Index v = 0; v < m.num_vertices(); ++v)
            EXPECT_NEAR((m.position(v) - s.atoms[0].position).norm(), r, 0.01 * rep.spacing);
        EXPECT_LE(rep.max_surface_error, 0.01 * rep.spacing);
    }
}

// A lattice point at the centre of a lone atom (r + p a multiple of the spacing): there every
// point of the sphere is nearest. The nearest-point query once found none there, and a block
// straddling the SES was proven inside (an open mesh, or none at all). Probes larger than
// the radius put the block's whole half diagonal within p of that centre.
TEST(Surface, SesLoneAtomCentredOnTheLattice) {
    for (const auto& [r, p] : {std::pair{2.0, 3.0}, {1.0, 3.0}, {1.0, 5.0}, {1.5, 2.5}}) {
        const Structure s = make({{Vec3(0.1, 0.2, 0.3), r}});
        for (SurfaceMesher mesher : {SurfaceMesher::Dual, SurfaceMesher::Tetra}) {
            SurfaceOptions o;
            o.probe = p;
            o.spacing = 0.25;
            o.mesher = mesher;
            SurfaceReport rep;
            Mesh m;
            ASSERT_NO_THROW(m = surface(s, o, &rep)) << r << " " << p;
            ValidateOptions vo;
            vo.require_closed = true;
            EXPECT_NO_THROW(validate(m, vo));
            ASSERT_EQ(rep.components.size(), 1u) << r << " " << p;
            EXPECT_LT(rel(rep.area, sphere_area(r)), 0.02) << r << " " << p << " " << rep.area;
            const detail::UnionOfBalls U({s.atoms[0].position}, {r + p}, 1);
            const detail::NearestPoint q = U.nearest(s.atoms[0].position, {r + p + 1.0});
            ASSERT_TRUE(q.found);
            EXPECT_NEAR(q.dist, r + p, 1e-12);
        }
    }
}

TEST(Surface, TwoOverlappingSpheresSasVdw) {
    const std::vector<std::pair<Vec3, double>> b = {{Vec3(0, 0, 0), 1.7},
                                                    {Vec3(2.2, 0.3, -0.1), 1.5}};
    const Structure s = make(b);
    for (SurfaceType t : {SurfaceType::VdW, SurfaceType::SAS}) {
        SurfaceReport rep;
        run(s, t, 1.4, rep);
        const double p = t == SurfaceType::SAS ? 1.4 : 0.0;
        double area, vol;
        two_balls(1.7 + p, 1.5 + p, (b[1].first - b[0].first).norm(), area, vol);
        ASSERT_EQ(rep.components.size(), 1u);
        EXPECT_EQ(rep.components[0].euler, 2);
        EXPECT_LT(rel(rep.area, area), 0.005) << rep.area << " vs " << area;
        EXPECT_LT(rel(rep.volume, vol), 0.01) << rep.volume << " vs " << vol;
    }
}

TEST(Surface, ThreeOverlappingSpheres) {
    // A triple overlap (with a triple point) and a chain without one.
    const std::vector<std::pair<Vec3, double>> tri = {
        {Vec3(0, 0, 0), 1.8}, {Vec3(2.4, 0, 0), 1.6}, {Vec3(1.1, 2.0, 0.4), 1.7}};
    SurfaceReport rep;
    run(make(tri), SurfaceType::VdW, 0.0, rep);
    EXPECT_EQ(rep.components.size(), 1u);
    EXPECT_EQ(rep.components[0].euler, 2);
    const double ref = sampled_area(tri);
    EXPECT_LT(rel(rep.area, ref), 0.005) << rep.area << " vs " << ref;

    const std::vector<std::pair<Vec3, double>> chain = {
        {Vec3(0, 0, 0), 1.8}, {Vec3(2.5, 0, 0), 1.6}, {Vec3(5.0, 0.5, 0), 1.7}};
    run(make(chain), SurfaceType::VdW, 0.0, rep);
    double a1, v1, a2, v2;
    two_balls(1.8, 1.6, 2.5, a1, v1);
    two_balls(1.6, 1.7, (chain[2].first - chain[1].first).norm(), a2, v2);
    const double area = a1 + a2 - sphere_area(1.6), vol = v1 + v2 - sphere_volume(1.6);
    EXPECT_LT(rel(rep.area, area), 0.005) << rep.area << " vs " << area;
    EXPECT_LT(rel(rep.volume, vol), 0.01);
}

TEST(Surface, SesTwoAtomsClosedForm) {
    const double r1 = 1.7, r2 = 1.5, p = 1.4, d = 3.0;
    const Structure s = make({{Vec3(0, 0, 0), r1}, {Vec3(d, 0, 0), r2}});
    const double R1 = r1 + p, R2 = r2 + p;
    const double a = (d * d + R1 * R1 - R2 * R2) / (2.0 * d), rho = std::sqrt(R1 * R1 - a * a);
    ASSERT_GT(rho, p);
    const double cap1 = 2.0 * kPi * r1 * r1 * (1.0 + a / R1);
    const double cap2 = 2.0 * kPi * r2 * r2 * (1.0 + (d - a) / R2);
    const double f1 = -std::asin(a / R1), f2 = std::asin((d - a) / R2);
    const double torus = 2.0 * kPi * p * (rho * (f2 - f1) - p * (std::sin(f2) - std::sin(f1)));
    const double exact = cap1 + cap2 + torus;
    SurfaceReport rep;
    Mesh m = run(s, SurfaceType::SES, p, rep, 0.3);
    ASSERT_EQ(rep.components.size(), 1u);
    EXPECT_EQ(rep.components[0].euler, 2);
    EXPECT_LT(rel(rep.area, exact), 0.005) << rep.area << " vs " << exact;
    EXPECT_LE(rep.max_surface_error, 0.01 * rep.spacing);
    // Vertices lie on the SES: distance to the SAS boundary equals p (checked by the
    // library's error bound above) and no vertex is inside an atom.
    for (Index v = 0; v < m.num_vertices(); ++v) {
        EXPECT_GE((m.position(v) - s.atoms[0].position).norm(), r1 - 0.01 * rep.spacing);
        EXPECT_GE((m.position(v) - s.atoms[1].position).norm(), r2 - 0.01 * rep.spacing);
    }
}

// Atoms inside other atoms (identical copies, a concentric smaller atom, a contained one)
// add nothing: every surface type gives the same mesh as without them. An identical copy
// used to put its sphere patch on the SES twice (+7 % area).
// The nearest boundary point of a union of balls, by brute force: it is the radial point of
// a sphere, the nearest point of an intersection circle, or a point where three spheres
// meet, whichever of those that lies in no other ball is nearest.
TEST(Surface, NearestBoundaryPointMatchesBruteForce) {
    std::uint64_t state = 777;
    auto uniform = [&state](double lo, double hi) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return lo + (hi - lo) * static_cast<double>(state >> 11) * 0x1.0p-53;
    };
    std::size_t kinds[3] = {0, 0, 0}, inside = 0;
    for (int cluster = 0; cluster < 4; ++cluster) {
        std::vector<Vec3> c;
        std::vector<double> r;
        for (int i = 0; i < 40; ++i) {
            c.emplace_back(uniform(0, 11), uniform(0, 11), uniform(0, 11));
            r.push_back(uniform(2.6, 3.4));
        }
        const std::size_t n = c.size();
        auto exposed = [&](const Vec3& y, std::initializer_list<std::size_t> on) {
            for (std::size_t m = 0; m < n; ++m) {
                bool skip = false;
                for (std::size_t o : on) skip |= m == o;
                if (!skip && (y - c[m]).squaredNorm() < r[m] * r[m] * (1.0 - 1e-9)) return false;
            }
            return true;
        };
        // Exposed points where three spheres meet (trilateration).
        std::vector<Vec3> corners;
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t j = i + 1; j < n; ++j)
                for (std::size_t k = j + 1; k < n; ++k) {
                    const double d = (c[j] - c[i]).norm();
                    const Vec3 ex = (c[j] - c[i]) / d;
                    const double ii = ex.dot(c[k] - c[i]);
                    const Vec3 w = c[k] - c[i] - ii * ex;
                    if (w.norm() < 1e-9) continue;
                    const Vec3 ey = w.normalized(), ez = ex.cross(ey);
                    const double jj = ey.dot(c[k] - c[i]);
                    const double px = (r[i] * r[i] - r[j] * r[j] + d * d) / (2.0 * d);
                    const double py =
                        (r[i] * r[i] - r[k] * r[k] + ii * ii + jj * jj) / (2.0 * jj) - ii / jj * px;
                    const double z2 = r[i] * r[i] - px * px - py * py;
                    if (z2 <= 0.0) continue;
                    for (double sg : {-1.0, 1.0}) {
                        const Vec3 y = c[i] + px * ex + py * ey + sg * std::sqrt(z2) * ez;
                        if (exposed(y, {i, j, k})) corners.push_back(y);
                    }
                }
        ASSERT_FALSE(corners.empty());
        const detail::UnionOfBalls U(c, r, 2);
        std::vector<std::uint32_t> exposed_balls;
        for (std::uint32_t i = 0; i < n; ++i)
            if (U.exposed(i)) exposed_balls.push_back(i);
        for (int qn = 0; qn < 600; ++qn) {
            // Half the points near a sphere (where the nearest points are), half anywhere.
            Vec3 x(uniform(-3, 14), uniform(-3, 14), uniform(-3, 14));
            if (qn % 2) {
                const std::size_t i = static_cast<std::size_t>(uniform(0, 40)) % n;
                x = c[i] + (x - c[i]).normalized() * (r[i] + uniform(-2.0, 1.0));
            }
            double best = 1e300;
            for (const Vec3& y : corners) best = std::min(best, (x - y).norm());
            bool in = false;
            for (std::size_t i = 0; i < n; ++i) {
                in |= (x - c[i]).norm() < r[i];
                const Vec3 y = c[i] + (x - c[i]).normalized() * r[i];
                if (exposed(y, {i})) best = std::min(best, (x - y).norm());
                for (std::size_t j = i + 1; j < n; ++j) {
                    const double d = (c[j] - c[i]).norm();
                    if (d >= r[i] + r[j] || d <= std::abs(r[i] - r[j])) continue;
                    const Vec3 nn = (c[j] - c[i]) / d;
                    const double a = (d * d + r[i] * r[i] - r[j] * r[j]) / (2.0 * d);
                    const Vec3 cc = c[i] + a * nn;
                    const double rho = std::sqrt(r[i] * r[i] - a * a);
                    Vec3 t = x - cc;
                    t -= nn * nn.dot(t);
                    if (t.norm() < 1e-9) continue;
                    const Vec3 yc = cc + t.normalized() * rho;
                    if (exposed(yc, {i, j})) best = std::min(best, (x - yc).norm());
                }
            }
            inside += in;
            const detail::NearestPoint q = U.nearest(x, {30.0});
            ASSERT_TRUE(q.found);
            EXPECT_EQ(q.inside, in) << "cluster " << cluster << " query " << qn;
            EXPECT_NEAR(q.dist, best, 1e-9) << "cluster " << cluster << " query " << qn;
            EXPECT_NEAR((x - q.y).norm(), q.dist, 1e-9);
            kinds[std::min<int>(q.feature.kind, 2)]++;
            if (!in) continue;
            // Inside, with the exposed balls only, and stopping below a distance: a point
            // closer than it if there is one, else the nearest.
            const double stop = uniform(0.2, 2.0);
            const detail::NearestPoint s = U.nearest(x, {30.0, stop, &exposed_balls, true});
            ASSERT_TRUE(s.found);
            if (best < stop) {
                EXPECT_LT(s.dist, stop);
                EXPECT_GE(s.dist, best - 1e-9);
            } else {
                EXPECT_NEAR(s.dist, best, 1e-9);
            }
        }
    }
    // All three kinds of nearest points occurred, and points inside and outside.
    EXPECT_GT(kinds[0], 50u);
    EXPECT_GT(kinds[1], 50u);
    EXPECT_GT(kinds[2], 20u);
    EXPECT_GT(inside, 300u);
    EXPECT_LT(inside, 2100u);
}

TEST(Surface, ContainedAndDuplicateAtomsChangeNothing) {
    const std::vector<std::pair<Vec3, double>> base = {
        {Vec3(0, 0, 0), 1.7}, {Vec3(1.5, 0, 0), 1.7}, {Vec3(0, 1.4, 0.3), 1.6}};
    for (const auto& extra : std::vector<std::pair<Vec3, double>>{
             {Vec3(0, 0, 0), 1.7}, {Vec3(0, 0, 0), 1.2}, {Vec3(0.1, 0, 0), 1.0}}) {
        auto balls = base;
        balls.push_back(extra);
        for (SurfaceType type : {SurfaceType::SES, SurfaceType::SAS, SurfaceType::VdW}) {
            SurfaceReport r0, r1;
            const Mesh m0 = run(make(base), type, 1.4, r0);
            const Mesh m1 = run(make(balls), type, 1.4, r1);
            validate(m1);
            EXPECT_EQ(m1.num_vertices(), m0.num_vertices());
            EXPECT_NEAR(r1.area, r0.area, 1e-9 * r0.area)
                << "type " << static_cast<int>(type) << ", extra radius " << extra.second;
        }
    }
}

TEST(Surface, CavityDroppedByDefaultKeptOnRequest) {
    std::vector<std::pair<Vec3, double>> shell;
    const int n = 220;
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    for (int k = 0; k < n; ++k) {
        const double z = 1.0 - (2.0 * k + 1.0) / n, rr = std::sqrt(1.0 - z * z), t = golden * k;
        shell.push_back({8.0 * Vec3(rr * std::cos(t), rr * std::sin(t), z), 1.8});
    }
    const Structure s = make(shell);
    for (SurfaceType t : {SurfaceType::VdW, SurfaceType::SAS, SurfaceType::SES}) {
        SurfaceReport rep;
        run(s, t, 1.4, rep, 0.5, false);
        EXPECT_EQ(rep.components.size(), 1u) << static_cast<int>(t);
        EXPECT_EQ(rep.cavities_dropped, 1u) << static_cast<int>(t);
        EXPECT_GT(rep.volume, 0.0);
        SurfaceReport rep2;
        run(s, t, 1.4, rep2, 0.5, true);
        ASSERT_EQ(rep2.components.size(), 2u) << static_cast<int>(t);
        EXPECT_FALSE(rep2.components[0].cavity);
        EXPECT_TRUE(rep2.components[1].cavity);
        EXPECT_LT(rep2.components[1].volume, 0.0);
        EXPECT_EQ(rep2.components[1].euler, 2);
        EXPECT_LT(rep2.volume, rep.volume);
    }
}

TEST(Surface, LabelsAreTheNearestAtom) {
    const std::vector<std::pair<Vec3, double>> b = {{Vec3(0, 0, 0), 1.8},
                                                    {Vec3(2.4, 0, 0), 1.6},
                                                    {Vec3(1.1, 2.0, 0.4), 1.7},
                                                    {Vec3(1.0, 0.9, 2.1), 1.5}};
    const Structure s = make(b);
    for (SurfaceType t : {SurfaceType::SES, SurfaceType::SAS, SurfaceType::VdW}) {
        SurfaceReport rep;
        Mesh m = run(s, t, 1.4, rep);
        const Attribute& serial = m.attribute("atom_serial");
        const Attribute& res = m.attribute("residue_number");
        const Attribute& chain = m.attribute("chain_index");
        EXPECT_EQ(serial.type, ScalarType::Int32);
        const double add = t == SurfaceType::SAS ? 1.4 : 0.0;
        for (Index v = 0; v < m.num_vertices(); ++v) {
            std::size_t best = 0;
            double bd = 1e300;
            for (std::size_t i = 0; i < b.size(); ++i) {
                const double d = (m.position(v) - b[i].first).norm() - (b[i].second + add);
                if (d < bd) {
                    bd = d;
                    best = i;
                }
            }
            ASSERT_EQ(serial.data[v], s.atoms[best].serial);
            ASSERT_EQ(res.data[v], s.atoms[best].residue_number);
            ASSERT_EQ(chain.data[v], s.atoms[best].chain);
        }
    }
}

TEST(Surface, SesConvergesWithSpacing) {
    const Structure s = make({{Vec3(0, 0, 0), 1.7}, {Vec3(3.0, 0, 0), 1.5}});
    double prev = 1.0;
    for (double h : {0.5, 0.35, 0.2}) {
        SurfaceReport rep;
        run(s, SurfaceType::SES, 1.4, rep, h);
        const double r1 = 1.7, r2 = 1.5, p = 1.4, d = 3.0, R1 = r1 + p, R2 = r2 + p;
        const double a = (d * d + R1 * R1 - R2 * R2) / (2.0 * d), rho = std::sqrt(R1 * R1 - a * a);
        const double f1 = -std::asin(a / R1), f2 = std::asin((d - a) / R2);
        const double exact = 2.0 * kPi * r1 * r1 * (1.0 + a / R1) +
                             2.0 * kPi * r2 * r2 * (1.0 + (d - a) / R2) +
                             2.0 * kPi * p * (rho * (f2 - f1) - p * (std::sin(f2) - std::sin(f1)));
        const double err = rel(rep.area, exact);
        EXPECT_LT(err, prev) << "spacing " << h;
        prev = err;
    }
    EXPECT_LT(prev, 0.003);
}

// Random clusters of atoms have cells whose marching-cubes polygon crosses a face twice on
// both sides of it; the dual mesher mends the double edge this would make (docs/surfaces.md).
// SES and Gaussian surfaces through the dual mesher at several spacings are closed
// 2-manifolds; SAS and vdW refuse it.
TEST(Surface, DualMesherIsManifoldOnRandomClusters) {
    std::size_t mended = 0;
    std::uint64_t state = 12345;
    auto uniform = [&state](double lo, double hi) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return lo + (hi - lo) * static_cast<double>(state >> 11) * 0x1.0p-53;
    };
    for (int cluster = 0; cluster < 3; ++cluster) {
        std::vector<std::pair<Vec3, double>> b;
        for (int i = 0; i < 150; ++i)
            b.push_back({Vec3(uniform(0, 15), uniform(0, 15), uniform(0, 15)), uniform(1.4, 1.9)});
        const Structure s = make(b);
        const std::pair<SurfaceType, double> runs[] = {
            {SurfaceType::SES, 0.5}, {SurfaceType::SES, 0.7},      {SurfaceType::SES, 1.0},
            {SurfaceType::SES, 3.0}, {SurfaceType::Gaussian, 0.5}, {SurfaceType::Gaussian, 1.5}};
        for (const auto& [type, h] : runs) {
            SurfaceOptions o;
            o.type = type;
            o.spacing = h;
            o.mesher = SurfaceMesher::Dual;
            SurfaceReport rep;
            const Mesh m = surface(s, o, &rep);
            ValidateOptions vo;
            vo.require_closed = true;
            EXPECT_NO_THROW(validate(m, vo))
                << "cluster " << cluster << " type " << static_cast<int>(type) << " spacing " << h;
            EXPECT_LE(rep.max_surface_error, 0.01 * h);
            if (type == SurfaceType::SES) {
                EXPECT_LE(ses_vertex_error(s, m, o.probe), rep.max_surface_error + 1e-12) << h;
            }
            mended += rep.doubled_edges_split;
        }
        for (SurfaceType t : {SurfaceType::SAS, SurfaceType::VdW}) {
            SurfaceOptions o;
            o.type = t;
            o.mesher = SurfaceMesher::Dual;
            EXPECT_THROW(surface(s, o), InvalidArgument);
        }
    }
    EXPECT_GT(mended, 0u) << "no double edge was mended: the test no longer covers that path";
}

TEST(Surface, GaussianIsClosedAndOnItsLevelSet) {
    const Structure s =
        make({{Vec3(0, 0, 0), 1.7}, {Vec3(2.6, 0, 0), 1.5}, {Vec3(1.2, 2.1, 0.3), 1.6}});
    SurfaceReport rep;
    run(s, SurfaceType::Gaussian, 1.4, rep);
    ASSERT_EQ(rep.components.size(), 1u);
    EXPECT_EQ(rep.components[0].euler, 2);
    EXPECT_LE(rep.max_surface_error, 0.01 * rep.spacing);
    // A single atom's Gaussian surface is its vdW sphere (level 1 at |x - c| = r).
    SurfaceReport one;
    run(make({{Vec3(0, 0, 0), 1.8}}), SurfaceType::Gaussian, 1.4, one);
    EXPECT_LT(rel(one.area, sphere_area(1.8)), 0.01);
}

TEST(Surface, ThreadsGiveTheSameMesh) {
    std::vector<std::pair<Vec3, double>> b;
    for (int i = 0; i < 40; ++i)
        b.push_back(
            {Vec3(1.3 * (i % 4), 1.4 * ((i / 4) % 3), 1.2 * (i / 12)), 1.5 + 0.1 * (i % 3)});
    const Structure s = make(b);
    // Bit for bit, for every type (vertices shared by two blocks used to differ in the last
    // bit, and the thread schedule chose which copy survived).
    for (SurfaceType type :
         {SurfaceType::SES, SurfaceType::SAS, SurfaceType::VdW, SurfaceType::Gaussian}) {
        SurfaceOptions o;
        o.type = type;
        o.threads = 1;
        SurfaceReport r1, r2;
        const Mesh m1 = surface(s, o, &r1);
        for (int run = 0; run < 2; ++run) {
            o.threads = 2;
            const Mesh m2 = surface(s, o, &r2);
            ASSERT_EQ(m1.num_vertices(), m2.num_vertices()) << static_cast<int>(type);
            EXPECT_EQ(m1.faces(), m2.faces()) << static_cast<int>(type);
            EXPECT_TRUE(m1.positions() == m2.positions()) << static_cast<int>(type);
            // The report's sums do not depend on the threads either.
            EXPECT_EQ(r1.area, r2.area) << static_cast<int>(type);
            EXPECT_EQ(r1.volume, r2.volume) << static_cast<int>(type);
            EXPECT_EQ(r1.min_angle_histogram, r2.min_angle_histogram) << static_cast<int>(type);
            ASSERT_EQ(r1.components.size(), r2.components.size()) << static_cast<int>(type);
            for (std::size_t c = 0; c < r1.components.size(); ++c) {
                EXPECT_EQ(r1.components[c].faces, r2.components[c].faces);
                EXPECT_EQ(r1.components[c].volume, r2.components[c].volume);
            }
        }
    }
}

TEST(Surface, BadOptions) {
    const Structure s = make({{Vec3(0, 0, 0), 1.8}});
    SurfaceOptions o;
    o.probe = -0.1;
    EXPECT_THROW(surface(s, o), InvalidArgument);
    o = {};
    o.spacing = -0.5;
    EXPECT_THROW(surface(s, o), InvalidArgument);
    o.spacing = std::nan("");
    EXPECT_THROW(surface(s, o), InvalidArgument);
    o = {};
    o.spacing = 1e-5;  // absurd grid: refused before allocating
    EXPECT_THROW(surface(s, o), InvalidArgument);
    o = {};
    o.type = SurfaceType::Gaussian;
    // Gaussian decay outside [0.1, 50] and level outside [0.001, 1000] (NaN too) are refused;
    // the ends are accepted.
    for (double d : {0.0, 0.05, 60.0, std::nan("")}) {
        o.gaussian_decay = d;
        EXPECT_THROW(surface(s, o), InvalidArgument) << d;
    }
    o.gaussian_decay = 2.0;
    for (double l : {0.0, 1e-20, 2e3, std::nan("")}) {
        o.gaussian_level = l;
        EXPECT_THROW(surface(s, o), InvalidArgument) << l;
    }
    for (const auto& [d, l] : {std::pair{0.1, 1.0}, {50.0, 1.0}, {2.0, 1e-3}, {2.0, 1e3}}) {
        o.gaussian_decay = d;
        o.gaussian_level = l;
        std::vector<std::string> warnings;
        o.log = [&](LogLevel level, std::string_view m) {
            if (level == LogLevel::Warning) warnings.emplace_back(m);
        };
        Mesh m;
        EXPECT_NO_THROW(m = surface(s, o)) << d << " " << l;
        // Level 1000 is above the sum anywhere (at most e^2 per atom): an empty mesh, warned.
        EXPECT_EQ(m.num_vertices() == 0, l == 1e3) << d << " " << l;
        EXPECT_EQ(warnings.size(), l == 1e3 ? 1u : 0u) << d << " " << l;
        if (l == 1e3 && !warnings.empty()) {
            EXPECT_NE(warnings[0].find("the mesh is empty"), std::string::npos) << warnings[0];
        }
    }
    o = {};
    EXPECT_THROW(surface(Structure{}, SurfaceOptions{}), InvalidArgument);
    Structure bad = s;
    bad.atoms[0].radius = -1.0;
    EXPECT_THROW(surface(bad, SurfaceOptions{}), InvalidArgument);
}

// ---------------------------------------------------------------------------------------
// Real proteins. The atoms and radii are taken from FreeSASA's own PDB output (occupancy
// column = radius used), so that both programs see the same atoms and ProtOr radii.

namespace {

const char* kTestData = "/usr/share/freesasa/test-data";

bool have_freesasa() {
    return std::system("freesasa --version > /dev/null 2>&1") == 0;
}

std::string capture(const std::string& cmd) {
    std::string out;
    FILE* f = popen(cmd.c_str(), "r");
    if (!f) return out;
    char buf[4096];
    std::size_t n;
    while ((n = fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
    pclose(f);
    return out;
}

Structure freesasa_atoms(const std::string& pdb) {
    Structure s;
    s.source = pdb;
    std::istringstream in(capture("freesasa --format=pdb " + pdb));
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind("ATOM", 0) != 0 && line.rfind("HETATM", 0) != 0) continue;
        Atom a;
        a.serial = std::stoi(line.substr(6, 5));
        a.residue_number = std::stoi(line.substr(22, 4));
        a.position = Vec3(std::stod(line.substr(30, 8)), std::stod(line.substr(38, 8)),
                          std::stod(line.substr(46, 8)));
        a.radius = std::stod(line.substr(54, 6));
        const std::string chain = line.substr(21, 1);
        auto it = std::find(s.chains.begin(), s.chains.end(), chain);
        a.chain = static_cast<Index>(it - s.chains.begin());
        if (it == s.chains.end()) s.chains.push_back(chain);
        s.atoms.push_back(a);
    }
    return s;
}

double freesasa_total(const std::string& pdb, double probe) {
    std::ostringstream cmd;
    cmd << "freesasa --lee-richards --resolution=100 --probe-radius=" << probe << " " << pdb;
    std::istringstream in(capture(cmd.str()));
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("Total", 0) == 0) return std::stod(line.substr(line.find(':') + 1));
    return std::nan("");
}

}  // namespace

class SurfaceFreeSasa : public ::testing::TestWithParam<const char*> {};

TEST_P(SurfaceFreeSasa, SasAndVdwAreaWithinHalfPercent) {
    if (!have_freesasa()) GTEST_SKIP() << "freesasa CLI not installed";
    const std::string pdb = std::string(kTestData) + "/" + GetParam();
    const Structure s = freesasa_atoms(pdb);
    ASSERT_GT(s.atoms.size(), 100u);
    for (SurfaceType t : {SurfaceType::SAS, SurfaceType::VdW}) {
        // FreeSASA refuses probe 0; 1e-9 is the vdW surface to 1e-9 A.
        const double ref = freesasa_total(pdb, t == SurfaceType::SAS ? 1.4 : 1e-9);
        ASSERT_TRUE(std::isfinite(ref));
        SurfaceReport rep;
        Mesh m = run(s, t, 1.4, rep, 0.0, true);
        EXPECT_LT(rel(rep.area, ref), 0.005) << GetParam() << " type " << static_cast<int>(t)
                                             << ": mesh " << rep.area << " FreeSASA " << ref;
        const std::size_t total = m.num_faces();
        EXPECT_LT(static_cast<double>(rep.min_angle_histogram[0]),
                  0.01 * static_cast<double>(total))
            << GetParam() << " type " << static_cast<int>(t);
        EXPECT_LE(rep.max_surface_error, 0.01 * rep.spacing);
    }
}

// A dense cluster of 30 atoms (random, at least 2 A apart): its SAS is mostly creases and
// corners, where the flat faces of a contour bridge the valleys between spheres (an area
// error that shrinks only linearly with the spacing). The crease refinement puts vertices on
// them: at the default spacing the area is within 0.45 % of FreeSASA's (it was 0.59 % short
// before edges whose split would fold had their end point moved onto the crease instead).
TEST(SurfaceCreases, DenseClusterSasAgreesWithFreeSasa) {
    if (!have_freesasa()) GTEST_SKIP() << "freesasa CLI not installed";
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> coord(-5.0, 5.0);
    std::vector<Vec3> pts;
    while (pts.size() < 30) {
        const Vec3 p(coord(rng), coord(rng), coord(rng));
        bool apart = true;
        for (const Vec3& q : pts) apart = apart && (p - q).norm() > 2.0;
        if (apart) pts.push_back(p);
    }
    const std::string pdb = ::testing::TempDir() + "/molmra_cluster30.pdb";
    {
        std::ofstream out(pdb);
        char line[1100];
        for (std::size_t i = 0; i < pts.size(); ++i) {
            std::snprintf(line, sizeof line,
                          "ATOM  %5zu  CA  ALA A%4zu    %8.3f%8.3f%8.3f  1.00  0.00           C\n",
                          i + 1, i + 1, pts[i].x(), pts[i].y(), pts[i].z());
            out << line;
        }
        out << "END\n";
    }
    const Structure s = freesasa_atoms(pdb);
    ASSERT_EQ(s.atoms.size(), 30u);
    const double ref = freesasa_total(pdb, 1.4);
    ASSERT_TRUE(std::isfinite(ref));
    SurfaceReport rep;
    const Mesh m = run(s, SurfaceType::SAS, 1.4, rep, 0.0, true);
    EXPECT_LT(rel(rep.area, ref), 0.0045) << "mesh " << rep.area << " FreeSASA " << ref;
    EXPECT_LT(static_cast<double>(rep.min_angle_histogram[0]),
              0.01 * static_cast<double>(m.num_faces()));
    std::remove(pdb.c_str());
}

TEST_P(SurfaceFreeSasa, SesManifoldAndQuality) {
    if (!have_freesasa()) GTEST_SKIP() << "freesasa CLI not installed";
    const std::string pdb = std::string(kTestData) + "/" + GetParam();
    const Structure s = freesasa_atoms(pdb);
    SurfaceReport rep;
    Mesh m = run(s, SurfaceType::SES, 1.4, rep);
    ASSERT_GE(rep.components.size(), 1u);
    for (const auto& c : rep.components) EXPECT_FALSE(c.cavity);
    EXPECT_LT(static_cast<double>(rep.min_angle_histogram[0]),
              0.01 * static_cast<double>(m.num_faces()));
    EXPECT_LE(rep.max_surface_error, 0.01 * rep.spacing);
    EXPECT_LE(ses_vertex_error(s, m, 1.4), rep.max_surface_error + 1e-12);
    // The SES lies between the vdW and the SAS surfaces.
    SurfaceReport sas;
    run(s, SurfaceType::SAS, 1.4, sas);
    EXPECT_LT(rep.area, sas.area);
}

INSTANTIATE_TEST_SUITE_P(Proteins, SurfaceFreeSasa,
                         ::testing::Values("1ubq.pdb", "1d3z.pdb", "1a0q.pdb"));

// can_flip() answers as flip() would, without changing the mesh: the clean-up plans its
// flips in parallel with it.
namespace {
// An editor holding mesh m (no priorities, no sphere tags), not built.
detail::MeshEditor editor_of(const Mesh& m) {
    detail::MeshEditor ed;
    for (Index v = 0; v < m.num_vertices(); ++v) ed.P.push_back(m.position(v));
    ed.F = m.faces();
    ed.prio.assign(ed.P.size(), 0);
    ed.tag.assign(ed.P.size(), {kInvalid, kInvalid});
    return ed;
}
}  // namespace

TEST(Surface, CanFlipAgreesWithFlip) {
    detail::MeshEditor base = editor_of(make_noisy_sphere(2, 0.3, 7));
    base.build();
    const double min_dot = std::cos(30.0 * kPi / 180.0);
    int flips = 0, refusals = 0;
    for (Index f = 0; f < base.F.size(); ++f)
        for (int e = 0; e < 3; ++e) {
            detail::MeshEditor ed = base;
            const bool can = ed.can_flip(f, e, min_dot);
            EXPECT_EQ(ed.F, base.F);  // nothing changed
            EXPECT_EQ(ed.flip(f, e, min_dot), can) << f << " " << e;
            (can ? flips : refusals)++;
        }
    EXPECT_GT(flips, 10);  // both answers occur
    EXPECT_GT(refusals, 10);
    EXPECT_FALSE(detail::MeshEditor{}.can_flip(0, 0, min_dot));  // not built
}

// The editor's vertex-face lists, built by several threads, are those of one thread: each
// vertex's faces in increasing order.
TEST(Surface, EditorAdjacencyIsTheSameWithThreads) {
    detail::MeshEditor one = editor_of(make_noisy_sphere(3, 0.3, 11));
    detail::MeshEditor three = one;
    three.threads = 3;
    one.build();
    three.build();
    std::size_t total = 0;
    for (Index v = 0; v < one.P.size(); ++v) {
        const auto a = one.faces_of(v), b = three.faces_of(v);
        const std::vector<Index> fa(a.begin(), a.end()), fb(b.begin(), b.end());
        EXPECT_EQ(fa, fb) << v;
        EXPECT_TRUE(std::is_sorted(fa.begin(), fa.end())) << v;
        for (Index f : fa) EXPECT_TRUE(one.F[f][0] == v || one.F[f][1] == v || one.F[f][2] == v);
        total += fa.size();
    }
    EXPECT_EQ(total, 3 * one.F.size());
}

// mark_enclosed(): a positive piece inside the outer surface is a cavity; one outside, or a
// ligand inside a closed pocket (its ray crosses the pocket's wall and the outer surface),
// stays outer.
TEST(Surface, EnclosedPiecesAreCavities) {
    struct Piece {
        double radius;
        Vec3 centre;
        bool inward;
    };
    auto classify = [](const std::vector<Piece>& pieces) {
        std::vector<Vec3> P;
        std::vector<Face> F;
        std::vector<Index> comp_of, first;
        std::vector<SurfaceComponent> comps;
        for (std::size_t c = 0; c < pieces.size(); ++c) {
            const Mesh m = make_icosphere(3, pieces[c].radius);
            const Index base = static_cast<Index>(P.size());
            first.push_back(base);
            for (Index v = 0; v < m.num_vertices(); ++v) {
                P.push_back(m.position(v) + pieces[c].centre);
                comp_of.push_back(static_cast<Index>(c));
            }
            for (Face t : m.faces()) {
                if (pieces[c].inward) std::swap(t[1], t[2]);
                F.push_back({t[0] + base, t[1] + base, t[2] + base});
            }
            SurfaceComponent sc;
            sc.area = 4.0 * kPi * pieces[c].radius * pieces[c].radius;
            sc.cavity = pieces[c].inward;  // as by the sign of the volume
            comps.push_back(sc);
        }
        const detail::RayParity rays(
            [&] {
                std::vector<Vec3> o;
                for (Index v : first) o.push_back(P[v]);
                return o;
            }(),
            0.5);
        std::vector<std::uint32_t> hits(rays.size(), 0);
        std::vector<char> doubt(rays.size(), 0);
        for (const Face& t : F)
            rays.face(P[t[0]], P[t[1]], P[t[2]], comp_of[t[0]], hits.data(), doubt.data());
        detail::mark_enclosed(hits, doubt, comps);
        std::vector<bool> cavity;
        for (const SurfaceComponent& c : comps) cavity.push_back(c.cavity);
        return cavity;
    };
    // Outer sphere; a bubble inside it; a piece outside; a closed pocket with a ligand in it.
    EXPECT_EQ(classify({{10, Vec3(0, 0, 0), false},
                        {1, Vec3(3, 0.5, 0.2), false},
                        {1, Vec3(20, 0, 0), false}}),
              (std::vector<bool>{false, true, false}));
    EXPECT_EQ(classify({{10, Vec3(0, 0, 0), false},
                        {5, Vec3(0.3, 0.1, 0), true},
                        {1, Vec3(0.5, 0.2, 0.1), false}}),
              (std::vector<bool>{false, true, false}));
    // Real pieces: 1ubq's vdW surface has one outer component (it had a second of 0.04 A^2).
    if (have_freesasa()) {
        const Structure s = freesasa_atoms(std::string(kTestData) + "/1ubq.pdb");
        SurfaceReport rep;
        run(s, SurfaceType::VdW, 1.4, rep);
        std::size_t outer = 0;
        for (const SurfaceComponent& c : rep.components) outer += !c.cavity;
        EXPECT_EQ(outer, 1u);
    }
}

// Several vertices projected onto one point (a corner where three vdW spheres meet) form a
// patch of zero-area faces. Collapses must be able to merge them one at a time: a collapse
// may leave a face of zero area as it was (before the fix every such collapse was refused
// and 3p3w's vdW surface failed validation with 12 degenerate faces).
TEST(Surface, CoincidentVerticesCollapse) {
    detail::MeshEditor ed;
    const int n = 6;
    const Vec3 apex(0, 0, 1);
    for (int i = 0; i < n; ++i) {
        const double t = 2.0 * kPi * i / n;
        ed.P.push_back(Vec3(std::cos(t), std::sin(t), 0.0));  // ring 0..5
    }
    for (int i = 0; i < n; ++i) ed.P.push_back(apex);  // coincident ring 6..11
    ed.P.push_back(apex);                              // coincident centre 12
    ed.P.push_back(Vec3(0, 0, -1));                    // bottom 13
    for (int i = 0; i < n; ++i) {
        const Index r0 = static_cast<Index>(i), r1 = static_cast<Index>((i + 1) % n);
        const Index c0 = r0 + n, c1 = r1 + n;
        ed.F.push_back({13, r1, r0});
        ed.F.push_back({r0, r1, c1});
        ed.F.push_back({r0, c1, c0});
        ed.F.push_back({c0, c1, 12});
    }
    ed.prio.assign(ed.P.size(), 0);
    ed.tag.assign(ed.P.size(), {kInvalid, kInvalid});
    ed.build();
    // Merge the coincident vertices: the centre first, then around the ring.
    EXPECT_TRUE(ed.collapse(12, 6, 0.0));
    for (int round = 0; round < 4; ++round)
        for (Index a = 7; a < 12; ++a)
            if (ed.alive_vertex(a)) ed.collapse(a, 6, 0.0);
    std::vector<Index> keep;
    ed.compact(keep);
    // In place and in order: the surviving vertices keep their order and move down.
    ASSERT_EQ(keep.size(), 14u);
    Index next = 0;
    for (Index v = 0; v < keep.size(); ++v) {
        EXPECT_EQ(keep[v] == kInvalid, v > 6 && v < 13) << v;  // the merged copies
        if (keep[v] == kInvalid) continue;
        EXPECT_EQ(keep[v], next++);
    }
    EXPECT_EQ(ed.P.size(), next);
    EXPECT_TRUE(ed.P[keep[13]].isApprox(Vec3(0, 0, -1)));
    Mesh m;
    m.resize_vertices(static_cast<Index>(ed.P.size()));
    for (std::size_t v = 0; v < ed.P.size(); ++v) m.set_position(static_cast<Index>(v), ed.P[v]);
    for (const Face& t : ed.F) m.add_face(t[0], t[1], t[2]);
    ValidateOptions vo;
    vo.require_closed = true;
    EXPECT_NO_THROW(validate(m, vo));
    EXPECT_EQ(m.num_vertices(), 8u);  // a hexagonal bipyramid
}
