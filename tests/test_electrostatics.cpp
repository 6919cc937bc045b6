// Built-in electrostatics: the screened Coulomb sum against values worked out here from the
// SI constants, its limit cases, the cell-list cut-off, cancellation and errors, and the
// formal-charge rules on synthetic residues and on ubiquitin (against pdb2pqr's PQR).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <molmra/electrostatics.hpp>
#include <molmra/error.hpp>
#include <molmra/shapes.hpp>
#include <molmra/structure.hpp>
#include <random>
#include <set>
#include <string>
#include <tuple>
#include <vector>

using namespace molmra;

namespace {

const std::string kData = std::string(MOLMRA_TEST_DATA) + "/structures";

// SI constants, written out here independently of the library (CODATA 2018).
constexpr double kE = 1.602176634e-19;      // C
constexpr double kKB = 1.380649e-23;        // J/K
constexpr double kNA = 6.02214076e23;       // 1/mol
constexpr double kEps0 = 8.8541878128e-12;  // F/m
constexpr double kPiT = 3.14159265358979323846;
constexpr double kT298 = 298.15;  // K

// Potential in kT/e at distance r (Angstrom) of charge q (e) in a medium of permittivity
// eps, screened by exp(-r / lambda) (lambda in Angstrom, infinity for none), in SI units:
// phi = q e exp(-r/lambda) / (4 pi eps0 eps r), divided by kT/e.
double hand_potential(double q, double r_angstrom, double eps, double lambda = INFINITY) {
    const double r = r_angstrom * 1e-10;
    const double volts = q * kE / (4.0 * kPiT * kEps0 * eps * r) * std::exp(-r_angstrom / lambda);
    return volts / (kKB * kT298 / kE);
}

Structure point_charges(const std::vector<Vec3>& pos) {
    Structure s;
    s.source = "charges.test";
    s.chains = {"A"};
    Atom proto;
    proto.radius = 1.5;
    proto.atom_name = std::string(1, 'X');
    proto.residue_name = std::string("ION");
    proto.element = proto.atom_name;
    for (std::size_t i = 0; i < pos.size(); ++i) {
        Atom a = proto;
        a.position = pos[i];
        a.serial = static_cast<std::int32_t>(i + 1);
        s.atoms.push_back(a);
    }
    return s;
}

ElectrostaticsOptions plain_coulomb(double eps) {
    ElectrostaticsOptions o;
    o.dielectric_model = DielectricModel::Constant;
    o.dielectric = eps;
    o.ionic_strength = 0.0;
    return o;
}

// Random atoms in a box and random points around them.
struct Random {
    Structure s;
    std::vector<double> q;
    std::vector<Vec3> points;
};
Random random_system(int atoms, int points, double box, std::uint32_t seed) {
    std::mt19937 g(seed);
    std::uniform_real_distribution<double> u(-box / 2, box / 2), uq(-1.0, 1.0);
    std::vector<Vec3> pos(atoms);
    Random r;
    for (Vec3& p : pos) p = Vec3(u(g), u(g), u(g)) + Vec3(10, -20, 30);
    r.s = point_charges(pos);
    for (int i = 0; i < atoms; ++i) r.q.push_back(uq(g));
    for (int i = 0; i < points; ++i)
        r.points.push_back(1.3 * Vec3(u(g), u(g), u(g)) + Vec3(10, -20, 30));
    return r;
}

// Double-precision reference of the library's formula (using its constants).
double reference(const Random& r, const Vec3& x, const ElectrostaticsOptions& o,
                 double* magnitude = nullptr) {
    const double lambda = debye_length(o.ionic_strength, o.solvent_dielectric, o.temperature);
    double s = 0.0, m = 0.0;
    for (std::size_t i = 0; i < r.q.size(); ++i) {
        const double d = (r.s.atoms[i].position - x).norm();
        if (o.cutoff > 0.0 && d >= o.cutoff) continue;
        const double dd = std::max(d, o.min_distance);
        const double eps =
            o.dielectric_model == DielectricModel::Constant ? o.dielectric : o.dielectric * dd;
        const double t = r.q[i] * std::exp(-dd / lambda) / (eps * dd);
        s += t;
        m += std::abs(t);
    }
    if (magnitude) *magnitude = m * coulomb_factor(o.temperature);
    return s * coulomb_factor(o.temperature);
}

}  // namespace

TEST(Electrostatics, ConstantsFromCodata) {
    // e / (4 pi eps0) in V Angstrom and kT/e at 298.15 K, to the digits of the brief.
    EXPECT_NEAR(constants::kCoulombVoltAngstrom, kE / (4 * kPiT * kEps0) * 1e10, 1e-12);
    EXPECT_NEAR(constants::kCoulombVoltAngstrom, 14.399645, 1e-6);
    EXPECT_NEAR(thermal_voltage(kT298), 0.0256926, 5e-8);
    // Their ratio: the potential in kT/e of a unit charge 1 Angstrom away in vacuum.
    const double factor = (kE / (4 * kPiT * kEps0) * 1e10) / (kKB * kT298 / kE);
    EXPECT_NEAR(coulomb_factor(kT298), factor, 1e-9);
    EXPECT_NEAR(coulomb_factor(kT298), 560.459, 5e-4);
    EXPECT_NEAR(coulomb_factor(2 * kT298), factor / 2, 1e-9);

    // Debye length: 1/kappa = sqrt(eps_r eps0 k_B T / (2 N_A e^2 I)), I in mol/m^3.
    for (double I : {0.01, 0.15, 1.0}) {
        const double lambda =
            std::sqrt(78.54 * kEps0 * kKB * kT298 / (2 * kNA * kE * kE * I * 1000.0)) * 1e10;
        EXPECT_NEAR(debye_length(I), lambda, 1e-9 * lambda) << I;
        // The textbook rule for water at 25 C: 3.04 / sqrt(I) Angstrom.
        EXPECT_NEAR(debye_length(I) * std::sqrt(I), 3.04, 0.005) << I;
    }
    EXPECT_NEAR(debye_length(0.15), 7.857, 5e-4);
    EXPECT_TRUE(std::isinf(debye_length(0.0)));
    EXPECT_THROW(debye_length(-0.1), InvalidArgument);
    EXPECT_THROW(debye_length(0.1, 0.0), InvalidArgument);
    EXPECT_THROW(debye_length(0.1, 78.54, -1.0), InvalidArgument);
}

TEST(Electrostatics, CoulombPointChargesByHand) {
    // Three charges and four points; every value worked out from SI units.
    const Structure s = point_charges({{0, 0, 0}, {3, 0, 0}, {0, 4, 1}});
    const std::vector<double> q = {1.0, -0.5, 2.0};
    const std::vector<Vec3> x = {{0, 0, 5}, {3, 4, 0}, {-2, 1, 1}, {10, 10, 10}};
    for (double eps : {1.0, 4.0, 78.54}) {
        const std::vector<double> phi = coulomb_potential(x, s, q, plain_coulomb(eps));
        ASSERT_EQ(phi.size(), x.size());
        for (std::size_t k = 0; k < x.size(); ++k) {
            double want = 0.0;
            for (int i = 0; i < 3; ++i)
                want += hand_potential(q[i], (x[k] - s.atoms[i].position).norm(), eps);
            EXPECT_NEAR(phi[k], want, 2e-6 * std::abs(want) + 1e-9) << eps << " " << k;
        }
    }
    // One value written out: +1 e at 5 Angstrom in eps 4 = 560.459 / 20 = 28.023 kT/e.
    const std::vector<double> one =
        coulomb_potential({{0, 0, 5}}, point_charges({{0, 0, 0}}), {1.0}, plain_coulomb(4.0));
    EXPECT_NEAR(one[0], 28.0230, 1e-3);
}

