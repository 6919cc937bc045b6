// Volumetric maps: the VolumeMap grid, trilinear interpolation, sampling at mesh vertices,
// OpenDX reading and writing, and CCP4/MRC reading (header through gemmi's ccp4.hpp).
//
// As in the mesh readers, every count from a file is checked against the bytes that remain
// before anything is allocated from it, and every error names the file and the line (DX) or
// byte offset (CCP4/MRC).

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <gemmi/ccp4.hpp>
#include <limits>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/volume_map.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "io_detail.hpp"
#include "threads.hpp"

namespace molmra {

namespace {

using io_detail::NumStatus;
using io_detail::quote;

/// Largest grid accepted from any source: 2^40 points (8 TiB of doubles); a file is further
/// limited by its size.
constexpr std::size_t kMaxPoints = std::size_t{1} << 40;

bool is_finite(const Vec3& v) {
    return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

std::string where(const VolumeMap& m) {
    return m.source.empty() ? std::string("volume map") : m.source;
}

/// Maps points to continuous grid coordinates: g = A^-1 (p - origin), A = [axes].
struct Locator {
    Eigen::Matrix3d inverse;
    Vec3 origin;
    Vec3 upper;  // n - 1 per axis

    explicit Locator(const VolumeMap& m) : origin(m.origin) {
        Eigen::Matrix3d a;
        a.col(0) = m.axes[0];
        a.col(1) = m.axes[1];
        a.col(2) = m.axes[2];
        if (m.axis_aligned())
            inverse = Eigen::Vector3d(1.0 / a(0, 0), 1.0 / a(1, 1), 1.0 / a(2, 2)).asDiagonal();
        else
            inverse = a.inverse();
        upper = Vec3(static_cast<double>(m.nx - 1), static_cast<double>(m.ny - 1),
                     static_cast<double>(m.nz - 1));
    }
    Vec3 coords(const Vec3& p) const { return inverse * (p - origin); }
    bool inside(const Vec3& g, double tol) const {
        for (int d = 0; d < 3; ++d)
            if (!(g[d] >= -tol && g[d] <= upper[d] + tol)) return false;
        return true;
    }
};

/// Trilinear interpolation at grid coordinates @p g, clamped to the box first.
double trilinear(const VolumeMap& m, const Vec3& upper, Vec3 g) {
    std::size_t i0[3];
    double t[3];
    const std::size_t n[3] = {m.nx, m.ny, m.nz};
    for (int d = 0; d < 3; ++d) {
        const double f = std::clamp(g[d], 0.0, upper[d]);  // NaN stays NaN
        if (!(f >= 0.0)) return std::numeric_limits<double>::quiet_NaN();
        std::size_t i = static_cast<std::size_t>(f);
        if (i > n[d] - 2) i = n[d] - 2;
        i0[d] = i;
        t[d] = f - static_cast<double>(i);
    }
    const std::size_t sy = m.nz, sx = m.ny * m.nz;
    const double* v = m.values.data() + (i0[0] * m.ny + i0[1]) * m.nz + i0[2];
    const double c00 = v[0] + t[2] * (v[1] - v[0]);
    const double c01 = v[sy] + t[2] * (v[sy + 1] - v[sy]);
    const double c10 = v[sx] + t[2] * (v[sx + 1] - v[sx]);
    const double c11 = v[sx + sy] + t[2] * (v[sx + sy + 1] - v[sx + sy]);
    const double c0 = c00 + t[1] * (c01 - c00);
    const double c1 = c10 + t[1] * (c11 - c10);
    return c0 + t[0] * (c1 - c0);
}

char lower(char c) {
    return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
}

bool ends_with_ci(std::string_view s, std::string_view suffix) {
    if (s.size() < suffix.size()) return false;
    for (std::size_t i = 0; i < suffix.size(); ++i)
        if (lower(s[s.size() - suffix.size() + i]) != suffix[i]) return false;
    return true;
}

bool iequals(std::string_view a, std::string_view b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i)
        if (lower(a[i]) != lower(b[i])) return false;
    return true;
}

/// Multiplies counts, refusing products above kMaxPoints.
bool checked_product(const std::size_t n[3], std::size_t& out) {
    std::size_t p = 1;
    for (int d = 0; d < 3; ++d) {
        if (n[d] == 0 || p > kMaxPoints / n[d]) return false;
        p *= n[d];
    }
    out = p;
    return true;
}

/// What is wrong with a grid's counts, values and geometry (see VolumeMap::check()), or "".
std::string grid_problem(const VolumeMap& m) {
    using detail::concat;
    if (m.nx < 2 || m.ny < 2 || m.nz < 2)
        return concat("grid counts ", m.nx, " x ", m.ny, " x ", m.nz,
                      ": every axis needs at least 2 points");
    const std::size_t n[3] = {m.nx, m.ny, m.nz};
    std::size_t total = 0;
    if (!checked_product(n, total))
        return concat("absurd grid counts ", m.nx, " x ", m.ny, " x ", m.nz);
    if (m.values.size() != total)
        return concat(m.values.size(), " values for ", m.nx, " x ", m.ny, " x ", m.nz, " = ", total,
                      " grid points");
    if (!is_finite(m.origin)) return "origin is not finite";
    for (int d = 0; d < 3; ++d) {
        if (!is_finite(m.axes[d])) return concat("delta ", d + 1, " is not finite");
        if (!(m.axes[d].norm() > 0.0))
            return concat("delta ", d + 1, " is zero (non-positive spacing)");
    }
    if (m.axis_aligned()) {
        for (int d = 0; d < 3; ++d)
            if (!(m.axes[d][d] > 0.0))
                return concat("non-positive grid spacing ", m.axes[d][d], " along ", "xyz"[d]);
        return {};
    }
    const double det = m.axes[0].dot(m.axes[1].cross(m.axes[2]));
    const double scale = m.axes[0].norm() * m.axes[1].norm() * m.axes[2].norm();
    if (!(std::abs(det) > 1e-9 * scale)) return "the three delta vectors are linearly dependent";
    if (det < 0.0)
        return "the delta vectors form a left-handed frame (non-positive orientation); only "
               "right-handed grids are supported";
    return {};
}

// ---- OpenDX -------------------------------------------------------------------------

/// Tokens of a DX file: whitespace separated, `"..."` quoted strings as one token, `#`
/// comments to the end of the line. Tracks the line number.
class DxLexer {
public:
    DxLexer(const std::string& path, std::string_view data) : path_(path), d_(data) {}

