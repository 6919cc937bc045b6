#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <molmra/error.hpp>
#include <molmra/shapes.hpp>

#include "test_util.hpp"

using namespace molmra;

namespace {

constexpr double kPi = test::kPi;
using test::signed_volume;

double area(const Mesh& m) {
    double a = 0.0;
    for (const Face& f : m.faces())
        a +=
            0.5 *
            (m.position(f[1]) - m.position(f[0])).cross(m.position(f[2]) - m.position(f[0])).norm();
    return a;
}

// Smallest angle of any face, in degrees.
double min_angle(const Mesh& m) {
    double best = 180.0;
    for (const Face& f : m.faces())
        for (int i = 0; i < 3; ++i) {
            const Vec3 a = m.position(f[i]), b = m.position(f[(i + 1) % 3]),
                       c = m.position(f[(i + 2) % 3]);
            const double cosang = (b - a).normalized().dot((c - a).normalized());
            best = std::min(best, std::acos(std::clamp(cosang, -1.0, 1.0)) * 180.0 / kPi);
        }
    return best;
}

// Every face's normal points away from the origin (for star-shaped surfaces).
bool faces_point_away_from_origin(const Mesh& m) {
    for (const Face& f : m.faces()) {
        const Vec3 a = m.position(f[0]), b = m.position(f[1]), c = m.position(f[2]);
        if ((b - a).cross(c - a).dot(a + b + c) <= 0.0) return false;
    }
    return true;
}

}  // namespace

TEST(Shapes, IcosphereCounts) {
    for (int s = 0; s <= 5; ++s) {
        const Mesh m = make_icosphere(s);
        const Index expected = static_cast<Index>(10 * (1u << (2 * s)) + 2);
        EXPECT_EQ(m.num_vertices(), expected) << "s = " << s;
        EXPECT_EQ(m.num_faces(), 2 * expected - 4) << "s = " << s;
        const TopologyReport r = analyze(m);
        EXPECT_EQ(r.euler(), 2);
        EXPECT_EQ(r.components, 1u);
        EXPECT_EQ(r.border_edges, 0u);
        EXPECT_NO_THROW(validate(m, {.require_closed = true}));
        EXPECT_GT(signed_volume(m), 0.0);
        EXPECT_TRUE(faces_point_away_from_origin(m));
    }
}

TEST(Shapes, IcosphereGeometry) {
    const double radius = 2.5;
    const Mesh m = make_icosphere(5, radius);
    for (Index v = 0; v < m.num_vertices(); ++v) ASSERT_NEAR(m.position(v).norm(), radius, 1e-12);
    EXPECT_NEAR(area(m), 4.0 * kPi * radius * radius, 4.0 * kPi * radius * radius * 2e-3);
    EXPECT_NEAR(signed_volume(m), 4.0 / 3.0 * kPi * radius * radius * radius,
                4.0 * radius * radius * radius * 5e-3);
    EXPECT_GT(min_angle(m), 30.0);
}

TEST(Shapes, IcosphereRejectsBadArguments) {
    EXPECT_THROW(make_icosphere(-1), InvalidArgument);
    EXPECT_THROW(make_icosphere(13), InvalidArgument);
    EXPECT_THROW(make_icosphere(2, 0.0), InvalidArgument);
}

TEST(Shapes, NoisySphere) {
    const Mesh m = make_noisy_sphere(4, 0.1, 7, 3.0);
    EXPECT_EQ(m.num_vertices(), 2562u);
    EXPECT_EQ(analyze(m).euler(), 2);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_TRUE(faces_point_away_from_origin(m));
    double lo = 1e9, hi = 0.0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        lo = std::min(lo, m.position(v).norm());
        hi = std::max(hi, m.position(v).norm());
    }
    EXPECT_GE(lo, 3.0 * 0.9 - 1e-12);
    EXPECT_LE(hi, 3.0 * 1.1 + 1e-12);
    EXPECT_GT(hi - lo, 3.0 * 0.15);  // the noise is really there
    // Deterministic for a seed, different across seeds.
    const Mesh same = make_noisy_sphere(4, 0.1, 7, 3.0);
    const Mesh other = make_noisy_sphere(4, 0.1, 8, 3.0);
    EXPECT_EQ(m.positions(), same.positions());
    EXPECT_NE(m.positions(), other.positions());
    EXPECT_THROW(make_noisy_sphere(2, 1.0), InvalidArgument);
    EXPECT_THROW(make_noisy_sphere(2, -0.1), InvalidArgument);
}

TEST(Shapes, Blob) {
    const Mesh m = make_blob(5, 3, 20.0);
    EXPECT_EQ(m.num_vertices(), 10242u);
    EXPECT_EQ(analyze(m).euler(), 2);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_TRUE(faces_point_away_from_origin(m));
    EXPECT_GT(signed_volume(m), 0.0);
    // Both bulges and dents.
    double lo = 1e9, hi = 0.0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        lo = std::min(lo, m.position(v).norm());
        hi = std::max(hi, m.position(v).norm());
    }
    EXPECT_LT(lo, 20.0 * 0.95);
    EXPECT_GT(hi, 20.0 * 1.05);
    EXPECT_GT(lo, 0.0);
    EXPECT_EQ(make_blob(5, 3, 20.0).positions(), m.positions());
    EXPECT_NE(make_blob(5, 4, 20.0).positions(), m.positions());
}

