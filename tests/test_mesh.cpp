#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <molmra/error.hpp>
#include <molmra/mesh.hpp>
#include <molmra/shapes.hpp>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "../src/csr.hpp"
#include "../src/parallel_sort.hpp"
#include "../src/threads.hpp"
#include "../src/union_find.hpp"

using namespace molmra;

namespace {

// A closed tetrahedron, outward oriented.
Mesh tetrahedron() {
    Mesh m;
    m.add_vertex({0, 0, 0});
    m.add_vertex({1, 0, 0});
    m.add_vertex({0, 1, 0});
    m.add_vertex({0, 0, 1});
    m.add_face(0, 2, 1);
    m.add_face(0, 1, 3);
    m.add_face(0, 3, 2);
    m.add_face(1, 2, 3);
    return m;
}

// Two tetrahedra sharing vertex 0: one non-manifold vertex.
Mesh bow_tie() {
    Mesh bow = tetrahedron();
    bow.add_vertex({-1, 0, 0});
    bow.add_vertex({0, -1, 0});
    bow.add_vertex({0, 0, -1});
    bow.add_face(0, 4, 5);
    bow.add_face(0, 6, 4);
    bow.add_face(0, 5, 6);
    bow.add_face(4, 6, 5);
    return bow;
}

std::string validate_message(const Mesh& m, const ValidateOptions& o = {}) {
    try {
        validate(m, o);
    } catch (const MeshError& e) {
        return e.what();
    }
    return "";
}

bool contains(const std::string& s, const std::string& part) {
    return s.find(part) != std::string::npos;
}

}  // namespace

TEST(Mesh, EmptyHasPositions) {
    const Mesh m;
    EXPECT_EQ(m.num_vertices(), 0u);
    EXPECT_EQ(m.num_faces(), 0u);
    ASSERT_EQ(m.attributes().size(), 1u);
    EXPECT_EQ(m.attributes()[0].name, "position");
    EXPECT_EQ(m.attributes()[0].width, 3);
    EXPECT_TRUE(m.has_attribute("position"));
    EXPECT_EQ(m.num_components(), 3);
    EXPECT_EQ(m.bbox_diagonal(), 0.0);
    EXPECT_NO_THROW(validate(m));
}

TEST(Mesh, VerticesAndAttributes) {
    Mesh m;
    EXPECT_EQ(m.add_vertex({1, 2, 3}), 0u);
    Attribute& q = m.add_attribute("charge");
    q.data[0] = -1.5;
    Attribute& c = m.add_attribute("color", 3, ScalarType::UInt8);
    EXPECT_EQ(c.data.size(), 3u);
    EXPECT_EQ(m.add_vertex({4, 5, 6}), 1u);
    // New vertices get zeros in every attribute.
    EXPECT_EQ(m.attribute("charge").data.size(), 2u);
    EXPECT_EQ(m.attribute("charge").data[0], -1.5);
    EXPECT_EQ(m.attribute("charge").data[1], 0.0);
    EXPECT_EQ(m.attribute("color").data.size(), 6u);
    EXPECT_EQ(m.attribute("color").type, ScalarType::UInt8);
    EXPECT_EQ(m.num_components(), 7);
    EXPECT_EQ(m.position(1), Vec3(4, 5, 6));
    m.set_position(1, {7, 8, 9});
    EXPECT_EQ(m.positions()[3], 7.0);
    EXPECT_EQ(m.attribute("color").at(1), m.attribute("color").data.data() + 3);

    m.resize_vertices(5);
    EXPECT_EQ(m.num_vertices(), 5u);
    EXPECT_EQ(m.positions().size(), 15u);
    EXPECT_EQ(m.attribute("color").data.size(), 15u);
    m.resize_vertices(1);
    EXPECT_EQ(m.attribute("charge").data.size(), 1u);
    EXPECT_EQ(m.position(0), Vec3(1, 2, 3));

    EXPECT_THROW(m.add_attribute("charge"), InvalidArgument);
    EXPECT_THROW(m.add_attribute(""), InvalidArgument);
    EXPECT_THROW(m.add_attribute("w0", 0), InvalidArgument);
    EXPECT_THROW(m.add_attribute("w65", 65), InvalidArgument);
    EXPECT_NO_THROW(m.add_attribute("w64", 64));
    EXPECT_THROW(m.attribute("nope"), InvalidArgument);
    EXPECT_THROW(static_cast<const Mesh&>(m).attribute("nope"), InvalidArgument);
    EXPECT_THROW(m.remove_attribute("position"), InvalidArgument);
    EXPECT_THROW(m.remove_attribute("nope"), InvalidArgument);
    m.remove_attribute("charge");
    EXPECT_FALSE(m.has_attribute("charge"));
    EXPECT_TRUE(m.has_attribute("color"));
}

