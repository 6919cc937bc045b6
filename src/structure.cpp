// read_structure: format dispatch, validation, selection (as FreeSASA) and radii.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <map>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/structure.hpp>
#include <set>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

#include "io_detail.hpp"
#include "structure_detail.hpp"

namespace molmra {

bool detail::is_standard_amino_acid(std::string_view name) {
    static const std::unordered_set<std::string_view> kNames = {
        "ALA", "ARG", "ASN", "ASP", "CYS", "GLN", "GLU", "GLY", "HIS", "ILE", "LEU",
        "LYS", "MET", "PHE", "PRO", "SER", "THR", "TRP", "TYR", "VAL", "HID", "HIE",
        "HIP", "HSD", "HSE", "HSP", "HSH", "ASH", "GLH", "LYN", "ARN", "CYX", "CYM"};
    return kNames.count(name) != 0;
}

namespace {

constexpr double kMaxCoordinate = 1e5;  // Angstrom
constexpr double kMaxRadius = 20.0;     // Angstrom

std::string upper_trim(std::string_view s) {
    std::string o;
    for (char c : s)
        if (c != ' ' && c != '\t')
            o += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    return o;
}

std::string lower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

bool is_water(const std::string& residue) {
    static const std::unordered_set<std::string> kWaters = {"HOH", "WAT",  "H2O",  "DOD",  "D2O",
                                                            "TIP", "TIP3", "TIP4", "TIP5", "T3P",
                                                            "T4P", "TP3",  "SPC",  "SOL"};
    return kWaters.count(upper_trim(residue)) != 0;
}

bool is_hydrogen(const std::string& element) {
    return element == "H" || element == "D";
}

/// A user radii table (RadiiSet::File).
struct UserRadii {
    std::unordered_map<std::string, double> by_atom;     // "RES ATOM" and "* ATOM"
    std::unordered_map<std::string, double> by_element;  // "C"

    double find(const std::string& res, const std::string& atom, const std::string& element) const {
        if (auto it = by_atom.find(res + " " + atom); it != by_atom.end()) return it->second;
        if (auto it = by_atom.find("* " + atom); it != by_atom.end()) return it->second;
        if (auto it = by_element.find(element); it != by_element.end()) return it->second;
        return NAN;
    }
};

UserRadii read_radii_file(const std::string& path) {
    if (path.empty())
        fail<InvalidArgument>("radii: a radii table file is needed for RadiiSet::File");
    const std::string text = read_file_bytes(path);
    UserRadii u;
    std::size_t pos = 0, number = 0;
    while (pos < text.size()) {
        std::size_t nl = text.find('\n', pos);
        if (nl == std::string::npos) nl = text.size();
        std::string line = text.substr(pos, nl - pos);
        pos = nl + 1;
        ++number;
        if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
        std::vector<std::string> t;
        std::size_t i = 0;
        while (i < line.size()) {
            while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
            const std::size_t b = i;
            while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
            if (i > b) t.push_back(line.substr(b, i - b));
        }
        if (t.empty()) continue;
        if (t.size() != 2 && t.size() != 3)
            fail<IoError>(path, ":", number,
                          ": expected `RESIDUE ATOM RADIUS` or `ELEMENT RADIUS`, got ", t.size(),
                          " fields");
        double r = 0.0;
        if (io_detail::parse_double(t.back(), r) != io_detail::NumStatus::Ok || !std::isfinite(r) ||
            r <= 0 || r > kMaxRadius)
            fail<IoError>(path, ":", number, ": bad radius '", t.back(), "' (a number in (0, ",
                          kMaxRadius, "] Angstrom expected)");
        if (t.size() == 2)
            u.by_element[upper_trim(t[0])] = r;
        else
            u.by_atom[(t[0] == "*" ? std::string("*") : upper_trim(t[0])) + " " +
                      upper_trim(t[1])] = r;
    }
    if (u.by_atom.empty() && u.by_element.empty())
        fail<IoError>(path, ": no radii in the radii file");
    return u;
}

StructureFormat sniff(std::string_view bytes) {
    std::size_t i = 0;
    while (i < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[i]))) ++i;
    // mmCIF: the first non-blank, non-comment text is a data_ block header.
    while (i < bytes.size() && bytes[i] == '#') {
        while (i < bytes.size() && bytes[i] != '\n') ++i;
        while (i < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[i]))) ++i;
    }
    if (bytes.size() - i >= 5 && lower(std::string(bytes.substr(i, 5))) == "data_")
        return StructureFormat::Mmcif;
    return StructureFormat::Pdb;
}