    /// The next token (quotes removed); false at the end of the data.
    bool next(std::string_view& tok, bool* quoted = nullptr) {
        skip_space();
        if (p_ >= d_.size()) return false;
        tok_line_ = line_;
        if (d_[p_] == '"') {
            const std::size_t b = ++p_;
            while (p_ < d_.size() && d_[p_] != '"' && d_[p_] != '\n') ++p_;
            if (p_ >= d_.size() || d_[p_] != '"') error("unterminated quoted string");
            tok = d_.substr(b, p_ - b);
            ++p_;
            if (quoted) *quoted = true;
            return true;
        }
        const std::size_t b = p_;
        while (p_ < d_.size() && !io_detail::is_space(d_[p_]) && d_[p_] != '#') ++p_;
        tok = d_.substr(b, p_ - b);
        if (quoted) *quoted = false;
        return true;
    }
    /// The next token; an error mentioning @p what at the end of the data.
    std::string_view expect(const char* what) {
        std::string_view t;
        if (!next(t)) {
            tok_line_ = line_;
            error(detail::concat("unexpected end of file, expected ", what));
        }
        return t;
    }
    void expect_word(std::string_view word) {
        const std::string_view t = expect(std::string(word).c_str());
        if (!iequals(t, word)) error(detail::concat("expected '", word, "', found ", quote(t)));
    }
    /// Skips the rest of the current line (after the last token) and returns it.
    std::string_view rest_of_line() {
        const std::size_t b = p_;
        while (p_ < d_.size() && d_[p_] != '\n') ++p_;
        return d_.substr(b, p_ - b);
    }
    double number(const char* what) {
        const std::string_view t = expect(what);
        double v = 0;
        if (io_detail::parse_double(t, v) != NumStatus::Ok)
            error(detail::concat("bad ", what, " ", quote(t)));
        if (!std::isfinite(v)) error(detail::concat(what, " is not finite: ", quote(t)));
        return v;
    }
    std::size_t count(const char* what) {
        const std::string_view t = expect(what);
        long long v = 0;
        const NumStatus st = io_detail::parse_int(t, v);
        if (st == NumStatus::Bad) error(detail::concat("bad ", what, " ", quote(t)));
        if (st == NumStatus::Range || v > static_cast<long long>(kMaxPoints))
            error(detail::concat("absurd ", what, " ", quote(t)));
        if (v < 2) error(detail::concat(what, " ", v, ": every axis needs at least 2 grid points"));
        return static_cast<std::size_t>(v);
    }
    std::size_t remaining() const { return d_.size() - std::min(p_, d_.size()); }
    std::size_t line() const { return tok_line_; }
    const std::string& unit_hint() const { return unit_hint_; }