TEST(Mesh, BoundingBoxDiagonal) {
    Mesh m;
    m.add_vertex({0, 0, 0});
    m.add_vertex({3, 4, 12});
    EXPECT_DOUBLE_EQ(m.bbox_diagonal(), 13.0);
    m.add_vertex({NAN, 0, 0});  // ignored
    EXPECT_DOUBLE_EQ(m.bbox_diagonal(), 13.0);
}

TEST(Mesh, PlyTypeNames) {
    EXPECT_EQ(ply_type_name(ScalarType::Int8), "char");
    EXPECT_EQ(ply_type_name(ScalarType::UInt8), "uchar");
    EXPECT_EQ(ply_type_name(ScalarType::Int16), "short");
    EXPECT_EQ(ply_type_name(ScalarType::UInt16), "ushort");
    EXPECT_EQ(ply_type_name(ScalarType::Int32), "int");
    EXPECT_EQ(ply_type_name(ScalarType::UInt32), "uint");
    EXPECT_EQ(ply_type_name(ScalarType::Float32), "float");
    EXPECT_EQ(ply_type_name(ScalarType::Float64), "double");
}

TEST(Mesh, AnalyzeClosedSurfaces) {
    const TopologyReport t = analyze(tetrahedron());
    EXPECT_EQ(t.vertices, 4u);
    EXPECT_EQ(t.faces, 4u);
    EXPECT_EQ(t.edges, 6u);
    EXPECT_EQ(t.border_edges, 0u);
    EXPECT_EQ(t.components, 1u);
    EXPECT_EQ(t.euler(), 2);
    const TopologyReport s = analyze(make_icosphere(4));
    EXPECT_EQ(s.edges, 3u * s.faces / 2u);
    EXPECT_EQ(s.euler(), 2);
    EXPECT_EQ(s.nonmanifold_vertices + s.nonmanifold_edges + s.inconsistent_edges +
                  s.degenerate_faces + s.duplicate_faces,
              0u);
    const TopologyReport p = analyze(make_patch(4));
    EXPECT_EQ(p.border_edges, 16u);
    EXPECT_EQ(p.euler(), 1);
}

TEST(Mesh, AnalyzeCountsProblems) {
    Mesh m = tetrahedron();
    m.add_vertex({5, 5, 5});                  // isolated
    m.add_face(0, 1, 3);                      // duplicate (also makes 3 non-manifold edges)
    m.add_face(0, 0, 1);                      // repeated index
    const Index c = m.add_vertex({2, 0, 0});  // collinear with 0 and 1
    m.add_face(0, 1, c);                      // zero area
    m.add_face(0, 1, 99);                     // bad index
    m.add_vertex({NAN, 0, 0});
    const TopologyReport t = analyze(m);
    EXPECT_EQ(t.bad_indices, 1u);
    EXPECT_EQ(t.faces, 7u);  // the face with a bad index is not counted
    EXPECT_EQ(t.duplicate_faces, 1u);
    EXPECT_EQ(t.degenerate_faces, 2u);
    EXPECT_EQ(t.isolated_vertices, 2u);
    EXPECT_EQ(t.nonfinite_vertices, 1u);
    EXPECT_GE(t.nonmanifold_edges, 1u);
}

