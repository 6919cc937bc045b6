// Wavefront OBJ and Geomview OFF reading and writing (positions and faces; OFF colours and
// normals are read too). Both readers are line based and parse from the in-memory buffer.

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "io_detail.hpp"

namespace molmra::io_detail {

namespace {

/// Removes a '#' comment from @p line.
std::string_view strip_comment(std::string_view line) {
    const std::size_t h = line.find('#');
    return h == std::string_view::npos ? line : line.substr(0, h);
}

bool is_ignored_obj_keyword(std::string_view kw) {
    static constexpr std::string_view known[] = {
        "vn",        "vt",    "vp",       "g",        "o",    "s",      "usemtl", "mtllib",
        "l",         "p",     "cstype",   "deg",      "bmat", "step",   "curv",   "curv2",
        "surf",      "parm",  "trim",     "hole",     "scrv", "sp",     "end",    "con",
        "mg",        "bevel", "c_interp", "d_interp", "lod",  "maplib", "usemap", "shadow_obj",
        "trace_obj", "ctech", "stech",    "call",     "csh",
    };
    return std::find(std::begin(known), std::end(known), kw) != std::end(known);
}

Mesh assemble(std::vector<double>&& positions, std::vector<Face>&& faces) {
    Mesh m;
    const auto nv = static_cast<Index>(positions.size() / 3);
    m.positions() = std::move(positions);
    m.resize_vertices(nv);
    m.faces() = std::move(faces);
    return m;
}

/// Writes "<prefix>x y z\n" lines for all vertices, then "<face_prefix>a b c\n" lines with
/// indices shifted by @p base (1 for OBJ).
void write_lines(TextWriter& w, const Mesh& mesh, std::string_view prefix,
                 std::string_view face_prefix, std::uint64_t base) {
    const Index nv = mesh.num_vertices();
    const double* p = mesh.positions().data();
    for (Index v = 0; v < nv; ++v, p += 3) {
        w.room(prefix.size() + 3 * (TextWriter::kMaxNumber + 1));
        w.put(prefix);
        w.put_double(p[0]);
        w.put(' ');
        w.put_double(p[1]);
        w.put(' ');
        w.put_double(p[2]);
        w.put('\n');
    }
    for (const Face& f : mesh.faces()) {
        w.room(face_prefix.size() + 3 * (TextWriter::kMaxNumber + 1));
        w.put(face_prefix);
        w.put_int(f[0] + base);
        w.put(' ');
        w.put_int(f[1] + base);
        w.put(' ');
        w.put_int(f[2] + base);
        w.put('\n');
    }
    w.finish();
}

}  // namespace

// ---- OBJ ---------------------------------------------------------------------------------

Mesh read_obj(const std::string& path, std::string_view data, const Logger& log) {
    std::vector<double> pos;
    std::vector<Face> faces;
    LineCursor lc{data};
    std::string_view line;
    long long max_index = 0;  // largest positive (1-based) index and where it was
    std::size_t max_line = 0;
    std::size_t polygons = 0, unknown = 0, first_unknown_line = 0;
    std::string first_unknown;

    auto fail_line = [&](auto&&... args) {
        fail<IoError>(path, ": line ", lc.line, ": ", std::forward<decltype(args)>(args)...);
    };

    auto corner = [&](std::string_view tok) -> Index {
        const char* b = tok.data();
        const char* e = b + tok.size();
        long long v = 0;
        auto [p, ec] = std::from_chars(b, e, v);
        if (ec == std::errc::result_out_of_range)
            fail_line("vertex index ", quote(tok), " out of range");
        if (ec != std::errc()) fail_line("bad face corner ", quote(tok));
        if (p != e) {
            // The rest must be /t, //n or /t/n.
            int slashes = 0;
            for (const char* q = p; q < e; ++q) {
                if (*q == '/')
                    ++slashes;
                else if ((*q < '0' || *q > '9') && *q != '-')
                    fail_line("bad face corner ", quote(tok));
            }
            if (*p != '/' || slashes > 2) fail_line("bad face corner ", quote(tok));
        }
        if (v == 0)
            fail_line("vertex index 0 in face corner ", quote(tok), " (OBJ indices start at 1)");
        const auto seen = static_cast<long long>(pos.size() / 3);
        if (v < 0) {
            if (v < -seen)
                fail_line("relative vertex index ", v, " out of range (", seen,
                          " vertices so far)");
            return static_cast<Index>(seen + v);
        }
        if (v >= static_cast<long long>(kInvalid))
            fail_line("vertex index ", v, " overflows 32-bit indices");
        if (v > max_index) {
            max_index = v;
            max_line = lc.line;
        }
        return static_cast<Index>(v - 1);
    };

    while (lc.next(line)) {
        std::string_view rest = strip_comment(line);
        const std::string_view kw = next_token(rest);
        if (kw.empty()) continue;
        if (kw == "v") {
            if (pos.size() / 3 >= static_cast<std::size_t>(kInvalid - 1))
                fail_line("too many vertices for 32-bit indices");
            double c[3];
            for (double& x : c) {
                const std::string_view tok = next_token(rest);
                if (tok.empty()) fail_line("vertex needs three coordinates");
                if (parse_double(tok, x) != NumStatus::Ok) fail_line("bad number ", quote(tok));
            }
            // Further values (w, or colours some exporters add) are ignored.
            if (!std::isfinite(c[0]) || !std::isfinite(c[1]) || !std::isfinite(c[2]))
                fail_line("vertex ", pos.size() / 3, " has a non-finite coordinate");
            pos.insert(pos.end(), c, c + 3);
        } else if (kw == "f") {
            const std::string_view t0 = next_token(rest), t1 = next_token(rest);
            if (t0.empty() || t1.empty()) fail_line("face with fewer than 3 corners");
            const Index a = corner(t0);
            Index b = corner(t1);
            std::size_t corners = 2;
            for (std::string_view t = next_token(rest); !t.empty(); t = next_token(rest)) {
                const Index c = corner(t);
                if (faces.size() >= static_cast<std::size_t>(kInvalid - 1))
                    fail_line("too many triangles for 32-bit indices");
                faces.push_back({a, b, c});
                b = c;
                ++corners;
            }
            if (corners < 3) fail_line("face with fewer than 3 corners");
            if (corners > 3) ++polygons;
        } else if (!is_ignored_obj_keyword(kw)) {
            if (unknown++ == 0) {
                first_unknown = quote(kw);
                first_unknown_line = lc.line;
            }
        }
    }
    const std::size_t nv = pos.size() / 3;
    if (nv == 0) fail<IoError>(path, ": no vertices");
    if (faces.empty()) fail<IoError>(path, ": no faces");
    if (static_cast<std::size_t>(max_index) > nv)
        fail<IoError>(path, ": line ", max_line, ": vertex index ", max_index, " out of range (",
                      nv, " vertices)");
    if (unknown > 0)
        log_message(
            log, LogLevel::Warning,
            detail::concat(path, ": ignored ", unknown, " lines with unknown records (first ",
                           first_unknown, " at line ", first_unknown_line, ")"));
    if (polygons > 0)
        log_message(log, LogLevel::Warning,
                    detail::concat(path, ": triangulated ", polygons,
                                   " polygons with more than 3 corners as fans"));
    return assemble(std::move(pos), std::move(faces));
}

void write_obj(const std::string& path, const Mesh& mesh, const ByteSink& sink) {
    check_writable(path, mesh);
    TextWriter w(sink);
    write_lines(w, mesh, "v ", "f ", 1);
}

// ---- OFF ---------------------------------------------------------------------------------

Mesh read_off(const std::string& path, std::string_view data, const Logger& log) {
    LineCursor lc{data};
    auto fail_line = [&](auto&&... args) {
        fail<IoError>(path, ": line ", lc.line, ": ", std::forward<decltype(args)>(args)...);
    };
    // Next line with content (comments and blank lines skipped).
    auto content = [&](std::string_view& out) -> bool {
        std::string_view line;
        while (lc.next(line)) {
            line = strip_comment(line);
            std::string_view probe = line;
            if (next_token(probe).empty()) continue;
            out = line;
            return true;
        }
        return false;
    };

    std::string_view line;
    if (!content(line)) fail<IoError>(path, ": no OFF header (file holds only comments or blanks)");
    std::string_view rest = line;
    const std::string_view kw = next_token(rest);
    bool has_color = false, has_normal = false, has_texture = false;
    std::string_view counts;
    if (kw.size() >= 3 && kw.substr(kw.size() - 3) == "OFF") {
        std::string_view flags = kw.substr(0, kw.size() - 3);
        if (flags.starts_with("ST")) {
            has_texture = true;
            flags.remove_prefix(2);
        }
        if (flags.starts_with("C")) {
            has_color = true;
            flags.remove_prefix(1);
        }
        if (flags.starts_with("N")) {
            has_normal = true;
            flags.remove_prefix(1);
        }
        if (!flags.empty())
            fail_line("unsupported OFF variant ", quote(kw), " (only [ST][C][N]OFF)");
        std::string_view probe = rest;
        const std::string_view next = next_token(probe);
        if (next == "BINARY") fail_line("binary OFF is not supported");
        if (!next.empty())
            counts = rest;
        else if (!content(counts))
            fail<IoError>(path, ": line ", lc.line, ": missing counts line after ", quote(kw));
    } else if (!kw.empty() && ((kw[0] >= '0' && kw[0] <= '9') || kw[0] == '+')) {
        counts = line;  // the header keyword is optional
    } else {
        fail_line("not an OFF file (expected 'OFF', found ", quote(kw), ")");
    }

    long long c[2] = {0, 0};
    for (long long& x : c) {
        const std::string_view tok = next_token(counts);
        if (tok.empty() || parse_int(tok, x) != NumStatus::Ok || x < 0)
            fail_line("bad counts line (expected '<vertices> <faces> <edges>')");
    }
    const auto nv64 = static_cast<std::uint64_t>(c[0]), nf64 = static_cast<std::uint64_t>(c[1]);
    if (nv64 == 0) fail<IoError>(path, ": no vertices");
    if (nv64 >= kInvalid) fail_line("vertex count ", nv64, " overflows 32-bit indices");
    if (nf64 == 0) fail<IoError>(path, ": no faces");
    if (nf64 >= kInvalid) fail_line("face count ", nf64, " overflows 32-bit indices");
    const auto nv = static_cast<std::size_t>(nv64);
    const auto nf = static_cast<std::size_t>(nf64);
    // Reservations are capped by what the remaining bytes can hold: a vertex line takes at
    // least 6 bytes ("0 0 0\n"), a face line at least 8 ("3 0 1 2\n").
    const std::size_t left = data.size() - lc.pos;
    const std::size_t vertex_bound = std::min(nv, left / 6 + 1),
                      face_bound = std::min(nf, left / 8 + 1);

    std::vector<double> pos, normals, colors;
    pos.reserve(3 * vertex_bound);
    if (has_normal) normals.reserve(3 * vertex_bound);
    int color_width = -1;  // decided by the first vertex
    bool integral_colors = true;
    for (std::size_t v = 0; v < nv; ++v) {
        if (!content(line))
            fail_line("unexpected end of file in vertex data (vertex ", v, " of ", nv, ")");
        rest = line;
        auto number = [&](const char* what) {
            const std::string_view tok = next_token(rest);
            if (tok.empty()) fail_line("vertex ", v, ": missing ", what);
            double x = 0;
            if (parse_double(tok, x) != NumStatus::Ok)
                fail_line("bad number ", quote(tok), " (vertex ", v, ")");
            return x;
        };
        double p[3];
        for (double& x : p) x = number("coordinate");
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
            fail_line("vertex ", v, " has a non-finite coordinate");
        pos.insert(pos.end(), p, p + 3);
        if (has_normal)
            for (int k = 0; k < 3; ++k) normals.push_back(number("normal component"));
        if (!has_color) continue;  // other extra values are ignored
        std::array<std::string_view, 8> extra{};
        std::size_t ne = 0;
        for (std::string_view t = next_token(rest); !t.empty() && ne < extra.size();
             t = next_token(rest))
            extra[ne++] = t;
        const std::size_t ncolor = has_texture ? (ne >= 2 ? ne - 2 : 0) : ne;
        if (color_width < 0) {
            color_width = ncolor >= 4 ? 4 : ncolor == 3 ? 3 : 0;
            if (color_width > 0)
                colors.reserve(static_cast<std::size_t>(color_width) * vertex_bound);
        }
        if (color_width == 0) continue;
        if (ncolor < static_cast<std::size_t>(color_width))
            fail_line("vertex ", v, ": expected ", color_width, " colour values, found ", ncolor);
        for (std::size_t k = 0; k < static_cast<std::size_t>(color_width); ++k) {
            double x = 0;
            if (parse_double(extra[k], x) != NumStatus::Ok)
                fail_line("bad colour value ", quote(extra[k]), " (vertex ", v, ")");
            if (extra[k].find_first_of(".eEnNiI") != std::string_view::npos ||
                !(x >= 0 && x <= 255) || x != std::floor(x))
                integral_colors = false;
            colors.push_back(x);
        }
    }

    std::vector<Face> faces;
    faces.reserve(face_bound);
    std::size_t polygons = 0;
    for (std::size_t f = 0; f < nf; ++f) {
        if (!content(line))
            fail_line("unexpected end of file in face data (face ", f, " of ", nf, ")");
        rest = line;
        long long n = 0;
        const std::string_view ntok = next_token(rest);
        if (parse_int(ntok, n) != NumStatus::Ok)
            fail_line("bad corner count ", quote(ntok), " (face ", f, ")");
        if (n < 3) fail_line("face ", f, " has ", n, " corners (at least 3 needed)");
        auto index = [&]() -> Index {
            const std::string_view tok = next_token(rest);
            if (tok.empty()) fail_line("face ", f, ": expected ", n, " vertex indices");
            long long i = 0;
            if (parse_int(tok, i) != NumStatus::Ok)
                fail_line("bad vertex index ", quote(tok), " (face ", f, ")");
            if (i < 0) fail_line("face ", f, " has a negative vertex index ", i);
            if (static_cast<std::uint64_t>(i) >= nv64)
                fail_line("face ", f, " has vertex index ", i, " out of range (", nv, " vertices)");
            return static_cast<Index>(i);
        };
        const Index a = index();
        Index b = index();
        for (long long k = 2; k < n; ++k) {
            const Index d = index();
            if (faces.size() >= static_cast<std::size_t>(kInvalid - 1))
                fail_line("too many triangles for 32-bit indices");
            faces.push_back({a, b, d});
            b = d;
        }
        if (n > 3) ++polygons;
        // Per-face colour values after the indices are ignored.
    }
    if (polygons > 0)
        log_message(log, LogLevel::Warning,
                    detail::concat(path, ": triangulated ", polygons,
                                   " polygons with more than 3 corners as fans"));

    Mesh m = assemble(std::move(pos), std::move(faces));
    if (has_normal) {
        m.add_attribute("normal", 3, ScalarType::Float64);
        m.attributes().back().data = std::move(normals);
    }
    if (color_width > 0) {
        m.add_attribute("color", color_width,
                        integral_colors ? ScalarType::UInt8 : ScalarType::Float64);
        m.attributes().back().data = std::move(colors);
    }
    return m;
}

void write_off(const std::string& path, const Mesh& mesh, const ByteSink& sink) {
    check_writable(path, mesh);
    const std::string header = "OFF\n" + std::to_string(mesh.num_vertices()) + " " +
                               std::to_string(mesh.faces().size()) + " 0\n";
    sink(header.data(), header.size());
    TextWriter w(sink);
    write_lines(w, mesh, "", "3 ", 0);
}

}  // namespace molmra::io_detail
