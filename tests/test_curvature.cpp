// Discrete curvatures against closed forms on spheres, ellipsoids, tori and a height field.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <molmra/curvature.hpp>
#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/shapes.hpp>
#include <molmra/structure.hpp>
#include <molmra/surface.hpp>
#include <string>
#include <vector>

using namespace molmra;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Exact {
    double H, K;
};

// Mean (over vertices) and maximum absolute error of H and K against @p exact.
struct Errors {
    double mean_H = 0, max_H = 0, mean_K = 0, max_K = 0;
};
Errors errors(const Mesh& m, const Curvature& c, const std::function<Exact(const Vec3&)>& exact) {
    Errors e;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const Exact x = exact(m.position(v));
        const double dh = std::abs(c.mean[v] - x.H), dk = std::abs(c.gaussian[v] - x.K);
        e.mean_H += dh;
        e.mean_K += dk;
        e.max_H = std::max(e.max_H, dh);
        e.max_K = std::max(e.max_K, dk);
    }
    e.mean_H /= m.num_vertices();
    e.mean_K /= m.num_vertices();
    return e;
}

double total_area(const Mesh& m) {
    double a = 0.0;
    for (const Face& f : m.faces()) {
        const Vec3 p = m.position(f[0]);
        a += 0.5 * (m.position(f[1]) - p).cross(m.position(f[2]) - p).norm();
    }
    return a;
}

Mesh ellipsoid(int subdivisions, const Vec3& axes) {
    Mesh m = make_icosphere(subdivisions, 1.0);
    for (Index v = 0; v < m.num_vertices(); ++v)
        m.set_position(v, m.position(v).cwiseProduct(axes));
    return m;
}

// Ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 with outward normals: K = 1 / (a b c h^2)^2 and
// H = (a^2 + b^2 + c^2 - |x|^2) / (2 (a b c)^2 h^3), h^2 = x^2/a^4 + y^2/b^4 + z^2/c^4.
Exact ellipsoid_curvature(const Vec3& x, const Vec3& ax) {
    const double a2 = ax.x() * ax.x(), b2 = ax.y() * ax.y(), c2 = ax.z() * ax.z();
    const double h2 =
        x.x() * x.x() / (a2 * a2) + x.y() * x.y() / (b2 * b2) + x.z() * x.z() / (c2 * c2);
    const double abc2 = a2 * b2 * c2;
    return {(a2 + b2 + c2 - x.squaredNorm()) / (2.0 * abc2 * std::pow(h2, 1.5)),
            1.0 / (abc2 * h2 * h2)};
}

}  // namespace

TEST(Curvature, SphereConvergesToOneOverR) {
    const double R = 2.0;
    double last_H = 1e300, last_K = 1e300;
    for (int s = 2; s <= 6; ++s) {
        const Mesh m = make_icosphere(s, R);
        const Curvature c = curvature(m);
        const Errors e = errors(m, c, [&](const Vec3&) { return Exact{1.0 / R, 1.0 / (R * R)}; });
        std::printf("sphere s=%d V=%u: mean|dH|*R %.3e max %.3e, mean|dK|*R^2 %.3e max %.3e\n", s,
                    m.num_vertices(), e.mean_H * R, e.max_H * R, e.mean_K * R * R, e.max_K * R * R);
        // Each subdivision halves the edge length: second-order convergence quarters the error.
        if (s > 2) {
            EXPECT_GT(std::log2(last_H / e.max_H), 1.8) << s;
            EXPECT_GT(std::log2(last_K / e.max_K), 1.8) << s;
        }
        last_H = e.max_H;
        last_K = e.max_K;
        for (Index v = 0; v < m.num_vertices(); ++v) {
            EXPECT_GT(c.shape_index[v], 0.9);
            EXPECT_NEAR(c.k1[v], c.k2[v], 0.05 / R);
        }
    }
    EXPECT_LT(last_H * R, 1e-6);
    EXPECT_LT(last_K * R * R, 1e-4);
}

TEST(Curvature, GaussBonnetAndAreasAreExact) {
    struct Case {
        const char* name;
        Mesh mesh;
        long long chi;
    };
    const Case cases[] = {{"icosphere", make_icosphere(3), 2},
                          {"noisy sphere", make_noisy_sphere(4, 0.2), 2},
                          {"torus", make_torus(40, 16), 0},
                          {"double torus", make_double_torus(12), -2},
                          {"blob", make_blob(4), 2}};
    for (const Case& k : cases) {
        const Curvature c = curvature(k.mesh, CurvatureOptions{.border_from_neighbours = false});
        double total = 0.0, area = 0.0;
        for (Index v = 0; v < k.mesh.num_vertices(); ++v) {
            total += c.gaussian[v] * c.area[v];
            area += c.area[v];
        }
        EXPECT_NEAR(total, 2.0 * kPi * static_cast<double>(k.chi), 1e-9) << k.name;
        EXPECT_NEAR(area, total_area(k.mesh), 1e-9 * area) << k.name;
    }
}

