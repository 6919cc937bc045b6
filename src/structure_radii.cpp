// Radii sets: ProtOr (FreeSASA's default), Bondi (PyMOL's), and the element fallback.
#include <cmath>
#include <molmra/structure.hpp>
#include <string_view>
#include <unordered_map>

namespace molmra {

namespace {

struct ClassRadius {
    const char* name;
    double radius;
};
struct ResidueAtoms {
    const char* residue;
    const char* atoms;  ///< space-separated "ATOM:CLASS"
};
struct ElementRadius {
    const char* element;
    double radius;
};

// ProtOr classes (Tsai et al. 1999) and radii in Angstrom, as FreeSASA 2.1.2's protor.config.
constexpr ClassRadius kProtOrClasses[] = {
    {"C3H0", 1.61}, {"C3H1", 1.76}, {"C4H1", 1.88}, {"C4H2", 1.88}, {"C4H3", 1.88}, {"N3H0", 1.64},
    {"N3H1", 1.64}, {"N3H2", 1.64}, {"N4H3", 1.64}, {"O1H0", 1.42}, {"O2H1", 1.46}, {"S2H0", 1.77},
    {"S2H1", 1.77}, {"P4H0", 1.8},  {"O2H0", 1.46}, {"O2H2", 1.46}, {"SE2H1", 1.9}, {"SE2H0", 1.9},
    {"X1H0", 1.5},  {"N2H0", 1.64}, {"N2H2", 1.64},
};
// Residue -> "ATOM:CLASS" pairs, as FreeSASA 2.1.2's protor.config.
constexpr ResidueAtoms kProtOrAtoms[] = {
    {"ALA", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H3 OXT:O2H1"},
    {"ARG",
     "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H2 CD:C4H2 NE:N3H1 CZ:C3H0 NH1:N3H2 NH2:N3H2 "
     "OXT:O2H1"},
    {"ASN", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C3H0 OD1:O1H0 ND2:N3H2 OXT:O2H1"},
    {"ASP", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C3H0 OD1:O1H0 OD2:O2H1 OXT:O2H1"},
    {"CYS", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 SG:S2H1 OXT:O2H1"},
    {"GLN", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H2 CD:C3H0 OE1:O1H0 NE2:N3H2 OXT:O2H1"},
    {"GLU", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H2 CD:C3H0 OE1:O1H0 OE2:O2H1 OXT:O2H1"},
    {"GLY", "N:N3H2 CA:C4H2 C:C3H0 O:O1H0 OXT:O2H1"},
    {"HIS",
     "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C3H0 ND1:N3H1 CD2:C3H1 CE1:C3H1 NE2:N3H1 OXT:O2H1"},
    {"ILE", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H1 CG1:C4H2 CG2:C4H3 CD1:C4H3 OXT:O2H1"},
    {"LEU", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H1 CD1:C4H3 CD2:C4H3 OXT:O2H1"},
    {"LYS", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H2 CD:C4H2 CE:C4H2 NZ:N4H3 OXT:O2H1"},
    {"MET", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H2 SD:S2H0 CE:C4H3 OXT:O2H1"},
    {"PHE",
     "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C3H0 CD1:C3H1 CD2:C3H1 CE1:C3H1 CE2:C3H1 CZ:C3H1 "
     "OXT:O2H1"},
    {"PRO", "N:N3H1 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H2 CD:C4H2 OXT:O2H1"},
    {"SER", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 OG:O2H1 OXT:O2H1"},
    {"THR", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H1 OG1:O2H1 CG2:C4H3 OXT:O2H1"},
    {"TRP",
     "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C3H0 CD1:C3H1 CD2:C3H0 NE1:N3H1 CE2:C3H0 CE3:C3H1 "
     "CZ2:C3H1 CZ3:C3H1 CH2:C3H1 OXT:O2H1"},
    {"TYR",
     "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C3H0 CD1:C3H1 CD2:C3H1 CE1:C3H1 CE2:C3H1 CZ:C3H0 "
     "OH:O2H1 OXT:O2H1"},
    {"VAL", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H1 CG1:C4H3 CG2:C4H3 OXT:O2H1"},
    {"ASX", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C3H0 XD1:X1H0 XD2:X1H0 OXT:O2H1"},
    {"GLX", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 CB:C4H2 CG:C4H2 CD:C3H0 XE1:X1H0 XE2:X1H0 OXT:O2H1"},
    {"PYL",
     "CB2:C4H3 CG2:C4H1 CD2:C4H2 CE2:C3H1 N2:N2H0 CA2:C4H1 C2:C3H0 O2:O1H0 NZ:N3H1 CE:C4H2 CD:C4H2 "
     "CG:C4H2 CB:C4H2 CA:C4H1 C:C3H0 OXT:O2H1 O:O1H0 N:N3H2"},
    {"SEC", "N:N3H2 CA:C4H1 CB:C4H2 SE:SE2H1 C:C3H0 O:O1H0 OXT:O2H1"},
    {"MSE", "N:N3H2 CA:C4H1 C:C3H0 O:O1H0 OXT:O2H1 CB:C4H2 CG:C4H2 SE:SE2H0 CE:C4H3"},
    {"HOH", "O:O2H2"},
    {"NH2", "N:N2H2"},
    {"ACE", "C:C3H1 O:O1H0 CH3:C4H3"},
    {"A",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H1 O2':O2H1 C1':C4H1 N9:N3H0 C8:C3H1 N7:N2H0 C5:C3H0 C6:C3H0 N6:N3H2 N1:N2H0 C2:C3H1 "
     "N3:N2H0 C4:C3H0"},
    {"C",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H1 O2':O2H1 C1':C4H1 N1:N3H0 C2:C3H0 O2:O1H0 N3:N2H0 C4:C3H0 N4:N3H2 C5:C3H1 C6:C3H1"},
    {"G",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H1 O2':O2H1 C1':C4H1 N9:N3H0 C8:C3H1 N7:N2H0 C5:C3H0 C6:C3H0 O6:O1H0 N1:N3H1 C2:C3H0 "
     "N2:N3H2 N3:N2H0 C4:C3H0"},
    {"I",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H1 O2':O2H1 C1':C4H1 N9:N3H0 C8:C3H1 N7:N2H0 C5:C3H0 C6:C3H0 O6:O1H0 N1:N3H1 C2:C3H1 "
     "N3:N2H0 C4:C3H0"},
    {"T",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H2 C1':C4H1 N1:N3H0 C2:C3H0 O2:O1H0 N3:N3H1 C4:C3H0 O4:O1H0 C5:C3H0 C7:C4H3 C6:C3H1"},
    {"U",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H1 O2':O2H1 C1':C4H1 N1:N3H0 C2:C3H0 O2:O1H0 N3:N3H1 C4:C3H0 O4:O1H0 C5:C3H1 C6:C3H1"},
    {"DA",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H2 C1':C4H1 N9:N3H0 C8:C3H1 N7:N2H0 C5:C3H0 C6:C3H0 N6:N3H2 N1:N2H0 C2:C3H1 N3:N2H0 "
     "C4:C3H0"},
    {"DC",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H2 C1':C4H1 N1:N3H0 C2:C3H0 O2:O1H0 N3:N2H0 C4:C3H0 N4:N3H2 C5:C3H1 C6:C3H1"},
    {"DG",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H2 C1':C4H1 N9:N3H0 C8:C3H1 N7:N2H0 C5:C3H0 C6:C3H0 O6:O1H0 N1:N3H1 C2:C3H0 N2:N3H2 "
     "N3:N2H0 C4:C3H0"},
    {"DI",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H2 C1':C4H1 N9:N3H0 C8:C3H1 N7:N2H0 C5:C3H0 C6:C3H0 O6:O1H0 N1:N3H1 C2:C3H1 N3:N2H0 "
     "C4:C3H0"},
    {"DT",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H2 C1':C4H1 N1:N3H0 C2:C3H0 O2:O1H0 N3:N3H1 C4:C3H0 O4:O1H0 C5:C3H0 C7:C4H3 C6:C3H1"},
    {"DU",
     "OP3:O2H1 P:P4H0 OP1:O1H0 OP2:O2H1 O5':O2H0 C5':C4H2 C4':C4H1 O4':O2H0 C3':C4H1 O3':O2H1 "
     "C2':C4H2 C1':C4H1 N1:N3H0 C2:C3H0 O2:O1H0 N3:N3H1 C4:C3H0 O4:O1H0 C5:C3H1 C6:C3H1"},
};

// Van der Waals radii by element that FreeSASA 2.1.2 guesses for atoms its classifier does
// not know (Mantina et al. 2009 for the main group, the rest as gemmi's elem.hpp).
constexpr ElementRadius kGuessRadii[] = {
    {"H", 1.10},  {"C", 1.70},  {"N", 1.55},  {"O", 1.52},  {"P", 1.80},  {"S", 1.80},
    {"SE", 1.90}, {"F", 1.47},  {"CL", 1.75}, {"BR", 1.83}, {"I", 1.98},  {"LI", 1.81},
    {"BE", 1.53}, {"NA", 2.27}, {"MG", 1.73}, {"K", 2.75},  {"CA", 2.31}, {"RB", 3.03},
    {"SR", 2.49}, {"CS", 3.43}, {"BA", 2.68}, {"FR", 3.48}, {"RA", 2.83}, {"SC", 2.11},
    {"TI", 1.95}, {"V", 1.06},  {"CR", 1.13}, {"MN", 1.19}, {"FE", 1.26}, {"CO", 1.13},
    {"NI", 1.63}, {"CU", 1.40}, {"ZN", 1.39}, {"Y", 1.61},  {"ZR", 1.42}, {"NB", 1.33},
    {"MO", 1.75}, {"TC", 2.00}, {"RU", 1.20}, {"RH", 1.22}, {"PD", 1.63}, {"AG", 1.72},
    {"CD", 1.58}, {"HF", 1.40}, {"TA", 1.22}, {"W", 1.26},  {"RE", 1.30}, {"OS", 1.58},
    {"IR", 1.22}, {"PT", 1.75}, {"AU", 1.66}, {"HG", 1.55}, {"AL", 1.84}, {"GA", 1.87},
    {"IN", 1.93}, {"SN", 2.17}, {"TL", 1.96}, {"PB", 2.02}, {"BI", 2.07}, {"PO", 1.97},
    {"B", 1.92},  {"SI", 2.10}, {"GE", 2.11}, {"AS", 1.85}, {"SB", 2.06}, {"TE", 2.06},
    {"AT", 2.02}, {"HE", 1.40}, {"NE", 1.54}, {"AR", 1.88}, {"KR", 2.02}, {"XE", 2.16},
    {"RN", 2.20}, {"LA", 1.83}, {"CE", 1.86}, {"PR", 1.62}, {"ND", 1.79}, {"PM", 1.76},
    {"SM", 1.74}, {"EU", 1.96}, {"GD", 1.69}, {"TB", 1.66}, {"DY", 1.63}, {"HO", 1.61},
    {"ER", 1.59}, {"TM", 1.57}, {"YB", 1.54}, {"LU", 1.53}, {"AC", 2.12}, {"TH", 1.84},
    {"PA", 1.60}, {"U", 1.86},  {"NP", 1.71}, {"PU", 1.67}, {"AM", 1.66}, {"CM", 1.65},
    {"BK", 1.64}, {"CF", 1.63}, {"ES", 1.62}, {"FM", 1.61}, {"MD", 1.60}, {"NO", 1.59},
    {"LR", 1.58},
};

// Bondi (1964) radii as PyMOL 2.5 uses them; other elements get 1.80 there.
constexpr ElementRadius kBondiRadii[] = {
    {"H", 1.20}, {"D", 1.20}, {"C", 1.70},  {"N", 1.55},  {"O", 1.52},  {"F", 1.47},
    {"P", 1.80}, {"S", 1.80}, {"CL", 1.75}, {"SE", 1.90}, {"BR", 1.85},
};
constexpr double kBondiOther = 1.80;
constexpr double kUnknownElement = 1.80;

std::string upper(std::string_view s) {
    std::string o;
    o.reserve(s.size());
    for (char c : s) {
        if (c == ' ') continue;
        o += (c >= 'a' && c <= 'z') ? static_cast<char>(c - 'a' + 'A') : c;
    }
    return o;
}

using ProtOrMap = std::unordered_map<std::string, double>;  // "RES ATOM" -> radius

const ProtOrMap& protor_map() {
    static const ProtOrMap map = [] {
        std::unordered_map<std::string, double> classes;
        for (const auto& c : kProtOrClasses) classes[c.name] = c.radius;
        ProtOrMap m;
        for (const auto& r : kProtOrAtoms) {
            std::string_view list = r.atoms;
            while (!list.empty()) {
                const std::size_t sp = list.find(' ');
                const std::string_view item = list.substr(0, sp);
                const std::size_t colon = item.find(':');
                m[std::string(r.residue) + " " + std::string(item.substr(0, colon))] =
                    classes.at(std::string(item.substr(colon + 1)));
                if (sp == std::string_view::npos) break;
                list.remove_prefix(sp + 1);
            }
        }
        return m;
    }();
    return map;
}

double lookup(const ElementRadius* begin, const ElementRadius* end, const std::string& element) {
    for (const ElementRadius* e = begin; e != end; ++e)
        if (element == e->element) return e->radius;
    return NAN;
}

}  // namespace

double atom_radius(RadiiSet set, const std::string& residue_name, const std::string& atom_name,
                   const std::string& element) {
    switch (set) {
        case RadiiSet::ProtOr: {
            const auto& m = protor_map();
            const auto it = m.find(upper(residue_name) + " " + upper(atom_name));
            return it == m.end() ? NAN : it->second;
        }
        case RadiiSet::Bondi:
            return lookup(std::begin(kBondiRadii), std::end(kBondiRadii), upper(element));
        case RadiiSet::File:
            break;
    }
    return NAN;
}

double fallback_radius(RadiiSet set, const std::string& element) {
    if (set == RadiiSet::Bondi) return kBondiOther;
    const std::string e = upper(element);
    const double r = lookup(std::begin(kGuessRadii), std::end(kGuessRadii), e == "D" ? "H" : e);
    return std::isnan(r) ? kUnknownElement : r;
}

}  // namespace molmra
