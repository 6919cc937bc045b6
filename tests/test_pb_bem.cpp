// The boundary element Poisson-Boltzmann solver against closed-form solutions (a charge at
// the centre of a dielectric sphere in salt water, Born/Debye-Hueckel; an off-centre charge
// without salt, Kirkwood's series), its errors, and on ubiquitin against APBS.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <molmra/apbs.hpp>
#include <molmra/electrostatics.hpp>
#include <molmra/error.hpp>
#include <molmra/pb_bem.hpp>
#include <molmra/shapes.hpp>
#include <molmra/structure.hpp>
#include <molmra/surface.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "test_util.hpp"

using namespace molmra;

namespace {

const std::string kExamples = MOLMRA_EXAMPLES;

constexpr double kA = 5.0;  // sphere radius, Angstrom

BemOptions sphere_options(double ionic_strength) {
    BemOptions o;
    o.solute_dielectric = 2.0;
    o.solvent_dielectric = 78.54;
    o.ionic_strength = ionic_strength;
    o.tolerance = 1e-6;
    return o;
}

// Legendre polynomials P_0..P_n at x.
std::vector<double> legendre(int n, double x) {
    std::vector<double> p(n + 1);
    p[0] = 1.0;
    if (n > 0) p[1] = x;
    for (int k = 1; k < n; ++k) p[k + 1] = ((2 * k + 1) * x * p[k] - k * p[k - 1]) / (k + 1);
    return p;
}

}  // namespace

// A unit charge at the centre of a sphere (eps_in 2) in water with and without 0.15 M salt:
// outside phi = C exp(-kappa (r - a)) / (eps_out r (1 + kappa a)), inside
// phi = C / (eps_in r) - C / (eps_in a) + C / (eps_out a (1 + kappa a)). The icosphere's flat
// faces lie inside the sphere, so the error is one of discretisation: about 1 % with 2562
// vertices (edges about 0.5 A), and it falls as the mesh is refined.
TEST(Bem, ChargeAtTheCentreOfASphere) {
    const double c = coulomb_factor();
    for (const double salt : {0.0, 0.15}) {
        const BemOptions o = sphere_options(salt);
        const double kappa = salt > 0 ? 1.0 / debye_length(salt) : 0.0;
        const double at_a = c / (78.54 * kA * (1.0 + kappa * kA));
        const std::vector<Vec3> pts = {{0, 0, 8}, {10, 0, 0}, {0, -15, 0}, {0, 0, 2.5}};
        std::vector<double> worst;
        for (const int sub : {3, 4}) {
            const BemSolution sol(make_icosphere(sub, kA), {Vec3::Zero()}, {1.0}, o);
            EXPECT_LT(sol.report().iterations, 40) << "salt " << salt;
            double mean = 0.0;
            for (const double v : sol.boundary_potential()) mean += v;
            mean /= static_cast<double>(sol.boundary_potential().size());
            double err = std::abs(mean - at_a) / at_a;
            const std::vector<double> phi = sol.potential(pts);
            for (int k = 0; k < 3; ++k) {
                const double r = pts[k].norm();
                const double want =
                    c * std::exp(-kappa * (r - kA)) / (78.54 * r * (1.0 + kappa * kA));
                err = std::max(err, std::abs(phi[k] - want) / want);
            }
            // Inside: the reaction field (the part beyond the Coulomb term).
            const double reaction = -c / (2.0 * kA) + at_a;
            err = std::max(err, std::abs(phi[3] - c / (2.0 * 2.5) - reaction) / -reaction);
            std::printf("[ bem      ] salt %.2f M, icosphere %d: largest relative error %.4f\n",
                        salt, sub, err);
            worst.push_back(err);
        }
        EXPECT_LT(worst[1], 0.015) << "salt " << salt;
        EXPECT_LT(worst[1], 0.6 * worst[0]) << "salt " << salt;
    }
}

