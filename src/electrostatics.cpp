// Built-in electrostatics: PARSE partial charges (table in charges_parse.inc) or formal
// charges of ionizable groups, and a screened Coulomb sum (docs/properties_electrostatics.md).
//
// Constants (CODATA 2018): e/(4 pi eps0) = 1.602176634e-19 / (4 pi 8.8541878128e-12)
// = 1.4399645e-9 V m = 14.399645 V Angstrom; kT/e at 298.15 K = 1.380649e-23 * 298.15 /
// 1.602176634e-19 = 0.025692577 V; their ratio, the potential in kT/e of a unit charge at
// 1 Angstrom in vacuum, is 560.45920 (tested in tests/test_electrostatics.cpp).
//
// The kernel: atoms of non-zero charge in structure-of-arrays float form (coordinates relative
// to their centroid), points in blocks of 64, atoms in chunks of 2048 (32 KB, in L1/L2); per
// point and chunk one Eigen array expression (SSE packets of sqrt/rsqrt, exp, division) summed
// in float and accumulated in double. OpenMP over point blocks. With a cut-off, atoms are
// sorted into a cell list of cells of half the cut-off and each point sums the contiguous
// x-runs of the 5 x 5 neighbouring rows of cells, masked by the cut-off sphere.
#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <molmra/electrostatics.hpp>
#include <molmra/error.hpp>
#include <molmra/hydrophobicity.hpp>
#include <set>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "charges_detail.hpp"
#include "structure_detail.hpp"
#include "threads.hpp"

namespace molmra {

// ---------------------------------------------------------------------------------------
// Constants
// ---------------------------------------------------------------------------------------

namespace {

void check_temperature(double t) {
    if (!(t > 0.0 && t <= 1000.0))
        fail<InvalidArgument>("electrostatics: temperature ", t, " K is out of (0, 1000]");
}

}  // namespace

double thermal_voltage(double temperature) {
    check_temperature(temperature);
    return constants::kBoltzmann * temperature / constants::kElementaryCharge;
}

double coulomb_factor(double temperature) {
    return constants::kCoulombVoltAngstrom / thermal_voltage(temperature);
}

double debye_length(double ionic_strength, double solvent_dielectric, double temperature) {
    check_temperature(temperature);
    if (!(ionic_strength >= 0.0) || !std::isfinite(ionic_strength))
        fail<InvalidArgument>("electrostatics: ionic strength ", ionic_strength,
                              " mol/L must be finite and >= 0");
    if (!(solvent_dielectric > 0.0) || !std::isfinite(solvent_dielectric))
        fail<InvalidArgument>("electrostatics: solvent dielectric ", solvent_dielectric,
                              " must be finite and > 0");
    if (ionic_strength == 0.0) return std::numeric_limits<double>::infinity();
    using namespace constants;
    // kappa^2 = 2 N_A e^2 I / (eps_r eps0 k_B T), I in mol/m^3 = 1000 * mol/L.
    const double kappa2 = 2.0 * kAvogadro * kElementaryCharge * kElementaryCharge *
                          (ionic_strength * 1000.0) /
                          (solvent_dielectric * kVacuumPermittivity * kBoltzmann * temperature);
    return 1e10 / std::sqrt(kappa2);  // metres to Angstrom
}

// ---------------------------------------------------------------------------------------
// Charges
// ---------------------------------------------------------------------------------------

namespace {

struct Residue {
    std::size_t begin = 0, end = 0;  // atom range
};

bool same_residue(const Atom& a, const Atom& b) {
    return a.chain == b.chain && a.residue_number == b.residue_number &&
           a.insertion_code == b.insertion_code && a.residue_name == b.residue_name;
}

// The standard amino acids and their protonation-state names, and the non-standard ones
// that are still amino acids for the termini rules.
bool is_amino_acid_name(std::string_view name) {
    return detail::is_standard_amino_acid(name) || name == "MSE" || name == "SEC" ||
           name == "PYL" || name == "ASX" || name == "GLX" || name == "UNK";
}

bool is_n_cap(std::string_view r) {
    return r == "ACE" || r == "FOR";
}
bool is_c_cap(std::string_view r) {
    return r == "NME" || r == "NH2" || r == "NHE";
}

bool is_water(std::string_view r) {
    return r == "HOH" || r == "WAT" || r == "H2O" || r == "DOD" || r == "D2O" || r == "TIP" ||
           r == "TIP3" || r == "SOL" || r == "SPC";
}

// Formal charges of monatomic ions by residue name (PDB chemical component ids).
const std::unordered_map<std::string_view, int>& ion_charges() {
    static const std::unordered_map<std::string_view, int> m = {
        {"LI", 1}, {"NA", 1}, {"K", 1},  {"RB", 1},  {"CS", 1},  {"CU1", 1}, {"AG", 1},
        {"MG", 2}, {"CA", 2}, {"SR", 2}, {"BA", 2},  {"ZN", 2},  {"MN", 2},  {"CO", 2},
        {"NI", 2}, {"CU", 2}, {"CD", 2}, {"HG", 2},  {"FE2", 2}, {"PB", 2},  {"FE", 3},
        {"AL", 3}, {"CR", 3}, {"F", -1}, {"CL", -1}, {"BR", -1}, {"IOD", -1}};
    return m;
}

// PARSE table (generated by scripts/charges_parse_generate.py; see charges_parse.inc).
struct ParseAtom {
    const char* residue;  // pdb2pqr force-field name: ALA, NALA, CALA, NEUTRAL-NALA, ...
    const char* atom;     // PDB v3 atom name
    double charge;        // e
    const char* link;     // hydrogen: its heavy atom; heavy atom: its parent towards CA
    bool hydrogen;
};
struct ParseAlias {
    const char* residue;  // base form, or "*" for the terminal patches
    const char* alias;
    const char* atom;
};
#include "charges_parse.inc"

struct FormAtom {
    std::string name, link;
    double charge = 0.0;
    bool hydrogen = false;
};
using Form = std::vector<FormAtom>;

// A residue's PARSE form (with its termini) and, per form atom, the index of the input atom
// of that name (the atom count if absent).
struct MappedForm {
    Form f;
    std::vector<std::size_t> at;
    bool nt = false, ct = false;
};

struct ParseTables {
    std::unordered_map<std::string, Form> forms;  // base forms; terminal forms: changes only
    std::unordered_map<std::string, std::unordered_map<std::string, std::string>> aliases;
};

const ParseTables& parse_tables() {
    static const ParseTables t = [] {
        ParseTables p;
        for (const ParseAtom& a : kParseAtoms)
            p.forms[a.residue].push_back({a.atom, a.link, a.charge, a.hydrogen});
        for (const ParseAlias& a : kParseAliases) p.aliases[a.residue][a.alias] = a.atom;
        return p;
    }();
    return t;
}

// The index of atom @p name in @p f (f.size() if it has none).
std::size_t form_slot(const Form& f, std::string_view name) {
    for (std::size_t k = 0; k < f.size(); ++k)
        if (f[k].name == name) return k;
    return f.size();
}

// The PARSE form of base residue @p base with the terminal forms @p n_form and @p c_form
// ("", "N", "NEUTRAL-N"; "", "C", "NEUTRAL-C") applied: atoms they change are replaced,
// atoms they add are appended.
Form parse_form(const std::string& base, const std::string& n_form, const std::string& c_form) {
    const ParseTables& t = parse_tables();
    Form f = t.forms.at(base);
    for (const std::string& prefix : {n_form, c_form}) {
        if (prefix.empty()) continue;
        const auto it = t.forms.find(prefix + base);
        if (it == t.forms.end()) continue;
        for (const FormAtom& a : it->second) {
            auto same = std::find_if(f.begin(), f.end(),
                                     [&](const FormAtom& b) { return b.name == a.name; });
            if (same != f.end())
                *same = a;
            else
                f.push_back(a);
        }
    }
    return f;
}

bool is_hydrogen_atom(const Atom& a) {
    if (!a.element.empty()) return a.element == "H" || a.element == "D";
    return !a.atom_name.empty() && (a.atom_name[0] == 'H' || a.atom_name[0] == 'D');
}

std::string signed_number(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%+.4g", std::abs(x) < 5e-7 ? 0.0 : x);
    return buf;
}

class ChargeAssigner {
public:
    ChargeAssigner(const Structure& s, const ChargeOptions& o) : s_(s), o_(o) {
        q_.assign(s.atoms.size(), 0.0);
    }