TEST(Mesh, AnalyzeOrientationAndManifoldness) {
    Mesh m = tetrahedron();
    std::swap(m.faces()[0][1], m.faces()[0][2]);
    EXPECT_EQ(analyze(m).inconsistent_edges, 3u);

    // Two tetrahedra sharing a vertex: one non-manifold vertex, one component.
    const Mesh bow = bow_tie();
    TopologyReport t = analyze(bow);
    EXPECT_EQ(t.nonmanifold_vertices, 1u);
    EXPECT_EQ(t.nonmanifold_edges, 0u);
    EXPECT_EQ(t.components, 1u);

    // Three faces on one edge.
    Mesh book;
    for (const Vec3& p :
         {Vec3(0, 0, 0), Vec3(0, 0, 1), Vec3(1, 0, 0), Vec3(-1, 1, 0), Vec3(-1, -1, 0)})
        book.add_vertex(p);
    book.add_face(0, 1, 2);
    book.add_face(1, 0, 3);
    book.add_face(1, 0, 4);
    t = analyze(book);
    EXPECT_EQ(t.nonmanifold_edges, 1u);
    EXPECT_EQ(t.border_edges, 6u);
    EXPECT_EQ(t.components, 1u);

    // Two separate tetrahedra.
    Mesh two = merge_meshes(tetrahedron(), tetrahedron());
    for (Index v = 4; v < 8; ++v) two.set_position(v, two.position(v) + Vec3(3, 0, 0));
    t = analyze(two);
    EXPECT_EQ(t.components, 2u);
    EXPECT_EQ(t.euler(), 4);
}

TEST(Validate, AcceptsValidMeshes) {
    EXPECT_NO_THROW(validate(tetrahedron(), {.require_closed = true}));
    EXPECT_NO_THROW(validate(make_torus(8, 5), {.require_closed = true}));
    EXPECT_NO_THROW(validate(make_patch(3)));
    Mesh iso = tetrahedron();
    iso.add_vertex({9, 9, 9});
    EXPECT_THROW(validate(iso), MeshError);
    EXPECT_NO_THROW(validate(iso, {.require_no_isolated = false}));
}

TEST(Validate, NamesEveryViolation) {
    Mesh m = tetrahedron();
    std::swap(m.faces()[0][1], m.faces()[0][2]);
    m.add_face(1, 2, 3);
    m.add_vertex({7, 7, 7});
    const std::string msg = validate_message(m);
    EXPECT_TRUE(contains(msg, "invalid mesh")) << msg;
    EXPECT_TRUE(contains(msg, "1 duplicate faces")) << msg;
    EXPECT_TRUE(contains(msg, "non-manifold edges")) << msg;
    EXPECT_TRUE(contains(msg, "inconsistent orientation")) << msg;
    EXPECT_TRUE(contains(msg, "1 isolated vertices")) << msg;

    EXPECT_TRUE(
        contains(validate_message(make_patch(2), {.require_closed = true}), "8 border edges"));

    Mesh bad = tetrahedron();
    bad.add_face(0, 1, 17);
    EXPECT_TRUE(contains(validate_message(bad), "1 faces with indices out of range"));
    EXPECT_TRUE(contains(validate_message(bad, {.check_topology = false}),
                         "1 faces with indices out of range"));

    Mesh nan = tetrahedron();
    nan.set_position(2, {0, INFINITY, 0});
    EXPECT_TRUE(contains(validate_message(nan), "1 vertices with NaN or infinite positions"));
    EXPECT_TRUE(contains(validate_message(nan, {.check_topology = false}), "1 vertices with NaN"));

    Mesh degenerate = tetrahedron();
    degenerate.add_face(0, 0, 1);
    EXPECT_TRUE(contains(validate_message(degenerate), "1 degenerate faces"));

    Mesh sizes = tetrahedron();
    sizes.add_attribute("q").data.push_back(1.0);
    const std::string smsg = validate_message(sizes, {.check_topology = false});
    EXPECT_TRUE(contains(smsg, "attribute 'q' holds 5 values, expected 4")) << smsg;
}

