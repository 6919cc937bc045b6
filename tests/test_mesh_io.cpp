// Tests of mesh file I/O: PLY (all encodings), OBJ, OFF, gzip input, atomic writing,
// format detection, and many malformed or hostile inputs (which must give IoError).

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <molmra/error.hpp>
#include <molmra/mesh.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/shapes.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../src/io_detail.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace molmra;

namespace {

// ---- Helpers ---------------------------------------------------------------------------------

using test::TempDir;

void write_raw(const std::string& path, const std::string& bytes) {
    std::ofstream f(path, std::ios::binary);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(f.good()) << path;
}

std::string read_raw(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::ostringstream os;
    os << f.rdbuf();
    return os.str();
}

/// Collects warnings.
struct Warnings {
    std::vector<std::string> messages;
    Logger logger() {
        return [this](LogLevel level, std::string_view m) {
            if (level == LogLevel::Warning) messages.emplace_back(m);
        };
    }
    bool contains(const std::string& needle) const {
        for (const auto& m : messages)
            if (m.find(needle) != std::string::npos) return true;
        return false;
    }
};

/// Reads @p path expecting an IoError whose message starts with the path and contains
/// @p needle. Returns the message.
std::string expect_io_error(const std::string& path, const std::string& needle,
                            const ReadMeshOptions& options = {}) {
    try {
        (void)read_mesh(path, options);
    } catch (const IoError& e) {
        const std::string msg = e.what();
        EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << "message does not start with the path: " << msg;
        EXPECT_NE(msg.find(needle), std::string::npos) << "expected '" << needle << "' in: " << msg;
        return msg;
    } catch (const std::exception& e) {
        ADD_FAILURE() << "expected IoError, got another exception: " << e.what();
        return {};
    }
    ADD_FAILURE() << "expected IoError containing '" << needle << "' reading " << path;
    return {};
}

/// Writes @p content to a file named @p name and expects reading it to fail.
std::string expect_bad(const TempDir& dir, const std::string& name, const std::string& content,
                       const std::string& needle) {
    const std::string p = dir.file(name);
    write_raw(p, content);
    return expect_io_error(p, needle);
}

/// A wavy open grid with (n+1)^2 vertices and 2 n^2 triangles.
Mesh make_grid(int n) {
    Mesh m;
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) {
            const double x = i * 0.37 + 0.001 * j, y = j * 0.41;
            m.add_vertex(Vec3(x, y, std::sin(x) * std::cos(y) / 3.0 + 1e-9 * i));
        }
    auto id = [n](int i, int j) { return static_cast<Index>(j * (n + 1) + i); };
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            m.add_face(id(i, j), id(i + 1, j), id(i + 1, j + 1));
            m.add_face(id(i, j), id(i + 1, j + 1), id(i, j + 1));
        }
    return m;
}

/// x rounded to float. Through a volatile: g++ 12 at -O2 was seen to vectorize away the
/// double -> float -> double round trip of a loop's last iteration.
double as_float(double x) {
    volatile float f = static_cast<float>(x);
    return static_cast<double>(f);
}

/// A grid with attributes of several types; values exactly representable in their type.
Mesh make_attributed_mesh(int n = 4) {
    Mesh m = make_grid(n);
    const Index nv = m.num_vertices();
    Attribute& normal = m.add_attribute("normal", 3, ScalarType::Float32);
    for (Index v = 0; v < nv; ++v)
        for (int c = 0; c < 3; ++c) normal.at(v)[c] = as_float(0.1 * (v + 1) * (c + 1));
    Attribute& color = m.add_attribute("color", 4, ScalarType::UInt8);
    for (Index v = 0; v < nv; ++v)
        for (int c = 0; c < 4; ++c)
            color.at(v)[c] = static_cast<double>((v * 37 + static_cast<Index>(c) * 71) % 256);
    Attribute& quality = m.add_attribute("quality", 1, ScalarType::Float32);
    for (Index v = 0; v < nv; ++v) quality.at(v)[0] = as_float(std::sqrt(v + 0.5));
    Attribute& label = m.add_attribute("label", 1, ScalarType::Int32);
    for (Index v = 0; v < nv; ++v)
        label.at(v)[0] =
            static_cast<double>(static_cast<int>(v) * 1000003 % 2000000000 - 1000000000);
    Attribute& curv = m.add_attribute("curvature", 1, ScalarType::Float64);
    for (Index v = 0; v < nv; ++v) curv.at(v)[0] = std::exp(std::sin(v * 1.7)) * 1e-7 - 1.0 / 3.0;
    Attribute& feat = m.add_attribute("feature", 3, ScalarType::Float64);
    for (Index v = 0; v < nv; ++v)
        for (int c = 0; c < 3; ++c)
            feat.at(v)[c] = std::ldexp(std::cos(v + c * 0.5), c * 300 - 300);
    Attribute& flags = m.add_attribute("flags", 1, ScalarType::UInt16);
    for (Index v = 0; v < nv; ++v) flags.at(v)[0] = static_cast<double>((v * 977) % 65536);
    Attribute& tiny = m.add_attribute("tiny", 1, ScalarType::Int8);
    for (Index v = 0; v < nv; ++v)
        tiny.at(v)[0] = static_cast<double>(static_cast<int>(v % 256) - 128);
    Attribute& s16 = m.add_attribute("s16", 1, ScalarType::Int16);
    for (Index v = 0; v < nv; ++v)
        s16.at(v)[0] = static_cast<double>(static_cast<int>(v * 251 % 65536) - 32768);
    Attribute& u32 = m.add_attribute("u32", 1, ScalarType::UInt32);
    for (Index v = 0; v < nv; ++v) u32.at(v)[0] = static_cast<double>(4294967295u - v * 12345u);
    return m;
}

/// Bit-exact comparison of two meshes (attributes by order, names, widths, types, data).
void expect_same_mesh(const Mesh& a, const Mesh& b) {
    ASSERT_EQ(a.num_vertices(), b.num_vertices());
    ASSERT_EQ(a.num_faces(), b.num_faces());
    EXPECT_EQ(a.faces(), b.faces());
    ASSERT_EQ(a.attributes().size(), b.attributes().size());
    for (std::size_t i = 0; i < a.attributes().size(); ++i) {
        const Attribute& x = a.attributes()[i];
        const Attribute& y = b.attributes()[i];
        EXPECT_EQ(x.name, y.name);
        EXPECT_EQ(x.width, y.width) << x.name;
        EXPECT_EQ(x.type, y.type) << x.name;
        ASSERT_EQ(x.data.size(), y.data.size()) << x.name;
        std::size_t mismatches = 0;
        for (std::size_t k = 0; k < x.data.size(); ++k) {
            if (std::bit_cast<std::uint64_t>(x.data[k]) !=
                    std::bit_cast<std::uint64_t>(y.data[k]) &&
                mismatches++ < 5) {
                ADD_FAILURE() << "attribute " << x.name << " value " << k << ": " << x.data[k]
                              << " != " << y.data[k];
            }
        }
    }
}

/// Checks the invariants a successfully read mesh must satisfy.
void expect_sane(const Mesh& m) {
    ASSERT_GT(m.num_vertices(), 0u);
    ASSERT_GT(m.num_faces(), 0u);
    for (const Attribute& a : m.attributes())
        ASSERT_EQ(a.data.size(), static_cast<std::size_t>(m.num_vertices()) * a.width);
    for (const Face& f : m.faces()) {
        for (Index i : f) {
            ASSERT_LT(i, m.num_vertices());
        }
    }
    for (double x : m.positions()) {
        ASSERT_TRUE(std::isfinite(x));
    }
}

std::uint32_t crc32(const std::string& s) {
    std::uint32_t table[256];
    for (std::uint32_t i = 0; i < 256; ++i) {
        std::uint32_t c = i;
        for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        table[i] = c;
    }
    std::uint32_t c = 0xFFFFFFFFu;
    for (char ch : s) c = table[(c ^ static_cast<unsigned char>(ch)) & 0xFFu] ^ (c >> 8);
    return c ^ 0xFFFFFFFFu;
}

void put_le(std::string& out, std::uint32_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFFu);
}

/// A gzip member holding @p data in stored (uncompressed) deflate blocks: built by hand so
/// the reader is tested against data that zlib did not write.
std::string gzip_stored(const std::string& data) {
    std::string out("\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\xff", 10);
    std::size_t pos = 0;
    do {
        const std::size_t len = std::min<std::size_t>(65535, data.size() - pos);
        const bool last = pos + len == data.size();
        out += static_cast<char>(last ? 1 : 0);
        put_le(out, static_cast<std::uint32_t>(len), 2);
        put_le(out, static_cast<std::uint32_t>(~len & 0xFFFFu), 2);
        out.append(data, pos, len);
        pos += len;
    } while (pos < data.size());
    put_le(out, crc32(data), 4);
    put_le(out, static_cast<std::uint32_t>(data.size()), 4);
    return out;
}

const char* kAsciiCube =
    "ply\n"
    "format ascii 1.0\n"
    "comment a unit cube with quads\n"
    "element vertex 8\n"
    "property float x\n"
    "property float y\n"
    "property float z\n"
    "element face 6\n"
    "property list uchar int vertex_indices\n"
    "end_header\n"
    "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
    "4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n";

std::string ascii_tetra_header(const std::string& vertex_props, const std::string& face_props,
                               int nv = 4, int nf = 4, const std::string& format = "ascii") {
    return "ply\nformat " + format + " 1.0\nelement vertex " + std::to_string(nv) + "\n" +
           vertex_props + "element face " + std::to_string(nf) + "\n" + face_props + "end_header\n";
}

const char* kXyz = "property float x\nproperty float y\nproperty float z\n";
const char* kFaceList = "property list uchar int vertex_indices\n";
const char* kTetraBody = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