TEST(Electrostatics, DebyeHueckelLimits) {
    const Structure s = point_charges({{1, 2, 3}});
    const std::vector<double> q = {1.0};
    std::vector<Vec3> x;
    for (double r : {2.0, 5.0, 10.0, 20.0}) x.push_back(Vec3(1, 2, 3) + Vec3(0, r, 0));
    ElectrostaticsOptions coul = plain_coulomb(80.0);
    const std::vector<double> phi0 = coulomb_potential(x, s, q, coul);
    // I -> 0: the Coulomb values.
    ElectrostaticsOptions tiny = coul;
    tiny.ionic_strength = 1e-12;
    const std::vector<double> phit = coulomb_potential(x, s, q, tiny);
    for (std::size_t k = 0; k < x.size(); ++k) EXPECT_NEAR(phit[k], phi0[k], 1e-5 * phi0[k]);
    // Screened: the hand value, and phi r decays as exp(-kappa r).
    for (double I : {0.15, 1.0, 5.0}) {
        ElectrostaticsOptions o = coul;
        o.ionic_strength = I;
        const double lambda =
            std::sqrt(78.54 * kEps0 * kKB * kT298 / (2 * kNA * kE * kE * I * 1e3)) * 1e10;
        const std::vector<double> phi = coulomb_potential(x, s, q, o);
        const double r[] = {2.0, 5.0, 10.0, 20.0};
        for (int k = 0; k < 4; ++k) {
            const double want = hand_potential(1.0, r[k], 80.0, lambda);
            EXPECT_NEAR(phi[k], want, 5e-6 * want + 1e-30) << I << " " << r[k];
            EXPECT_NEAR(phi[k] / phi0[k], std::exp(-r[k] / lambda), 5e-6 * std::exp(-r[k] / lambda))
                << I;
        }
        EXPECT_NEAR(std::log((phi[3] * r[3]) / (phi[1] * r[1])), -(r[3] - r[1]) / lambda, 1e-4);
    }
}

TEST(Electrostatics, DistanceDependentDielectric) {
    const Structure s = point_charges({{0, 0, 0}, {0, 0, 2}});
    const std::vector<double> q = {1.0, -1.0};
    const std::vector<Vec3> x = {{3, 0, 0}, {0, 0, 7}, {1, 1, 1}};
    ElectrostaticsOptions o;
    o.dielectric_model = DielectricModel::DistanceDependent;
    o.dielectric = 4.0;
    o.ionic_strength = 0.0;
    const std::vector<double> phi = coulomb_potential(x, s, q, o);
    o.ionic_strength = 0.15;
    const std::vector<double> phis = coulomb_potential(x, s, q, o);
    const double lambda = debye_length(0.15);
    for (std::size_t k = 0; k < x.size(); ++k) {
        double want = 0.0, wants = 0.0;
        for (int i = 0; i < 2; ++i) {
            const double r = (x[k] - s.atoms[i].position).norm();
            want += hand_potential(q[i], r, 4.0 * r);  // eps = 4 r, r in Angstrom
            wants += hand_potential(q[i], r, 4.0 * r, lambda);
        }
        EXPECT_NEAR(phi[k], want, 2e-6 * std::abs(want)) << k;
        EXPECT_NEAR(phis[k], wants, 2e-6 * std::abs(wants)) << k;
    }
    // 1/r^2: doubling the distance of a lone charge quarters the potential.
    const std::vector<double> two =
        coulomb_potential({{0, 3, 0}, {0, 6, 0}}, point_charges({{0, 0, 0}}), {1.0}, [] {
            ElectrostaticsOptions d;
            d.ionic_strength = 0.0;
            return d;
        }());
    EXPECT_NEAR(two[0] / two[1], 4.0, 1e-5);
}

TEST(Electrostatics, SuperpositionAndLinearity) {
    const Random r = random_system(300, 100, 30.0, 7);
    std::vector<double> q2(r.q.size()), mix(r.q.size());
    std::mt19937 g(11);
    std::uniform_real_distribution<double> u(-1, 1);
    for (std::size_t i = 0; i < q2.size(); ++i) {
        q2[i] = u(g);
        mix[i] = 2.0 * r.q[i] - 0.5 * q2[i];
    }
    const ElectrostaticsOptions o;  // defaults: 12 r, 0.15 M
    const std::vector<double> a = coulomb_potential(r.points, r.s, r.q, o);
    const std::vector<double> b = coulomb_potential(r.points, r.s, q2, o);
    const std::vector<double> c = coulomb_potential(r.points, r.s, mix, o);
    for (std::size_t k = 0; k < r.points.size(); ++k) {
        double mag = 0.0;
        reference(r, r.points[k], o, &mag);
        EXPECT_NEAR(c[k], 2.0 * a[k] - 0.5 * b[k], 1e-5 * mag) << k;
    }
    // Sum over atoms one at a time = sum at once.
    std::vector<double> sum(r.points.size(), 0.0);
    for (std::size_t i = 0; i < 20; ++i) {
        std::vector<double> qi(r.q.size(), 0.0);
        qi[i] = r.q[i];
        const std::vector<double> p = coulomb_potential(r.points, r.s, qi, o);
        for (std::size_t k = 0; k < p.size(); ++k) sum[k] += p[k];
    }
    std::vector<double> first(r.q.size(), 0.0);
    std::copy_n(r.q.begin(), 20, first.begin());
    const std::vector<double> all = coulomb_potential(r.points, r.s, first, o);
    for (std::size_t k = 0; k < all.size(); ++k)
        EXPECT_NEAR(all[k], sum[k], 1e-5 * (std::abs(all[k]) + 1.0));
}

TEST(Electrostatics, MatchesDoubleReferenceEveryModel) {
    // More atoms than one chunk (2048) and more points than one block (64).
    const Random r = random_system(2600, 150, 40.0, 3);
    for (int model = 0; model < 4; ++model) {
        ElectrostaticsOptions o;
        o.dielectric_model =
            (model & 1) ? DielectricModel::DistanceDependent : DielectricModel::Constant;
        o.dielectric = (model & 1) ? 4.0 : 10.0;
        o.ionic_strength = (model & 2) ? 0.15 : 0.0;
        const std::vector<double> phi = coulomb_potential(r.points, r.s, r.q, o);
        for (std::size_t k = 0; k < r.points.size(); ++k) {
            double mag = 0.0;
            const double want = reference(r, r.points[k], o, &mag);
            // Single precision per pair: relative to the sum of magnitudes.
            ASSERT_NEAR(phi[k], want, 2e-6 * mag) << model << " " << k;
        }
    }
}

TEST(Electrostatics, CutoffCellListMatchesTruncatedAndExactSums) {
    const Random r = random_system(2500, 200, 50.0, 5);
    ElectrostaticsOptions o;
    // A short cut-off: every atom inside counted, every atom outside not (the cell list must
    // not miss any), also for points outside the atoms' box.
    o.cutoff = 7.5;
    std::vector<Vec3> pts = r.points;
    pts.push_back(Vec3(10, -20, 30) + Vec3(40, 0, 0));    // 15 Angstrom outside the box
    pts.push_back(Vec3(10, -20, 30) + Vec3(27, 27, 27));  // near a corner, outside
    pts.push_back(Vec3(500, 500, 500));                   // far away: 0
    const std::vector<double> cut = coulomb_potential(pts, r.s, r.q, o);
    for (std::size_t k = 0; k < pts.size(); ++k) {
        double mag = 0.0;
        const double want = reference(r, pts[k], o, &mag);
        ASSERT_NEAR(cut[k], want, 2e-6 * mag + 1e-12) << k;
    }
    EXPECT_EQ(cut.back(), 0.0);
    // With 0.15 M screening (Debye length 7.86) a cut-off of 40 Angstrom changes little: the
    // difference is bounded by the sum of the magnitudes of the terms left out, under
    // 0.05 kT/e here (2500 charges of up to 1 e in a 50 Angstrom box).
    o.cutoff = 40.0;
    const std::vector<double> c40 = coulomb_potential(r.points, r.s, r.q, o);
    ElectrostaticsOptions full = o;
    full.cutoff = 0.0;
    const std::vector<double> exact = coulomb_potential(r.points, r.s, r.q, full);
    for (std::size_t k = 0; k < r.points.size(); ++k) {
        double all = 0.0, kept = 0.0;
        reference(r, r.points[k], full, &all);
        reference(r, r.points[k], o, &kept);
        const double tail = all - kept;
        EXPECT_LT(tail, 0.05);
        EXPECT_NEAR(c40[k], exact[k], tail + 4e-6 * all) << k;
    }
}

TEST(Electrostatics, ThreadsGiveIdenticalValues) {
    const Random r = random_system(3000, 700, 40.0, 9);
    ElectrostaticsOptions o;
    o.threads = 1;
    const std::vector<double> a = coulomb_potential(r.points, r.s, r.q, o);
    o.threads = 2;
    EXPECT_EQ(coulomb_potential(r.points, r.s, r.q, o), a);
    o.cutoff = 12.0;
    const std::vector<double> c2 = coulomb_potential(r.points, r.s, r.q, o);
    o.threads = 1;
    EXPECT_EQ(coulomb_potential(r.points, r.s, r.q, o), c2);
}

