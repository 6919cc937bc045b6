// Mesh file I/O entry points: whole-file reading with transparent gzip decompression,
// atomic writing, format detection and dispatch to the PLY / OBJ / OFF readers and writers.

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <new>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "io_detail.hpp"

namespace molmra {

using io_detail::ends_with_ci;

namespace {

/// Decompressed data larger than this is refused (a gzip bomb guard).
constexpr std::uint64_t kMaxDecompressed = std::uint64_t{16} << 30;
/// zlib counts in 32-bit unsigned ints: feed it at most this much at a time.
constexpr std::size_t kZlibChunk = std::size_t{1} << 30;

std::string errno_text(int e) {
    return std::error_code(e, std::generic_category()).message();
}

char ascii_lower(char c) {
    return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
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
        if (i + 1 < line.size() && line[i] == 'v' && (line[i + 1] == ' ' || line[i + 1] == '\t'))
            return MeshFormat::Obj;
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

/// A growable byte buffer that does not zero its storage (reading a large file into a
/// zero-filled std::string touches every page twice).
class ByteBuffer {
public:
    char* data() { return p_.get(); }
    std::size_t size() const { return size_; }
    std::size_t capacity() const { return cap_; }
    /// Grows the storage to at least @p n bytes, keeping the first size() bytes.
    void reserve(std::size_t n) {
        if (n <= cap_) return;
        std::unique_ptr<char[]> q(new char[n]);
        if (size_ > 0) std::memcpy(q.get(), p_.get(), size_);
        p_ = std::move(q);
        cap_ = n;
    }
    void set_size(std::size_t n) { size_ = n; }
    std::string_view view() const { return {p_.get(), size_}; }

private:
    std::unique_ptr<char[]> p_;
    std::size_t size_ = 0, cap_ = 0;
};

/// The same interface over a std::string (for read_file_bytes).
class StringBuffer {
public:
    char* data() { return s_.data(); }
    std::size_t size() const { return size_; }
    std::size_t capacity() const { return s_.size(); }
    void reserve(std::size_t n) {
        if (n > s_.size()) s_.resize(n);
    }
    void set_size(std::size_t n) { size_ = n; }
    std::string_view view() const { return {s_.data(), size_}; }
    std::string take() {
        s_.resize(size_);
        return std::move(s_);
    }

private:
    std::string s_;
    std::size_t size_ = 0;
};

bool is_gzip(std::string_view d) {
    return d.size() >= 2 && static_cast<unsigned char>(d[0]) == 0x1f &&
           static_cast<unsigned char>(d[1]) == 0x8b;
}

template <class Buffer>
void gunzip(const std::string& path, std::string_view in, Buffer& out) {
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
        const std::size_t isize = std::size_t{t[0]} | std::size_t{t[1]} << 8 |
                                  std::size_t{t[2]} << 16 | std::size_t{t[3]} << 24;
        initial = std::max(initial, std::min(isize + 1, in.size() * 16 + (std::size_t{1} << 20)));
    }
    out.set_size(0);
    out.reserve(initial);
    std::size_t in_pos = 0, out_len = 0;
    for (;;) {
        if (out_len == out.capacity()) {
            if (out_len > kMaxDecompressed)
                fail<IoError>(path, ": decompressed data exceeds ", kMaxDecompressed >> 30, " GiB");
            out.set_size(out_len);
            out.reserve(static_cast<std::size_t>(
                std::min<std::uint64_t>(out_len * std::uint64_t{2}, kMaxDecompressed + 1)));
        }
        const std::size_t in_avail = std::min(in.size() - in_pos, kZlibChunk);
        const std::size_t out_avail = std::min(out.capacity() - out_len, kZlibChunk);
        zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data() + in_pos));
        zs.avail_in = static_cast<uInt>(in_avail);
        zs.next_out = reinterpret_cast<Bytef*>(out.data() + out_len);
        zs.avail_out = static_cast<uInt>(out_avail);
        const int rc = inflate(&zs, Z_NO_FLUSH);
        in_pos += in_avail - zs.avail_in;
        out_len += out_avail - zs.avail_out;
        if (out_len > kMaxDecompressed)
            fail<IoError>(path, ": decompressed data exceeds ", kMaxDecompressed >> 30, " GiB");
        if (rc == Z_STREAM_END) {
            // Concatenated gzip members continue; anything else after a member is ignored
            // (as gzip and gzread do).
            if (is_gzip(in.substr(in_pos))) {
                if (inflateReset(&zs) != Z_OK) fail<IoError>(path, ": corrupt gzip data");
                continue;
            }
            break;
        }
        if (rc == Z_OK) continue;
        if (rc == Z_BUF_ERROR) {
            if (out_len == out.capacity()) continue;  // output full: grow and retry
            fail<IoError>(path, ": corrupt gzip data: unexpected end of compressed data");
        }
        if (rc == Z_MEM_ERROR) fail<IoError>(path, ": out of memory while decompressing");
        fail<IoError>(path, ": corrupt gzip data", zs.msg ? ": " : "", zs.msg ? zs.msg : "");
    }
    out.set_size(out_len);
}