TEST(Shapes, BlobLargeIsFast) {
    const auto t0 = std::chrono::steady_clock::now();
    const Mesh m = make_blob(7);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(m.num_vertices(), 10u * 16384u + 2u);
    EXPECT_EQ(m.num_faces(), 2u * m.num_vertices() - 4u);
    // Generous bound: the tests may run in a Debug build.
    EXPECT_LT(seconds, 20.0);
}

TEST(Shapes, Torus) {
    const double R = 2.0, r = 0.7;
    const Mesh m = make_torus(96, 48, R, r);
    EXPECT_EQ(m.num_vertices(), 96u * 48u);
    EXPECT_EQ(m.num_faces(), 2u * 96u * 48u);
    const TopologyReport t = analyze(m);
    EXPECT_EQ(t.euler(), 0);
    EXPECT_EQ(t.components, 1u);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_GT(signed_volume(m), 0.0);
    EXPECT_NEAR(area(m), 4.0 * kPi * kPi * R * r, 4.0 * kPi * kPi * R * r * 3e-3);
    EXPECT_NEAR(signed_volume(m), 2.0 * kPi * kPi * R * r * r, 2.0 * kPi * kPi * R * r * r * 5e-3);
    // Small grids are valid too.
    EXPECT_NO_THROW(validate(make_torus(3, 3), {.require_closed = true}));
    EXPECT_THROW(make_torus(2, 8), InvalidArgument);
    EXPECT_THROW(make_torus(8, 8, 1.0, 1.0), InvalidArgument);
}

TEST(Shapes, DoubleTorus) {
    Index previous = 0;
    for (int res : {8, 9, 12, 16, 31, 64}) {
        const Mesh m = make_double_torus(res);
        const TopologyReport t = analyze(m);
        EXPECT_EQ(t.euler(), -2) << "resolution " << res;
        EXPECT_EQ(t.components, 1u);
        EXPECT_EQ(t.isolated_vertices, 0u);
        EXPECT_NO_THROW(validate(m, {.require_closed = true})) << "resolution " << res;
        EXPECT_GT(signed_volume(m), 0.0);
        EXPECT_GT(min_angle(m), 10.0) << "resolution " << res;
        EXPECT_GT(m.num_vertices(), previous);
        previous = m.num_vertices();
    }
    // Vertex count grows quadratically with the resolution.
    const double ratio = static_cast<double>(make_double_torus(64).num_vertices()) /
                         make_double_torus(32).num_vertices();
    EXPECT_NEAR(ratio, 4.0, 0.5);
    EXPECT_THROW(make_double_torus(7), InvalidArgument);
}

TEST(Shapes, Patch) {
    const Mesh m = make_patch(20, 0.3);
    EXPECT_EQ(m.num_vertices(), 21u * 21u);
    EXPECT_EQ(m.num_faces(), 2u * 20u * 20u);
    const TopologyReport t = analyze(m);
    EXPECT_EQ(t.euler(), 1);
    EXPECT_EQ(t.border_edges, 80u);
    EXPECT_NO_THROW(validate(m));
    EXPECT_THROW(validate(m, {.require_closed = true}), MeshError);
    // Normals point up.
    for (const Face& f : m.faces()) {
        const Vec3 n =
            (m.position(f[1]) - m.position(f[0])).cross(m.position(f[2]) - m.position(f[0]));
        ASSERT_GT(n.z(), 0.0);
    }
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const Vec3 p = m.position(v);
        ASSERT_NEAR(p.z(), 0.3 * std::sin(p.x()) * std::cos(p.y()), 1e-12);
    }
    EXPECT_NO_THROW(validate(make_patch(1)));
    EXPECT_THROW(make_patch(0), InvalidArgument);
}

TEST(Shapes, MergeMeshes) {
    Mesh a = make_icosphere(2);
    Mesh b = make_torus(12, 8);
    a.add_attribute("charge");
    b.add_attribute("charge");
    for (Index v = 0; v < a.num_vertices(); ++v) a.attribute("charge").data[v] = 1.0;
    for (Index v = 0; v < b.num_vertices(); ++v) b.attribute("charge").data[v] = 2.0;
    const Mesh m = merge_meshes(a, b);
    EXPECT_EQ(m.num_vertices(), a.num_vertices() + b.num_vertices());
    EXPECT_EQ(m.num_faces(), a.num_faces() + b.num_faces());
    const TopologyReport t = analyze(m);
    EXPECT_EQ(t.components, 2u);
    EXPECT_EQ(t.euler(), 2);
    EXPECT_NO_THROW(validate(m));
    EXPECT_EQ(m.position(a.num_vertices()), b.position(0));
    EXPECT_EQ(m.attribute("charge").data[a.num_vertices() - 1], 1.0);
    EXPECT_EQ(m.attribute("charge").data[a.num_vertices()], 2.0);
    EXPECT_EQ(m.faces()[a.num_faces()][0], b.faces()[0][0] + a.num_vertices());

    // Attributes must match by name.
    Mesh c = make_icosphere(1);
    EXPECT_THROW(merge_meshes(a, c), InvalidArgument);
    c.add_attribute("other");
    EXPECT_THROW(merge_meshes(a, c), InvalidArgument);
}