    std::vector<double> run(ChargeSummary& sum) {
        sum.model = o_.model;
        const auto& atoms = s_.atoms;
        std::vector<Residue> res;
        std::vector<char> ion_res;
        prepare(res, ion_res);
        for (std::size_t r = 0; r < res.size(); ++r) {
            if (ion_res[r]) {
                if (o_.ions) ion(res[r], sum);
                continue;
            }
            if (is_water(atoms[res[r].begin].residue_name)) continue;
            if (o_.model == ChargeModel::Parse) {
                const std::string base = parse_base(res[r], r);
                if (!base.empty()) {
                    parse_residue(res[r], base, r, sum);
                    continue;
                }
                unknown_residue(res[r]);
                ++sum.formal_residues;
            }
            side_chain(res[r], sum);
            if (o_.phosphates) phosphate(res[r], sum);
            if (n_flag_[r]) n_term(res[r], sum);
            if (c_flag_[r]) c_term(res[r], sum);
        }
        return std::move(q_);
    }

    // The structure with the polar hydrogens of the PARSE forms placed (see
    // add_polar_hydrogens()); each residue's new atoms follow its own.
    Structure with_hydrogens(PolarHydrogenSummary& sum) {
        std::vector<Residue> res;
        std::vector<char> ion_res;
        prepare(res, ion_res);
        Structure out = s_;
        out.atoms.clear();
        out.atoms.reserve(s_.atoms.size() * 3 / 2);
        for (std::size_t r = 0; r < res.size(); ++r) {
            out.atoms.insert(out.atoms.end(), s_.atoms.begin() + res[r].begin,
                             s_.atoms.begin() + res[r].end);
            if (ion_res[r] || has_hydrogens(res[r])) continue;
            const std::string base = parse_base(res[r], r);
            if (base.empty()) continue;
            const MappedForm m = map_form(res[r], base, r);
            std::vector<Atom> h;
            if (place_residue(res, r, m, h)) {
                out.atoms.insert(out.atoms.end(), h.begin(), h.end());
                sum.placed += h.size();
                if (!h.empty()) ++sum.residues;
            } else {
                ++sum.skipped_residues;
                sum.skipped.push_back(label(res[r]));
            }
        }
        return out;
    }

private:
    // Residues, ion residues, termini and disulfides of the structure.
    void prepare(std::vector<Residue>& res, std::vector<char>& ion_res) {
        const auto& atoms = s_.atoms;
        res.clear();
        for (std::size_t i = 0; i < atoms.size(); ++i) {
            if (res.empty() || !same_residue(atoms[res.back().begin], atoms[i]))
                res.push_back({i, i});
            res.back().end = i + 1;
        }
        // Residues of each chain in file order, without waters and ions.
        std::map<Index, std::vector<std::size_t>> chain_res;
        ion_res.assign(res.size(), 0);
        for (std::size_t r = 0; r < res.size(); ++r) {
            const Atom& a = atoms[res[r].begin];
            const std::string& name = a.residue_name;
            if (is_water(name)) continue;
            if (res[r].end - res[r].begin == 1 && ion_charges().count(name)) {
                ion_res[r] = 1;
                continue;
            }
            chain_res[a.chain].push_back(r);
        }
        n_flag_.assign(res.size(), 0);
        c_flag_.assign(res.size(), 0);
        for (const auto& [chain, list] : chain_res) termini(res, list);
        if (o_.model == ChargeModel::Parse) find_disulfides(res);
    }

    // ---- Polar hydrogens ----------------------------------------------------------------

    // Places the hydrogens of form @p m (residue @p ri) that carry a charge, on their heavy
    // atoms, from the heavy atoms bonded to those (in the residue and its file neighbours of
    // the same chain). False if one cannot be placed (then none of the residue is).
    bool place_residue(const std::vector<Residue>& res, std::size_t ri, const MappedForm& m,
                       std::vector<Atom>& out) const {
        const Form& f = m.f;
        const std::size_t none = s_.atoms.size();
        // Heavy atoms carrying a charged hydrogen, in form order.
        std::vector<std::size_t> carriers;
        for (const FormAtom& a : f) {
            if (!a.hydrogen || a.charge == 0.0) continue;
            const std::size_t k = form_slot(f, a.link);
            if (k == f.size() || m.at[k] == none) return false;
            if (std::find(carriers.begin(), carriers.end(), k) == carriers.end())
                carriers.push_back(k);
        }
        const std::size_t lo =
            ri > 0 && s_.atoms[res[ri - 1].begin].chain == s_.atoms[res[ri].begin].chain
                ? res[ri - 1].begin
                : res[ri].begin;
        const std::size_t hi = ri + 1 < res.size() && s_.atoms[res[ri + 1].begin].chain ==
                                                          s_.atoms[res[ri].begin].chain
                                   ? res[ri + 1].end
                                   : res[ri].end;
        auto bonded = [&](std::size_t x) {
            std::vector<std::size_t> nb;
            const Atom& ax = s_.atoms[x];
            for (std::size_t j = lo; j < hi; ++j) {
                const Atom& aj = s_.atoms[j];
                if (j == x || is_hydrogen_atom(aj)) continue;
                const double cut = ax.element == "S" || aj.element == "S" ? 2.2 : 1.9;
                if ((aj.position - ax.position).squaredNorm() < cut * cut) nb.push_back(j);
            }
            return nb;
        };
        for (std::size_t k : carriers) {
            const std::size_t x = m.at[k];
            std::vector<const FormAtom*> hs;
            for (const FormAtom& a : f)
                if (a.hydrogen && a.link == f[k].name) hs.push_back(&a);
            const Atom& ax = s_.atoms[x];
            const double len = ax.element == "S" ? 1.34 : ax.element == "O" ? 0.96 : 1.01;
            const std::vector<std::size_t> nb = bonded(x);
            std::vector<Vec3> dirs;
            if (!polar_hydrogen_directions(x, nb, hs.size(), bonded, dirs)) return false;
            for (std::size_t i = 0; i < hs.size(); ++i) {
                Atom h;
                h.position = ax.position + len * dirs[i];
                h.radius = 1.1;
                h.occupancy = ax.occupancy;
                h.residue_number = ax.residue_number;
                h.insertion_code = ax.insertion_code;
                h.altloc = ax.altloc;
                h.chain = ax.chain;
                h.atom_name = hs[i]->name;
                h.residue_name = ax.residue_name;
                h.element.assign(1, 'H');
                out.push_back(std::move(h));
            }
        }
        return true;
    }