/// Reads the whole file into @p buf (not decompressed).
template <class Buffer>
void read_raw(const std::string& path, Buffer& buf) {
    const int raw = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (raw < 0) fail<IoError>(path, ": cannot open: ", errno_text(errno));
    FileDescriptor fd(raw);
    struct stat st {};
    if (::fstat(fd.get(), &st) != 0) fail<IoError>(path, ": cannot stat: ", errno_text(errno));
    if (S_ISDIR(st.st_mode)) fail<IoError>(path, ": is a directory");
    // One byte more than the size so that the final read sees the end without growing.
    buf.set_size(0);
    buf.reserve(S_ISREG(st.st_mode) && st.st_size > 0 ? static_cast<std::size_t>(st.st_size) + 1
                                                      : std::size_t{1} << 16);
    std::size_t len = 0;
    for (;;) {
        if (len == buf.capacity()) {
            buf.set_size(len);
            buf.reserve(len * 2);
        }
        const ssize_t n =
            ::read(fd.get(), buf.data() + len, std::min(buf.capacity() - len, kZlibChunk));
        if (n < 0) {
            if (errno == EINTR) continue;
            fail<IoError>(path, ": read error: ", errno_text(errno));
        }
        if (n == 0) break;
        len += static_cast<std::size_t>(n);
    }
    buf.set_size(len);
}

}  // namespace

