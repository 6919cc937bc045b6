// Tests of molmra::VolumeMap (OpenDX and CCP4/MRC reading, DX writing, trilinear
// interpolation, sampling policy, hostile files) and of the APBS pipeline (grid and input,
// missing and failing tools, end to end on ubiquitin and 1BBL).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <molmra/apbs.hpp>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/structure.hpp>
#include <molmra/surface.hpp>
#include <molmra/volume_map.hpp>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "test_util.hpp"

using namespace molmra;

namespace {

const std::string kStructures = std::string(MOLMRA_TEST_DATA) + "/structures/";

void write_text(const std::string& path, const std::string& text) {
    std::ofstream f(path, std::ios::binary);
    f << text;
}

/// The message of the IoError (or other Error) @p fn throws; fails the test if none.
std::string error_of(const std::function<void()>& fn) {
    try {
        fn();
    } catch (const Error& e) {
        return e.what();
    }
    ADD_FAILURE() << "no exception";
    return {};
}

double linear(const Vec3& p) {
    return 2.0 * p.x() - 3.0 * p.y() + 0.5 * p.z() + 1.0;
}

VolumeMap linear_map(const VolumeMap& shape) {
    VolumeMap m = shape;
    for (std::size_t i = 0; i < m.nx; ++i)
        for (std::size_t j = 0; j < m.ny; ++j)
            for (std::size_t k = 0; k < m.nz; ++k)
                m.at(i, j, k) = linear(m.point(static_cast<double>(i), static_cast<double>(j),
                                               static_cast<double>(k)));
    return m;
}

void expect_same_map(const VolumeMap& a, const VolumeMap& b) {
    EXPECT_EQ(a.nx, b.nx);
    EXPECT_EQ(a.ny, b.ny);
    EXPECT_EQ(a.nz, b.nz);
    EXPECT_EQ(a.origin, b.origin);
    for (int d = 0; d < 3; ++d) EXPECT_EQ(a.axes[d], b.axes[d]);
    EXPECT_EQ(a.values, b.values);  // %.17g: exact
    EXPECT_EQ(a.unit, b.unit);
}

/// Random points inside the grid box of @p m, away from nothing in particular.
std::vector<Vec3> inside_points(const VolumeMap& m, int n, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<Vec3> pts;
    for (int i = 0; i < n; ++i)
        pts.push_back(m.point(u(rng) * static_cast<double>(m.nx - 1),
                              u(rng) * static_cast<double>(m.ny - 1),
                              u(rng) * static_cast<double>(m.nz - 1)));
    // the corners and a face centre
    pts.push_back(m.origin);
    pts.push_back(m.far_corner());
    pts.push_back(m.point(0.0, 0.5 * static_cast<double>(m.ny - 1), 0.0));
    return pts;
}

}  // namespace

// ---- DX ---------------------------------------------------------------------------------

TEST(VolumeMap, DxRoundTripAndExactLinearInterpolation) {
    test::TempDir tmp;
    VolumeMap m =
        linear_map(make_volume_map(Vec3(-1.5, 2.0, 3.25), Vec3(0.5, 0.75, 1.25), 5, 7, 4));
    m.unit = "kT/e";
    for (const std::string name : {"a.dx", "a.dx.gz"}) {
        const std::string path = tmp.file(name);
        write_dx(path, m);
        const VolumeMap r = read_volume_map(path);
        expect_same_map(m, r);
        EXPECT_EQ(r.source, path);
        EXPECT_TRUE(r.axis_aligned());
        for (const Vec3& p : inside_points(r, 200, 7)) {
            ASSERT_TRUE(r.contains(p));
            EXPECT_NEAR(r.interpolate(p), linear(p), 1e-12) << p.transpose();
        }
        // grid points exactly
        EXPECT_EQ(r.interpolate(r.point(2, 3, 1)), r.at(2, 3, 1));
        // outside: NaN, clamped: the border value
        const Vec3 out = r.far_corner() + Vec3(0.3, 0.0, 0.0);
        EXPECT_FALSE(r.contains(out));
        EXPECT_TRUE(std::isnan(r.interpolate(out)));
        EXPECT_NEAR(r.interpolate_clamped(out), linear(r.far_corner()), 1e-12);
    }
    // the gzip file really is gzip
    std::ifstream f(tmp.file("a.dx.gz"), std::ios::binary);
    unsigned char magic[2] = {0, 0};
    f.read(reinterpret_cast<char*>(magic), 2);
    EXPECT_EQ(magic[0], 0x1f);
    EXPECT_EQ(magic[1], 0x8b);
}

TEST(VolumeMap, NonAxisAlignedGridInterpolatesLinearFunctionsExactly) {
    test::TempDir tmp;
    VolumeMap shape = make_volume_map(Vec3(1, 2, 3), Vec3(1, 1, 1), 4, 6, 5);
    const double c = std::cos(0.4), s = std::sin(0.4);
    shape.axes = {Vec3(0.6 * c, 0.6 * s, 0.0), Vec3(-0.8 * s, 0.8 * c, 0.1), Vec3(0.0, 0.0, 0.9)};
    const VolumeMap m = linear_map(shape);
    EXPECT_FALSE(m.axis_aligned());
    write_dx(tmp.file("rot.dx"), m);
    const VolumeMap r = read_volume_map(tmp.file("rot.dx"));
    expect_same_map(m, r);
    for (const Vec3& p : inside_points(r, 200, 11))
        EXPECT_NEAR(r.interpolate(p), linear(p), 1e-11) << p.transpose();
    const Vec3 g = r.grid_coordinates(r.point(1.25, 2.5, 3.75));
    EXPECT_NEAR((g - Vec3(1.25, 2.5, 3.75)).norm(), 0.0, 1e-12);
}