    // Unit directions of @p count hydrogens on heavy atom @p x with bonded heavy atoms @p nb:
    // sp2 (two neighbours, one hydrogen: along the outer bisector; one neighbour Y, two
    // hydrogens: 120 degrees from X-Y in the plane of Y's other neighbour Z) or sp3 (one
    // neighbour, one or three hydrogens: 109.5 degrees from X-Y, staggered: anti to Z, and
    // +-120 degrees from that; two neighbours, two hydrogens: tetrahedral). A TYR OH hydrogen
    // lies in the ring plane (Z = CE1), a SER/THR/CYS one anti to CA.
    template <class Bonded>
    bool polar_hydrogen_directions(std::size_t x, const std::vector<std::size_t>& nb,
                                   std::size_t count, const Bonded& bonded,
                                   std::vector<Vec3>& dirs) const {
        const Vec3 px = s_.atoms[x].position;
        auto unit = [&](std::size_t j) { return (s_.atoms[j].position - px).normalized(); };
        const double deg = constants::kPi / 180.0;
        if (nb.size() == 2 && (count == 1 || count == 2)) {
            const Vec3 u1 = unit(nb[0]), u2 = unit(nb[1]);
            const Vec3 b = -(u1 + u2);
            const Vec3 c = u1.cross(u2);
            if (b.norm() < 1e-3 || c.norm() < 1e-3) return false;
            if (count == 1) {
                dirs.push_back(b.normalized());
            } else {
                const double half = 54.75 * deg;
                dirs.push_back(std::cos(half) * b.normalized() + std::sin(half) * c.normalized());
                dirs.push_back(std::cos(half) * b.normalized() - std::sin(half) * c.normalized());
            }
            return true;
        }
        if (nb.size() != 1 || count < 1 || count > 3) return false;
        const std::size_t y = nb[0];
        const Vec3 u = unit(y);
        // Z: a heavy atom bonded to Y other than X (the first one), for the dihedral.
        Vec3 w = Vec3::Zero();
        for (std::size_t z : bonded(y)) {
            if (z == x) continue;
            const Vec3 d = s_.atoms[z].position - s_.atoms[y].position;
            w = d - d.dot(u) * u;
            if (w.norm() > 1e-3) break;
        }
        if (w.norm() <= 1e-3) w = u.unitOrthogonal();
        w.normalize();
        const Vec3 v = u.cross(w);
        const bool sp2 = count == 2 || s_.atoms[x].residue_name == "TYR";
        const double theta = (sp2 ? 120.0 : 109.5) * deg;
        auto dir = [&](double phi) {
            return (std::cos(theta) * u + std::sin(theta) * (std::cos(phi) * w + std::sin(phi) * v))
                .normalized();
        };
        if (count == 2) {
            dirs.push_back(dir(0.0));
            dirs.push_back(dir(constants::kPi));
        } else {
            dirs.push_back(dir(constants::kPi));
            if (count == 3) {
                dirs.push_back(dir(constants::kPi / 3.0));
                dirs.push_back(dir(-constants::kPi / 3.0));
            }
        }
        return true;
    }

    const Atom* find(const Residue& r, std::string_view name) const {
        for (std::size_t i = r.begin; i < r.end; ++i)
            if (s_.atoms[i].atom_name == name) return &s_.atoms[i];
        return nullptr;
    }
    std::size_t find_index(const Residue& r, std::string_view name) const {
        for (std::size_t i = r.begin; i < r.end; ++i)
            if (s_.atoms[i].atom_name == name) return i;
        return s_.atoms.size();
    }

    std::string label(const Residue& r) const {
        const Atom& a = s_.atoms[r.begin];
        std::string chain = a.chain < s_.chains.size() ? s_.chains[a.chain] : std::string("?");
        std::string s = a.residue_name + " " + chain + " " + std::to_string(a.residue_number);
        if (a.insertion_code != ' ') s += a.insertion_code;
        return s;
    }

    void warn(const std::string& msg) const {
        log_message(o_.log, LogLevel::Warning, s_.source + ": " + msg);
    }

    bool is_amino_acid(const Residue& r) const {
        const std::string& name = s_.atoms[r.begin].residue_name;
        if (is_amino_acid_name(name)) return true;
        return find(r, "N") && find(r, "CA") && find(r, "C");
    }

    // Splits @p charge over the atoms of @p names present in @p r; counts the group in
    // @p counter. With @p optional_tail, only the first @p required names count as missing
    // (phosphate OP3 and C-terminal OXT are optional).
    void group(const Residue& r, double charge, std::initializer_list<std::string_view> names,
               const char* rule, std::size_t& counter, ChargeSummary& sum,
               bool optional_tail = false, std::size_t required = 0) {
        std::vector<std::size_t> present;
        std::string missing;
        std::size_t k = 0;
        for (std::string_view n : names) {
            const std::size_t i = find_index(r, n);
            if (i < s_.atoms.size())
                present.push_back(i);
            else if (!optional_tail || k < required)
                missing += (missing.empty() ? "" : ", ") + std::string(n);
            ++k;
        }
        const std::string what = std::string(rule) + " charge " + (charge > 0 ? "+" : "") +
                                 std::to_string(static_cast<int>(charge));
        if (present.empty()) {
            ++sum.skipped;
            warn(label(r) + ": no " + missing + " atom; its " + what + " is left out");
            return;
        }
        if (!missing.empty()) {
            ++sum.incomplete;
            std::string on;
            for (std::size_t i : present) on += (on.empty() ? "" : ", ") + s_.atoms[i].atom_name;
            warn(label(r) + ": no " + missing + " atom; its " + what + " is split over " + on);
        }
        for (std::size_t i : present) q_[i] += charge / static_cast<double>(present.size());
        sum.net_charge += charge;  // exact, unlike the sum of thirds
        ++counter;
        ++(charge > 0 ? sum.positive : sum.negative);
    }

    void side_chain(const Residue& r, ChargeSummary& sum) {
        const std::string& n = s_.atoms[r.begin].residue_name;
        if (n == "LYS") {
            group(r, 1.0, {"NZ"}, "LYS", sum.lys, sum);
        } else if (n == "ARG") {
            group(r, 1.0, {"NE", "NH1", "NH2"}, "ARG", sum.arg, sum);
        } else if (n == "ASP") {
            group(r, -1.0, {"OD1", "OD2"}, "ASP", sum.asp, sum);
        } else if (n == "GLU") {
            group(r, -1.0, {"OE1", "OE2"}, "GLU", sum.glu, sum);
        } else if ((n == "HIS" && o_.protonate_histidine) || n == "HIP" || n == "HSP" ||
                   n == "HSH") {
            group(r, 1.0, {"ND1", "NE2"}, "HIS", sum.his, sum);
        }
    }

    // A nucleotide: atom P with non-bridging oxygens of the current (OP1) or old (O1P) names.
    // A phosphodiester (two non-bridging oxygens) is -1; a terminal phosphate monoester (a
    // third one, OP3 / O3P: 5'-phosphates, phosphoserine SEP, TPO, PTR) is -2 (pKa2 ~ 6).
    void phosphate(const Residue& r, ChargeSummary& sum) {
        if (!find(r, "P")) return;
        const bool current = find(r, "OP1") || find(r, "OP2") || find(r, "OP3");
        const bool old = find(r, "O1P") || find(r, "O2P") || find(r, "O3P");
        if (current) {
            group(r, find(r, "OP3") ? -2.0 : -1.0, {"OP1", "OP2", "OP3"}, "phosphate",
                  sum.phosphates, sum, true, 2);
        } else if (old) {
            group(r, find(r, "O3P") ? -2.0 : -1.0, {"O1P", "O2P", "O3P"}, "phosphate",
                  sum.phosphates, sum, true, 2);
        } else if (find(r, "O5'") || find(r, "O3'")) {
            ++sum.skipped;
            warn(label(r) + ": no OP1, OP2 atom; its phosphate charge -1 is left out");
        }
    }

