#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <molmra/error.hpp>
#include <molmra/prepare.hpp>
#include <molmra/shapes.hpp>
#include <random>
#include <string>
#include <vector>

#include "test_util.hpp"

using namespace molmra;

namespace {

constexpr double kPi = test::kPi;
using test::signed_volume;

// A triangle soup: every face gets its own three vertices (all attributes copied), faces
// optionally shuffled and flipped at random.
Mesh soup(const Mesh& m, std::uint32_t seed, bool shuffle, double flip_probability = 0.0) {
    std::vector<Face> faces = m.faces();
    std::mt19937 rng(seed);
    if (shuffle) std::shuffle(faces.begin(), faces.end(), rng);
    Mesh s;
    for (const auto& a : m.attributes())
        if (a.name != "position") s.add_attribute(a.name, a.width, a.type);
    s.resize_vertices(static_cast<Index>(faces.size() * 3));
    for (std::size_t i = 0; i < faces.size(); ++i) {
        Face f = faces[i];
        if (flip_probability > 0.0 &&
            std::uniform_real_distribution<double>(0, 1)(rng) < flip_probability)
            std::swap(f[1], f[2]);
        for (int c = 0; c < 3; ++c) {
            const Index v = static_cast<Index>(3 * i + c);
            for (std::size_t k = 0; k < m.attributes().size(); ++k) {
                const Attribute& src = m.attributes()[k];
                Attribute& dst = s.attributes()[k];
                for (int w = 0; w < src.width; ++w) dst.at(v)[w] = src.at(f[c])[w];
            }
        }
        s.add_face(static_cast<Index>(3 * i), static_cast<Index>(3 * i + 1),
                   static_cast<Index>(3 * i + 2));
    }
    return s;
}

// Every face's normal points away from @p centre (star-shaped closed surfaces).
bool outward_from(const Mesh& m, const Vec3& centre) {
    for (const Face& f : m.faces()) {
        const Vec3 a = m.position(f[0]), b = m.position(f[1]), c = m.position(f[2]);
        if ((b - a).cross(c - a).dot((a + b + c) / 3.0 - centre) <= 0.0) return false;
    }
    return true;
}

// Adds triangle (a, b, c) with its normal pointing away from @p centre.
void add_outward(Mesh& m, Index a, Index b, Index c, const Vec3& centre) {
    const Vec3 pa = m.position(a), pb = m.position(b), pc = m.position(c);
    if ((pb - pa).cross(pc - pa).dot((pa + pb + pc) / 3.0 - centre) < 0.0) std::swap(b, c);
    m.add_face(a, b, c);
}

// Appends an axis-aligned cube [lo, lo + size]^3 (8 vertices, 12 outward faces).
void add_cube(Mesh& m, const Vec3& lo, double size) {
    const Index first = m.num_vertices();
    for (int i = 0; i < 8; ++i) m.add_vertex(lo + size * Vec3(i & 1, (i >> 1) & 1, (i >> 2) & 1));
    const Vec3 centre = lo + Vec3::Constant(0.5 * size);
    // Each side: the four corners with one coordinate fixed, in cyclic order.
    for (int axis = 0; axis < 3; ++axis)
        for (int side = 0; side < 2; ++side) {
            const int u = (axis + 1) % 3, w = (axis + 2) % 3;
            auto corner = [&](int bu, int bw) {
                return first + static_cast<Index>((side << axis) | (bu << u) | (bw << w));
            };
            const Index q[4] = {corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)};
            add_outward(m, q[0], q[1], q[2], centre);
            add_outward(m, q[0], q[2], q[3], centre);
        }
}

// A closed cone with apex @p apex (an existing vertex), base circle of @p n vertices at
// @p base_centre (radius @p radius, in the plane z = base_centre.z()) and a base cap.
void add_cone(Mesh& m, Index apex, const Vec3& base_centre, double radius, int n) {
    const Index first = m.num_vertices();
    for (int i = 0; i < n; ++i) {
        const double a = 2.0 * kPi * i / n;
        m.add_vertex(base_centre + radius * Vec3(std::cos(a), std::sin(a), 0.0));
    }
    const Index centre = m.add_vertex(base_centre);
    const Vec3 inside = (m.position(apex) + 2.0 * base_centre) / 3.0;
    for (int i = 0; i < n; ++i) {
        const Index a = first + static_cast<Index>(i), b = first + static_cast<Index>((i + 1) % n);
        add_outward(m, apex, a, b, inside);
        add_outward(m, centre, b, a, inside);
    }
}

