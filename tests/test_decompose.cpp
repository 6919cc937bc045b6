#include <gtest/gtest.h>

#include <map>
#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/halfedge.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/shapes.hpp>
#include <set>

#include "test_util.hpp"

using namespace molmra;

namespace {

ReconstructOptions at_level(int k) {
    ReconstructOptions o;
    o.level = k;
    return o;
}

struct Shape {
    std::string name;
    Mesh mesh;
};

std::vector<Shape> shapes() {
    std::vector<Shape> s;
    s.push_back({"icosphere", make_icosphere(3)});
    s.push_back({"noisy_sphere", make_noisy_sphere(3, 0.05, 3)});
    s.push_back({"torus", make_torus(40, 16)});
    s.push_back({"double_torus", make_double_torus(12)});
    s.push_back({"patch", make_patch(24)});
    s.push_back({"two_components", merge_meshes(make_icosphere(2), make_torus(24, 10))});
    for (auto& x : s) test::add_test_attributes(x.mesh);
    return s;
}

// Checks exact reconstruction, per-level validity and Euler characteristic.
void check_hierarchy(const Mesh& input, const Hierarchy& h, const std::string& what) {
    SCOPED_TRACE(what);
    ASSERT_GT(h.num_levels(), 0);
    validate(h, what);
    const double diag = input.bbox_diagonal();
    // Exact reconstruction of positions and every attribute, with the same connectivity.
    const Mesh out = reconstruct(h, {});
    ASSERT_EQ(out.num_vertices(), input.num_vertices());
    EXPECT_LE(test::max_attribute_error(out, input), 1e-12 * diag);
    EXPECT_EQ(test::face_set(out.faces()), test::face_set(input.faces()));
    // Every level is a valid mesh with the same Euler characteristic and components.
    const TopologyReport r0 = analyze(input);
    const std::vector<long long> euler0 = test::component_euler(input);
    for (int k = 0; k <= h.num_levels(); ++k) {
        ReconstructOptions o;
        o.level = k;
        const Mesh mk = reconstruct(h, o);
        ASSERT_NO_THROW(validate(mk)) << "level " << k;
        const TopologyReport rk = analyze(mk);
        EXPECT_EQ(rk.euler(), r0.euler()) << "level " << k;
        EXPECT_EQ(rk.components, r0.components) << "level " << k;
        EXPECT_EQ(test::component_euler(mk), euler0) << "level " << k;
        EXPECT_EQ(rk.border_edges == 0, r0.border_edges == 0) << "level " << k;
        EXPECT_EQ(mk.num_vertices(), h.level_vertices(k));
    }
    // The removed vertices of each level form an independent set.
    for (const Level& L : h.levels) {
        std::set<Index> removed(L.removed.begin(), L.removed.end());
        EXPECT_EQ(removed.size(), L.removed.size());
        EXPECT_TRUE(std::is_sorted(L.rows.begin(), L.rows.end()));
        for (std::size_t i = 0; i < L.rows.size(); ++i) {
            // The single-precision weights of every row sum to 1 up to their rounding.
            double sum = 0.0;
            for (std::uint32_t j = L.offsets[i]; j < L.offsets[i + 1]; ++j) sum += L.weights[j];
            EXPECT_NEAR(sum, 1.0, 1e-6) << "row " << i;
            if (!removed.count(L.rows[i])) continue;
            for (std::uint32_t j = L.offsets[i]; j < L.offsets[i + 1]; ++j)
                EXPECT_EQ(removed.count(L.ring[j]), 0u);
        }
    }
}

}  // namespace

TEST(Decompose, ExactOnGeneratedShapesAllCostsAndWeights) {
    for (const auto& s : shapes()) {
        for (CollapseCost c : {CollapseCost::Edge, CollapseCost::Quadric, CollapseCost::Dihedral}) {
            for (WeightScheme w :
                 {WeightScheme::Cotangent, WeightScheme::MeanValue, WeightScheme::Uniform}) {
                DecomposeOptions o;
                o.cost = c;
                o.weights = w;
                const Hierarchy h = decompose(s.mesh, o);
                check_hierarchy(
                    s.mesh, h,
                    s.name + "/" + std::string(to_string(c)) + "/" + std::string(to_string(w)));
            }
        }
    }
}

TEST(Decompose, StopsAtMinVerticesPerComponent) {
    const Mesh m = merge_meshes(make_icosphere(3), make_icosphere(2));
    DecomposeOptions o;
    o.min_vertices = 30;
    const Hierarchy h = decompose(m, o);
    const Mesh base = reconstruct(h, at_level(h.num_levels()));
    // Two components, each stopped at (or just above, within one level) 30 vertices.
    EXPECT_GE(base.num_vertices(), 60u);
    EXPECT_LE(base.num_vertices(), 2u * 30u + 10u);
    EXPECT_EQ(analyze(base).components, 2u);
}

TEST(Decompose, LevelsShrinkGeometrically) {
    const Mesh m = make_noisy_sphere(4, 0.02);
    const Hierarchy h = decompose(m, {});
    ASSERT_GE(h.num_levels(), 8);
    // Every level removes a substantial fraction (maximal independent set).
    const Level& L0 = h.levels[0];
    const double frac =
        static_cast<double>(L0.removed.size()) / static_cast<double>(L0.rows.size());
    EXPECT_GT(frac, 0.15);
    EXPECT_LT(frac, 0.40);
    for (int k = 0; k < h.num_levels(); ++k) EXPECT_GT(h.levels[k].removed.size(), 0u);
    EXPECT_LE(h.base_vertices.size(), 10u + 5u);
}

