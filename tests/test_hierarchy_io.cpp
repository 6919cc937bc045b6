// Tests of the Hierarchy accessors, validate(), and the .mra file format (docs/format.md):
// bit-exact round trips and hostile input (every byte flip, every truncation, crafted
// counts with valid checksums).
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/shapes.hpp>
#include <numbers>
#include <span>
#include <string>
#include <vector>

namespace {

using namespace molmra;

// ---------------------------------------------------------------------------------------
// A hand-built, consistent hierarchy: M^0 is an octahedron (0:+x 1:-x 2:+y 3:-y 4:+z 5:-z),
// level 0 collapses 5 into 0, level 1 collapses 4 into 2, and the base M^2 is the
// tetrahedron {0,1,2,3}. Attributes: position (3), charge (1), color (3): 7 components.
// Rows are strictly increasing; `removed` lists the collapsed vertices in collapse order.

Level make_level(std::vector<Index> rows, std::vector<Index> removed, std::vector<Index> parent,
                 std::vector<Index> left, std::vector<Index> right,
                 const std::vector<std::vector<Index>>& rings, int nc, double seed) {
    Level l;
    l.rows.assign(rows.begin(), rows.end());
    l.removed.assign(removed.begin(), removed.end());
    l.parent.assign(parent.begin(), parent.end());
    l.left.assign(left.begin(), left.end());
    l.right.assign(right.begin(), right.end());
    l.offsets.push_back(0);
    for (std::size_t i = 0; i < rings.size(); ++i) {
        for (const Index w : rings[i]) {
            l.ring.push_back(w);
            // Not uniform on purpose, and with values whose bits must survive exactly.
            l.weights.push_back(static_cast<float>(1.0 / static_cast<double>(rings[i].size())) +
                                (w % 2 ? 1e-9f : -1e-9f));
        }
        l.offsets.push_back(static_cast<std::uint32_t>(l.ring.size()));
        l.closed.push_back(1);
        l.scheme.push_back(static_cast<std::uint8_t>(i % 3));
    }
    for (std::size_t i = 0; i < l.rows.size() * static_cast<std::size_t>(nc); ++i)
        l.details.push_back(seed * std::sin(static_cast<double>(i) + 0.5) *
                            std::pow(10.0, static_cast<double>(i % 5) - 2));
    return l;
}

Hierarchy make_hierarchy() {
    Hierarchy h;
    h.num_vertices = 6;
    h.attributes = {{"position", 3, ScalarType::Float64},
                    {"charge", 1, ScalarType::Float32},
                    {"color", 3, ScalarType::UInt8}};
    h.cost = CollapseCost::Quadric;
    h.weights = WeightScheme::MeanValue;
    const int nc = h.num_components();
    // Level 0 (M^0 = octahedron): rings in counter-clockwise order.
    h.levels.push_back(make_level(
        {0, 1, 2, 3, 4, 5}, {5}, {0}, {3}, {2},
        {{2, 4, 3, 5}, {4, 2, 5, 3}, {4, 0, 5, 1}, {4, 1, 5, 0}, {0, 2, 1, 3}, {0, 3, 1, 2}}, nc,
        1.0));
    // Level 1 (M^1 = square pyramid with apex 4).
    h.levels.push_back(make_level({0, 1, 2, 3, 4}, {4}, {2}, {1}, {0},
                                  {{2, 4, 3, 1}, {4, 2, 0, 3}, {4, 0, 1}, {4, 1, 0}, {0, 2, 1, 3}},
                                  nc, -3.0));
    h.levels[1].closed[2] = 0;  // some open rows too
    h.base_vertices = {0, 1, 2, 3};
    h.base_faces = {{1, 3, 2}, {3, 0, 2}, {1, 2, 0}, {3, 1, 0}};
    const double special[] = {0.0,      -0.0,    std::numeric_limits<double>::denorm_min(),
                              1e300,    -1e-300, std::numbers::pi,
                              1.0 / 3.0};
    for (std::size_t i = 0; i < h.base_vertices.size() * static_cast<std::size_t>(nc); ++i)
        h.base_values.push_back(special[i % 7] + static_cast<double>(i / 7));
    return h;
}

// The same octahedron decomposed in one level that removes both poles, 5 then 4: the
// collapse order is not the row order.
Hierarchy make_one_level_hierarchy() {
    Hierarchy h = make_hierarchy();
    const int nc = h.num_components();
    h.levels.pop_back();
    h.levels[0] = make_level(
        {0, 1, 2, 3, 4, 5}, {5, 4}, {0, 2}, {3, 1}, {2, kInvalid},
        {{2, 4, 3, 5}, {4, 2, 5, 3}, {4, 0, 5, 1}, {4, 1, 5, 0}, {0, 2, 1, 3}, {0, 3, 1, 2}}, nc,
        2.0);
    return h;
}

// Bit-exact equality of two double or float arrays (distinguishes -0.0 from 0.0).
template <class T>
bool same_bits(std::span<const T> a, std::span<const T> b) {
    using U = std::conditional_t<sizeof(T) == 8, std::uint64_t, std::uint32_t>;
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i)
        if (std::bit_cast<U>(a[i]) != std::bit_cast<U>(b[i])) return false;
    return true;
}

