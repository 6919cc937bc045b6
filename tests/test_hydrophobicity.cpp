// Tests of the hydrophobicity properties (nearest-atom residue values, smooth field, the atom
// grid) and of the per-vertex table importer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <molmra/error.hpp>
#include <molmra/hydrophobicity.hpp>
#include <molmra/property_table.hpp>
#include <molmra/shapes.hpp>
#include <molmra/structure.hpp>
#include <molmra/surface.hpp>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "test_util.hpp"

using namespace molmra;

namespace {

const std::string kData = std::string(MOLMRA_TEST_DATA) + "/structures";

Atom make_atom(const Vec3& c, const std::string& residue, int resnum, double radius = 1.8) {
    Atom a;
    a.position = c;
    a.radius = radius;
    a.residue_name = residue;
    a.residue_number = resnum;
    a.serial = resnum * 10;
    a.atom_name = "CA";
    a.element = "C";
    return a;
}

Structure make_structure(const std::vector<Atom>& atoms, const std::string& source = "hand.pdb") {
    Structure s;
    s.source = source;
    s.chains = {"A"};
    s.atoms = atoms;
    return s;
}

Mesh sphere_at(const Vec3& c, double r, int subdivisions = 2) {
    Mesh m = make_icosphere(subdivisions, r);
    for (Index v = 0; v < m.num_vertices(); ++v) m.set_position(v, m.position(v) + c);
    return m;
}

Mesh point_mesh(const std::vector<Vec3>& points) {
    Mesh m;
    for (const Vec3& p : points) m.add_vertex(p);
    return m;
}

// Runs f, expects an exception of type E whose message contains every one of @p parts.
template <class E>
void expect_error(const std::function<void()>& f, const std::vector<std::string>& parts) {
    try {
        f();
        ADD_FAILURE() << "no exception; expected one containing '" << parts.front() << "'";
    } catch (const E& e) {
        const std::string msg = e.what();
        for (const std::string& p : parts)
            EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
    } catch (const std::exception& e) {
        ADD_FAILURE() << "wrong exception type: " << e.what();
    }
}

// Edges of a mesh (each once).
std::vector<std::pair<Index, Index>> edges(const Mesh& m) {
    std::vector<std::pair<Index, Index>> e;
    for (const Face& f : m.faces())
        for (int i = 0; i < 3; ++i) {
            const Index a = f[i], b = f[(i + 1) % 3];
            e.emplace_back(std::min(a, b), std::max(a, b));
        }
    std::sort(e.begin(), e.end());
    e.erase(std::unique(e.begin(), e.end()), e.end());
    return e;
}

// ---------------------------------------------------------------------------------------------
// Scales and names

TEST(HydroScale, PublishedValuesAndSigns) {
    using S = HydrophobicityScale;
    const char* names[] = {"ILE", "VAL", "LEU", "PHE", "CYS", "MET", "ALA", "GLY", "THR", "SER",
                           "TRP", "TYR", "PRO", "HIS", "GLU", "GLN", "ASP", "ASN", "LYS", "ARG"};
    const double kd[] = {4.5,  4.2,  3.8,  2.8,  2.5,  1.9,  1.8,  -0.4, -0.7, -0.8,
                         -0.9, -1.3, -1.6, -3.2, -3.5, -3.5, -3.5, -3.5, -3.9, -4.5};
    const double eis[] = {1.38, 1.08, 1.06, 1.19,  0.29,  0.64,  0.62,  0.48,  -0.05, -0.18,
                          0.81, 0.26, 0.12, -0.40, -0.74, -0.85, -0.90, -0.78, -1.50, -2.53};
    // -dG(water -> octanol), charged Asp, Glu, His, Lys, Arg.
    const double ww[] = {1.12, 0.46, 1.25,  1.71,  0.02,  0.67,  -0.50, -1.15, -0.25, -0.46,
                         2.09, 0.71, -0.14, -2.33, -3.63, -0.77, -3.64, -0.85, -2.80, -1.81};
    // Negated hydrophilicity.
    const double hw[] = {1.8, 1.5, 1.8, 2.5, 1.0,  1.3,  0.5,  0.0,  0.4,  -0.3,
                         3.4, 2.3, 0.0, 0.5, -3.0, -0.2, -3.0, -0.2, -3.0, -3.0};
    for (int i = 0; i < 20; ++i) {
        EXPECT_DOUBLE_EQ(*residue_hydrophobicity(S::KyteDoolittle, names[i]), kd[i]) << names[i];
        EXPECT_DOUBLE_EQ(*residue_hydrophobicity(S::Eisenberg, names[i]), eis[i]) << names[i];
        EXPECT_DOUBLE_EQ(*residue_hydrophobicity(S::WimleyWhiteOctanol, names[i]), ww[i])
            << names[i];
        EXPECT_DOUBLE_EQ(*residue_hydrophobicity(S::HoppWoods, names[i]), hw[i]) << names[i];
    }
    EXPECT_EQ(hydrophobicity_range(S::KyteDoolittle), std::make_pair(-4.5, 4.5));
    EXPECT_EQ(hydrophobicity_range(S::Eisenberg), std::make_pair(-2.53, 1.38));
    EXPECT_EQ(hydrophobicity_range(S::WimleyWhiteOctanol), std::make_pair(-3.64, 2.09));
    EXPECT_EQ(hydrophobicity_range(S::HoppWoods), std::make_pair(-3.0, 3.4));
}

TEST(HydroScale, ResidueNameMapping) {
    using S = HydrophobicityScale;
    auto kd = [](const char* n) { return residue_hydrophobicity(S::KyteDoolittle, n); };
    auto ww = [](const char* n) { return residue_hydrophobicity(S::WimleyWhiteOctanol, n); };
    EXPECT_DOUBLE_EQ(*kd(" ile "), 4.5);
    EXPECT_DOUBLE_EQ(*kd("Arg"), -4.5);
    EXPECT_DOUBLE_EQ(*kd("MSE"), 1.9);
    EXPECT_DOUBLE_EQ(*kd("SEC"), 2.5);
    for (const char* h : {"HSD", "HSE", "HSP", "HID", "HIE", "HIP", "HISD", "HISH"})
        EXPECT_DOUBLE_EQ(*kd(h), -3.2) << h;
    EXPECT_DOUBLE_EQ(*kd("NALA"), 1.8);
    EXPECT_DOUBLE_EQ(*kd("CLEU"), 3.8);
    EXPECT_DOUBLE_EQ(*kd("DLE"), 3.8);
    EXPECT_DOUBLE_EQ(*kd("SEP"), -0.8);
    EXPECT_DOUBLE_EQ(*kd("ASX"), -3.5);
    EXPECT_DOUBLE_EQ(*residue_hydrophobicity(S::Eisenberg, "GLX"), 0.5 * (-0.74 - 0.85));
    // Charge states in Wimley-White.
    EXPECT_DOUBLE_EQ(*ww("HIS"), -2.33);
    EXPECT_DOUBLE_EQ(*ww("HIP"), -2.33);
    EXPECT_DOUBLE_EQ(*ww("HIE"), -0.11);
    EXPECT_DOUBLE_EQ(*ww("ASH"), -0.43);
    EXPECT_DOUBLE_EQ(*ww("GLH"), -0.11);
    EXPECT_DOUBLE_EQ(*ww("ASP"), -3.64);
    // Known non-amino-acids get 0, unknown names nothing.
    for (const char* z : {"DA", "DT", "A", "U", "RG", "DC5", "G3", "HOH", "WAT", "ACE", "NME"})
        EXPECT_DOUBLE_EQ(*kd(z), 0.0) << z;
    for (const char* u : {"HEM", "ZN", "UNK", "", "NXYZ", "LIG"}) EXPECT_FALSE(kd(u)) << u;
}

TEST(HydroScale, NamesAndParsing) {
    using S = HydrophobicityScale;
    for (S s : {S::KyteDoolittle, S::Eisenberg, S::WimleyWhiteOctanol, S::HoppWoods})
        EXPECT_EQ(parse_hydrophobicity_scale(hydrophobicity_scale_name(s)), s);
    EXPECT_EQ(parse_hydrophobicity_scale("KD"), S::KyteDoolittle);
    EXPECT_EQ(parse_hydrophobicity_scale("ww"), S::WimleyWhiteOctanol);
    EXPECT_EQ(parse_hydrophobicity_scale("Hopp-Woods"), S::HoppWoods);
    expect_error<InvalidArgument>([] { parse_hydrophobicity_scale("octanol"); },
                                  {"octanol", "kyte_doolittle"});
    EXPECT_EQ(hydropathy_attribute_name(S::KyteDoolittle), "kd_hydropathy");
    EXPECT_EQ(hydropathy_attribute_name(S::Eisenberg), "hydropathy_eisenberg");
    EXPECT_EQ(hydrophobicity_field_attribute_name(S::KyteDoolittle), "hydrophobicity_field");
    EXPECT_EQ(hydrophobicity_field_attribute_name(S::HoppWoods), "hydrophobicity_field_hopp_woods");
}

// ---------------------------------------------------------------------------------------------
// Atom grid

TEST(HydroAtomGrid, NearestMatchesBruteForce) {
    std::mt19937 rng(3);
    for (const double spread : {10.0, 300.0, 1e5}) {  // the last one forces large cells
        std::uniform_real_distribution<double> u(-spread, spread), r(0.0, 2.5);
        std::vector<Atom> atoms;
        for (int i = 0; i < 500; ++i)
            atoms.push_back(make_atom(Vec3(u(rng), u(rng), 0.1 * u(rng)), "ALA", i, r(rng)));
        atoms.push_back(atoms[7]);  // an exact duplicate: ties go to the lower index
        const Structure s = make_structure(atoms);
        const AtomGrid grid(s);
        std::uniform_real_distribution<double> q(-3.0 * spread, 3.0 * spread);
        for (int k = 0; k < 400; ++k) {
            const Vec3 x = k == 0 ? atoms[7].position : Vec3(q(rng), q(rng), q(rng));
            double best = std::numeric_limits<double>::infinity();
            Index bi = 0;
            for (Index i = 0; i < atoms.size(); ++i) {
                const double d = (x - atoms[i].position).norm() - atoms[i].radius;
                if (d < best) {
                    best = d;
                    bi = i;
                }
            }
            double d = 0.0;
            EXPECT_EQ(grid.nearest(x, &d), bi) << "spread " << spread << " query " << k;
            EXPECT_EQ(d, best);
        }
        // Within-radius query against brute force.
        const Vec3 x(0.3 * spread, -0.2 * spread, 0.0);
        const double rad = 0.4 * spread;
        std::set<Index> got, want;
        grid.for_each_within(x, rad, [&](Index i, double dc) {
            got.insert(i);
            EXPECT_NEAR(dc, (x - atoms[i].position).norm(), 1e-9 * spread);
        });
        for (Index i = 0; i < atoms.size(); ++i)
            if ((x - atoms[i].position).norm() <= rad) want.insert(i);
        EXPECT_EQ(got, want);
    }
}

TEST(HydroAtomGrid, BadAtoms) {
    expect_error<InvalidArgument>([] { AtomGrid g(make_structure({}, "empty.pdb")); },
                                  {"empty.pdb", "no atoms"});
    Atom a = make_atom(Vec3::Zero(), "ALA", 1);
    a.position.x() = std::nan("");
    expect_error<InvalidArgument>([&] { AtomGrid g(make_structure({a}, "nan.pdb")); },
                                  {"nan.pdb", "non-finite"});
    Atom b = make_atom(Vec3::Zero(), "ALA", 1, -1.0);
    expect_error<InvalidArgument>([&] { AtomGrid g(make_structure({b}, "r.pdb")); },
                                  {"r.pdb", "radius"});
}

// ---------------------------------------------------------------------------------------------
// Nearest-atom values

TEST(HydroNearest, TwoResiduesFarApart) {
    const Vec3 ci(0, 0, 0), cr(30, 0, 0);
    const Structure s = make_structure({make_atom(ci, "ILE", 1), make_atom(cr, "ARG", 2)});
    Mesh m = merge_meshes(sphere_at(ci, 3.2), sphere_at(cr, 3.2));
    int warnings = 0;
    HydrophobicityOptions o;
    o.log = [&](LogLevel l, std::string_view) { warnings += l == LogLevel::Warning; };
    const std::vector<double> h = hydrophobicity(m, s, o);
    ASSERT_EQ(h.size(), m.num_vertices());
    for (Index v = 0; v < m.num_vertices(); ++v)
        EXPECT_EQ(h[v], m.position(v).x() < 15.0 ? 4.5 : -4.5) << v;
    EXPECT_EQ(warnings, 0);

    o.scale = HydrophobicityScale::Eisenberg;
    const std::vector<double> e = hydrophobicity(m, s, o);
    for (Index v = 0; v < m.num_vertices(); ++v)
        EXPECT_EQ(e[v], m.position(v).x() < 15.0 ? 1.38 : -2.53) << v;

    // Both attributes, named by scale, replaced on a second call; the mesh stays valid.
    add_hydrophobicity_attributes(m, s);
    add_hydrophobicity_attributes(m, s);
    o.scale = HydrophobicityScale::HoppWoods;
    add_hydrophobicity_attributes(m, s, o);
    ASSERT_TRUE(m.has_attribute("kd_hydropathy"));
    ASSERT_TRUE(m.has_attribute("hydrophobicity_field"));
    ASSERT_TRUE(m.has_attribute("hydropathy_hopp_woods"));
    ASSERT_TRUE(m.has_attribute("hydrophobicity_field_hopp_woods"));
    EXPECT_EQ(m.attributes().size(), 5u);
    EXPECT_EQ(m.attribute("kd_hydropathy").type, ScalarType::Float64);
    EXPECT_NO_THROW(validate(m));
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const bool ile = m.position(v).x() < 15.0;
        EXPECT_EQ(m.attribute("kd_hydropathy").data[v], ile ? 4.5 : -4.5);
        EXPECT_EQ(m.attribute("hydropathy_hopp_woods").data[v], ile ? 1.8 : -3.0);
        // Only one atom within the cutoff of each sphere: the field is that atom's value.
        EXPECT_DOUBLE_EQ(m.attribute("hydrophobicity_field").data[v], ile ? 4.5 : -4.5);
    }
}