std::string binary_ply(const Mesh& m, PlyEncoding enc, const TempDir& dir) {
    WriteMeshOptions wo;
    wo.ply_encoding = enc;
    const std::string p = dir.file("tmp_binary.ply");
    write_mesh(p, m, wo);
    return read_raw(p);
}

}  // namespace

// ---- Files, gzip, atomic writes ---------------------------------------------------------------

TEST(MeshIoFile, ReadFileBytesPlainAndMissing) {
    TempDir dir;
    const std::string p = dir.file("plain.bin");
    std::string bytes;
    for (int i = 0; i < 100000; ++i) bytes += static_cast<char>(i * 7 % 256);
    write_raw(p, bytes);
    EXPECT_EQ(read_file_bytes(p), bytes);
    write_raw(p, "");
    EXPECT_EQ(read_file_bytes(p), "");

    const std::string missing = dir.file("missing.ply");
    try {
        (void)read_file_bytes(missing);
        ADD_FAILURE() << "no error";
    } catch (const IoError& e) {
        EXPECT_EQ(std::string(e.what()).rfind(missing + ": ", 0), 0u) << e.what();
    }
    EXPECT_THROW((void)read_file_bytes(dir.path().string()), IoError);
    expect_io_error(missing, "cannot open");
}

TEST(MeshIoFile, WriteAtomicReplacesAndLeavesNoTemporaries) {
    TempDir dir;
    const std::string p = dir.file("out.bin");
    write_file_atomic(p, "first");
    EXPECT_EQ(read_raw(p), "first");
    write_file_atomic(p, std::string(100000, 'x'));
    EXPECT_EQ(read_raw(p), std::string(100000, 'x'));
    write_file_atomic(p, "");
    EXPECT_EQ(read_raw(p), "");
    int files = 0;
    for (const auto& e : fs::directory_iterator(dir.path())) {
        ++files;
        EXPECT_EQ(e.path().filename(), "out.bin");
    }
    EXPECT_EQ(files, 1);
    // Permissions follow the umask (not mkstemp's 0600).
    const auto perms = fs::status(p).permissions();
    EXPECT_NE(perms & fs::perms::owner_read, fs::perms::none);

    const std::string bad = dir.file("no_such_dir/out.bin");
    try {
        write_file_atomic(bad, "data");
        ADD_FAILURE() << "no error";
    } catch (const IoError& e) {
        EXPECT_EQ(std::string(e.what()).rfind(bad + ": ", 0), 0u) << e.what();
    }
    // A directory in the way: the rename fails, the temporary file is removed.
    const std::string blocked = dir.file("blocked");
    fs::create_directory(blocked);
    fs::create_directory(blocked + "/sub");
    EXPECT_THROW(write_file_atomic(blocked, "data"), IoError);
    files = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
    EXPECT_EQ(files, 2);  // out.bin and blocked
}

// Binary PLY goes to the file in pieces of a few MiB: a mesh of several pieces reads back
// bit for bit, and a writer error leaves the old file and no temporary file.
TEST(MeshIoFile, PlyStreamsInPiecesAndLeavesNothingOnError) {
    TempDir dir;
    const std::string p = dir.file("big.ply");
    Mesh m = make_icosphere(7);  // 163,842 vertices, 327,680 faces: 8.4 MiB, three pieces
    Attribute& label = m.add_attribute("label", 1, ScalarType::Int32);
    for (std::size_t v = 0; v < label.data.size(); ++v)
        label.data[v] = static_cast<double>(v % 1000) - 500.0;
    write_mesh(p, m);
    EXPECT_GT(fs::file_size(p), std::size_t{8} << 20);
    // The pieces are formatted by the threads in rounds: the same bytes for any count, in
    // both binary encodings.
    const std::string bytes = read_file_bytes(p);
    for (PlyEncoding enc : {PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian}) {
        std::string first;
        for (int threads : {1, 2, 3, 7}) {
            WriteMeshOptions w;
            w.ply_encoding = enc;
            w.threads = threads;
            std::string name = "t";
            name += std::to_string(threads);
            name += ".ply";
            const std::string q = dir.file(name);
            write_mesh(q, m, w);
            const std::string b = read_file_bytes(q);
            if (threads == 1)
                first = b;
            else
                EXPECT_TRUE(b == first) << threads << " threads";
            if (enc == PlyEncoding::BinaryLittleEndian) {
                EXPECT_TRUE(b == bytes) << threads;
            }
            fs::remove(q);
        }
    }
    // A sink that fails (a full disk) while other threads format: the error comes out of
    // the writer, from any thread count.
    for (int threads : {1, 2, 3}) {
        WriteMeshOptions w;
        w.threads = threads;
        int calls = 0;
        EXPECT_THROW(io_detail::write_ply(p, m, w,
                                          [&](const char*, std::size_t) {
                                              if (++calls == 3) fail<IoError>(p, ": disk full");
                                          }),
                     IoError)
            << threads;
        EXPECT_EQ(calls, 3) << threads;
    }
    const Mesh r = read_mesh(p);
    ASSERT_EQ(r.num_vertices(), m.num_vertices());
    ASSERT_EQ(r.faces(), m.faces());
    for (const char* name : {"position", "label"})
        EXPECT_EQ(r.attribute(name).data, m.attribute(name).data) << name;
    EXPECT_EQ(r.attribute("label").type, ScalarType::Int32);
    // A name PLY cannot hold: an error naming the file; the old file stays as it was.
    Mesh bad = make_icosphere(1);
    bad.add_attribute("two words", 1, ScalarType::Float32);
    try {
        write_mesh(p, bad);
        ADD_FAILURE() << "no error";
    } catch (const IoError& e) {
        EXPECT_EQ(std::string(e.what()).rfind(p + ": ", 0), 0u) << e.what();
    }
    int files = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
    EXPECT_EQ(files, 1);
    EXPECT_EQ(read_mesh(p).num_vertices(), m.num_vertices());
}

// Every text format, plain and gzip, goes to the file in pieces of a few MiB: a mesh whose
// text is several pieces long reads back exactly, and a gzip stream of many output buffers
// is one valid stream. An error before the end (a PLY name it cannot hold) leaves the old
// file of that name as it was and no temporary file.
TEST(MeshIoFile, TextAndGzipFilesStreamInPieces) {
    TempDir dir;
    Mesh m = make_icosphere(6);  // 40,962 vertices: about 3.4 MB of OBJ text, 2 pieces in PLY
    Attribute& label = m.add_attribute("label", 1, ScalarType::Int32);
    for (std::size_t v = 0; v < label.data.size(); ++v)
        label.data[v] = static_cast<double>(v % 977);
    WriteMeshOptions ascii;
    ascii.ply_encoding = PlyEncoding::Ascii;
    for (const char* name : {"a.obj", "a.off", "a.ply", "a.obj.gz", "a.off.gz", "a.ply.gz"}) {
        const std::string p = dir.file(name);
        write_mesh(p, m, ascii);
        EXPECT_GT(fs::file_size(p), std::size_t{100} << 10) << name;
        const Mesh r = read_mesh(p);
        ASSERT_EQ(r.faces(), m.faces()) << name;
        EXPECT_EQ(r.attribute("position").data, m.attribute("position").data) << name;
        if (std::string(name).find(".ply") != std::string::npos) {
            EXPECT_EQ(r.attribute("label").data, label.data) << name;
        }
    }
    // A text PLY over 4 MiB: the writer hands it on in several pieces.
    Mesh big = make_icosphere(7);
    const std::string pb = dir.file("big.ply.gz");
    write_mesh(pb, big, ascii);
    EXPECT_EQ(read_mesh(pb).attribute("position").data, big.attribute("position").data);
    Mesh bad = make_icosphere(1);
    bad.add_attribute("two words", 1, ScalarType::Float32);
    EXPECT_THROW(write_mesh(pb, bad, ascii), IoError);
    int files = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
    EXPECT_EQ(files, 7);
    EXPECT_EQ(read_mesh(pb).num_vertices(), big.num_vertices());
}

TEST(MeshIoFile, AtomicFileStreamsPatchesAndCleansUp) {
    TempDir dir;
    const std::string p = dir.file("out.bin");
    auto count_files = [&] {
        int n = 0;
        for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++n;
        return n;
    };
    write_file_atomic(p, "old");
    {
        AtomicFile f(p);
        f.append("0123", 4);
        f.append("456789", 6);
        EXPECT_EQ(f.size(), 10u);
        f.write_at(2, "ab", 2);
        f.write_at(8, "yz", 2);
        // Patches must lie within what was written.
        EXPECT_THROW(f.write_at(9, "xx", 2), IoError);
        EXPECT_THROW(f.write_at(11, "x", 1), IoError);
        EXPECT_EQ(read_raw(p), "old");  // not replaced before commit()
        EXPECT_EQ(count_files(), 2);    // out.bin and the temporary file
        f.commit();
        EXPECT_THROW(f.commit(), IoError);
        EXPECT_THROW(f.append("x", 1), IoError);
    }
    EXPECT_EQ(read_raw(p), "01ab4567yz");
    EXPECT_EQ(count_files(), 1);
    // An exception before commit(): the old file stays, the temporary file goes.
    try {
        AtomicFile f(p);
        f.append("partial", 7);
        throw std::runtime_error("producer failed");
    } catch (const std::runtime_error&) {
    }
    EXPECT_EQ(read_raw(p), "01ab4567yz");
    EXPECT_EQ(count_files(), 1);
    EXPECT_THROW(AtomicFile(dir.file("no_such_dir/out.bin")), IoError);
}

