/// @file pb_bem.hpp
/// @brief Built-in Poisson-Boltzmann solver: the linearised Poisson-Boltzmann potential of
/// point charges inside a molecule (dielectric eps_in) in a salt solution (eps_out, Debye
/// screening outside only), by a boundary element method on a closed surface mesh, in kT/e.
///
/// The surface mesh is the dielectric boundary (the solvent-excluded surface in
/// add_bem_potential_attribute()). The unknowns are the potential phi and its inner normal
/// derivative h at the boundary vertices; they solve the well-conditioned second-kind
/// equations of Juffer et al. (J. Comput. Phys. 97, 144-171, 1991), collocated at the
/// vertices with one quadrature point per vertex (weight: a third of the area of its faces),
/// by restarted GMRES. The potential at any point then follows from Green's representation
/// formula (outside: the screened single and double layers; inside: the Coulomb sum plus the
/// reaction field). Cost: O(N^2) per iteration for N boundary vertices (about 40 iterations;
/// N = 10,000 takes seconds on two cores); memory O(N). Formulas, accuracy and the agreement
/// with APBS are in docs/properties_electrostatics.md.
#pragma once

#include <cstddef>
#include <memory>
#include <molmra/callbacks.hpp>
#include <molmra/electrostatics.hpp>
#include <molmra/mesh.hpp>
#include <molmra/structure.hpp>
#include <vector>

namespace molmra {

/// Options of the boundary element solver (BemSolution) and add_bem_potential_attribute().
/// The defaults are those of the APBS runs that `molmra properties --electrostatics apbs`
/// makes (protein dielectric 2, water 78.54, 0.15 M of 1:1 salt, 298.15 K).
struct BemOptions {
    double solute_dielectric = 2.0;     ///< eps_in inside the boundary, > 0
    double solvent_dielectric = 78.54;  ///< eps_out outside, > 0
    double ionic_strength = 0.15;       ///< mol/L of 1:1 salt outside (0: no screening), >= 0
    double temperature = 298.15;        ///< kelvin (kT and the Debye length)
    /// Relative residual at which GMRES stops, in (0, 0.1]. 1e-4 changes the potential by
    /// well under 0.1 % of its range.
    double tolerance = 1e-4;
    int max_iterations = 300;  ///< GMRES iterations before giving up (InvalidArgument), >= 1
    /// Largest boundary accepted (InvalidArgument beyond: the O(N^2) iterations would take
    /// hours); >= 4.
    std::size_t max_boundary_vertices = 60000;
    int threads = 0;  ///< OpenMP threads; 0: all cores
    /// add_bem_potential_attribute(): the boundary is the SES of the structure's atoms with
    /// this probe radius (Angstrom) and grid spacing (Angstrom, in [0.3, 3]); the potential is
    /// evaluated at the vertices of the mesh moved @p offset Angstrom out along their normals
    /// (as the APBS samples of the CLI). Points within one mean edge length of a boundary
    /// vertex take that vertex's boundary potential.
    double probe = 1.4;
    double spacing = 1.0;
    double offset = 1.4;  ///< |offset| <= 100
    /// add_bem_potential_attribute(): charge rules for structures without file charges and
    /// whether to place their polar hydrogens first (see ElectrostaticsOptions).
    ChargeOptions charges;
    bool polar_hydrogens = true;
    Logger log;  ///< Info: charges, boundary size, iterations and seconds
    /// Stage "bem", once per GMRES iteration: the larger of the share of max_iterations used
    /// and log(residual) / log(tolerance), never decreasing. Returning false throws Cancelled.
    Progress progress;
};

/// What the solver did.
struct BemReport {
    std::size_t boundary_vertices = 0;  ///< N
    std::size_t charges = 0;            ///< non-zero charges
    int iterations = 0;                 ///< GMRES iterations (matrix-vector products)
    double residual = 0.0;              ///< final relative residual
    double seconds = 0.0;               ///< solve time
};

/// A solved boundary element problem: the boundary potential and its normal derivative,
/// evaluated anywhere by potential(). State is kept so that several point sets can be
/// evaluated from one solve.
class BemSolution {
public:
    /// Solves for the charges @p charges (e) at @p positions (Angstrom; all inside the
    /// boundary for the model to make sense) with the closed, outward-oriented boundary
    /// @p boundary (validate() must pass with require_closed, else its MeshError is thrown).
    /// Throws InvalidArgument for an empty boundary, a charge count different from the
    /// position count, non-finite values, options out of range, or no convergence within
    /// max_iterations; Cancelled if the progress callback returns false.
    BemSolution(const Mesh& boundary, const std::vector<Vec3>& positions,
                const std::vector<double>& charges, const BemOptions& options = {});

    /// The potential in kT/e at each of @p points (Angstrom). Points outside the boundary get
    /// the screened exterior field, points inside the Coulomb sum (eps_in) plus the reaction
    /// field, points within one mean edge length of a boundary vertex that vertex's potential
    /// (the quadrature is not accurate closer to the boundary than that). Throws
    /// InvalidArgument for a non-finite point.
    std::vector<double> potential(const std::vector<Vec3>& points) const;

    /// Boundary potential (kT/e) at the boundary vertices.
    const std::vector<double>& boundary_potential() const { return phi_; }
    /// Inner normal derivative (kT/e per Angstrom) at the boundary vertices.
    const std::vector<double>& boundary_derivative() const { return dphi_; }
    const BemReport& report() const { return report_; }

    struct Sources;  // the boundary in float structure-of-arrays form (src/pb_bem.cpp)

private:
    std::shared_ptr<const Sources> src_;
    std::vector<Vec3> x_, n_;
    std::vector<double> w_, phi_, dphi_;
    std::vector<Vec3> qpos_;
    std::vector<double> q_;
    double kappa_ = 0.0, eps_in_ = 0.0, eps_ratio_ = 0.0, coulomb_ = 0.0, near2_ = 0.0;
    int threads_ = 0;
    BemReport report_;
};

/// The BEM potential at the vertices of @p mesh (moved BemOptions::offset along their
/// normals), stored as the Float64 vertex attribute `potential_bem` (replacing one of that
/// name). The boundary is surface() SES of @p structure (BemOptions::probe, spacing,
/// without cavities); the charges are structure_charges() (PQR: the file's; otherwise PARSE
/// with the polar hydrogens placed, add_polar_hydrogens()). Throws as BemSolution and
/// structure_charges(), and InvalidArgument for a mesh without vertices.
void add_bem_potential_attribute(Mesh& mesh, const Structure& structure,
                                 const BemOptions& options = {}, BemReport* report = nullptr);

}  // namespace molmra