    void ion(const Residue& r, ChargeSummary& sum) {
        const int z = ion_charges().at(s_.atoms[r.begin].residue_name);
        q_[r.begin] += z;
        sum.net_charge += z;
        ++sum.ions;
        ++(z > 0 ? sum.positive : sum.negative);
    }

    void n_term(const Residue& r, ChargeSummary& sum) {
        if (o_.n_terminus) group(r, 1.0, {"N"}, "N-terminal", sum.n_termini, sum);
    }
    void c_term(const Residue& r, ChargeSummary& sum) {
        // OXT is often not modelled: then the charge is on O, without a warning.
        if (o_.c_terminus) group(r, -1.0, {"O", "OXT"}, "C-terminal", sum.c_termini, sum, true, 1);
    }

    // Marks the termini of one chain (n_flag_, c_flag_; charged or not by the options).
    void termini(const std::vector<Residue>& res, const std::vector<std::size_t>& list) {
        // Polymer residues: amino acids and caps, in file order.
        std::vector<std::size_t> poly;
        std::vector<char> amino;
        for (std::size_t r : list) {
            const std::string& name = s_.atoms[res[r].begin].residue_name;
            const bool aa = is_amino_acid(res[r]);
            if (aa || is_n_cap(name) || is_c_cap(name)) {
                poly.push_back(r);
                amino.push_back(aa);
            }
        }
        if (poly.empty()) return;
        if (amino.front()) n_flag_[poly.front()] = 1;
        if (amino.back()) c_flag_[poly.back()] = 1;
        if (!o_.termini_at_breaks) return;
        for (std::size_t k = 0; k + 1 < poly.size(); ++k) {
            if (!amino[k] || !amino[k + 1]) continue;
            const Atom* c = find(res[poly[k]], "C");
            const Atom* n = find(res[poly[k + 1]], "N");
            const bool bonded = c && n && (c->position - n->position).norm() <= 2.0;
            if (bonded) continue;
            c_flag_[poly[k]] = 1;
            n_flag_[poly[k + 1]] = 1;
        }
    }

    // ---- PARSE ----------------------------------------------------------------------

    // CYS residues whose SG is within 2.5 Angstrom of another residue's SG (disulfides).
    void find_disulfides(const std::vector<Residue>& res) {
        std::vector<std::pair<std::size_t, Vec3>> sg;
        for (std::size_t r = 0; r < res.size(); ++r) {
            const std::string& n = s_.atoms[res[r].begin].residue_name;
            if (n != "CYS" && n != "CYX") continue;
            if (const Atom* a = find(res[r], "SG")) sg.emplace_back(r, a->position);
        }
        bonded_.assign(res.size(), 0);
        for (std::size_t i = 0; i < sg.size(); ++i)
            for (std::size_t j = i + 1; j < sg.size(); ++j)
                if ((sg[i].second - sg[j].second).norm() <= 2.5)
                    bonded_[sg[i].first] = bonded_[sg[j].first] = 1;
    }

    bool has_hydrogens(const Residue& r) const {
        for (std::size_t i = r.begin; i < r.end; ++i)
            if (is_hydrogen_atom(s_.atoms[i])) return true;
        return false;
    }

    // The PARSE base form of residue @p r (index @p ri), "" if the table has none.
    std::string parse_base(const Residue& r, std::size_t ri) const {
        static const std::unordered_map<std::string_view, std::string_view> names = {
            {"ALA", "ALA"}, {"ARG", "ARG"}, {"ASN", "ASN"}, {"ASP", "ASP"}, {"CYS", "CYS"},
            {"GLN", "GLN"}, {"GLU", "GLU"}, {"GLY", "GLY"}, {"HIS", "HIS"}, {"ILE", "ILE"},
            {"LEU", "LEU"}, {"LYS", "LYS"}, {"MET", "MET"}, {"PHE", "PHE"}, {"PRO", "PRO"},
            {"SER", "SER"}, {"THR", "THR"}, {"TRP", "TRP"}, {"TYR", "TYR"}, {"VAL", "VAL"},
            {"HID", "HID"}, {"HSD", "HID"}, {"HIE", "HIE"}, {"HSE", "HIE"}, {"HIP", "HIP"},
            {"HSP", "HIP"}, {"HSH", "HIP"}, {"ASH", "ASH"}, {"GLH", "GLH"}, {"LYN", "LYN"},
            {"ARN", "AR0"}, {"CYX", "CYX"}, {"CYM", "CYM"}, {"TYM", "TYM"}, {"ACE", "ACE"},
            {"NME", "NME"}};
        const auto it = names.find(s_.atoms[r.begin].residue_name);
        if (it == names.end()) return {};
        std::string b(it->second);
        const bool h = has_hydrogens(r);
        auto has = [&](const char* n) { return find(r, n) != nullptr; };
        if (b == "HIS") {
            if (h && has("HD1") && has("HE2"))
                b = "HIP";
            else if (h && has("HD1"))
                b = "HID";
            else if (h && has("HE2"))
                b = "HIE";
            else
                b = o_.protonate_histidine ? "HIP" : his_tautomer(r);
        } else if (b == "CYS") {
            if (bonded_[ri] || (h && !has("HG"))) b = "CYX";
        } else if (h) {
            if (b == "ASP" && (has("HD2") || has("HD1")))
                b = "ASH";
            else if (b == "GLU" && (has("HE2") || has("HE1")))
                b = "GLH";
            else if (b == "LYS" && !has("HZ3"))
                b = "LYN";
            else if (b == "ARG" && !has("HE"))
                b = "AR0";
            else if (b == "TYR" && !has("HH"))
                b = "TYM";
        }
        return b;
    }

    // The neutral tautomer of HIS residue @p r without hydrogens, by pdb2pqr 3.5.2's rule
    // (aa.HIS.set_state) on hydrogen bonds found by geometry: HID if ND1 donates and does not
    // accept, HIE if NE2 donates and does not accept, HIE if ND1 only accepts, else HID.
    // A ring nitrogen donates (accepts) when an acceptor (donor) atom of another residue is
    // within 3.4 Angstrom of it and within 40 degrees of the outer bisector of its ring
    // bonds, where its hydrogen or its lone pair points. Acceptors: every O, HIS ring N;
    // donors: N other than PRO N (HIS ring N included), hydroxyl O (SER OG, THR OG1, TYR OH)
    // and water O.
    std::string his_tautomer(const Residue& r) const {
        struct Role {
            bool donor = false, acceptor = false;
        };
        auto role = [&](const char* n, const char* a, const char* b) -> Role {
            const Atom* x = find(r, n);
            const Atom* p = find(r, a);
            const Atom* q = find(r, b);
            Role out;
            if (!x || !p || !q) return out;
            const Vec3 dir = (2.0 * x->position - p->position - q->position).normalized();
            if (!grid_) grid_ = std::make_unique<AtomGrid>(s_);
            const double cos40 = std::cos(40.0 * constants::kPi / 180.0);
            grid_->for_each_within(x->position, 3.4, [&](Index i, double len) {
                if (i >= r.begin && i < r.end) return;  // the residue itself
                const Atom& o = s_.atoms[i];
                if (o.element != "O" && o.element != "N") return;
                if (len < 1e-6 || (o.position - x->position).dot(dir) < cos40 * len) return;
                const bool ring_n = (o.residue_name == "HIS" || o.residue_name == "HID" ||
                                     o.residue_name == "HIE" || o.residue_name == "HIP") &&
                                    (o.atom_name == "ND1" || o.atom_name == "NE2");
                const bool hydroxyl = o.atom_name == "OG" || o.atom_name == "OG1" ||
                                      o.atom_name == "OH" || is_water(o.residue_name);
                if (o.element == "O") {
                    out.donor = true;  // x donates to an acceptor
                    if (hydroxyl) out.acceptor = true;
                } else {
                    if (!(o.atom_name == "N" && o.residue_name == "PRO")) out.acceptor = true;
                    if (ring_n) out.donor = true;
                }
            });
            return out;
        };
        const Role d1 = role("ND1", "CG", "CE1"), e2 = role("NE2", "CD2", "CE1");
        if (d1.donor && !d1.acceptor) return "HID";
        if (e2.donor && !e2.acceptor) return "HIE";
        if (d1.acceptor && !d1.donor) return "HIE";
        return "HID";
    }