// remove_unfinished_files() (what the CLI's signal handler calls) removes the temporary files
// of the writes in progress, and only those: not committed outputs, not older files.
TEST(MeshIoFile, UnfinishedWritesRemovedOnRequest) {
    TempDir dir;
    auto names = [&] {
        std::vector<std::string> n;
        for (const auto& e : fs::directory_iterator(dir.path())) n.push_back(e.path().filename());
        std::sort(n.begin(), n.end());
        return n;
    };
    write_file_atomic(dir.file("done.bin"), "done");
    {
        AtomicFile a(dir.file("a.bin")), b(dir.file("b.bin"));
        a.append("partial", 7);
        b.append("partial", 7);
        AtomicFile c(dir.file("c.bin"));
        c.append("whole", 5);
        c.commit();
        EXPECT_EQ(names().size(), 4u);  // done.bin, c.bin and two temporary files
        remove_unfinished_files();
        EXPECT_EQ(names(), (std::vector<std::string>{"c.bin", "done.bin"}));
        EXPECT_THROW(a.commit(), IoError);  // its temporary file is gone
    }
    remove_unfinished_files();  // nothing in progress: nothing removed
    EXPECT_EQ(names(), (std::vector<std::string>{"c.bin", "done.bin"}));
    EXPECT_EQ(read_raw(dir.file("c.bin")), "whole");
    // A slot freed by commit or destruction is used again: more files than slots in turn.
    for (int q = 0; q < 200; ++q) {
        AtomicFile f(dir.file("loop.bin"));
        f.append("x", 1);
        if (q % 2) f.commit();
    }
    AtomicFile last(dir.file("last.bin"));
    remove_unfinished_files();
    EXPECT_EQ(names(), (std::vector<std::string>{"c.bin", "done.bin", "loop.bin"}));
}

TEST(MeshIoFile, GzipHandMadeStoredBlocks) {
    TempDir dir;
    std::string data;
    std::mt19937 rng(5);
    for (int i = 0; i < 200000; ++i) data += static_cast<char>(rng() & 0xFFu);
    const std::string p = dir.file("data.gz");
    write_raw(p, gzip_stored(data));
    EXPECT_EQ(read_file_bytes(p), data);
    // Concatenated members are one stream.
    write_raw(p, gzip_stored("hello ") + gzip_stored("world"));
    EXPECT_EQ(read_file_bytes(p), "hello world");
    write_raw(p, gzip_stored(""));
    EXPECT_EQ(read_file_bytes(p), "");
}

TEST(MeshIoFile, GzipMeshFromHandMadeStream) {
    TempDir dir;
    const std::string p = dir.file("cube.ply.gz");
    write_raw(p, gzip_stored(kAsciiCube));
    const Mesh m = read_mesh(p);
    EXPECT_EQ(m.num_vertices(), 8u);
    EXPECT_EQ(m.num_faces(), 12u);
    // Content sniffing works on the decompressed data.
    const std::string q = dir.file("cube.data");
    write_raw(q, gzip_stored(kAsciiCube));
    EXPECT_EQ(read_mesh(q).num_faces(), 12u);
}

TEST(MeshIoFile, GzipFromGzipCommand) {
    if (std::system("gzip --version > /dev/null 2>&1") != 0) GTEST_SKIP() << "no gzip command";
    TempDir dir;
    const Mesh m = make_attributed_mesh(20);
    for (const char* name : {"m.ply", "m.obj", "m.off"}) {
        const std::string p = dir.file(name);
        write_mesh(p, m);
        const Mesh plain = read_mesh(p);
        const std::string cmd = "gzip -9 -k '" + p + "'";
        ASSERT_EQ(std::system(cmd.c_str()), 0);
        const Mesh gz = read_mesh(p + ".gz");
        expect_same_mesh(plain, gz);
    }
}

TEST(MeshIoFile, GzipWrittenByWriteMesh) {
    TempDir dir;
    const Mesh m = make_attributed_mesh(6);
    for (const char* name : {"w.ply.gz", "w.obj.gz", "w.off.gz"}) {
        const std::string p = dir.file(name);
        write_mesh(p, m);
        const std::string raw = read_raw(p);
        ASSERT_GE(raw.size(), 2u);
        EXPECT_EQ(static_cast<unsigned char>(raw[0]), 0x1fu);
        EXPECT_EQ(static_cast<unsigned char>(raw[1]), 0x8bu);
        const Mesh r = read_mesh(p);
        EXPECT_EQ(r.num_vertices(), m.num_vertices());
        EXPECT_EQ(r.faces(), m.faces());
        EXPECT_EQ(r.positions(), m.positions());
    }
    expect_same_mesh(m, read_mesh(dir.file("w.ply.gz")));
}

TEST(MeshIoFile, CorruptGzipNamesTheFile) {
    TempDir dir;
    const std::string good = gzip_stored(std::string(kAsciiCube) + std::string(5000, ' '));
    const std::string p = dir.file("bad.ply.gz");
    // Truncated at several points.
    for (std::size_t len : {std::size_t{2}, std::size_t{5}, std::size_t{12}, good.size() / 2,
                            good.size() - 4, good.size() - 1}) {
        write_raw(p, good.substr(0, len));
        const std::string msg = expect_io_error(p, "gzip");
        EXPECT_NE(msg.find("corrupt"), std::string::npos) << msg;
    }
    // A flipped data byte: the CRC check fails.
    std::string flipped = good;
    flipped[40] = static_cast<char>(flipped[40] ^ 0x55);
    write_raw(p, flipped);
    expect_io_error(p, "corrupt gzip data");
    // A bad block type.
    std::string badblock = good;
    badblock[10] = static_cast<char>(0x07);
    write_raw(p, badblock);
    expect_io_error(p, "corrupt gzip data");
    EXPECT_THROW((void)read_file_bytes(p), IoError);
}

// ---- PLY ---------------------------------------------------------------------------------------

class MeshIoPlyEncoding : public ::testing::TestWithParam<PlyEncoding> {};

TEST_P(MeshIoPlyEncoding, RoundTripWithAttributesIsExact) {
    TempDir dir;
    const Mesh m = make_attributed_mesh(7);
    WriteMeshOptions wo;
    wo.ply_encoding = GetParam();
    wo.comments = {"written by the molmra tests", "second\ncomment"};
    const std::string p = dir.file("attr.ply");
    write_mesh(p, m, wo);
    const std::string raw = read_raw(p);
    EXPECT_NE(raw.find("comment written by the molmra tests\n"), std::string::npos);
    EXPECT_NE(raw.find("comment second comment\n"), std::string::npos);
    EXPECT_NE(raw.find("property uchar red\n"), std::string::npos);
    EXPECT_NE(raw.find("property double feature_2\n"), std::string::npos);
    EXPECT_NE(raw.find("property list uchar int vertex_indices\n"), std::string::npos);
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    const Mesh r = read_mesh(p, ro);
    expect_same_mesh(m, r);
    EXPECT_TRUE(w.messages.empty()) << w.messages.front();
    // Writing again gives the same bytes.
    const std::string q = dir.file("attr2.ply");
    write_mesh(q, r, wo);
    EXPECT_EQ(read_raw(q), raw);
}

TEST_P(MeshIoPlyEncoding, Float64IsExact) {
    TempDir dir;
    Mesh m = make_grid(12);
    std::mt19937_64 rng(42);
    std::vector<double> specials = {0.1,
                                    -0.0,
                                    1.0 / 3.0,
                                    std::numeric_limits<double>::min(),
                                    std::numeric_limits<double>::denorm_min(),
                                    std::numeric_limits<double>::max(),
                                    -std::numeric_limits<double>::max(),
                                    std::numeric_limits<double>::epsilon(),
                                    123456789012345678.0,
                                    5e-324 * 3};
    m.add_attribute("d", 2, ScalarType::Float64);  // before taking references into the attributes
    auto& pos = m.positions();
    for (std::size_t i = 0; i < pos.size(); ++i) {
        if (i < specials.size()) {
            pos[i] = specials[i];
            continue;
        }
        double x;
        do {
            x = std::bit_cast<double>(rng());
        } while (!std::isfinite(x));
        pos[i] = x;
    }
    Attribute& d = m.attribute("d");
    for (double& x : d.data)
        x = std::bit_cast<double>(rng());  // may hold NaN/inf: allowed outside positions
    WriteMeshOptions wo;
    wo.ply_encoding = GetParam();
    const std::string p = dir.file("exact.ply");
    write_mesh(p, m, wo);
    const Mesh r = read_mesh(p);
    ASSERT_EQ(r.positions().size(), pos.size());
    for (std::size_t i = 0; i < pos.size(); ++i)
        ASSERT_EQ(std::bit_cast<std::uint64_t>(r.positions()[i]),
                  std::bit_cast<std::uint64_t>(pos[i]))
            << i << " " << pos[i];
    const auto& rd = r.attribute("d").data;
    ASSERT_EQ(rd.size(), d.data.size());
    for (std::size_t i = 0; i < rd.size(); ++i) {
        if (std::isnan(d.data[i])) {
            EXPECT_TRUE(std::isnan(rd[i]));
            continue;
        }
        ASSERT_EQ(std::bit_cast<std::uint64_t>(rd[i]), std::bit_cast<std::uint64_t>(d.data[i]))
            << i;
    }
}

