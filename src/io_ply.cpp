// PLY reading (ASCII, binary little and big endian) and writing.
//
// The reader parses the header, maps vertex properties to mesh attributes, then reads the
// elements in file order through one of two "sources" (binary or ASCII) that share the
// element code. Every count from the file is checked against the bytes that remain before
// anything is allocated from it, and every error names the file and a byte offset (binary)
// or line (ASCII).

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <limits>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "io_detail.hpp"
#include "threads.hpp"

namespace molmra::io_detail {

namespace {

enum class PlyFormat { Ascii, BinaryLittleEndian, BinaryBigEndian };

bool parse_type(std::string_view s, ScalarType& t) {
    struct Entry {
        std::string_view name;
        ScalarType type;
    };
    static constexpr Entry table[] = {
        {"char", ScalarType::Int8},      {"int8", ScalarType::Int8},
        {"uchar", ScalarType::UInt8},    {"uint8", ScalarType::UInt8},
        {"short", ScalarType::Int16},    {"int16", ScalarType::Int16},
        {"ushort", ScalarType::UInt16},  {"uint16", ScalarType::UInt16},
        {"int", ScalarType::Int32},      {"int32", ScalarType::Int32},
        {"uint", ScalarType::UInt32},    {"uint32", ScalarType::UInt32},
        {"float", ScalarType::Float32},  {"float32", ScalarType::Float32},
        {"double", ScalarType::Float64}, {"float64", ScalarType::Float64},
    };
    for (const Entry& e : table)
        if (e.name == s) {
            t = e.type;
            return true;
        }
    return false;
}

std::size_t type_size(ScalarType t) {
    switch (t) {
        case ScalarType::Int8:
        case ScalarType::UInt8:
            return 1;
        case ScalarType::Int16:
        case ScalarType::UInt16:
            return 2;
        case ScalarType::Int32:
        case ScalarType::UInt32:
        case ScalarType::Float32:
            return 4;
        case ScalarType::Float64:
            return 8;
    }
    return 8;
}

bool is_integer_type(ScalarType t) {
    return t != ScalarType::Float32 && t != ScalarType::Float64;
}

long long int_min(ScalarType t) {
    switch (t) {
        case ScalarType::Int8:
            return -128;
        case ScalarType::Int16:
            return -32768;
        case ScalarType::Int32:
            return -2147483648LL;
        default:
            return 0;
    }
}

long long int_max(ScalarType t) {
    switch (t) {
        case ScalarType::Int8:
            return 127;
        case ScalarType::UInt8:
            return 255;
        case ScalarType::Int16:
            return 32767;
        case ScalarType::UInt16:
            return 65535;
        case ScalarType::Int32:
            return 2147483647LL;
        case ScalarType::UInt32:
            return 4294967295LL;
        default:
            return 0;
    }
}

/// The smallest type that holds every value of every type in @p types.
ScalarType common_type(const std::vector<ScalarType>& types) {
    if (std::all_of(types.begin(), types.end(), [&](ScalarType t) { return t == types[0]; }))
        return types[0];
    if (std::all_of(types.begin(), types.end(), is_integer_type)) {
        long long lo = 0, hi = 0;
        for (ScalarType t : types) {
            lo = std::min(lo, int_min(t));
            hi = std::max(hi, int_max(t));
        }
        for (ScalarType c : {ScalarType::Int8, ScalarType::UInt8, ScalarType::Int16,
                             ScalarType::UInt16, ScalarType::Int32, ScalarType::UInt32})
            if (int_min(c) <= lo && hi <= int_max(c)) return c;
        return ScalarType::Float64;
    }
    const bool fits_float = std::all_of(types.begin(), types.end(), [](ScalarType t) {
        return t != ScalarType::Float64 && t != ScalarType::Int32 && t != ScalarType::UInt32;
    });
    return fits_float ? ScalarType::Float32 : ScalarType::Float64;
}

struct Property {
    std::string name;
    ScalarType type = ScalarType::Float64;  ///< value type; for a list, the item type
    bool is_list = false;
    ScalarType count_type = ScalarType::UInt8;
};

struct Element {
    std::string name;
    std::uint64_t count = 0;
    std::vector<Property> props;
    std::size_t line = 0;

