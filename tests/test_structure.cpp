// Structure reading: formats, selection and radii, checked against FreeSASA itself (its CLI
// writes the radius it used for every atom it kept), and every bad input.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <molmra/error.hpp>
#include <molmra/structure.hpp>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace molmra;

namespace {

const std::string kExamples = MOLMRA_EXAMPLES;
const std::string kData = std::string(MOLMRA_TEST_DATA) + "/structures";
const std::string kUbq = kExamples + "/1ubq.pdb";
const std::string kFab = kExamples + "/1a0q.pdb";
const std::string kNmr = kData + "/1d3z_2models.pdb.gz";

using test::TempDir;

std::string write_file(const TempDir& dir, const std::string& name, const std::string& text) {
    const std::string path = dir.file(name);
    std::ofstream f(path, std::ios::binary);
    f << text;
    return path;
}

std::string run(const std::string& cmd) {
    std::string out;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) return out;
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    ::pclose(p);
    return out;
}

/// The atoms FreeSASA keeps for @p path with @p flags and the radius it gives each, by atom
/// serial: `freesasa --format=pdb` writes the radius in the occupancy column (2 decimals).
std::map<int, double> freesasa_radii(const std::string& path, const std::string& flags) {
    const bool gz = path.size() > 3 && path.ends_with(".gz");
    const std::string cmd =
        (gz ? "gzip -dc '" + path + "' | freesasa " + flags + " --format=pdb 2>/dev/null"
            : "freesasa " + flags + " --format=pdb '" + path + "' 2>/dev/null");
    std::istringstream in(run(cmd));
    std::map<int, double> radii;
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind("ATOM", 0) != 0 && line.rfind("HETATM", 0) != 0) continue;
        radii[std::stoi(line.substr(6, 5))] = std::stod(line.substr(54, 6));
    }
    return radii;
}

void expect_same_as_freesasa(const std::string& path, const std::string& flags,
                             ReadStructureOptions o) {
    SCOPED_TRACE(path + " " + flags);
    const std::map<int, double> ref = freesasa_radii(path, flags);
    ASSERT_FALSE(ref.empty())
        << "freesasa gave no atoms (is it installed? scripts/install-deps.sh)";
    const Structure s = read_structure(path, o);
    std::map<int, double> ours;
    for (const Atom& a : s.atoms) ours[a.serial] = a.radius;
    ASSERT_EQ(ours.size(), s.atoms.size()) << "duplicate serials";
    EXPECT_EQ(ours.size(), ref.size());
    std::size_t missing = 0, extra = 0, radius_diff = 0;
    for (const auto& [serial, r] : ref) {
        const auto it = ours.find(serial);
        if (it == ours.end()) {
            if (++missing < 5)
                ADD_FAILURE() << "FreeSASA keeps atom " << serial << ", molmra does not";
        } else if (std::abs(it->second - r) > 0.0051) {
            if (++radius_diff < 5)
                ADD_FAILURE() << "atom " << serial << ": radius " << it->second << ", FreeSASA "
                              << r;
        }
    }
    for (const auto& [serial, r] : ours)
        if (!ref.count(serial) && ++extra < 5)
            ADD_FAILURE() << "molmra keeps atom " << serial << ", FreeSASA does not";
    EXPECT_EQ(missing, 0u);
    EXPECT_EQ(extra, 0u);
    EXPECT_EQ(radius_diff, 0u);
}

/// A PDB ATOM/HETATM line in the standard columns; @p name is the 4-column atom name.
std::string pdb_line(const char* record, int serial, const char* name, char altloc, const char* res,
                     char chain, int resnum, double x, double y, double z, double occ,
                     const char* element) {
    char buf[128];
    std::snprintf(buf, sizeof buf,
                  "%-6s%5d %-4s%c%3s %c%4d    %8.3f%8.3f%8.3f%6.2f%6.2f          %2s\n", record,
                  serial, name, altloc, res, chain, resnum, x, y, z, occ, 20.0, element);
    return buf;
}

std::vector<int> serials_of(const Structure& s) {
    std::vector<int> serials;
    for (const Atom& a : s.atoms) serials.push_back(a.serial);
    return serials;
}

template <class E>
std::string error_of(const std::string& path, const ReadStructureOptions& o = {}) {
    try {
        read_structure(path, o);
    } catch (const E& e) {
        return e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << "wrong exception type: " << e.what();
        return {};
    }
    ADD_FAILURE() << "no exception for " << path;
    return {};
}

std::size_t count_lines(const std::string& path, const std::string& prefix,
                        const std::string& resname = "") {
    std::ifstream f(path);
    std::string line;
    std::size_t n = 0;
    while (std::getline(f, line))
        if (line.rfind(prefix, 0) == 0 && (resname.empty() || line.substr(17, 3) == resname)) ++n;
    return n;
}

}  // namespace

// ---- FreeSASA agreement: selected atoms and ProtOr radii ----------------------------------------

TEST(StructureFreeSasa, UbiquitinDefaults) {
    expect_same_as_freesasa(kUbq, "", {});
}