TEST(Electrostatics, MinimumDistanceClamp) {
    // A point on an atom centre and one 0.3 Angstrom away both count as min_distance.
    const Structure s = point_charges({{0, 0, 0}});
    ElectrostaticsOptions o = plain_coulomb(4.0);
    const std::vector<double> phi =
        coulomb_potential({{0, 0, 0}, {0.3, 0, 0}, {2, 0, 0}}, s, {1.0}, o);
    EXPECT_NEAR(phi[0], hand_potential(1.0, 1.0, 4.0), 1e-5 * phi[0]);  // default 1.0
    EXPECT_EQ(phi[0], phi[1]);
    EXPECT_NEAR(phi[2], hand_potential(1.0, 2.0, 4.0), 1e-5 * phi[2]);
    o.min_distance = 0.25;
    const std::vector<double> p2 = coulomb_potential({{0, 0, 0}}, s, {1.0}, o);
    EXPECT_NEAR(p2[0], hand_potential(1.0, 0.25, 4.0), 1e-5 * p2[0]);
    // Distance-dependent: eps(d) d = k d^2 at the clamp.
    ElectrostaticsOptions d;
    d.ionic_strength = 0.0;
    const std::vector<double> p3 = coulomb_potential({{0, 0, 0}}, s, {1.0}, d);
    EXPECT_NEAR(p3[0], coulomb_factor() / (12.0 * 1.0 * 1.0), 1e-4);
}

// DielectricModel::Auto (the default): eps = 12 r on the vertices and for plain points, a
// constant 30 off the surface.
TEST(Electrostatics, AutoDielectricFollowsTheOffset) {
    Mesh m = make_icosphere(2, 5.0);
    const Structure s = point_charges({{0, 0, 0}, {1, 0, 0}});
    const std::vector<double> q = {1.0, -0.5};
    ElectrostaticsOptions automatic, r12, c30;
    r12.dielectric_model = DielectricModel::DistanceDependent;
    r12.dielectric = 12.0;
    c30.dielectric_model = DielectricModel::Constant;
    c30.dielectric = 30.0;
    EXPECT_EQ(automatic.dielectric_model, DielectricModel::Auto);
    EXPECT_EQ(coulomb_potential(m, s, q, automatic), coulomb_potential(m, s, q, r12));
    const std::vector<Vec3> pts = {{3, 0, 0}, {0, 4, 1}};
    EXPECT_EQ(coulomb_potential(pts, s, q, automatic), coulomb_potential(pts, s, q, r12));
    automatic.offset = c30.offset = r12.offset = 1.4;
    const std::vector<double> off = coulomb_potential(m, s, q, automatic);
    EXPECT_EQ(off, coulomb_potential(m, s, q, c30));
    EXPECT_NE(off, coulomb_potential(m, s, q, r12));
}

TEST(Electrostatics, MeshValuesOffsetAndAttribute) {
    // A unit charge at the centre of a sphere of radius 5: 560.459 / (eps r) on the vertices,
    // r = 5 + offset with the offset along the outward normals.
    Mesh m = make_icosphere(3, 5.0);
    const Structure s = point_charges({{0, 0, 0}});
    ElectrostaticsOptions o = plain_coulomb(2.0);
    const std::vector<double> on = coulomb_potential(m, s, {1.0}, o);
    ASSERT_EQ(on.size(), m.num_vertices());
    for (double v : on) EXPECT_NEAR(v, hand_potential(1.0, 5.0, 2.0), 1e-4);
    o.offset = 1.4;
    const std::vector<double> off = coulomb_potential(m, s, {1.0}, o);
    for (double v : off) EXPECT_NEAR(v, hand_potential(1.0, 6.4, 2.0), 5e-3);

    // The attribute: PQR-like structure with its own charges.
    Structure pqr = point_charges({{0, 0, 0}, {1, 0, 0}});
    pqr.has_charges = true;
    pqr.atoms[0].charge = 0.75;
    pqr.atoms[1].charge = -0.25;
    std::vector<std::string> msgs;
    ElectrostaticsOptions a = plain_coulomb(4.0);
    a.log = [&](LogLevel, std::string_view msg) { msgs.emplace_back(msg); };
    add_coulomb_potential_attribute(m, pqr, a);
    ASSERT_TRUE(m.has_attribute("potential_coulomb"));
    const Attribute& att = m.attribute("potential_coulomb");
    EXPECT_EQ(att.width, 1);
    EXPECT_EQ(att.type, ScalarType::Float64);
    ASSERT_EQ(att.data.size(), m.num_vertices());
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const Vec3 p = m.position(v);
        const double want = hand_potential(0.75, p.norm(), 4.0) +
                            hand_potential(-0.25, (p - Vec3(1, 0, 0)).norm(), 4.0);
        EXPECT_NEAR(att.data[v], want, 1e-5 * std::abs(want) + 1e-9);
    }
    bool said_net = false;
    for (const std::string& msg : msgs)
        said_net |= msg.find("net charge +0.5") != std::string::npos;
    EXPECT_TRUE(said_net);
    // Replaced, not duplicated: twice the dielectric, half the values.
    const std::vector<double> before = att.data;
    const std::size_t count = m.attributes().size();
    a.dielectric = 8.0;
    add_coulomb_potential_attribute(m, pqr, a);
    EXPECT_EQ(m.attributes().size(), count);
    const std::vector<double>& after = m.attribute("potential_coulomb").data;
    for (Index v = 0; v < m.num_vertices(); ++v)
        EXPECT_NEAR(after[v], 0.5 * before[v], 1e-6 * std::abs(before[v]) + 1e-12);
}

TEST(Electrostatics, ProgressAndCancellation) {
    const Random r = random_system(500, 1000, 30.0, 4);
    ElectrostaticsOptions o;
    o.threads = 1;
    std::vector<double> fractions;
    o.progress = [&](double f, std::string_view stage) {
        EXPECT_EQ(stage, "electrostatics");
        fractions.push_back(f);
        return true;
    };
    coulomb_potential(r.points, r.s, r.q, o);
    ASSERT_GE(fractions.size(), 2u);
    EXPECT_EQ(fractions.front(), 0.0);
    EXPECT_DOUBLE_EQ(fractions.back(), 1.0);
    EXPECT_TRUE(std::is_sorted(fractions.begin(), fractions.end()));

    int calls = 0;
    o.threads = 2;
    o.progress = [&](double, std::string_view) { return ++calls < 3; };
    EXPECT_THROW(coulomb_potential(r.points, r.s, r.q, o), Cancelled);
    o.progress = [](double, std::string_view) { return false; };
    EXPECT_THROW(coulomb_potential(r.points, r.s, r.q, o), Cancelled);
    o.cutoff = 10.0;
    EXPECT_THROW(coulomb_potential(r.points, r.s, r.q, o), Cancelled);
}