    /// Fewest bytes a binary record can take (lists may be empty).
    std::size_t min_record_bytes() const {
        std::size_t n = 0;
        for (const Property& p : props) n += type_size(p.is_list ? p.count_type : p.type);
        return n;
    }
    bool fixed_size() const {
        return std::none_of(props.begin(), props.end(),
                            [](const Property& p) { return p.is_list; });
    }
};

struct Header {
    PlyFormat format = PlyFormat::Ascii;
    std::vector<Element> elements;
    std::size_t data_offset = 0;  ///< first byte after the end_header line
    std::size_t lines = 0;        ///< number of header lines
};

Header parse_header(const std::string& path, std::string_view data) {
    auto fail_line = [&](std::size_t line, auto&&... args) {
        fail<IoError>(path, ": line ", line, ": ", std::forward<decltype(args)>(args)...);
    };
    LineCursor lc{data};
    std::string_view line;
    if (!lc.next(line)) fail<IoError>(path, ": not a PLY file (the first line is not 'ply')");
    while (!line.empty() && (line.back() == ' ' || line.back() == '\t')) line.remove_suffix(1);
    if (line != "ply") fail<IoError>(path, ": not a PLY file (the first line is not 'ply')");
    Header h;
    bool have_format = false, ended = false;
    // Names seen (views into @p data), so that duplicates are found in linear time.
    std::unordered_set<std::string_view> element_names, property_names;
    while (lc.next(line)) {
        std::string_view rest = line;
        const std::string_view kw = next_token(rest);
        if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
        if (kw == "format") {
            const std::string_view f = next_token(rest), version = next_token(rest);
            if (have_format) fail_line(lc.line, "second format line");
            if (f == "ascii")
                h.format = PlyFormat::Ascii;
            else if (f == "binary_little_endian")
                h.format = PlyFormat::BinaryLittleEndian;
            else if (f == "binary_big_endian")
                h.format = PlyFormat::BinaryBigEndian;
            else
                fail_line(lc.line, "unknown PLY format ", quote(f));
            if (version != "1.0")
                fail_line(lc.line, "unsupported PLY version ", quote(version), " (expected 1.0)");
            if (!next_token(rest).empty())
                fail_line(lc.line, "unexpected text after the format line");
            have_format = true;
        } else if (kw == "element") {
            const std::string_view name = next_token(rest), count = next_token(rest);
            if (name.empty() || count.empty() || !next_token(rest).empty())
                fail_line(lc.line, "malformed element line (expected 'element <name> <count>')");
            std::uint64_t n = 0;
            const auto [end, ec] = std::from_chars(count.data(), count.data() + count.size(), n);
            if (ec != std::errc() || end != count.data() + count.size())
                fail_line(lc.line, "bad count ", quote(count), " of element ", quote(name));
            if (!element_names.insert(name).second)
                fail_line(lc.line, "duplicate element ", quote(name));
            property_names.clear();
            Element e;
            e.name = std::string(name);
            e.count = n;
            e.line = lc.line;
            h.elements.push_back(std::move(e));
        } else if (kw == "property") {
            if (h.elements.empty()) fail_line(lc.line, "property before any element");
            Property p;
            std::string_view t = next_token(rest);
            if (t == "list") {
                const std::string_view ct = next_token(rest), it = next_token(rest);
                if (!parse_type(ct, p.count_type))
                    fail_line(lc.line, "unknown list count type ", quote(ct));
                if (!is_integer_type(p.count_type))
                    fail_line(lc.line, "list count type ", quote(ct), " is not an integer type");
                if (!parse_type(it, p.type))
                    fail_line(lc.line, "unknown list item type ", quote(it));
                p.is_list = true;
            } else if (!parse_type(t, p.type)) {
                fail_line(lc.line, "unknown property type ", quote(t));
            }
            const std::string_view name = next_token(rest);
            if (name.empty()) fail_line(lc.line, "property without a name");
            if (!next_token(rest).empty())
                fail_line(lc.line, "unexpected text after property ", quote(name));
            Element& e = h.elements.back();
            if (!property_names.insert(name).second)
                fail_line(lc.line, "duplicate property ", quote(name), " in element ",
                          quote(e.name));
            p.name = std::string(name);
            e.props.push_back(std::move(p));
        } else if (kw == "end_header") {
            ended = true;
            break;
        } else {
            fail_line(lc.line, "unknown header keyword ", quote(kw));
        }
    }
    if (!ended) fail<IoError>(path, ": missing end_header (truncated or not a PLY header)");
    if (!have_format) fail<IoError>(path, ": missing format line in the header");
    h.data_offset = lc.pos;
    h.lines = lc.line;
    return h;
}

// ---- Mapping vertex properties to attributes ---------------------------------------------

struct AttrSpec {
    std::string name;
    std::vector<int> props;  ///< property index of each component
    ScalarType type = ScalarType::Float64;
};

/// Splits "base_k" (k a canonical decimal below 64) into base and k.
bool split_component(std::string_view name, std::string& base, int& k) {
    const std::size_t u = name.rfind('_');
    if (u == std::string_view::npos || u == 0 || u + 1 >= name.size()) return false;
    const std::string_view digits = name.substr(u + 1);
    if (digits.size() > 2 || (digits.size() > 1 && digits[0] == '0')) return false;
    int v = 0;
    for (char c : digits) {
        if (c < '0' || c > '9') return false;
        v = v * 10 + (c - '0');
    }
    if (v >= 64) return false;
    base = std::string(name.substr(0, u));
    k = v;
    return true;
}

struct VertexMapping {
    std::vector<AttrSpec> specs;  ///< specs[0] is "position"
    std::vector<int> prop_attr;   ///< per property: attribute index, -1 to skip
    std::vector<int> prop_comp;   ///< per property: component
};

/// "'a', 'b', 'c' and 5 more" for messages about many names.
std::string name_list(const std::vector<std::string_view>& names) {
    std::string r;
    const std::size_t shown = std::min<std::size_t>(names.size(), 8);
    for (std::size_t i = 0; i < shown; ++i) r += (i ? ", '" : "'") + std::string(names[i]) + "'";
    if (names.size() > shown) r += detail::concat(" and ", names.size() - shown, " more");
    return r;
}

VertexMapping map_vertex_properties(const std::string& path, const Element& el, const Logger& log) {
    const auto& P = el.props;
    std::unordered_map<std::string_view, int> scalar_index;  // scalar properties by name
    std::vector<std::string_view> lists;
    for (std::size_t i = 0; i < P.size(); ++i) {
        if (P[i].is_list)
            lists.push_back(P[i].name);
        else
            scalar_index.emplace(P[i].name, static_cast<int>(i));
    }
    auto find = [&](std::string_view n) -> int {
        const auto it = scalar_index.find(n);
        return it == scalar_index.end() ? -1 : it->second;
    };
    if (!lists.empty())
        log_message(log, LogLevel::Warning,
                    detail::concat(path, ": skipped list properties ", name_list(lists),
                                   " of element 'vertex'"));

    const int ix = find("x"), iy = find("y"), iz = find("z");
    if (ix < 0 || iy < 0 || iz < 0) {
        std::string missing;
        for (auto [i, n] : {std::pair{ix, "x"}, std::pair{iy, "y"}, std::pair{iz, "z"}})
            if (i < 0)
                missing +=
                    missing.empty() ? std::string("'") + n + "'" : std::string(", '") + n + "'";
        fail<IoError>(path, ": line ", el.line, ": element 'vertex' has no scalar property ",
                      missing);
    }
    std::vector<bool> used(P.size(), false);
    std::vector<AttrSpec> specs;
    std::unordered_set<std::string> taken;
    auto add = [&](std::string name, std::vector<int> props) {
        for (int i : props) used[static_cast<std::size_t>(i)] = true;
        taken.insert(name);
        specs.push_back(AttrSpec{std::move(name), std::move(props), ScalarType::Float64});
    };
    add("position", {ix, iy, iz});
    if (int a = find("nx"), b = find("ny"), c = find("nz"); a >= 0 && b >= 0 && c >= 0)
        add("normal", {a, b, c});
    if (int r = find("red"), g = find("green"), b = find("blue"); r >= 0 && g >= 0 && b >= 0) {
        if (int al = find("alpha"); al >= 0)
            add("color", {r, g, b, al});
        else
            add("color", {r, g, b});
    }

    // name_0 ... name_k groups.
    struct Group {
        std::string base;
        std::vector<int> members = std::vector<int>(64, -1);
        int count = 0, max_k = -1;
        bool valid = false, emitted = false;
    };
    std::vector<Group> groups;
    std::unordered_map<std::string, std::size_t> group_index;
    std::vector<int> group_of(P.size(), -1);
    for (std::size_t i = 0; i < P.size(); ++i) {
        if (used[i] || P[i].is_list) continue;
        std::string base;
        int k = 0;
        if (!split_component(P[i].name, base, k)) continue;
        auto [it, inserted] = group_index.emplace(base, groups.size());
        if (inserted) {
            groups.push_back(Group{});
            groups.back().base = base;
        }
        Group& g = groups[it->second];
        g.members[static_cast<std::size_t>(k)] = static_cast<int>(i);
        ++g.count;
        g.max_k = std::max(g.max_k, k);
        group_of[i] = static_cast<int>(it->second);
    }
    for (Group& g : groups)
        g.valid =
            g.count >= 2 && g.max_k == g.count - 1 && find(g.base) < 0 && !taken.contains(g.base);

    std::vector<std::string_view> renamed_from;
    for (std::size_t i = 0; i < P.size(); ++i) {
        if (used[i] || P[i].is_list) continue;
        if (group_of[i] >= 0 && groups[static_cast<std::size_t>(group_of[i])].valid) {
            Group& g = groups[static_cast<std::size_t>(group_of[i])];
            if (g.emitted) continue;
            g.emitted = true;
            add(g.base, std::vector<int>(g.members.begin(), g.members.begin() + g.count));
            continue;
        }
        std::string name = P[i].name;
        if (taken.contains(name)) {  // only "position", "normal" or "color" can clash
            std::string renamed;
            for (int k = 1;; ++k) {
                renamed = name + "_" + std::to_string(k);
                if (!taken.contains(renamed) && find(renamed) < 0 && !group_index.contains(renamed))
                    break;
            }
            log_message(
                log, LogLevel::Warning,
                detail::concat(path, ": vertex property '", name,
                               "' clashes with an attribute name; read as '", renamed, "'"));
            name = renamed;
        }
        add(std::move(name), {static_cast<int>(i)});
    }

    // File order (by first component), position first.
    std::stable_sort(specs.begin() + 1, specs.end(), [](const AttrSpec& a, const AttrSpec& b) {
        return *std::min_element(a.props.begin(), a.props.end()) <
               *std::min_element(b.props.begin(), b.props.end());
    });
    VertexMapping m;
    m.prop_attr.assign(P.size(), -1);
    m.prop_comp.assign(P.size(), 0);
    for (std::size_t s = 0; s < specs.size(); ++s) {
        std::vector<ScalarType> types;
        for (std::size_t c = 0; c < specs[s].props.size(); ++c) {
            const auto pi = static_cast<std::size_t>(specs[s].props[c]);
            types.push_back(P[pi].type);
            m.prop_attr[pi] = static_cast<int>(s);
            m.prop_comp[pi] = static_cast<int>(c);
        }
        specs[s].type = common_type(types);
    }
    m.specs = std::move(specs);
    return m;
}

// ---- Sources -----------------------------------------------------------------------------

/// Result of reading one value.
enum class Rd { Ok, End, Bad, Range };

template <class U>
U byte_swap(U u) {
    if constexpr (sizeof(U) == 2)
        return static_cast<U>(__builtin_bswap16(u));
    else if constexpr (sizeof(U) == 4)
        return __builtin_bswap32(u);
    else
        return __builtin_bswap64(u);
}

template <class T>
T load(const unsigned char* q, bool swap) {
    if constexpr (sizeof(T) == 1) {
        T v;
        std::memcpy(&v, q, 1);
        return v;
    } else {
        using U =
            std::conditional_t<sizeof(T) == 2, std::uint16_t,
                               std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>>;
        U u;
        std::memcpy(&u, q, sizeof u);
        if (swap) u = byte_swap(u);
        return std::bit_cast<T>(u);
    }
}

class BinarySource {
public:
    static constexpr bool binary = true;

