// Import of a per-vertex property from a CSV or whitespace-separated table.
// See include/molmra/property_table.hpp.
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <molmra/error.hpp>
#include <molmra/property_table.hpp>
#include <string_view>
#include <system_error>
#include <vector>

#include "io_detail.hpp"

namespace molmra {

namespace {

bool blank(char c) {
    return c == ' ' || c == '\t' || c == '\v' || c == '\f' || c == '\r';
}

std::string_view trim(std::string_view s) {
    while (!s.empty() && blank(s.front())) s.remove_prefix(1);
    while (!s.empty() && blank(s.back())) s.remove_suffix(1);
    return s;
}

// A printable, shortened copy of a field for messages.
std::string quote(std::string_view s) {
    std::string r = "'";
    for (std::size_t i = 0; i < s.size() && i < 40; ++i) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        r += std::isprint(c) ? static_cast<char>(c) : '?';
    }
    if (s.size() > 40) r += "...";
    return r + "'";
}

// Fields of a line (comment removed): split at commas if there is one, else at blanks.
std::vector<std::string_view> split(std::string_view line) {
    std::vector<std::string_view> f;
    if (line.find(',') != std::string_view::npos) {
        std::size_t b = 0;
        for (;;) {
            const std::size_t e = line.find(',', b);
            f.push_back(trim(line.substr(b, e == std::string_view::npos ? e : e - b)));
            if (e == std::string_view::npos) break;
            b = e + 1;
        }
    } else {
        std::size_t i = 0;
        while (i < line.size()) {
            while (i < line.size() && blank(line[i])) ++i;
            const std::size_t b = i;
            while (i < line.size() && !blank(line[i])) ++i;
            if (i > b) f.push_back(line.substr(b, i - b));
        }
    }
    return f;
}

bool all_digits(std::string_view s) {
    if (s.empty()) return false;
    for (char c : s)
        if (c < '0' || c > '9') return false;
    return true;
}

enum class Num { Ok, Malformed, Overflow };

// A decimal number taking the whole field (an optional leading '+' is allowed). NaN and
// infinities parse (the caller rejects them).
Num parse_double(std::string_view s, double& out) {
    switch (io_detail::parse_double(s, out)) {
        case io_detail::NumStatus::Bad:
            return Num::Malformed;
        case io_detail::NumStatus::Range:
            return Num::Overflow;
        case io_detail::NumStatus::Ok:
            break;
    }
    // Magnitudes beyond the double range parse as infinities; only "inf" itself is one.
    if (std::isinf(out) && s.find_first_of("iI") == std::string_view::npos) return Num::Overflow;
    return Num::Ok;
}

std::string unquote(std::string_view s) {
    s = trim(s);
    if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = trim(s.substr(1, s.size() - 2));
    return std::string(s);
}

void check_name(const std::string& path, const std::string& name) {
    if (name.empty())
        fail<InvalidArgument>(path,
                              ": no attribute name: set ImportTableOptions::name or give the "
                              "table a header line (e.g. 'vertex,value')");
    if (name == "position")
        fail<InvalidArgument>(path,
                              ": the attribute name 'position' is reserved for the "
                              "vertex positions");
    for (char c : name) {
        const unsigned char u = static_cast<unsigned char>(c);
        if (std::isspace(u) || std::iscntrl(u))
            fail<InvalidArgument>(path, ": attribute name ", quote(name),
                                  " contains blanks or control characters");
    }
}

}  // namespace