void expect_equal(const Hierarchy& a, const Hierarchy& b) {
    EXPECT_EQ(a.num_vertices, b.num_vertices);
    ASSERT_EQ(a.attributes.size(), b.attributes.size());
    for (std::size_t i = 0; i < a.attributes.size(); ++i) {
        EXPECT_EQ(a.attributes[i].name, b.attributes[i].name);
        EXPECT_EQ(a.attributes[i].width, b.attributes[i].width);
        EXPECT_EQ(a.attributes[i].type, b.attributes[i].type);
    }
    EXPECT_EQ(a.cost, b.cost);
    EXPECT_EQ(a.weights, b.weights);
    EXPECT_EQ(a.base_vertices, b.base_vertices);
    EXPECT_EQ(a.base_faces, b.base_faces);
    EXPECT_TRUE(same_bits<double>(a.base_values, b.base_values));
    ASSERT_EQ(a.levels.size(), b.levels.size());
    for (std::size_t k = 0; k < a.levels.size(); ++k) {
        const Level &x = a.levels[k], &y = b.levels[k];
        EXPECT_EQ(x.rows, y.rows) << "level " << k;
        EXPECT_EQ(x.removed, y.removed) << "level " << k;
        EXPECT_EQ(x.parent, y.parent) << "level " << k;
        EXPECT_EQ(x.left, y.left) << "level " << k;
        EXPECT_EQ(x.right, y.right) << "level " << k;
        EXPECT_EQ(x.closed, y.closed) << "level " << k;
        EXPECT_EQ(x.offsets, y.offsets) << "level " << k;
        EXPECT_EQ(x.ring, y.ring) << "level " << k;
        EXPECT_TRUE(same_bits<float>(x.weights, y.weights)) << "level " << k;
        EXPECT_EQ(x.scheme, y.scheme) << "level " << k;
        EXPECT_TRUE(same_bits<double>(x.details, y.details)) << "level " << k;
    }
}

// Expects @p f to throw an IoError whose message contains @p needle.
void expect_io_error(const std::function<void()>& f, const std::string& needle) {
    try {
        f();
        ADD_FAILURE() << "no IoError (expected one mentioning '" << needle << "')";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << "wrong exception type: " << e.what();
    }
}

// ---------------------------------------------------------------------------------------
// An independent implementation of the container layout, to craft files.