struct Capture {
    std::vector<std::string> warnings;
    Logger logger() {
        return [this](LogLevel level, std::string_view msg) {
            if (level == LogLevel::Warning) warnings.emplace_back(msg);
        };
    }
    int count_containing(const std::string& s) const {
        return static_cast<int>(
            std::count_if(warnings.begin(), warnings.end(),
                          [&](const std::string& w) { return w.find(s) != std::string::npos; }));
    }
};

PrepareOptions options_with(Capture& cap, std::string source = "test.obj") {
    PrepareOptions o;
    o.source = std::move(source);
    o.log = cap.logger();
    return o;
}

}  // namespace

TEST(Prepare, SoupWeldsBackToIcosphere) {
    const Mesh ico = make_icosphere(3);
    Mesh m = soup(ico, 11, true);
    ASSERT_EQ(m.num_vertices(), 3 * ico.num_faces());
    Capture cap;
    const PrepareReport r = prepare(m, options_with(cap));
    EXPECT_EQ(m.num_vertices(), ico.num_vertices());
    EXPECT_EQ(m.num_faces(), ico.num_faces());
    EXPECT_EQ(analyze(m).euler(), 2);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_EQ(r.welded_vertices, 3 * ico.num_faces() - ico.num_vertices());
    EXPECT_EQ(r.faces_flipped, 0u);
    EXPECT_EQ(r.components, 1u);
    EXPECT_GT(signed_volume(m), 0.0);
    EXPECT_TRUE(outward_from(m, Vec3::Zero()));
    // Every vertex sits on the unit sphere, and positions are distinct.
    for (Index v = 0; v < m.num_vertices(); ++v) EXPECT_NEAR(m.position(v).norm(), 1.0, 1e-12);
    ASSERT_EQ(cap.warnings.size(), 1u);
    EXPECT_EQ(cap.warnings[0],
              "test.obj: welded " + std::to_string(r.welded_vertices) + " duplicate vertices");
}

TEST(Prepare, SoupWithNearDuplicates) {
    // Corner copies jittered by 1e-10 of the diagonal still weld (default 1e-7).
    const Mesh ico = make_icosphere(2);
    Mesh m = soup(ico, 5, true);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> jitter(-1e-10, 1e-10);
    for (Index v = 0; v < m.num_vertices(); ++v)
        m.set_position(v, m.position(v) + Vec3(jitter(rng), jitter(rng), jitter(rng)));
    Mesh exact_only = m;
    prepare(m);
    EXPECT_EQ(m.num_vertices(), ico.num_vertices());
    EXPECT_EQ(analyze(m).euler(), 2);
    // weld_tolerance 0: only exact duplicates merge, so the soup stays a soup.
    PrepareOptions o;
    o.weld_tolerance = 0.0;
    const PrepareReport r = prepare(exact_only, o);
    EXPECT_EQ(r.welded_vertices, 0u);
    EXPECT_EQ(exact_only.num_vertices(), 3 * ico.num_faces());
    EXPECT_EQ(r.components, ico.num_faces());
}

TEST(Prepare, WeldingDisabled) {
    Mesh m = soup(make_icosphere(1), 1, false);
    PrepareOptions o;
    o.weld_tolerance = -1.0;
    const PrepareReport r = prepare(m, o);
    EXPECT_EQ(r.welded_vertices, 0u);
    EXPECT_EQ(m.num_vertices(), 240u);
    EXPECT_EQ(r.components, 80u);
    EXPECT_NO_THROW(validate(m));
}