TEST(Validate, NonManifoldVertex) {
    EXPECT_TRUE(contains(validate_message(bow_tie()), "1 non-manifold vertices"));
}

TEST(Validate, LargeMesh) {
    const Mesh m = make_icosphere(6);  // 40962 vertices
    const TopologyReport t = analyze(m);
    EXPECT_EQ(t.euler(), 2);
    EXPECT_EQ(t.edges, 3u * m.num_faces() / 2u);
    EXPECT_NO_THROW(validate(m, {.require_closed = true}));
}

// validate() with require_closed certifies closed meshes without the full analysis; on every
// kind of defect the certificate must fail and the full analysis name the problem. Each case
// is checked both ways: the closed-mesh verdict against analyze()'s counts.
TEST(Validate, ClosedCertificateAgreesWithAnalysis) {
    auto valid_by_analysis = [](const Mesh& m, bool no_isolated) {
        const TopologyReport r = analyze(m);
        return r.nonfinite_vertices == 0 && r.bad_indices == 0 && r.degenerate_faces == 0 &&
               r.duplicate_faces == 0 && r.nonmanifold_edges == 0 && r.inconsistent_edges == 0 &&
               r.nonmanifold_vertices == 0 && r.border_edges == 0 &&
               (!no_isolated || r.isolated_vertices == 0);
    };
    std::vector<std::pair<std::string, Mesh>> cases;
    cases.reserve(80);  // also keeps GCC 12's -Warray-bounds false positive on emplace_back away
    cases.emplace_back("tetrahedron", tetrahedron());
    cases.emplace_back("icosphere", make_icosphere(3));
    cases.emplace_back("torus", make_torus(8, 5));
    cases.emplace_back("patch (border)", make_patch(3));
    {
        Mesh m = tetrahedron();  // one face flipped: inconsistent edges
        std::swap(m.faces()[1][1], m.faces()[1][2]);
        cases.emplace_back("flipped face", m);
    }
    {
        Mesh m = tetrahedron();  // the same face twice, opposite orientations: a 2-face pillow
        m.add_vertex({5, 5, 5});
        m.add_vertex({6, 5, 5});
        m.add_vertex({5, 6, 5});
        m.add_face(4, 5, 6);
        m.add_face(4, 6, 5);
        cases.emplace_back("opposite duplicate", m);
    }
    {
        Mesh m = tetrahedron();  // a face repeated: non-manifold edges
        m.add_face(1, 2, 3);
        cases.emplace_back("duplicate", m);
    }
    cases.emplace_back("bow tie", bow_tie());
    {
        Mesh m = tetrahedron();  // zero area
        m.set_position(3, {0.5, 0.5, 0});
        cases.emplace_back("flat", m);
    }
    {
        Mesh m = tetrahedron();
        m.set_position(1, {NAN, 0, 0});
        cases.emplace_back("nan", m);
    }
    {
        Mesh m = tetrahedron();
        m.add_vertex({3, 3, 3});
        cases.emplace_back("isolated", m);
    }
    {
        // A closed bipyramid whose two apexes have valence 100 (the certificate hands
        // high-valence vertices to the full analysis).
        Mesh m;
        const int n = 100;
        for (int k = 0; k < n; ++k)
            m.add_vertex(
                {std::cos(6.283185307179586 * k / n), std::sin(6.283185307179586 * k / n), 0.0});
        m.add_vertex({0, 0, 1});
        m.add_vertex({0, 0, -1});
        for (int k = 0; k < n; ++k) {
            const Index a = static_cast<Index>(k), b = static_cast<Index>((k + 1) % n);
            m.add_face(a, b, n);
            m.add_face(b, a, n + 1);
        }
        cases.emplace_back("bipyramid", m);
    }
    const std::size_t bipyramid = cases.size() - 1;
    // Random damage to a closed mesh: a corner moved to another vertex, two corners swapped
    // (a flipped face), or a corner of one face exchanged with one of another.
    std::uint64_t state = 99;
    auto pick = [&state](std::size_t n) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return static_cast<std::size_t>((state >> 33) % n);
    };
    for (int k = 0; k < 60; ++k) {
        Mesh m = make_icosphere(1);
        for (int edit = 0; edit <= k % 3; ++edit) {
            Face& f = m.faces()[pick(m.num_faces())];
            const std::size_t c = pick(3), how = pick(3);
            if (how == 0)
                f[c] = static_cast<Index>(pick(m.num_vertices()));
            else if (how == 1)
                std::swap(f[c], f[(c + 1) % 3]);
            else
                std::swap(f[c], m.faces()[pick(m.num_faces())][pick(3)]);
        }
        cases.emplace_back("damaged " + std::to_string(k), m);
    }
    for (const auto& [name, m] : cases)
        for (bool no_isolated : {true, false})
            for (int threads : {1, 2, 3}) {  // the certificate's verdict is the same for any count
                const std::string msg = validate_message(m, {.require_closed = true,
                                                             .require_no_isolated = no_isolated,
                                                             .threads = threads});
                EXPECT_EQ(msg.empty(), valid_by_analysis(m, no_isolated))
                    << name << " threads " << threads << ": " << msg;
            }
    // A negative thread count is refused, not taken as "all cores".
    EXPECT_THROW(validate(cases[0].second, {.require_closed = true, .threads = -1}),
                 InvalidArgument);
    // Sanity of the cases themselves.
    EXPECT_TRUE(valid_by_analysis(cases[0].second, true));
    EXPECT_TRUE(valid_by_analysis(cases[bipyramid].second, true));
    std::size_t damaged_invalid = 0;
    for (std::size_t c = bipyramid + 1; c < cases.size(); ++c)
        damaged_invalid += !valid_by_analysis(cases[c].second, true);
    EXPECT_GT(damaged_invalid, 40u);
    EXPECT_FALSE(valid_by_analysis(cases[5].second, true));
}