std::uint32_t crc32_ref(std::string_view s) {
    std::uint32_t c = 0xffffffffu;
    for (const unsigned char b : s) {
        c ^= b;
        for (int i = 0; i < 8; ++i) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return ~c;
}

template <class T>
T get_le(const std::string& s, std::size_t at) {
    std::uint64_t u = 0;
    for (std::size_t i = sizeof(T); i-- > 0;) u = (u << 8) | static_cast<unsigned char>(s[at + i]);
    return static_cast<T>(u);
}

template <class T>
void set_le(std::string& s, std::size_t at, T v) {
    auto u = static_cast<std::uint64_t>(v);
    for (std::size_t i = 0; i < sizeof(T); ++i, u >>= 8) s[at + i] = static_cast<char>(u & 0xff);
}

struct Section {
    std::string tag, data;
};

std::vector<Section> split_file(const std::string& f) {
    std::vector<Section> out;
    const auto n = get_le<std::uint32_t>(f, 16);
    for (std::uint32_t i = 0; i < n; ++i) {
        const std::size_t e = 24 + 28 * std::size_t{i};
        const auto off = get_le<std::uint64_t>(f, e + 4), size = get_le<std::uint64_t>(f, e + 12);
        out.push_back({f.substr(e, 4), f.substr(off, size)});
    }
    return out;
}

std::string join_file(const std::vector<Section>& secs) {
    std::string f("\x89MRA\r\n\x1a\n", 8);
    f.resize(24 + 28 * secs.size());
    set_le<std::uint32_t>(f, 8, 2);
    set_le<std::uint32_t>(f, 12, 0x01020304);
    set_le<std::uint32_t>(f, 16, static_cast<std::uint32_t>(secs.size()));
    set_le<std::uint32_t>(f, 20, 0);
    for (std::size_t i = 0; i < secs.size(); ++i) {
        const std::size_t e = 24 + 28 * i;
        f.replace(e, 4, secs[i].tag);
        set_le<std::uint64_t>(f, e + 4, f.size());
        set_le<std::uint64_t>(f, e + 12, secs[i].data.size());
        set_le<std::uint32_t>(f, e + 20, crc32_ref(secs[i].data));
        set_le<std::uint32_t>(f, e + 24, 0);
        f += secs[i].data;
    }
    return f;
}

Section& section(std::vector<Section>& secs, const std::string& tag) {
    for (auto& s : secs)
        if (s.tag == tag) return s;
    throw std::runtime_error("no section " + tag);
}

// Parses @p bytes; a crafted file must give an IoError mentioning @p needle.
void expect_parse_error(const std::string& bytes, const std::string& needle) {
    expect_io_error([&] { parse_hierarchy(bytes, "crafted.mra"); }, needle);
}

// ---------------------------------------------------------------------------------------

TEST(HierarchyEnums, NamesRoundTrip) {
    for (auto s : {WeightScheme::Cotangent, WeightScheme::MeanValue, WeightScheme::Uniform})
        EXPECT_EQ(parse_weight_scheme(to_string(s)), s);
    for (auto c : {CollapseCost::Edge, CollapseCost::Quadric, CollapseCost::Dihedral})
        EXPECT_EQ(parse_collapse_cost(to_string(c)), c);
    EXPECT_EQ(parse_weight_scheme("cotan"), WeightScheme::Cotangent);
    EXPECT_EQ(parse_weight_scheme("cotangent"), WeightScheme::Cotangent);
    EXPECT_EQ(parse_weight_scheme("meanvalue"), WeightScheme::MeanValue);
    EXPECT_EQ(parse_weight_scheme("uniform"), WeightScheme::Uniform);
    EXPECT_EQ(parse_collapse_cost("edge"), CollapseCost::Edge);
    EXPECT_EQ(parse_collapse_cost("quadric"), CollapseCost::Quadric);
    EXPECT_EQ(parse_collapse_cost("dihedral"), CollapseCost::Dihedral);
    EXPECT_THROW(parse_weight_scheme("harmonic"), InvalidArgument);
    EXPECT_THROW(parse_weight_scheme(""), InvalidArgument);
    EXPECT_THROW(parse_collapse_cost("volume"), InvalidArgument);
}

TEST(HierarchyAccessors, CountsOffsetsAndMemory) {
    const Hierarchy h = make_hierarchy();
    EXPECT_EQ(h.num_components(), 7);
    EXPECT_EQ(h.num_levels(), 2);
    EXPECT_EQ(h.level_vertices(0), 6u);
    EXPECT_EQ(h.level_vertices(1), 5u);
    EXPECT_EQ(h.level_vertices(2), 4u);
    EXPECT_THROW(h.level_vertices(3), InvalidArgument);
    EXPECT_THROW(h.level_vertices(-1), InvalidArgument);
    EXPECT_EQ(h.component_offset("position"), 0);
    EXPECT_EQ(h.component_offset("charge"), 3);
    EXPECT_EQ(h.component_offset("color"), 4);
    EXPECT_THROW(h.component_offset("normal"), InvalidArgument);

    // Level 0: 6 rows, 1 removed, 24 ring entries; level 1: 5 rows, 1 removed, 18 entries.
    auto level_bytes = [](std::size_t rows, std::size_t removed, std::size_t nnz) {
        return rows * 4 + removed * 16 + rows * 2 + (rows + 1) * 4 + nnz * (4 + 4) + rows * 7 * 8;
    };
    const std::size_t expected =
        4 * 4 + 4 * 12 + 4 * 7 * 8 + level_bytes(6, 1, 24) + level_bytes(5, 1, 18);
    EXPECT_EQ(h.memory_bytes(), expected);

    Hierarchy empty;
    EXPECT_EQ(empty.memory_bytes(), 0u);
    EXPECT_EQ(empty.level_vertices(0), 0u);
}

TEST(HierarchyValidate, AcceptsConsistent) {
    EXPECT_NO_THROW(validate(make_hierarchy()));
    Hierarchy h = make_hierarchy();
    h.levels[0].right[0] = kInvalid;  // a border edge
    EXPECT_NO_THROW(validate(h));
    // Several removed vertices per level, collapse order different from row order.
    EXPECT_NO_THROW(validate(make_one_level_hierarchy()));
    // Base only: no levels.
    Hierarchy b;
    b.attributes = {{"position", 3, ScalarType::Float64}};
    b.num_vertices = 4;
    b.base_vertices = {0, 1, 2, 3};
    b.base_faces = {{1, 3, 2}, {3, 0, 2}, {1, 2, 0}, {3, 1, 0}};
    b.base_values.assign(12, 0.5);
    EXPECT_NO_THROW(validate(b));
}

TEST(HierarchyValidate, CatchesEachStructuralProblem) {
    struct Case {
        const char* what;
        std::function<void(Hierarchy&)> mutate;
        const char* needle;
    };
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    const std::vector<Case> cases = {
        {"no attributes", [](Hierarchy& h) { h.attributes.clear(); }, "no attributes"},
        {"attribute 0 not position",
         [](Hierarchy& h) { std::swap(h.attributes[0], h.attributes[2]); }, "attribute 0"},
        {"position width", [](Hierarchy& h) { h.attributes[0].width = 2; }, "attribute 0"},
        {"empty name", [](Hierarchy& h) { h.attributes[1].name.clear(); }, "empty name"},
        {"duplicate name", [](Hierarchy& h) { h.attributes[2].name = "charge"; }, "twice"},
        {"width 0", [](Hierarchy& h) { h.attributes[1].width = 0; }, "width 0"},
        {"width 65", [](Hierarchy& h) { h.attributes[1].width = 65; }, "width 65"},
        {"components changed", [](Hierarchy& h) { h.attributes[1].width = 2; }, "detail values"},
        {"num_vertices", [](Hierarchy& h) { h.num_vertices = 7; }, "rows but the hierarchy has"},
        {"removed > rows", [](Hierarchy& h) { h.levels[1].removed.assign(9, 4); }, "removes 9"},
        {"split sizes", [](Hierarchy& h) { h.levels[0].left.push_back(1); }, "split records"},
        {"split sizes vs removed", [](Hierarchy& h) { h.levels[0].removed.push_back(4); },
         "expected 2"},
        {"removed not a row", [](Hierarchy& h) { h.levels[1].removed[0] = 5; },
         "removed entry 0 is vertex 5, which is not a row"},
        {"removed out of range", [](Hierarchy& h) { h.levels[0].removed[0] = 6; },
         "removed entry 0 is vertex 6"},
        {"removed twice",
         [](Hierarchy& h) {
             Level& l = h.levels[0];
             l.removed = {5, 5};
             l.parent = {0, 0};
             l.left = {3, 3};
             l.right = {2, 2};
         },
         "vertex 5 is removed twice"},
        {"parent is another removed vertex",
         [](Hierarchy& h) {
             Level& l = h.levels[0];
             l.removed = {5, 4};
             l.parent = {0, 5};
             l.left = {3, 1};
             l.right = {2, 0};
         },
         "removed vertex 4 has parent 5, which is not a surviving vertex"},
        {"left is removed", [](Hierarchy& h) { h.levels[0].left[0] = 5; },
         "left vertex 5, which is not a surviving"},
        {"parent not survivor", [](Hierarchy& h) { h.levels[0].parent[0] = 5; }, "parent 5"},
        {"parent out of range", [](Hierarchy& h) { h.levels[0].parent[0] = 100; }, "parent 100"},
        {"left out of range", [](Hierarchy& h) { h.levels[1].left[0] = 6; }, "left vertex 6"},
        {"left is parent", [](Hierarchy& h) { h.levels[1].left[0] = 2; }, "equal to its parent"},
        {"right out of range", [](Hierarchy& h) { h.levels[1].right[0] = 1000; },
         "right vertex 1000"},
        {"right is left", [](Hierarchy& h) { h.levels[1].right[0] = 1; }, "right vertex 1"},
        {"right is itself", [](Hierarchy& h) { h.levels[1].right[0] = 4; },
         "right vertex 4 equal to itself"},
        {"right not in M^k", [](Hierarchy& h) { h.levels[1].right[0] = 5; },
         "right vertex 5, which is not a vertex of M^1"},
        {"closed sizes", [](Hierarchy& h) { h.levels[0].closed.pop_back(); }, "closed flags"},
        {"closed value", [](Hierarchy& h) { h.levels[0].closed[1] = 2; }, "closed flag 2"},
        {"scheme sizes", [](Hierarchy& h) { h.levels[1].scheme.push_back(0); }, "weight schemes"},
        {"scheme value", [](Hierarchy& h) { h.levels[1].scheme[2] = 3; }, "weight scheme 3"},
        {"offsets size", [](Hierarchy& h) { h.levels[0].offsets.pop_back(); }, "ring offsets for"},
        {"offsets start", [](Hierarchy& h) { h.levels[0].offsets[0] = 1; }, "start at 1"},
        {"offsets non-monotone",
         [](Hierarchy& h) { std::swap(h.levels[0].offsets[2], h.levels[0].offsets[3]); },
         "decrease"},
        {"offsets end",
         [](Hierarchy& h) {
             h.levels[1].ring.push_back(0);
             h.levels[1].weights.push_back(0);
         },
         "end at"},
        {"weights size", [](Hierarchy& h) { h.levels[1].weights.pop_back(); }, "weights for"},
        {"ring entry out of range", [](Hierarchy& h) { h.levels[0].ring[3] = 6; }, "out of range"},
        {"ring entry not in M^k", [](Hierarchy& h) { h.levels[1].ring[0] = 5; },
         "not a vertex of M^1"},
        {"ring entry self", [](Hierarchy& h) { h.levels[1].ring[0] = 0; }, "the vertex itself"},
        {"NaN weight", [nan](Hierarchy& h) { h.levels[0].weights[7] = static_cast<float>(nan); },
         "weight 7"},
        {"Inf detail", [inf](Hierarchy& h) { h.levels[1].details[10] = -inf; }, "not finite"},
        {"NaN detail", [nan](Hierarchy& h) { h.levels[0].details[5 * 7 + 2] = nan; },
         "detail of vertex 5 component 2"},
        {"details size", [](Hierarchy& h) { h.levels[0].details.pop_back(); }, "detail values"},
        {"row out of range", [](Hierarchy& h) { h.levels[1].rows[4] = 6; }, "vertex 6"},
        {"level 0 row out of range", [](Hierarchy& h) { h.levels[0].rows[5] = 60; },
         "row 5 is vertex 60, out of range"},
        {"duplicate row", [](Hierarchy& h) { h.levels[0].rows[1] = 0; },
         "rows are not strictly increasing (row 0 is 0, row 1 is 0)"},
        {"rows not increasing",
         [](Hierarchy& h) { std::swap(h.levels[0].rows[2], h.levels[0].rows[3]); },
         "strictly increasing"},
        {"removed row at the end not increasing",
         [](Hierarchy& h) { std::swap(h.levels[0].rows[4], h.levels[0].rows[5]); },
         "row 4 is 5, row 5 is 4"},
        {"survivors mismatch",
         [](Hierarchy& h) {
             h.levels[1].rows[4] = 5;
             h.levels[1].removed[0] = 5;
         },
         "level 1 has vertex 5, which is not a survivor of level 0"},
        {"survivors count", [](Hierarchy& h) { h.levels[1].rows.pop_back(); },
         "5 survivors but level 1 has 4 rows"},
        {"removed set differs from the rows dropped",
         [](Hierarchy& h) {
             // Level 0 removes 4 (a row, parent/left/right valid) but level 1 still has 4 and
             // lacks 5.
             h.levels[0].removed[0] = 4;
             h.levels[0].right[0] = 5;
         },
         "level 1 has vertex 4, which is not a survivor of level 0"},
        {"base mismatch",
         [](Hierarchy& h) {
             h.base_vertices = {0, 1, 2, 4};
             h.base_faces = {{0, 1, 2}};
         },
         "not the base vertices"},
        {"base size", [](Hierarchy& h) { h.base_vertices.pop_back(); }, "base has 3"},
        {"last level removes a base vertex",
         [](Hierarchy& h) {
             h.levels[1].removed[0] = 3;
             h.levels[1].right[0] = 4;
         },
         "not the base vertices"},
        {"base values size", [](Hierarchy& h) { h.base_values.pop_back(); }, "base values"},
        {"NaN base value", [nan](Hierarchy& h) { h.base_values[5] = nan; },
         "base value of vertex 0 component 5"},
        {"base face not base vertex", [](Hierarchy& h) { h.base_faces[1][2] = 4; }, "base face 1"},
        {"base face out of range", [](Hierarchy& h) { h.base_faces[0][0] = kInvalid; },
         "base face 0"},
        {"base face degenerate",
         [](Hierarchy& h) {
             h.base_faces[3] = {3, 3, 0};
         },
         "repeats"},
        {"bad cost", [](Hierarchy& h) { h.cost = static_cast<CollapseCost>(7); }, "collapse cost"},
        {"bad weights", [](Hierarchy& h) { h.weights = static_cast<WeightScheme>(3); },
         "weight scheme"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.what);
        Hierarchy h = make_hierarchy();
        c.mutate(h);
        expect_io_error([&] { validate(h, "test-source"); }, c.needle);
        try {
            validate(h, "test-source");
        } catch (const IoError& e) {
            EXPECT_EQ(std::string(e.what()).rfind("test-source: ", 0), 0u) << e.what();
        }
    }
    // Base-only hierarchies: base vertices must be strictly increasing, num_vertices match.
    Hierarchy b;
    b.attributes = {{"position", 3, ScalarType::Float64}};
    b.num_vertices = 3;
    b.base_vertices = {0, 2, 1};
    b.base_values.assign(9, 0.0);
    expect_io_error([&] { validate(b, "b"); }, "strictly increasing");
    b.base_vertices = {0, 1, 2};
    b.num_vertices = 4;
    expect_io_error([&] { validate(b, "b"); }, "no levels");
}

TEST(HierarchyIo, RoundTripIsBitExact) {
    Hierarchy h = make_hierarchy();
    h.levels[0].right[0] = kInvalid;
    const std::string bytes = serialize_hierarchy(h);
    const Hierarchy g = parse_hierarchy(bytes, "memory");
    expect_equal(h, g);
    EXPECT_EQ(serialize_hierarchy(g), bytes);
    EXPECT_EQ(serialize_hierarchy(h), bytes);  // deterministic
    EXPECT_EQ(bytes.substr(0, 8), std::string("\x89MRA\r\n\x1a\n", 8));

    // The documented size: 304 (header + table) + META + BASE + LEVL + per-level data.
    std::size_t meta = 24 + (12 + 8) + (12 + 6) + (12 + 5);
    std::size_t basesec = 8 + 4 * (7 * 8 + 4) + 4 * 12;
    auto level = [](std::size_t rows, std::size_t removed, std::size_t nnz) {
        return 12 + rows * (4 + 2 + 4 + 7 * 8) + 4 + removed * 16 + nnz * 8;
    };
    EXPECT_EQ(bytes.size(), 304 + meta + basesec + level(6, 1, 24) + level(5, 1, 18));

    // SPLT holds one 16-byte record per removed vertex: vertex, parent, left, right.
    auto secs = split_file(bytes);
    const std::string& splt = section(secs, "SPLT").data;
    ASSERT_EQ(splt.size(), 32u);
    const std::uint32_t expected[8] = {5, 0, 3, 0xffffffffu, 4, 2, 1, 0};
    for (std::size_t i = 0; i < 8; ++i)
        EXPECT_EQ(get_le<std::uint32_t>(splt, 4 * i), expected[i]) << i;

    // Several removed vertices in one level, in an order that is not the row order.
    const Hierarchy one = make_one_level_hierarchy();
    const Hierarchy back = parse_hierarchy(serialize_hierarchy(one), "one");
    expect_equal(one, back);
    EXPECT_EQ(back.levels[0].removed, (Buffer<Index>{5, 4}));
}

TEST(HierarchyIo, RoundTripSmallCases) {
    // No levels, base only.
    Hierarchy b;
    b.attributes = {{"position", 3, ScalarType::Float64}};
    b.num_vertices = 4;
    b.base_vertices = {0, 1, 2, 3};
    b.base_faces = {{1, 3, 2}, {3, 0, 2}, {1, 2, 0}, {3, 1, 0}};
    b.base_values = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0};
    expect_equal(b, parse_hierarchy(serialize_hierarchy(b), "b"));
    // Completely empty.
    Hierarchy e;
    e.attributes = {{"position", 3, ScalarType::Float64}};
    expect_equal(e, parse_hierarchy(serialize_hierarchy(e), "e"));
}