    BinarySource(std::string_view data, std::size_t start, bool swap)
        : p_(reinterpret_cast<const unsigned char*>(data.data())),
          n_(data.size()),
          pos_(start),
          swap_(swap) {}

    std::size_t remaining() const { return n_ - pos_; }
    void begin_record() { mark_ = pos_; }
    std::size_t position() const { return pos_; }
    std::string where() const { return detail::concat("byte ", mark_); }
    std::string_view token() const { return {}; }

    bool swapped() const { return swap_; }

    /// Decodes a value of type @p t at @p q (precondition: type_size(t) bytes readable).
    static double decode(ScalarType t, const unsigned char* q, bool swap) {
        switch (t) {
            case ScalarType::Int8:
                return load<std::int8_t>(q, swap);
            case ScalarType::UInt8:
                return load<std::uint8_t>(q, swap);
            case ScalarType::Int16:
                return load<std::int16_t>(q, swap);
            case ScalarType::UInt16:
                return load<std::uint16_t>(q, swap);
            case ScalarType::Int32:
                return load<std::int32_t>(q, swap);
            case ScalarType::UInt32:
                return load<std::uint32_t>(q, swap);
            case ScalarType::Float32:
                return static_cast<double>(load<float>(q, swap));
            case ScalarType::Float64:
                return load<double>(q, swap);
        }
        return 0.0;
    }