// The internal CSR builds: every row holds its items in the order they were given, empty rows
// included; and the even split of a range into runs.
TEST(InternalHelpers, RowsKeepOrderAndCutsAreEven) {
    std::mt19937 rng(7);
    for (std::size_t rows : {std::size_t{1}, std::size_t{5}, std::size_t{300}, std::size_t{9000}}) {
        std::vector<std::pair<std::size_t, int>> pairs;
        for (int q = 0; q < 20000; ++q)
            pairs.emplace_back(std::uniform_int_distribution<std::size_t>(0, rows - 1)(rng), q);
        std::vector<std::uint32_t> start, start3;
        std::vector<int> items, items3;
        auto all_pairs = [&](auto&& emit) {
            for (const auto& [r, x] : pairs) emit(r, x);
        };
        detail::build_rows(rows, all_pairs, start, items);
        // Three threads (each owning a run of rows) build the same rows.
        detail::build_rows(rows, all_pairs, start3, items3, 3);
        EXPECT_EQ(start3, start);
        EXPECT_EQ(items3, items);
        ASSERT_EQ(start.size(), rows + 1);
        ASSERT_EQ(items.size(), pairs.size());
        std::vector<std::vector<int>> want(rows);
        for (const auto& [row, x] : pairs) want[row].push_back(x);
        for (std::size_t r = 0; r < rows; ++r)
            EXPECT_EQ(std::vector<int>(items.begin() + start[r], items.begin() + start[r + 1]),
                      want[r])
                << "row " << r;
        // Rows worked out one by one (by the thread owning them): the same rows, for 1, 2
        // and 3 threads.
        for (int threads : {1, 2, 3}) {
            std::vector<std::uint32_t> run_start;
            std::vector<int> run_items;
            detail::build_rows_in_runs(
                rows,
                [&](std::size_t r, std::vector<int>& out) {
                    out.insert(out.end(), want[r].begin(), want[r].end());
                },
                run_start, run_items, threads);
            EXPECT_EQ(run_start, start) << threads << " threads";
            EXPECT_EQ(run_items, items) << threads << " threads";
        }
    }
    for (std::size_t n : {std::size_t{0}, std::size_t{7}, std::size_t{1000003}})
        for (int parts : {1, 2, 3, 16}) {
            const std::vector<std::size_t> cut = detail::even_cuts(n, parts);
            ASSERT_EQ(cut.size(), static_cast<std::size_t>(parts) + 1);
            EXPECT_EQ(cut.front(), 0u);
            EXPECT_EQ(cut.back(), n);
            for (int t = 0; t < parts; ++t) {
                const std::size_t len =
                    cut[static_cast<std::size_t>(t) + 1] - cut[static_cast<std::size_t>(t)];
                EXPECT_LE(len, n / static_cast<std::size_t>(parts) + 1);
                EXPECT_GE(len, n / static_cast<std::size_t>(parts));
            }
        }
}