TEST(HydroNearest, NearestAtomSurfaceNotCentre) {
    // A big GLY atom and a small LYS atom: the point is nearer the LYS centre but nearer the
    // GLY surface.
    const Structure s = make_structure(
        {make_atom(Vec3(0, 0, 0), "GLY", 1, 3.0), make_atom(Vec3(5.5, 0, 0), "LYS", 2, 1.0)});
    const Mesh m = point_mesh({Vec3(3.5, 0, 0)});  // 0.5 from GLY's surface, 1.0 from LYS's
    EXPECT_EQ(hydrophobicity(m, s)[0], -0.4);
    double d = 0.0;
    std::vector<double> dist;
    EXPECT_EQ(nearest_atoms(m, s, &dist)[0], 0u);
    EXPECT_DOUBLE_EQ(dist[0], 0.5);
    EXPECT_EQ(AtomGrid(s).nearest(Vec3(5.0, 0, 0), &d), 1u);
    EXPECT_DOUBLE_EQ(d, -0.5);
}

TEST(HydroNearest, UnknownResiduesWarnOncePerName) {
    const Structure s =
        make_structure({make_atom(Vec3(0, 0, 0), "HEM", 1), make_atom(Vec3(1, 0, 0), "HEM", 1),
                        make_atom(Vec3(0, 1, 0), "ZN", 2), make_atom(Vec3(0, 0, 1), "MSE", 3),
                        make_atom(Vec3(1, 1, 1), "DA", 4), make_atom(Vec3(-1, 0, 0), "HEM", 5)},
                       "ligands.cif");
    const Mesh m = sphere_at(Vec3(0.3, 0.3, 0.3), 3.5);
    std::vector<std::string> warnings;
    HydrophobicityOptions o;
    o.log = [&](LogLevel l, std::string_view msg) {
        if (l == LogLevel::Warning) warnings.emplace_back(msg);
    };
    const std::vector<double> h = hydrophobicity(m, s, o);
    ASSERT_EQ(warnings.size(), 2u);
    EXPECT_NE(warnings[0].find("'HEM' (3 atoms)"), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[0].find("ligands.cif"), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[1].find("'ZN' (1 atom)"), std::string::npos) << warnings[1];
    const std::vector<Index> near = nearest_atoms(m, s);
    for (Index v = 0; v < m.num_vertices(); ++v) EXPECT_EQ(h[v], near[v] == 3 ? 1.9 : 0.0) << v;
}