TEST(Curvature, EllipsoidErrorFallsWithRefinement) {
    const Vec3 axes(3.0, 2.0, 1.5);
    double last = 1e300;
    for (int s = 3; s <= 6; ++s) {
        const Mesh m = ellipsoid(s, axes);
        const Errors e =
            errors(m, curvature(m), [&](const Vec3& x) { return ellipsoid_curvature(x, axes); });
        std::printf("ellipsoid s=%d V=%u: mean|dH| %.3e max %.3e, mean|dK| %.3e max %.3e\n", s,
                    m.num_vertices(), e.mean_H, e.max_H, e.mean_K, e.max_K);
        // The mean error converges at order 1.5 or better; the maximum does not (the
        // cotangent formula is not pointwise consistent at the icosahedron's valence-5
        // vertices on a non-spherical surface, a known limit of the method).
        if (s > 3) {
            EXPECT_GT(std::log2(last / e.mean_H), 1.5) << s;
        }
        last = e.mean_H;
    }
    EXPECT_LT(last, 1e-4);
}

TEST(Curvature, TorusMatchesClosedForm) {
    const double R = 2.0, r = 0.7;
    double last_H = 1e300, last_K = 1e300;
    for (int k = 1; k <= 8; k *= 2) {
        const int nu = 48 * k, nv = 16 * k;
        const Mesh m = make_torus(nu, nv, R, r);
        const Curvature c = curvature(m);
        // Vertex (i, j) = i * nv + j at minor angle 2 pi j / nv.
        double eH = 0.0, eK = 0.0;
        for (Index v = 0; v < m.num_vertices(); ++v) {
            const double t = 2.0 * kPi * static_cast<double>(v % static_cast<Index>(nv)) / nv;
            const double K = std::cos(t) / (r * (R + r * std::cos(t)));
            const double H = (R + 2.0 * r * std::cos(t)) / (2.0 * r * (R + r * std::cos(t)));
            eH = std::max(eH, std::abs(c.mean[v] - H));
            eK = std::max(eK, std::abs(c.gaussian[v] - K));
        }
        std::printf("torus %dx%d: max|dH| %.3e, max|dK| %.3e\n", nu, nv, eH, eK);
        // First order on this grid of split quads (its diagonals make the triangles
        // anisotropic): the maximum error halves when the resolution doubles.
        if (k > 1) {
            EXPECT_GT(std::log2(last_H / eH), 0.9) << nu;
            EXPECT_GT(std::log2(last_K / eK), 0.9) << nu;
        }
        last_H = eH;
        last_K = eK;
    }
    EXPECT_LT(last_H, 5e-3);
    EXPECT_LT(last_K, 5e-3);
}

TEST(Curvature, HeightFieldInteriorAndBorder) {
    // z = a sin(x) cos(y), upward normals: H and K of a graph.
    const double a = 0.2;
    auto exact = [&](const Vec3& p) {
        const double x = p.x(), y = p.y();
        const double fx = a * std::cos(x) * std::cos(y), fy = -a * std::sin(x) * std::sin(y);
        const double fxx = -a * std::sin(x) * std::cos(y), fyy = -a * std::sin(x) * std::cos(y);
        const double fxy = -a * std::cos(x) * std::sin(y);
        const double g = 1.0 + fx * fx + fy * fy;
        // Mean curvature with the upward normal: positive where the graph is convex upward
        // (a cap seen from above), so H = -div(grad f / sqrt(g)) / 2.
        const double H = -((1 + fy * fy) * fxx - 2 * fx * fy * fxy + (1 + fx * fx) * fyy) /
                         (2.0 * std::pow(g, 1.5));
        return Exact{H, (fxx * fyy - fxy * fxy) / (g * g)};
    };
    double last = 1e300;
    for (int n = 32; n <= 256; n *= 2) {
        const Mesh m = make_patch(n, a);
        const Curvature c = curvature(m);
        double e = 0.0;
        for (Index v = 0; v < m.num_vertices(); ++v) {
            ASSERT_TRUE(std::isfinite(c.mean[v]) && std::isfinite(c.gaussian[v]) &&
                        std::isfinite(c.shape_index[v]));
            const Index i = v % static_cast<Index>(n + 1), j = v / static_cast<Index>(n + 1);
            if (i == 0 || j == 0 || i == static_cast<Index>(n) || j == static_cast<Index>(n))
                continue;
            e = std::max(e, std::abs(c.mean[v] - exact(m.position(v)).H));
        }
        std::printf("height field n=%d: interior max|dH| %.3e\n", n, e);
        if (n > 32) {
            EXPECT_GT(std::log2(last / e), 1.8) << n;  // second order
        }
        last = e;
    }
    EXPECT_LT(last, 1e-4);
}