TEST(StructureFreeSasa, FabDefaults) {
    expect_same_as_freesasa(kFab, "", {});
}

TEST(StructureFreeSasa, FabWithHetatm) {
    // FreeSASA's --hetatm keeps the waters too; molmra asks for them separately.
    ReadStructureOptions o;
    o.hetatm = true;
    o.waters = true;
    expect_same_as_freesasa(kFab, "--hetatm", o);
}

TEST(StructureFreeSasa, NmrFirstModelWithoutHydrogens) {
    expect_same_as_freesasa(kNmr, "", {});
}

TEST(StructureFreeSasa, NmrFirstModelWithHydrogens) {
    ReadStructureOptions o;
    o.hydrogens = true;
    expect_same_as_freesasa(kNmr, "--hydrogen", o);
}

// ---- Selection --------------------------------------------------------------------------------

TEST(StructureSelection, UbiquitinSummary) {
    const Structure s = read_structure(kUbq);
    EXPECT_EQ(s.summary.read, count_lines(kUbq, "ATOM") + count_lines(kUbq, "HETATM"));
    EXPECT_EQ(s.summary.waters, count_lines(kUbq, "HETATM", "HOH"));
    EXPECT_EQ(s.summary.used, count_lines(kUbq, "ATOM"));
    EXPECT_EQ(s.summary.read, 660u);
    EXPECT_EQ(s.summary.used, 602u);
    EXPECT_EQ(s.summary.line(), "602 of 660 atoms used (dropped: 58 waters)");
    ASSERT_EQ(s.chains, std::vector<std::string>{"A"});
    EXPECT_FALSE(s.has_charges);
    EXPECT_TRUE(std::isnan(s.atoms[0].charge));
    // The first atom as written in the file.
    EXPECT_EQ(s.atoms[0].serial, 1);
    EXPECT_EQ(s.atoms[0].atom_name, "N");
    EXPECT_EQ(s.atoms[0].residue_name, "MET");
    EXPECT_EQ(s.atoms[0].residue_number, 1);
    EXPECT_EQ(s.atoms[0].element, "N");
    EXPECT_NEAR(s.atoms[0].position.x(), 27.340, 1e-9);
    EXPECT_NEAR(s.atoms[0].position.y(), 24.430, 1e-9);
    EXPECT_NEAR(s.atoms[0].position.z(), 2.614, 1e-9);

    ReadStructureOptions w;
    w.waters = true;
    const Structure sw = read_structure(kUbq, w);
    EXPECT_EQ(sw.summary.used, 660u);
    EXPECT_EQ(sw.summary.line(), "660 of 660 atoms used (nothing dropped)");
}

TEST(StructureSelection, FabClassesAndChains) {
    const Structure s = read_structure(kFab);
    // examples/README.md: 3,183 protein atoms, 23 hapten atoms, 3 Zn, 92 waters.
    EXPECT_EQ(s.summary.read, 3301u);
    EXPECT_EQ(s.summary.used, 3183u);
    EXPECT_EQ(s.summary.waters, 92u);
    EXPECT_EQ(s.summary.hetatm, 26u);
    EXPECT_EQ(s.summary.hydrogens, 0u);
    EXPECT_EQ(s.summary.read, s.summary.used + s.summary.waters + s.summary.hetatm +
                                  s.summary.hydrogens + s.summary.altlocs + s.summary.other_chains +
                                  s.summary.duplicates);
    EXPECT_EQ(s.chains, (std::vector<std::string>{"L", "H"}));

    ReadStructureOptions h;
    h.chains = {"H"};
    const Structure sh = read_structure(kFab, h);
    ASSERT_EQ(sh.chains, std::vector<std::string>{"H"});
    std::size_t in_h = 0;
    for (const Atom& a : s.atoms) in_h += s.chains[a.chain] == "H";
    EXPECT_EQ(sh.summary.used, in_h);
    EXPECT_GT(sh.summary.other_chains, 0u);
    for (const Atom& a : sh.atoms) EXPECT_EQ(a.chain, 0u);
    EXPECT_NE(sh.summary.line().find("atoms of other chains"), std::string::npos);

    ReadStructureOptions both;
    both.chains = {"H", "L"};
    EXPECT_EQ(read_structure(kFab, both).summary.used, 3183u);
}

TEST(StructureSelection, HetatmKeepsLigandsWithWarningsOncePerType) {
    std::vector<std::string> warnings;
    ReadStructureOptions o;
    o.hetatm = true;
    o.log = [&](LogLevel level, std::string_view m) {
        if (level == LogLevel::Warning) warnings.emplace_back(m);
    };
    const Structure s = read_structure(kFab, o);
    EXPECT_EQ(s.summary.used, 3183u + 26u);
    EXPECT_EQ(s.summary.unknown_radii, 26u);  // HEP and ZN are not in ProtOr
    std::set<std::string> types;
    for (const Atom& a : s.atoms)
        if (a.hetatm) types.insert(a.residue_name + " " + a.atom_name);
    EXPECT_EQ(warnings.size(), types.size());  // 23 HEP atom names + ZN
    for (const Atom& a : s.atoms) {
        if (a.residue_name == "ZN") {
            EXPECT_DOUBLE_EQ(a.radius, 1.39);
        }
    }
    ASSERT_FALSE(warnings.empty());
    EXPECT_NE(warnings[0].find("1a0q.pdb"), std::string::npos);
}