// ---------------------------------------------------------------------------------------------
// A real protein: 1ubq SES at a coarse spacing, shared by the tests below.

class Hydro1ubq : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        structure_ = new Structure(read_structure(kData + "/1ubq.cif"));
        SurfaceOptions so;
        so.spacing = 1.0;
        mesh_ = new Mesh(surface(*structure_, so));
    }
    static void TearDownTestSuite() {
        delete mesh_;
        delete structure_;
        mesh_ = nullptr;
        structure_ = nullptr;
    }
    static Structure* structure_;
    static Mesh* mesh_;
};
Structure* Hydro1ubq::structure_ = nullptr;
Mesh* Hydro1ubq::mesh_ = nullptr;

TEST_F(Hydro1ubq, NearestAtomMatchesSurfaceLabels) {
    const Structure& s = *structure_;
    Mesh m = *mesh_;
    ASSERT_GT(m.num_vertices(), 1000u);
    add_hydrophobicity_attributes(m, s);
    validate(m);
    const std::vector<double>& kd = m.attribute("kd_hydropathy").data;
    const std::vector<double>& serial = m.attribute("atom_serial").data;
    const std::vector<double>& resnum = m.attribute("residue_number").data;
    const std::vector<double>& chain = m.attribute("chain_index").data;
    // Residue name by (chain, residue number) and atom by serial.
    std::map<std::pair<int, int>, std::string> residue;
    std::map<int, Index> by_serial;
    for (Index i = 0; i < s.atoms.size(); ++i) {
        residue[{static_cast<int>(s.atoms[i].chain), s.atoms[i].residue_number}] =
            s.atoms[i].residue_name;
        by_serial[s.atoms[i].serial] = i;
    }
    const std::vector<Index> near = nearest_atoms(m, s);
    std::size_t positive = 0, negative = 0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const auto it = residue.find({static_cast<int>(chain[v]), static_cast<int>(resnum[v])});
        ASSERT_NE(it, residue.end()) << v;
        const double want = *residue_hydrophobicity(HydrophobicityScale::KyteDoolittle, it->second);
        ASSERT_EQ(kd[v], want) << "vertex " << v << " residue " << it->second << resnum[v];
        ASSERT_EQ(s.atoms[near[v]].serial, static_cast<int>(serial[v])) << v;
        positive += kd[v] > 0.0;
        negative += kd[v] < 0.0;
    }
    // Ubiquitin's surface has both hydrophobic (the I44 patch) and charged residues.
    EXPECT_GT(positive, m.num_vertices() / 20);
    EXPECT_GT(negative, m.num_vertices() / 5);
    std::set<double> distinct(kd.begin(), kd.end());
    EXPECT_GE(distinct.size(), 12u);
}