TEST(VolumeMap, HandWrittenDxIsZFastest) {
    test::TempDir tmp;
    const std::string path = tmp.file("hand.dx");
    // APBS layout, with comments, irregular line breaks, a quoted type and trailing records.
    std::string text =
        "# Data from APBS 3.4.1\n"
        "#\n"
        "# POTENTIAL (kT/e)\n"
        "#\n"
        "object 1 class gridpositions counts 2 3 4\n"
        "origin 1.000000e+01 -2.0 0.5\n"
        "delta 5.000000e-01 0.000000e+00 0.000000e+00\n"
        "delta 0.0 0.25 0.0   # y step\n"
        "delta 0 0 2\n"
        "object 2 class gridconnections counts 2 3 4\n"
        "attribute \"foo\" string \"bar\"\n"
        "object 3 class array type \"double\" rank 0 items 24         data follows\n";
    for (int v = 0; v < 24; ++v) text += std::to_string(v) + (v % 5 == 4 ? "\n" : " ");
    text +=
        "\nattribute \"dep\" string \"positions\"\n"
        "object \"regular positions regular connections\"         class field\n"
        "component \"positions\" value 1\n"
        "component \"connections\" value 2\n"
        "component \"data\" value 3\n";
    write_text(path, text);
    const VolumeMap m = read_volume_map(path);
    EXPECT_EQ(m.nx, 2u);
    EXPECT_EQ(m.ny, 3u);
    EXPECT_EQ(m.nz, 4u);
    EXPECT_EQ(m.unit, "kT/e");
    EXPECT_EQ(m.origin, Vec3(10.0, -2.0, 0.5));
    EXPECT_EQ(m.spacing(), Vec3(0.5, 0.25, 2.0));
    for (std::size_t i = 0; i < 2; ++i)
        for (std::size_t j = 0; j < 3; ++j)
            for (std::size_t k = 0; k < 4; ++k) {
                const double expected = static_cast<double>((i * 3 + j) * 4 + k);
                EXPECT_EQ(m.at(i, j, k), expected);
                const Vec3 p(10.0 + 0.5 * static_cast<double>(i),
                             -2.0 + 0.25 * static_cast<double>(j),
                             0.5 + 2.0 * static_cast<double>(k));
                EXPECT_DOUBLE_EQ(m.interpolate(p), expected) << i << " " << j << " " << k;
            }
    // halfway along z between (1,2,0) and (1,2,1): (20 + 21) / 2
    EXPECT_DOUBLE_EQ(m.interpolate(Vec3(10.5, -1.5, 1.5)), 20.5);
    // the unit option overrides
    ReadMapOptions o;
    o.unit = "V";
    EXPECT_EQ(read_volume_map(path, o).unit, "V");
}

// ---- CCP4 / MRC ---------------------------------------------------------------------------