TEST(StructureSelection, ModelsAndHydrogens) {
    const Structure m1 = read_structure(kNmr);
    EXPECT_EQ(m1.summary.model, 1);
    EXPECT_GT(m1.summary.hydrogens, 0u);
    EXPECT_EQ(m1.summary.read, m1.summary.used + m1.summary.hydrogens);
    for (const Atom& a : m1.atoms) EXPECT_NE(a.element, "H");
    ReadStructureOptions o;
    o.model = 2;
    const Structure m2 = read_structure(kNmr, o);
    EXPECT_EQ(m2.summary.model, 2);
    ASSERT_EQ(m2.atoms.size(), m1.atoms.size());
    double moved = 0;
    for (std::size_t i = 0; i < m1.atoms.size(); ++i) {
        EXPECT_EQ(m1.atoms[i].atom_name, m2.atoms[i].atom_name);
        moved = std::max(moved, (m1.atoms[i].position - m2.atoms[i].position).norm());
    }
    EXPECT_GT(moved, 0.1);  // a different conformer of the ensemble
    o.model = 1;
    EXPECT_EQ(read_structure(kNmr, o).atoms[0].position, m1.atoms[0].position);
}

TEST(StructureSelection, AltlocHighestOccupancyThenFirst) {
    TempDir dir;
    std::string pdb;
    pdb += pdb_line("ATOM", 1, " N  ", ' ', "SER", 'A', 1, 0, 0, 0, 1.0, "N");
    pdb += pdb_line("ATOM", 2, " CA ", 'A', "SER", 'A', 1, 1, 0, 0, 0.40, "C");
    pdb += pdb_line("ATOM", 3, " CA ", 'B', "SER", 'A', 1, 1, 1, 0, 0.60, "C");
    pdb += pdb_line("ATOM", 4, " OG ", 'A', "SER", 'A', 1, 2, 0, 0, 0.50, "O");
    pdb += pdb_line("ATOM", 5, " OG ", 'B', "SER", 'A', 1, 2, 1, 0, 0.50, "O");
    pdb += pdb_line("ATOM", 6, " CB ", 'A', "SER", 'A', 1, 3, 0, 0, 0.30, "C");
    pdb += pdb_line("ATOM", 7, " CB ", 'B', "SER", 'A', 1, 3, 1, 0, 0.30, "C");
    pdb += pdb_line("ATOM", 8, " CB ", 'C', "SER", 'A', 1, 3, 2, 0, 0.40, "C");
    pdb += pdb_line("ATOM", 9, " H  ", ' ', "SER", 'A', 1, 4, 0, 0, 1.0, "H");
    const Structure s = read_structure(write_file(dir, "alt.pdb", pdb));
    const std::vector<int> serials = serials_of(s);
    EXPECT_EQ(serials, (std::vector<int>{1, 3, 4, 8}));
    EXPECT_EQ(s.summary.altlocs, 4u);
    EXPECT_EQ(s.summary.hydrogens, 1u);
    EXPECT_EQ(s.summary.read, 9u);
    EXPECT_EQ(s.atoms[1].altloc, 'B');
    EXPECT_EQ(s.summary.line(), "4 of 9 atoms used (dropped: 1 hydrogen, 4 alternate locations)");
}

// Ions named as their residue, with the name aligned as carbon and no element column (APBS
// and UHBD examples: " CA " in residue " CA"; CHARMM's CLA, SOD): read as the ion, with a
// warning; the C-alpha of an amino acid stays carbon.
TEST(StructureSelection, IonsNamedAsTheirResidue) {
    TempDir dir;
    std::string pdb;
    pdb += pdb_line("ATOM", 1, " CA ", ' ', "ALA", 'A', 1, 0, 0, 0, 1.0, "");
    pdb += pdb_line("ATOM", 2, " CA ", ' ', " CA", 'A', 2, 5, 0, 0, 1.0, "");
    pdb += pdb_line("ATOM", 3, " CLA", ' ', "CLA", 'A', 3, 10, 0, 0, 1.0, "");
    pdb += pdb_line("ATOM", 4, " SOD", ' ', "SOD", 'A', 4, 15, 0, 0, 1.0, "");
    std::vector<std::string> warnings;
    ReadStructureOptions ro;
    ro.log = [&](LogLevel level, std::string_view m) {
        if (level == LogLevel::Warning) warnings.emplace_back(m);
    };
    const Structure s = read_structure(write_file(dir, "ions.pdb", pdb), ro);
    ASSERT_EQ(s.atoms.size(), 4u);
    EXPECT_EQ(s.atoms[0].element, "C");
    EXPECT_EQ(s.atoms[1].element, "CA");
    EXPECT_EQ(s.atoms[2].element, "CL");
    EXPECT_EQ(s.atoms[3].element, "NA");
    bool told = false;
    for (const std::string& w : warnings)
        told = told || w.find("3 single-atom residues") != std::string::npos;
    EXPECT_TRUE(told);
}