    /// Returns a pointer to the next @p n bytes and skips them (precondition: remaining() >= n).
    const unsigned char* take(std::size_t n) {
        const unsigned char* q = p_ + pos_;
        pos_ += n;
        return q;
    }
    /// The next bytes, not consumed (check remaining() first).
    const unsigned char* peek() const { return p_ + pos_; }

    Rd scalar(ScalarType t, double& out) {
        const std::size_t sz = type_size(t);
        if (n_ - pos_ < sz) return Rd::End;
        out = decode(t, p_ + pos_, swap_);
        pos_ += sz;
        return Rd::Ok;
    }

    /// Reads a value of an integer type (precondition: is_integer_type(t)).
    Rd integer(ScalarType t, long long& out) {
        const std::size_t sz = type_size(t);
        if (n_ - pos_ < sz) return Rd::End;
        const unsigned char* q = p_ + pos_;
        pos_ += sz;
        switch (t) {
            case ScalarType::Int8:
                out = load<std::int8_t>(q, swap_);
                break;
            case ScalarType::UInt8:
                out = load<std::uint8_t>(q, swap_);
                break;
            case ScalarType::Int16:
                out = load<std::int16_t>(q, swap_);
                break;
            case ScalarType::UInt16:
                out = load<std::uint16_t>(q, swap_);
                break;
            case ScalarType::Int32:
                out = load<std::int32_t>(q, swap_);
                break;
            case ScalarType::UInt32:
                out = load<std::uint32_t>(q, swap_);
                break;
            default:
                return Rd::Bad;
        }
        return Rd::Ok;
    }

    Rd skip(ScalarType t, std::uint64_t count) {
        const std::size_t sz = type_size(t);
        if (count > (n_ - pos_) / sz) return Rd::End;
        pos_ += static_cast<std::size_t>(count) * sz;
        return Rd::Ok;
    }

private:
    const unsigned char* p_;
    std::size_t n_;
    std::size_t pos_;
    std::size_t mark_ = 0;
    bool swap_;
};

class AsciiSource {
public:
    static constexpr bool binary = false;

    AsciiSource(std::string_view data, std::size_t start, std::size_t first_line)
        : p_(data.data() + start),
          end_(data.data() + data.size()),
          line_(first_line),
          tok_line_(first_line) {}

    std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }
    void begin_record() {}
    std::string where() const { return detail::concat("line ", tok_line_); }
    std::string_view token() const { return tok_; }

    std::string_view next() {
        while (p_ < end_ && is_space(*p_)) {
            if (*p_ == '\n') ++line_;
            ++p_;
        }
        const char* b = p_;
        while (p_ < end_ && !is_space(*p_)) ++p_;
        tok_line_ = line_;
        tok_ = std::string_view(b, static_cast<std::size_t>(p_ - b));
        return tok_;
    }

    Rd scalar(ScalarType t, double& out) {
        const std::string_view tok = next();
        if (tok.empty()) return Rd::End;
        if (t == ScalarType::Float64) return status(parse_double(tok, out));
        if (t == ScalarType::Float32) return status(parse_float(tok, out));
        long long v = 0;
        const Rd r = integer_token(t, tok, v);
        out = static_cast<double>(v);
        return r;
    }

    Rd integer(ScalarType t, long long& out) {
        const std::string_view tok = next();
        if (tok.empty()) return Rd::End;
        return integer_token(t, tok, out);
    }

    Rd skip(ScalarType, std::uint64_t count) {
        for (std::uint64_t i = 0; i < count; ++i)
            if (next().empty()) return Rd::End;
        return Rd::Ok;
    }

private:
    static Rd status(NumStatus s) {
        return s == NumStatus::Ok ? Rd::Ok : s == NumStatus::Bad ? Rd::Bad : Rd::Range;
    }

    static Rd integer_token(ScalarType t, std::string_view tok, long long& out) {
        const NumStatus s = parse_int(tok, out);
        if (s != NumStatus::Ok) return status(s);
        if (out < int_min(t) || out > int_max(t)) return Rd::Range;
        return Rd::Ok;
    }