/// Amino acids (with the Amber and CHARMM names of their protonation states), caps and
/// nucleotides: their atoms are H, C, N, O, S or P, never a two-letter element.
bool is_polymer_residue(const std::string& residue) {
    static const std::unordered_set<std::string> kCapsAndNucleotides = {
        "ACE", "NME", "NMA", "A",  "C",  "G",  "U",  "DA",
        "DC",  "DG",  "DT",  "DU", "RA", "RC", "RG", "RU"};
    const std::string r = upper_trim(residue);
    return detail::is_standard_amino_acid(r) || kCapsAndNucleotides.count(r) != 0;
}

std::string where(const std::string& path, const detail::RawAtom& a) {
    if (a.line) return detail::concat(path, ":", a.line);
    return detail::concat(path, ": atom ", a.serial);
}

std::string join(const std::vector<std::string>& v) {
    std::string s;
    for (std::size_t i = 0; i < v.size(); ++i)
        s += (i ? ", " : "") + (v[i].empty() ? std::string("(blank)") : v[i]);
    return s;
}

}  // namespace

StructureFormat structure_format_from_path(const std::string& path) {
    std::string p = lower(path);
    if (p.size() > 3 && p.ends_with(".gz")) p.resize(p.size() - 3);
    const auto dot = p.find_last_of('.');
    const auto slash = p.find_last_of('/');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash))
        return StructureFormat::Auto;
    const std::string ext = p.substr(dot + 1);
    if (ext == "pdb" || ext == "ent") return StructureFormat::Pdb;
    if (ext == "cif" || ext == "mmcif") return StructureFormat::Mmcif;
    if (ext == "pqr") return StructureFormat::Pqr;
    return StructureFormat::Auto;
}

std::string SelectionSummary::line() const {
    std::string s = detail::concat(used, " of ", read, " atoms used");
    std::vector<std::string> parts;
    auto add = [&](std::size_t n, const char* one, const char* many) {
        if (n) parts.push_back(detail::concat(n, " ", n == 1 ? one : many));
    };
    add(waters, "water", "waters");
    add(hydrogens, "hydrogen", "hydrogens");
    add(hetatm, "HETATM", "HETATM");
    add(altlocs, "alternate location", "alternate locations");
    add(other_chains, "atom of other chains", "atoms of other chains");
    add(duplicates, "duplicate atom", "duplicate atoms");
    if (parts.empty()) {
        s += " (nothing dropped)";
    } else {
        s += " (dropped: ";
        for (std::size_t i = 0; i < parts.size(); ++i) s += (i ? ", " : "") + parts[i];
        s += ")";
    }
    if (unknown_radii)
        s += detail::concat("; ", unknown_radii, unknown_radii == 1 ? " atom" : " atoms",
                            " with an element radius");
    return s;
}