namespace {

struct Ccp4Spec {
    int n[3] = {4, 5, 3};            // NC, NR, NS
    int map[3] = {3, 1, 2};          // MAPC, MAPR, MAPS: columns along z, rows x, sections y
    int start[3] = {2, -3, 1};       // NCSTART, NRSTART, NSSTART (file order)
    int sampling[3] = {20, 30, 40};  // MX, MY, MZ
    float cell[6] = {10.0f, 12.0f, 8.0f, 90.0f, 90.0f, 90.0f};
    float origin[3] = {0.0f, 0.0f, 0.0f};
    int mode = 2;
    bool big_endian = false;
    int nsymbt = 0;
    bool nan_value = false;
};

double ccp4_value(std::size_t ix, std::size_t iy, std::size_t iz) {
    return static_cast<double>(100 * ix + 10 * iy + iz);
}

/// A CCP4 file: header words, extended header, values in file order (columns fastest) of
/// ccp4_value at the xyz indices of each file point.
std::string ccp4_bytes(const Ccp4Spec& s) {
    std::string out(1024 + static_cast<std::size_t>(s.nsymbt), '\0');
    const auto put32 = [&](std::size_t off, std::uint32_t v) {
        for (int b = 0; b < 4; ++b) {
            const int shift = s.big_endian ? 8 * (3 - b) : 8 * b;
            out[off + static_cast<std::size_t>(b)] = static_cast<char>((v >> shift) & 0xff);
        }
    };
    const auto word = [&](int w, std::int32_t v) {
        put32(4 * static_cast<std::size_t>(w - 1), static_cast<std::uint32_t>(v));
    };
    const auto fword = [&](int w, float f) {
        std::uint32_t u = 0;
        std::memcpy(&u, &f, 4);
        put32(4 * static_cast<std::size_t>(w - 1), u);
    };
    for (int i = 0; i < 3; ++i) {
        word(1 + i, s.n[i]);
        word(5 + i, s.start[i]);
        word(8 + i, s.sampling[i]);
        word(17 + i, s.map[i]);
        fword(50 + i, s.origin[i]);
    }
    word(4, s.mode);
    for (int i = 0; i < 6; ++i) fword(11 + i, s.cell[i]);
    word(23, 1);
    word(24, s.nsymbt);
    std::memcpy(out.data() + 208, "MAP ", 4);
    const unsigned char stamp[4] = {static_cast<unsigned char>(s.big_endian ? 0x11 : 0x44),
                                    static_cast<unsigned char>(s.big_endian ? 0x11 : 0x41), 0, 0};
    std::memcpy(out.data() + 212, stamp, 4);
    word(56, 1);
    std::memcpy(out.data() + 224, "molmra test", 11);
    for (int sec = 0; sec < s.n[2]; ++sec)
        for (int row = 0; row < s.n[1]; ++row)
            for (int col = 0; col < s.n[0]; ++col) {
                std::size_t xyz[3];
                const int file[3] = {col, row, sec};
                for (int f = 0; f < 3; ++f) xyz[s.map[f] - 1] = static_cast<std::size_t>(file[f]);
                const double v = ccp4_value(xyz[0], xyz[1], xyz[2]);
                const std::size_t at = out.size();
                if (s.mode == 2) {
                    out.resize(at + 4);
                    float f = static_cast<float>(v);
                    if (s.nan_value && col == 1 && row == 2 && sec == 1) f = std::nanf("");
                    std::uint32_t u = 0;
                    std::memcpy(&u, &f, 4);
                    put32(at, u);
                } else if (s.mode == 1) {
                    const auto u = static_cast<std::uint16_t>(static_cast<std::int16_t>(v));
                    out.push_back(static_cast<char>(s.big_endian ? u >> 8 : u & 0xff));
                    out.push_back(static_cast<char>(s.big_endian ? u & 0xff : u >> 8));
                } else {
                    out.push_back(static_cast<char>(static_cast<std::int8_t>(v)));
                }
            }
    return out;
}

void check_ccp4_map(const VolumeMap& m, const Ccp4Spec& s) {
    // x runs over rows (MAPR = 1), y over sections, z over columns
    ASSERT_EQ(m.nx, static_cast<std::size_t>(s.n[1]));
    ASSERT_EQ(m.ny, static_cast<std::size_t>(s.n[2]));
    ASSERT_EQ(m.nz, static_cast<std::size_t>(s.n[0]));
    const Vec3 h(10.0 / 20, 12.0 / 30, 8.0 / 40);
    EXPECT_NEAR((m.spacing() - h).norm(), 0.0, 1e-6);
    EXPECT_TRUE(m.axis_aligned());
    if (s.origin[0] == 0.0f) {
        // start along x is NRSTART (rows), y NSSTART, z NCSTART
        EXPECT_NEAR((m.origin - Vec3(-3 * h.x(), 1 * h.y(), 2 * h.z())).norm(), 0.0, 1e-6);
    } else {
        EXPECT_NEAR((m.origin - Vec3(s.origin[0], s.origin[1], s.origin[2])).norm(), 0.0, 1e-6);
    }
    for (std::size_t i = 0; i < m.nx; ++i)
        for (std::size_t j = 0; j < m.ny; ++j)
            for (std::size_t k = 0; k < m.nz; ++k) ASSERT_EQ(m.at(i, j, k), ccp4_value(i, j, k));
}

}  // namespace

TEST(VolumeMap, Ccp4AxisOrderStartAndByteOrder) {
    test::TempDir tmp;
    Ccp4Spec s;
    write_text(tmp.file("a.ccp4"), ccp4_bytes(s));
    check_ccp4_map(read_volume_map(tmp.file("a.ccp4")), s);

    // big-endian int16, with an extended header, gzip-compressed, MRC-2014 origin
    Ccp4Spec b = s;
    b.big_endian = true;
    b.mode = 1;
    b.nsymbt = 80;
    b.origin[0] = 1.5f;
    b.origin[1] = -2.0f;
    b.origin[2] = 7.25f;
    write_text(tmp.file("b.mrc"), ccp4_bytes(b));
    check_ccp4_map(read_volume_map(tmp.file("b.mrc")), b);
    // through the DX writer and gzip
    const VolumeMap bm = read_volume_map(tmp.file("b.mrc"));
    write_dx(tmp.file("b.dx.gz"), bm);
    expect_same_map(bm, read_volume_map(tmp.file("b.dx.gz")));

    // int8, XYZ order, little endian; format sniffed from the content (no extension)
    Ccp4Spec c;
    c.mode = 0;
    c.map[0] = 1;
    c.map[1] = 2;
    c.map[2] = 3;
    c.n[0] = 2;
    c.n[1] = 2;
    c.n[2] = 2;
    write_text(tmp.file("c_map_without_extension"), ccp4_bytes(c));
    const VolumeMap cm = read_volume_map(tmp.file("c_map_without_extension"));
    EXPECT_EQ(cm.at(1, 0, 1), 101.0);
    EXPECT_EQ(cm.at(0, 1, 1), 11.0);
}

// ---- Hostile files ------------------------------------------------------------------------

namespace {

const std::string kGoodDx =
    "# comment\n"
    "object 1 class gridpositions counts 2 2 2\n"
    "origin 0 0 0\n"
    "delta 1 0 0\n"
    "delta 0 1 0\n"
    "delta 0 0 1\n"
    "object 2 class gridconnections counts 2 2 2\n"
    "object 3 class array type double rank 0 items 8 data follows\n"
    "0 1 2\n"
    "3 4 5\n"
    "6 7\n"
    "attribute \"dep\" string \"positions\"\n"
    "object \"regular positions regular connections\" class field\n"
    "component \"data\" value 3\n";

std::string replace(std::string s, const std::string& from, const std::string& to) {
    const std::size_t p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    if (p != std::string::npos) s.replace(p, from.size(), to);
    return s;
}

}  // namespace