    [[noreturn]] void error(const std::string& message) const {
        fail<IoError>(path_, ":", tok_line_, ": ", message);
    }

private:
    void skip_space() {
        while (p_ < d_.size()) {
            const char c = d_[p_];
            if (c == '\n') {
                ++line_;
                ++p_;
            } else if (io_detail::is_space(c)) {
                ++p_;
            } else if (c == '#') {
                const std::size_t b = p_;
                while (p_ < d_.size() && d_[p_] != '\n') ++p_;
                note_comment(d_.substr(b, p_ - b));
            } else {
                break;
            }
        }
    }
    void note_comment(std::string_view c) {
        if (!unit_hint_.empty()) return;
        const std::size_t u = c.find("unit:");
        if (u != std::string_view::npos) {
            std::string_view rest = c.substr(u + 5);
            const std::string_view tok = io_detail::next_token(rest);
            if (!tok.empty()) unit_hint_ = std::string(tok);
        } else if (c.find("(kT/e)") != std::string_view::npos) {
            unit_hint_ = "kT/e";
        }
    }

    const std::string& path_;
    std::string_view d_;
    std::size_t p_ = 0;
    std::size_t line_ = 1;
    std::size_t tok_line_ = 1;
    std::string unit_hint_;
};

VolumeMap read_dx(const std::string& path, std::string_view data, const ReadMapOptions& options) {
    DxLexer lx(path, data);
    VolumeMap m;
    m.source = path;
    bool have_positions = false, have_origin = false, have_connections = false;
    std::size_t positions_line = 0;
    std::size_t counts[3] = {0, 0, 0}, conn[3] = {0, 0, 0};
    int ndelta = 0;
    std::string_view tok;
    bool data_read = false;
    while (lx.next(tok)) {
        if (data_read) {
            double v = 0;
            if (io_detail::parse_double(tok, v) == NumStatus::Ok)
                lx.error(detail::concat("more values than the ", m.values.size(),
                                        " items declared (item count mismatch)"));
            if (iequals(tok, "attribute") || iequals(tok, "component")) {
                lx.rest_of_line();
            } else if (iequals(tok, "object")) {
                if (lx.rest_of_line().find("follows") != std::string_view::npos)
                    lx.error("a second data array: only one array per file is supported");
            } else if (iequals(tok, "end")) {
                break;
            } else {
                lx.error(detail::concat("unexpected ", quote(tok), " after the data"));
            }
            continue;
        }
        if (iequals(tok, "attribute") || iequals(tok, "component")) {
            lx.rest_of_line();
        } else if (iequals(tok, "origin")) {
            if (!have_positions) lx.error("'origin' before 'object ... class gridpositions'");
            if (have_origin) lx.error("second 'origin' line");
            for (int d = 0; d < 3; ++d) m.origin[d] = lx.number("origin coordinate");
            have_origin = true;
        } else if (iequals(tok, "delta")) {
            if (!have_positions) lx.error("'delta' before 'object ... class gridpositions'");
            if (ndelta == 3) lx.error("more than 3 'delta' lines");
            for (int d = 0; d < 3; ++d) m.axes[ndelta][d] = lx.number("delta component");
            ++ndelta;
        } else if (iequals(tok, "end")) {
            lx.error("'end' before the data array");
        } else if (iequals(tok, "object")) {
            lx.expect("object id");
            lx.expect_word("class");
            const std::string_view cls = lx.expect("class name");
            if (iequals(cls, "gridpositions")) {
                if (have_positions) lx.error("second gridpositions object");
                lx.expect_word("counts");
                for (std::size_t& c : counts) c = lx.count("grid count");
                have_positions = true;
                positions_line = lx.line();
            } else if (iequals(cls, "gridconnections")) {
                lx.expect_word("counts");
                for (std::size_t& c : conn) c = lx.count("connection count");
                have_connections = true;
            } else if (iequals(cls, "array")) {
                std::size_t items = 0;
                bool have_items = false;
                long long rank = 0, shape = 1;
                for (;;) {
                    const std::string_view key = lx.expect("'data follows'");
                    if (iequals(key, "type")) {
                        const std::string_view t = lx.expect("array type");
                        static constexpr std::string_view ok[] = {
                            "double", "float", "int", "short", "byte", "signed", "unsigned"};
                        bool known = false;
                        for (const std::string_view k : ok) known = known || iequals(t, k);
                        if (!known) lx.error(detail::concat("unsupported array type ", quote(t)));
                        if (iequals(t, "signed") || iequals(t, "unsigned")) lx.expect("type");
                    } else if (iequals(key, "rank")) {
                        const std::string_view t = lx.expect("rank");
                        if (io_detail::parse_int(t, rank) != NumStatus::Ok)
                            lx.error(detail::concat("bad rank ", quote(t)));
                    } else if (iequals(key, "shape")) {
                        const std::string_view t = lx.expect("shape");
                        if (io_detail::parse_int(t, shape) != NumStatus::Ok)
                            lx.error(detail::concat("bad shape ", quote(t)));
                    } else if (iequals(key, "items")) {
                        const std::string_view t = lx.expect("item count");
                        long long v = 0;
                        const NumStatus st = io_detail::parse_int(t, v);
                        if (st == NumStatus::Bad || v < 0)
                            lx.error(detail::concat("bad item count ", quote(t)));
                        if (st == NumStatus::Range || v > static_cast<long long>(kMaxPoints))
                            lx.error(detail::concat("absurd item count ", quote(t)));
                        items = static_cast<std::size_t>(v);
                        have_items = true;
                    } else if (iequals(key, "ascii") || iequals(key, "text")) {
                        // the default
                    } else if (iequals(key, "binary") || iequals(key, "msb") ||
                               iequals(key, "lsb") || iequals(key, "ieee")) {
                        lx.error("binary DX data is not supported (only ASCII 'data follows')");
                    } else if (iequals(key, "data")) {
                        const std::string_view f = lx.expect("'follows'");
                        if (!iequals(f, "follows"))
                            lx.error(detail::concat("external DX data ('data ", quote(f),
                                                    "') is not supported, only 'data follows'"));
                        break;
                    } else {
                        lx.error(detail::concat("unexpected ", quote(key), " in the array header"));
                    }
                }
                if (!have_positions)
                    lx.error("data array before 'object ... class gridpositions counts'");
                if (!have_origin) lx.error("no 'origin' line before the data array");
                if (ndelta < 3)
                    lx.error(detail::concat("missing delta: ", ndelta,
                                            " 'delta' lines before the data array, 3 needed"));
                if (!have_items) lx.error("array header without 'items'");
                if (rank != 0 && !(rank == 1 && shape == 1))
                    lx.error(detail::concat("array of rank ", rank, " shape ", shape,
                                            ": only scalar data (rank 0) is supported"));
                std::size_t expected = 0;
                if (!checked_product(counts, expected))
                    lx.error(detail::concat("absurd grid counts ", counts[0], " ", counts[1], " ",
                                            counts[2], " (line ", positions_line, ")"));
                if (items != expected)
                    lx.error(detail::concat("item count mismatch: ", items,
                                            " items but the grid counts ", counts[0], " x ",
                                            counts[1], " x ", counts[2], " = ", expected,
                                            " points (line ", positions_line, ")"));
                if (have_connections &&
                    (conn[0] != counts[0] || conn[1] != counts[1] || conn[2] != counts[2]))
                    lx.error(detail::concat("gridconnections counts ", conn[0], " ", conn[1], " ",
                                            conn[2], " differ from the gridpositions counts"));
                // Every value takes at least one character and one separator.
                if (items > (lx.remaining() + 1) / 2)
                    lx.error(detail::concat("truncated data: ", items, " values declared but only ",
                                            lx.remaining(), " bytes follow"));
                m.nx = counts[0];
                m.ny = counts[1];
                m.nz = counts[2];
                m.values.resize(items);
                for (std::size_t i = 0; i < items; ++i) {
                    std::string_view t;
                    if (!lx.next(t))
                        fail<IoError>(path, ":", lx.line(), ": truncated data: found ", i, " of ",
                                      items, " values");
                    double v = 0;
                    if (io_detail::parse_double(t, v) != NumStatus::Ok) {
                        if (i > 0 && (iequals(t, "attribute") || iequals(t, "object") ||
                                      iequals(t, "component") || iequals(t, "end")))
                            lx.error(detail::concat("truncated data: found ", i, " of ", items,
                                                    " values (item count mismatch)"));
                        lx.error(detail::concat("bad value ", quote(t), " (item ", i + 1, " of ",
                                                items, ")"));
                    }
                    if (!std::isfinite(v))
                        lx.error(detail::concat(std::isnan(v) ? "NaN" : "infinite", " value ",
                                                quote(t), " (item ", i + 1, " of ", items, ")"));
                    m.values[i] = v;
                }
                data_read = true;
            } else {
                lx.rest_of_line();  // e.g. `object "..." class field`
            }
        } else {
            lx.error(detail::concat("unexpected ", quote(tok)));
        }
    }
    if (!data_read) {
        if (!have_positions)
            fail<IoError>(path, ": not an OpenDX map: no 'object ... class gridpositions' record");
        fail<IoError>(path, ":", lx.line(),
                      ": no 'object ... class array ... data follows' record");
    }
    m.unit = options.unit.empty() ? lx.unit_hint() : options.unit;
    const std::string problem = grid_problem(m);
    if (!problem.empty()) fail<IoError>(path, ":", positions_line, ": bad grid: ", problem);
    return m;
}

// ---- CCP4 / MRC -----------------------------------------------------------------------

template <class... Args>
[[noreturn]] void fail_at(const std::string& path, int byte, Args&&... args) {
    fail<IoError>(path, ": byte ", byte, ": ", std::forward<Args>(args)...);
}

VolumeMap read_ccp4(const std::string& path, const std::string& bytes,
                    const ReadMapOptions& options) {
    constexpr std::size_t kHeader = 1024;
    if (bytes.size() < kHeader)
        fail<IoError>(path, ": byte ", bytes.size(), ": truncated CCP4/MRC header (", bytes.size(),
                      " bytes, 1024 needed)");
    if (bytes.compare(208, 4, "MAP ") != 0)
        fail<IoError>(path, ": byte 208: no 'MAP ' stamp: not a CCP4/MRC map");
    gemmi::Ccp4<float> ccp4;
    try {
        // Header words and byte order; the extended header (NSYMBT) is bounded by gemmi.
        gemmi::MemoryStream stream(bytes.data(), bytes.size());
        ccp4.read_ccp4_header(stream, path);
    } catch (const std::exception& e) {
        fail<IoError>(path, ": byte 0: bad CCP4/MRC header: ", e.what());
    }
    const auto word = [&](int w) { return ccp4.header_i32(w); };
    const auto fword = [&](int w) { return static_cast<double>(ccp4.header_float(w)); };
    const auto off = [](int w) { return 4 * (w - 1); };  // byte offset of header word w

    std::size_t n_file[3];
    for (int w = 1; w <= 3; ++w) {
        const std::int32_t n = word(w);
        if (n < 2)
            fail_at(path, off(w), "grid count N", "CRS"[w - 1], " = ", n,
                    ": every axis needs at least 2 grid points");
        n_file[w - 1] = static_cast<std::size_t>(n);
    }
    std::size_t npoints = 0;
    if (!checked_product(n_file, npoints))
        fail_at(path, off(1), "absurd grid counts ", n_file[0], " x ", n_file[1], " x ", n_file[2]);
    const std::int32_t mode = word(4);
    std::size_t bpv = 0;
    switch (mode) {
        case 0:
            bpv = 1;
            break;
        case 1:
        case 6:
            bpv = 2;
            break;
        case 2:
            bpv = 4;
            break;
        default:
            fail_at(path, off(4), "unsupported map mode ", mode,
                    " (supported: 0 int8, 1 int16, 2 float32, 6 uint16)");
    }
    const std::int32_t nsymbt = word(24);
    if (nsymbt < 0 || nsymbt % 4 != 0 || nsymbt > 4000000)
        fail_at(path, off(24), "bad extended header size NSYMBT = ", nsymbt);
    const std::size_t data_offset = kHeader + static_cast<std::size_t>(nsymbt);
    if (npoints > (bytes.size() - std::min(bytes.size(), data_offset)) / bpv)
        fail<IoError>(path, ": byte ", data_offset, ": truncated data: the header says ", n_file[0],
                      " x ", n_file[1], " x ", n_file[2], " values of ", bpv, " bytes from byte ",
                      data_offset, " but the file has ", bytes.size(), " bytes");
    const std::size_t data_end = data_offset + npoints * bpv;
    if (data_end < bytes.size())
        log_message(options.log, LogLevel::Warning,
                    detail::concat(path, ": ", bytes.size() - data_end,
                                   " bytes after the map data ignored"));

    int sampling[3];
    for (int w = 8; w <= 10; ++w) {
        sampling[w - 8] = word(w);
        if (sampling[w - 8] <= 0)
            fail_at(path, off(w), "bad sampling M", "XYZ"[w - 8], " = ", sampling[w - 8]);
    }
    double cell[3];
    for (int w = 11; w <= 13; ++w) {
        cell[w - 11] = fword(w);
        if (!(std::isfinite(cell[w - 11]) && cell[w - 11] > 0.0))
            fail_at(path, off(w), "bad cell length ", "abc"[w - 11], " = ", cell[w - 11]);
    }
    for (int w = 14; w <= 16; ++w) {
        const double angle = fword(w);
        if (!(std::abs(angle - 90.0) <= 1e-3))
            fail_at(path, off(w), "cell angle ",
                    w == 14   ? "alpha"
                    : w == 15 ? "beta"
                              : "gamma",
                    " = ", angle, ": only orthogonal cells (90, 90, 90) are supported");
    }
    std::array<int, 3> pos{};  // pos[xyz] = file dimension (0 col, 1 row, 2 section)
    try {
        pos = ccp4.axis_positions();
    } catch (const std::exception&) {
        fail_at(path, off(17), "MAPC, MAPR, MAPS = ", word(17), ", ", word(18), ", ", word(19),
                ": not a permutation of 1, 2, 3");
    }
    if (word(25) == 1) fail_at(path, off(25), "skew transformation (LSKFLG = 1) is not supported");
    int start[3];
    for (int w = 5; w <= 7; ++w) {
        start[w - 5] = word(w);
        if (start[w - 5] < -100000000 || start[w - 5] > 100000000)
            fail_at(path, off(w), "absurd start index ", start[w - 5]);
    }
    Vec3 mrc_origin;
    for (int w = 50; w <= 52; ++w) {
        mrc_origin[w - 50] = fword(w);
        if (!std::isfinite(mrc_origin[w - 50]))
            fail_at(path, off(w), "ORIGIN ", "XYZ"[w - 50], " is not finite");
    }

    VolumeMap m;
    m.source = path;
    m.unit = options.unit;
    std::size_t n_xyz[3];
    Vec3 h, origin;
    for (int d = 0; d < 3; ++d) {
        n_xyz[d] = n_file[pos[d]];
        h[d] = cell[d] / sampling[d];
        origin[d] = static_cast<double>(start[pos[d]]) * h[d];
    }
    if (mrc_origin != Vec3::Zero()) origin = mrc_origin;
    m.origin = origin;
    m.axes = {Vec3(h[0], 0, 0), Vec3(0, h[1], 0), Vec3(0, 0, h[2])};
    m.nx = n_xyz[0];
    m.ny = n_xyz[1];
    m.nz = n_xyz[2];
    m.values.resize(npoints);

    // Decoded here rather than by gemmi's read_ccp4_stream: gemmi 0.5.7 byte-swaps after
    // converting integer modes to float, which breaks opposite-endian int8/16 maps.
    const bool swap = !ccp4.same_byte_order;
    const unsigned char* raw = reinterpret_cast<const unsigned char*>(bytes.data()) + data_offset;
    std::size_t f = 0;
    for (std::size_t s = 0; s < n_file[2]; ++s)
        for (std::size_t r = 0; r < n_file[1]; ++r)
            for (std::size_t c = 0; c < n_file[0]; ++c, ++f) {
                const unsigned char* b = raw + f * bpv;
                double v = 0;
                if (mode == 0) {
                    v = static_cast<double>(static_cast<std::int8_t>(b[0]));
                } else if (bpv == 2) {
                    const std::uint16_t u = swap ? static_cast<std::uint16_t>(b[0] << 8 | b[1])
                                                 : static_cast<std::uint16_t>(b[1] << 8 | b[0]);
                    v = mode == 1 ? static_cast<double>(static_cast<std::int16_t>(u))
                                  : static_cast<double>(u);
                } else {
                    std::uint32_t u = 0;
                    std::memcpy(&u, b, 4);
                    if (swap) u = __builtin_bswap32(u);
                    float fl = 0;
                    std::memcpy(&fl, &u, 4);
                    v = static_cast<double>(fl);
                    if (!std::isfinite(v))
                        fail<IoError>(path, ": byte ", data_offset + f * bpv, ": ",
                                      std::isnan(v) ? "NaN" : "infinite", " value (item ", f + 1,
                                      " of ", npoints, ")");
                }
                const std::size_t idx_file[3] = {c, r, s};
                m.at(idx_file[pos[0]], idx_file[pos[1]], idx_file[pos[2]]) = v;
            }
    const std::string problem = grid_problem(m);
    if (!problem.empty()) fail<IoError>(path, ": byte 0: bad grid: ", problem);
    return m;
}

}  // namespace

// ---- VolumeMap ------------------------------------------------------------------------

bool VolumeMap::axis_aligned() const {
    return axes[0].y() == 0.0 && axes[0].z() == 0.0 && axes[1].x() == 0.0 && axes[1].z() == 0.0 &&
           axes[2].x() == 0.0 && axes[2].y() == 0.0;
}

Vec3 VolumeMap::far_corner() const {
    return point(static_cast<double>(nx - 1), static_cast<double>(ny - 1),
                 static_cast<double>(nz - 1));
}

Vec3 VolumeMap::grid_coordinates(const Vec3& p) const {
    return Locator(*this).coords(p);
}

bool VolumeMap::contains(const Vec3& p, double tolerance) const {
    const Locator loc(*this);
    return loc.inside(loc.coords(p), tolerance);
}

double VolumeMap::interpolate(const Vec3& p) const {
    const Locator loc(*this);
    const Vec3 g = loc.coords(p);
    if (!loc.inside(g, 1e-6)) return std::numeric_limits<double>::quiet_NaN();
    return trilinear(*this, loc.upper, g);
}

double VolumeMap::interpolate_clamped(const Vec3& p) const {
    const Locator loc(*this);
    return trilinear(*this, loc.upper, loc.coords(p));
}

void VolumeMap::check() const {
    const std::string problem = grid_problem(*this);
    if (!problem.empty()) fail<InvalidArgument>(where(*this), ": ", problem);
}

VolumeMap make_volume_map(const Vec3& origin, const Vec3& spacing, std::size_t nx, std::size_t ny,
                          std::size_t nz, double fill) {
    VolumeMap m;
    m.origin = origin;
    m.axes = {Vec3(spacing.x(), 0, 0), Vec3(0, spacing.y(), 0), Vec3(0, 0, spacing.z())};
    m.nx = nx;
    m.ny = ny;
    m.nz = nz;
    if (nx < 2 || ny < 2 || nz < 2)
        fail<InvalidArgument>("make_volume_map: grid counts ", nx, " x ", ny, " x ", nz,
                              ": every axis needs at least 2 points");
    const std::size_t n[3] = {nx, ny, nz};
    std::size_t total = 0;
    if (!checked_product(n, total))
        fail<InvalidArgument>("make_volume_map: absurd grid counts ", nx, " x ", ny, " x ", nz);
    for (int d = 0; d < 3; ++d)
        if (!(std::isfinite(spacing[d]) && spacing[d] > 0.0))
            fail<InvalidArgument>("make_volume_map: spacing ", spacing[d], " along ", "xyz"[d],
                                  " must be finite and > 0");
    if (!is_finite(origin)) fail<InvalidArgument>("make_volume_map: origin is not finite");
    m.values.assign(total, fill);
    return m;
}

// ---- Files ----------------------------------------------------------------------------

VolumeMap read_volume_map(const std::string& path, const ReadMapOptions& options) {
    const std::string bytes = read_file_bytes(path);
    MapFormat fmt = options.format;
    if (fmt == MapFormat::Auto) {
        std::string_view name = path;
        if (ends_with_ci(name, ".gz")) name.remove_suffix(3);
        if (ends_with_ci(name, ".dx"))
            fmt = MapFormat::Dx;
        else if (ends_with_ci(name, ".ccp4") || ends_with_ci(name, ".map") ||
                 ends_with_ci(name, ".mrc"))
            fmt = MapFormat::Ccp4;
        else
            fmt = bytes.size() >= 1024 && bytes.compare(208, 4, "MAP ") == 0 ? MapFormat::Ccp4
                                                                             : MapFormat::Dx;
    }
    if (bytes.empty()) fail<IoError>(path, ": empty file");
    return fmt == MapFormat::Ccp4 ? read_ccp4(path, bytes, options) : read_dx(path, bytes, options);
}

namespace {

// The DX text of @p map, given to @p sink in pieces.
void dx_text(const VolumeMap& map, const io_detail::ByteSink& sink) {
    io_detail::TextWriter w(sink);
    const auto line = [&](std::string_view s) {
        w.room(s.size() + 1);
        w.put(s);
    };
    const auto vec = [&](const Vec3& v) {
        w.room(3 * (io_detail::TextWriter::kMaxNumber + 1) + 1);
        for (int d = 0; d < 3; ++d) {
            w.put(' ');
            w.put_double(v[d]);
        }
        w.put('\n');
    };
    const auto counts = [&]() {
        w.room(3 * 24 + 2);
        w.put_int(map.nx);
        w.put(' ');
        w.put_int(map.ny);
        w.put(' ');
        w.put_int(map.nz);
        w.put('\n');
    };
    line("# Data from molmra\n");
    if (!map.unit.empty()) {
        std::string u = map.unit;
        std::replace_if(
            u.begin(), u.end(), [](char c) { return io_detail::is_space(c); }, '_');
        line("# unit: ");
        line(u);
        line("\n");
    }
    line("object 1 class gridpositions counts ");
    counts();
    line("origin");
    vec(map.origin);
    for (int d = 0; d < 3; ++d) {
        line("delta");
        vec(map.axes[d]);
    }
    line("object 2 class gridconnections counts ");
    counts();
    line("object 3 class array type double rank 0 items ");
    w.room(24);
    w.put_int(map.values.size());
    line(" data follows\n");
    for (std::size_t i = 0; i < map.values.size(); ++i) {
        w.room(io_detail::TextWriter::kMaxNumber + 2);
        w.put_double(map.values[i]);
        w.put(i % 3 == 2 || i + 1 == map.values.size() ? '\n' : ' ');
    }
    line("attribute \"dep\" string \"positions\"\n");
    line("object \"regular positions regular connections\" class field\n");
    line("component \"positions\" value 1\ncomponent \"connections\" value 2\n");
    line("component \"data\" value 3\n");
    w.finish();
}

}  // namespace

void write_dx(const std::string& path, const VolumeMap& map) {
    map.check();
    // Straight into the file, in pieces (no copy of the whole text in memory).
    io_detail::write_streamed(
        path, [&](const io_detail::ByteSink& sink) { dx_text(map, sink); }, 6);
}

// ---- Sampling -------------------------------------------------------------------------

std::vector<double> sample_map(const VolumeMap& map, const Mesh& mesh,
                               const SampleOptions& options) {
    map.check();
    if (options.threads < 0) fail<InvalidArgument>("sample_map: threads must be >= 0");
    if (!(options.tolerance >= 0.0 && options.tolerance < 1e6))
        fail<InvalidArgument>("sample_map: tolerance must be >= 0");
    const int threads = detail::thread_count(options.threads);
    const Locator loc(map);
    const Index n = mesh.num_vertices();
    std::vector<double> out(n);
    const double tol = options.tolerance;
    const bool clamp = options.outside == OutsidePolicy::Clamp;
    long long outside = 0;
    long long first = -1;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(+ : outside)
    for (long long v = 0; v < static_cast<long long>(n); ++v) {
        const Vec3 p = mesh.position(static_cast<Index>(v));
        const Vec3 g = loc.coords(p);
        if (loc.inside(g, tol) || (clamp && is_finite(p))) {
            if (!loc.inside(g, tol)) ++outside;
            out[static_cast<std::size_t>(v)] = trilinear(map, loc.upper, g);
        } else {
            ++outside;
            out[static_cast<std::size_t>(v)] = std::numeric_limits<double>::quiet_NaN();
        }
    }
    if (outside == 0) return out;
    for (Index v = 0; v < n; ++v)
        if (!loc.inside(loc.coords(mesh.position(v)), tol)) {
            first = v;
            break;
        }
    const Vec3 p = mesh.position(static_cast<Index>(first));
    const Vec3 lo = map.origin, hi = map.far_corner();
    const std::string what = detail::concat(
        where(map), ": ", outside, " of ", n, " mesh vertices lie outside the grid (first: vertex ",
        first, " at (", p.x(), ", ", p.y(), ", ", p.z(), "); grid from (", lo.x(), ", ", lo.y(),
        ", ", lo.z(), ") to (", hi.x(), ", ", hi.y(), ", ", hi.z(), "))");
    switch (options.outside) {
        case OutsidePolicy::Error:
            fail<IoError>(what, "; use a larger map, or clamp to the border or NaN");
        case OutsidePolicy::Clamp:
            log_message(options.log, LogLevel::Warning,
                        what + "; their values are clamped to the grid border");
            break;
        case OutsidePolicy::NaN:
            log_message(options.log, LogLevel::Warning, what + "; their values are NaN");
            break;
    }
    return out;
}

void add_map_attribute(Mesh& mesh, const VolumeMap& map, const std::string& name,
                       const SampleOptions& options) {
    std::vector<double> values = sample_map(map, mesh, options);
    if (mesh.has_attribute(name)) mesh.remove_attribute(name);
    mesh.add_attribute(name, 1, ScalarType::Float64).data = std::move(values);
}

}  // namespace molmra