TEST_F(Hydro1ubq, FieldIsBoundedAndContinuous) {
    const Structure& s = *structure_;
    const Mesh& m = *mesh_;
    HydrophobicityOptions o;
    const std::vector<double> near = hydrophobicity(m, s, o);
    o.mode = HydrophobicityMode::Field;
    const std::vector<double> field = hydrophobicity(m, s, o);
    const auto [lo, hi] = hydrophobicity_range(o.scale);
    for (Index v = 0; v < m.num_vertices(); ++v) {
        ASSERT_TRUE(std::isfinite(field[v])) << v;
        ASSERT_GE(field[v], lo) << v;
        ASSERT_LE(field[v], hi) << v;
    }
    // Neighbouring vertices differ less in the field than in the nearest-atom values (which
    // jump by up to 9 between residues, however short the edge): the field changes by at
    // most 6 per Angstrom along any edge (the bound of the sampled steps below), so its
    // largest difference depends on the longest edge.
    double max_near = 0.0, max_field_slope = 0.0, mean_near = 0.0, mean_field = 0.0;
    const auto e = edges(m);
    for (const auto& [a, b] : e) {
        max_near = std::max(max_near, std::abs(near[a] - near[b]));
        const double len = (m.position(a) - m.position(b)).norm();
        max_field_slope = std::max(max_field_slope, std::abs(field[a] - field[b]) / len);
        mean_near += std::abs(near[a] - near[b]);
        mean_field += std::abs(field[a] - field[b]);
    }
    EXPECT_GT(max_near, 7.0);
    EXPECT_LT(max_field_slope, 6.0);
    EXPECT_LT(mean_field, mean_near);
    // Continuity: sampled finely along every 16th edge (steps of at most 0.05 A), the field
    // changes by little from sample to sample while the nearest-atom values still jump.
    std::vector<Vec3> samples;
    std::vector<std::size_t> first;
    for (std::size_t k = 0; k < e.size(); k += 16) {
        const Vec3 pa = m.position(e[k].first), pb = m.position(e[k].second);
        const int steps = std::max(1, static_cast<int>(std::ceil((pb - pa).norm() / 0.05)));
        first.push_back(samples.size());
        for (int i = 0; i <= steps; ++i) samples.push_back(pa + (pb - pa) * (double(i) / steps));
    }
    first.push_back(samples.size());
    const Mesh line = point_mesh(samples);
    const std::vector<double> fl = hydrophobicity(line, s, o);
    o.mode = HydrophobicityMode::NearestAtom;
    const std::vector<double> nl = hydrophobicity(line, s, o);
    double step_field = 0.0, step_near = 0.0;
    for (std::size_t k = 0; k + 1 < first.size(); ++k)
        for (std::size_t i = first[k] + 1; i < first[k + 1]; ++i) {
            step_field = std::max(step_field, std::abs(fl[i] - fl[i - 1]));
            step_near = std::max(step_near, std::abs(nl[i] - nl[i - 1]));
        }
    EXPECT_LT(step_field, 0.3);
    EXPECT_GT(step_near, 5.0);
    // Both signs, and the field is a smoothed version of the nearest-atom values.
    std::size_t pos = 0, neg = 0;
    double corr_num = 0.0, nn = 0.0, ff = 0.0, mn = 0.0, mf = 0.0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        pos += field[v] > 0.0;
        neg += field[v] < 0.0;
        mn += near[v];
        mf += field[v];
    }
    mn /= m.num_vertices();
    mf /= m.num_vertices();
    for (Index v = 0; v < m.num_vertices(); ++v) {
        corr_num += (near[v] - mn) * (field[v] - mf);
        nn += (near[v] - mn) * (near[v] - mn);
        ff += (field[v] - mf) * (field[v] - mf);
    }
    EXPECT_GT(pos, 0u);
    EXPECT_GT(neg, 0u);
    EXPECT_GT(corr_num / std::sqrt(nn * ff), 0.6);
    EXPECT_LT(ff, nn);  // smoother: less variance
}