    void unknown_residue(const Residue& r) {
        const std::string& name = s_.atoms[r.begin].residue_name;
        if (!warned_residues_.insert(name).second) return;
        warn(name + " (first " + label(r) +
             "): no PARSE charges for this residue name; it gets the formal charges of "
             "ionizable groups");
    }

    // The PARSE form of residue @p r (index @p ri, base form @p base) with its termini, and
    // for each form atom the index of the input atom of that name (atoms.size() if absent;
    // unknown names are warned).
    MappedForm map_form(const Residue& r, const std::string& base, std::size_t ri) {
        MappedForm m;
        const bool cap = base == "ACE" || base == "NME";
        m.nt = !cap && n_flag_[ri];
        m.ct = !cap && c_flag_[ri];
        m.f = parse_form(base, m.nt ? (o_.n_terminus ? "N" : "NEUTRAL-N") : "",
                         m.ct ? (o_.c_terminus ? "C" : "NEUTRAL-C") : "");
        const Form& f = m.f;
        const bool nt = m.nt, ct = m.ct;
        const ParseTables& t = parse_tables();
        const auto base_alias = t.aliases.find(base);
        const auto term_alias = t.aliases.find("*");
        auto slot_of = [&](const std::string& name) { return form_slot(f, name); };
        // Input atom -> form atom.
        std::vector<std::size_t> at(f.size(), s_.atoms.size());
        const std::string& resname = s_.atoms[r.begin].residue_name;
        for (std::size_t i = r.begin; i < r.end; ++i) {
            const std::string& name = s_.atoms[i].atom_name;
            std::size_t k = slot_of(name);
            if (k == f.size() && base_alias != t.aliases.end()) {
                const auto a = base_alias->second.find(name);
                if (a != base_alias->second.end()) k = slot_of(a->second);
            }
            if (k == f.size() && (nt || ct) && term_alias != t.aliases.end()) {
                const auto a = term_alias->second.find(name);
                if (a != term_alias->second.end()) k = slot_of(a->second);
            }
            if (k < f.size() && at[k] == s_.atoms.size()) {
                at[k] = i;
            } else if (warned_atoms_.insert(resname + " " + name).second) {
                warn(label(r) + ": atom " + name + " is not in the PARSE form " + base +
                     (k < f.size() ? " (a second atom of that name)" : "") +
                     "; it gets charge 0 (reported once per residue and atom name)");
            }
        }
        m.at = std::move(at);
        return m;
    }

    // Charges residue @p r with the PARSE form of @p base.
    void parse_residue(const Residue& r, const std::string& base, std::size_t ri,
                       ChargeSummary& sum) {
        const MappedForm m = map_form(r, base, ri);
        const Form& f = m.f;
        const std::vector<std::size_t>& at = m.at;
        const bool nt = m.nt, ct = m.ct;
        auto slot_of = [&](const std::string& name) { return form_slot(f, name); };
        double net = 0.0;
        for (const FormAtom& a : f) net += a.charge;
        // Present atoms get their own charge; a missing atom's goes to the nearest present
        // heavy atom along its links (a hydrogen's heavy atom, a heavy atom's parent).
        double unplaced = 0.0;
        std::vector<std::string> missing_heavy;
        std::set<std::string> receivers;
        for (std::size_t k = 0; k < f.size(); ++k) {
            if (at[k] < s_.atoms.size()) {
                q_[at[k]] += f[k].charge;
                if (f[k].hydrogen) ++sum.hydrogens;
                continue;
            }
            if (!f[k].hydrogen && !(f[k].name == "OXT" && ct)) missing_heavy.push_back(f[k].name);
            std::size_t j = k;
            for (int hop = 0; hop < 32; ++hop) {
                const std::size_t p = f[j].link.empty() ? f.size() : slot_of(f[j].link);
                if (p == f.size()) {
                    j = f.size();
                    break;
                }
                j = p;
                if (at[j] < s_.atoms.size() && !f[j].hydrogen) break;
            }
            if (j < f.size() && at[j] < s_.atoms.size()) {
                q_[at[j]] += f[k].charge;
                if (!f[k].hydrogen) receivers.insert(f[j].name);
            } else {
                unplaced += f[k].charge;
            }
        }
        std::vector<std::size_t> heavy_present;
        for (std::size_t k = 0; k < f.size(); ++k)
            if (at[k] < s_.atoms.size() && !f[k].hydrogen) heavy_present.push_back(at[k]);
        if (heavy_present.empty()) {
            // Nothing to put the charge on (only hydrogens or unknown names): leave it out.
            for (std::size_t k = 0; k < f.size(); ++k)
                if (at[k] < s_.atoms.size()) q_[at[k]] = 0.0;
            ++sum.skipped;
            warn(label(r) + ": none of the heavy atoms of its PARSE form " + base +
                 "; its charge " + signed_number(net) + " is left out");
            return;
        }
        if (unplaced != 0.0) {
            for (std::size_t i : heavy_present)
                q_[i] += unplaced / static_cast<double>(heavy_present.size());
            receivers.insert("all atoms");
        }
        if (!missing_heavy.empty()) {
            ++sum.incomplete;
            std::string miss, on;
            for (const std::string& h : missing_heavy) miss += (miss.empty() ? "" : ", ") + h;
            for (const std::string& h : receivers) on += (on.empty() ? "" : ", ") + h;
            warn(label(r) + ": no " + miss + " atom (PARSE form " + base +
                 "); their charges are put on " + (on.empty() ? std::string("none") : on) +
                 ", the residue keeps its net charge " + signed_number(std::round(net)));
        }
        // Counts as the Formal rules would count the charged groups.
        ++sum.parse_residues;
        sum.net_charge += std::round(net);
        auto count = [&](std::size_t& c, bool positive) {
            ++c;
            ++(positive ? sum.positive : sum.negative);
        };
        if (base == "LYS") count(sum.lys, true);
        if (base == "ARG") count(sum.arg, true);
        if (base == "HIP") count(sum.his, true);
        if (base == "ASP") count(sum.asp, false);
        if (base == "GLU") count(sum.glu, false);
        if (base == "CYM" || base == "TYM") ++sum.negative;
        if (nt && o_.n_terminus) count(sum.n_termini, true);
        if (ct && o_.c_terminus) count(sum.c_termini, false);
    }