TEST(Curvature, OrientationFlipsSigns) {
    Mesh m = make_noisy_sphere(3, 0.1);
    const Curvature c = curvature(m);
    for (Face& f : m.faces()) std::swap(f[1], f[2]);
    const Curvature d = curvature(m);
    for (Index v = 0; v < m.num_vertices(); ++v) {
        EXPECT_DOUBLE_EQ(d.mean[v], -c.mean[v]);
        EXPECT_DOUBLE_EQ(d.gaussian[v], c.gaussian[v]);
        EXPECT_NEAR(d.shape_index[v], -c.shape_index[v], 1e-12);
        EXPECT_NEAR(d.curvedness[v], c.curvedness[v], 1e-12);
    }
}

TEST(Curvature, AttributesSurviveDecomposeAndExactReconstruct) {
    Mesh m = make_blob(4);
    add_curvature_attributes(m);
    validate(m);
    for (const char* name : {"curvature_mean", "curvature_gaussian", "curvature_k1", "curvature_k2",
                             "shape_index", "curvedness"})
        ASSERT_TRUE(m.has_attribute(name)) << name;
    add_curvature_attributes(m);  // replaces, does not duplicate
    EXPECT_EQ(m.attributes().size(), 7u);
    const Mesh back = reconstruct(decompose(m, {}), {});
    const double diag = m.bbox_diagonal();
    for (const char* name : {"curvature_mean", "shape_index"}) {
        const auto& x = m.attribute(name).data;
        const auto& y = back.attribute(name).data;
        ASSERT_EQ(x.size(), y.size());
        double scale = 0.0, err = 0.0;
        for (std::size_t i = 0; i < x.size(); ++i) {
            scale = std::max(scale, std::abs(x[i]));
            err = std::max(err, std::abs(x[i] - y[i]));
        }
        EXPECT_LE(err, 1e-12 * std::max(scale, diag)) << name;
    }
}

// The area floor on a real solvent-excluded surface (1ubq at the default 0.5 A): its cusps
// have clusters of tiny triangles where the one-vertex formulas give |K| up to ~1e7 per
// square Angstrom; with the floor the values stay within those of a molecular surface's
// sharpest features. On a mesh without small vertices (an icosphere) nothing changes.
TEST(Curvature, AreaFloorTamesTinyTriangleClusters) {
    const Structure s = read_structure(std::string(MOLMRA_TEST_DATA) + "/structures/1ubq.cif");
    // Marching tetrahedra leave clusters of tiny triangles after the clean-up; the default
    // (dual) SES mesher does not, so its raw curvature needs no floor.
    SurfaceOptions tetra;
    tetra.mesher = SurfaceMesher::Tetra;
    const Mesh m = surface(s, tetra);
    CurvatureOptions off;
    off.min_area_fraction = 0.0;
    {
        const Curvature dual = curvature(surface(s, SurfaceOptions{}), off);
        double kmax = 0.0;
        for (double v : dual.gaussian) kmax = std::max(kmax, std::abs(v));
        EXPECT_LT(kmax, 1e3);
    }
    const Curvature raw = curvature(m, off), c = curvature(m);
    auto max_abs = [](const std::vector<double>& x) {
        double r = 0.0;
        for (double v : x) r = std::max(r, std::abs(v));
        return r;
    };
    EXPECT_GT(max_abs(raw.gaussian), 1e4);
    EXPECT_LT(max_abs(c.gaussian), 1e3);
    EXPECT_LT(max_abs(c.mean), 30.0);
    EXPECT_EQ(c.area, raw.area);
    // The floor changes few vertices (1ubq: about 0.6 %).
    std::size_t changed = 0;
    for (std::size_t v = 0; v < c.mean.size(); ++v) changed += c.mean[v] != raw.mean[v];
    EXPECT_LT(changed, c.mean.size() / 50);

    const Mesh ico = make_icosphere(4, 5.0);
    const Curvature i0 = curvature(ico, off), i1 = curvature(ico);
    EXPECT_EQ(i0.mean, i1.mean);
    EXPECT_EQ(i0.gaussian, i1.gaussian);
    CurvatureOptions bad;
    bad.min_area_fraction = 2.0;
    EXPECT_THROW(curvature(ico, bad), InvalidArgument);
}

TEST(Curvature, RejectsInvalidMeshes) {
    Mesh m = make_icosphere(1);
    m.faces()[0] = {0, 0, 1};
    EXPECT_THROW(curvature(m), MeshError);
}