TEST_P(MeshIoPlyEncoding, IntegerConversionRoundsAndClamps) {
    TempDir dir;
    Mesh m = make_grid(2);  // 9 vertices
    Attribute& u8 = m.add_attribute("u8", 1, ScalarType::UInt8);
    u8.data = {300.7, -5, 2.5, 2.4, std::nan(""), 254.5, -0.4, 1e300, -1e300};
    Attribute& i8 = m.add_attribute("i8", 1, ScalarType::Int8);
    i8.data = {
        -200, 200, -2.5, 127.4, -128.6, 0.5, -0.5, 3, std::numeric_limits<double>::infinity()};
    Attribute& f32 = m.add_attribute("f32", 1, ScalarType::Float32);
    f32.data = {0.1,        1e39,      -1e39,
                1e-50,      3.0,       -0.0,
                16777217.0, 1.0 / 3.0, std::numeric_limits<double>::infinity()};
    WriteMeshOptions wo;
    wo.ply_encoding = GetParam();
    const std::string p = dir.file("conv.ply");
    write_mesh(p, m, wo);
    const Mesh r = read_mesh(p);
    EXPECT_EQ(r.attribute("u8").data, (std::vector<double>{255, 0, 3, 2, 0, 255, 0, 255, 0}));
    EXPECT_EQ(r.attribute("i8").data,
              (std::vector<double>{-128, 127, -3, 127, -128, 1, -1, 3, 127}));
    const double inf = std::numeric_limits<double>::infinity();
    const std::vector<double> f = {
        static_cast<double>(0.1f),        inf, -inf, 0.0, 3.0, -0.0, 16777216.0,
        static_cast<double>(1.0f / 3.0f), inf};
    EXPECT_EQ(r.attribute("f32").data, f);
    EXPECT_EQ(r.attribute("f32").type, ScalarType::Float32);
}

INSTANTIATE_TEST_SUITE_P(MeshIo, MeshIoPlyEncoding,
                         ::testing::Values(PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian,
                                           PlyEncoding::BinaryBigEndian),
                         [](const auto& param_info) {
                             switch (param_info.param) {
                                 case PlyEncoding::Ascii:
                                     return std::string("Ascii");
                                 case PlyEncoding::BinaryLittleEndian:
                                     return std::string("BinaryLE");
                                 default:
                                     return std::string("BinaryBE");
                             }
                         });

TEST(MeshIoPly, EncodingsGiveTheSameMesh) {
    TempDir dir;
    const Mesh m = make_attributed_mesh(5);
    std::vector<Mesh> read;
    for (PlyEncoding e :
         {PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian}) {
        WriteMeshOptions wo;
        wo.ply_encoding = e;
        write_mesh(dir.file("e.ply"), m, wo);
        read.push_back(read_mesh(dir.file("e.ply")));
    }
    expect_same_mesh(read[0], read[1]);
    expect_same_mesh(read[1], read[2]);
    // The big-endian file really is big-endian: compare x of vertex 1 (0.37) byte by byte.
    const Mesh g = make_grid(2);
    const std::string be = binary_ply(g, PlyEncoding::BinaryBigEndian, dir);
    const std::string le = binary_ply(g, PlyEncoding::BinaryLittleEndian, dir);
    const std::size_t hb = be.find("end_header\n") + 11, hl = le.find("end_header\n") + 11;
    ASSERT_EQ(be.size() - hb, le.size() - hl);
    const std::string xb = be.substr(hb + 24, 8), xl = le.substr(hl + 24, 8);
    double x = 0;
    std::memcpy(&x, xl.data(), 8);
    EXPECT_EQ(x, 0.37);
    EXPECT_EQ(std::string(xb.rbegin(), xb.rend()), xl);
}

TEST(MeshIoPly, AsciiCubeQuadsAreTriangulatedWithOneWarning) {
    TempDir dir;
    const std::string p = dir.file("cube.ply");
    write_raw(p, kAsciiCube);
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    const Mesh m = read_mesh(p, ro);
    EXPECT_EQ(m.num_vertices(), 8u);
    ASSERT_EQ(m.num_faces(), 12u);
    EXPECT_EQ(m.faces()[0], (Face{0, 3, 2}));
    EXPECT_EQ(m.faces()[1], (Face{0, 2, 1}));
    EXPECT_EQ(m.attributes().size(), 1u);
    EXPECT_EQ(m.attributes()[0].type, ScalarType::Float32);
    ASSERT_EQ(w.messages.size(), 1u);
    EXPECT_NE(w.messages[0].find("triangulated 6 polygons"), std::string::npos) << w.messages[0];
}

TEST(MeshIoPly, TypeAliasesAndAttributeMapping) {
    TempDir dir;
    const std::string p = dir.file("aliases.ply");
    const std::string header =
        "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info anything\r\n"
        "element vertex 4\r\n"
        "property float32 x\r\nproperty float64 y\r\nproperty float z\r\n"
        "property int8 nx\r\nproperty char ny\r\nproperty int8 nz\r\n"
        "property uint8 red\r\nproperty uchar green\r\nproperty uint8 blue\r\n"
        "property int16 s\r\nproperty short s2\r\nproperty uint16 us\r\nproperty ushort us2\r\n"
        "property int32 i\r\nproperty int i2\r\nproperty uint32 u\r\nproperty uint u2\r\n"
        "property double uv_1\r\nproperty double uv_0\r\n"
        "property float lonely_0\r\n"
        "property float gap_0\r\nproperty float gap_2\r\n"
        "property list uchar int neighbours\r\n"
        "property float mixed_0\r\nproperty uchar mixed_1\r\n"
        "element face 2\r\nproperty uchar flags\r\nproperty list uint8 uint32 vertex_index\r\n"
        "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
        "end_header\r\n";
    const std::string body =
        "0 0 0 1 2 3 10 20 30 -5 -6 7 8 -9 -10 11 12 0.25 0.5 1.5 2 3 2 0 1 4.5 250\r\n"
        "1 0 0 1 2 3 10 20 30 -5 -6 7 8 -9 -10 11 12 0.25 0.5 1.5 2 3 0 1.5 5\r\n"
        "0 1 0 1 2 3 10 20 30 -5 -6 7 8 -9 -10 11 12 0.25 0.5 1.5 2 3 1 7 2 3\r\n"
        "0.5 0.5 1 -1 -2 -3 255 0 1 -32768 32767 65535 0 -2147483648 2147483647 4294967295 0 "
        "1e-300 -1e300 0 0 0 0 0 0\r\n"
        "7 4 0 1 2 3\r\n"
        "1 3 2 1 3\r\n"
        "0 1\r\n";
    write_raw(p, header + body);
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    const Mesh m = read_mesh(p, ro);
    ASSERT_EQ(m.num_vertices(), 4u);
    ASSERT_EQ(m.num_faces(), 3u);
    EXPECT_EQ(m.faces()[2], (Face{2, 1, 3}));
    std::vector<std::string> names;
    for (const auto& a : m.attributes()) names.push_back(a.name);
    EXPECT_EQ(names, (std::vector<std::string>{"position", "normal", "color", "s", "s2", "us",
                                               "us2", "i", "i2", "u", "u2", "uv", "lonely_0",
                                               "gap_0", "gap_2", "mixed"}));
    EXPECT_EQ(m.attributes()[0].type, ScalarType::Float64);  // float32 and float64 mixed
    EXPECT_EQ(m.attribute("normal").type, ScalarType::Int8);
    EXPECT_EQ(m.attribute("normal").width, 3);
    EXPECT_EQ(m.attribute("color").type, ScalarType::UInt8);
    EXPECT_EQ(m.attribute("color").width, 3);
    EXPECT_EQ(m.attribute("s").type, ScalarType::Int16);
    EXPECT_EQ(m.attribute("s2").type, ScalarType::Int16);
    EXPECT_EQ(m.attribute("us").type, ScalarType::UInt16);
    EXPECT_EQ(m.attribute("i").type, ScalarType::Int32);
    EXPECT_EQ(m.attribute("u2").type, ScalarType::UInt32);
    EXPECT_EQ(m.attribute("uv").width, 2);
    EXPECT_EQ(m.attribute("uv").type, ScalarType::Float64);
    EXPECT_EQ(m.attribute("mixed").type, ScalarType::Float32);
    EXPECT_EQ(m.attribute("uv").data[0], 0.5);  // uv_0 is the second property
    EXPECT_EQ(m.attribute("uv").data[1], 0.25);
    EXPECT_EQ(m.attribute("uv").data[6], -1e300);
    EXPECT_EQ(m.attribute("uv").data[7], 1e-300);
    EXPECT_EQ(m.attribute("color").at(3)[0], 255.0);
    EXPECT_EQ(m.attribute("s").at(3)[0], -32768.0);
    EXPECT_EQ(m.attribute("i").at(3)[0], -2147483648.0);
    EXPECT_EQ(m.attribute("u").at(3)[0], 4294967295.0);
    EXPECT_EQ(m.attribute("mixed").at(0)[0], 4.5);
    EXPECT_EQ(m.attribute("mixed").at(0)[1], 250.0);
    EXPECT_EQ(m.position(3), Vec3(0.5, 0.5, 1.0));
    EXPECT_TRUE(w.contains("skipped list properties 'neighbours'"));
    EXPECT_TRUE(w.contains("skipped element 'edge'"));
    EXPECT_TRUE(w.contains("skipped face properties 'flags'"));
    EXPECT_TRUE(w.contains("triangulated 1 polygons"));

    // Written back, the mapping is stable: name_k groups, types and values survive.
    WriteMeshOptions wo;
    wo.ply_encoding = PlyEncoding::BinaryBigEndian;
    write_mesh(dir.file("again.ply"), m, wo);
    expect_same_mesh(m, read_mesh(dir.file("again.ply")));
}

TEST(MeshIoPly, AttributeNameClashesAreResolved) {
    TempDir dir;
    const std::string p = dir.file("clash.ply");
    write_raw(p,
              ascii_tetra_header(std::string(kXyz) + "property float position\nproperty float "
                                                     "a_0\nproperty float a_1\nproperty float a\n",
                                 kFaceList) +
                  "0 0 0 1 2 3 4\n1 0 0 1 2 3 4\n0 1 0 1 2 3 4\n0 0 1 1 2 3 4\n3 0 2 1\n3 0 1 3\n3 "
                  "0 3 2\n3 1 2 3\n");
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    const Mesh m = read_mesh(p, ro);
    std::vector<std::string> names;
    for (const auto& a : m.attributes()) names.push_back(a.name);
    EXPECT_EQ(names, (std::vector<std::string>{"position", "position_1", "a_0", "a_1", "a"}));
    EXPECT_TRUE(w.contains("clashes"));
}