    const Structure& s_;
    const ChargeOptions& o_;
    std::vector<double> q_;
    std::vector<char> n_flag_, c_flag_, bonded_;
    mutable std::unique_ptr<AtomGrid> grid_;  // all atoms, built for the first HIS tautomer
    std::unordered_set<std::string> warned_residues_, warned_atoms_;
};

}  // namespace

const char* charge_model_name(ChargeModel model) {
    return model == ChargeModel::Parse ? "parse" : "formal";
}

ChargeModel charge_model_from_name(const std::string& name) {
    if (name == "parse") return ChargeModel::Parse;
    if (name == "formal") return ChargeModel::Formal;
    fail<InvalidArgument>("charges: unknown charge model '", name, "' (parse or formal)");
}

std::string ChargeSummary::line() const {
    std::string s;
    if (model == ChargeModel::Parse) {
        s = "PARSE charges on " + std::to_string(parse_residues) + " residues (" +
            std::to_string(formal_residues) + " by formal rules";
        if (hydrogens) s += ", " + std::to_string(hydrogens) + " hydrogens with their own charge";
        s += "), ";
    }
    s += "net charge " + signed_number(net_charge) + " e: " + std::to_string(positive) +
         " positive, " + std::to_string(negative) + " negative groups (";
    const std::pair<const char*, std::size_t> parts[] = {{"LYS", lys},
                                                         {"ARG", arg},
                                                         {"HIS", his},
                                                         {"ASP", asp},
                                                         {"GLU", glu},
                                                         {"N-terminus", n_termini},
                                                         {"C-terminus", c_termini},
                                                         {"phosphates", phosphates},
                                                         {"ions", ions}};
    bool first = true;
    for (const auto& [name, n] : parts) {
        if (!n) continue;
        s += (first ? "" : ", ") + std::to_string(n) + " " + name;
        first = false;
    }
    if (first) s += "none";
    s += ")";
    if (skipped) s += ", " + std::to_string(skipped) + " skipped";
    if (incomplete) s += ", " + std::to_string(incomplete) + " incomplete";
    return s;
}

std::vector<double> assign_charges(const Structure& structure, const ChargeOptions& options,
                                   ChargeSummary* summary) {
    ChargeSummary sum;
    ChargeAssigner a(structure, options);
    std::vector<double> q = a.run(sum);
    if (summary) *summary = sum;
    return q;
}

Structure add_polar_hydrogens(const Structure& structure, const ChargeOptions& options,
                              PolarHydrogenSummary* summary) {
    PolarHydrogenSummary sum;
    // The form choice must not warn a second time: assign_charges() on the result warns.
    ChargeOptions quiet = options;
    quiet.model = ChargeModel::Parse;
    quiet.log = {};
    Structure out = ChargeAssigner(structure, quiet).with_hydrogens(sum);
    if (sum.skipped_residues > 0) {
        std::string list;
        for (std::size_t i = 0; i < sum.skipped.size() && i < 5; ++i) {
            if (i > 0) list += ", ";
            list += sum.skipped[i];
        }
        if (sum.skipped.size() > 5) list += ", ...";
        log_message(options.log, LogLevel::Warning,
                    structure.source + ": the polar hydrogens of " +
                        std::to_string(sum.skipped_residues) + " residues (" + list +
                        ") cannot be placed (a heavy atom or a bonded neighbour is missing); "
                        "their charges stay on their heavy atoms");
    }
    if (summary) *summary = sum;
    return out;
}

std::vector<double> structure_charges(const Structure& structure, const ChargeOptions& options,
                                      ChargeSummary* summary) {
    if (structure.atoms.empty())
        fail<InvalidArgument>(structure.source, ": no atoms to take charges from");
    if (structure.has_charges) {
        std::vector<double> q(structure.atoms.size());
        for (std::size_t i = 0; i < q.size(); ++i) {
            const Atom& a = structure.atoms[i];
            if (!std::isfinite(a.charge))
                fail<InvalidArgument>(structure.source, ": atom ", a.serial, " (", a.atom_name, " ",
                                      a.residue_name, " ", a.residue_number,
                                      ") has no finite charge (", a.charge, ")");
            q[i] = a.charge;
        }
        return q;
    }
    ChargeSummary sum;
    std::vector<double> q = assign_charges(structure, options, &sum);
    if (std::all_of(q.begin(), q.end(), [](double x) { return x == 0.0; }))
        fail<InvalidArgument>(
            structure.source, ": no charges: the file has no charge column (use a PQR file)",
            options.model == ChargeModel::Parse ? ", no residue with PARSE charges" : "",
            " and no ionizable group (LYS, ARG, ASP, GLU, termini, phosphates, ions)");
    if (summary) *summary = sum;
    return q;
}

// ---------------------------------------------------------------------------------------
// Potential
// ---------------------------------------------------------------------------------------

namespace {

using ArrayF = Eigen::Array<float, Eigen::Dynamic, 1>;
using MapF = Eigen::Map<const ArrayF>;

constexpr std::size_t kPointBlock = 64;
constexpr std::size_t kAtomChunk = 2048;

// Charged atoms, structure of arrays, relative to an origin.
struct Charges {
    std::vector<float> x, y, z, q;
    std::size_t size() const { return q.size(); }
};

enum Kernel { kCoulomb = 0, kScreened = 1, kDistDep = 2, kMasked = 4 };

// Sum over atoms [b, e) of the charge term at (px, py, pz); the caller scales by
// coulomb_factor / eps.
template <int K>
float kernel_sum(const Charges& c, std::size_t b, std::size_t e, float px, float py, float pz,
                 float rmin2, float kappa, float cut2) {
    const Eigen::Index n = static_cast<Eigen::Index>(e - b);
    if (n <= 0) return 0.0f;
    const MapF X(c.x.data() + b, n), Y(c.y.data() + b, n), Z(c.z.data() + b, n),
        Q(c.q.data() + b, n);
    const auto d2 = (X - px).square() + (Y - py).square() + (Z - pz).square();
    const auto r2 = d2.max(rmin2);
    // Each branch is one fused Eigen expression (no temporaries).
    if constexpr ((K & 3) == kCoulomb) {
        const auto t = Q * r2.rsqrt();
        if constexpr ((K & kMasked) != 0)
            return (d2 < cut2).select(t, 0.0f).sum();
        else
            return t.sum();
    } else if constexpr ((K & 3) == kScreened) {
        const auto ir = r2.rsqrt();
        const auto t = Q * (-kappa * (r2 * ir)).exp() * ir;
        if constexpr ((K & kMasked) != 0)
            return (d2 < cut2).select(t, 0.0f).sum();
        else
            return t.sum();
    } else if constexpr ((K & 3) == kDistDep) {
        const auto t = Q / r2;
        if constexpr ((K & kMasked) != 0)
            return (d2 < cut2).select(t, 0.0f).sum();
        else
            return t.sum();
    } else {
        const auto ir = r2.rsqrt();
        const auto t = Q * (-kappa * (r2 * ir)).exp() * ir.square();
        if constexpr ((K & kMasked) != 0)
            return (d2 < cut2).select(t, 0.0f).sum();
        else
            return t.sum();
    }
}

// Cell list over the charged atoms (reordered into cell order).
struct Cells {
    double h = 1.0;
    Eigen::Vector3d lo = Eigen::Vector3d::Zero();
    int nx = 1, ny = 1, nz = 1, reach = 2;
    std::vector<std::size_t> start;  // nx*ny*nz + 1 offsets into the reordered atoms
    std::size_t cell(int i, int j, int k) const {
        return (static_cast<std::size_t>(k) * ny + j) * nx + i;
    }
};

// The options with DielectricModel::Auto resolved for points moved @p offset off a surface.
ElectrostaticsOptions resolve_dielectric(ElectrostaticsOptions o, double offset) {
    if (o.dielectric_model != DielectricModel::Auto) return o;
    if (offset != 0.0) {
        o.dielectric_model = DielectricModel::Constant;
        o.dielectric = 30.0;
    } else {
        o.dielectric_model = DielectricModel::DistanceDependent;
        o.dielectric = 12.0;
    }
    return o;
}

class Evaluator {
public:
    /// @p offset: how far the points are from the surface (resolves DielectricModel::Auto).
    Evaluator(const Structure& s, const std::vector<double>& charges,
              const ElectrostaticsOptions& o, double offset)
        : s_(s), o_(o) {
        check_options();
        o_ = resolve_dielectric(o_, offset);
        if (s.atoms.empty()) fail<InvalidArgument>(s.source, ": no atoms for the potential");
        if (charges.size() != s.atoms.size())
            fail<InvalidArgument>(s.source, ": ", charges.size(), " charges for ", s.atoms.size(),
                                  " atoms");
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (std::size_t i = 0; i < charges.size(); ++i) {
            const Atom& a = s.atoms[i];
            if (!std::isfinite(charges[i]))
                fail<InvalidArgument>(s.source, ": atom ", a.serial, " (", a.atom_name, " ",
                                      a.residue_name, " ", a.residue_number, ") has charge ",
                                      charges[i]);
            if (!a.position.allFinite())
                fail<InvalidArgument>(s.source, ": atom ", a.serial, " has a non-finite position");
            sum += a.position;
        }
        origin_ = sum / static_cast<double>(s.atoms.size());
        std::vector<std::size_t> idx;
        for (std::size_t i = 0; i < charges.size(); ++i)
            if (charges[i] != 0.0) idx.push_back(i);
        if (o_.cutoff > 0.0) build_cells(idx);
        c_.x.resize(idx.size());
        c_.y.resize(idx.size());
        c_.z.resize(idx.size());
        c_.q.resize(idx.size());
        for (std::size_t k = 0; k < idx.size(); ++k) {
            const Eigen::Vector3d p = s.atoms[idx[k]].position - origin_;
            c_.x[k] = static_cast<float>(p.x());
            c_.y[k] = static_cast<float>(p.y());
            c_.z[k] = static_cast<float>(p.z());
            c_.q[k] = static_cast<float>(charges[idx[k]]);
        }
        const double eps = o_.dielectric;
        scale_ = coulomb_factor(o_.temperature) / eps;
        const double lambda =
            debye_length(o_.ionic_strength, o_.solvent_dielectric, o_.temperature);
        kappa_ = std::isfinite(lambda) ? 1.0 / lambda : 0.0;
    }