TEST(Decompose, MaxLevels) {
    DecomposeOptions o;
    o.max_levels = 3;
    const Hierarchy h = decompose(make_icosphere(3), o);
    EXPECT_EQ(h.num_levels(), 3);
}

TEST(Decompose, GenusNeedsMoreVertices) {
    DecomposeOptions o;
    o.min_vertices = 4;
    const Hierarchy h = decompose(make_torus(30, 12), o);
    EXPECT_GE(h.base_vertices.size(), 7u);  // a torus needs at least 7 vertices
    const Mesh base = reconstruct(h, at_level(h.num_levels()));
    EXPECT_EQ(analyze(base).euler(), 0);
}

TEST(Decompose, VertexSplitsReplayTheConnectivity) {
    for (const auto& s : shapes()) {
        SCOPED_TRACE(s.name);
        const Hierarchy h = decompose(s.mesh, {});
        Connectivity C(h.num_vertices, h.base_faces);
        std::vector<Index> ring;
        for (int k = h.num_levels() - 1; k >= 0; --k) {
            const Level& L = h.levels[k];
            for (std::size_t r = L.removed.size(); r-- > 0;) {
                const Index v = L.removed[r];
                const std::size_t i = static_cast<std::size_t>(
                    std::lower_bound(L.rows.begin(), L.rows.end(), v) - L.rows.begin());
                ring.assign(L.ring.begin() + L.offsets[i], L.ring.begin() + L.offsets[i + 1]);
                C.split({v, L.parent[r], L.left[r], L.right[r]}, ring, L.closed[i] != 0);
            }
            // Compare with the faces of M^k (compact numbering -> M^0 indices).
            ReconstructOptions o;
            o.level = k;
            const Mesh mk = reconstruct(h, o);
            std::vector<Index> verts(L.rows.begin(), L.rows.end());
            std::sort(verts.begin(), verts.end());
            std::vector<Face> fk = mk.faces();
            for (Face& f : fk)
                for (Index& c : f) c = verts[c];
            EXPECT_EQ(test::face_set(C.live_faces()), test::face_set(fk)) << "level " << k;
        }
        EXPECT_EQ(test::face_set(C.live_faces()), test::face_set(s.mesh.faces()));
    }
}

TEST(Decompose, RejectsBadInput) {
    Mesh m = make_icosphere(1);
    DecomposeOptions o;
    o.min_vertices = 3;
    EXPECT_THROW(decompose(m, o), InvalidArgument);
    o = {};
    o.max_levels = -1;
    EXPECT_THROW(decompose(m, o), InvalidArgument);
    Mesh bad = m;
    bad.faces().push_back(bad.faces()[0]);  // duplicate face
    EXPECT_THROW(decompose(bad, {}), MeshError);
    Mesh nan = m;
    nan.set_position(0, Vec3(NAN, 0, 0));
    EXPECT_THROW(decompose(nan, {}), MeshError);
}

TEST(Decompose, ProgressCanCancel) {
    DecomposeOptions o;
    int calls = 0;
    o.progress = [&](double f, std::string_view) {
        EXPECT_GE(f, 0.0);
        EXPECT_LE(f, 1.0);
        return ++calls < 2;
    };
    EXPECT_THROW(decompose(make_icosphere(3), o), Cancelled);
    EXPECT_EQ(calls, 2);
}

TEST(Decompose, ThreadsGiveIdenticalHierarchies) {
    // 40,962 vertices: several spatial blocks in the first levels (collapse_blocks), the
    // plain sequential pass in the last ones; with every attribute kind.
    Mesh m = make_blob(6);
    test::add_test_attributes(m);
    DecomposeOptions one, two;
    one.threads = 1;
    two.threads = 2;
    const Hierarchy ha = decompose(m, one), hb = decompose(m, two);
    EXPECT_EQ(serialize_hierarchy(ha), serialize_hierarchy(hb));
    check_hierarchy(m, hb, "blob(6), two threads");
    const Mesh s = make_noisy_sphere(4, 0.05);
    EXPECT_EQ(serialize_hierarchy(decompose(s, one)), serialize_hierarchy(decompose(s, two)));
}

#include <molmra/mesh_io.hpp>
#include <molmra/prepare.hpp>

// Real protein surfaces exported by PyMOL (examples/README.md): triangle soups with a
// non-manifold vertex, three components (1a0q has two cavities), repaired by prepare().
TEST(Decompose, ExactOnRealProteinSurfaces) {
    for (const char* name : {"1ubq_pymol.obj.gz", "1a0q_pymol_q0.obj.gz", "1ubq_pymol_q1.obj.gz"}) {
        SCOPED_TRACE(name);
        Mesh m = read_mesh(std::string(MOLMRA_EXAMPLES) + "/" + name);
        std::vector<std::string> warnings;
        PrepareOptions po;
        po.log = [&](LogLevel l, std::string_view s) {
            if (l == LogLevel::Warning) warnings.emplace_back(s);
        };
        prepare(m, po);
        EXPECT_FALSE(warnings.empty());  // at least the welding of the soup is reported
        validate(m);
        test::add_test_attributes(m);
        for (CollapseCost c : {CollapseCost::Edge, CollapseCost::Quadric, CollapseCost::Dihedral}) {
            DecomposeOptions o;
            o.cost = c;
            const Hierarchy h = decompose(m, o);
            check_hierarchy(m, h, std::string(name) + "/" + std::string(to_string(c)));
            EXPECT_GE(h.num_levels(), 10);
        }
    }
}
