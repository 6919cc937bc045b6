// PQR reading (gemmi does not read PQR) and the record checks of PDB text.
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <molmra/error.hpp>
#include <string>
#include <utility>

#include "io_detail.hpp"
#include "structure_detail.hpp"

namespace molmra::detail {

namespace {

bool starts_with_ci(std::string_view s, std::string_view prefix) {
    if (s.size() < prefix.size()) return false;
    for (std::size_t i = 0; i < prefix.size(); ++i)
        if (std::toupper(static_cast<unsigned char>(s[i])) != prefix[i]) return false;
    return true;
}

/// True for an ATOM or HETATM record (record name in columns 1-6, case-insensitive).
bool is_atom_record(std::string_view line, bool* het) {
    if (starts_with_ci(line, "HETATM")) {
        *het = true;
        return true;
    }
    if (starts_with_ci(line, "ATOM") &&
        (line.size() == 4 || line[4] == ' ' || std::isdigit(static_cast<unsigned char>(line[4])))) {
        *het = false;
        return true;
    }
    return false;
}

/// Parses all of @p s (surrounding blanks allowed) as a finite or infinite double; false if
/// it is not a number.
bool parse_double(std::string_view s, double* out) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
        s.remove_suffix(1);
    return io_detail::parse_double(s, *out) == io_detail::NumStatus::Ok;
}

bool parse_int(std::string_view s, long long* out) {
    if (s.empty() || s.size() > 18) return false;
    const std::string tmp(s);
    char* end = nullptr;
    const long long v = std::strtoll(tmp.c_str(), &end, 10);
    if (end != tmp.c_str() + tmp.size()) return false;
    *out = v;
    return true;
}

std::vector<std::string_view> split_ws(std::string_view line) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
        const std::size_t b = i;
        while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
        if (i > b) out.push_back(line.substr(b, i - b));
    }
    return out;
}

/// Calls @p f(line, number) for each line of @p text (without the newline).
template <class F>
void for_each_line(std::string_view text, F&& f) {
    std::size_t pos = 0, number = 0;
    while (pos < text.size()) {
        std::size_t nl = text.find('\n', pos);
        if (nl == std::string_view::npos) nl = text.size();
        std::string_view line = text.substr(pos, nl - pos);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        f(line, ++number);
        pos = nl + 1;
    }
}

}  // namespace

namespace {
std::string upper_no_spaces(const std::string& text) {
    std::string out;
    for (char c : text)
        if (c != ' ') out += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    return out;
}
// ion_from_name() of an atom name already upper-cased without spaces.
std::string ion_from_upper(const std::string& name, const std::string& residue_name) {
    if (name != upper_no_spaces(residue_name)) return {};
    static const char* const kIons[] = {"ZN", "MG", "CA", "NA", "CL",  "FE", "MN", "CU", "CO", "NI",
                                        "CD", "HG", "BR", "SR", "BA",  "CS", "LI", "RB", "AL", "PT",
                                        "AU", "AG", "PB", "SE", "IOD", "K",  "F",  "I"};
    // CHARMM names of ions (atom and residue alike).
    static const char* const kCharmm[][2] = {{"CLA", "CL"}, {"SOD", "NA"}, {"POT", "K"},
                                             {"CAL", "CA"}, {"CES", "CS"}, {"LIT", "LI"},
                                             {"RUB", "RB"}, {"BAR", "BA"}, {"ZN2", "ZN"}};
    for (const char* ion : kIons)
        if (name == ion) return name == "IOD" ? "I" : name;
    for (const auto& c : kCharmm)
        if (name == c[0]) return c[1];
    return {};
}
}  // namespace

std::string ion_from_name(const std::string& atom_name, const std::string& residue_name) {
    return ion_from_upper(upper_no_spaces(atom_name), residue_name);
}

std::string element_from_name(const std::string& atom_name, const std::string& residue_name) {
    const std::string name = upper_no_spaces(atom_name);
    if (std::string ion = ion_from_upper(name, residue_name); !ion.empty()) return ion;
    std::size_t i = 0;
    while (i < name.size() && std::isdigit(static_cast<unsigned char>(name[i]))) ++i;
    if (i < name.size() && std::isalpha(static_cast<unsigned char>(name[i])))
        return std::string(1, name[i]);
    return {};
}

void check_pdb_records(const std::string& path, std::string_view bytes) {
    for_each_line(bytes, [&](std::string_view line, std::size_t number) {
        bool het = false;
        if (!is_atom_record(line, &het)) return;
        if (line.size() < 54)
            fail<IoError>(path, ":", number, ": ", het ? "HETATM" : "ATOM",
                          " record too short for its coordinates (", line.size(),
                          " characters, 54 needed)");
        double v = 0;
        for (int k = 0; k < 3; ++k) {
            const std::string_view field = line.substr(30 + 8 * static_cast<std::size_t>(k), 8);
            if (!parse_double(field, &v))
                fail<IoError>(path, ":", number, ": ", het ? "HETATM" : "ATOM",
                              " record with a non-numeric ", "xyz"[k], " coordinate in columns ",
                              31 + 8 * k, "-", 38 + 8 * k, ": '", std::string(field), "'");
            if (!std::isfinite(v))
                fail<IoError>(path, ":", number, ": absurd coordinates: ", "xyz"[k], " = '",
                              std::string(field), "' (finite values expected)");
        }
    });
}

