/// @file io_detail.hpp
/// @brief Internal helpers shared by the mesh readers and writers (mesh_io.cpp, io_ply.cpp,
/// io_obj_off.cpp) and the hierarchy file (hierarchy_io.cpp). Not installed, not part of
/// the public API.
#pragma once

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <molmra/callbacks.hpp>
#include <molmra/error.hpp>
#include <molmra/mesh.hpp>
#include <molmra/mesh_io.hpp>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace molmra::io_detail {

// ---- Files -------------------------------------------------------------------------------

/// A read-only private mapping of a whole regular, uncompressed file: readers parse it in
/// place instead of copying it into memory first. (A file truncated by another process
/// while mapped would fault; molmra's own writes replace files by rename, which does not.)
class MappedFile {
public:
    /// The mapping of @p path, or nullptr when the file is not a non-empty regular file,
    /// holds gzip data or cannot be mapped: the caller then reads it the ordinary way,
    /// which reports any error.
    static std::unique_ptr<MappedFile> open(const std::string& path);
    ~MappedFile();
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;
    std::string_view view() const { return {data_, size_}; }

private:
    MappedFile(const char* data, std::size_t size) : data_(data), size_(size) {}
    const char* data_;
    std::size_t size_;
};

// ---- Readers and writers (path is only used in messages) ------------------------------

Mesh read_ply(const std::string& path, std::string_view data, const Logger& log);
Mesh read_obj(const std::string& path, std::string_view data, const Logger& log);
Mesh read_off(const std::string& path, std::string_view data, const Logger& log);

/// True if @p s ends with @p suffix, ASCII letters compared case-insensitively (".gz").
bool ends_with_ci(std::string_view s, std::string_view suffix);

/// Receives a file's bytes in order, piece by piece.
using ByteSink = std::function<void(const char* data, std::size_t n)>;
/// The PLY, OBJ or OFF file of @p mesh, given to @p sink in pieces of a few MiB (no buffer
/// of the whole file).
void write_ply(const std::string& path, const Mesh& mesh, const WriteMeshOptions& options,
               const ByteSink& sink);
void write_obj(const std::string& path, const Mesh& mesh, const ByteSink& sink);
void write_off(const std::string& path, const Mesh& mesh, const ByteSink& sink);

/// Throws IoError (prefixed by @p path) unless @p mesh satisfies the array invariants a
/// writer relies on: attribute 0 is "position" of width 3, every attribute holds
/// num_vertices() * width values and every face index is below num_vertices().
void check_writable(const std::string& path, const Mesh& mesh);

/// One gzip stream at zlib compression @p level (1..9, or Z_DEFAULT_COMPRESSION = -1) of the
/// bytes given to write(), passed on compressed to @p out in pieces of at most 1 MiB;
/// finish() ends the stream. Throws IoError prefixed by @p path.
class GzipStream {
public:
    GzipStream(const std::string& path, ByteSink out, int level = -1);
    ~GzipStream();
    GzipStream(const GzipStream&) = delete;
    GzipStream& operator=(const GzipStream&) = delete;
    void write(const char* data, std::size_t n);
    void finish();

private:
    void run(const char* data, std::size_t n, bool last);
    std::string path_;
    ByteSink out_;
    struct State;
    std::unique_ptr<State> z_;
};

/// @p in as one gzip stream (GzipStream), any size.
std::string gzip_compress(const std::string& path, std::string_view in, int level = -1);

/// Writes the file @p path from @p produce, which gives its bytes to the sink it is handed, in
/// pieces; through gzip at @p gzip_level when the name ends in ".gz". The file appears whole
/// or not at all (AtomicFile): an exception leaves no file behind, and running out of memory
/// is an IoError naming the file.
void write_streamed(const std::string& path, const std::function<void(const ByteSink&)>& produce,
                    int gzip_level = -1);

// ---- Text scanning --------------------------------------------------------------------

/// ' ', '\t', '\n', '\v', '\f' or '\r'.
inline bool is_space(char c) {
    return c == ' ' || static_cast<unsigned>(static_cast<unsigned char>(c)) - 9u < 5u;
}

/// Removes and returns the first whitespace-separated token of @p s (empty at the end).
inline std::string_view next_token(std::string_view& s) {
    std::size_t i = 0;
    const std::size_t n = s.size();
    while (i < n && is_space(s[i])) ++i;
    const std::size_t b = i;
    while (i < n && !is_space(s[i])) ++i;
    const std::string_view tok = s.substr(b, i - b);
    s.remove_prefix(i);
    return tok;
}

/// Iterates over the lines of a buffer ('\n' separated; a trailing '\r' is removed).
struct LineCursor {
    std::string_view data;
    std::size_t pos = 0;
    std::size_t line = 0;  ///< 1-based number of the line last returned

    bool next(std::string_view& out) {
        if (pos >= data.size()) return false;
        const char* b = data.data() + pos;
        const std::size_t left = data.size() - pos;
        const void* nl = std::memchr(b, '\n', left);
        std::size_t len = nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - b) : left;
        pos += nl ? len + 1 : len;
        if (len > 0 && b[len - 1] == '\r') --len;
        out = std::string_view(b, len);
        ++line;
        return true;
    }
};

/// A printable, shortened copy of a token for error messages.
inline std::string quote(std::string_view s) {
    std::string r = "'";
    const std::size_t n = s.size() < 40 ? s.size() : 40;
    for (std::size_t i = 0; i < n; ++i) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        r += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
    }
    if (s.size() > n) r += "...";
    r += "'";
    return r;
}

