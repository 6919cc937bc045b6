// Mesh file I/O entry points: whole-file reading with transparent gzip decompression,
// atomic writing, format detection and dispatch to the PLY / OBJ / OFF readers and writers.

#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "io_detail.hpp"

namespace molmra {

namespace {

/// Decompressed data larger than this is refused (a gzip bomb guard).
constexpr std::uint64_t kMaxDecompressed = std::uint64_t{16} << 30;
/// zlib counts in 32-bit unsigned ints: feed it at most this much at a time.
constexpr std::size_t kZlibChunk = std::size_t{1} << 30;

std::string errno_text(int e) { return std::error_code(e, std::generic_category()).message(); }

char ascii_lower(char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }

bool ends_with_ci(std::string_view s, std::string_view suffix) {
    if (s.size() < suffix.size()) return false;
    const std::string_view tail = s.substr(s.size() - suffix.size());
    for (std::size_t i = 0; i < suffix.size(); ++i)
        if (ascii_lower(tail[i]) != ascii_lower(suffix[i])) return false;
    return true;
}

MeshFormat format_from_extension(std::string_view path) {
    if (ends_with_ci(path, ".gz")) path.remove_suffix(3);
    if (ends_with_ci(path, ".ply")) return MeshFormat::Ply;
    if (ends_with_ci(path, ".obj")) return MeshFormat::Obj;
    if (ends_with_ci(path, ".off")) return MeshFormat::Off;
    return MeshFormat::Auto;
}

/// True if @p tok is an OFF header keyword: [ST][C][N][4][n]OFF.
bool is_off_keyword(std::string_view tok) {
    if (tok.size() < 3 || tok.substr(tok.size() - 3) != "OFF") return false;
    for (char c : tok.substr(0, tok.size() - 3))
        if (c != 'S' && c != 'T' && c != 'C' && c != 'N' && c != '4' && c != 'n') return false;
    return true;
}

MeshFormat sniff_format(std::string_view data) {
    if (data.starts_with("ply\n") || data.starts_with("ply\r\n")) return MeshFormat::Ply;
    // OFF: the first token after blank lines and '#' comments is the OFF keyword.
    {
        io_detail::LineCursor lc{data};
        std::string_view line;
        int looked = 0;
        while (looked < 1000 && lc.next(line)) {
            ++looked;
            std::string_view rest = line;
            const std::string_view tok = io_detail::next_token(rest);
            if (tok.empty() || tok[0] == '#') continue;
            if (is_off_keyword(tok)) return MeshFormat::Off;
            break;
        }
    }
    // OBJ: some line starts with "v " (after optional blanks).
    io_detail::LineCursor lc{data};
    std::string_view line;
    while (lc.next(line)) {
        std::size_t i = 0;
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
        if (i + 1 < line.size() && line[i] == 'v' && (line[i + 1] == ' ' || line[i + 1] == '\t')) return MeshFormat::Obj;
    }
    return MeshFormat::Auto;
}

class FileDescriptor {
public:
    explicit FileDescriptor(int fd) : fd_(fd) {}
    FileDescriptor(const FileDescriptor&) = delete;
    FileDescriptor& operator=(const FileDescriptor&) = delete;
    ~FileDescriptor() {
        if (fd_ >= 0) ::close(fd_);
    }
    int get() const { return fd_; }
    /// Closes now; returns the errno of a failed close, 0 on success.
    int close() {
        const int fd = fd_;
        fd_ = -1;
        return ::close(fd) == 0 ? 0 : errno;
    }

private:
    int fd_;
};

std::string gunzip(const std::string& path, const std::string& in) {
    z_stream zs{};
    if (inflateInit2(&zs, 15 + 16) != Z_OK) fail<IoError>(path, ": cannot initialize zlib");
    struct InflateEnd {
        z_stream* z;
        ~InflateEnd() { inflateEnd(z); }
    } guard{&zs};

    // The gzip trailer holds the size modulo 2^32: a hint only, never trusted for much.
    std::size_t initial = std::size_t{1} << 16;
    if (in.size() >= 18) {
        const auto* t = reinterpret_cast<const unsigned char*>(in.data() + in.size() - 4);
        const std::size_t isize = std::size_t{t[0]} | std::size_t{t[1]} << 8 | std::size_t{t[2]} << 16 | std::size_t{t[3]} << 24;
        initial = std::max(initial, std::min(isize + 1, in.size() * 16 + (std::size_t{1} << 20)));
    }
    std::string out(initial, '\0');
    std::size_t in_pos = 0, out_len = 0;
    for (;;) {
        if (out_len == out.size()) {
            if (out.size() > kMaxDecompressed)
                fail<IoError>(path, ": decompressed data exceeds ", kMaxDecompressed >> 30, " GiB");
            out.resize(static_cast<std::size_t>(std::min<std::uint64_t>(out.size() * std::uint64_t{2}, kMaxDecompressed + 1)));
        }
        const std::size_t in_avail = std::min(in.size() - in_pos, kZlibChunk);
        const std::size_t out_avail = std::min(out.size() - out_len, kZlibChunk);
        zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data() + in_pos));
        zs.avail_in = static_cast<uInt>(in_avail);
        zs.next_out = reinterpret_cast<Bytef*>(out.data() + out_len);
        zs.avail_out = static_cast<uInt>(out_avail);
        const int rc = inflate(&zs, Z_NO_FLUSH);
        in_pos += in_avail - zs.avail_in;
        out_len += out_avail - zs.avail_out;
        if (out_len > kMaxDecompressed) fail<IoError>(path, ": decompressed data exceeds ", kMaxDecompressed >> 30, " GiB");
        if (rc == Z_STREAM_END) {
            // Concatenated gzip members continue; anything else after a member is ignored
            // (as gzip and gzread do).
            if (in.size() - in_pos >= 2 && static_cast<unsigned char>(in[in_pos]) == 0x1f &&
                static_cast<unsigned char>(in[in_pos + 1]) == 0x8b) {
                if (inflateReset(&zs) != Z_OK) fail<IoError>(path, ": corrupt gzip data");
                continue;
            }
            break;
        }
        if (rc == Z_OK) continue;
        if (rc == Z_BUF_ERROR) {
            if (out_len == out.size()) continue;  // output full: grow and retry
            fail<IoError>(path, ": corrupt gzip data: unexpected end of compressed data");
        }
        if (rc == Z_MEM_ERROR) fail<IoError>(path, ": out of memory while decompressing");
        fail<IoError>(path, ": corrupt gzip data", zs.msg ? ": " : "", zs.msg ? zs.msg : "");
    }
    out.resize(out_len);
    out.shrink_to_fit();
    return out;
}