// Atoms that share name and location letter are not alternates of one another (found in an
// APBS example whose residue name is shifted into the location column: every atom has 'A').
// All are kept; only a different letter is an alternate.
TEST(StructureSelection, SameLetterIsNotAnAlternate) {
    TempDir dir;
    std::string pdb;
    pdb += pdb_line("ATOM", 1, " C  ", 'A', "LK ", ' ', 1, 0, 0, 0, 0.0, "C");
    pdb += pdb_line("ATOM", 2, " C  ", 'A', "LK ", ' ', 1, 1.5, 0, 0, 0.0, "C");
    pdb += pdb_line("ATOM", 3, " C  ", 'A', "LK ", ' ', 1, 3, 0, 0, 0.0, "C");
    pdb += pdb_line("ATOM", 4, " O  ", 'A', "LK ", ' ', 1, 4, 0, 0, 0.4, "O");
    pdb += pdb_line("ATOM", 5, " O  ", 'B', "LK ", ' ', 1, 4, 1, 0, 0.6, "O");
    const Structure s = read_structure(write_file(dir, "same.pdb", pdb));
    const std::vector<int> serials = serials_of(s);
    EXPECT_EQ(serials, (std::vector<int>{1, 2, 3, 5}));
    EXPECT_EQ(s.summary.altlocs, 1u);
}

TEST(StructureSelection, DuplicateAtomsDroppedCountedAndWarned) {
    TempDir dir;
    std::string pdb;
    pdb += pdb_line("ATOM", 1, " N  ", ' ', "SER", 'A', 1, 0, 0, 0, 1.0, "N");
    pdb += pdb_line("ATOM", 2, " CA ", ' ', "SER", 'A', 1, 1.5, 0, 0, 1.0, "C");
    pdb += pdb_line("ATOM", 3, " N  ", ' ', "SER", 'A', 1, 0, 0, 0, 1.0, "N");    // copy of 1
    pdb += pdb_line("ATOM", 4, " CA ", ' ', "SER", 'A', 1, 1.5, 0, 0, 1.0, "C");  // copy of 2
    pdb += pdb_line("ATOM", 5, " C  ", ' ', "SER", 'A', 1, 2.5, 1, 0, 1.0, "C");
    std::vector<std::string> warnings;
    ReadStructureOptions o;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    const Structure s = read_structure(write_file(dir, "dup.pdb", pdb), o);
    const std::vector<int> serials = serials_of(s);
    EXPECT_EQ(serials, (std::vector<int>{1, 2, 5}));
    EXPECT_EQ(s.summary.duplicates, 2u);
    EXPECT_EQ(s.summary.read, s.summary.used + s.summary.duplicates);
    EXPECT_EQ(s.summary.line(), "3 of 5 atoms used (dropped: 2 duplicate atoms)");
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("2 atoms at the same position"), std::string::npos);
    EXPECT_NE(warnings[0].find("first: atom 3"), std::string::npos);
}

// ---- Radii ------------------------------------------------------------------------------------

TEST(StructureRadii, ProtOrClasses) {
    // notes.md section 3: C3H0 1.61, C3H1 1.76, C4Hn 1.88, N 1.64, O1H0 1.42, O2H1 1.46, S 1.77,
    // P 1.80, Se 1.90.
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "GLY", "C", "C"), 1.61);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "PHE", "CZ", "C"), 1.76);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "ALA", "CB", "C"), 1.88);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "GLY", "CA", "C"), 1.88);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "LYS", "NZ", "N"), 1.64);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "ASP", "OD1", "O"), 1.42);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "SER", "OG", "O"), 1.46);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "MET", "SD", "S"), 1.77);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "DA", "P", "P"), 1.80);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "MSE", "SE", "SE"), 1.90);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "HOH", "O", "O"), 1.46);
    EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::ProtOr, "ala", "cb", "c"), 1.88);  // case-insensitive
    EXPECT_TRUE(std::isnan(atom_radius(RadiiSet::ProtOr, "HEP", "C1", "C")));
    EXPECT_TRUE(std::isnan(atom_radius(RadiiSet::ProtOr, "ALA", "HB1", "H")));
    EXPECT_TRUE(std::isnan(atom_radius(RadiiSet::File, "ALA", "CB", "C")));
    // FreeSASA's element guesses.
    EXPECT_DOUBLE_EQ(fallback_radius(RadiiSet::ProtOr, "C"), 1.70);
    EXPECT_DOUBLE_EQ(fallback_radius(RadiiSet::ProtOr, "H"), 1.10);
    EXPECT_DOUBLE_EQ(fallback_radius(RadiiSet::ProtOr, "ZN"), 1.39);
    EXPECT_DOUBLE_EQ(fallback_radius(RadiiSet::ProtOr, "Zn"), 1.39);
    EXPECT_DOUBLE_EQ(fallback_radius(RadiiSet::ProtOr, "QQ"), 1.80);
}