TEST_F(Hydro1ubq, OtherScalesAndFarVertexChecks) {
    const Structure& s = *structure_;
    Mesh m = *mesh_;
    HydrophobicityOptions o;
    o.scale = HydrophobicityScale::WimleyWhiteOctanol;
    add_hydrophobicity_attributes(m, s, o);
    const auto [lo, hi] = hydrophobicity_range(o.scale);
    for (const double x : m.attribute("hydrophobicity_field_wimley_white").data) {
        ASSERT_GE(x, lo);
        ASSERT_LE(x, hi);
    }
    // A few far vertices (below 1 %) only warn; many are an error naming the source.
    Mesh far = *mesh_;
    const Vec3 shift(0, 0, 100);
    for (Index v = 0; v < 3; ++v) far.set_position(v, far.position(v) + shift);
    int warnings = 0;
    o.log = [&](LogLevel l, std::string_view msg) {
        if (l == LogLevel::Warning && msg.find("farther than 10") != std::string_view::npos)
            ++warnings;
    };
    EXPECT_NO_THROW(hydrophobicity(far, s, o));
    EXPECT_EQ(warnings, 1);
    for (Index v = 0; v < far.num_vertices() / 10; ++v)
        far.set_position(v, far.position(v) + shift);
    expect_error<InvalidArgument>([&] { hydrophobicity(far, s, o); },
                                  {"1ubq.cif", "does not belong", "farther than 10"});
}