TEST(MeshIoPly, WriterRejectsUnwritableMeshes) {
    TempDir dir;
    Mesh m = make_grid(2);
    m.add_attribute("x", 1);
    EXPECT_THROW(write_mesh(dir.file("a.ply"), m), IoError);
    Mesh bad_name = make_grid(2);
    bad_name.add_attribute("has space", 1);
    EXPECT_THROW(write_mesh(dir.file("b.ply"), bad_name), IoError);
    Mesh bad_index = make_grid(2);
    bad_index.add_face(0, 1, 99);
    EXPECT_THROW(write_mesh(dir.file("c.ply"), bad_index), IoError);
    EXPECT_THROW(write_mesh(dir.file("c.obj"), bad_index), IoError);
    Mesh bad_size = make_grid(2);
    bad_size.positions().pop_back();
    EXPECT_THROW(write_mesh(dir.file("d.off"), bad_size), IoError);
    EXPECT_FALSE(fs::exists(dir.file("a.ply")));
    EXPECT_FALSE(fs::exists(dir.file("c.obj")));
}

TEST(MeshIoPly, BinaryTrailingGarbageIsAWarning) {
    TempDir dir;
    const Mesh m = make_grid(3);
    const std::string p = dir.file("trail.ply");
    write_raw(p, binary_ply(m, PlyEncoding::BinaryLittleEndian, dir) + "garbage");
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    expect_same_mesh(m, read_mesh(p, ro));
    EXPECT_TRUE(w.contains("ignored 7 bytes"));
}

TEST(MeshIoPly, HugeCountsDoNotAllocateOrHang) {
    TempDir dir;
    // 4e9 vertices declared, 3 present.
    std::string h = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n" +
                    std::string(kXyz) + "element face 1\n" + kFaceList + "end_header\n";
    expect_bad(dir, "huge.ply", h + std::string(36, '\0'),
               "truncated vertex data (vertex 3 of 4000000000)");
    expect_bad(dir, "huge_a.ply", ascii_tetra_header(kXyz, kFaceList, 2000000000, 1) + kTetraBody,
               "unexpected end of file");
    expect_bad(dir, "overflow.ply",
               ascii_tetra_header(kXyz, kFaceList, 0, 1).replace(36, 1, "5000000000"),
               "overflows 32-bit");
    expect_bad(dir, "overflowf.ply",
               ascii_tetra_header(kXyz, kFaceList, 4, 1)
                   .replace(ascii_tetra_header(kXyz, kFaceList, 4, 1).find("face 1"), 6,
                            "face 4294967295"),
               "overflows 32-bit");
    expect_bad(dir, "hugeface.ply", ascii_tetra_header(kXyz, kFaceList, 4, 2000000000) + kTetraBody,
               "unexpected end of file in face data (face 4 of 2000000000)");
    expect_bad(dir, "toolong.ply",
               ascii_tetra_header(kXyz, kFaceList) + "0 0 0\n1 0 0\n0 1 0\n0 0 1\n255 0 1 2\n",
               "unexpected end of file in face data");
    // A list length of 4e9 in binary.
    std::string b = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + std::string(kXyz) +
                    "element face 1\nproperty list uint int vertex_indices\nend_header\n" +
                    std::string(36, '\0');
    b += std::string("\x00\x28\x6b\xee", 4) + std::string(12, '\0');
    expect_bad(dir, "hugelist.ply", b, "truncated face data (face 0 of 1)");
    // Elements without properties and with a huge count are skipped instantly.
    const std::string p = dir.file("empty_elements.ply");
    write_raw(p, "ply\nformat ascii 1.0\nelement nothing 18446744073709551615\n" +
                     ascii_tetra_header(kXyz, kFaceList)
                         .substr(std::string("ply\nformat ascii 1.0\n").size()) +
                     kTetraBody);
    EXPECT_EQ(read_mesh(p).num_faces(), 4u);
    // A huge skipped element in binary.
    std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + std::string(kXyz) +
                    "element face 1\n" + kFaceList +
                    "element junk 18446744073709551615\nproperty double a\nend_header\n" +
                    std::string(36, '\0') +
                    std::string("\x03\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00", 13) +
                    std::string(20, '\0');
    expect_bad(dir, "hugejunk.ply", s, "truncated junk data (junk 2 of 18446744073709551615)");
    expect_bad(dir, "toobig.ply", "ply\nformat ascii 1.0\nelement vertex 18446744073709551616\n",
               "bad count");
}

TEST(MeshIoPly, BinaryTruncatedAtEveryPoint) {
    TempDir dir;
    Mesh m = make_grid(2);
    m.add_attribute("q", 2, ScalarType::Int16);
    const std::string full = binary_ply(m, PlyEncoding::BinaryBigEndian, dir);
    const std::size_t header = full.find("end_header\n") + 11;
    const std::string p = dir.file("trunc.ply");
    for (std::size_t len = 0; len < full.size(); ++len) {
        write_raw(p, full.substr(0, len));
        const std::string msg = expect_io_error(p, len == 0       ? "empty"
                                                   : len < header ? ""
                                                                  : "truncated");
        if (len > header) {
            EXPECT_NE(msg.find(": byte "), std::string::npos) << msg;
            EXPECT_TRUE(msg.find("vertex data (vertex") != std::string::npos ||
                        msg.find("face data (face") != std::string::npos)
                << msg;
        }
    }
    // A specific point: in the middle of vertex 3 (record 3 * (24 + 4) bytes after the header).
    write_raw(p, full.substr(0, header + 3 * 28 + 10));
    expect_io_error(
        p, "byte " + std::to_string(header + 3 * 28) + ": truncated vertex data (vertex 3 of 9)");
}

TEST(MeshIoPly, AsciiTruncatedAtEveryLine) {
    TempDir dir;
    const std::string full = std::string(kAsciiCube);
    const std::string p = dir.file("trunc.ply");
    for (std::size_t len = 0; len + 2 < full.size(); ++len) {
        if (len > 0 && full[len - 1] != '\n' && full[len - 1] != ' ') continue;
        write_raw(p, full.substr(0, len));
        expect_io_error(p, "");
    }
}