TEST(StructureRadii, BondiAsPyMol) {
    // notes.md section 3: H 1.20, C 1.70, N 1.55, O 1.52, F 1.47, P 1.80, S 1.80, Cl 1.75, Se 1.90,
    // Br 1.85, other 1.80.
    const std::map<std::string, double> bondi = {
        {"H", 1.20}, {"C", 1.70},  {"N", 1.55},  {"O", 1.52},  {"F", 1.47}, {"P", 1.80},
        {"S", 1.80}, {"CL", 1.75}, {"Cl", 1.75}, {"SE", 1.90}, {"BR", 1.85}};
    for (const auto& [e, r] : bondi)
        EXPECT_DOUBLE_EQ(atom_radius(RadiiSet::Bondi, "XXX", "X1", e), r) << e;
    EXPECT_TRUE(std::isnan(atom_radius(RadiiSet::Bondi, "ZN", "ZN", "ZN")));
    EXPECT_DOUBLE_EQ(fallback_radius(RadiiSet::Bondi, "ZN"), 1.80);

    ReadStructureOptions o;
    o.radii = RadiiSet::Bondi;
    const Structure s = read_structure(kUbq, o);
    ASSERT_EQ(s.atoms.size(), 602u);
    for (const Atom& a : s.atoms) EXPECT_DOUBLE_EQ(a.radius, bondi.at(a.element)) << a.serial;
}

TEST(StructureRadii, UserTable) {
    TempDir dir;
    const std::string table = write_file(dir, "radii.txt",
                                         "# user radii\n"
                                         "ALA CB 3.0   # residue and atom\n"
                                         "* CA 2.5\n"
                                         "C 1.9\n"
                                         "n 1.1\n\n"
                                         "O 1.2\n");
    ReadStructureOptions o;
    o.radii = RadiiSet::File;
    o.radii_file = table;
    const Structure s = read_structure(kUbq, o);
    for (const Atom& a : s.atoms) {
        double expect = 0;
        if (a.residue_name == "ALA" && a.atom_name == "CB")
            expect = 3.0;
        else if (a.atom_name == "CA")
            expect = 2.5;
        else if (a.element == "C")
            expect = 1.9;
        else if (a.element == "N")
            expect = 1.1;
        else if (a.element == "O")
            expect = 1.2;
        else
            expect = atom_radius(RadiiSet::ProtOr, a.residue_name, a.atom_name, a.element);  // S
        EXPECT_DOUBLE_EQ(a.radius, expect) << a.residue_name << " " << a.atom_name;
    }
    o.radii_file = write_file(dir, "bad.txt", "C 1.7\nALA CB x\n");
    const std::string e = error_of<IoError>(kUbq, o);
    EXPECT_NE(e.find("bad.txt:2"), std::string::npos) << e;
    o.radii_file = write_file(dir, "neg.txt", "C -1\n");
    EXPECT_NE(error_of<IoError>(kUbq, o).find("neg.txt:1"), std::string::npos);
    o.radii_file = write_file(dir, "many.txt", "ALA CB 1.0 2.0\n");
    EXPECT_NE(error_of<IoError>(kUbq, o).find("many.txt:1"), std::string::npos);
    o.radii_file = dir.file("none.txt");
    EXPECT_NE(error_of<IoError>(kUbq, o).find("none.txt"), std::string::npos);
}

// ---- Formats ----------------------------------------------------------------------------------

TEST(StructureFormats, MmcifGivesTheSameAtomsAsPdb) {
    // tests/data/structures/1ubq.cif: `gemmi convert` of examples/1ubq.pdb. The conversion
    // renumbers the atoms after the TER record (the waters), so serials are compared for the
    // protein atoms only.
    for (bool waters : {false, true}) {
        ReadStructureOptions o;
        o.waters = waters;
        const Structure p = read_structure(kUbq, o);
        const Structure c = read_structure(kData + "/1ubq.cif", o);
        ASSERT_EQ(p.atoms.size(), c.atoms.size());
        EXPECT_EQ(c.summary.read, 660u);
        EXPECT_EQ(c.chains, p.chains);
        for (std::size_t i = 0; i < p.atoms.size(); ++i) {
            const Atom &a = p.atoms[i], &b = c.atoms[i];
            if (a.residue_name != "HOH") {
                EXPECT_EQ(a.serial, b.serial);
            }
            EXPECT_EQ(a.atom_name, b.atom_name);
            EXPECT_EQ(a.residue_name, b.residue_name);
            EXPECT_EQ(a.residue_number, b.residue_number);
            EXPECT_EQ(a.element, b.element);
            EXPECT_EQ(a.hetatm, b.hetatm) << a.serial;
            EXPECT_LT((a.position - b.position).norm(), 1e-9);
            EXPECT_DOUBLE_EQ(a.radius, b.radius);
        }
    }
}