/// @p s with the five characters that XML and HTML text and attribute values must not hold
/// raw (& < > " ') replaced by entities.
inline std::string escape_xml(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    for (const char c : s) {
        switch (c) {
            case '&':
                out += "&amp;";
                break;
            case '<':
                out += "&lt;";
                break;
            case '>':
                out += "&gt;";
                break;
            case '"':
                out += "&quot;";
                break;
            case '\'':
                out += "&#39;";
                break;
            default:
                out += c;
        }
    }
    return out;
}

// ---- Number parsing (locale independent, std::from_chars) -----------------------------

/// Outcome of parsing one number.
enum class NumStatus { Ok, Bad, Range };

namespace internal {
inline void strip_plus(const char*& b, const char* e) {
    if (e - b >= 2 && *b == '+' && b[1] != '-' && b[1] != '+') ++b;
}
}  // namespace internal

/// Parses the whole token as a double. Magnitudes beyond the double range give +-infinity
/// and tiny ones round to subnormals or zero, as strtod would; Range only for exponents
/// beyond what long double holds.
inline NumStatus parse_double(std::string_view tok, double& out) {
    const char* b = tok.data();
    const char* e = b + tok.size();
    internal::strip_plus(b, e);
    auto [p, ec] = std::from_chars(b, e, out);
    if (ec == std::errc() && p == e) return NumStatus::Ok;
    if (ec != std::errc::result_out_of_range || p != e) return NumStatus::Bad;
    long double ld = 0;
    auto [p2, ec2] = std::from_chars(b, e, ld);
    if (ec2 != std::errc() || p2 != e) return NumStatus::Range;
    constexpr long double dmax = std::numeric_limits<double>::max();
    if (ld > dmax)
        out = std::numeric_limits<double>::infinity();
    else if (ld < -dmax)
        out = -std::numeric_limits<double>::infinity();
    else
        out = static_cast<double>(ld);
    return NumStatus::Ok;
}

/// Parses the whole token as a float (then widened), with the same out-of-range rules.
inline NumStatus parse_float(std::string_view tok, double& out) {
    const char* b = tok.data();
    const char* e = b + tok.size();
    internal::strip_plus(b, e);
    float f = 0;
    auto [p, ec] = std::from_chars(b, e, f);
    if (ec == std::errc() && p == e) {
        out = static_cast<double>(f);
        return NumStatus::Ok;
    }
    if (ec != std::errc::result_out_of_range || p != e) return NumStatus::Bad;
    double d = 0;
    const NumStatus st = parse_double(tok, d);
    if (st != NumStatus::Ok) return st;
    constexpr double fmax = static_cast<double>(std::numeric_limits<float>::max());
    if (d > fmax)
        out = std::numeric_limits<double>::infinity();
    else if (d < -fmax)
        out = -std::numeric_limits<double>::infinity();
    else
        out = static_cast<double>(static_cast<float>(d));
    return NumStatus::Ok;
}

/// Parses the whole token as an integer; an integral decimal like "3.0" is accepted too.
inline NumStatus parse_int(std::string_view tok, long long& out) {
    const char* b = tok.data();
    const char* e = b + tok.size();
    internal::strip_plus(b, e);
    auto [p, ec] = std::from_chars(b, e, out);
    if (ec == std::errc() && p == e) return NumStatus::Ok;
    if (ec == std::errc::result_out_of_range) return NumStatus::Range;
    if (p == b && ec != std::errc()) return NumStatus::Bad;
    double d = 0;
    if (parse_double(tok, d) != NumStatus::Ok || !std::isfinite(d) || d != std::floor(d))
        return NumStatus::Bad;
    if (d < -9.2e18 || d > 9.2e18) return NumStatus::Range;
    out = static_cast<long long>(d);
    return NumStatus::Ok;
}

// ---- Number formatting ----------------------------------------------------------------

/// Writes text through a raw pointer into a reused buffer that goes to a sink when full:
/// callers reserve room for a record with room(), then write its pieces without further
/// checks. finish() passes on the rest.
class TextWriter {
public:
    /// Largest text a double, float or 64-bit integer can take.
    static constexpr std::size_t kMaxNumber = 32;

    /// Gives the text to @p sink in pieces of about 4 MiB, through one reused buffer.
    explicit TextWriter(const ByteSink& sink) : buf_(kPiece + 1024), sink_(sink) {
        p_ = buf_.data();
        end_ = buf_.data() + buf_.size();
    }
    /// Makes room for @p n more bytes.
    void room(std::size_t n) {
        if (static_cast<std::size_t>(end_ - p_) >= n) return;
        sink_(buf_.data(), static_cast<std::size_t>(p_ - buf_.data()));
        if (buf_.size() < n) buf_.resize(n);
        p_ = buf_.data();
        end_ = buf_.data() + buf_.size();
    }
    void put(char c) { *p_++ = c; }
    void put(std::string_view s) {
        std::memcpy(p_, s.data(), s.size());
        p_ += s.size();
    }
    /// Like printf("%.17g"): exact round trip of every double.
    void put_double(double v) {
        p_ = std::to_chars(p_, end_, v, std::chars_format::general, 17).ptr;
    }
    /// The shortest decimal form that reads back as the same float.
    void put_float(float v) { p_ = std::to_chars(p_, end_, v).ptr; }
    template <class Int>
    void put_int(Int v) {
        p_ = std::to_chars(p_, end_, v).ptr;
    }
    /// Gives the rest of the text to the sink.
    void finish() {
        const auto used = static_cast<std::size_t>(p_ - buf_.data());
        if (used) sink_(buf_.data(), used);
        p_ = buf_.data();
    }

private:
    static constexpr std::size_t kPiece = std::size_t{4} << 20;
    std::vector<char> buf_;
    const ByteSink& sink_;
    char* p_ = nullptr;
    char* end_ = nullptr;
};

}  // namespace molmra::io_detail