TEST(Electrostatics, Errors) {
    const Structure s = point_charges({{0, 0, 0}, {1, 1, 1}});
    const std::vector<double> q = {1.0, -1.0};
    const std::vector<Vec3> x = {{3, 3, 3}};
    auto throws_naming = [](auto&& f, const std::string& what) {
        try {
            f();
            ADD_FAILURE() << "no exception, expected " << what;
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
        }
    };
    throws_naming([&] { coulomb_potential(Mesh(), s, q); }, "charges.test");
    throws_naming([&] { coulomb_potential(x, s, {1.0}); }, "charges.test: 1 charges for 2 atoms");
    throws_naming([&] { coulomb_potential(x, s, {1.0, NAN}); }, "charges.test: atom 2");
    throws_naming([&] { coulomb_potential(x, s, {INFINITY, 0.0}); }, "charges.test: atom 1");
    Structure empty;
    empty.source = "empty.pdb";
    throws_naming([&] { coulomb_potential(x, empty, {}); }, "empty.pdb");
    throws_naming([&] { structure_charges(empty); }, "empty.pdb");
    throws_naming([&] { coulomb_potential({{NAN, 0, 0}}, s, q); }, "point 0");
    Structure bad = s;
    bad.atoms[1].position.x() = NAN;
    throws_naming([&] { coulomb_potential(x, bad, q); }, "charges.test: atom 2");

    auto bad_option = [&](auto set) {
        ElectrostaticsOptions o;
        set(o);
        EXPECT_THROW(coulomb_potential(x, s, q, o), InvalidArgument);
    };
    bad_option([](ElectrostaticsOptions& o) { o.dielectric = 0.0; });
    bad_option([](ElectrostaticsOptions& o) { o.dielectric = NAN; });
    bad_option([](ElectrostaticsOptions& o) { o.ionic_strength = -0.1; });
    bad_option([](ElectrostaticsOptions& o) { o.ionic_strength = 11.0; });
    bad_option([](ElectrostaticsOptions& o) { o.solvent_dielectric = -1.0; });
    bad_option([](ElectrostaticsOptions& o) { o.temperature = 0.0; });
    bad_option([](ElectrostaticsOptions& o) { o.min_distance = 0.0; });
    bad_option([](ElectrostaticsOptions& o) { o.cutoff = 0.5; });  // below min_distance
    bad_option([](ElectrostaticsOptions& o) { o.cutoff = -1.0; });
    bad_option([](ElectrostaticsOptions& o) { o.offset = NAN; });
    bad_option([](ElectrostaticsOptions& o) { o.threads = -1; });

    // File charges that are not numbers, and a structure with nothing to charge.
    Structure pqr = s;
    pqr.source = "x.pqr";
    pqr.has_charges = true;
    pqr.atoms[0].charge = 0.5;
    throws_naming([&] { structure_charges(pqr); }, "x.pqr: atom 2");
    Mesh m = make_icosphere(1, 4.0);
    throws_naming([&] { add_coulomb_potential_attribute(m, pqr); }, "x.pqr: atom 2");
    Structure ligand = s;
    ligand.source = "ligand.pdb";
    throws_naming([&] { add_coulomb_potential_attribute(m, ligand); }, "ligand.pdb: no charges");
    EXPECT_FALSE(m.has_attribute("potential_coulomb"));
}

// ---------------------------------------------------------------------------------------
// Charge rules
// ---------------------------------------------------------------------------------------

namespace {

struct Builder {
    Structure s;
    int serial = 0;
    Builder() { s.source = "built.pdb"; }
    void residue(const std::string& chain, int number, const std::string& name,
                 const std::vector<std::string>& atoms, Vec3 at = Vec3::Zero(),
                 bool hetatm = false) {
        auto it = std::find(s.chains.begin(), s.chains.end(), chain);
        const Index c = static_cast<Index>(it - s.chains.begin());
        if (it == s.chains.end()) s.chains.push_back(chain);
        for (std::size_t k = 0; k < atoms.size(); ++k) {
            Atom a;
            a.position = at + Vec3(0.3 * static_cast<double>(k), 0, 0);
            a.serial = ++serial;
            a.residue_number = number;
            a.chain = c;
            a.atom_name = atoms[k];
            a.residue_name = name;
            a.element = atoms[k].substr(0, 1);
            a.hetatm = hetatm;
            s.atoms.push_back(a);
        }
    }
    double charge(const std::vector<double>& q, const std::string& chain, int number,
                  const std::string& atom) const {
        for (std::size_t i = 0; i < s.atoms.size(); ++i)
            if (s.chains[s.atoms[i].chain] == chain && s.atoms[i].residue_number == number &&
                s.atoms[i].atom_name == atom)
                return q[i];
        ADD_FAILURE() << "no atom " << chain << " " << number << " " << atom;
        return NAN;
    }
};

const std::vector<std::string> kBackbone = {"N", "CA", "C", "O"};
std::vector<std::string> with_backbone(std::vector<std::string> side) {
    std::vector<std::string> a = kBackbone;
    a.insert(a.end(), side.begin(), side.end());
    return a;
}

}  // namespace

TEST(Electrostatics, ChargeRulesOnSyntheticResidues) {
    Builder b;
    // Chain A: ACE cap, LYS, ARG without NH2, GLU without its oxygens, HIS, ASP, GLY end
    // without OXT.
    b.residue("A", 0, "ACE", {"C", "O", "CH3"}, {0, 0, 0});
    b.residue("A", 1, "LYS", with_backbone({"CB", "CG", "CD", "CE", "NZ"}), {1.3, 0, 0});
    b.residue("A", 2, "ARG", with_backbone({"CB", "CG", "CD", "NE", "CZ", "NH1"}), {5, 0, 0});
    b.residue("A", 3, "GLU", with_backbone({"CB", "CG"}), {9, 0, 0});
    b.residue("A", 4, "HIS", with_backbone({"CB", "CG", "ND1", "CD2", "CE1", "NE2"}), {13, 0, 0});
    b.residue("A", 5, "ASP", with_backbone({"CB", "CG", "OD1", "OD2"}), {17, 0, 0});
    b.residue("A", 6, "GLY", kBackbone, {21, 0, 0});
    // Chain B: two nucleotides (first without phosphate, second with old atom names) and
    // a protonated histidine by name; chain C: a single amino acid with OXT.
    b.residue("B", 1, "DA", {"O5'", "C5'", "C4'"}, {0, 10, 0});
    b.residue("B", 2, "DC", {"P", "OP1", "OP2", "O5'", "C5'"}, {0, 14, 0});
    b.residue("B", 3, "U", {"P", "O1P", "O2P", "O5'", "C5'"}, {0, 18, 0});
    b.residue("C", 1, "HIP", with_backbone({"CB", "CG", "ND1", "NE2", "OXT"}), {0, 30, 0});
    // Chain D: a 5'-phosphate (monoester, -2 over three oxygens) and a nucleotide whose
    // phosphate oxygens are missing.
    b.residue("D", 1, "DG", {"OP3", "P", "OP1", "OP2", "O5'"}, {0, 40, 0});
    b.residue("D", 2, "DT", {"P", "O5'", "C5'"}, {0, 44, 0});
    // Ions and a water (HETATM), and an unknown ligand.
    b.residue("A", 101, "ZN", {"ZN"}, {0, 0, 20}, true);
    b.residue("A", 102, "CL", {"CL"}, {0, 3, 20}, true);
    b.residue("A", 103, "CA", {"CA"}, {0, 6, 20}, true);
    b.residue("A", 104, "HOH", {"O"}, {0, 9, 20}, true);
    b.residue("A", 105, "LIG", {"C1", "N1", "O1"}, {0, 12, 20}, true);

    std::vector<std::string> warnings;
    ChargeOptions o;
    o.model = ChargeModel::Formal;
    o.log = [&](LogLevel level, std::string_view msg) {
        if (level == LogLevel::Warning) warnings.emplace_back(msg);
    };
    ChargeSummary sum;
    const std::vector<double> q = assign_charges(b.s, o, &sum);
    ASSERT_EQ(q.size(), b.s.atoms.size());
    // No N-terminal charge after the ACE cap; LYS on NZ; ARG over NE and NH1 (NH2 missing).
    EXPECT_EQ(b.charge(q, "A", 1, "N"), 0.0);
    EXPECT_EQ(b.charge(q, "A", 1, "NZ"), 1.0);
    EXPECT_EQ(b.charge(q, "A", 2, "NE"), 0.5);
    EXPECT_EQ(b.charge(q, "A", 2, "NH1"), 0.5);
    EXPECT_EQ(b.charge(q, "A", 2, "CZ"), 0.0);
    EXPECT_EQ(b.charge(q, "A", 3, "CG"), 0.0);   // GLU without OE1/OE2: skipped
    EXPECT_EQ(b.charge(q, "A", 4, "ND1"), 0.0);  // HIS neutral by default
    EXPECT_EQ(b.charge(q, "A", 5, "OD1"), -0.5);
    EXPECT_EQ(b.charge(q, "A", 5, "OD2"), -0.5);
    EXPECT_EQ(b.charge(q, "A", 6, "O"), -1.0);  // C-terminus without OXT: all on O
    EXPECT_EQ(b.charge(q, "B", 2, "OP1"), -0.5);
    EXPECT_EQ(b.charge(q, "B", 2, "P"), 0.0);
    EXPECT_EQ(b.charge(q, "B", 3, "O1P"), -0.5);
    EXPECT_EQ(b.charge(q, "B", 3, "O2P"), -0.5);
    EXPECT_EQ(b.charge(q, "C", 1, "N"), 1.0);  // N- and C-terminus of a one-residue chain
    EXPECT_EQ(b.charge(q, "C", 1, "O"), -0.5);
    EXPECT_EQ(b.charge(q, "C", 1, "OXT"), -0.5);
    EXPECT_EQ(b.charge(q, "C", 1, "ND1"), 0.5);  // HIP charged whatever the option
    EXPECT_EQ(b.charge(q, "C", 1, "NE2"), 0.5);
    EXPECT_EQ(b.charge(q, "A", 101, "ZN"), 2.0);
    EXPECT_EQ(b.charge(q, "A", 102, "CL"), -1.0);
    EXPECT_EQ(b.charge(q, "A", 103, "CA"), 2.0);  // calcium ion, not a C-alpha
    EXPECT_EQ(b.charge(q, "A", 104, "O"), 0.0);
    EXPECT_EQ(b.charge(q, "A", 105, "N1"), 0.0);

    EXPECT_EQ(sum.lys, 1u);
    EXPECT_EQ(sum.arg, 1u);
    EXPECT_EQ(sum.glu, 0u);
    EXPECT_EQ(sum.asp, 1u);
    EXPECT_EQ(sum.his, 1u);
    EXPECT_EQ(sum.n_termini, 1u);
    EXPECT_EQ(sum.c_termini, 2u);
    EXPECT_NEAR(b.charge(q, "D", 1, "OP3"), -2.0 / 3.0, 1e-15);
    EXPECT_NEAR(b.charge(q, "D", 1, "OP1"), -2.0 / 3.0, 1e-15);
    EXPECT_EQ(b.charge(q, "D", 1, "P"), 0.0);
    EXPECT_EQ(b.charge(q, "D", 2, "P"), 0.0);
    EXPECT_EQ(sum.phosphates, 3u);
    EXPECT_EQ(sum.ions, 3u);
    EXPECT_EQ(sum.skipped, 2u);
    EXPECT_EQ(sum.incomplete, 1u);
    // +1 LYS +1 ARG -1 ASP -1 (A C-term) -2 phosphates +1 HIP +1 -1 (C termini) +2 -1 +2
    // -2 (5'-phosphate).
    EXPECT_DOUBLE_EQ(sum.net_charge, 0.0);
    double total = 0.0;
    for (double x : q) total += x;
    EXPECT_NEAR(total, sum.net_charge, 1e-12);
    EXPECT_EQ(sum.positive, 1u + 1 + 1 + 1 + 2);
    EXPECT_EQ(sum.negative, 1u + 1 + 2 + 1 + 1 + 1);
    EXPECT_NE(sum.line().find("net charge +0 e: 6 positive, 7 negative groups"), std::string::npos)
        << sum.line();
    ASSERT_EQ(warnings.size(), 3u);
    EXPECT_NE(warnings[0].find("built.pdb: ARG A 2: no NH2 atom"), std::string::npos)
        << warnings[0];
    EXPECT_NE(warnings[1].find("built.pdb: GLU A 3: no OE1, OE2 atom"), std::string::npos)
        << warnings[1];
    EXPECT_NE(warnings[2].find("built.pdb: DT D 2: no OP1, OP2 atom"), std::string::npos)
        << warnings[2];

    // Options: protonated HIS, no termini, no phosphates, no ions.
    ChargeOptions p;
    p.model = ChargeModel::Formal;
    p.protonate_histidine = true;
    p.n_terminus = p.c_terminus = p.phosphates = p.ions = false;
    ChargeSummary ps;
    const std::vector<double> qp = assign_charges(b.s, p, &ps);
    EXPECT_EQ(b.charge(qp, "A", 4, "NE2"), 0.5);
    EXPECT_EQ(b.charge(qp, "A", 6, "O"), 0.0);
    EXPECT_EQ(b.charge(qp, "B", 2, "OP1"), 0.0);
    EXPECT_EQ(b.charge(qp, "A", 101, "ZN"), 0.0);
    EXPECT_EQ(ps.his, 2u);
    EXPECT_DOUBLE_EQ(ps.net_charge, 1 + 1 - 1 + 1 + 1);
}