Structure read_structure(const std::string& path, const ReadStructureOptions& options) {
    UserRadii user;
    if (options.radii == RadiiSet::File) user = read_radii_file(options.radii_file);
    if (options.model < 0)
        fail<InvalidArgument>(path, ": model number ", options.model,
                              " must be >= 0 (0: the first model)");

    const std::string bytes = read_file_bytes(path);
    if (bytes.empty()) fail<IoError>(path, ": empty file");
    if (bytes.find('\0') != std::string::npos)
        fail<IoError>(path, ": binary data, not a PDB, mmCIF or PQR text file");
    StructureFormat format = structure_format_from_path(path);
    // The content decides between PDB and mmCIF (a misnamed mmCIF file is still read).
    if (format == StructureFormat::Auto || format == StructureFormat::Pdb) format = sniff(bytes);

    std::vector<detail::RawModel> models;
    switch (format) {
        case StructureFormat::Pqr: {
            std::size_t fused = 0;
            models = detail::read_pqr_text(path, bytes, &fused);
            if (fused)
                log_message(options.log, LogLevel::Warning,
                            detail::concat(path, ": ", fused, fused == 1 ? " record" : " records",
                                           " with the chain glued to the residue number (e.g. "
                                           "'A0'): read as chain and number"));
            break;
        }
        case StructureFormat::Mmcif: {
            std::string repair;
            models = detail::read_with_gemmi(path, bytes, true, &repair);
            if (!repair.empty())
                log_message(options.log, LogLevel::Warning, detail::concat(path, ": ", repair));
            break;
        }
        default: {
            detail::check_pdb_records(path, bytes);
            std::size_t bad_charges = 0, first_line = 0;
            std::string first_field;
            const std::string repaired =
                detail::blank_invalid_pdb_charges(bytes, &bad_charges, &first_line, &first_field);
            if (bad_charges)
                log_message(options.log, LogLevel::Warning,
                            detail::concat(path, ":", first_line, ": '", first_field,
                                           "' in columns 79-80 is not a charge; ignoring these "
                                           "columns in ",
                                           bad_charges, bad_charges == 1 ? " record" : " records"));
            models = detail::read_with_gemmi(path, bad_charges ? repaired : bytes, false);
            break;
        }
    }
    // Two repairs of the element, counted per model:
    // - an atom name starting in column 13 without an element column (Amber and other MD
    //   files) reads as a two-letter element: "HG2 " of ARG as mercury, "CA  " as calcium;
    // - a single-atom residue named as its ion ("CA" in residue "CA", CHARMM's "CLA", "SOD",
    //   ...) whose name is aligned as an atom of carbon or another one-letter element (APBS
    //   and UHBD examples) is the ion.
    std::vector<std::size_t> element_repairs(models.size(), 0), ion_repairs(models.size(), 0);
    if (format != StructureFormat::Mmcif)
        for (std::size_t m = 0; m < models.size(); ++m)
            for (auto& a : models[m].atoms) {
                if (is_polymer_residue(a.residue_name)) {
                    if (format != StructureFormat::Pdb || a.element.size() != 2) continue;
                    const std::string e = detail::element_from_name(a.atom_name, std::string());
                    if (!e.empty() && e != a.element) {
                        a.element = e;
                        ++element_repairs[m];
                    }
                } else if (a.element.size() == 1) {  // (empty: read from the name later)
                    const std::string ion = detail::ion_from_name(a.atom_name, a.residue_name);
                    if (!ion.empty() && ion != a.element) {
                        a.element = ion;
                        ++ion_repairs[m];
                    }
                }
            }
    const bool any_atom =
        std::any_of(models.begin(), models.end(), [](const auto& m) { return !m.atoms.empty(); });
    if (!any_atom)
        fail<IoError>(path, format == StructureFormat::Mmcif
                                ? ": no atom coordinates (no _atom_site records)"
                                : ": no atom coordinates (no ATOM or HETATM records)");

    const detail::RawModel* model = nullptr;
    if (options.model == 0) {
        model = &models.front();
    } else {
        for (const auto& m : models)
            if (m.number == options.model) {
                model = &m;
                break;
            }
        if (!model) {
            std::vector<std::string> numbers;
            for (const auto& m : models) numbers.push_back(std::to_string(m.number));
            if (numbers.size() > 12)
                numbers.erase(numbers.begin() + 5, numbers.end() - 5),
                    numbers.insert(numbers.begin() + 5, "...");
            fail<InvalidArgument>(path, ": no model ", options.model, " (models: ", join(numbers),
                                  ")");
        }
    }
    if (model->atoms.empty()) fail<IoError>(path, ": model ", model->number, " has no atoms");
    if (const std::size_t n = element_repairs[static_cast<std::size_t>(model - models.data())])
        log_message(options.log, LogLevel::Warning,
                    detail::concat(path, ": ", n, n == 1 ? " atom" : " atoms",
                                   " of amino acids or nucleotides read as a two-letter element "
                                   "(atom name from column 13, no element column): using the "
                                   "first letter of the name instead"));

    if (const std::size_t n = ion_repairs[static_cast<std::size_t>(model - models.data())])
        log_message(
            options.log, LogLevel::Warning,
            detail::concat(path, ": ", n, n == 1 ? " single-atom residue" : " single-atom residues",
                           " named as an ion (e.g. CA in residue CA, CHARMM's CLA) "
                           "read as that ion, not as the element that the columns of "
                           "the atom name give"));
    const bool pqr = format == StructureFormat::Pqr;
    for (const auto& a : model->atoms) {
        const Vec3& p = a.position;
        if (!p.allFinite() || p.cwiseAbs().maxCoeff() > kMaxCoordinate) {
            char buf[160];
            std::snprintf(buf, sizeof buf, "(%g, %g, %g)", p.x(), p.y(), p.z());
            fail<IoError>(where(path, a), ": absurd coordinates ", buf, " of atom ", a.serial, " ",
                          a.atom_name, " (finite values within +-", kMaxCoordinate,
                          " Angstrom expected)");
        }
        if (pqr && options.pqr_radii && (!(a.radius >= 0) || a.radius > kMaxRadius))
            fail<IoError>(where(path, a), ": bad PQR radius ", a.radius, " of atom ", a.serial, " ",
                          a.atom_name, " (0 to ", kMaxRadius, " Angstrom expected)");
        if (pqr && !std::isfinite(a.charge))
            fail<IoError>(where(path, a), ": bad PQR charge ", a.charge, " of atom ", a.serial);
    }

    // Chains of the model, in file order.
    std::vector<std::string> model_chains;
    {
        std::unordered_set<std::string> seen;
        for (const auto& a : model->atoms)
            if (seen.insert(a.chain).second) model_chains.push_back(a.chain);
    }
    std::unordered_set<std::string> wanted;
    for (const std::string& c : options.chains) {
        if (std::find(model_chains.begin(), model_chains.end(), c) == model_chains.end())
            fail<InvalidArgument>(path, ": no chain '", c, "' in model ", model->number,
                                  " (chains: ", join(model_chains), ")");
        wanted.insert(c);
    }

    Structure s;
    s.source = path;
    s.has_charges = pqr;
    SelectionSummary& sum = s.summary;
    sum.model = model->number;
    sum.read = model->atoms.size();

    // Selection by class, then one conformer per atom among alternate locations.
    std::vector<std::size_t> kept;
    kept.reserve(model->atoms.size());
    for (std::size_t i = 0; i < model->atoms.size(); ++i) {
        const auto& a = model->atoms[i];
        const std::string element =
            a.element.empty() ? detail::element_from_name(a.atom_name, a.residue_name) : a.element;
        const bool water = is_water(a.residue_name);
        if (!wanted.empty() && !wanted.count(a.chain)) {
            ++sum.other_chains;
        } else if (water && !options.waters) {
            ++sum.waters;
        } else if (is_hydrogen(element) && !options.hydrogens) {
            ++sum.hydrogens;
        } else if (a.hetatm && !water && !options.hetatm) {
            ++sum.hetatm;
        } else {
            kept.push_back(i);
        }
    }
    // Alternates of an atom have the same name and different location letters: the letter of
    // the highest occupancy (then the first) is kept, with every atom of the group that has
    // it (atoms that share name and letter are not alternates of each other: misaligned
    // columns give every atom of a residue the same letter).
    using Key = std::tuple<std::string, int, char, std::string>;
    std::map<Key, std::size_t> best;  // key -> index into model->atoms
    for (std::size_t i : kept) {
        const auto& a = model->atoms[i];
        if (a.altloc == ' ') continue;
        const Key k{a.chain, a.residue_number, a.insertion_code, upper_trim(a.atom_name)};
        auto [it, inserted] = best.emplace(k, i);
        if (!inserted && a.altloc != model->atoms[it->second].altloc &&
            a.occupancy > model->atoms[it->second].occupancy)
            it->second = i;
    }

    std::unordered_map<std::string, Index> chain_index;
    std::set<std::string> warned;
    s.atoms.reserve(kept.size());
    for (std::size_t i : kept) {
        const auto& a = model->atoms[i];
        if (a.altloc != ' ') {
            const Key k{a.chain, a.residue_number, a.insertion_code, upper_trim(a.atom_name)};
            if (model->atoms[best.at(k)].altloc != a.altloc) {
                ++sum.altlocs;
                continue;
            }
        }
        Atom out;
        out.position = a.position;
        out.charge = pqr ? a.charge : NAN;
        out.occupancy = a.occupancy;
        out.serial = a.serial;
        out.residue_number = a.residue_number;
        out.insertion_code = a.insertion_code;
        out.altloc = a.altloc;
        out.atom_name = upper_trim(a.atom_name);
        out.residue_name = upper_trim(a.residue_name);
        out.element = a.element.empty() ? detail::element_from_name(a.atom_name, a.residue_name)
                                        : upper_trim(a.element);
        out.hetatm = a.hetatm;
        auto [cit, inserted] = chain_index.emplace(a.chain, static_cast<Index>(s.chains.size()));
        if (inserted) s.chains.push_back(a.chain);
        out.chain = cit->second;
        double r = NAN;
        if (pqr && options.pqr_radii) {
            r = a.radius;
        } else if (options.radii == RadiiSet::File) {
            r = user.find(out.residue_name, out.atom_name, out.element);
            if (std::isnan(r))
                r = atom_radius(RadiiSet::ProtOr, out.residue_name, out.atom_name, out.element);
        } else {
            r = atom_radius(options.radii, out.residue_name, out.atom_name, out.element);
        }
        if (std::isnan(r)) {
            r = fallback_radius(options.radii, out.element);
            ++sum.unknown_radii;
            const std::string type = out.residue_name + " " + out.atom_name;
            if (warned.insert(type).second) {
                char buf[48];
                std::snprintf(buf, sizeof buf, "%.2f", r);
                log_message(
                    options.log, LogLevel::Warning,
                    detail::concat(path, ": unknown atom type '", type, "' (element ",
                                   out.element.empty() ? std::string("unknown") : out.element,
                                   "): using the element radius ", buf, " A"));
            }
        }
        out.radius = r;
        s.atoms.push_back(std::move(out));
    }
    // Atoms at exactly the position of an earlier atom (files with every atom twice, such as
    // doubled CHARMM/NAMD systems): coincident balls bury each other in the surface.
    {
        std::unordered_set<std::string> seen;
        seen.reserve(s.atoms.size());
        std::size_t dropped = 0, first = 0;
        std::vector<Atom> unique;
        unique.reserve(s.atoms.size());
        for (Atom& a : s.atoms) {
            std::string key(reinterpret_cast<const char*>(a.position.data()), 3 * sizeof(double));
            if (!seen.insert(std::move(key)).second) {
                if (!dropped++) first = static_cast<std::size_t>(a.serial);
                continue;
            }
            unique.push_back(std::move(a));
        }
        s.atoms = std::move(unique);
        sum.duplicates = dropped;
        if (dropped)
            log_message(options.log, LogLevel::Warning,
                        detail::concat(path, ": ", dropped, dropped == 1 ? " atom" : " atoms",
                                       " at the same position as an earlier atom dropped (first: "
                                       "atom ",
                                       first, ")"));
    }
    sum.used = s.atoms.size();
    if (s.atoms.empty()) {
        std::string hint;
        if (sum.hetatm) hint += " --hetatm";
        if (sum.hydrogens) hint += " --hydrogens";
        if (sum.waters) hint += " --waters";
        fail<InvalidArgument>(path, ": no atoms selected: ", sum.line(),
                              hint.empty() ? std::string() : "; keep more with" + hint);
    }
    return s;
}

}  // namespace molmra