TEST(HierarchyIo, SerializeRejectsInvalid) {
    Hierarchy h = make_hierarchy();
    h.levels[0].ring[0] = 77;
    EXPECT_THROW(serialize_hierarchy(h), IoError);
}

TEST(HierarchyIo, ChecksumsMatchZlibCrc32) {
    EXPECT_EQ(crc32_ref("123456789"), 0xcbf43926u);
    const std::string f = serialize_hierarchy(make_hierarchy());
    ASSERT_EQ(get_le<std::uint32_t>(f, 16), 10u);
    for (std::size_t i = 0; i < 10; ++i) {
        const std::size_t e = 24 + 28 * i;
        const auto off = get_le<std::uint64_t>(f, e + 4), size = get_le<std::uint64_t>(f, e + 12);
        EXPECT_EQ(get_le<std::uint32_t>(f, e + 20),
                  crc32_ref(std::string_view(f).substr(off, size)))
            << f.substr(e, 4);
    }
    // The independent re-encoder reproduces the writer's bytes exactly.
    EXPECT_EQ(join_file(split_file(f)), f);
}

TEST(HierarchyIo, EverySingleByteFlipIsDetected) {
    const Hierarchy h = make_hierarchy();
    const std::string good = serialize_hierarchy(h);
    std::size_t undetected = 0;
    for (std::size_t i = 0; i < good.size(); ++i) {
        for (const unsigned x : {0x01u, 0x80u, 0xffu}) {
            std::string bad = good;
            bad[i] = static_cast<char>(static_cast<unsigned char>(bad[i]) ^ x);
            try {
                const Hierarchy g = parse_hierarchy(bad, "flip");
                ++undetected;
                expect_equal(h, g);  // anything not detected must at least be harmless
            } catch (const IoError&) {
            } catch (const std::exception& e) {
                ADD_FAILURE() << "byte " << i << " ^ " << x << ": non-IoError " << e.what();
            }
        }
    }
    EXPECT_EQ(undetected, 0u);
}