// An mmCIF file with a malformed category that the atoms do not need (_struct_ref without
// its db_code, which gemmi's structure builder indexes): the same atoms, from the atom
// categories alone, with a warning naming the file.
TEST(StructureFormats, MmcifMalformedOtherCategoryIsWarnedAndSkipped) {
    TempDir dir;
    std::ifstream in(kData + "/1ubq.cif");
    std::string text, line;
    while (std::getline(in, line))
        if (line.rfind("_struct_ref.db_code", 0) != 0) text += line + "\n";
    const std::string path = write_file(dir, "no_db_code.cif", text);
    std::vector<std::string> warnings;
    ReadStructureOptions o;
    o.log = [&](LogLevel level, std::string_view m) {
        if (level == LogLevel::Warning) warnings.emplace_back(m);
    };
    const Structure c = read_structure(path, o);
    const Structure full = read_structure(kData + "/1ubq.cif");
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find(path), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[0].find("_atom_site alone"), std::string::npos) << warnings[0];
    ASSERT_EQ(c.atoms.size(), full.atoms.size());
    EXPECT_EQ(c.summary.read, full.summary.read);
    EXPECT_EQ(c.chains, full.chains);
    for (std::size_t i = 0; i < c.atoms.size(); ++i) {
        EXPECT_EQ(c.atoms[i].serial, full.atoms[i].serial);
        EXPECT_EQ(c.atoms[i].residue_name, full.atoms[i].residue_name);
        EXPECT_EQ(c.atoms[i].position, full.atoms[i].position);
    }
    // Without _atom_site's coordinates nothing can be read: an error naming the file.
    std::string no_atoms;
    for (std::size_t q = 0; q < text.size();) {
        const std::size_t e = text.find('\n', q);
        const std::string l = text.substr(q, e - q);
        if (l.rfind("_atom_site.Cartn_x", 0) != 0) no_atoms += l + "\n";
        q = e + 1;
    }
    const std::string bad = write_file(dir, "no_x.cif", no_atoms);
    try {
        (void)read_structure(bad);
        ADD_FAILURE() << "no error";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
}

TEST(StructureFormats, GzipAndContentSniffing) {
    TempDir dir;
    const std::string gz = dir.file("ubq.pdb.gz");
    ASSERT_EQ(std::system(("gzip -c '" + kUbq + "' > '" + gz + "'").c_str()), 0);
    const std::string plain_noext = dir.file("ubq_structure");
    fs::copy_file(kUbq, plain_noext);
    const std::string cif_noext = dir.file("ubq_cif_structure.gz");
    ASSERT_EQ(std::system(("gzip -c '" + kData + "/1ubq.cif' > '" + cif_noext + "'").c_str()), 0);
    const std::string misnamed = dir.file("really_cif.pdb");
    fs::copy_file(kData + "/1ubq.cif", misnamed);
    const Structure a = read_structure(kUbq);
    for (const std::string& path : {gz, plain_noext, cif_noext, misnamed}) {
        const Structure b = read_structure(path);
        ASSERT_EQ(a.atoms.size(), b.atoms.size()) << path;
        for (std::size_t i = 0; i < a.atoms.size(); ++i) {
            EXPECT_EQ(a.atoms[i].serial, b.atoms[i].serial);
            EXPECT_EQ(a.atoms[i].position, b.atoms[i].position);
        }
        EXPECT_EQ(b.source, path);
    }
    EXPECT_EQ(structure_format_from_path("x.PDB.gz"), StructureFormat::Pdb);
    EXPECT_EQ(structure_format_from_path("x.ent"), StructureFormat::Pdb);
    EXPECT_EQ(structure_format_from_path("x.mmcif"), StructureFormat::Mmcif);
    EXPECT_EQ(structure_format_from_path("x.cif.gz"), StructureFormat::Mmcif);
    EXPECT_EQ(structure_format_from_path("x.pqr"), StructureFormat::Pqr);
    EXPECT_EQ(structure_format_from_path("dir.pdb/x"), StructureFormat::Auto);
}

// A chain letter glued to the residue number ("CHG A0", APBS's pbsam-gly examples) is read as
// chain and number, with a warning; a number that is not one after its letters stays an error.
TEST(StructureFormats, PqrChainGluedToResidueNumber) {
    TempDir dir;
    const std::string pqr =
        "ATOM      0  C   CHG A0          -3.743   1.181  -1.978 -0.1550  1.8700\n"
        "ATOM      1  C   CHG A0          -2.243   1.181  -1.978  0.6500  1.8700\n"
        "ATOM      2  C   CHG B12          0.000   3.000   0.000  0.1000  1.5000\n";
    std::vector<std::string> warnings;
    ReadStructureOptions o;
    o.log = [&](LogLevel level, std::string_view m) {
        if (level == LogLevel::Warning) warnings.emplace_back(m);
    };
    const Structure s = read_structure(write_file(dir, "glued.pqr", pqr), o);
    ASSERT_EQ(s.atoms.size(), 3u);
    EXPECT_EQ(s.chains[s.atoms[0].chain], "A");
    EXPECT_EQ(s.atoms[0].residue_number, 0);
    EXPECT_EQ(s.chains[s.atoms[2].chain], "B");
    EXPECT_EQ(s.atoms[2].residue_number, 12);
    EXPECT_DOUBLE_EQ(s.atoms[2].radius, 1.5);
    ASSERT_FALSE(warnings.empty());
    EXPECT_NE(warnings[0].find("3 records with the chain glued"), std::string::npos) << warnings[0];
    const std::string e =
        error_of<IoError>(write_file(dir, "bad.pqr", "ATOM 2 CA MET A1x2 1.0 2.0 3.0 0.1 1.9\n"));
    EXPECT_NE(e.find("bad residue number"), std::string::npos) << e;
}