std::string gzip_compress(const std::string& path, const std::string& in) {
    z_stream zs{};
    if (deflateInit2(&zs, Z_DEFAULT_COMPRESSION, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)
        fail<IoError>(path, ": cannot initialize zlib");
    struct DeflateEnd {
        z_stream* z;
        ~DeflateEnd() { deflateEnd(z); }
    } guard{&zs};
    std::string out(in.size() / 3 + 1024, '\0');
    std::size_t in_pos = 0, out_len = 0;
    for (;;) {
        if (out_len == out.size()) out.resize(out.size() * 2);
        const std::size_t in_avail = std::min(in.size() - in_pos, kZlibChunk);
        const std::size_t out_avail = std::min(out.size() - out_len, kZlibChunk);
        zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data() + in_pos));
        zs.avail_in = static_cast<uInt>(in_avail);
        zs.next_out = reinterpret_cast<Bytef*>(out.data() + out_len);
        zs.avail_out = static_cast<uInt>(out_avail);
        const bool last = in_pos + in_avail == in.size();
        const int rc = deflate(&zs, last ? Z_FINISH : Z_NO_FLUSH);
        in_pos += in_avail - zs.avail_in;
        out_len += out_avail - zs.avail_out;
        if (rc == Z_STREAM_END) break;
        if (rc != Z_OK && rc != Z_BUF_ERROR) fail<IoError>(path, ": gzip compression failed");
    }
    out.resize(out_len);
    return out;
}

/// Permission bits for a new file: those of the file being replaced, else 0666 & ~umask.
mode_t new_file_mode(const std::string& path) {
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) return st.st_mode & 07777;
    mode_t mask = 022;
    if (std::FILE* f = std::fopen("/proc/self/status", "re")) {
        char line[256];
        while (std::fgets(line, sizeof line, f)) {
            unsigned m = 0;
            if (std::sscanf(line, "Umask: %o", &m) == 1) {
                mask = static_cast<mode_t>(m);
                break;
            }
        }
        std::fclose(f);
    }
    return static_cast<mode_t>(0666 & ~mask);
}

}  // namespace

std::string read_file_bytes(const std::string& path) {
    const int raw = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (raw < 0) fail<IoError>(path, ": cannot open: ", errno_text(errno));
    FileDescriptor fd(raw);
    struct stat st {};
    if (::fstat(fd.get(), &st) != 0) fail<IoError>(path, ": cannot stat: ", errno_text(errno));
    if (S_ISDIR(st.st_mode)) fail<IoError>(path, ": is a directory");

    std::string bytes;
    try {
        bytes.resize(S_ISREG(st.st_mode) && st.st_size > 0 ? static_cast<std::size_t>(st.st_size) + 1 : std::size_t{1} << 16);
        std::size_t len = 0;
        for (;;) {
            if (len == bytes.size()) bytes.resize(bytes.size() * 2);
            const ssize_t n = ::read(fd.get(), bytes.data() + len, std::min(bytes.size() - len, kZlibChunk));
            if (n < 0) {
                if (errno == EINTR) continue;
                fail<IoError>(path, ": read error: ", errno_text(errno));
            }
            if (n == 0) break;
            len += static_cast<std::size_t>(n);
        }
        bytes.resize(len);
    } catch (const std::bad_alloc&) {
        fail<IoError>(path, ": out of memory while reading");
    }
    if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f && static_cast<unsigned char>(bytes[1]) == 0x8b) {
        try {
            return gunzip(path, bytes);
        } catch (const std::bad_alloc&) {
            fail<IoError>(path, ": out of memory while decompressing");
        }
    }
    return bytes;
}