    const char* p_;
    const char* end_;
    std::size_t line_;
    std::size_t tok_line_;
    std::string_view tok_;
};

// ---- Element readers ---------------------------------------------------------------------

struct Context {
    const std::string& path;
    const Logger& log;
    const Element& el;
};

template <class Src>
[[noreturn]] void fail_value(const Src& src, const Context& cx, Rd r, std::uint64_t record,
                             const Property* prop, ScalarType t) {
    const std::string rec = detail::concat(cx.el.name, " ", record, " of ", cx.el.count);
    const std::string pname =
        prop ? detail::concat(", property '", prop->name, "'") : std::string();
    switch (r) {
        case Rd::End:
            if constexpr (Src::binary)
                fail<IoError>(cx.path, ": ", src.where(), ": truncated ", cx.el.name, " data (",
                              rec, ")");
            else
                fail<IoError>(cx.path, ": ", src.where(), ": unexpected end of file in ",
                              cx.el.name, " data (", rec, ")");
        case Rd::Range:
            fail<IoError>(cx.path, ": ", src.where(), ": value ", quote(src.token()),
                          " out of range for ", ply_type_name(t), " (", rec, pname, ")");
        default:
            fail<IoError>(cx.path, ": ", src.where(), ": bad number ", quote(src.token()), " (",
                          rec, pname, ")");
    }
}

/// Upper bound on the records that can still be present (for reserving memory).
template <class Src>
std::size_t record_bound(const Src& src, const Element& el) {
    const std::size_t rem = src.remaining();
    std::size_t bound = 0;
    if constexpr (Src::binary)
        bound = rem / std::max<std::size_t>(1, el.min_record_bytes());
    else
        bound = rem / (2 * std::max<std::size_t>(1, el.props.size())) +
                2;  // a token and a separator per property
    return static_cast<std::size_t>(std::min<std::uint64_t>(el.count, bound));
}

/// Reads (and discards) one property of one record.
template <class Src>
void skip_property(Src& src, const Context& cx, std::uint64_t record, const Property& p) {
    if (p.is_list) {
        long long n = 0;
        if (Rd r = src.integer(p.count_type, n); r != Rd::Ok)
            fail_value(src, cx, r, record, &p, p.count_type);
        if (n < 0)
            fail<IoError>(cx.path, ": ", src.where(), ": negative list length ", n, " (",
                          cx.el.name, " ", record, ", property '", p.name, "')");
        if (Rd r = src.skip(p.type, static_cast<std::uint64_t>(n)); r != Rd::Ok)
            fail_value(src, cx, r, record, &p, p.type);
    } else if (Rd r = src.skip(p.type, 1); r != Rd::Ok) {
        fail_value(src, cx, r, record, &p, p.type);
    }
}

template <class Src>
void skip_element(Src& src, const Context& cx) {
    const Element& el = cx.el;
    if (el.props.empty() || el.count == 0) return;
    if constexpr (Src::binary) {
        if (el.fixed_size()) {
            const std::size_t rs = el.min_record_bytes();
            src.begin_record();
            if (el.count > src.remaining() / rs) {
                const std::uint64_t complete = src.remaining() / rs;
                (void)src.skip(ScalarType::UInt8, complete * rs);
                src.begin_record();
                fail_value(src, cx, Rd::End, complete, nullptr, ScalarType::UInt8);
            }
            (void)src.skip(ScalarType::UInt8, el.count * rs);
            return;
        }
    }
    for (std::uint64_t i = 0; i < el.count; ++i) {
        src.begin_record();
        for (const Property& p : el.props) skip_property(src, cx, i, p);
    }
}

struct VertexData {
    std::vector<std::vector<double>> data;  ///< per attribute spec
};

template <class Src>
VertexData read_vertices(Src& src, const Context& cx, const VertexMapping& map) {
    const Element& el = cx.el;
    const std::size_t n = static_cast<std::size_t>(el.count);
    const std::size_t np = el.props.size();
    VertexData vd;
    vd.data.resize(map.specs.size());
    std::vector<int> width(map.specs.size());
    for (std::size_t s = 0; s < map.specs.size(); ++s)
        width[s] = static_cast<int>(map.specs[s].props.size());

    std::size_t cap = 0;
    std::vector<double*> dst(np, nullptr);
    std::vector<std::size_t> stride(np, 0);
    auto grow = [&](std::size_t need) {
        cap = std::min(n, std::max(need, cap * 2));
        for (std::size_t s = 0; s < vd.data.size(); ++s)
            vd.data[s].resize(cap * static_cast<std::size_t>(width[s]));
        for (std::size_t i = 0; i < np; ++i) {
            const int a = map.prop_attr[i];
            if (a < 0) continue;
            dst[i] = vd.data[static_cast<std::size_t>(a)].data() + map.prop_comp[i];
            stride[i] = static_cast<std::size_t>(width[static_cast<std::size_t>(a)]);
        }
    };
    grow(std::max<std::size_t>(1, record_bound(src, el)));

    if constexpr (Src::binary) {
        // Fixed-size records: one bounds check per record.
        if (el.fixed_size()) {
            const std::size_t rs = el.min_record_bytes();
            std::vector<std::size_t> offset(np);
            for (std::size_t i = 0, o = 0; i < np; o += type_size(el.props[i].type), ++i)
                offset[i] = o;
            const bool swap = src.swapped();
            for (std::size_t v = 0; v < n; ++v) {
                if (v >= cap) grow(v + 1);
                src.begin_record();
                if (src.remaining() < rs)
                    fail_value(src, cx, Rd::End, v, nullptr, ScalarType::UInt8);
                const unsigned char* q = src.take(rs);
                for (std::size_t i = 0; i < np; ++i)
                    if (dst[i])
                        dst[i][v * stride[i]] =
                            BinarySource::decode(el.props[i].type, q + offset[i], swap);
                const double* c = vd.data[0].data() + 3 * v;
                if (!std::isfinite(c[0]) || !std::isfinite(c[1]) || !std::isfinite(c[2]))
                    fail<IoError>(cx.path, ": ", src.where(), ": vertex ", v,
                                  " has a non-finite coordinate (", c[0], " ", c[1], " ", c[2],
                                  ")");
            }
            for (std::size_t s = 0; s < vd.data.size(); ++s)
                vd.data[s].resize(n * static_cast<std::size_t>(width[s]));
            return vd;
        }
    }

    for (std::size_t v = 0; v < n; ++v) {
        if (v >= cap) grow(v + 1);
        src.begin_record();
        for (std::size_t i = 0; i < np; ++i) {
            const Property& p = el.props[i];
            if (p.is_list) {
                skip_property(src, cx, v, p);
                continue;
            }
            double x = 0;
            if (Rd r = src.scalar(p.type, x); r != Rd::Ok) fail_value(src, cx, r, v, &p, p.type);
            if (dst[i]) dst[i][v * stride[i]] = x;
        }
        const double* q = vd.data[0].data() + 3 * v;
        if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2]))
            fail<IoError>(cx.path, ": ", src.where(), ": vertex ", v,
                          " has a non-finite coordinate (", q[0], " ", q[1], " ", q[2], ")");
    }
    for (std::size_t s = 0; s < vd.data.size(); ++s)
        vd.data[s].resize(n * static_cast<std::size_t>(width[s]));
    return vd;
}