TEST(VolumeMap, BadDxFilesGiveClearErrors) {
    test::TempDir tmp;
    write_text(tmp.file("good.dx"), kGoodDx);
    EXPECT_EQ(read_volume_map(tmp.file("good.dx")).at(1, 1, 1), 7.0);

    struct Case {
        const char* name;
        std::string text;
        const char* expect;  // substring of the message (after "<file>:<line>: ")
        int line;            // expected line number, 0 if the message has none
    };
    const std::string head = kGoodDx.substr(0, kGoodDx.find("0 1 2"));
    const std::vector<Case> cases = {
        {"truncated", head + "0 1 2\n3 4 5\n",
         "truncated data: 8 values declared but only 13 bytes", 8},
        {"truncated_padded", head + "0 1 2\n3 4 5          \n",
         "truncated data: found 6 of 8 values", 10},
        {"truncated_mid", replace(kGoodDx, "6 7\n", ""), "truncated data: found 6 of 8", 11},
        {"wrong_items", replace(kGoodDx, "items 8", "items 9"), "item count mismatch", 8},
        {"extra_values", replace(kGoodDx, "6 7\n", "6 7 8\n"), "more values than the 8 items", 11},
        {"absurd_counts",
         replace(replace(kGoodDx, "counts 2 2 2", "counts 100000 100000 100000"), "items 8",
                 "items 1000000000000000"),
         "absurd item count", 8},
        {"absurd_product",
         replace(kGoodDx, "gridpositions counts 2 2 2",
                 "gridpositions counts 4000000 4000000 4000000"),
         "absurd grid counts", 8},
        {"absurd_vs_size",
         replace(replace(replace(kGoodDx, "gridpositions counts 2 2 2",
                                 "gridpositions counts 1000 1000 1000"),
                         "gridconnections counts 2 2 2", "gridconnections counts 1000 1000 1000"),
                 "items 8", "items 1000000000"),
         "1000000000 values declared but only", 8},
        {"nan", replace(kGoodDx, "3 4 5", "3 nan 5"), "NaN value 'nan' (item 5 of 8)", 10},
        {"inf", replace(kGoodDx, "3 4 5", "3 4 -inf"), "infinite value", 10},
        {"bad_value", replace(kGoodDx, "3 4 5", "3 4x 5"), "bad value '4x'", 10},
        {"missing_delta", replace(kGoodDx, "delta 0 1 0\n", ""), "missing delta: 2 'delta' lines",
         7},
        {"missing_origin", replace(kGoodDx, "origin 0 0 0\n", ""), "no 'origin' line", 7},
        {"zero_delta", replace(kGoodDx, "delta 0 1 0", "delta 0 0 0"), "delta 2 is zero", 2},
        {"negative_delta", replace(kGoodDx, "delta 1 0 0", "delta -1 0 0"),
         "non-positive grid spacing", 2},
        {"left_handed", replace(kGoodDx, "delta 0 1 0", "delta 0.5 -1 0"), "left-handed", 2},
        {"dependent", replace(kGoodDx, "delta 0 0 1", "delta 1 1 0"), "linearly dependent", 2},
        {"one_point", replace(kGoodDx, "gridpositions counts 2 2 2", "gridpositions counts 1 2 2"),
         "at least 2 grid points", 2},
        {"connections",
         replace(kGoodDx, "gridconnections counts 2 2 2", "gridconnections counts 2 3 2"),
         "gridconnections counts 2 3 2 differ", 8},
        {"binary", replace(kGoodDx, "items 8 data", "items 8 binary data"),
         "binary DX data is not supported", 8},
        {"external", replace(kGoodDx, "data follows", "data file other.bin"), "external DX data",
         8},
        {"rank", replace(kGoodDx, "rank 0", "rank 1 shape 3"), "only scalar data", 8},
        {"garbage", std::string("hello world\n\x01\x02\x03 junk\n"), "unexpected 'hello'", 1},
        {"garbage_after", kGoodDx + "blah\n", "unexpected 'blah' after the data", 15},
        {"bad_origin", replace(kGoodDx, "origin 0 0 0", "origin 0 zero 0"),
         "bad origin coordinate 'zero'", 3},
        {"end_of_header", "object 1 class gridpositions counts 2 2", "unexpected end of file", 1},
        {"no_positions", "# only a comment\n", "no 'object ... class gridpositions'", 0},
        {"no_data", head.substr(0, head.find("object 3")), "no 'object ... class array", 7},
        {"unterminated", replace(kGoodDx, "type double", "type \"double"),
         "unterminated quoted string", 8},
        {"empty", "", "empty file", 0},
    };
    for (const Case& c : cases) {
        const std::string path = tmp.file(std::string(c.name) + ".dx");
        write_text(path, c.text);
        const std::string msg = error_of([&] { read_volume_map(path); });
        EXPECT_NE(msg.find(path), std::string::npos) << c.name << ": " << msg;
        EXPECT_NE(msg.find(c.expect), std::string::npos) << c.name << ": " << msg;
        if (c.line > 0) {
            EXPECT_NE(msg.find(path + ":" + std::to_string(c.line) + ":"), std::string::npos)
                << c.name << ": " << msg;
        }
        EXPECT_THROW(read_volume_map(path), IoError) << c.name;
    }
    // a missing file
    EXPECT_THROW(read_volume_map(tmp.file("missing.dx")), IoError);
}