TEST(Prepare, WeldKeepsFirstVertexAttributes) {
    Mesh m;
    m.add_attribute("tag");
    for (int i = 0; i < 4; ++i) m.add_vertex(Vec3::Zero());
    m.set_position(1, Vec3(1, 0, 0));
    m.set_position(2, Vec3(0, 1, 0));
    m.set_position(3, Vec3(0, 0, 1));
    // Copies of vertices 0 and 1, later in the array, with other tags.
    m.add_vertex(Vec3(0, 0, 0));
    m.add_vertex(Vec3(1, 0, 0) + Vec3(1e-12, 0, 0));
    for (Index v = 0; v < 6; ++v) m.attribute("tag").data[v] = 10.0 + v;
    m.add_face(0, 2, 1);
    m.add_face(0, 1, 3);
    m.add_face(4, 3, 2);  // uses the copy of 0
    m.add_face(5, 2, 3);  // uses the copy of 1
    const PrepareReport r = prepare(m);
    EXPECT_EQ(r.welded_vertices, 2u);
    ASSERT_EQ(m.num_vertices(), 4u);
    for (Index v = 0; v < 4; ++v) EXPECT_EQ(m.attribute("tag").data[v], 10.0 + v);
    EXPECT_EQ(analyze(m).euler(), 2);
    EXPECT_GT(signed_volume(m), 0.0);
}

TEST(Prepare, RandomFlipsAreReoriented) {
    const Mesh ico = make_icosphere(3);
    Mesh m = ico;
    std::mt19937 rng(4);
    Index flipped = 0;
    for (Face& f : m.faces())
        if (rng() % 10 < 3) {
            std::swap(f[1], f[2]);
            ++flipped;
        }
    Capture cap;
    const PrepareReport r = prepare(m, options_with(cap));
    EXPECT_EQ(r.faces_flipped, flipped);  // fewer than half were flipped: the majority wins
    EXPECT_EQ(r.components_flipped, 0u);
    EXPECT_EQ(m.positions(), ico.positions());
    EXPECT_TRUE(outward_from(m, Vec3::Zero()));
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_EQ(cap.count_containing("flipped " + std::to_string(flipped) + " faces"), 1);
    EXPECT_EQ(cap.warnings.size(), 1u);
}

TEST(Prepare, MostlyInwardSurfaceTurnsOutward) {
    const Mesh ico = make_icosphere(3);
    Mesh m = ico;
    std::mt19937 rng(9);
    for (Face& f : m.faces())
        if (rng() % 10 < 8) std::swap(f[1], f[2]);
    const PrepareReport r = prepare(m);
    EXPECT_EQ(r.components_flipped, 1u);
    EXPECT_GT(r.faces_flipped, 0u);
    EXPECT_TRUE(outward_from(m, Vec3::Zero()));

    // Entirely inward: no face flipped for consistency, one component flipped outward.
    Mesh inv = ico;
    for (Face& f : inv.faces()) std::swap(f[1], f[2]);
    Capture cap;
    const PrepareReport r2 = prepare(inv, options_with(cap));
    EXPECT_EQ(r2.faces_flipped, 0u);
    EXPECT_EQ(r2.components_flipped, 1u);
    EXPECT_TRUE(outward_from(inv, Vec3::Zero()));
    ASSERT_EQ(cap.warnings.size(), 1u);
    EXPECT_EQ(cap.warnings[0], "test.obj: flipped 1 closed components to face outward");

    // orient_outward = false keeps the (consistent) inward orientation.
    Mesh keep = ico;
    for (Face& f : keep.faces()) std::swap(f[1], f[2]);
    PrepareOptions o;
    o.orient_outward = false;
    const PrepareReport r3 = prepare(keep, o);
    EXPECT_EQ(r3.components_flipped, 0u);
    EXPECT_LT(signed_volume(keep), 0.0);
}

TEST(Prepare, ShuffledFlippedSoup) {
    const Mesh torus = make_torus(24, 12);
    Mesh m = soup(torus, 21, true, 0.5);
    const PrepareReport r = prepare(m);
    EXPECT_EQ(m.num_vertices(), torus.num_vertices());
    EXPECT_EQ(m.num_faces(), torus.num_faces());
    EXPECT_EQ(analyze(m).euler(), 0);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_GT(signed_volume(m), 0.0);
    EXPECT_EQ(r.components, 1u);
}