// ---------------------------------------------------------------------------------------------
// The smooth field

TEST(HydroField, MatchesTheDefinition) {
    // Two atoms 4 A apart; the field at a point is the normalised Gaussian-weighted mean.
    const Structure s =
        make_structure({make_atom(Vec3(0, 0, 0), "ILE", 1), make_atom(Vec3(4, 0, 0), "ARG", 2)});
    HydrophobicityOptions o;
    o.mode = HydrophobicityMode::Field;
    const double sigma = o.decay_length;
    auto taper = [&](double d) {
        if (d >= o.cutoff) return 0.0;
        const double t = std::clamp((o.cutoff - d) / (0.2 * o.cutoff), 0.0, 1.0);
        return t * t * (3 - 2 * t);
    };
    auto w = [&](double d) { return std::exp(-d * d / (2 * sigma * sigma)) * taper(d); };
    const std::vector<Vec3> pts = {Vec3(1, 1.5, 0), Vec3(2, 2, 1), Vec3(-2, 0.5, 0.5),
                                   Vec3(3.9, -1, 0), Vec3(4.5, 2.5, 1)};
    const std::vector<double> f = hydrophobicity(point_mesh(pts), s, o);
    for (std::size_t k = 0; k < pts.size(); ++k) {
        const double w1 = w(pts[k].norm()), w2 = w((pts[k] - Vec3(4, 0, 0)).norm());
        EXPECT_NEAR(f[k], (4.5 * w1 - 4.5 * w2) / (w1 + w2), 1e-12) << k;
    }
    // Symmetric midpoint.
    EXPECT_NEAR(hydrophobicity(point_mesh({Vec3(2, 3, 0)}), s, o)[0], 0.0, 1e-12);
}

TEST(HydroField, DecayAlongALine) {
    const Structure s =
        make_structure({make_atom(Vec3(0, 0, 0), "ILE", 1), make_atom(Vec3(6, 0, 0), "ARG", 2)});
    std::vector<Vec3> pts;
    for (int i = 0; i <= 60; ++i) pts.emplace_back(0.1 * i, 2.0, 0.0);
    const Mesh m = point_mesh(pts);
    HydrophobicityOptions o;
    o.mode = HydrophobicityMode::Field;
    const std::vector<double> f = hydrophobicity(m, s, o);
    for (int i = 1; i <= 60; ++i) EXPECT_LE(f[i], f[i - 1] + 1e-12) << i;  // monotone
    EXPECT_NEAR(f[30], 0.0, 1e-12);
    EXPECT_GT(f[0], 4.0);
    EXPECT_LT(f[60], -4.0);
    // A shorter decay length sharpens the transition; a longer one smooths it.
    o.decay_length = 0.7;
    const std::vector<double> sharp = hydrophobicity(m, s, o);
    o.decay_length = 4.0;
    const std::vector<double> smooth = hydrophobicity(m, s, o);
    EXPECT_GT(sharp[20], f[20]);
    EXPECT_LT(smooth[20], f[20]);
    EXPECT_GT(smooth[20], 0.0);
    // The cutoff: with only the ILE atom within 3 A of the first points, their field is 4.5.
    o.decay_length = 1.5;
    o.cutoff = 3.0;
    const std::vector<double> cut = hydrophobicity(m, s, o);
    EXPECT_DOUBLE_EQ(cut[0], 4.5);
    EXPECT_DOUBLE_EQ(cut[60], -4.5);
    // Points with no atom centre within the cutoff take the nearest-atom value.
    const Mesh lonely = point_mesh({Vec3(0, 0, 4.0), Vec3(6, 0, -4.5)});
    const std::vector<double> l = hydrophobicity(lonely, s, o);
    EXPECT_EQ(l[0], 4.5);
    EXPECT_EQ(l[1], -4.5);
}

// ---------------------------------------------------------------------------------------------
// Errors