// The progress runs from 0 to 1 without going back, and follows the residual: at the
// tolerance it is near the end, although far fewer iterations than the limit were used.
TEST(Bem, ProgressFollowsTheResidual) {
    BemOptions o = sphere_options(0.15);
    std::vector<double> fractions;
    o.progress = [&](double f, std::string_view stage) {
        EXPECT_EQ(stage, "bem");
        fractions.push_back(f);
        return true;
    };
    const BemSolution sol(make_icosphere(3, kA), {Vec3::Zero()}, {1.0}, o);
    ASSERT_GE(fractions.size(), 3u);
    EXPECT_EQ(fractions.front(), 0.0);
    EXPECT_EQ(fractions.back(), 1.0);
    EXPECT_TRUE(std::is_sorted(fractions.begin(), fractions.end()));
    const double before_end = fractions[fractions.size() - 2];
    EXPECT_LT(sol.report().iterations, o.max_iterations / 5);
    EXPECT_GT(before_end, 0.8);  // by the residual; the iterations alone give under 0.2
    EXPECT_LE(before_end, 0.99);
}

// A charge 2.5 A off the centre, no salt: outside,
// phi = C sum_n (2n + 1) / ((n + 1) eps_out + n eps_in) b^n / r^(n+1) P_n(cos theta).
TEST(Bem, OffCentreChargeMatchesKirkwood) {
    const Mesh sphere = make_icosphere(4, kA);
    const double c = coulomb_factor(), b = 2.5;
    const BemSolution sol(sphere, {Vec3(0, 0, b)}, {1.0}, sphere_options(0.0));
    const std::vector<Vec3> pts = {{0, 0, 7}, {0, 0, -7}, {7, 0, 0}, {0, 5, 5}};
    const std::vector<double> phi = sol.potential(pts);
    for (std::size_t k = 0; k < pts.size(); ++k) {
        const double r = pts[k].norm(), ct = pts[k].z() / r;
        const std::vector<double> p = legendre(80, ct);
        double want = 0.0;
        for (int n = 0; n <= 80; ++n)
            want += (2 * n + 1) / ((n + 1) * 78.54 + n * 2.0) * std::pow(b, n) /
                    std::pow(r, n + 1) * p[n];
        want *= c;
        EXPECT_NEAR(phi[k], want, 0.02 * std::abs(want)) << "point " << k;
    }
    // The side near the charge sees more of it.
    EXPECT_GT(phi[0], 1.2 * phi[1]);
}

// A point at a boundary vertex gets that vertex's potential.
TEST(Bem, PointsOnTheBoundaryTakeTheBoundaryPotential) {
    const Mesh sphere = make_icosphere(3, kA);
    const BemSolution sol(sphere, {Vec3(1, 0, 0)}, {1.0}, sphere_options(0.15));
    const std::vector<double> phi = sol.potential({sphere.position(7), sphere.position(100)});
    EXPECT_EQ(phi[0], sol.boundary_potential()[7]);
    EXPECT_EQ(phi[1], sol.boundary_potential()[100]);
    EXPECT_EQ(sol.boundary_derivative().size(), sphere.num_vertices());
}