    std::vector<double> run(const std::vector<Vec3>& points) {
        for (std::size_t i = 0; i < points.size(); ++i)
            if (!points[i].allFinite())
                fail<InvalidArgument>("electrostatics: point ", i, " is not finite");
        int k = kappa_ > 0.0 ? kScreened : kCoulomb;
        if (o_.dielectric_model == DielectricModel::DistanceDependent) k |= kDistDep;
        if (o_.cutoff > 0.0) k |= kMasked;
        switch (k) {
            case 0:
                return eval<0>(points);
            case 1:
                return eval<1>(points);
            case 2:
                return eval<2>(points);
            case 3:
                return eval<3>(points);
            case 4:
                return eval<4>(points);
            case 5:
                return eval<5>(points);
            case 6:
                return eval<6>(points);
            default:
                return eval<7>(points);
        }
    }

private:
    void check_options() const {
        const auto& o = o_;
        if (!(o.dielectric > 0.0) || !std::isfinite(o.dielectric))
            fail<InvalidArgument>("electrostatics: dielectric ", o.dielectric,
                                  " must be finite and > 0");
        if (!(o.ionic_strength >= 0.0 && o.ionic_strength <= 10.0))
            fail<InvalidArgument>("electrostatics: ionic strength ", o.ionic_strength,
                                  " mol/L is out of [0, 10]");
        if (!(o.min_distance > 0.0) || !std::isfinite(o.min_distance))
            fail<InvalidArgument>("electrostatics: minimum distance ", o.min_distance,
                                  " Angstrom must be finite and > 0");
        if (!(o.cutoff == 0.0 || (o.cutoff > o.min_distance && std::isfinite(o.cutoff))))
            fail<InvalidArgument>("electrostatics: cut-off ", o.cutoff,
                                  " Angstrom must be 0 (none) or above the minimum distance ",
                                  o.min_distance);
        if (!std::isfinite(o.offset) || std::abs(o.offset) > 100.0)
            fail<InvalidArgument>("electrostatics: offset ", o.offset,
                                  " Angstrom must be finite, within +-100");
        if (o.threads < 0)
            fail<InvalidArgument>("electrostatics: threads ", o.threads, " must be >= 0");
        check_temperature(o.temperature);
        debye_length(o.ionic_strength, o.solvent_dielectric, o.temperature);
    }

    void build_cells(std::vector<std::size_t>& idx) {
        Cells& g = cells_;
        Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
        Eigen::Vector3d hi = -lo;
        for (std::size_t i : idx) {
            const Eigen::Vector3d p = s_.atoms[i].position - origin_;
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
        }
        if (idx.empty()) lo = hi = Eigen::Vector3d::Zero();
        // Cells of half the cut-off, at most 2^21 of them.
        g.h = o_.cutoff / 2.0;
        const Eigen::Vector3d ext = hi - lo;
        for (;;) {
            const double n = std::floor(ext.x() / g.h + 1) * std::floor(ext.y() / g.h + 1) *
                             std::floor(ext.z() / g.h + 1);
            if (n <= double(1 << 21)) break;
            g.h *= 1.25;
        }
        g.reach = static_cast<int>(std::ceil(o_.cutoff / g.h));
        g.lo = lo;
        g.nx = static_cast<int>(ext.x() / g.h) + 1;
        g.ny = static_cast<int>(ext.y() / g.h) + 1;
        g.nz = static_cast<int>(ext.z() / g.h) + 1;
        const std::size_t ncell = static_cast<std::size_t>(g.nx) * g.ny * g.nz;
        std::vector<std::size_t> cell_of(idx.size());
        g.start.assign(ncell + 1, 0);
        for (std::size_t k = 0; k < idx.size(); ++k) {
            const Eigen::Vector3d p = s_.atoms[idx[k]].position - origin_;
            const int i = std::min(static_cast<int>((p.x() - lo.x()) / g.h), g.nx - 1);
            const int j = std::min(static_cast<int>((p.y() - lo.y()) / g.h), g.ny - 1);
            const int l = std::min(static_cast<int>((p.z() - lo.z()) / g.h), g.nz - 1);
            cell_of[k] = g.cell(i, j, l);
            ++g.start[cell_of[k] + 1];
        }
        for (std::size_t c = 0; c < ncell; ++c) g.start[c + 1] += g.start[c];
        std::vector<std::size_t> fill(g.start.begin(), g.start.end() - 1), sorted(idx.size());
        for (std::size_t k = 0; k < idx.size(); ++k) sorted[fill[cell_of[k]]++] = idx[k];
        idx = std::move(sorted);
    }

    // Potential at one point (relative to the origin).
    template <int K>
    double point_sum_cells(float px, float py, float pz, float rmin2, float kappa,
                           float cut2) const {
        const Cells& g = cells_;
        // Clamped so that the cell indices of far points stay in int range.
        const auto cell_coord = [&](float p, double lo) {
            return std::clamp((p - lo) / g.h, -1e6, 1e6);
        };
        const double fx = cell_coord(px, g.lo.x()), fy = cell_coord(py, g.lo.y()),
                     fz = cell_coord(pz, g.lo.z());
        const int cx = static_cast<int>(std::floor(fx)), cy = static_cast<int>(std::floor(fy)),
                  cz = static_cast<int>(std::floor(fz));
        const int x0 = std::max(cx - g.reach, 0), x1 = std::min(cx + g.reach, g.nx - 1);
        if (x0 > x1) return 0.0;
        const double cut = std::sqrt(static_cast<double>(cut2));
        double s = 0.0;
        for (int k = std::max(cz - g.reach, 0); k <= std::min(cz + g.reach, g.nz - 1); ++k) {
            const double dz = std::max({0.0, k - fz, fz - (k + 1)}) * g.h;
            for (int j = std::max(cy - g.reach, 0); j <= std::min(cy + g.reach, g.ny - 1); ++j) {
                const double dy = std::max({0.0, j - fy, fy - (j + 1)}) * g.h;
                if (dy * dy + dz * dz >= cut * cut) continue;
                const std::size_t b = g.start[g.cell(x0, j, k)];
                const std::size_t e = g.start[g.cell(x1, j, k) + 1];
                s += kernel_sum<K>(c_, b, e, px, py, pz, rmin2, kappa, cut2);
            }
        }
        return s;
    }