TEST(Electrostatics, TerminiAtChainBreaks) {
    Builder b;
    // GLY 1-2 bonded (C-N 1.33 Angstrom), a gap, GLY 10-11.
    auto gly = [&](int n, double x) {
        b.residue("A", n, "GLY", {"N", "CA", "C", "O"}, {x, 0, 0});
        b.s.atoms.back().position = Vec3(x + 5, 0, 0);  // O out of the way
    };
    gly(1, 0.0);
    b.s.atoms[2].position = Vec3(1.0, 0, 0);  // C of GLY 1
    gly(2, 2.33);                             // N of GLY 2 at 2.33: C-N 1.33
    gly(10, 30.0);
    gly(11, 40.0);
    ChargeOptions o;
    o.model = ChargeModel::Formal;
    ChargeSummary s0;
    assign_charges(b.s, o, &s0);
    EXPECT_EQ(s0.n_termini, 1u);
    EXPECT_EQ(s0.c_termini, 1u);
    o.termini_at_breaks = true;
    ChargeSummary s1;
    const std::vector<double> q = assign_charges(b.s, o, &s1);
    EXPECT_EQ(s1.n_termini, 3u);  // GLY 1, 10, 11
    EXPECT_EQ(s1.c_termini, 3u);  // GLY 2, 10, 11
    EXPECT_EQ(b.charge(q, "A", 2, "N"), 0.0);
    EXPECT_EQ(b.charge(q, "A", 10, "N"), 1.0);
    EXPECT_EQ(b.charge(q, "A", 2, "O"), -1.0);
    EXPECT_DOUBLE_EQ(s1.net_charge, 0.0);
}

TEST(Electrostatics, UbiquitinChargesMatchPdb2pqr) {
    const Structure s = read_structure(kData + "/1ubq.cif");
    ASSERT_FALSE(s.has_charges);
    // Count the residues of each ionizable type in the file itself.
    std::map<std::string, std::set<std::tuple<Index, int, char>>> residues;
    std::map<Index, std::vector<int>> chain_numbers;
    for (const Atom& a : s.atoms) {
        residues[a.residue_name].insert({a.chain, a.residue_number, a.insertion_code});
        chain_numbers[a.chain].push_back(a.residue_number);
    }
    const std::size_t lys = residues["LYS"].size(), arg = residues["ARG"].size(),
                      asp = residues["ASP"].size(), glu = residues["GLU"].size(),
                      his = residues["HIS"].size();
    ASSERT_GT(lys + arg + asp + glu, 0u);
    std::vector<std::string> warnings;
    ChargeOptions o;
    o.model = ChargeModel::Formal;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    ChargeSummary sum;
    const std::vector<double> q = structure_charges(s, o, &sum);
    EXPECT_TRUE(warnings.empty()) << warnings.front();
    EXPECT_EQ(sum.lys, lys);
    EXPECT_EQ(sum.arg, arg);
    EXPECT_EQ(sum.asp, asp);
    EXPECT_EQ(sum.glu, glu);
    EXPECT_EQ(sum.his, 0u);
    EXPECT_EQ(sum.n_termini, chain_numbers.size());
    EXPECT_EQ(sum.c_termini, chain_numbers.size());
    const double expected = double(lys) + double(arg) - double(asp) - double(glu);
    EXPECT_DOUBLE_EQ(sum.net_charge, expected);
    // The terminal atoms of the chain.
    for (std::size_t i = 0; i < s.atoms.size(); ++i) {
        const Atom& a = s.atoms[i];
        const bool first = a.residue_number == chain_numbers[a.chain].front();
        const bool last = a.residue_number == chain_numbers[a.chain].back();
        if (a.residue_name == "LYS" && a.atom_name == "NZ") {
            EXPECT_EQ(q[i], 1.0);
        }
        if (a.residue_name == "GLU" && a.atom_name == "OE1") {
            EXPECT_EQ(q[i], -0.5);
        }
        if (first && a.atom_name == "N") {
            EXPECT_EQ(q[i], 1.0);
        }
        if (last && (a.atom_name == "O" || a.atom_name == "OXT")) {
            EXPECT_EQ(q[i], -0.5);
        }
    }

    // pdb2pqr (PARSE, pH 7 default states: HIS neutral) of the same entry: integer net charge,
    // equal to ours.
    ReadStructureOptions ro;
    ro.hydrogens = true;
    const Structure pqr = read_structure(kData + "/1ubq.pqr.gz", ro);
    ASSERT_TRUE(pqr.has_charges);
    const std::vector<double> pq = structure_charges(pqr);
    double net = 0.0;
    for (double x : pq) net += x;
    EXPECT_NEAR(net, std::round(net), 1e-3);
    EXPECT_DOUBLE_EQ(std::round(net), sum.net_charge);

    // Protonating the histidines adds one charge each.
    o.protonate_histidine = true;
    ChargeSummary ph;
    assign_charges(s, o, &ph);
    EXPECT_EQ(ph.his, his);
    EXPECT_DOUBLE_EQ(ph.net_charge, expected + double(his));
}