TEST(VolumeMap, BadCcp4FilesGiveClearErrors) {
    test::TempDir tmp;
    struct Case {
        const char* name;
        std::string bytes;
        const char* expect;
    };
    const auto spec = [](const std::function<void(Ccp4Spec&)>& f) {
        Ccp4Spec s;
        f(s);
        return ccp4_bytes(s);
    };
    std::string no_stamp = ccp4_bytes(Ccp4Spec{});
    std::memcpy(no_stamp.data() + 208, "XXXX", 4);
    std::string bad_stamp = ccp4_bytes(Ccp4Spec{});
    bad_stamp[212] = 0x22;
    std::string truncated = ccp4_bytes(Ccp4Spec{});
    truncated.resize(truncated.size() - 5);
    std::string huge = ccp4_bytes(Ccp4Spec{});
    huge[0] = huge[1] = huge[2] = 0;
    huge[3] = 0x40;  // NC = 2^30
    const std::vector<Case> cases = {
        {"short", std::string(500, 'x'), "byte 500: truncated CCP4/MRC header"},
        {"no_stamp", no_stamp, "byte 208: no 'MAP ' stamp"},
        {"bad_stamp", bad_stamp, "bad CCP4/MRC header"},
        {"truncated", truncated, "truncated data"},
        {"absurd", huge, "truncated data: the header says 1073741824 x 5 x 3"},
        {"negative_count", spec([](Ccp4Spec& s) { s.n[1] = -4; }), "byte 4: grid count NR = -4"},
        {"mode", spec([](Ccp4Spec& s) { s.mode = 12; }), "byte 12: unsupported map mode 12"},
        {"cell", spec([](Ccp4Spec& s) { s.cell[4] = 100.0f; }),
         "byte 56: cell angle beta = 100: only orthogonal cells"},
        {"cell_length", spec([](Ccp4Spec& s) { s.cell[0] = 0.0f; }), "byte 40: bad cell length a"},
        {"axes", spec([](Ccp4Spec& s) { s.map[2] = 1; }), "Incorrect MAPC/MAPR/MAPS"},
        {"sampling", spec([](Ccp4Spec& s) { s.sampling[1] = 0; }), "byte 32: bad sampling MY = 0"},
        {"nsymbt", spec([](Ccp4Spec& s) { s.nsymbt = 6; }), "bad extended header size"},
        {"nan", spec([](Ccp4Spec& s) { s.nan_value = true; }), "NaN value (item 30 of 60)"},
    };
    for (const Case& c : cases) {
        const std::string path = tmp.file(std::string(c.name) + ".ccp4");
        write_text(path, c.bytes);
        const std::string msg = error_of([&] { read_volume_map(path); });
        EXPECT_NE(msg.find(path), std::string::npos) << c.name << ": " << msg;
        EXPECT_NE(msg.find(c.expect), std::string::npos) << c.name << ": " << msg;
        EXPECT_THROW(read_volume_map(path), IoError) << c.name;
    }
    // byte offset of the NaN: header + 4 * (file index 1 + 4 * (2 + 5 * 1)) = 1024 + 116
    const std::string msg = error_of([&] { read_volume_map(tmp.file("nan.ccp4")); });
    EXPECT_NE(msg.find("byte 1140:"), std::string::npos) << msg;
}

TEST(VolumeMap, MakeAndCheckRejectBadGrids) {
    EXPECT_THROW(make_volume_map(Vec3::Zero(), Vec3(1, 1, 1), 1, 2, 2), InvalidArgument);
    EXPECT_THROW(make_volume_map(Vec3::Zero(), Vec3(1, 0, 1), 2, 2, 2), InvalidArgument);
    EXPECT_THROW(
        make_volume_map(Vec3::Zero(), Vec3(1, 1, 1), std::size_t{1} << 21, std::size_t{1} << 21, 2),
        InvalidArgument);
    VolumeMap m = make_volume_map(Vec3::Zero(), Vec3(1, 1, 1), 2, 2, 2);
    m.values.pop_back();
    EXPECT_THROW(m.check(), InvalidArgument);
    test::TempDir tmp;
    EXPECT_THROW(write_dx(tmp.file("bad.dx"), m), InvalidArgument);
    EXPECT_FALSE(std::filesystem::exists(tmp.file("bad.dx")));
}

// ---- Sampling -------------------------------------------------------------------------