    template <int K>
    std::vector<double> eval(const std::vector<Vec3>& points) {
        const auto t0 = std::chrono::steady_clock::now();
        const std::size_t n = points.size();
        std::vector<double> phi(n, 0.0);
        const std::size_t nblocks = (n + kPointBlock - 1) / kPointBlock;
        // Small sums run on one thread: waking a team costs more than they take.
        const double work = static_cast<double>(n) * static_cast<double>(c_.size());
        const int threads = work < 1e6 ? 1
                                       : static_cast<int>(std::min<std::size_t>(
                                             detail::thread_count(o_.threads), nblocks));
        const float rmin2 = static_cast<float>(o_.min_distance * o_.min_distance);
        const float kappa = static_cast<float>(kappa_);
        const float cut2 = static_cast<float>(o_.cutoff * o_.cutoff);
        const std::size_t na = c_.size();
        std::atomic<bool> cancelled{false};
        std::atomic<std::size_t> done{0};
        if (o_.progress && !o_.progress(0.0, "electrostatics"))
            fail<Cancelled>("electrostatics: cancelled");
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
        for (std::size_t blk = 0; blk < nblocks; ++blk) {
            if (cancelled.load(std::memory_order_relaxed)) continue;
            const std::size_t vb = blk * kPointBlock, ve = std::min(n, vb + kPointBlock);
            float px[kPointBlock], py[kPointBlock], pz[kPointBlock];
            for (std::size_t v = vb; v < ve; ++v) {
                const Vec3 p = points[v] - origin_;
                px[v - vb] = static_cast<float>(p.x());
                py[v - vb] = static_cast<float>(p.y());
                pz[v - vb] = static_cast<float>(p.z());
            }
            if constexpr ((K & kMasked) != 0) {
                for (std::size_t v = vb; v < ve; ++v)
                    phi[v] =
                        point_sum_cells<K>(px[v - vb], py[v - vb], pz[v - vb], rmin2, kappa, cut2);
            } else {
                for (std::size_t ab = 0; ab < na; ab += kAtomChunk) {
                    const std::size_t ae = std::min(na, ab + kAtomChunk);
                    for (std::size_t v = vb; v < ve; ++v)
                        phi[v] += kernel_sum<K>(c_, ab, ae, px[v - vb], py[v - vb], pz[v - vb],
                                                rmin2, kappa, cut2);
                }
            }
            for (std::size_t v = vb; v < ve; ++v) phi[v] *= scale_;
            const std::size_t d = done.fetch_add(1, std::memory_order_relaxed) + 1;
            if (o_.progress && omp_get_thread_num() == 0 && d < nblocks &&
                !o_.progress(static_cast<double>(d) / static_cast<double>(nblocks),
                             "electrostatics"))
                cancelled.store(true, std::memory_order_relaxed);
        }
        if (cancelled || (o_.progress && !o_.progress(1.0, "electrostatics")))
            fail<Cancelled>("electrostatics: cancelled");
        if (o_.log) {
            const double sec =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            const double pairs = static_cast<double>(n) * static_cast<double>(na);
            char buf[200];
            std::snprintf(buf, sizeof buf,
                          "electrostatics: %zu points x %zu charged atoms in %.3f s wall (%.1f M "
                          "pairs/s, %d threads%s)",
                          n, na, sec, sec > 0 ? pairs / sec / 1e6 : 0.0, threads,
                          o_.cutoff > 0 ? ", cut-off: fewer pairs summed" : "");
            o_.log(LogLevel::Debug, buf);
        }
        return phi;
    }

    const Structure& s_;
    ElectrostaticsOptions o_;  // a copy, with DielectricModel::Auto resolved
    Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
    Charges c_;
    Cells cells_;
    double scale_ = 1.0, kappa_ = 0.0;
};

// Area-weighted outward vertex normals (zero for vertices of no face).

}  // namespace

std::vector<double> coulomb_potential(const std::vector<Vec3>& points, const Structure& structure,
                                      const std::vector<double>& charges,
                                      const ElectrostaticsOptions& options) {
    Evaluator e(structure, charges, options, 0.0);  // plain points: Auto is eps = 12 r
    return e.run(points);
}

std::vector<double> coulomb_potential(const Mesh& mesh, const Structure& structure,
                                      const std::vector<double>& charges,
                                      const ElectrostaticsOptions& options) {
    if (mesh.num_vertices() == 0)
        fail<InvalidArgument>("electrostatics: the mesh has no vertices (structure ",
                              structure.source, ")");
    Evaluator e(structure, charges, options, options.offset);
    std::vector<Vec3> pts(mesh.num_vertices());
    for (Index v = 0; v < mesh.num_vertices(); ++v) pts[v] = mesh.position(v);
    if (options.offset != 0.0) {
        const std::vector<Vec3> nrm = vertex_normals(mesh);
        for (Index v = 0; v < mesh.num_vertices(); ++v) pts[v] += options.offset * nrm[v];
    }
    return e.run(pts);
}

namespace detail {

Structure charged_structure(const Structure& structure, const ChargeOptions& options,
                            bool polar_hydrogens, const Logger& log, std::vector<double>& q) {
    ChargeSummary sum;
    PolarHydrogenSummary hs;
    const bool place =
        polar_hydrogens && !structure.has_charges && options.model == ChargeModel::Parse;
    Structure st = place ? add_polar_hydrogens(structure, options, &hs) : structure;
    q = structure_charges(st, options, &sum);
    if (place && hs.placed > 0)
        log_message(log, LogLevel::Info,
                    structure.source + ": " + std::to_string(hs.placed) +
                        " polar hydrogens placed on " + std::to_string(hs.residues) +
                        " residues for their PARSE charges");
    if (structure.has_charges) {
        double net = 0.0;
        for (double x : q) net += x;
        log_message(
            log, LogLevel::Info,
            structure.source + ": charges from the file, net charge " + signed_number(net) + " e");
        if (structure.summary.hydrogens > 0)
            log_message(log, LogLevel::Warning,
                        structure.source + ": " + std::to_string(structure.summary.hydrogens) +
                            " hydrogen atoms were not selected, so their charges are missing "
                            "(read the PQR file with hydrogens kept)");
    } else {
        log_message(log, LogLevel::Info, structure.source + ": " + sum.line());
    }
    return st;
}

}  // namespace detail

void add_coulomb_potential_attribute(Mesh& mesh, const Structure& structure,
                                     const ElectrostaticsOptions& options) {
    std::vector<double> q;
    const Structure st = detail::charged_structure(structure, options.charges,
                                                   options.polar_hydrogens, options.log, q);
    std::vector<double> phi = coulomb_potential(mesh, st, q, options);
    if (mesh.has_attribute("potential_coulomb")) mesh.remove_attribute("potential_coulomb");
    mesh.add_attribute("potential_coulomb", 1, ScalarType::Float64).data = std::move(phi);
}

}  // namespace molmra