TEST(Prepare, DuplicateAndDegenerateFacesRemoved) {
    const Mesh ico = make_icosphere(2);
    Mesh m = ico;
    const auto faces = ico.faces();
    // Duplicates: same face, rotated, reversed.
    m.add_face(faces[0][0], faces[0][1], faces[0][2]);
    m.add_face(faces[1][1], faces[1][2], faces[1][0]);
    m.add_face(faces[2][0], faces[2][2], faces[2][1]);
    // Degenerate: repeated index, and zero area through a new vertex on an edge's midpoint.
    m.add_face(faces[3][0], faces[3][0], faces[3][1]);
    const Index mid = m.add_vertex(0.5 * (ico.position(faces[4][0]) + ico.position(faces[4][1])));
    m.add_face(faces[4][0], mid, faces[4][1]);
    Capture cap;
    const PrepareReport r = prepare(m, options_with(cap));
    EXPECT_EQ(r.duplicate_faces_removed, 3u);
    EXPECT_EQ(r.degenerate_faces_removed, 2u);
    EXPECT_EQ(r.isolated_vertices_removed, 1u);  // the midpoint
    EXPECT_EQ(m.faces(), ico.faces());
    EXPECT_EQ(m.positions(), ico.positions());
    EXPECT_EQ(cap.count_containing("test.obj: removed 3 duplicate faces"), 1);
    EXPECT_EQ(cap.count_containing("test.obj: removed 2 degenerate faces"), 1);
    EXPECT_EQ(cap.count_containing("test.obj: removed 1 isolated vertices"), 1);
    EXPECT_EQ(cap.warnings.size(), 3u);
}

TEST(Prepare, TwoCubesSharingAnEdge) {
    // Cubes [0,1]^3 and [1,2]x[1,2]x[0,1] share the edge x = y = 1.
    Mesh m;
    add_cube(m, Vec3(0, 0, 0), 1.0);
    add_cube(m, Vec3(1, 1, 0), 1.0);
    ASSERT_EQ(m.num_vertices(), 16u);
    for (int variant = 0; variant < 3; ++variant) {
        Mesh in = variant == 0 ? m
                               : soup(m, 7u + static_cast<std::uint32_t>(variant), true,
                                      variant == 2 ? 0.5 : 0.0);
        Capture cap;
        const PrepareReport r = prepare(in, options_with(cap));
        EXPECT_EQ(r.nonmanifold_edges_cut, 1u) << "variant " << variant;
        EXPECT_NO_THROW(validate(in, {.require_closed = true})) << "variant " << variant;
        // The two solids are separated: two closed cubes, the edge's end points doubled.
        EXPECT_EQ(r.components, 2u);
        EXPECT_EQ(in.num_vertices(), 16u);
        EXPECT_EQ(in.num_faces(), 24u);
        EXPECT_EQ(analyze(in).euler(), 4);
        EXPECT_NEAR(signed_volume(in), 2.0, 1e-12);
        EXPECT_EQ(cap.count_containing("test.obj: cut 1 non-manifold edges"), 1);
        EXPECT_EQ(r.nonmanifold_vertices_split, 0u);  // the end points belong to the cut
    }
}

TEST(Prepare, TwoTetrahedraSharingAnEdge) {
    Mesh m;
    const Index a = m.add_vertex({0, 0, 0}), b = m.add_vertex({0, 0, 1});
    const Index c = m.add_vertex({1, 0, 0.5}), d = m.add_vertex({1, 1, 0.5});
    const Index e = m.add_vertex({-1, 0, 0.5}), f = m.add_vertex({-1, -1, 0.5});
    const Vec3 c1 = (m.position(a) + m.position(b) + m.position(c) + m.position(d)) / 4.0;
    const Vec3 c2 = (m.position(a) + m.position(b) + m.position(e) + m.position(f)) / 4.0;
    add_outward(m, a, b, c, c1);
    add_outward(m, a, b, d, c1);
    add_outward(m, a, c, d, c1);
    add_outward(m, b, c, d, c1);
    add_outward(m, a, b, e, c2);
    add_outward(m, a, b, f, c2);
    add_outward(m, a, e, f, c2);
    add_outward(m, b, e, f, c2);
    const PrepareReport r = prepare(m);
    EXPECT_EQ(r.nonmanifold_edges_cut, 1u);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_EQ(r.components, 2u);
    EXPECT_EQ(m.num_vertices(), 8u);
    EXPECT_GT(signed_volume(m), 0.0);
}