template <class Src>
std::vector<Face> read_faces_general(Src& src, const Context& cx, std::size_t list_prop, Index nv,
                                     std::size_t& polygons, std::uint64_t first,
                                     std::vector<Face> faces) {
    const Element& el = cx.el;
    const Property& lp = el.props[list_prop];
    auto index = [&](std::uint64_t f) -> Index {
        long long i = 0;
        if (Rd r = src.integer(lp.type, i); r != Rd::Ok) fail_value(src, cx, r, f, &lp, lp.type);
        if (i < 0)
            fail<IoError>(cx.path, ": ", src.where(), ": face ", f, " has a negative vertex index ",
                          i);
        if (i >= static_cast<long long>(nv))
            fail<IoError>(cx.path, ": ", src.where(), ": face ", f, " has vertex index ", i,
                          " out of range (", nv, " vertices)");
        return static_cast<Index>(i);
    };
    for (std::uint64_t f = first; f < el.count; ++f) {
        src.begin_record();
        for (std::size_t k = 0; k < el.props.size(); ++k) {
            if (k != list_prop) {
                skip_property(src, cx, f, el.props[k]);
                continue;
            }
            long long corners = 0;
            if (Rd r = src.integer(lp.count_type, corners); r != Rd::Ok)
                fail_value(src, cx, r, f, &lp, lp.count_type);
            if (corners < 3)
                fail<IoError>(cx.path, ": ", src.where(), ": face ", f, " has ", corners,
                              " corners (at least 3 needed)");
            if (static_cast<std::uint64_t>(corners) - 2 >
                static_cast<std::uint64_t>(kInvalid - 1) - faces.size())
                fail<IoError>(cx.path, ": ", src.where(),
                              ": too many triangles for 32-bit indices");
            const Index a = index(f);
            Index b = index(f);
            for (long long c = 2; c < corners; ++c) {
                const Index d = index(f);
                faces.push_back({a, b, d});
                b = d;
            }
            if (corners > 3) ++polygons;
        }
    }
    return faces;
}

template <class Src>
std::vector<Face> read_faces(Src& src, const Context& cx, std::size_t list_prop, Index nv,
                             std::size_t& polygons) {
    const Element& el = cx.el;
    std::vector<Face> faces;
    faces.reserve(record_bound(src, el));
    const Property& lp = el.props[list_prop];
    std::uint64_t first = 0;
    if constexpr (Src::binary) {
        // The usual layout (only "list uchar int|uint vertex_indices") with triangles is read
        // directly; the first record that is anything else goes to the general code.
        if (el.props.size() == 1 && lp.count_type == ScalarType::UInt8 &&
            (lp.type == ScalarType::Int32 || lp.type == ScalarType::UInt32)) {
            const bool swap = src.swapped();
            const std::uint32_t sign = lp.type == ScalarType::Int32 ? 0x80000000u : 0u;
            for (; first < el.count; ++first) {
                if (src.remaining() < 13) break;
                const unsigned char* q = src.peek();
                if (q[0] != 3) break;
                const std::uint32_t a = load<std::uint32_t>(q + 1, swap),
                                    b = load<std::uint32_t>(q + 5, swap),
                                    c = load<std::uint32_t>(q + 9, swap);
                if (((a | b | c) & sign) != 0 || a >= nv || b >= nv || c >= nv) break;
                (void)src.take(13);
                faces.push_back({a, b, c});
            }
        }
    }
    return read_faces_general(src, cx, list_prop, nv, polygons, first, std::move(faces));
}

template <class Src>
Mesh read_body(Src& src, const std::string& path, const Header& h, const Logger& log) {
    const Element* vel = nullptr;
    const Element* fel = nullptr;
    for (const Element& e : h.elements) {
        if (e.name == "vertex") vel = &e;
        if (e.name == "face") fel = &e;
    }
    if (!vel || vel->count == 0) fail<IoError>(path, ": no vertices");
    if (vel->count >= kInvalid)
        fail<IoError>(path, ": line ", vel->line, ": vertex count ", vel->count,
                      " overflows 32-bit indices");
    const VertexMapping map = map_vertex_properties(path, *vel, log);
    if (!fel || fel->count == 0) fail<IoError>(path, ": no faces");
    if (fel->count >= kInvalid)
        fail<IoError>(path, ": line ", fel->line, ": face count ", fel->count,
                      " overflows 32-bit indices");
    std::size_t list_prop = fel->props.size();
    for (std::size_t k = 0; k < fel->props.size(); ++k)
        if (fel->props[k].is_list &&
            (fel->props[k].name == "vertex_indices" || fel->props[k].name == "vertex_index")) {
            list_prop = k;
            break;
        }
    if (list_prop == fel->props.size())
        fail<IoError>(path, ": line ", fel->line,
                      ": element 'face' has no list property 'vertex_indices'");
    if (!is_integer_type(fel->props[list_prop].type))
        fail<IoError>(path, ": line ", fel->line, ": face indices have the non-integer type ",
                      ply_type_name(fel->props[list_prop].type));
    {
        std::vector<std::string_view> others;
        for (std::size_t k = 0; k < fel->props.size(); ++k)
            if (k != list_prop) others.push_back(fel->props[k].name);
        if (!others.empty())
            log_message(log, LogLevel::Warning,
                        detail::concat(path, ": skipped face properties ", name_list(others)));
    }

    const Index nv = static_cast<Index>(vel->count);
    VertexData vd;
    std::vector<Face> faces;
    std::size_t polygons = 0;
    std::vector<std::string_view> skipped;
    for (const Element& e : h.elements) {
        const Context cx{path, log, e};
        if (&e == vel) {
            vd = read_vertices(src, cx, map);
        } else if (&e == fel) {
            faces = read_faces(src, cx, list_prop, nv, polygons);
        } else {
            skipped.push_back(e.name);
            skip_element(src, cx);
        }
    }
    if (skipped.size() == 1)
        log_message(log, LogLevel::Warning,
                    detail::concat(path, ": skipped element '", skipped[0], "'"));
    else if (!skipped.empty())
        log_message(log, LogLevel::Warning,
                    detail::concat(path, ": skipped elements ", name_list(skipped)));
    if (polygons > 0)
        log_message(log, LogLevel::Warning,
                    detail::concat(path, ": triangulated ", polygons,
                                   " polygons with more than 3 corners as fans"));
    if constexpr (Src::binary) {
        if (src.remaining() > 0)
            log_message(log, LogLevel::Warning,
                        detail::concat(path, ": byte ", src.position(), ": ignored ",
                                       src.remaining(), " bytes after the last element"));
    } else {
        if (!src.next().empty())
            log_message(
                log, LogLevel::Warning,
                detail::concat(path, ": ", src.where(), ": ignored text after the last element"));
    }

    Mesh m;
    m.attributes()[0].type = map.specs[0].type;
    m.attributes()[0].data = std::move(vd.data[0]);
    // Names are unique and widths within 1..64 by construction; appending directly avoids
    // add_attribute's name search (quadratic for files with very many properties).
    for (std::size_t s = 1; s < map.specs.size(); ++s)
        m.attributes().push_back(Attribute{map.specs[s].name,
                                           static_cast<int>(map.specs[s].props.size()),
                                           map.specs[s].type, std::move(vd.data[s])});
    m.resize_vertices(nv);
    m.faces() = std::move(faces);
    return m;
}