TEST(VolumeMap, SampleOutsideGridPolicy) {
    VolumeMap map = make_volume_map(Vec3::Zero(), Vec3(1, 1, 1), 3, 3, 3);
    for (std::size_t i = 0; i < 3; ++i)
        for (std::size_t j = 0; j < 3; ++j)
            for (std::size_t k = 0; k < 3; ++k) map.at(i, j, k) = static_cast<double>(i + j + k);
    map.source = "phi.dx";
    Mesh mesh;
    mesh.add_vertex(Vec3(1, 1, 1));
    mesh.add_vertex(Vec3(2, 2, 2));
    mesh.add_vertex(Vec3(3, 1, 1));
    mesh.add_vertex(Vec3(-1, 0.5, 0.5));
    mesh.add_vertex(Vec3(0.5, 0.25, 1.75));

    const std::string msg = error_of([&] { sample_map(map, mesh); });
    EXPECT_NE(msg.find("phi.dx"), std::string::npos) << msg;
    EXPECT_NE(msg.find("2 of 5 mesh vertices lie outside the grid"), std::string::npos) << msg;
    EXPECT_NE(msg.find("vertex 2"), std::string::npos) << msg;
    EXPECT_THROW(sample_map(map, mesh), IoError);

    std::vector<std::string> warnings;
    SampleOptions o;
    o.log = [&](LogLevel level, std::string_view m) {
        if (level == LogLevel::Warning) warnings.emplace_back(m);
    };
    o.outside = OutsidePolicy::Clamp;
    std::vector<double> v = sample_map(map, mesh, o);
    ASSERT_EQ(v.size(), 5u);
    EXPECT_DOUBLE_EQ(v[0], 3.0);
    EXPECT_DOUBLE_EQ(v[1], 6.0);
    EXPECT_DOUBLE_EQ(v[2], 4.0);  // (2, 1, 1)
    EXPECT_DOUBLE_EQ(v[3], 1.0);  // (0, 0.5, 0.5)
    EXPECT_DOUBLE_EQ(v[4], 2.5);
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("clamped"), std::string::npos);

    o.outside = OutsidePolicy::NaN;
    v = sample_map(map, mesh, o);
    EXPECT_DOUBLE_EQ(v[0], 3.0);
    EXPECT_TRUE(std::isnan(v[2]));
    EXPECT_TRUE(std::isnan(v[3]));
    EXPECT_DOUBLE_EQ(v[4], 2.5);
    EXPECT_EQ(warnings.size(), 2u);

    // within the tolerance of the border counts as inside
    Mesh edge;
    edge.add_vertex(Vec3(2.0 + 1e-9, 0, 0));
    EXPECT_DOUBLE_EQ(sample_map(map, edge)[0], 2.0);

    // as an attribute; nothing changes on error
    add_map_attribute(edge, map, "phi");
    EXPECT_EQ(edge.attribute("phi").type, ScalarType::Float64);
    EXPECT_DOUBLE_EQ(edge.attribute("phi").data[0], 2.0);
    EXPECT_THROW(add_map_attribute(mesh, map, "phi"), IoError);
    EXPECT_FALSE(mesh.has_attribute("phi"));
}

// ---- APBS ----------------------------------------------------------------------------

namespace {

#define REQUIRE_APBS_TOOLS()                                                                       \
    do {                                                                                           \
        if (!test::on_path("apbs") || !test::on_path("pdb2pqr"))                                   \
            GTEST_SKIP() << "apbs or pdb2pqr not on PATH (scripts/install-deps.sh installs them)"; \
    } while (0)

bool dir_empty(const test::TempDir& d) {
    return std::filesystem::is_empty(d.path());
}

/// A small tetrahedron near 1BBL (enough for the failure tests).
Mesh tiny_mesh() {
    Mesh m;
    m.add_vertex(Vec3(0, 0, 0));
    m.add_vertex(Vec3(2, 0, 0));
    m.add_vertex(Vec3(0, 2, 0));
    m.add_vertex(Vec3(0, 0, 2));
    m.add_face(0, 2, 1);
    m.add_face(0, 1, 3);
    m.add_face(0, 3, 2);
    m.add_face(1, 2, 3);
    return m;
}

}  // namespace

TEST(Apbs, GridAndInput) {
    ApbsOptions o;
    const Vec3 lo(-10, -5, 0), hi(30, 5, 12);
    const ApbsGrid g = apbs_grid(lo, hi, o);
    for (int d = 0; d < 3; ++d) {
        EXPECT_EQ((g.dime[d] - 1) % 32, 0) << g.dime[d];
        EXPECT_LE(g.fine_spacing()[d], o.grid_spacing + 1e-12);
        // the smallest such dime
        EXPECT_GT(g.fine_length[d] / (g.dime[d] - 33), o.grid_spacing);
        EXPECT_NEAR(g.fine_length[d], hi[d] - lo[d] + 2 * o.fine_margin, 1e-12);
        EXPECT_GE(g.coarse_length[d], g.fine_length[d] + 20.0 - 1e-12);
        EXPECT_GE(g.coarse_length[d], 1.7 * (hi[d] - lo[d]) - 1e-12);
    }
    EXPECT_EQ(g.dime[0], 129);  // 52 / 0.5 = 104 intervals -> 128
    EXPECT_EQ(g.dime[1], 65);   // 22 / 0.5 = 44 -> 64
    EXPECT_EQ(g.dime[2], 65);   // 24 / 0.5 = 48 -> 64
    EXPECT_EQ(g.center, Vec3(10, 0, 6));
    const std::string in = apbs_input(g, "mol.pqr", o);
    for (const char* s :
         {"mol pqr mol.pqr", "mg-auto", "dime 129 65 65", "fglen 52.0000 22.0000 24.0000",
          "fgcent 10.0000 0.0000 6.0000", "cgcent 10.0000 0.0000 6.0000", "lpbe", "bcfl sdh",
          "ion charge 1 conc 0.1500 radius 2.0", "ion charge -1 conc 0.1500 radius 2.0",
          "pdie 2.0000", "sdie 78.5400", "temp 298.1500", "srfm smol", "write pot dx pot", "quit"})
        EXPECT_NE(in.find(s), std::string::npos) << s << "\n" << in;

    // no salt: no ion lines; nonlinear
    ApbsOptions n = o;
    n.ionic_strength = 0.0;
    n.nonlinear = true;
    const std::string in0 = apbs_input(g, "mol.pqr", n);
    EXPECT_EQ(in0.find("ion "), std::string::npos);
    EXPECT_NE(in0.find("npbe"), std::string::npos);

    // a memory cap makes the grid coarser, with a warning
    std::vector<std::string> warnings;
    ApbsOptions small = o;
    small.max_memory_bytes = 500.0 * 65 * 65 * 65;
    small.log = [&](LogLevel level, std::string_view m) {
        if (level == LogLevel::Warning) warnings.emplace_back(m);
    };
    const ApbsGrid gs = apbs_grid(lo, hi, small);
    EXPECT_EQ(gs.dime, (std::array<int, 3>{65, 65, 65}));
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("grid reduced"), std::string::npos);

    // bad options
    ApbsOptions bad = o;
    bad.grid_spacing = 0.0;
    EXPECT_THROW(apbs_grid(lo, hi, bad), InvalidArgument);
    bad = o;
    bad.ionic_strength = -1;
    EXPECT_THROW(apbs_grid(lo, hi, bad), InvalidArgument);
    bad = o;
    bad.temperature = 0;
    EXPECT_THROW(apbs_grid(lo, hi, bad), InvalidArgument);
    EXPECT_THROW(apbs_grid(hi, lo, o), InvalidArgument);
    EXPECT_THROW(apbs_potential(Mesh(), kStructures + "1bbl.pqr", o), InvalidArgument);
    // the default sample offset needs normals, hence faces
    Mesh points;
    points.add_vertex(Vec3(0, 0, 0));
    const std::string msg = error_of([&] { apbs_potential(points, kStructures + "1bbl.pqr", o); });
    EXPECT_NE(msg.find("sample_offset needs vertex normals"), std::string::npos) << msg;
    bad = o;
    bad.sample_offset = 20;
    EXPECT_THROW(apbs_potential(tiny_mesh(), kStructures + "1bbl.pqr", bad), InvalidArgument);
}