TEST(StructureFormats, PqrChargesAndRadii) {
    // tests/data/structures/1ubq.pqr.gz: pdb2pqr --ff=PARSE --keep-chain of examples/1ubq.pdb
    // (hydrogens added): 1231 ATOM records, 174 HETATM records (58 waters with their hydrogens).
    const std::string pqr = kData + "/1ubq.pqr.gz";
    ReadStructureOptions all;
    all.hydrogens = true;
    const Structure s = read_structure(pqr, all);
    EXPECT_TRUE(s.has_charges);
    EXPECT_EQ(s.summary.read, 1231u + 174u);
    EXPECT_EQ(s.summary.waters, 174u);
    EXPECT_EQ(s.summary.used, 1231u);
    double total = 0;
    for (const Atom& a : s.atoms) total += a.charge;
    EXPECT_NEAR(total, std::round(total), 1e-3);  // a protein's net charge is an integer
    // First record: "ATOM      1  N   MET A   1      27.340  24.430   2.614 -0.3200 2.0000".
    EXPECT_EQ(s.atoms[0].atom_name, "N");
    EXPECT_EQ(s.chains[s.atoms[0].chain], "A");
    EXPECT_DOUBLE_EQ(s.atoms[0].charge, -0.32);
    EXPECT_DOUBLE_EQ(s.atoms[0].radius, 2.0);
    EXPECT_EQ(s.atoms[0].position, Vec3(27.340, 24.430, 2.614));

    // Without hydrogens: the heavy atoms of the PDB entry, same places.
    const Structure heavy = read_structure(pqr);
    const Structure pdb = read_structure(kUbq);
    ASSERT_EQ(heavy.atoms.size(), pdb.atoms.size());
    EXPECT_EQ(heavy.summary.hydrogens, 1231u - 602u);
    std::map<std::pair<int, std::string>, Vec3> where;
    for (const Atom& a : pdb.atoms) where[{a.residue_number, a.atom_name}] = a.position;
    for (const Atom& a : heavy.atoms) {
        const auto it = where.find({a.residue_number, a.atom_name});
        ASSERT_NE(it, where.end()) << a.residue_number << " " << a.atom_name;
        EXPECT_LT((it->second - a.position).norm(), 1e-9);
    }
    // The chosen set instead of the file's radii.
    ReadStructureOptions protor;
    protor.pqr_radii = false;
    const Structure r = read_structure(pqr, protor);
    EXPECT_DOUBLE_EQ(r.atoms[0].radius, 1.64);
    EXPECT_DOUBLE_EQ(r.atoms[0].charge, -0.32);

    // A PQR without chain column (apbs-data's 1bbl.pqr), hydrogens named HT1, HN, ...
    const Structure b = read_structure(kData + "/1bbl.pqr", all);
    EXPECT_EQ(b.atoms.size(), count_lines(kData + "/1bbl.pqr", "ATOM"));
    EXPECT_EQ(b.chains, std::vector<std::string>{""});
    EXPECT_EQ(b.atoms[0].serial, 5);
    EXPECT_DOUBLE_EQ(b.atoms[0].radius, 1.85);
    EXPECT_DOUBLE_EQ(b.atoms[1].charge, 0.33);
    EXPECT_EQ(b.atoms[1].element, "H");
    EXPECT_LT(read_structure(kData + "/1bbl.pqr").atoms.size(), b.atoms.size());
}

// ---- Errors -----------------------------------------------------------------------------------

TEST(StructureErrors, MissingEmptyAndGarbageFiles) {
    TempDir dir;
    EXPECT_NE(error_of<IoError>(dir.file("nope.pdb")).find("nope.pdb"), std::string::npos);
    EXPECT_NE(error_of<IoError>(write_file(dir, "empty.pdb", "")).find("empty.pdb"),
              std::string::npos);
    const std::string garbage = error_of<IoError>(write_file(dir, "garbage.pdb", "hello\nworld\n"));
    EXPECT_NE(garbage.find("garbage.pdb"), std::string::npos);
    EXPECT_NE(garbage.find("no atom coordinates"), std::string::npos) << garbage;
    const std::string bin =
        error_of<IoError>(write_file(dir, "bin.cif", std::string("\x01\x02\0\x03", 4)));
    EXPECT_NE(bin.find("bin.cif"), std::string::npos);
    EXPECT_NE(error_of<IoError>(write_file(dir, "nocoords.cif", "data_x\n_cell.length_a 10\n"))
                  .find("nocoords.cif"),
              std::string::npos);
    const std::string syntax =
        error_of<IoError>(write_file(dir, "syntax.cif", "data_x\nloop_\n_atom_site.id\n'open\n"));
    EXPECT_NE(syntax.find("syntax.cif"), std::string::npos) << syntax;
    EXPECT_NE(error_of<IoError>(write_file(dir, "none.pqr", "REMARK nothing\n")).find("none.pqr"),
              std::string::npos);
}