TEST(MeshFits, AcceptsTheSurfaceAndRefusesOthers) {
    const Structure s = make_structure({make_atom(Vec3(0, 0, 0), "ILE", 1)}, "protein.pdb");
    // A sphere 1 A outside the atom surface fits.
    EXPECT_NO_THROW(check_mesh_fits(sphere_at(Vec3::Zero(), 3.0), s, "test"));
    expect_error<InvalidArgument>(
        [&] { check_mesh_fits(sphere_at(Vec3(500, 0, 0), 3.0), s, "electrostatics"); },
        {"electrostatics", "protein.pdb", "does not belong", "disjoint"});
    expect_error<InvalidArgument>(
        [&] { check_mesh_fits(sphere_at(Vec3::Zero(), 22.0), s, "electrostatics"); },
        {"electrostatics", "protein.pdb", "does not belong", "farther than 10"});
    // Below the allowed fraction of far vertices: one warning, no error.
    std::vector<std::string> warnings;
    MeshFitOptions o;
    o.max_far_fraction = 1.0;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    EXPECT_NO_THROW(check_mesh_fits(sphere_at(Vec3::Zero(), 22.0), s, "test", o));
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("farther than 10"), std::string::npos);
    expect_error<InvalidArgument>([&] { check_mesh_fits(Mesh(), s, "test"); }, {"no vertices"});
    o.max_far_fraction = 2.0;
    expect_error<InvalidArgument>([&] { check_mesh_fits(sphere_at(Vec3::Zero(), 3.0), s, "t", o); },
                                  {"max_far_fraction"});
}

TEST(HydroErrors, PreconditionsNameTheSource) {
    const Structure s = make_structure({make_atom(Vec3(0, 0, 0), "ILE", 1)}, "protein.pdb");
    const Mesh m = sphere_at(Vec3::Zero(), 3.0);
    expect_error<InvalidArgument>([&] { hydrophobicity(m, make_structure({}, "empty.pdb")); },
                                  {"empty.pdb", "no atoms"});
    expect_error<InvalidArgument>([&] { hydrophobicity(Mesh(), s); },
                                  {"protein.pdb", "no vertices"});
    // Bounding boxes disjoint.
    expect_error<InvalidArgument>([&] { hydrophobicity(sphere_at(Vec3(500, 0, 0), 3.0), s); },
                                  {"protein.pdb", "does not belong", "disjoint"});
    // Overlapping boxes, but every vertex 20 A from the atom surface.
    expect_error<InvalidArgument>([&] { hydrophobicity(sphere_at(Vec3::Zero(), 22.0), s); },
                                  {"protein.pdb", "does not belong", "farther than 10"});
    // A non-finite vertex.
    Mesh bad = m;
    bad.set_position(5, Vec3(std::nan(""), 0, 0));
    expect_error<InvalidArgument>([&] { hydrophobicity(bad, s); }, {"protein.pdb", "vertex 5"});
    // Options out of range.
    HydrophobicityOptions o;
    o.decay_length = 0.0;
    expect_error<InvalidArgument>([&] { hydrophobicity(m, s, o); }, {"decay_length"});
    o = {};
    o.cutoff = 100.0;
    expect_error<InvalidArgument>([&] { hydrophobicity(m, s, o); }, {"cutoff"});
    o = {};
    o.max_far_fraction = 2.0;
    expect_error<InvalidArgument>([&] { hydrophobicity(m, s, o); }, {"max_far_fraction"});
    // add_hydrophobicity_attributes leaves the mesh unchanged when it throws.
    Mesh keep = sphere_at(Vec3(500, 0, 0), 3.0);
    EXPECT_THROW(add_hydrophobicity_attributes(keep, s), InvalidArgument);
    EXPECT_EQ(keep.attributes().size(), 1u);
}

// ---------------------------------------------------------------------------------------------
// Table import

void write_file(const std::string& path, const std::string& content) {
    std::ofstream out(path, std::ios::binary);
    out << content;
}