std::unique_ptr<io_detail::MappedFile> io_detail::MappedFile::open(const std::string& path) {
    const int raw = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (raw < 0) return nullptr;
    FileDescriptor fd(raw);
    struct stat st {};
    if (::fstat(fd.get(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_size <= 0) return nullptr;
    const auto size = static_cast<std::size_t>(st.st_size);
    void* p = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd.get(), 0);
    if (p == MAP_FAILED) return nullptr;
    std::unique_ptr<MappedFile> m(new MappedFile(static_cast<const char*>(p), size));
    if (is_gzip(m->view())) return nullptr;
    return m;
}

io_detail::MappedFile::~MappedFile() {
    ::munmap(const_cast<char*>(data_), size_);
}

namespace {

/// Reads and, if it is gzip data, decompresses a whole file.
template <class Buffer>
Buffer load_file(const std::string& path) {
    try {
        Buffer raw;
        read_raw(path, raw);
        if (!is_gzip(raw.view())) return raw;
        Buffer out;
        gunzip(path, raw.view(), out);
        return out;
    } catch (const std::bad_alloc&) {
        fail<IoError>(path, ": out of memory while reading");
    }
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
    return load_file<StringBuffer>(path).take();
}

namespace {
// Writes all @p n bytes at file offset @p offset (pwrite: the file position is not used),
// retrying short writes and EINTR.
void write_all(const std::string& path, int fd, const char* data, std::size_t n,
               std::uint64_t offset) {
    std::size_t done = 0;
    while (done < n) {
        const ssize_t w = ::pwrite(fd, data + done, std::min(n - done, kZlibChunk),
                                   static_cast<off_t>(offset + done));
        if (w < 0) {
            if (errno == EINTR) continue;
            fail<IoError>(path, ": write error: ", errno_text(errno));
        }
        if (w == 0) fail<IoError>(path, ": write error: no progress");
        done += static_cast<std::size_t>(w);
    }
}
}  // namespace

namespace {
// The temporary files of the writes in progress, for remove_unfinished_files() (lock-free
// atomics: readable from a signal handler).
constexpr int kUnfinishedSlots = 64;
std::atomic<const char*> g_unfinished[kUnfinishedSlots];
int note_unfinished(const char* temp) {
    for (int s = 0; s < kUnfinishedSlots; ++s) {
        const char* none = nullptr;
        if (g_unfinished[s].compare_exchange_strong(none, temp)) return s;
    }
    return -1;  // more writes at once than slots: this one is not removed on a signal
}
void forget_unfinished(int& slot) {
    if (slot >= 0) g_unfinished[slot].store(nullptr);
    slot = -1;
}
}  // namespace

void remove_unfinished_files() noexcept {
    static_assert(std::atomic<const char*>::is_always_lock_free);
    for (std::atomic<const char*>& slot : g_unfinished)
        if (const char* temp = slot.load()) ::unlink(temp);
}

AtomicFile::AtomicFile(const std::string& path) : path_(path) {
    if (path.empty()) fail<IoError>("write: empty file name");
    std::vector<char> name(path.begin(), path.end());
    const std::string_view suffix = ".tmp.XXXXXX";
    name.insert(name.end(), suffix.begin(), suffix.end());
    name.push_back('\0');
    fd_ = ::mkostemp(name.data(), O_CLOEXEC);
    if (fd_ < 0)
        fail<IoError>(path, ": cannot create temporary file ", name.data(), ": ",
                      errno_text(errno));
    temp_ = name.data();
    slot_ = note_unfinished(temp_.c_str());
}

AtomicFile::~AtomicFile() {
    forget_unfinished(slot_);
    if (fd_ >= 0) ::close(fd_);
    if (!temp_.empty()) ::unlink(temp_.c_str());
}

void AtomicFile::append(const char* data, std::size_t n) {
    if (fd_ < 0) fail<IoError>(path_, ": write after commit");
    write_all(path_, fd_, data, n, size_);
    size_ += n;
}

void AtomicFile::write_at(std::uint64_t offset, const char* data, std::size_t n) {
    if (fd_ < 0) fail<IoError>(path_, ": write after commit");
    if (offset > size_ || n > size_ - offset)
        fail<IoError>(path_, ": internal error: write_at beyond the written bytes");
    write_all(path_, fd_, data, n, offset);
}

void AtomicFile::commit() {
    if (fd_ < 0) fail<IoError>(path_, ": commit twice");
    if (::fchmod(fd_, new_file_mode(path_)) != 0)
        fail<IoError>(path_, ": cannot set permissions: ", errno_text(errno));
    const int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0) fail<IoError>(path_, ": write error: ", errno_text(errno));
    if (::rename(temp_.c_str(), path_.c_str()) != 0)
        fail<IoError>(path_, ": cannot rename temporary file: ", errno_text(errno));
    forget_unfinished(slot_);
    temp_.clear();
}

void write_file_atomic(const std::string& path, std::string_view bytes) {
    AtomicFile file(path);
    file.append(bytes.data(), bytes.size());
    file.commit();
}

Mesh read_mesh(const std::string& path, const ReadMeshOptions& options) {
    // Uncompressed files are parsed in place from a mapping; others are read (and
    // decompressed) into memory.
    const std::unique_ptr<io_detail::MappedFile> mapped = io_detail::MappedFile::open(path);
    ByteBuffer buffer;
    if (!mapped) buffer = load_file<ByteBuffer>(path);
    const std::string_view bytes = mapped ? mapped->view() : buffer.view();
    if (bytes.empty()) fail<IoError>(path, ": empty file");
    MeshFormat format = options.format;
    if (format == MeshFormat::Auto) format = format_from_extension(path);
    // A UTF-8 byte order mark (some Windows tools write one) is skipped in text formats.
    const std::string_view text = bytes.starts_with("\xEF\xBB\xBF") ? bytes.substr(3) : bytes;
    if (format == MeshFormat::Auto) format = sniff_format(text);
    try {
        switch (format) {
            case MeshFormat::Ply:
                return io_detail::read_ply(path, bytes, options.log);
            case MeshFormat::Obj:
                return io_detail::read_obj(path, text, options.log);
            case MeshFormat::Off:
                return io_detail::read_off(path, text, options.log);
            case MeshFormat::Auto:
                break;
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
    if (format == MeshFormat::Auto)
        fail<IoError>(path,
                      ": unknown mesh format (use the extension .ply, .obj or .off, or set the "
                      "format)");
    // No copy of the whole file in memory.
    io_detail::write_streamed(path, [&](const io_detail::ByteSink& sink) {
        if (format == MeshFormat::Ply)
            io_detail::write_ply(path, mesh, options, sink);
        else if (format == MeshFormat::Obj)
            io_detail::write_obj(path, mesh, sink);
        else
            io_detail::write_off(path, mesh, sink);
    });
}

namespace io_detail {

bool ends_with_ci(std::string_view s, std::string_view suffix) {
    if (s.size() < suffix.size()) return false;
    const std::string_view tail = s.substr(s.size() - suffix.size());
    for (std::size_t i = 0; i < suffix.size(); ++i)
        if (ascii_lower(tail[i]) != ascii_lower(suffix[i])) return false;
    return true;
}

struct GzipStream::State {
    z_stream zs{};
    std::vector<char> out = std::vector<char>(std::size_t{1} << 20);
};

GzipStream::GzipStream(const std::string& path, ByteSink out, int level)
    : path_(path), out_(std::move(out)), z_(std::make_unique<State>()) {
    if (deflateInit2(&z_->zs, level, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
        z_.reset();
        fail<IoError>(path, ": cannot initialize zlib");
    }
}

GzipStream::~GzipStream() {
    if (z_) deflateEnd(&z_->zs);
}

void GzipStream::write(const char* data, std::size_t n) {
    run(data, n, false);
}

void GzipStream::finish() {
    run(nullptr, 0, true);
}

// Feeds @p n bytes (in chunks that zlib's counters hold) and passes on every full output
// buffer; with @p last, until the end of the stream.
void GzipStream::run(const char* data, std::size_t n, bool last) {
    z_stream& zs = z_->zs;
    std::size_t pos = 0;
    for (;;) {
        const std::size_t in_avail = std::min(n - pos, kZlibChunk);
        zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data + pos));
        zs.avail_in = static_cast<uInt>(in_avail);
        const bool final = last && pos + in_avail == n;
        int rc;
        do {
            zs.next_out = reinterpret_cast<Bytef*>(z_->out.data());
            zs.avail_out = static_cast<uInt>(z_->out.size());
            rc = deflate(&zs, final ? Z_FINISH : Z_NO_FLUSH);
            if (rc != Z_OK && rc != Z_BUF_ERROR && rc != Z_STREAM_END)
                fail<IoError>(path_, ": gzip compression failed");
            const std::size_t have = z_->out.size() - zs.avail_out;
            if (have) out_(z_->out.data(), have);
        } while (zs.avail_out == 0 || (final && rc != Z_STREAM_END));
        pos += in_avail - zs.avail_in;
        if (pos == n) return;
    }
}

void write_streamed(const std::string& path, const std::function<void(const ByteSink&)>& produce,
                    int gzip_level) {
    try {
        AtomicFile file(path);
        const ByteSink to_file = [&file](const char* data, std::size_t n) { file.append(data, n); };
        if (ends_with_ci(path, ".gz")) {
            GzipStream gz(path, to_file, gzip_level);
            produce([&gz](const char* data, std::size_t n) { gz.write(data, n); });
            gz.finish();
        } else {
            produce(to_file);
        }
        file.commit();
    } catch (const std::bad_alloc&) {
        fail<IoError>(path, ": out of memory while writing");
    }
}

std::string gzip_compress(const std::string& path, std::string_view in, int level) {
    std::string out;
    GzipStream gz(
        path, [&out](const char* data, std::size_t n) { out.append(data, n); }, level);
    gz.write(in.data(), in.size());
    gz.finish();
    return out;
}

void check_writable(const std::string& path, const Mesh& mesh) {
    const auto& attrs = mesh.attributes();
    if (attrs.empty() || attrs[0].name != "position" || attrs[0].width != 3)
        fail<IoError>(path, ": cannot write: attribute 0 is not 'position' of width 3");
    const std::size_t nv = mesh.num_vertices();
    for (const Attribute& a : attrs) {
        if (a.width < 1 || a.width > 64)
            fail<IoError>(path, ": cannot write: attribute '", a.name, "' has width ", a.width);
        if (a.data.size() != nv * static_cast<std::size_t>(a.width))
            fail<IoError>(path, ": cannot write: attribute '", a.name, "' holds ", a.data.size(),
                          " values, expected ", nv * static_cast<std::size_t>(a.width));
    }
    const auto& faces = mesh.faces();
    for (std::size_t f = 0; f < faces.size(); ++f)
        for (Index i : faces[f])
            if (i >= nv)
                fail<IoError>(path, ": cannot write: face ", f, " has vertex index ", i,
                              " out of range (", nv, " vertices)");
}

}  // namespace io_detail

}  // namespace molmra