void write_file_atomic(const std::string& path, const std::string& bytes) {
    if (path.empty()) fail<IoError>("write: empty file name");
    std::vector<char> name(path.begin(), path.end());
    const std::string_view suffix = ".tmp.XXXXXX";
    name.insert(name.end(), suffix.begin(), suffix.end());
    name.push_back('\0');
    const mode_t mode = new_file_mode(path);
    const int raw = ::mkostemp(name.data(), O_CLOEXEC);
    if (raw < 0) fail<IoError>(path, ": cannot create temporary file ", name.data(), ": ", errno_text(errno));
    FileDescriptor fd(raw);
    struct RemoveTemp {
        const char* name;
        bool active = true;
        ~RemoveTemp() {
            if (active) ::unlink(name);
        }
    } temp{name.data()};

    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(fd.get(), bytes.data() + done, std::min(bytes.size() - done, kZlibChunk));
        if (n < 0) {
            if (errno == EINTR) continue;
            fail<IoError>(path, ": write error: ", errno_text(errno));
        }
        if (n == 0) fail<IoError>(path, ": write error: no progress");
        done += static_cast<std::size_t>(n);
    }
    if (::fchmod(fd.get(), mode) != 0) fail<IoError>(path, ": cannot set permissions: ", errno_text(errno));
    if (const int e = fd.close(); e != 0) fail<IoError>(path, ": write error: ", errno_text(e));
    if (::rename(name.data(), path.c_str()) != 0) fail<IoError>(path, ": cannot rename temporary file: ", errno_text(errno));
    temp.active = false;
}

Mesh read_mesh(const std::string& path, const ReadMeshOptions& options) {
    const std::string bytes = read_file_bytes(path);
    if (bytes.empty()) fail<IoError>(path, ": empty file");
    MeshFormat format = options.format;
    if (format == MeshFormat::Auto) format = format_from_extension(path);
    if (format == MeshFormat::Auto) format = sniff_format(bytes);
    try {
        switch (format) {
            case MeshFormat::Ply: return io_detail::read_ply(path, bytes, options.log);
            case MeshFormat::Obj: return io_detail::read_obj(path, bytes, options.log);
            case MeshFormat::Off: return io_detail::read_off(path, bytes, options.log);
            case MeshFormat::Auto: break;
        }
    } catch (const IoError&) {
        throw;
    } catch (const std::bad_alloc&) {
        fail<IoError>(path, ": out of memory while reading");
    } catch (const Error& e) {
        fail<IoError>(path, ": ", e.what());
    }
    fail<IoError>(path, ": unknown mesh format (expected PLY, OBJ or OFF)");
}

void write_mesh(const std::string& path, const Mesh& mesh, const WriteMeshOptions& options) {
    MeshFormat format = options.format;
    if (format == MeshFormat::Auto) format = format_from_extension(path);
    std::string bytes;
    try {
        switch (format) {
            case MeshFormat::Ply: bytes = io_detail::write_ply(path, mesh, options); break;
            case MeshFormat::Obj: bytes = io_detail::write_obj(path, mesh); break;
            case MeshFormat::Off: bytes = io_detail::write_off(path, mesh); break;
            case MeshFormat::Auto:
                fail<IoError>(path, ": unknown mesh format (use the extension .ply, .obj or .off, or set the format)");
        }
        if (ends_with_ci(path, ".gz")) bytes = gzip_compress(path, bytes);
    } catch (const std::bad_alloc&) {
        fail<IoError>(path, ": out of memory while writing");
    }
    write_file_atomic(path, bytes);
}

namespace io_detail {

void check_writable(const std::string& path, const Mesh& mesh) {
    const auto& attrs = mesh.attributes();
    if (attrs.empty() || attrs[0].name != "position" || attrs[0].width != 3)
        fail<IoError>(path, ": cannot write: attribute 0 is not 'position' of width 3");
    const std::size_t nv = mesh.num_vertices();
    for (const Attribute& a : attrs) {
        if (a.width < 1 || a.width > 64) fail<IoError>(path, ": cannot write: attribute '", a.name, "' has width ", a.width);
        if (a.data.size() != nv * static_cast<std::size_t>(a.width))
            fail<IoError>(path, ": cannot write: attribute '", a.name, "' holds ", a.data.size(), " values, expected ",
                          nv * static_cast<std::size_t>(a.width));
    }
    const auto& faces = mesh.faces();
    for (std::size_t f = 0; f < faces.size(); ++f)
        for (Index i : faces[f])
            if (i >= nv) fail<IoError>(path, ": cannot write: face ", f, " has vertex index ", i, " out of range (", nv, " vertices)");
}

}  // namespace io_detail

}  // namespace molmra