// ---------------------------------------------------------------------------------------
// PARSE partial charges (ChargeModel::Parse)
// ---------------------------------------------------------------------------------------

namespace {

using ResidueKey = std::tuple<Index, int, char, std::string>;

// Sum of @p q per residue (chain, number, insertion code, name).
std::map<ResidueKey, double> residue_sums(const Structure& s, const std::vector<double>& q) {
    std::map<ResidueKey, double> m;
    for (std::size_t i = 0; i < s.atoms.size(); ++i) {
        const Atom& a = s.atoms[i];
        m[{a.chain, a.residue_number, a.insertion_code, a.residue_name}] += q[i];
    }
    return m;
}

// First and last residue numbers of each chain.
std::map<Index, std::pair<int, int>> chain_ends(const Structure& s) {
    std::map<Index, std::pair<int, int>> m;
    for (const Atom& a : s.atoms) {
        auto it = m.find(a.chain);
        if (it == m.end())
            m[a.chain] = {a.residue_number, a.residue_number};
        else
            it->second.second = a.residue_number;
    }
    return m;
}

}  // namespace

TEST(ChargeParse, NetChargePerResidueTypeIsIntegral) {
    // Ubiquitin and a Fab fragment (two chains, CYS disulfides, TRP, and residues with
    // missing side-chain atoms) cover all 20 amino acids.
    std::set<std::string> types;
    for (const std::string& file :
         {kData + "/1ubq.cif", std::string(MOLMRA_EXAMPLES) + "/1a0q.pdb"}) {
        const Structure s = read_structure(file);
        std::vector<std::string> warnings;
        ChargeOptions o;
        o.log = [&](LogLevel l, std::string_view m) {
            if (l == LogLevel::Warning) warnings.emplace_back(m);
        };
        ChargeSummary sum;
        const std::vector<double> q = assign_charges(s, o, &sum);
        EXPECT_EQ(sum.model, ChargeModel::Parse);
        EXPECT_EQ(sum.formal_residues, 0u) << file;
        const auto ends = chain_ends(s);
        double total = 0.0;
        for (const auto& [key, net] : residue_sums(s, q)) {
            const auto& [chain, number, icode, name] = key;
            types.insert(name);
            double want = 0.0;
            if (name == "LYS" || name == "ARG") want = 1.0;
            if (name == "ASP" || name == "GLU") want = -1.0;
            if (number == ends.at(chain).first) want += 1.0;
            if (number == ends.at(chain).second) want -= 1.0;
            EXPECT_NEAR(net, want, 1e-9) << file << ": " << name << " " << number;
            total += net;
        }
        EXPECT_NEAR(total, sum.net_charge, 1e-9) << file;
        EXPECT_EQ(sum.parse_residues, residue_sums(s, q).size());
        // Residues with missing heavy atoms warn and are counted.
        if (file.find("1a0q") != std::string::npos) {
            EXPECT_GT(sum.incomplete, 0u);
            bool arg63 = false;
            for (const std::string& w : warnings)
                arg63 |= w.find("ARG L 63: no CG, CD, NE, CZ, NH1, NH2 atom") != std::string::npos;
            EXPECT_TRUE(arg63) << (warnings.empty() ? std::string() : warnings.front());
        } else {
            EXPECT_TRUE(warnings.empty()) << warnings.front();
        }
    }
    for (const char* aa : {"ALA", "ARG", "ASN", "ASP", "CYS", "GLN", "GLU", "GLY", "HIS", "ILE",
                           "LEU", "LYS", "MET", "PHE", "PRO", "SER", "THR", "TRP", "TYR", "VAL"})
        EXPECT_TRUE(types.count(aa)) << aa;
}

TEST(ChargeParse, UbiquitinTotalEqualsPdb2pqr) {
    const Structure s = read_structure(kData + "/1ubq.cif");
    ChargeSummary sum;
    const std::vector<double> q = structure_charges(s, {}, &sum);
    double total = 0.0;
    std::size_t nonzero = 0;
    for (double x : q) {
        total += x;
        nonzero += x != 0.0;
    }
    ReadStructureOptions ro;
    ro.hydrogens = true;
    const Structure pqr = read_structure(kData + "/1ubq.pqr.gz", ro);
    double pqr_total = 0.0;
    for (const Atom& a : pqr.atoms) pqr_total += a.charge;
    EXPECT_NEAR(pqr_total, 0.0, 1e-3);  // pdb2pqr PARSE: ubiquitin is neutral
    EXPECT_NEAR(total, std::round(pqr_total), 1e-9);
    EXPECT_DOUBLE_EQ(sum.net_charge, 0.0);
    EXPECT_GT(nonzero, s.atoms.size() / 3);  // partial charges, not a few groups
    EXPECT_EQ(sum.lys, 7u);
    EXPECT_EQ(sum.arg, 4u);
    EXPECT_NE(sum.line().find("PARSE charges on 76 residues (0 by formal rules), net charge +0 e"),
              std::string::npos)
        << sum.line();
}

TEST(ChargeParse, MatchesPdb2pqrPerAtomWithAndWithoutHydrogens) {
    // 1ubq.pqr.gz is pdb2pqr's PARSE output for 1UBQ. Read with its hydrogens, every atom
    // gets exactly the file's charge (HIS 68, which pdb2pqr protonated on ND1, is found to be
    // HID from its hydrogens); read without them, each heavy atom carries its own charge plus
    // those of the hydrogens bonded to it (the nearest heavy atom of the residue).
    ReadStructureOptions ro;
    ro.hydrogens = true;
    Structure with_h = read_structure(kData + "/1ubq.pqr.gz", ro);
    ASSERT_TRUE(with_h.has_charges);
    std::vector<std::string> warnings;
    ChargeOptions o;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    ChargeSummary sh;
    const std::vector<double> qh = assign_charges(with_h, o, &sh);
    EXPECT_TRUE(warnings.empty()) << warnings.front();
    std::size_t hydrogens = 0;
    for (std::size_t i = 0; i < with_h.atoms.size(); ++i) {
        const Atom& a = with_h.atoms[i];
        hydrogens += a.element == "H";
        EXPECT_NEAR(qh[i], a.charge, 1e-9)
            << a.atom_name << " " << a.residue_name << " " << a.residue_number;
    }
    EXPECT_EQ(sh.hydrogens, hydrogens);  // every hydrogen keeps its own charge
    EXPECT_GT(hydrogens, 500u);

    // United atoms: fold the file's hydrogen charges onto their heavy atoms by hand.
    std::map<std::tuple<int, std::string>, double> folded;
    for (const Atom& h : with_h.atoms) {
        const bool is_h = h.element == "H";
        const Atom* heavy = &h;
        if (is_h) {
            double best = INFINITY;
            for (const Atom& a : with_h.atoms)
                if (a.element != "H" && a.residue_number == h.residue_number &&
                    (a.position - h.position).norm() < best) {
                    best = (a.position - h.position).norm();
                    heavy = &a;
                }
            ASSERT_LT(best, 1.2) << h.atom_name << " " << h.residue_number;
        }
        folded[{heavy->residue_number, heavy->atom_name}] += h.charge;
    }
    const Structure no_h = read_structure(kData + "/1ubq.pqr.gz");
    ChargeSummary su;
    ChargeOptions quiet;
    const std::vector<double> qu = assign_charges(no_h, quiet, &su);
    EXPECT_EQ(su.hydrogens, 0u);
    ASSERT_EQ(no_h.atoms.size() + hydrogens, with_h.atoms.size());
    double total = 0.0;
    for (std::size_t i = 0; i < no_h.atoms.size(); ++i) {
        const Atom& a = no_h.atoms[i];
        const double want = folded.at({a.residue_number, a.atom_name});
        // HIS 68 without hydrogens is HID by pdb2pqr's rule (no hydrogen bond), as pdb2pqr
        // chose it.
        EXPECT_NEAR(qu[i], want, 1e-9) << a.atom_name << " " << a.residue_number;
        total += qu[i];
    }
    EXPECT_NEAR(total, 0.0, 1e-9);
}