TEST(MeshIoPly, BadInputs) {
    TempDir dir;
    const std::string xyz = kXyz, fl = kFaceList, body = kTetraBody;
    expect_bad(dir, "empty.ply", "", "empty file");
    expect_bad(dir, "nomagic.ply", "plx\nformat ascii 1.0\n", "not a PLY file");
    expect_bad(dir, "noend.ply", "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz,
               "missing end_header");
    expect_bad(dir, "noformat.ply",
               "ply\nelement vertex 4\n" + xyz + "element face 4\n" + fl + "end_header\n" + body,
               "missing format");
    expect_bad(dir, "format.ply", ascii_tetra_header(xyz, fl, 4, 4, "binary_middle_endian") + body,
               "line 2: unknown PLY format 'binary_middle_endian'");
    expect_bad(dir, "version.ply", "ply\nformat ascii 2.0\n", "unsupported PLY version");
    expect_bad(dir, "twoformats.ply", "ply\nformat ascii 1.0\nformat ascii 1.0\n", "second format");
    expect_bad(dir, "type.ply", ascii_tetra_header("property float128 x\n", fl) + body,
               "unknown property type 'float128'");
    expect_bad(dir, "listtype.ply",
               ascii_tetra_header(xyz, "property list float int vertex_indices\n") + body,
               "not an integer type");
    expect_bad(dir, "itemtype.ply",
               ascii_tetra_header(xyz, "property list uchar float vertex_indices\n") + body,
               "non-integer type");
    expect_bad(dir, "listitem.ply",
               ascii_tetra_header(xyz, "property list uchar foo vertex_indices\n") + body,
               "unknown list item type");
    expect_bad(dir, "keyword.ply", ascii_tetra_header(xyz, fl).insert(4, "foo bar\n") + body,
               "line 2: unknown header keyword 'foo'");
    expect_bad(dir, "propfirst.ply", "ply\nformat ascii 1.0\nproperty float x\nend_header\n",
               "property before any element");
    expect_bad(dir, "dupprop.ply", ascii_tetra_header(xyz + "property float x\n", fl) + body,
               "duplicate property 'x'");
    expect_bad(dir, "dupelem.ply", "ply\nformat ascii 1.0\nelement vertex 1\nelement vertex 1\n",
               "line 4: duplicate element 'vertex'");
    expect_bad(dir, "noname.ply", ascii_tetra_header("property float\n", fl) + body,
               "property without a name");
    expect_bad(dir, "extra.ply", ascii_tetra_header("property float x y\n", fl) + body,
               "unexpected text");
    expect_bad(dir, "count.ply", "ply\nformat ascii 1.0\nelement vertex -1\n", "bad count '-1'");
    expect_bad(dir, "count2.ply", "ply\nformat ascii 1.0\nelement vertex\n",
               "malformed element line");
    expect_bad(dir, "noz.ply",
               ascii_tetra_header(
                   "property float x\nproperty float y\nproperty list uchar float z\n", fl) +
                   body,
               "no scalar property 'z'");
    expect_bad(dir, "noxy.ply", ascii_tetra_header("property float z\n", fl) + body,
               "no scalar property 'x', 'y'");
    expect_bad(dir, "novertices.ply", ascii_tetra_header(xyz, fl, 0, 0), "no vertices");
    expect_bad(dir, "novertexelem.ply",
               "ply\nformat ascii 1.0\nelement face 0\n" + fl + "end_header\n", "no vertices");
    expect_bad(dir, "nofaces.ply",
               ascii_tetra_header(xyz, fl, 4, 0) + "0 0 0\n1 0 0\n0 1 0\n0 0 1\n", "no faces");
    expect_bad(dir, "nofaceelem.ply",
               "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz + "end_header\n0 0 0\n",
               "no faces");
    expect_bad(dir, "nolist.ply",
               ascii_tetra_header(xyz, "property list uchar int corners\n") + body,
               "no list property 'vertex_indices'");
    expect_bad(dir, "range.ply",
               ascii_tetra_header(xyz, fl) +
                   "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 4\n3 0 3 2\n3 1 2 3\n",
               "line 15: face 1 has vertex index 4 out of range (4 vertices)");
    expect_bad(dir, "negative.ply",
               ascii_tetra_header(xyz, fl) +
                   "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 -3 2\n3 1 2 3\n",
               "line 16: face 2 has a negative vertex index -3");
    expect_bad(dir, "twocorners.ply",
               ascii_tetra_header(xyz, fl) +
                   "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n2 0 1\n3 0 3 2\n3 1 2 3\n",
               "face 1 has 2 corners");
    expect_bad(dir, "nan.ply",
               ascii_tetra_header(xyz, fl) +
                   "0 0 0\n1 nan 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
               "line 11: vertex 1 has a non-finite coordinate");
    expect_bad(dir, "inf.ply",
               ascii_tetra_header(xyz, fl) +
                   "0 0 0\n1 0 0\n0 1 0\n0 0 -inf\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
               "vertex 3 has a non-finite coordinate");
    expect_bad(dir, "bigfloat.ply",
               ascii_tetra_header(xyz, fl) +
                   "0 0 0\n1 0 0\n0 1 0\n0 0 1e39\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
               "vertex 3 has a non-finite coordinate");
    expect_bad(dir, "badnum.ply",
               ascii_tetra_header(xyz, fl) + "0 0 0\n1 0x1 0\n0 1 0\n0 0 1\n" + body.substr(24),
               "line 11: bad number '0x1' (vertex 1 of 4, property 'y')");
    expect_bad(dir, "badidx.ply",
               ascii_tetra_header(xyz, fl) + "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1.5\n",
               "bad number '1.5'");
    expect_bad(dir, "uchar.ply",
               ascii_tetra_header(xyz + "property uchar red\n", fl) + "0 0 0 1\n1 0 0 300\n",
               "value '300' out of range for uchar");
    expect_bad(dir, "corners.ply",
               ascii_tetra_header(xyz, fl) + "0 0 0\n1 0 0\n0 1 0\n0 0 1\n256 0 2 1\n",
               "value '256' out of range for uchar");
    // Binary: NaN coordinate, index out of range, negative index.
    Mesh m = make_grid(1);
    std::string bin = binary_ply(m, PlyEncoding::BinaryLittleEndian, dir);
    const std::size_t h = bin.find("end_header\n") + 11;
    std::string nan = bin;
    const double q = std::numeric_limits<double>::quiet_NaN();
    std::memcpy(nan.data() + h + 24 * 2 + 8, &q, 8);
    expect_bad(dir, "nan_bin.ply", nan,
               "byte " + std::to_string(h + 48) + ": vertex 2 has a non-finite coordinate");
    std::string range = bin;
    range[h + 24 * 4 + 13 + 5] = 4;
    expect_bad(dir, "range_bin.ply", range,
               "byte " + std::to_string(h + 96 + 13) +
                   ": face 1 has vertex index 4 out of range (4 vertices)");
    std::string neg = bin;
    std::memset(neg.data() + h + 96 + 1, 0xff, 4);
    expect_bad(dir, "neg_bin.ply", neg, "face 0 has a negative vertex index -1");
    std::string two = bin;
    two[h + 96] = 2;
    expect_bad(dir, "two_bin.ply", two, "face 0 has 2 corners");
    // Garbage with a .ply name, binary garbage after a valid-looking magic.
    std::string garbage;
    std::mt19937 rng(1);
    for (int i = 0; i < 5000; ++i) garbage += static_cast<char>(rng() & 0xFFu);
    expect_bad(dir, "garbage.ply", garbage, "");
    expect_bad(dir, "garbage2.ply", "ply\n" + garbage, "");
    expect_bad(dir, "nul.ply", std::string("ply\nformat ascii 1.0\0\n", 22), "");
}

TEST(MeshIoPly, ManyHeaderEntriesTakeLinearTime) {
    TempDir dir;
    std::string h = "ply\nformat ascii 1.0\n";
    for (int i = 0; i < 100000; ++i) h += "element e" + std::to_string(i) + " 0\n";
    h += "element vertex 3\n" + std::string(kXyz);
    const int extra = 30000;
    for (int i = 0; i < extra; ++i)
        h += "property uchar p" + std::to_string(i) + (i % 3 == 0 ? "_0\n" : "\n");
    for (int i = 0; i < 1000; ++i) h += "property list uchar int l" + std::to_string(i) + "\n";
    h += "element face 1\n" + std::string(kFaceList) + "end_header\n";
    std::string vertex_tail;
    for (int i = 0; i < extra; ++i) vertex_tail += " 1";
    for (int i = 0; i < 1000; ++i) vertex_tail += " 0";
    const std::string p = dir.file("wide.ply");
    write_raw(p, h + "0 0 0" + vertex_tail + "\n1 0 0" + vertex_tail + "\n0 1 0" + vertex_tail +
                     "\n3 0 1 2\n");
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    const auto t0 = std::chrono::steady_clock::now();
    const Mesh m = read_mesh(p, ro);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(m.attributes().size(), 1u + extra);
    EXPECT_EQ(m.attribute("p29999").data, (std::vector<double>{1, 1, 1}));
    EXPECT_LT(seconds, 20.0);
    EXPECT_TRUE(w.contains("skipped elements 'e0', 'e1'"));
    EXPECT_TRUE(w.contains("and 99992 more"));
    EXPECT_TRUE(w.contains("and 992 more"));
    EXPECT_LE(w.messages.size(), 3u);
}

TEST(MeshIoPly, VertexIndexNameAndBigEndianHeaderByHand) {
    TempDir dir;
    std::string s =
        "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty short x\nproperty short "
        "y\nproperty short z\n"
        "element face 1\nproperty list char ushort vertex_index\nend_header\n";
    const unsigned char data[] = {0,    0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0xff,
                                  0xff, 0, 2, 1, 0, 3, 0, 2, 0, 1, 0, 0};
    s.append(reinterpret_cast<const char*>(data), sizeof data);
    const std::string p = dir.file("be.ply");
    write_raw(p, s);
    const Mesh m = read_mesh(p);
    ASSERT_EQ(m.num_vertices(), 3u);
    EXPECT_EQ(m.position(1), Vec3(0, 0, 1));
    EXPECT_EQ(m.position(2), Vec3(-1, 2, 256));
    ASSERT_EQ(m.num_faces(), 1u);
    EXPECT_EQ(m.faces()[0], (Face{2, 1, 0}));
    EXPECT_EQ(m.attributes()[0].type, ScalarType::Int16);
}

TEST(MeshIoPly, FixtureFiles) {
    const std::string d = std::string(MOLMRA_TEST_DATA) + "/io/";
    const Mesh a = read_mesh(d + "tetra_aliases.ply");
    EXPECT_EQ(a.num_vertices(), 4u);
    EXPECT_EQ(a.num_faces(), 4u);
    EXPECT_EQ(a.attribute("color").type, ScalarType::UInt8);
    EXPECT_EQ(a.attribute("confidence").type, ScalarType::Float32);
    const Mesh o = read_mesh(d + "soup.obj");
    EXPECT_EQ(o.num_vertices(), 6u);
    EXPECT_EQ(o.num_faces(), 5u);
    const Mesh f = read_mesh(d + "coloured_quads.off");
    EXPECT_EQ(f.num_vertices(), 6u);
    EXPECT_EQ(f.num_faces(), 4u);
    EXPECT_EQ(f.attribute("color").width, 4);
    EXPECT_EQ(f.attribute("color").type, ScalarType::UInt8);
}

// ---- OBJ ---------------------------------------------------------------------------------------

TEST(MeshIoObj, TriangleSoupWithAllCornerFormsAndNegativeIndices) {
    TempDir dir;
    const std::string p = dir.file("soup.obj");
    write_raw(p,
              "# comment\r\n"
              "mtllib x.mtl\r\n"
              "o thing\r\n"
              "v 0 0 0\r\n"
              "v 1 0 0 1.0\r\n"
              "v 1 1 0 0.5 0.25 0.125\r\n"
              "v 0 1 0 # trailing comment\r\n"
              "vt 0 0\r\nvt 1 0\r\nvt 1 1\r\n"
              "vn 0 0 1\r\n"
              "g group\r\ns 1\r\nusemtl red\r\n"
              "f 1 2 3\r\n"
              "f 1/1 3/3 4/1\r\n"
              "f 1//1 2//1 4//1\r\n"
              "f 2/2/1 3/3/1 4/1/1\r\n"
              "f -4 -3 -2\r\n"
              "f -4/-3/-1 -2/-1/-1 -1//-1\r\n"
              "l 1 2\r\n"
              "v 2 2 2\n"
              "f 5 -1 1 2\n"  // quad: 5 5 1 2 (degenerate, not our business)
              "\tf\t1  2   3\n"
              "   \n");
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    const Mesh m = read_mesh(p, ro);
    ASSERT_EQ(m.num_vertices(), 5u);
    EXPECT_EQ(m.position(2), Vec3(1, 1, 0));
    const std::vector<Face> expected = {{0, 1, 2}, {0, 2, 3}, {0, 1, 3}, {1, 2, 3}, {0, 1, 2},
                                        {0, 2, 3}, {4, 4, 0}, {4, 0, 1}, {0, 1, 2}};
    EXPECT_EQ(m.faces(), expected);
    EXPECT_TRUE(w.contains("triangulated 1 polygons"));
    EXPECT_FALSE(w.contains("unknown"));
}

