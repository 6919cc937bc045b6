#include <gtest/gtest.h>

#include <molmra/error.hpp>
#include <molmra/halfedge.hpp>
#include <molmra/shapes.hpp>
#include <random>

#include "test_util.hpp"

using namespace molmra;

TEST(Halfedge, RingsAreOrderedAndConsistent) {
    const Mesh m = make_icosphere(2);
    Connectivity C(m.num_vertices(), m.faces());
    std::vector<Index> ring;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        EXPECT_TRUE(C.ring(v, ring));
        EXPECT_EQ(ring.size(), C.valence(v));
        // consecutive ring vertices form a face (v, a, b)
        for (std::size_t j = 0; j < ring.size(); ++j) {
            const Index h = C.find_halfedge(ring[j], ring[(j + 1) % ring.size()]);
            ASSERT_NE(h, kInvalid);
            EXPECT_EQ(C.to(Connectivity::next(h)), v);
        }
    }
}

TEST(Halfedge, BorderRings) {
    const Mesh m = make_patch(4);
    Connectivity C(m.num_vertices(), m.faces());
    std::vector<Index> ring;
    Index border = 0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const bool closed = C.ring(v, ring);
        EXPECT_EQ(closed, !C.is_border(v));
        border += !closed;
        // first and last neighbours of a border vertex are border vertices
        if (!closed) {
            EXPECT_TRUE(C.is_border(ring.front()));
            EXPECT_TRUE(C.is_border(ring.back()));
        }
    }
    EXPECT_EQ(border, 16u);
}

TEST(Halfedge, CollapseThenSplitRestoresFaces) {
    for (const Mesh& m : {make_icosphere(2), make_patch(6), make_torus(12, 6)}) {
        Connectivity C(m.num_vertices(), m.faces());

        std::mt19937 rng(3);
        int done = 0;
        for (int trial = 0; trial < 400 && done < 60; ++trial) {
            const Index v = static_cast<Index>(rng() % m.num_vertices());
            if (!C.is_alive(v)) continue;
            std::vector<Index> ring;
            const bool closed = C.ring(v, ring);
            const Index h = C.outgoing(v);
            if (!C.collapse_ok(h)) continue;
            const auto fine = test::face_set(C.live_faces());
            const auto rec = C.collapse(h);
            Mesh tmp;
            tmp.resize_vertices(m.num_vertices());
            tmp.positions() = m.positions();
            tmp.faces() = C.live_faces();
            EXPECT_EQ(analyze(tmp).euler(), analyze(m).euler());
            EXPECT_EQ(analyze(tmp).nonmanifold_edges, 0u);
            EXPECT_EQ(analyze(tmp).nonmanifold_vertices, 0u);
            EXPECT_EQ(analyze(tmp).inconsistent_edges, 0u);
            C.split(rec, ring, closed);
            EXPECT_EQ(test::face_set(C.live_faces()), fine);
            C.collapse(C.find_halfedge(rec.v, rec.p));
            ++done;
        }
        EXPECT_GT(done, 10);
    }
}

TEST(Halfedge, LinkConditionRefusesPinching) {
    // Tetrahedron: no collapse keeps a manifold.
    Mesh t;
    t.add_vertex({0, 0, 0});
    t.add_vertex({1, 0, 0});
    t.add_vertex({0, 1, 0});
    t.add_vertex({0, 0, 1});
    t.faces() = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
    Connectivity C(4, t.faces());
    for (Index h = 0; h < 16; ++h) EXPECT_FALSE(C.collapse_ok(h));  // 4 faces, h = 4 f + i
}

TEST(Halfedge, RejectsNonManifold) {
    std::vector<Face> f = {{0, 1, 2}, {0, 2, 1}, {0, 1, 3}};
    EXPECT_THROW(Connectivity(4, f), MeshError);
}