TEST(ChargeParse, HydrogensPresentAreNotCountedTwice) {
    // LYS with and without its amine hydrogens, and with HN/old names (aliases).
    Builder b;
    b.residue("A", 1, "ALA", {"N", "CA", "C", "O", "CB"}, {0, 0, 0});
    b.residue("A", 2, "LYS", with_backbone({"CB", "CG", "CD", "CE", "NZ", "HZ1", "HZ2", "HZ3"}),
              {4, 0, 0});
    b.residue("A", 3, "LYS", with_backbone({"CB", "CG", "CD", "CE", "NZ"}), {8, 0, 0});
    b.residue("A", 4, "SER", with_backbone({"CB", "OG", "HN", "HG"}), {12, 0, 0});
    b.residue("A", 5, "GLY", {"N", "CA", "C", "O", "OXT"}, {16, 0, 0});
    std::vector<std::string> warnings;
    ChargeOptions o;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    ChargeSummary sum;
    const std::vector<double> q = assign_charges(b.s, o, &sum);
    EXPECT_TRUE(warnings.empty()) << warnings.front();
    // PARSE LYS: NZ -0.32, HZ1-3 +0.33 each.
    EXPECT_NEAR(b.charge(q, "A", 2, "NZ"), -0.32, 1e-12);
    for (const char* h : {"HZ1", "HZ2", "HZ3"}) EXPECT_NEAR(b.charge(q, "A", 2, h), 0.33, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 3, "NZ"), -0.32 + 3 * 0.33, 1e-12);
    // The amide H (given as HN, an alias of H) keeps +0.40; its N keeps -0.40. The other N
    // (no H) is united: 0.
    EXPECT_NEAR(b.charge(q, "A", 4, "HN"), 0.40, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 4, "N"), -0.40, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 4, "HG"), 0.49, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 4, "OG"), -0.49, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 2, "N"), 0.0, 1e-12);
    // Termini: charged N-terminal ALA (N -0.32 + 3 x 0.33, CA +0.33), C-terminal GLY.
    EXPECT_NEAR(b.charge(q, "A", 1, "N"), 0.67, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 1, "CA"), 0.33, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 5, "C"), 0.10, 1e-12);
    EXPECT_NEAR(b.charge(q, "A", 5, "OXT"), -0.55, 1e-12);
    for (const auto& [key, net] : residue_sums(b.s, q)) {
        const int n = std::get<1>(key);
        const double want = n == 1 ? 1.0 : n == 5 ? -1.0 : (n == 2 || n == 3) ? 1.0 : 0.0;
        EXPECT_NEAR(net, want, 1e-12) << n;
    }
    EXPECT_EQ(sum.hydrogens, 5u);
    EXPECT_DOUBLE_EQ(sum.net_charge, 2.0);

    // Neutral termini give neutral residues.
    ChargeOptions n;
    n.n_terminus = n.c_terminus = false;
    const std::vector<double> qn = assign_charges(b.s, n);
    for (const auto& [key, net] : residue_sums(b.s, qn)) {
        const int k = std::get<1>(key);
        EXPECT_NEAR(net, (k == 2 || k == 3) ? 1.0 : 0.0, 1e-12) << k;
    }
}

TEST(ChargeParse, MissingHeavyAtomsKeepTheNetCharge) {
    Builder b;
    b.residue("A", 1, "GLY", {"N", "CA", "C", "O"}, {0, 0, 0});
    b.residue("A", 2, "LYS", with_backbone({"CB", "CG", "CD"}), {4, 0, 0});  // no CE, NZ
    b.residue("A", 3, "GLU", with_backbone({"CB", "CG", "CD"}), {8, 0, 0});  // no OE1, OE2
    b.residue("A", 4, "GLY", {"N", "CA", "C", "O"}, {12, 0, 0});             // no OXT
    std::vector<std::string> warnings;
    ChargeOptions o;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    ChargeSummary sum;
    const std::vector<double> q = assign_charges(b.s, o, &sum);
    // LYS: CE (+0.33) and NZ (-0.32 + 0.99) go to CD.
    EXPECT_NEAR(b.charge(q, "A", 2, "CD"), 1.0, 1e-12);
    // GLU: CD 0.10 plus both oxygens -1.10.
    EXPECT_NEAR(b.charge(q, "A", 3, "CD"), -1.0, 1e-12);
    // C-terminal GLY without OXT: its -0.55 on C (0.10), without a warning.
    EXPECT_NEAR(b.charge(q, "A", 4, "C"), 0.10 - 0.55, 1e-12);
    for (const auto& [key, net] : residue_sums(b.s, q)) {
        const int n = std::get<1>(key);
        EXPECT_NEAR(net, n == 1 ? 1.0 : n == 2 ? 1.0 : -1.0, 1e-12) << n;
    }
    EXPECT_EQ(sum.incomplete, 2u);
    ASSERT_EQ(warnings.size(), 2u);
    EXPECT_NE(warnings[0].find("LYS A 2: no CE, NZ atom"), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[0].find("put on CD"), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[1].find("GLU A 3: no OE1, OE2 atom"), std::string::npos) << warnings[1];
}

TEST(ChargeParse, UnknownResiduesWarnOnceAndGetFormalRules) {
    Builder b;
    b.residue("A", 1, "ALA", {"N", "CA", "C", "O", "CB"}, {0, 0, 0});
    b.residue("A", 2, "LYS", with_backbone({"CB", "CG", "CD", "CE", "NZ", "XX"}), {4, 0, 0});
    b.residue("A", 3, "LYS", with_backbone({"CB", "CG", "CD", "CE", "NZ", "XX"}), {8, 0, 0});
    b.residue("A", 4, "MSE", with_backbone({"CB", "CG", "SE", "CE"}), {12, 0, 0});  // last
    b.residue("B", 1, "DC", {"P", "OP1", "OP2", "O5'", "C5'"}, {0, 14, 0});
    b.residue("B", 2, "DC", {"P", "OP1", "OP2", "O5'", "C5'"}, {0, 18, 0});
    b.residue("A", 101, "LIG", {"C1", "N1"}, {0, 0, 20}, true);
    b.residue("A", 102, "LIG", {"C1", "N1"}, {0, 4, 20}, true);
    b.residue("A", 103, "NA", {"NA"}, {0, 8, 20}, true);
    b.residue("A", 104, "HOH", {"O"}, {0, 12, 20}, true);
    std::vector<std::string> warnings;
    ChargeOptions o;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    ChargeSummary sum;
    const std::vector<double> q = assign_charges(b.s, o, &sum);
    auto count = [&](const std::string& what) {
        return std::count_if(warnings.begin(), warnings.end(), [&](const std::string& w) {
            return w.find(what) != std::string::npos;
        });
    };
    EXPECT_EQ(count("MSE (first MSE A 4): no PARSE charges"), 1);
    EXPECT_EQ(count("DC (first DC B 1): no PARSE charges"), 1);
    EXPECT_EQ(count("LIG (first LIG A 101): no PARSE charges"), 1);
    EXPECT_EQ(count("atom XX is not in the PARSE form LYS"), 1);  // once for both LYS
    EXPECT_EQ(count("no PARSE charges"), 3);                      // not for NA, HOH
    EXPECT_EQ(warnings.size(), 4u);
    // Formal rules: MSE is the C-terminus (-1 on O), phosphodiesters -1, the ion +1.
    EXPECT_EQ(b.charge(q, "A", 4, "O"), -1.0);
    EXPECT_EQ(b.charge(q, "B", 1, "OP1"), -0.5);
    EXPECT_EQ(b.charge(q, "A", 103, "NA"), 1.0);
    EXPECT_EQ(b.charge(q, "A", 104, "O"), 0.0);
    EXPECT_EQ(b.charge(q, "A", 101, "N1"), 0.0);
    EXPECT_EQ(b.charge(q, "A", 2, "XX"), 0.0);
    EXPECT_EQ(sum.parse_residues, 3u);
    EXPECT_EQ(sum.formal_residues, 5u);  // MSE, 2 DC, 2 LIG
    EXPECT_DOUBLE_EQ(sum.net_charge, 1.0 + 2.0 - 1.0 - 2.0 + 1.0);

    // A structure of nothing PARSE or formal rules charge is refused.
    Builder lig;
    lig.residue("A", 1, "LIG", {"C1", "N1"});
    try {
        structure_charges(lig.s);
        ADD_FAILURE() << "no exception";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("built.pdb: no charges"), std::string::npos)
            << e.what();
    }
    EXPECT_EQ(charge_model_from_name("formal"), ChargeModel::Formal);
    EXPECT_EQ(charge_model_from_name(charge_model_name(ChargeModel::Parse)), ChargeModel::Parse);
    EXPECT_THROW(charge_model_from_name("amber"), InvalidArgument);
}