TEST(Prepare, ThreeSheetsOnOneEdge) {
    // A "book" of three open pages sharing their spine: no pairing can keep all three,
    // but the result must be a valid manifold.
    Mesh m;
    const Index a = m.add_vertex({0, 0, 0}), b = m.add_vertex({0, 0, 1});
    for (int page = 0; page < 3; ++page) {
        const double ang = 2.0 * kPi * page / 3.0;
        const Vec3 dir(std::cos(ang), std::sin(ang), 0.0);
        const Index p = m.add_vertex(dir), q = m.add_vertex(dir + Vec3(0, 0, 1));
        m.add_face(a, p, q);
        m.add_face(a, q, b);
    }
    const PrepareReport r = prepare(m);
    EXPECT_EQ(r.nonmanifold_edges_cut, 1u);
    EXPECT_NO_THROW(validate(m));
    EXPECT_EQ(m.num_faces(), 6u);
    EXPECT_EQ(analyze(m).nonmanifold_edges, 0u);
}

TEST(Prepare, FinOnASurface) {
    // A patch with a fin standing on an interior edge (a T-junction).
    Mesh m = make_patch(6);
    const Face f0 = m.faces()[30];
    const Index a = f0[0], b = f0[1];
    const Index top = m.add_vertex(0.5 * (m.position(a) + m.position(b)) + Vec3(0, 0, 1));
    m.add_face(a, b, top);
    const PrepareReport r = prepare(m);
    EXPECT_EQ(r.nonmanifold_edges_cut, 1u);
    EXPECT_NO_THROW(validate(m));
    EXPECT_EQ(m.num_faces(), 73u);
}

TEST(Prepare, BowTieConesAreSplit) {
    // Two closed cones touching at their apex.
    Mesh m;
    const Index apex = m.add_vertex(Vec3::Zero());
    add_cone(m, apex, Vec3(0, 0, 1), 0.5, 12);
    add_cone(m, apex, Vec3(0, 0, -1), 0.5, 12);
    const Index nv = m.num_vertices();
    EXPECT_EQ(analyze(m).nonmanifold_vertices, 1u);
    Capture cap;
    const PrepareReport r = prepare(m, options_with(cap));
    EXPECT_EQ(r.nonmanifold_vertices_split, 1u);
    EXPECT_EQ(r.nonmanifold_edges_cut, 0u);
    EXPECT_EQ(r.components, 2u);
    EXPECT_EQ(m.num_vertices(), nv + 1);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
    EXPECT_EQ(analyze(m).euler(), 4);
    // Both apex copies sit at the origin.
    int at_origin = 0;
    for (Index v = 0; v < m.num_vertices(); ++v) at_origin += m.position(v) == Vec3::Zero();
    EXPECT_EQ(at_origin, 2);
    EXPECT_EQ(cap.warnings.size(), 1u);
    EXPECT_EQ(cap.count_containing("test.obj: split 1 non-manifold vertices"), 1);
}

TEST(Prepare, SplitVertexCopiesAttributes) {
    Mesh m;
    m.add_attribute("charge", 2);
    const Index apex = m.add_vertex(Vec3::Zero());
    add_cone(m, apex, Vec3(0, 0, 1), 0.5, 8);
    add_cone(m, apex, Vec3(0, 0, -1), 0.5, 8);
    Attribute& q = m.attribute("charge");
    for (Index v = 0; v < m.num_vertices(); ++v) {
        q.at(v)[0] = m.position(v).z();
        q.at(v)[1] = 7.0;
    }
    q.at(apex)[0] = 42.0;
    prepare(m);
    const Attribute& out = m.attribute("charge");
    int apex_copies = 0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        if (m.position(v) == Vec3::Zero()) {
            ++apex_copies;
            EXPECT_EQ(out.at(v)[0], 42.0);
        } else {
            EXPECT_EQ(out.at(v)[0], m.position(v).z());
        }
        EXPECT_EQ(out.at(v)[1], 7.0);
    }
    EXPECT_EQ(apex_copies, 2);
}