TEST(HierarchyIo, EveryTruncationIsDetected) {
    const std::string good = serialize_hierarchy(make_hierarchy());
    for (std::size_t n = 0; n < good.size(); ++n) {
        try {
            parse_hierarchy(good.substr(0, n), "cut");
            ADD_FAILURE() << "truncation at " << n << " not detected";
        } catch (const IoError& e) {
            EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos)
                << n << ": " << e.what();
        } catch (const std::exception& e) {
            ADD_FAILURE() << "truncation at " << n << ": non-IoError " << e.what();
        }
    }
    expect_parse_error("", "truncated");
}

TEST(HierarchyIo, HeaderErrors) {
    const std::string good = serialize_hierarchy(make_hierarchy());
    std::string f = good;
    f[1] = 'X';
    expect_parse_error(f, "not a molmra hierarchy file");
    expect_parse_error("ply\nformat ascii 1.0\nelement vertex 0\nend_header\n",
                       "not a molmra hierarchy file");
    expect_parse_error(std::string("\x89MRA\n\x1a\n", 7) + good.substr(8), "line endings");

    f = good;
    set_le<std::uint32_t>(f, 8, 3);
    expect_parse_error(f, "version 3 is newer than this molmra supports (2)");
    set_le<std::uint32_t>(f, 8, 1);  // double-precision weights: a clear refusal
    expect_parse_error(f, "version 1 (double-precision weights");
    set_le<std::uint32_t>(f, 8, 0);
    expect_parse_error(f, "version 0");

    f = good;
    set_le<std::uint32_t>(f, 12, 0x04030201);
    expect_parse_error(f, "written big-endian, not supported");
    set_le<std::uint32_t>(f, 12, 0x01020305);
    expect_parse_error(f, "endianness");

    f = good;
    set_le<std::uint32_t>(f, 20, 1);
    expect_parse_error(f, "flags");

    f = good;
    set_le<std::uint32_t>(f, 16, 0xffffffffu);  // section count
    expect_parse_error(f, "truncated");
    set_le<std::uint32_t>(f, 16, 11);
    expect_parse_error(f, "overlaps");
}