// Unions made by several threads at once give the sets (and representatives, the smallest
// elements) of the same unions made one by one.
TEST(InternalHelpers, ConcurrentUnionsGiveTheSameSets) {
    std::mt19937 rng(3);
    const std::size_t n = 200000;
    std::vector<std::pair<Index, Index>> edges;
    std::uniform_int_distribution<Index> any(0, static_cast<Index>(n - 1));
    for (std::size_t e = 0; e < 150000; ++e) edges.emplace_back(any(rng), any(rng));
    for (std::size_t e = 0; e + 1 < 5000; ++e)  // one long chain too
        edges.emplace_back(static_cast<Index>(e), static_cast<Index>(e + 1));
    detail::UnionFind one(n), many(n);
    for (const auto& [a, b] : edges) one.unite(a, b);
    std::vector<std::thread> threads;
    for (std::size_t t = 0; t < 4; ++t)
        threads.emplace_back([&, t] {
            for (std::size_t e = t; e < edges.size(); e += 4)
                many.unite_concurrent(edges[e].first, edges[e].second);
        });
    for (std::thread& th : threads) th.join();
    std::size_t sets = 0;
    for (Index v = 0; v < n; ++v) {
        ASSERT_EQ(one.find(v), many.find(v)) << v;
        sets += one.find(v) == v;
    }
    EXPECT_GT(sets, 1000u);  // many sets of several sizes, not one
    EXPECT_LT(sets, n / 2);
}

// The threaded sorts of the surface merge give std::sort's order: keys of a few bits up to
// all 64 (one to six radix passes), unique or with many ties (then ordered by value), values
// in any order, small arrays (std::sort itself) and large ones, one to three threads.
TEST(InternalHelpers, ThreadedSortsMatchStdSort) {
    std::mt19937_64 rng(11);
    for (int bits : {0, 5, 33, 64})
        for (std::size_t n : {std::size_t{1000}, std::size_t{70000}, std::size_t{300001}})
            for (bool ties : {false, true}) {
                std::vector<std::pair<std::uint64_t, std::uint32_t>> v(n);
                const std::uint64_t mask =
                    bits == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
                const std::uint64_t base = bits == 64 ? 0 : std::uint64_t{123456789} << 20;
                for (std::size_t q = 0; q < n; ++q) {
                    std::uint64_t k = rng() & mask;
                    if (ties) k &= ~std::uint64_t{7};  // runs of equal keys
                    v[q] = {base + k, static_cast<std::uint32_t>(rng())};
                }
                std::vector<std::pair<std::uint64_t, std::uint32_t>> want = v;
                std::sort(want.begin(), want.end());
                for (int threads : {1, 2, 3}) {
                    std::vector<std::pair<std::uint64_t, std::uint32_t>> got = v;
                    detail::sort_pairs(got, threads);
                    EXPECT_EQ(got, want)
                        << bits << " bits, n " << n << ", ties " << ties << ", threads " << threads;
                    std::vector<std::uint64_t> keys(n), keys_want(n);
                    for (std::size_t q = 0; q < n; ++q) keys[q] = keys_want[q] = v[q].first;
                    std::sort(keys_want.begin(), keys_want.end());
                    detail::parallel_sort(keys, threads);
                    EXPECT_EQ(keys, keys_want);
                }
            }
}