TEST(Prepare, MoebiusStripIsRefused) {
    Mesh m;
    const int n = 24;
    for (int i = 0; i < n; ++i) {
        const double u = 2.0 * kPi * i / n;
        for (double t : {-0.3, 0.3})
            m.add_vertex(Vec3((2.0 + t * std::cos(u / 2)) * std::cos(u),
                              (2.0 + t * std::cos(u / 2)) * std::sin(u), t * std::sin(u / 2)));
    }
    auto id = [](int i, int s) { return static_cast<Index>(2 * i + s); };
    for (int i = 0; i < n; ++i) {
        Index a = id(i, 0), b, c, d = id(i, 1);
        if (i + 1 < n) {
            b = id(i + 1, 0);
            c = id(i + 1, 1);
        } else {  // the half twist: the sides swap
            b = id(0, 1);
            c = id(0, 0);
        }
        m.add_face(a, b, c);
        m.add_face(a, c, d);
    }
    EXPECT_NO_THROW(validate(m, {.check_topology = false}));
    const Mesh before = m;
    PrepareOptions o;
    o.source = "moebius.ply";
    try {
        prepare(m, o);
        FAIL() << "a Moebius strip was accepted";
    } catch (const MeshError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("moebius.ply"), std::string::npos) << msg;
        EXPECT_NE(msg.find("1 edges with conflicting orientation"), std::string::npos) << msg;
    }
    // A failed prepare leaves the mesh as it was.
    EXPECT_EQ(m.faces(), before.faces());
    EXPECT_EQ(m.positions(), before.positions());
}

TEST(Prepare, LargestComponent) {
    Mesh big = make_icosphere(3, 2.0);
    Mesh small = make_icosphere(1, 0.5);
    for (Index v = 0; v < small.num_vertices(); ++v)
        small.set_position(v, small.position(v) + Vec3(5, 0, 0));
    Mesh torus = make_torus(8, 6, 0.6, 0.2);
    for (Index v = 0; v < torus.num_vertices(); ++v)
        torus.set_position(v, torus.position(v) + Vec3(-5, 0, 0));
    // The big one in the middle, so that its vertices move.
    const Mesh merged = merge_meshes(merge_meshes(small, big), torus);
    Mesh all = merged;
    const PrepareReport r_all = prepare(all);
    EXPECT_EQ(r_all.components, 3u);
    EXPECT_EQ(r_all.components_dropped, 0u);
    EXPECT_EQ(all.num_vertices(), merged.num_vertices());

    Mesh m = merged;
    Capture cap;
    PrepareOptions o = options_with(cap);
    o.largest_component = true;
    const PrepareReport r = prepare(m, o);
    EXPECT_EQ(r.components, 3u);
    EXPECT_EQ(r.components_dropped, 2u);
    EXPECT_EQ(r.isolated_vertices_removed, 0u);
    EXPECT_EQ(m.num_vertices(), big.num_vertices());
    EXPECT_EQ(m.faces(), big.faces());
    EXPECT_EQ(m.positions(), big.positions());
    ASSERT_EQ(cap.warnings.size(), 1u);
    EXPECT_EQ(cap.warnings[0], "test.obj: kept the largest of 3 components, dropped 2 (" +
                                   std::to_string(small.num_faces() + torus.num_faces()) +
                                   " faces)");
}