TEST(StructureErrors, MalformedRecordsNameTheLine) {
    TempDir dir;
    const std::string good = pdb_line("ATOM", 1, " N  ", ' ', "MET", 'A', 1, 1, 2, 3, 1.0, "N");
    std::string bad = good;
    bad[33] = 'x';  // inside the x coordinate
    std::string e = error_of<IoError>(write_file(dir, "badx.pdb", "REMARK 1\n" + good + bad));
    EXPECT_NE(e.find("badx.pdb:3"), std::string::npos) << e;
    e = error_of<IoError>(
        write_file(dir, "short.pdb", good + "ATOM      2  CA  MET A   1      1.000\n"));
    EXPECT_NE(e.find("short.pdb:2"), std::string::npos) << e;
    std::string nan = good;
    nan.replace(30, 8, "     nan");
    e = error_of<IoError>(write_file(dir, "nan.pdb", nan));
    EXPECT_NE(e.find("nan.pdb:1"), std::string::npos) << e;
    EXPECT_NE(e.find("absurd"), std::string::npos) << e;
    e = error_of<IoError>(
        write_file(dir, "far.pdb",
                   good + pdb_line("ATOM", 2, " CA ", ' ', "MET", 'A', 1, 1, 2, 3, 1, "C")
                              .replace(30, 8, "123456.0")));
    EXPECT_NE(e.find("far.pdb"), std::string::npos) << e;
    EXPECT_NE(e.find("absurd"), std::string::npos) << e;

    const std::string pqr_ok =
        "ATOM      1  N   MET A   1      27.340  24.430   2.614 -0.3200 2.0000\n";
    e = error_of<IoError>(
        write_file(dir, "few.pqr", pqr_ok + "ATOM      2  CA  MET A   1      26.266  25.413\n"));
    EXPECT_NE(e.find("few.pqr:2"), std::string::npos) << e;
    e = error_of<IoError>(
        write_file(dir, "charge.pqr", pqr_ok + "ATOM 2 CA MET A 1 1.0 2.0 3.0 abc 1.9\n"));
    EXPECT_NE(e.find("charge.pqr:2"), std::string::npos) << e;
    EXPECT_NE(e.find("charge"), std::string::npos) << e;
    e = error_of<IoError>(
        write_file(dir, "resnum.pqr", "ATOM 2 CA MET A one 1.0 2.0 3.0 0.1 1.9\n"));
    EXPECT_NE(e.find("resnum.pqr:1"), std::string::npos) << e;
    e = error_of<IoError>(
        write_file(dir, "radius.pqr", "ATOM 2 CA MET A 1 1.0 2.0 3.0 0.1 -1.9\n"));
    EXPECT_NE(e.find("radius.pqr:1"), std::string::npos) << e;
    e = error_of<IoError>(write_file(dir, "inf.pqr", "ATOM 2 CA MET A 1 inf 2.0 3.0 0.1 1.9\n"));
    EXPECT_NE(e.find("inf.pqr:1"), std::string::npos) << e;
}

TEST(StructureErrors, EmptySelectionUnknownModelAndChain) {
    TempDir dir;
    const std::string water =
        write_file(dir, "water.pdb",
                   pdb_line("HETATM", 1, " O  ", ' ', "HOH", 'A', 1, 0, 0, 0, 1, "O") +
                       pdb_line("HETATM", 2, " O  ", ' ', "HOH", 'A', 2, 3, 0, 0, 1, "O"));
    std::string e = error_of<InvalidArgument>(water);
    EXPECT_NE(e.find("water.pdb"), std::string::npos) << e;
    EXPECT_NE(e.find("no atoms selected"), std::string::npos) << e;
    EXPECT_NE(e.find("--waters"), std::string::npos) << e;
    ReadStructureOptions w;
    w.waters = true;
    EXPECT_EQ(read_structure(water, w).atoms.size(), 2u);

    ReadStructureOptions m;
    m.model = 3;
    e = error_of<InvalidArgument>(kNmr, m);
    EXPECT_NE(e.find("1d3z_2models.pdb.gz"), std::string::npos) << e;
    EXPECT_NE(e.find("model 3"), std::string::npos) << e;
    m.model = -1;
    error_of<InvalidArgument>(kNmr, m);

    ReadStructureOptions c;
    c.chains = {"L", "Z"};
    e = error_of<InvalidArgument>(kFab, c);
    EXPECT_NE(e.find("1a0q.pdb"), std::string::npos) << e;
    EXPECT_NE(e.find("'Z'"), std::string::npos) << e;
    EXPECT_NE(e.find("L, H"), std::string::npos) << e;
}