// ---- Writing -----------------------------------------------------------------------------

struct OutProp {
    std::string name;
    ScalarType type;
    std::size_t attr;
    int comp;
};

template <class T>
T to_integer(double v) {
    if (std::isnan(v)) return T{0};
    const double r = std::round(v);
    if (r <= static_cast<double>(std::numeric_limits<T>::min()))
        return std::numeric_limits<T>::min();
    if (r >= static_cast<double>(std::numeric_limits<T>::max()))
        return std::numeric_limits<T>::max();
    return static_cast<T>(r);
}

float to_float(double v) {
    constexpr double fmax = static_cast<double>(std::numeric_limits<float>::max());
    if (v > fmax) return std::numeric_limits<float>::infinity();
    if (v < -fmax) return -std::numeric_limits<float>::infinity();
    return static_cast<float>(v);  // NaN stays NaN
}

template <class T>
void store(unsigned char*& q, T v, bool swap) {
    if constexpr (sizeof(T) == 1) {
        std::memcpy(q, &v, 1);
    } else {
        using U =
            std::conditional_t<sizeof(T) == 2, std::uint16_t,
                               std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>>;
        U u = std::bit_cast<U>(v);
        if (swap) u = byte_swap(u);
        std::memcpy(q, &u, sizeof u);
    }
    q += sizeof(T);
}

void store_value(unsigned char*& q, ScalarType t, double v, bool swap) {
    switch (t) {
        case ScalarType::Int8:
            store(q, to_integer<std::int8_t>(v), swap);
            break;
        case ScalarType::UInt8:
            store(q, to_integer<std::uint8_t>(v), swap);
            break;
        case ScalarType::Int16:
            store(q, to_integer<std::int16_t>(v), swap);
            break;
        case ScalarType::UInt16:
            store(q, to_integer<std::uint16_t>(v), swap);
            break;
        case ScalarType::Int32:
            store(q, to_integer<std::int32_t>(v), swap);
            break;
        case ScalarType::UInt32:
            store(q, to_integer<std::uint32_t>(v), swap);
            break;
        case ScalarType::Float32:
            store(q, to_float(v), swap);
            break;
        case ScalarType::Float64:
            store(q, v, swap);
            break;
    }
}

void put_value(TextWriter& w, ScalarType t, double v) {
    switch (t) {
        case ScalarType::Int8:
            w.put_int(static_cast<int>(to_integer<std::int8_t>(v)));
            break;
        case ScalarType::UInt8:
            w.put_int(static_cast<unsigned>(to_integer<std::uint8_t>(v)));
            break;
        case ScalarType::Int16:
            w.put_int(static_cast<int>(to_integer<std::int16_t>(v)));
            break;
        case ScalarType::UInt16:
            w.put_int(static_cast<unsigned>(to_integer<std::uint16_t>(v)));
            break;
        case ScalarType::Int32:
            w.put_int(to_integer<std::int32_t>(v));
            break;
        case ScalarType::UInt32:
            w.put_int(to_integer<std::uint32_t>(v));
            break;
        case ScalarType::Float32:
            w.put_float(to_float(v));
            break;
        case ScalarType::Float64:
            w.put_double(v);
            break;
    }
}

bool valid_ply_name(std::string_view s) {
    if (s.empty()) return false;
    for (char c : s) {
        const auto u = static_cast<unsigned char>(c);
        if (u <= 0x20 || u >= 0x7f) return false;
    }
    return true;
}

}  // namespace

Mesh read_ply(const std::string& path, std::string_view data, const Logger& log) {
    const Header h = parse_header(path, data);
    if (h.format == PlyFormat::Ascii) {
        AsciiSource src(data, h.data_offset, h.lines + 1);
        return read_body(src, path, h, log);
    }
    const bool big = h.format == PlyFormat::BinaryBigEndian;
    BinarySource src(data, h.data_offset, big != (std::endian::native == std::endian::big));
    return read_body(src, path, h, log);
}