TEST(Prepare, IsolatedVerticesRemovedAttributesFollow) {
    // An icosphere whose vertices are interleaved with unused ones; attributes are a
    // function of the position, so they can be checked after compaction.
    const Mesh ico = make_icosphere(2);
    Mesh m;
    m.add_attribute("f");
    m.add_attribute("rgb", 3, ScalarType::UInt8);
    std::vector<Index> newid(ico.num_vertices());
    Index extra = 0;
    for (Index v = 0; v < ico.num_vertices(); ++v) {
        if (v % 7 == 3) {
            m.add_vertex(Vec3(10.0 + v, 0, 0));
            ++extra;
        }
        newid[v] = m.add_vertex(ico.position(v));
    }
    m.add_vertex(Vec3(-3, -3, -3));
    ++extra;
    for (const Face& f : ico.faces()) m.add_face(newid[f[0]], newid[f[1]], newid[f[2]]);
    auto value = [](const Vec3& p) { return p.x() + 2.0 * p.y() + 4.0 * p.z(); };
    for (Index v = 0; v < m.num_vertices(); ++v) {
        m.attribute("f").data[v] = value(m.position(v));
        for (int c = 0; c < 3; ++c) m.attribute("rgb").at(v)[c] = static_cast<double>(v % 256) + c;
    }
    const Mesh before = m;
    Capture cap;
    const PrepareReport r = prepare(m, options_with(cap));
    EXPECT_EQ(r.isolated_vertices_removed, extra);
    EXPECT_EQ(m.num_vertices(), ico.num_vertices());
    EXPECT_EQ(m.positions(), ico.positions());
    EXPECT_EQ(m.faces(), ico.faces());
    EXPECT_EQ(m.attribute("rgb").type, ScalarType::UInt8);
    for (Index v = 0; v < m.num_vertices(); ++v) {
        EXPECT_EQ(m.attribute("f").data[v], value(m.position(v)));
        // The colour of the input vertex at the same place.
        for (int c = 0; c < 3; ++c)
            EXPECT_EQ(m.attribute("rgb").at(v)[c], before.attribute("rgb").at(newid[v])[c]);
    }
    EXPECT_NO_THROW(validate(m));
    EXPECT_EQ(cap.count_containing("removed " + std::to_string(extra) + " isolated vertices"), 1);
}

TEST(Prepare, ValidMeshesPassUnchanged) {
    for (const Mesh& original :
         {make_icosphere(3), make_torus(20, 10), make_double_torus(12), make_patch(8), make_blob(3),
          merge_meshes(make_icosphere(1), make_torus(10, 6, 5.0, 1.0))}) {
        Mesh m = original;
        m.add_attribute("extra", 2);
        for (std::size_t i = 0; i < m.attribute("extra").data.size(); ++i)
            m.attribute("extra").data[i] = static_cast<double>(i);
        const Mesh copy = m;
        Capture cap;
        const PrepareReport r = prepare(m, options_with(cap));
        EXPECT_EQ(m.faces(), copy.faces());
        EXPECT_EQ(m.positions(), copy.positions());
        EXPECT_EQ(m.attribute("extra").data, copy.attribute("extra").data);
        EXPECT_TRUE(cap.warnings.empty()) << cap.warnings.front();
        EXPECT_EQ(r.welded_vertices + r.degenerate_faces_removed + r.duplicate_faces_removed +
                      r.nonmanifold_edges_cut + r.nonmanifold_vertices_split + r.faces_flipped +
                      r.components_flipped + r.isolated_vertices_removed + r.components_dropped,
                  0u);
        EXPECT_EQ(r.components, analyze(copy).components);
    }
}

TEST(Prepare, OpenPatchKeepsMajorityOrientation) {
    const Mesh patch = make_patch(10);
    Mesh m = soup(patch, 2, true, 0.3);
    prepare(m);
    EXPECT_NO_THROW(validate(m));
    EXPECT_EQ(m.num_vertices(), patch.num_vertices());
    EXPECT_EQ(analyze(m).euler(), 1);
    for (const Face& f : m.faces()) {
        const Vec3 n =
            (m.position(f[1]) - m.position(f[0])).cross(m.position(f[2]) - m.position(f[0]));
        EXPECT_GT(n.z(), 0.0);
    }
}