void import_vertex_property(Mesh& mesh, const std::string& csv_path,
                            const ImportTableOptions& options) {
    const std::string& path = csv_path;
    if (!options.name.empty()) check_name(path, options.name);
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec))
        fail<IoError>(path, ": is a directory, not a table file");
    std::ifstream in(path, std::ios::binary);
    if (!in) fail<IoError>(path, ": cannot open the table file");

    const Index n = mesh.num_vertices();
    std::vector<double> values(n, options.missing);
    std::vector<std::size_t> line_of(n, 0);  // line that gave each vertex, 0 = none yet
    std::string name = options.name;
    std::size_t line_no = 0, data_lines = 0;
    bool seen_content = false;
    std::string line;
    while (std::getline(in, line)) {
        ++line_no;
        std::string_view s(line);
        if (line_no == 1 && s.substr(0, 3) == "\xEF\xBB\xBF") s.remove_prefix(3);  // UTF-8 BOM
        if (const std::size_t h = s.find('#'); h != std::string_view::npos) s = s.substr(0, h);
        s = trim(s);
        if (s.empty()) continue;
        const std::vector<std::string_view> f = split(s);
        const bool first = !seen_content;
        seen_content = true;
        if (f.size() != 2)
            fail<IoError>(path, ":", line_no, ": expected 2 fields (vertex index, value), got ",
                          f.size(), ": ", quote(s));
        if (f[0].empty() || f[1].empty())
            fail<IoError>(path, ":", line_no, ": empty field in ", quote(s));
        if (first && !all_digits(f[0])) {
            double dummy = 0.0;
            if (parse_double(f[0], dummy) != Num::Ok) {  // a header line
                if (name.empty()) name = unquote(f[1]);
                continue;
            }
        }
        if (!all_digits(f[0]))
            fail<IoError>(path, ":", line_no, ": malformed vertex index ", quote(f[0]),
                          " (a non-negative integer is expected)");
        std::uint64_t v = 0;
        for (char c : f[0]) {
            v = v * 10 + static_cast<std::uint64_t>(c - '0');
            if (v >= n) break;  // out of range already; stop before overflowing
        }
        if (v >= n)
            fail<IoError>(path, ":", line_no, ": vertex index ", quote(f[0]),
                          " is out of range (the mesh has ", n, " vertices)");
        double x = 0.0;
        const Num r = parse_double(f[1], x);
        if (r == Num::Malformed)
            fail<IoError>(path, ":", line_no, ": malformed value ", quote(f[1]), " for vertex ", v);
        if (r == Num::Overflow)
            fail<IoError>(path, ":", line_no, ": value ", quote(f[1]), " for vertex ", v,
                          " is out of the double range");
        if (!std::isfinite(x))
            fail<IoError>(path, ":", line_no, ": value ", quote(f[1]), " for vertex ", v,
                          " is not finite; leave the vertex out of the table instead (vertices "
                          "not listed get the missing value, NaN unless set)");
        if (line_of[v] != 0)
            fail<IoError>(path, ":", line_no, ": vertex ", v, " is listed twice (also on line ",
                          line_of[v], ")");
        line_of[v] = line_no;
        values[v] = x;
        ++data_lines;
    }
    if (in.bad()) fail<IoError>(path, ": read error after line ", line_no);
    if (data_lines == 0) fail<IoError>(path, ": the table has no data lines");
    check_name(path, name);

    std::size_t missing = 0;
    Index first_missing = kInvalid;
    for (Index v = 0; v < n; ++v)
        if (line_of[v] == 0) {
            if (missing++ == 0) first_missing = v;
        }
    if (missing > 0) {
        if (options.require_all)
            fail<IoError>(path, ": ", missing, " of ", n,
                          " mesh vertices have no value in the table (the first: vertex ",
                          first_missing, ")");
        log_message(options.log, LogLevel::Warning,
                    detail::concat(path, ": ", missing, " of ", n,
                                   " mesh vertices have no value in the table; they get ",
                                   options.missing));
    }
    if (mesh.has_attribute(name)) {
        log_message(options.log, LogLevel::Info,
                    detail::concat(path, ": replacing the existing attribute '", name, "'"));
        mesh.remove_attribute(name);
    }
    mesh.add_attribute(name, 1, ScalarType::Float64).data = std::move(values);
}

}  // namespace molmra