TEST(HierarchyIo, SectionTableErrors) {
    const std::string good = serialize_hierarchy(make_hierarchy());
    // Entry 3's offset far out of bounds, or its size running past the end.
    std::string f = good;
    set_le<std::uint64_t>(f, 24 + 28 * 3 + 4, 0xfffffffffffff000ull);
    expect_parse_error(f, "past the end");
    f = good;
    set_le<std::uint64_t>(f, 24 + 28 * 3 + 12, 0xffffffffffffffffull);
    expect_parse_error(f, "past the end");
    f = good;
    set_le<std::uint64_t>(f, 24 + 28 * 3 + 4, 0);
    expect_parse_error(f, "overlaps");
    f = good;
    set_le<std::uint32_t>(f, 24 + 28 * 2 + 24, 1);
    expect_parse_error(f, "reserved");
    // A corrupt byte inside the details section.
    std::size_t detl_off = 0;
    for (std::size_t i = 0; i < 10; ++i)
        if (good.substr(24 + 28 * i, 4) == "DETL")
            detl_off = get_le<std::uint64_t>(good, 24 + 28 * i + 4);
    ASSERT_GT(detl_off, 0u);
    f = good;
    f[detl_off + 5] = static_cast<char>(f[detl_off + 5] ^ 0x10);
    expect_parse_error(f, "section DETL checksum mismatch (file corrupt)");
}