void write_ply(const std::string& path, const Mesh& mesh, const WriteMeshOptions& options,
               const ByteSink& sink) {
    check_writable(path, mesh);
    const auto& attrs = mesh.attributes();
    std::vector<OutProp> props;
    for (std::size_t a = 0; a < attrs.size(); ++a) {
        const Attribute& at = attrs[a];
        if (!valid_ply_name(at.name))
            fail<IoError>(
                path, ": attribute ", quote(at.name),
                " cannot be written to PLY (names need printable characters and no spaces)");
        static constexpr const char* xyz[] = {"x", "y", "z"};
        static constexpr const char* nxyz[] = {"nx", "ny", "nz"};
        static constexpr const char* rgba[] = {"red", "green", "blue", "alpha"};
        for (int c = 0; c < at.width; ++c) {
            std::string name;
            if (a == 0)
                name = xyz[c];
            else if (at.name == "normal" && at.width == 3)
                name = nxyz[c];
            else if (at.name == "color" && (at.width == 3 || at.width == 4))
                name = rgba[c];
            else if (at.width == 1)
                name = at.name;
            else
                name = at.name + "_" + std::to_string(c);
            for (const OutProp& p : props)
                if (p.name == name)
                    fail<IoError>(path, ": attribute '", at.name,
                                  "' cannot be written to PLY: property name '", name,
                                  "' is used twice");
            props.push_back(OutProp{std::move(name), at.type, a, c});
        }
    }

    const PlyEncoding enc = options.ply_encoding;
    const std::size_t nv = mesh.num_vertices();
    const auto& faces = mesh.faces();
    const bool uint_indices =
        nv > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max());

    std::string out = "ply\nformat ";
    out += enc == PlyEncoding::Ascii                ? "ascii"
           : enc == PlyEncoding::BinaryLittleEndian ? "binary_little_endian"
                                                    : "binary_big_endian";
    out += " 1.0\n";
    for (const std::string& c : options.comments) {
        std::string line = c;
        std::replace_if(
            line.begin(), line.end(), [](char ch) { return ch == '\n' || ch == '\r'; }, ' ');
        out += line.empty() ? "comment\n" : "comment " + line + "\n";
    }
    out += "element vertex " + std::to_string(nv) + "\n";
    for (const OutProp& p : props)
        out += "property " + std::string(ply_type_name(p.type)) + " " + p.name + "\n";
    out += "element face " + std::to_string(faces.size()) + "\n";
    out += uint_indices ? "property list uchar uint vertex_indices\n"
                        : "property list uchar int vertex_indices\n";
    out += "end_header\n";

    sink(out.data(), out.size());
    if (enc == PlyEncoding::Ascii) {
        TextWriter w(sink);
        const std::size_t record_room = props.size() * (TextWriter::kMaxNumber + 1) + 1;
        for (std::size_t v = 0; v < nv; ++v) {
            w.room(record_room);
            for (std::size_t i = 0; i < props.size(); ++i) {
                if (i) w.put(' ');
                const OutProp& p = props[i];
                const Attribute& at = attrs[p.attr];
                put_value(w, p.type,
                          at.data[v * static_cast<std::size_t>(at.width) +
                                  static_cast<std::size_t>(p.comp)]);
            }
            w.put('\n');
        }
        for (const Face& f : faces) {
            w.room(48);
            w.put("3 ");
            w.put_int(f[0]);
            w.put(' ');
            w.put_int(f[1]);
            w.put(' ');
            w.put_int(f[2]);
            w.put('\n');
        }
        w.finish();
        return;
    }

    const bool swap =
        (enc == PlyEncoding::BinaryBigEndian) != (std::endian::native == std::endian::big);
    std::size_t record = 0;
    for (const OutProp& p : props) record += type_size(p.type);
    // The records in pieces of about 4 MiB (vertices, then faces), formatted by the threads
    // into two banks of buffers: while one bank goes to the sink, in order, on one thread,
    // the others fill the next bank. A buffer of the whole file would be hundreds of
    // megabytes of fresh memory for a large surface, touched once.
    constexpr std::size_t kChunk = std::size_t{4} << 20;
    constexpr std::size_t kFaceRecord = 13;
    const std::size_t per_vertex_piece =
        std::max<std::size_t>(1, kChunk / std::max<std::size_t>(record, 1));
    const std::size_t per_face_piece = kChunk / kFaceRecord;
    const std::size_t vertex_pieces = (nv + per_vertex_piece - 1) / per_vertex_piece;
    const std::size_t pieces = vertex_pieces + (faces.size() + per_face_piece - 1) / per_face_piece;
    // Piece k into `dst`; returns its size in bytes.
    auto format_piece = [&](std::size_t k, unsigned char* dst) -> std::size_t {
        unsigned char* q = dst;
        if (k < vertex_pieces) {
            const std::size_t a = k * per_vertex_piece, b = std::min(nv, a + per_vertex_piece);
            for (std::size_t v = a; v < b; ++v)
                for (const OutProp& p : props) {
                    const Attribute& at = attrs[p.attr];
                    store_value(q, p.type,
                                at.data[v * static_cast<std::size_t>(at.width) +
                                        static_cast<std::size_t>(p.comp)],
                                swap);
                }
        } else {
            const std::size_t a = (k - vertex_pieces) * per_face_piece,
                              b = std::min(faces.size(), a + per_face_piece);
            for (std::size_t f = a; f < b; ++f) {
                *q++ = 3;
                // int and uint share the bit pattern below 2^31
                for (Index i : faces[f]) store(q, i, swap);
            }
        }
        return static_cast<std::size_t>(q - dst);
    };
    // The file is written by one thread: more than four formatting it gain nothing.
    const int nt = static_cast<int>(
        std::min<std::size_t>({static_cast<std::size_t>(detail::thread_count(options.threads)), 4,
                               std::max<std::size_t>(pieces, 1)}));
    const std::size_t bank = static_cast<std::size_t>(nt);
    // Every buffer is allocated here, outside the parallel rounds (an exception must not
    // leave them), and no larger than the largest piece.
    const std::size_t room = std::max(std::min(nv, per_vertex_piece) * record,
                                      std::min(faces.size(), per_face_piece) * kFaceRecord);
    std::vector<std::vector<unsigned char>> buf(2 * bank, std::vector<unsigned char>(room));
    std::vector<std::size_t> used(2 * bank, 0);
    std::exception_ptr failed;
    const std::size_t rounds = (pieces + bank - 1) / bank;
    // Round r formats the pieces r * bank ... into bank r % 2 and sinks those of round r - 1.
    for (std::size_t r = 0; r <= rounds && !failed; ++r) {
        const std::size_t sink_from = ((r + 1) % 2) * bank, fill_from = (r % 2) * bank;
        const std::size_t first = r * bank, count = r < rounds ? std::min(bank, pieces - first) : 0;
#pragma omp parallel num_threads(nt)
        {
#pragma omp single nowait
            if (r > 0) {
                try {
                    for (std::size_t i = 0; i < bank; ++i)
                        if (used[sink_from + i])
                            sink(reinterpret_cast<const char*>(buf[sink_from + i].data()),
                                 used[sink_from + i]);
                } catch (...) {
                    failed = std::current_exception();
                }
            }
#pragma omp for schedule(dynamic, 1)
            for (std::size_t i = 0; i < bank; ++i)
                used[fill_from + i] =
                    i < count ? format_piece(first + i, buf[fill_from + i].data()) : 0;
        }
    }
    if (failed) std::rethrow_exception(failed);
}

}  // namespace molmra::io_detail