TEST(Apbs, MissingToolIsNamed) {
    test::TempDir work;
    ApbsOptions o;
    o.work_dir = work.path().string();
    o.apbs = "molmra-no-such-apbs-program";
    std::string msg = error_of([&] { apbs_potential(tiny_mesh(), kStructures + "1bbl.pqr", o); });
    EXPECT_NE(msg.find("apbs: cannot run 'molmra-no-such-apbs-program': program not found on PATH"),
              std::string::npos)
        << msg;
    EXPECT_NE(msg.find("ApbsOptions::apbs"), std::string::npos) << msg;
    EXPECT_TRUE(dir_empty(work));  // the private folder was removed

    o = ApbsOptions();
    o.work_dir = work.path().string();
    o.pdb2pqr = "/nonexistent/molmra-pdb2pqr";
    msg = error_of([&] { apbs_potential(tiny_mesh(), kStructures + "1ubq.cif", o); });
    EXPECT_NE(msg.find("pdb2pqr: cannot run '/nonexistent/molmra-pdb2pqr': program not found"),
              std::string::npos)
        << msg;
    EXPECT_TRUE(dir_empty(work));
}

TEST(Apbs, FailingToolShowsItsOutput) {
    test::TempDir work;
    ApbsOptions o;
    o.work_dir = work.path().string();
    o.apbs = "false";
    std::string msg = error_of([&] { apbs_potential(tiny_mesh(), kStructures + "1bbl.pqr", o); });
    EXPECT_NE(msg.find("apbs: false apbs.in failed with exit status 1"), std::string::npos) << msg;
    EXPECT_TRUE(dir_empty(work));

    o = ApbsOptions();
    o.work_dir = work.path().string();
    o.pdb2pqr = "false";
    msg = error_of([&] { apbs_potential(tiny_mesh(), kStructures + "1ubq.cif", o); });
    EXPECT_NE(msg.find("pdb2pqr: false --ff=PARSE --keep-chain in.pdb mol.pqr failed with exit "
                       "status 1"),
              std::string::npos)
        << msg;
    EXPECT_TRUE(dir_empty(work));

    REQUIRE_APBS_TOOLS();
    // the real pdb2pqr refusing a force field: its own message is shown
    o = ApbsOptions();
    o.work_dir = work.path().string();
    o.force_field = "NOSUCHFF";
    msg = error_of([&] { apbs_potential(tiny_mesh(), kStructures + "1ubq.cif", o); });
    EXPECT_NE(msg.find("pdb2pqr:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("failed with exit status"), std::string::npos) << msg;
    EXPECT_NE(msg.find("invalid choice"), std::string::npos) << msg;
    EXPECT_TRUE(dir_empty(work));
}

TEST(Apbs, UbiquitinEndToEnd) {
    REQUIRE_APBS_TOOLS();
    const std::string path = kStructures + "1ubq.cif";
    const Structure st = read_structure(path);
    SurfaceOptions so;
    so.spacing = 1.0;
    const Mesh mesh = surface(st, so);

    test::TempDir work;
    ApbsOptions o;
    o.grid_spacing = 1.0;
    o.work_dir = work.path().string();
    std::vector<std::string> stages;
    o.progress = [&](double f, std::string_view s) {
        if (f == 1.0) stages.emplace_back(s);
        return true;
    };
    ApbsReport rep;
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<double> phi = apbs_potential(mesh, path, o, &rep);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "[ apbs     ] 1ubq: %u vertices, %zu atoms, net charge %.3f e, dime %d %d %d, "
        "pdb2pqr %.1f s, apbs %.1f s, total %.1f s; phi in [%.2f, %.2f] kT/e; %zu offsets "
        "reduced\n",
        mesh.num_vertices(), rep.atoms, rep.net_charge, rep.grid.dime[0], rep.grid.dime[1],
        rep.grid.dime[2], rep.seconds_pdb2pqr, rep.seconds_apbs, secs, rep.min, rep.max,
        rep.offset_reduced);
    EXPECT_TRUE(dir_empty(work));
    EXPECT_EQ(stages, (std::vector<std::string>{"structure", "pdb2pqr", "apbs", "sample"}));
    ASSERT_EQ(phi.size(), mesh.num_vertices());
    for (const double v : phi) {
        ASSERT_TRUE(std::isfinite(v));
        ASSERT_LT(std::abs(v), 50.0);
    }
    // the default 1.4 Angstrom offset is kept almost everywhere
    EXPECT_LT(rep.offset_reduced, mesh.num_vertices() / 100);
    EXPECT_GT(rep.atoms, 1200u);  // hydrogens added by pdb2pqr
    EXPECT_LT(std::abs(rep.net_charge), 2.0);
    EXPECT_EQ(rep.commands.size(), 2u);
    for (int d = 0; d < 3; ++d) EXPECT_EQ((rep.grid.dime[d] - 1) % 32, 0);
    EXPECT_GT(rep.max - rep.min, 1.0);

    // Lys/Arg surface regions are more positive than Asp/Glu ones.
    const test::ChargedRegions m = test::charged_regions(mesh, st, phi);
    ASSERT_GT(m.positive_vertices, 100);
    ASSERT_GT(m.negative_vertices, 100);
    const double pos = m.positive, neg = m.negative;
    std::printf("[ apbs     ] mean potential near Lys/Arg %.2f, near Asp/Glu %.2f kT/e\n", pos,
                neg);
    EXPECT_GT(pos, neg + 0.5);
    EXPECT_GT(pos, 0.0);
    EXPECT_LT(neg, 0.0);
}

TEST(Apbs, PqrInputSkipsPdb2pqrAndKeepsFilesOnRequest) {
    REQUIRE_APBS_TOOLS();
    const std::string path = kStructures + "1bbl.pqr";
    SurfaceOptions so;
    so.spacing = 1.0;
    Mesh mesh = surface(read_structure(path), so);

    test::TempDir work;
    ApbsOptions o;
    o.grid_spacing = 1.2;
    o.sample_offset = 0.0;  // on the surface itself
    o.work_dir = work.path().string();
    o.keep_files = true;
    ApbsReport rep;
    add_apbs_potential_attribute(mesh, path, o, &rep);
    std::printf(
        "[ apbs     ] 1bbl: %u vertices, %zu atoms, net charge %.3f e, apbs %.1f s; "
        "phi in [%.2f, %.2f] kT/e\n",
        mesh.num_vertices(), rep.atoms, rep.net_charge, rep.seconds_apbs, rep.min, rep.max);
    ASSERT_TRUE(mesh.has_attribute("potential_apbs"));
    const Attribute& a = mesh.attribute("potential_apbs");
    EXPECT_EQ(a.type, ScalarType::Float64);
    ASSERT_EQ(a.data.size(), mesh.num_vertices());
    // On the surface itself the potential next to exposed charged atoms is larger than 1.4
    // Angstrom out (UbiquitinEndToEnd, the default), but still bounded.
    for (const double v : a.data) {
        ASSERT_TRUE(std::isfinite(v));
        ASSERT_LT(std::abs(v), 150.0);
    }
    EXPECT_EQ(rep.atoms, 576u);  // all atoms, hydrogens included
    EXPECT_EQ(rep.commands.size(), 1u);
    EXPECT_EQ(rep.seconds_pdb2pqr, 0.0);
    // the kept folder holds the inputs, the outputs and the map
    ASSERT_FALSE(rep.work_dir.empty());
    EXPECT_EQ(std::filesystem::path(rep.work_dir).parent_path(), work.path());
    for (const char* f : {"mol.pqr", "apbs.in", "apbs.out", "apbs.err"})
        EXPECT_TRUE(std::filesystem::exists(rep.work_dir + "/" + f)) << f;
    std::string dx = rep.work_dir + "/pot.dx";
    if (!std::filesystem::exists(dx)) dx = rep.work_dir + "/pot-PE0.dx";
    ASSERT_TRUE(std::filesystem::exists(dx));
    // the attribute is the kept map sampled at the vertices
    const VolumeMap map = read_volume_map(dx);
    EXPECT_EQ(map.unit, "kT/e");
    EXPECT_EQ(map.nx, static_cast<std::size_t>(rep.grid.dime[0]));
    EXPECT_EQ(sample_map(map, mesh), a.data);
    struct stat sb {};
    ASSERT_EQ(::stat(rep.work_dir.c_str(), &sb), 0);
    EXPECT_EQ(sb.st_mode & 0777, 0700u);
    // the input on disk is the one reported
    std::ifstream in(rep.work_dir + "/apbs.in");
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(text, rep.input);
}

TEST(Apbs, CancelKillsTheRunningProgram) {
    REQUIRE_APBS_TOOLS();
    test::TempDir work;
    ApbsOptions o;
    o.work_dir = work.path().string();
    o.grid_spacing = 1.2;
    int calls = 0;
    o.progress = [&](double, std::string_view s) { return !(s == "apbs" && ++calls > 2); };
    const std::string path = kStructures + "1bbl.pqr";
    SurfaceOptions so;
    so.spacing = 1.5;
    const Mesh mesh = surface(read_structure(path), so);
    EXPECT_THROW(apbs_potential(mesh, path, o), Cancelled);
    EXPECT_TRUE(dir_empty(work));
}