TEST(MeshIoObj, ByteOrderMarkIsSkipped) {
    TempDir dir;
    const std::string p = dir.file("bom.obj");
    write_raw(p, "\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    EXPECT_EQ(read_mesh(p).num_vertices(), 3u);
    const std::string q = dir.file("bom.data");
    write_raw(q, "\xEF\xBB\xBFOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(read_mesh(q).num_faces(), 1u);
}

TEST(MeshIoObj, RoundTripIsExact) {
    TempDir dir;
    Mesh m = make_grid(9);
    m.positions()[4] = 0.1;
    m.positions()[5] = -1e-310;
    m.positions()[6] = 1.7976931348623157e308;
    const std::string p = dir.file("rt.obj");
    write_mesh(p, m);
    const Mesh r = read_mesh(p);
    EXPECT_EQ(r.attributes().size(), 1u);
    expect_same_mesh(m, r);
    EXPECT_EQ(read_raw(p).substr(0, 2), "v ");
}

TEST(MeshIoObj, BadInputs) {
    TempDir dir;
    const std::string v = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    expect_bad(dir, "empty.obj", "", "empty file");
    expect_bad(dir, "novert.obj", "# nothing\n\n", "no vertices");
    expect_bad(dir, "noface.obj", v, "no faces");
    expect_bad(dir, "zero.obj", v + "f 0 1 2\n", "line 4: vertex index 0");
    expect_bad(dir, "range.obj", v + "f 1 2 3\nf 1 2 4\n",
               "line 5: vertex index 4 out of range (3 vertices)");
    expect_bad(dir, "relrange.obj", v + "f -1 -2 -4\n",
               "line 4: relative vertex index -4 out of range");
    expect_bad(dir, "corner.obj", v + "f 1/2/3/4 2 3\n", "bad face corner '1/2/3/4'");
    expect_bad(dir, "corner2.obj", v + "f 1 2x 3\n", "bad face corner '2x'");
    expect_bad(dir, "corner3.obj", v + "f a 2 3\n", "bad face corner 'a'");
    expect_bad(dir, "huge.obj", v + "f 1 2 99999999999999999999999\n", "out of range");
    expect_bad(dir, "huge2.obj", v + "f 1 2 -9223372036854775808\n", "relative vertex index");
    expect_bad(dir, "overflow.obj", v + "f 1 2 4294967296\n", "overflows 32-bit");
    expect_bad(dir, "two.obj", v + "f 1 2\n", "line 4: face with fewer than 3 corners");
    expect_bad(dir, "one.obj", v + "f 1\n", "fewer than 3 corners");
    expect_bad(dir, "nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
               "line 2: vertex 1 has a non-finite coordinate");
    expect_bad(dir, "inf.obj", "v 0 0 0\nv 1 0 0\nv 0 1e999 0\nf 1 2 3\n",
               "line 3: vertex 2 has a non-finite coordinate");
    expect_bad(dir, "short.obj", "v 0 0\n", "line 1: vertex needs three coordinates");
    expect_bad(dir, "badnum.obj", "v 0 0 1,5\n", "bad number '1,5'");
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    write_raw(dir.file("unknown.obj"), v + "xyz 1 2\nf 1 2 3\n");
    EXPECT_EQ(read_mesh(dir.file("unknown.obj"), ro).num_faces(), 1u);
    EXPECT_TRUE(w.contains("ignored 1 lines with unknown records (first 'xyz' at line 4)"));
}

// ---- OFF ---------------------------------------------------------------------------------------

TEST(MeshIoOff, ReadsCommentsBlanksPolygonsAndFaceColours) {
    TempDir dir;
    const std::string p = dir.file("a.off");
    write_raw(p,
              "# leading comment\n\nOFF\r\n# counts next\n5 3 0\n"
              "0 0 0\n1 0 0 # comment\n1 1 0\n\n0 1 0\n0.5 0.5 1e0\n"
              "3 0 1 2 255 0 0\n4 0 2 3 4\n  3 1 2 4\n");
    Warnings w;
    ReadMeshOptions ro;
    ro.log = w.logger();
    const Mesh m = read_mesh(p, ro);
    ASSERT_EQ(m.num_vertices(), 5u);
    EXPECT_EQ(m.faces(), (std::vector<Face>{{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {1, 2, 4}}));
    EXPECT_EQ(m.attributes().size(), 1u);
    EXPECT_TRUE(w.contains("triangulated 1 polygons"));
    // Counts on the header line; no header keyword.
    write_raw(p, "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(read_mesh(p).num_faces(), 1u);
    write_raw(p, "3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(read_mesh(p).num_faces(), 1u);
}

TEST(MeshIoOff, ColoursAndNormals) {
    TempDir dir;
    const std::string p = dir.file("c.off");
    write_raw(p, "COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 128\n0 1 0 0 0 255 0\n3 0 1 2\n");
    Mesh m = read_mesh(p);
    ASSERT_TRUE(m.has_attribute("color"));
    EXPECT_EQ(m.attribute("color").width, 4);
    EXPECT_EQ(m.attribute("color").type, ScalarType::UInt8);
    EXPECT_EQ(m.attribute("color").data,
              (std::vector<double>{255, 0, 0, 255, 0, 255, 0, 128, 0, 0, 255, 0}));
    write_raw(p, "COFF\n3 1 0\n0 0 0 1 0 0\n1 0 0 0 0.5 0\n0 1 0 0 0 1\n3 0 1 2\n");
    m = read_mesh(p);
    EXPECT_EQ(m.attribute("color").width, 3);
    EXPECT_EQ(m.attribute("color").type, ScalarType::Float64);
    EXPECT_EQ(m.attribute("color").at(1)[1], 0.5);
    write_raw(p, "COFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_FALSE(read_mesh(p).has_attribute("color"));
    write_raw(p, "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 -1\n3 0 1 2\n");
    m = read_mesh(p);
    EXPECT_EQ(m.attribute("normal").at(2)[2], -1.0);
    write_raw(p,
              "CNOFF\n3 1 0\n0 0 0 0 0 1 9 8 7\n1 0 0 0 0 1 9 8 7\n0 1 0 0 0 -1 1 2 3\n3 0 1 2\n");
    m = read_mesh(p);
    EXPECT_EQ(m.attribute("normal").at(2)[2], -1.0);
    EXPECT_EQ(m.attribute("color").at(2)[2], 3.0);
    // Plain OFF with extra per-vertex values: ignored.
    write_raw(p, "OFF\n3 1 0\n0 0 0 9 9 9\n1 0 0 9 9 9\n0 1 0 9 9 9\n3 0 1 2\n");
    EXPECT_EQ(read_mesh(p).attributes().size(), 1u);
    // Written back as PLY, COFF colours stay uchar.
    write_raw(p, "COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 128\n0 1 0 0 0 255 0\n3 0 1 2\n");
    write_mesh(dir.file("c.ply"), read_mesh(p));
    EXPECT_NE(read_raw(dir.file("c.ply")).find("property uchar alpha"), std::string::npos);
}

TEST(MeshIoOff, RoundTripIsExact) {
    TempDir dir;
    Mesh m = make_grid(8);
    m.positions()[7] = 1e-300 / 3;
    const std::string p = dir.file("rt.off");
    write_mesh(p, m);
    expect_same_mesh(m, read_mesh(p));
}

TEST(MeshIoOff, BadInputs) {
    TempDir dir;
    const std::string v = "0 0 0\n1 0 0\n0 1 0\n";
    expect_bad(dir, "empty.off", "", "empty file");
    expect_bad(dir, "blank.off", "\n\n# only a comment\n", "no OFF header");
    expect_bad(dir, "header.off", "OFX\n3 1 0\n" + v + "3 0 1 2\n", "not an OFF file");
    expect_bad(dir, "4off.off", "4OFF\n3 1 0\n" + v + "3 0 1 2\n",
               "unsupported OFF variant '4OFF'");
    expect_bad(dir, "binary.off", "OFF BINARY\n", "binary OFF is not supported");
    expect_bad(dir, "nocounts.off", "OFF\n", "missing counts line");
    expect_bad(dir, "counts.off", "OFF\n3 x 0\n" + v, "line 2: bad counts line");
    expect_bad(dir, "negcount.off", "OFF\n-3 1 0\n" + v, "bad counts line");
    expect_bad(dir, "novert.off", "OFF\n0 0 0\n", "no vertices");
    expect_bad(dir, "noface.off", "OFF\n3 0 0\n" + v, "no faces");
    expect_bad(dir, "overflow.off", "OFF\n4294967295 1 0\n" + v, "overflows 32-bit");
    expect_bad(dir, "fewverts.off", "OFF\n4 1 0\n" + v + "3 0 1 2\n",
               "unexpected end of file in face data (face 0 of 1)");
    expect_bad(dir, "fewverts2.off", "OFF\n5 1 0\n" + v,
               "unexpected end of file in vertex data (vertex 3 of 5)");
    expect_bad(dir, "hugeverts.off", "OFF\n4000000000 1 0\n" + v,
               "unexpected end of file in vertex data (vertex 3 of 4000000000)");
    expect_bad(dir, "fewfaces.off", "OFF\n3 2 0\n" + v + "3 0 1 2\n",
               "unexpected end of file in face data (face 1 of 2)");
    expect_bad(dir, "range.off", "OFF\n3 1 0\n" + v + "3 0 1 3\n",
               "line 6: face 0 has vertex index 3 out of range (3 vertices)");
    expect_bad(dir, "neg.off", "OFF\n3 1 0\n" + v + "3 0 -1 2\n",
               "face 0 has a negative vertex index -1");
    expect_bad(dir, "two.off", "OFF\n3 1 0\n" + v + "2 0 1\n", "face 0 has 2 corners");
    expect_bad(dir, "short.off", "OFF\n3 1 0\n" + v + "4 0 1 2\n",
               "face 0: expected 4 vertex indices");
    expect_bad(dir, "hugecorners.off", "OFF\n3 1 0\n" + v + "4000000000 0 1 2\n",
               "expected 4000000000 vertex indices");
    expect_bad(dir, "nan.off", "OFF\n3 1 0\n0 0 0\n1 NaN 0\n0 1 0\n3 0 1 2\n",
               "line 4: vertex 1 has a non-finite coordinate");
    expect_bad(dir, "inf.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 inf\n3 0 1 2\n",
               "line 5: vertex 2 has a non-finite coordinate");
    expect_bad(dir, "shortv.off", "OFF\n3 1 0\n0 0\n", "vertex 0: missing coordinate");
    expect_bad(dir, "colour.off", "COFF\n3 1 0\n0 0 0 1 2 3\n1 0 0 1 2\n0 1 0 1 2 3\n3 0 1 2\n",
               "vertex 1: expected 3 colour values");
    expect_bad(dir, "normal.off", "NOFF\n3 1 0\n0 0 0 1\n", "missing normal");
}

// ---- Format detection --------------------------------------------------------------------------

TEST(MeshIoFormat, ExtensionAndContentSniffing) {
    TempDir dir;
    const Mesh m = make_grid(3);
    for (const char* ext : {"ply", "obj", "off"}) {
        const std::string p = dir.file(std::string("m.") + ext);
        write_mesh(p, m);
        // Upper-case extension, then no extension at all: sniffed.
        const std::string upper =
            dir.file(std::string("M.") + (std::string(ext) == "ply"   ? "PLY"
                                          : std::string(ext) == "obj" ? "OBJ"
                                                                      : "OFF"));
        fs::copy_file(p, upper);
        expect_same_mesh(m, read_mesh(upper));
        const std::string bare = dir.file(std::string("mesh_") + ext + ".data");
        fs::copy_file(p, bare);
        const Mesh r = read_mesh(bare);
        EXPECT_EQ(r.faces(), m.faces()) << ext;
        EXPECT_EQ(r.positions(), m.positions()) << ext;
    }
    // Explicit format overrides the extension.
    fs::copy_file(dir.file("m.obj"), dir.file("obj_named.ply"));
    ReadMeshOptions ro;
    ro.format = MeshFormat::Obj;
    EXPECT_EQ(read_mesh(dir.file("obj_named.ply"), ro).num_faces(), m.num_faces());
    expect_io_error(dir.file("obj_named.ply"), "not a PLY file");
    // Writing with an explicit format to an odd name.
    WriteMeshOptions wo;
    wo.format = MeshFormat::Off;
    write_mesh(dir.file("out.mesh"), m, wo);
    EXPECT_EQ(read_raw(dir.file("out.mesh")).substr(0, 4), "OFF\n");
    // OFF sniffing after comments, COFF keyword.
    write_raw(dir.file("coff.txt"), "# c\n\nCOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(read_mesh(dir.file("coff.txt")).num_faces(), 1u);
}

TEST(MeshIoFormat, UnknownFormats) {
    TempDir dir;
    expect_bad(dir, "a.stl", "solid cube\nfacet normal 0 0 1\n", "unknown mesh format");
    expect_bad(dir, "b.xyz", std::string(1000, '\x01'), "unknown mesh format");
    EXPECT_THROW(write_mesh(dir.file("c.stl"), make_grid(1)), IoError);
    EXPECT_FALSE(fs::exists(dir.file("c.stl")));
    try {
        write_mesh(dir.file("c.stl"), make_grid(1));
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("unknown mesh format"), std::string::npos);
    }
}

// ---- Fuzzing -----------------------------------------------------------------------------------

namespace {

/// Reads @p count mutated copies of @p original; each must either read into a sane mesh or
/// throw IoError.
void fuzz(const std::string& original, const std::string& ext, int count, std::uint32_t seed) {
    TempDir dir;
    std::mt19937 rng(seed);
    const std::string p = dir.file("fuzz." + ext);
    int ok = 0, errors = 0;
    for (int iter = 0; iter < count; ++iter) {
        std::string s = original;
        const int kind = static_cast<int>(rng() % 6);
        const int edits = 1 + static_cast<int>(rng() % 8);
        for (int e = 0; e < edits && !s.empty(); ++e) {
            const std::size_t at = rng() % s.size();
            switch (kind) {
                case 0:
                    s[at] = static_cast<char>(rng() & 0xFFu);
                    break;  // random byte
                case 1:
                    s[at] = static_cast<char>(s[at] ^ (1u << (rng() % 8)));
                    break;  // bit flip
                case 2:
                    s.resize(at);
                    break;  // truncation
                case 3:
                    s.insert(at, 1 + rng() % 16, static_cast<char>(rng() & 0xFFu));
                    break;  // insertion
                case 4:
                    s.erase(at, 1 + rng() % 16);
                    break;  // deletion
                default: {  // interesting values
                    static const char* const tokens[] = {"-1",
                                                         "4294967295",
                                                         "nan",
                                                         "inf",
                                                         "1e308",
                                                         "\xff\xff\xff\xff",
                                                         "0",
                                                         "255",
                                                         "\n",
                                                         " ",
                                                         "end_header\n",
                                                         "element vertex 99999999\n",
                                                         "list",
                                                         "/"};
                    const std::string t = tokens[rng() % (sizeof tokens / sizeof tokens[0])];
                    s.replace(at, std::min<std::size_t>(t.size(), s.size() - at), t);
                }
            }
        }
        write_raw(p, s);
        try {
            const Mesh m = read_mesh(p);
            expect_sane(m);
            ++ok;
        } catch (const IoError& e) {
            ++errors;
            ASSERT_EQ(std::string(e.what()).rfind(p + ": ", 0), 0u) << e.what();
        } catch (const std::exception& e) {
            FAIL() << "iteration " << iter << ": unexpected exception " << e.what();
        }
    }
    EXPECT_EQ(ok + errors, count);
    EXPECT_GT(errors, 0);
}

}  // namespace

TEST(MeshIoFuzz, BinaryPly) {
    TempDir dir;
    const Mesh m = make_attributed_mesh(3);
    fuzz(binary_ply(m, PlyEncoding::BinaryLittleEndian, dir), "ply", 400, 1);
    fuzz(binary_ply(m, PlyEncoding::BinaryBigEndian, dir), "ply", 200, 2);
}

TEST(MeshIoFuzz, AsciiPly) {
    TempDir dir;
    const Mesh m = make_attributed_mesh(3);
    WriteMeshOptions wo;
    wo.ply_encoding = PlyEncoding::Ascii;
    write_mesh(dir.file("a.ply"), m, wo);
    fuzz(read_raw(dir.file("a.ply")), "ply", 400, 3);
    fuzz(kAsciiCube, "ply", 200, 4);
}

TEST(MeshIoFuzz, ObjOffAndGzip) {
    TempDir dir;
    const Mesh m = make_grid(3);
    write_mesh(dir.file("a.obj"), m);
    write_mesh(dir.file("a.off"), m);
    fuzz(read_raw(dir.file("a.obj")) + "f -1 -2 -3\nf 1/1/1 2//2 3/3\n", "obj", 300, 5);
    fuzz(read_raw(dir.file("a.off")), "off", 300, 6);
    fuzz("COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 128\n0 1 0 0 0 255 0\n4 0 1 2 1\n", "off",
         200, 7);
    write_mesh(dir.file("a.ply.gz"), m);
    fuzz(read_raw(dir.file("a.ply.gz")), "ply.gz", 300, 8);
    fuzz(gzip_stored(kAsciiCube), "gz", 200, 9);
}

// ---- Size and speed ----------------------------------------------------------------------------

namespace {

/// Writes and reads a (n+1)^2-vertex grid with a uchar colour in every format, printing times.
void large_round_trip(int n) {
    TempDir dir;
    Mesh m = make_grid(n);
    Attribute& c = m.add_attribute("color", 3, ScalarType::UInt8);
    for (std::size_t i = 0; i < c.data.size(); ++i) c.data[i] = static_cast<double>(i % 251);
    std::printf("  %u vertices, %u faces\n", m.num_vertices(), m.num_faces());
    for (const char* name : {"big.ply", "big_be.ply", "big_ascii.ply", "big.obj", "big.off"}) {
        WriteMeshOptions wo;
        if (std::string(name) == "big_ascii.ply") wo.ply_encoding = PlyEncoding::Ascii;
        if (std::string(name) == "big_be.ply") wo.ply_encoding = PlyEncoding::BinaryBigEndian;
        const std::string p = dir.file(name);
        const auto t0 = std::chrono::steady_clock::now();
        write_mesh(p, m, wo);
        const auto t1 = std::chrono::steady_clock::now();
        const Mesh r = read_mesh(p);
        const auto t2 = std::chrono::steady_clock::now();
        std::printf("  %-14s write %7.1f ms  read %7.1f ms  (%zu bytes)\n", name,
                    std::chrono::duration<double, std::milli>(t1 - t0).count(),
                    std::chrono::duration<double, std::milli>(t2 - t1).count(),
                    static_cast<std::size_t>(fs::file_size(p)));
        EXPECT_EQ(r.faces(), m.faces());
        EXPECT_EQ(r.positions(), m.positions());
        if (std::string(name).ends_with(".ply")) expect_same_mesh(m, r);
    }
}

}  // namespace

TEST(MeshIoLarge, HundredThousandVerticesAllFormats) {
    large_round_trip(316);
}

// Timing run: --gtest_also_run_disabled_tests --gtest_filter='MeshIoLarge.*' (use a Release build).
TEST(MeshIoLarge, DISABLED_MillionVerticesAllFormats) {
    large_round_trip(999);
}