TEST(HierarchyIo, ForwardCompatibleSections) {
    const Hierarchy h = make_hierarchy();
    auto secs = split_file(serialize_hierarchy(h));
    // Unknown extra sections are ignored; order does not matter.
    secs.insert(secs.begin() + 3, Section{"XTRA", "future data"});
    secs.push_back(Section{"ZZZ1", ""});
    std::swap(secs[0], secs[9]);
    expect_equal(h, parse_hierarchy(join_file(secs), "ext"));
    // A missing required section, or a duplicate one, is an error.
    auto missing = split_file(serialize_hierarchy(h));
    missing.erase(missing.begin() + 4);
    expect_parse_error(join_file(missing), "missing section");
    auto dup = split_file(serialize_hierarchy(h));
    dup.push_back(dup[2]);
    expect_parse_error(join_file(dup), "duplicate section");
}

TEST(HierarchyIo, AbsurdCountsWithValidChecksums) {
    const std::string good = serialize_hierarchy(make_hierarchy());
    auto patched = [&](const std::string& tag, std::size_t at, std::uint32_t v) {
        auto secs = split_file(good);
        set_le<std::uint32_t>(section(secs, tag).data, at, v);
        return join_file(secs);
    };
    const std::uint32_t huge = 0xfffffff0u;
    expect_parse_error(patched("META", 4, huge), "LEVL is truncated");   // levels
    expect_parse_error(patched("META", 8, huge), "components");          // components
    expect_parse_error(patched("META", 20, huge), "META is truncated");  // attributes
    expect_parse_error(patched("META", 24, huge), "width");              // attribute 0 width
    expect_parse_error(patched("META", 28, huge), "storage type");       // attribute 0 type
    expect_parse_error(patched("META", 32, huge), "META is truncated");  // name length
    expect_parse_error(patched("META", 12, 3), "collapse cost");
    expect_parse_error(patched("META", 0, huge), "level 0 has 6 rows");  // num_vertices
    expect_parse_error(patched("BASE", 0, huge), "BASE is truncated");   // base vertices
    expect_parse_error(patched("BASE", 4, huge), "BASE is truncated");   // base faces
    expect_parse_error(patched("LEVL", 0, huge), "ROWS is truncated");   // rows of level 0
    expect_parse_error(patched("LEVL", 16, huge), "removes");            // removed of level 1
    expect_parse_error(patched("LEVL", 12, huge), "ROWS is truncated");  // rows of level 1
    expect_parse_error(patched("LEVL", 8, huge), "RING is truncated");   // nnz of level 0
    // All rows counts huge: total overflows 32 bits but stays checked in 64.
    {
        auto secs = split_file(good);
        auto& levl = section(secs, "LEVL").data;
        set_le<std::uint32_t>(levl, 0, 0xffffffffu);
        set_le<std::uint32_t>(levl, 12, 0xffffffffu);
        expect_parse_error(join_file(secs), "truncated");
    }
    // A section longer than its counts need.
    {
        auto secs = split_file(good);
        section(secs, "RING").data += std::string(4, '\0');
        expect_parse_error(join_file(secs), "RING has");
    }
}