TEST(Bem, Errors) {
    const Mesh sphere = make_icosphere(2, kA);
    const BemOptions o = sphere_options(0.15);
    EXPECT_THROW(BemSolution(Mesh(), {Vec3::Zero()}, {1.0}, o), InvalidArgument);
    Mesh open = sphere;
    open.faces().pop_back();
    EXPECT_THROW(BemSolution(open, {Vec3::Zero()}, {1.0}, o), MeshError);
    EXPECT_THROW(BemSolution(sphere, {Vec3::Zero()}, {1.0, 2.0}, o), InvalidArgument);
    EXPECT_THROW(BemSolution(sphere, {Vec3::Zero()}, {NAN}, o), InvalidArgument);
    EXPECT_THROW(BemSolution(sphere, {Vec3(NAN, 0, 0)}, {1.0}, o), InvalidArgument);
    for (auto bad : std::vector<std::function<void(BemOptions&)>>{
             [](BemOptions& b) { b.tolerance = 0.0; },
             [](BemOptions& b) { b.solute_dielectric = 0.0; },
             [](BemOptions& b) { b.solvent_dielectric = NAN; },
             [](BemOptions& b) { b.ionic_strength = -1.0; },
             [](BemOptions& b) { b.temperature = 0.0; },
             [](BemOptions& b) { b.max_iterations = 0; }}) {
        BemOptions x = o;
        bad(x);
        EXPECT_THROW(BemSolution(sphere, {Vec3::Zero()}, {1.0}, x), InvalidArgument);
    }
    BemOptions one = o;
    one.max_iterations = 1;
    one.tolerance = 1e-9;
    try {
        BemSolution s(sphere, {Vec3(2, 0, 0)}, {1.0}, one);
        ADD_FAILURE() << "no error for one iteration";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("did not converge in 1 iterations"), std::string::npos)
            << e.what();
    }
    BemOptions small = o;
    small.max_boundary_vertices = 100;
    try {
        BemSolution s(sphere, {Vec3::Zero()}, {1.0}, small);
        ADD_FAILURE() << "no error for a boundary over the limit";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("162 vertices, more than max_boundary_vertices"),
                  std::string::npos)
            << e.what();
    }
    BemOptions cancel = o;
    cancel.progress = [](double, std::string_view) { return false; };
    EXPECT_THROW(BemSolution(sphere, {Vec3::Zero()}, {1.0}, cancel), Cancelled);
    const BemSolution sol(sphere, {Vec3::Zero()}, {1.0}, o);
    EXPECT_THROW(sol.potential({Vec3(INFINITY, 0, 0)}), InvalidArgument);
    Mesh empty;
    EXPECT_THROW(add_bem_potential_attribute(empty, read_structure(kExamples + "/1ubq.pdb"), o),
                 InvalidArgument);
}

// Ubiquitin from its PDB file (PARSE charges with polar hydrogens placed) against APBS on
// the same SES vertices, both 1.4 A out along the normals as the CLI samples them.
TEST(Bem, UbiquitinAgreesWithApbs) {
    const std::string path = kExamples + "/1ubq.pdb";
    const Structure st = read_structure(path);
    SurfaceOptions so;
    so.spacing = 1.0;
    Mesh mesh = surface(st, so);
    BemReport rep;
    add_bem_potential_attribute(mesh, st, BemOptions{}, &rep);
    const auto& bem = mesh.attribute("potential_bem").data;
    for (const double v : bem) ASSERT_TRUE(std::isfinite(v));
    std::printf("[ bem      ] 1ubq: %zu boundary vertices, %zu charges, %d iterations, %.1f s\n",
                rep.boundary_vertices, rep.charges, rep.iterations, rep.seconds);
    // Lys/Arg surface regions positive, Asp/Glu negative.
    const test::ChargedRegions m =
        test::charged_regions(mesh, st, std::vector<double>(bem.begin(), bem.end()));
    EXPECT_GT(m.positive, 0.5);
    EXPECT_LT(m.negative, -0.5);
    if (!test::on_path("apbs") || !test::on_path("pdb2pqr"))
        GTEST_SKIP() << "apbs or pdb2pqr not on PATH (scripts/install-deps.sh installs them)";
    const std::vector<double> apbs = apbs_potential(mesh, path, ApbsOptions{});
    double ma = 0, mb = 0;
    const double n = static_cast<double>(apbs.size());
    for (std::size_t i = 0; i < apbs.size(); ++i) ma += apbs[i] / n, mb += bem[i] / n;
    double sab = 0, saa = 0, sbb = 0;
    for (std::size_t i = 0; i < apbs.size(); ++i) {
        sab += (apbs[i] - ma) * (bem[i] - mb);
        saa += (apbs[i] - ma) * (apbs[i] - ma);
        sbb += (bem[i] - mb) * (bem[i] - mb);
    }
    const double r = sab / std::sqrt(saa * sbb);
    std::printf("[ bem      ] 1ubq: Pearson r against APBS %.3f over %zu vertices\n", r,
                apbs.size());
    EXPECT_GT(r, 0.88);
}