std::string blank_invalid_pdb_charges(std::string_view bytes, std::size_t* count,
                                      std::size_t* first_line, std::string* first_field) {
    // As gemmi::read_charge (gemmi 0.5.7), which throws on these: "2+", "+2", "2", blank are
    // charges; two digits or a digit and another character are not.
    auto invalid = [](char digit, char sign) {
        if (sign >= '0' && sign <= '9') std::swap(digit, sign);
        return digit >= '0' && digit <= '9' && sign != '+' && sign != '-' && sign != '\0' &&
               !std::isspace(static_cast<unsigned char>(sign));
    };
    std::string out;
    *count = 0;
    for_each_line(bytes, [&](std::string_view line, std::size_t number) {
        bool het = false;
        if (line.size() < 79 || !is_atom_record(line, &het)) return;
        const char digit = line[78], sign = line.size() > 79 ? line[79] : ' ';
        if (!invalid(digit, sign)) return;
        if (*count == 0) {
            out.assign(bytes);
            *first_line = number;
            *first_field = std::string(line.substr(78, 2));
        }
        ++*count;
        const std::size_t at = static_cast<std::size_t>(line.data() - bytes.data()) + 78;
        out[at] = ' ';
        if (line.size() > 79) out[at + 1] = ' ';
    });
    return out;
}

std::vector<RawModel> read_pqr_text(const std::string& path, std::string_view bytes,
                                    std::size_t* fused) {
    std::vector<RawModel> models;
    for_each_line(bytes, [&](std::string_view line, std::size_t number) {
        if (starts_with_ci(line, "MODEL")) {
            RawModel m;
            const auto t = split_ws(line);
            long long n = 0;
            m.number =
                (t.size() >= 2 && parse_int(t[1], &n) && n > -1000000000LL && n < 1000000000LL)
                    ? static_cast<int>(n)
                    : static_cast<int>(models.size()) + 1;
            models.push_back(std::move(m));
            return;
        }
        bool het = false;
        if (!is_atom_record(line, &het)) return;
        auto t = split_ws(line);
        // "ATOM123456" or "HETATM12345": a large serial glued to the record name.
        std::string_view glued;
        const std::size_t rec_len = het ? 6 : 4;
        if (t[0].size() > rec_len) {
            glued = t[0].substr(rec_len);
            t[0] = t[0].substr(0, rec_len);
            t.insert(t.begin() + 1, glued);
        }
        if (t.size() != 10 && t.size() != 11)
            fail<IoError>(path, ":", number, ": PQR record with ", t.size(),
                          " fields; expected 10 or 11 (record serial name residue [chain] "
                          "resnum x y z charge radius)");
        RawAtom a;
        a.line = number;
        a.hetatm = het;
        long long serial = 0;
        if (!parse_int(t[1], &serial) || serial < -2147483647LL || serial > 2147483647LL)
            fail<IoError>(path, ":", number, ": PQR record with a bad atom serial '",
                          std::string(t[1]), "'");
        a.serial = static_cast<int>(serial);
        a.atom_name = std::string(t[2]);
        a.residue_name = std::string(t[3]);
        const bool has_chain = t.size() == 11;
        if (has_chain) a.chain = std::string(t[4]);
        std::string_view resnum = t[has_chain ? 5 : 4];
        if (!resnum.empty() && std::isalpha(static_cast<unsigned char>(resnum.back()))) {
            a.insertion_code = resnum.back();
            resnum.remove_suffix(1);
        }
        long long rn = 0;
        if (!has_chain && !parse_int(resnum, &rn)) {
            // A chain letter glued to the residue number ("A0": the number left-justified in
            // the column after the chain's, as in APBS's pbsam examples).
            std::size_t p = 0;
            while (p < resnum.size() && std::isalpha(static_cast<unsigned char>(resnum[p]))) ++p;
            if (p > 0 && p < resnum.size() && parse_int(resnum.substr(p), &rn)) {
                a.chain = std::string(resnum.substr(0, p));
                resnum.remove_prefix(p);
                if (fused) ++*fused;
            }
        }
        if (!parse_int(resnum, &rn) || rn < -2147483647LL || rn > 2147483647LL)
            fail<IoError>(path, ":", number, ": PQR record with a bad residue number '",
                          std::string(t[has_chain ? 5 : 4]), "'");
        a.residue_number = static_cast<int>(rn);
        const std::size_t f = has_chain ? 6 : 5;
        double v[5];
        static const char* const kField[] = {"x", "y", "z", "charge", "radius"};
        for (std::size_t k = 0; k < 5; ++k)
            if (!parse_double(t[f + k], &v[k]))
                fail<IoError>(path, ":", number, ": PQR record with a non-numeric ", kField[k],
                              " '", std::string(t[f + k]), "'");
        a.position = Vec3(v[0], v[1], v[2]);
        a.charge = v[3];
        a.radius = v[4];
        a.element = element_from_name(a.atom_name, a.residue_name);
        // Atoms before any MODEL record form model 1; atoms after an ENDMDL without a new
        // MODEL record stay in the last model.
        if (models.empty()) models.emplace_back();
        models.back().atoms.push_back(std::move(a));
    });
    return models;
}

}  // namespace molmra::detail