// Polar hydrogens placed on ubiquitin's PDB file against pdb2pqr's (1ubq.pqr.gz, PARSE, with
// hydrogens): the same hydrogens with the same charges on every atom; hydrogens fixed by the
// geometry (backbone, ARG guanidinium, HIS ring) within 0.15 A of pdb2pqr's, rotatable ones
// (OH, NH3+) at the right bond length.
TEST(ChargeParse, PolarHydrogensMatchPdb2pqr) {
    const Structure pdb = read_structure(std::string(MOLMRA_EXAMPLES) + "/1ubq.pdb");
    PolarHydrogenSummary hs;
    const Structure placed = add_polar_hydrogens(pdb, {}, &hs);
    ReadStructureOptions ro;
    ro.hydrogens = true;
    const Structure ref = read_structure(kData + "/1ubq.pqr.gz", ro);
    std::map<std::pair<int, std::string>, const Atom*> by_name;
    std::size_t charged_h = 0;
    for (const Atom& a : ref.atoms) {
        by_name[{a.residue_number, a.atom_name}] = &a;
        if (a.element == "H" && a.charge != 0.0) ++charged_h;
    }
    EXPECT_EQ(hs.placed, charged_h);
    EXPECT_EQ(hs.skipped_residues, 0u);
    EXPECT_EQ(placed.atoms.size(), pdb.atoms.size() + hs.placed);
    ChargeSummary sum;
    const std::vector<double> q = assign_charges(placed, {}, &sum);
    EXPECT_EQ(sum.hydrogens, hs.placed);
    EXPECT_EQ(sum.net_charge, 0.0);
    const std::set<std::string> fixed = {"H",    "HE",  "HH11", "HH12", "HH21",
                                         "HH22", "HD1", "HE1",  "HD2",  "HE2"};
    std::size_t checked = 0;
    for (std::size_t i = 0; i < placed.atoms.size(); ++i) {
        const Atom& a = placed.atoms[i];
        const auto it = by_name.find({a.residue_number, a.atom_name});
        ASSERT_NE(it, by_name.end())
            << a.residue_name << " " << a.residue_number << " " << a.atom_name;
        EXPECT_NEAR(q[i], it->second->charge, 1e-9)
            << a.residue_name << " " << a.residue_number << " " << a.atom_name;
        if (a.element != "H") continue;
        // Residues stay contiguous: the hydrogen follows atoms of its own residue.
        EXPECT_EQ(placed.atoms[i - 1].residue_number, a.residue_number);
        double bond = INFINITY;
        for (const Atom& b : pdb.atoms)
            if (b.residue_number == a.residue_number)
                bond = std::min(bond, (b.position - a.position).norm());
        EXPECT_TRUE(std::abs(bond - 1.01) < 1e-6 || std::abs(bond - 0.96) < 1e-6 ||
                    std::abs(bond - 1.34) < 1e-6)
            << a.residue_name << " " << a.residue_number << " " << a.atom_name << " " << bond;
        // (not the N-terminal NH3+, a rotor; not the amides, which pdb2pqr may flip)
        if (fixed.count(a.atom_name) && a.residue_number != 1 && a.residue_name != "GLN" &&
            a.residue_name != "ASN") {
            EXPECT_LT((a.position - it->second->position).norm(), 0.15)
                << a.residue_name << " " << a.residue_number << " " << a.atom_name;
            ++checked;
        }
    }
    EXPECT_GT(checked, 80u);
}

namespace {

// A HIS side chain (regular pentagon ring in the xy plane around (0, 0, 0)) with a partner
// atom 2.9 A out along the outer bisector of ring atom @p at (ND1 or NE2), or none.
Structure histidine_with(const std::string& at, const std::string& partner_residue,
                         const std::string& partner_atom) {
    Structure s;
    s.source = "his.pdb";
    s.chains = {"A"};
    auto add = [&](const std::string& res, int num, const std::string& name, Vec3 p) {
        Atom a;
        a.position = p;
        a.residue_number = num;
        a.atom_name = name;
        a.residue_name = res;
        a.element = name.substr(0, 1);
        a.radius = 1.6;
        s.atoms.push_back(a);
    };
    const double rr = 1.14, deg = 3.14159265358979323846 / 180.0;
    auto ring = [&](double angle) {
        return Vec3(rr * std::cos(angle * deg), rr * std::sin(angle * deg), 0);
    };
    const std::vector<std::pair<std::string, double>> atoms = {
        {"CG", 90}, {"ND1", 162}, {"CE1", 234}, {"NE2", 306}, {"CD2", 18}};
    const Vec3 cb = ring(90) * (1.0 + 1.5 / rr);
    add("HIS", 1, "N", cb + Vec3(1.2, 2.0, 0.5));
    add("HIS", 1, "CA", cb + Vec3(0.0, 1.5, 0.0));
    add("HIS", 1, "C", cb + Vec3(-1.2, 2.2, 0.3));
    add("HIS", 1, "O", cb + Vec3(-1.4, 3.4, 0.3));
    add("HIS", 1, "CB", cb);
    for (const auto& [name, angle] : atoms) add("HIS", 1, name, ring(angle));
    if (!at.empty()) {
        const double angle = at == "ND1" ? 162 : 306;
        add(partner_residue, 9, partner_atom, ring(angle) * ((rr + 2.9) / rr));
    }
    return s;
}

std::string tautomer(const Structure& s) {
    bool d1 = false, e2 = false;
    for (const Atom& a : add_polar_hydrogens(s).atoms) {
        d1 = d1 || (a.residue_name == "HIS" && a.atom_name == "HD1");
        e2 = e2 || (a.residue_name == "HIS" && a.atom_name == "HE2");
    }
    return d1 && e2 ? "HIP" : d1 ? "HID" : e2 ? "HIE" : "none";
}

}  // namespace

// pdb2pqr's rule on hydrogen bonds found by geometry: HID by default, HIE when NE2 donates to
// an acceptor or ND1 only accepts from a donor.
TEST(ChargeParse, HistidineTautomerFromHydrogenBonds) {
    EXPECT_EQ(tautomer(histidine_with("", "", "")), "HID");
    EXPECT_EQ(tautomer(histidine_with("NE2", "GLU", "OE1")), "HIE");  // NE2-H...O
    EXPECT_EQ(tautomer(histidine_with("ND1", "ASP", "OD1")), "HID");  // ND1-H...O
    EXPECT_EQ(tautomer(histidine_with("ND1", "LYS", "NZ")), "HIE");   // ND1 accepts N-H
    EXPECT_EQ(tautomer(histidine_with("NE2", "SER", "OG")), "HID");   // OH: either way
    // protonate_histidine gives HIP whatever the neighbours.
    ChargeOptions o;
    o.protonate_histidine = true;
    bool d1 = false, e2 = false;
    for (const Atom& a : add_polar_hydrogens(histidine_with("", "", ""), o).atoms) {
        d1 = d1 || a.atom_name == "HD1";
        e2 = e2 || a.atom_name == "HE2";
    }
    EXPECT_TRUE(d1 && e2);
}

// A residue whose hydrogens cannot all be placed (a lone LYS NZ) gets none; it is warned
// and keeps its united-atom charges.
TEST(ChargeParse, PolarHydrogensSkipResiduesWithMissingAtoms) {
    Builder b;
    b.residue("A", 1, "GLY", kBackbone, {0, 0, 0});
    b.residue("A", 2, "LYS", {"NZ"}, {20, 0, 0});
    std::vector<std::string> warnings;
    ChargeOptions o;
    o.log = [&](LogLevel l, std::string_view m) {
        if (l == LogLevel::Warning) warnings.emplace_back(m);
    };
    PolarHydrogenSummary hs;
    const Structure placed = add_polar_hydrogens(b.s, o, &hs);
    EXPECT_GE(hs.skipped_residues, 1u);
    ASSERT_FALSE(warnings.empty());
    EXPECT_NE(warnings.back().find("LYS A 2"), std::string::npos) << warnings.back();
    for (const Atom& a : placed.atoms) {
        if (a.residue_number == 2) {
            EXPECT_NE(a.element, "H") << a.atom_name;
        }
    }
}