TEST(PropertyTable, ReadsCommaAndWhitespaceTables) {
    test::TempDir dir;
    Mesh m = make_icosphere(1);  // 42 vertices
    const Index n = m.num_vertices();
    std::string csv = "\xEF\xBB\xBF# computed elsewhere\r\n\"vertex\", \"charge\"\r\n\r\n";
    for (Index v = n; v-- > 0;) csv += std::to_string(v) + ", " + std::to_string(0.5 * v) + "\r\n";
    write_file(dir.file("a.csv"), csv);
    ImportTableOptions o;  // name from the header
    int warnings = 0;
    o.log = [&](LogLevel l, std::string_view) { warnings += l == LogLevel::Warning; };
    import_vertex_property(m, dir.file("a.csv"), o);
    ASSERT_TRUE(m.has_attribute("charge"));
    EXPECT_EQ(m.attribute("charge").type, ScalarType::Float64);
    for (Index v = 0; v < n; ++v) EXPECT_DOUBLE_EQ(m.attribute("charge").data[v], 0.5 * v);
    EXPECT_EQ(warnings, 0);
    validate(m);

    // Whitespace separated, trailing comments, '+' and exponents, missing vertices.
    write_file(dir.file("b.txt"), "0 1.5   # first\n3\t-2e-3\n  7   +4\n");
    o.name = "score";
    o.missing = -1.0;
    std::vector<std::string> msgs;
    o.log = [&](LogLevel l, std::string_view msg) {
        if (l == LogLevel::Warning) msgs.emplace_back(msg);
    };
    import_vertex_property(m, dir.file("b.txt"), o);
    const std::vector<double>& s = m.attribute("score").data;
    EXPECT_EQ(s[0], 1.5);
    EXPECT_EQ(s[3], -2e-3);
    EXPECT_EQ(s[7], 4.0);
    EXPECT_EQ(s[1], -1.0);
    ASSERT_EQ(msgs.size(), 1u);
    EXPECT_NE(msgs[0].find("39 of 42"), std::string::npos) << msgs[0];

    // Default missing value is NaN; the explicit name beats the header; replacing works.
    o = {};
    o.name = "score";
    import_vertex_property(m, dir.file("a.csv"), o);
    EXPECT_EQ(m.attribute("score").data[3], 1.5);
    write_file(dir.file("c.csv"), "vertex,value\n2,7\n");
    o.name = "sparse";
    import_vertex_property(m, dir.file("c.csv"), o);
    EXPECT_TRUE(std::isnan(m.attribute("sparse").data[0]));
    EXPECT_EQ(m.attribute("sparse").data[2], 7.0);
    // require_all passes on a complete table.
    o.name = "full";
    o.require_all = true;
    EXPECT_NO_THROW(import_vertex_property(m, dir.file("a.csv"), o));
    validate(m);
}

TEST(PropertyTable, ErrorsNameFileAndLine) {
    test::TempDir dir;
    Mesh m = make_icosphere(0);  // 12 vertices
    ImportTableOptions o;
    o.name = "p";
    auto bad = [&](const std::string& file, const std::string& content,
                   const std::vector<std::string>& parts) {
        write_file(dir.file(file), content);
        std::vector<std::string> want = parts;
        want.insert(want.begin(), dir.file(file));
        expect_error<IoError>([&] { import_vertex_property(m, dir.file(file), o); }, want);
    };
    expect_error<IoError>([&] { import_vertex_property(m, dir.file("none.csv"), o); },
                          {"none.csv", "cannot open"});
    expect_error<IoError>([&] { import_vertex_property(m, dir.path().string(), o); },
                          {"directory"});
    bad("value.csv", "v,x\n0,1\n1,abc\n", {":3:", "malformed value 'abc'"});
    bad("index.csv", "0,1\n1.5,2\n", {":2:", "malformed vertex index '1.5'"});
    bad("neg.csv", "0 1\n-1 2\n", {":2:", "malformed vertex index '-1'"});
    bad("word.csv", "v,x\nfoo,2\n", {":2:", "malformed vertex index 'foo'"});
    bad("range.csv", "0,1\n12,2\n", {":2:", "out of range", "12 vertices"});
    bad("huge.csv", "99999999999999999999999999,2\n", {":1:", "out of range"});
    bad("dup.csv", "# c\n0,1\n5,2\n0,3\n", {":4:", "vertex 0 is listed twice", "line 2"});
    bad("nan.csv", "0,nan\n", {":1:", "not finite"});
    bad("inf.csv", "0,1\n1,-inf\n", {":2:", "not finite"});
    bad("big.csv", "0,1e999\n", {":1:", "out of the double range"});
    bad("three.csv", "0,1,2\n", {":1:", "expected 2 fields", "got 3"});
    bad("one.csv", "0\n", {":1:", "expected 2 fields", "got 1"});
    bad("emptyfield.csv", "0,\n", {":1:", "empty field"});
    bad("plus.csv", "0,+-1\n", {":1:", "malformed value"});
    bad("empty.csv", "# only comments\n\n", {"no data lines"});
    bad("header2.csv", "a,b\nc,d\n", {":2:", "malformed vertex index 'c'"});
    o.require_all = true;
    bad("partial.csv", "0,1\n4,2\n", {"10 of 12", "vertex 1"});
    o.require_all = false;
    // Attribute names.
    write_file(dir.file("ok.csv"), "0,1\n");
    o.name = "position";
    expect_error<InvalidArgument>([&] { import_vertex_property(m, dir.file("ok.csv"), o); },
                                  {"ok.csv", "position"});
    o.name = "two words";
    expect_error<InvalidArgument>([&] { import_vertex_property(m, dir.file("ok.csv"), o); },
                                  {"ok.csv", "blanks"});
    o.name.clear();
    expect_error<InvalidArgument>([&] { import_vertex_property(m, dir.file("ok.csv"), o); },
                                  {"ok.csv", "no attribute name"});
    write_file(dir.file("pos.csv"), "vertex,position\n0,1\n");
    expect_error<InvalidArgument>([&] { import_vertex_property(m, dir.file("pos.csv"), o); },
                                  {"pos.csv", "position"});
    // The mesh is untouched by every failure above.
    EXPECT_EQ(m.attributes().size(), 1u);
    validate(m);
}

}  // namespace