TEST(HierarchyIo, StructuralErrorsWithValidChecksums) {
    const std::string good = serialize_hierarchy(make_hierarchy());
    auto secs = split_file(good);
    set_le<std::uint32_t>(section(secs, "RING").data, 8, 999);  // level 0, ring entry 2
    expect_parse_error(join_file(secs), "crafted.mra: level 0: ring entry 2");

    secs = split_file(good);
    set_le<std::uint32_t>(section(secs, "OFFS").data, 8, 30);  // level 0 offsets[2]
    expect_parse_error(join_file(secs), "decrease");

    secs = split_file(good);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    set_le<std::uint64_t>(section(secs, "DETL").data, 16, std::bit_cast<std::uint64_t>(nan));
    expect_parse_error(join_file(secs), "not finite");

    secs = split_file(good);
    set_le<std::uint32_t>(section(secs, "ROWS").data, 4 * 1, 0);  // level 0 row 1: 1 -> 0
    expect_parse_error(join_file(secs), "crafted.mra: level 0: rows are not strictly increasing");

    secs = split_file(good);
    set_le<std::uint32_t>(section(secs, "ROWS").data, 4 * 10, 5);  // level 1 row 4: 4 -> 5
    expect_parse_error(join_file(secs), "level 1 has vertex 5, which is not a survivor of level 0");

    secs = split_file(good);
    set_le<std::uint32_t>(section(secs, "SPLT").data, 0, 9);  // level 0 removed vertex: 5 -> 9
    expect_parse_error(join_file(secs),
                       "crafted.mra: level 0: removed entry 0 is vertex 9, which is not a row");

    secs = split_file(good);
    set_le<std::uint32_t>(section(secs, "SPLT").data, 16 + 4,
                          4);  // level 1 parent: 2 -> 4 (itself)
    expect_parse_error(join_file(secs), "has parent 4, which is not a surviving vertex");
}

TEST(HierarchyIo, FileRoundTrip) {
    const Hierarchy h = make_hierarchy();
    const auto dir =
        std::filesystem::temp_directory_path() / ("molmra_hio_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const std::string path = (dir / "h.mra").string();
    write_hierarchy(path, h);
    expect_equal(h, read_hierarchy(path));
    EXPECT_EQ(std::filesystem::file_size(path), serialize_hierarchy(h).size());
    expect_io_error([&] { read_hierarchy((dir / "missing.mra").string()); }, "missing.mra");
    Hierarchy bad = h;
    bad.levels[1].details[0] = std::numeric_limits<double>::infinity();
    const std::string bad_path = (dir / "bad.mra").string();
    expect_io_error([&] { write_hierarchy(bad_path, bad); }, "bad.mra");
    EXPECT_FALSE(std::filesystem::exists(bad_path));
    // A .gz name: gzip data that decompresses to the same bytes, read back transparently.
    const std::string gz_path = (dir / "h.MRA.GZ").string();
    write_hierarchy(gz_path, h);
    const std::string raw = read_file_bytes(gz_path);  // decompresses
    EXPECT_TRUE(raw == serialize_hierarchy(h));
    std::ifstream gz_in(gz_path, std::ios::binary);
    char magic[2] = {};
    gz_in.read(magic, 2);
    EXPECT_EQ(static_cast<unsigned char>(magic[0]), 0x1fu);
    EXPECT_EQ(static_cast<unsigned char>(magic[1]), 0x8bu);
    expect_equal(h, read_hierarchy(gz_path));
    expect_io_error([&] { write_hierarchy((dir / "bad.mra.gz").string(), bad); }, "bad.mra.gz");
    EXPECT_FALSE(std::filesystem::exists(dir / "bad.mra.gz"));
    std::filesystem::remove_all(dir);
}

// The file is streamed in pieces: small values gathered in a buffer, large arrays written
// directly. A large array right after small values (the BASE section of a hierarchy with a
// big base: two counts, then the base values) must keep the file's byte order.
TEST(HierarchyIo, StreamedFileEqualsSerializedBytes) {
    DecomposeOptions o;
    o.max_levels = 1;  // a base of about 30,000 vertices: 700 KB of base values
    const Hierarchy h = decompose(make_icosphere(6), o);
    ASSERT_GT(h.base_values.size() * sizeof(double), std::size_t{1} << 19);
    const auto dir =
        std::filesystem::temp_directory_path() / ("molmra_hio_big_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const std::string path = (dir / "big.mra").string();
    write_hierarchy(path, h);
    std::ifstream in(path, std::ios::binary);
    const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_TRUE(file == serialize_hierarchy(h));
    expect_equal(h, read_hierarchy(path));
    std::filesystem::remove_all(dir);
}

}  // namespace