TEST(Prepare, BadInputIsRefused) {
    auto message = [](Mesh m, const char* source) -> std::string {
        PrepareOptions o;
        o.source = source;
        try {
            prepare(m, o);
        } catch (const MeshError& e) {
            return e.what();
        }
        return "no exception";
    };
    Mesh nan = make_icosphere(1);
    nan.set_position(3, Vec3(NAN, 0, 0));
    nan.set_position(4, Vec3(0, INFINITY, 0));
    std::string msg = message(nan, "nan.ply");
    EXPECT_NE(msg.find("nan.ply"), std::string::npos) << msg;
    EXPECT_NE(msg.find("2 vertices with NaN or infinite positions"), std::string::npos) << msg;

    Mesh bad = make_icosphere(1);
    bad.add_face(0, 1, 1000);
    msg = message(bad, "bad.off");
    EXPECT_NE(msg.find("bad.off"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1 faces with vertex indices out of range"), std::string::npos) << msg;

    msg = message(Mesh(), "empty.obj");
    EXPECT_NE(msg.find("empty.obj"), std::string::npos) << msg;

    Mesh flat;  // all faces degenerate
    flat.add_vertex({0, 0, 0});
    flat.add_vertex({1, 0, 0});
    flat.add_vertex({2, 0, 0});
    flat.add_face(0, 1, 2);
    flat.add_face(0, 0, 1);
    msg = message(flat, "flat.obj");
    EXPECT_NE(msg.find("flat.obj"), std::string::npos) << msg;
    EXPECT_NE(msg.find("no faces left"), std::string::npos) << msg;

    Mesh ok = make_icosphere(1);
    PrepareOptions nan_tol;
    nan_tol.weld_tolerance = NAN;
    EXPECT_THROW(prepare(ok, nan_tol), InvalidArgument);
    PrepareOptions inf_tol;
    inf_tol.weld_tolerance = INFINITY;
    EXPECT_THROW(prepare(ok, inf_tol), InvalidArgument);
    PrepareOptions negative_area;
    negative_area.degenerate_area = -1.0;
    EXPECT_THROW(prepare(ok, negative_area), InvalidArgument);

    Mesh broken = make_icosphere(1);
    broken.add_attribute("x");
    broken.attribute("x").data.pop_back();
    msg = message(broken, "broken.ply");
    EXPECT_NE(msg.find("broken.ply"), std::string::npos) << msg;
}

TEST(Prepare, OneWarningPerKind) {
    // A soup with everything wrong at once.
    Mesh base = make_icosphere(2);
    Mesh cube;
    add_cube(cube, Vec3(3, 3, 3), 1.0);
    add_cube(cube, Vec3(4, 4, 3), 1.0);
    Mesh m = soup(merge_meshes(base, cube), 5, true, 0.3);
    m.add_face(0, 1, 2);  // a duplicate of the first face
    m.add_face(4, 4, 5);  // degenerate
    m.add_vertex({9, 9, 9});
    Capture cap;
    const PrepareReport r = prepare(m, options_with(cap, "all.obj"));
    EXPECT_NO_THROW(validate(m));
    std::map<std::string, int> kinds;
    for (const std::string& w : cap.warnings) {
        ASSERT_EQ(w.rfind("all.obj: ", 0), 0u) << w;
        // The kind is the message without its numbers.
        std::string k;
        for (char ch : w)
            if (!std::isdigit(static_cast<unsigned char>(ch))) k += ch;
        ++kinds[k];
    }
    for (const auto& [k, n] : kinds) EXPECT_EQ(n, 1) << k;
    EXPECT_GT(r.welded_vertices, 0u);
    EXPECT_EQ(r.duplicate_faces_removed, 1u);
    EXPECT_EQ(r.degenerate_faces_removed, 1u);
    EXPECT_EQ(r.nonmanifold_edges_cut, 1u);
    EXPECT_EQ(r.isolated_vertices_removed, 1u);
    EXPECT_GT(r.faces_flipped, 0u);
    EXPECT_EQ(r.components, 3u);
    EXPECT_EQ(
        cap.count_containing("welded " + std::to_string(r.welded_vertices) + " duplicate vertices"),
        1);
    EXPECT_EQ(cap.count_containing("flipped " + std::to_string(r.faces_flipped) + " faces"), 1);
}

TEST(Prepare, LargeSoupIsFast) {
    const Mesh ico = make_icosphere(6);  // 40962 vertices, 81920 faces
    Mesh m = soup(ico, 3, true, 0.2);
    const auto t0 = std::chrono::steady_clock::now();
    prepare(m);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(m.num_vertices(), ico.num_vertices());
    EXPECT_EQ(m.num_faces(), ico.num_faces());
    EXPECT_LT(seconds, 10.0);  // generous: the tests may be a Debug build
}
