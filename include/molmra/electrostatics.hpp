/// @file electrostatics.hpp
/// @brief Built-in electrostatic potential at mesh vertices: a screened Coulomb
/// (Debye-Hueckel) sum over atomic point charges with a constant or distance-dependent
/// dielectric, in units of kT/e, and the assignment of charges to the atoms of a PDB or mmCIF
/// structure: PARSE partial charges (united-atom when hydrogens are absent) on amino acids, or
/// formal charges of ionizable groups. The model, constants, defaults and charge rules are in
/// docs/properties_electrostatics.md.
///
/// For a Poisson-Boltzmann potential use APBS (include/molmra/apbs.hpp); this one is a fast,
/// dependency-free approximation for surface colouring.
#pragma once

#include <cstddef>
#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <molmra/structure.hpp>
#include <string>
#include <vector>

namespace molmra {

/// Physical constants (CODATA 2018; e, k_B and N_A are exact in the SI since 2019).
namespace constants {
inline constexpr double kElementaryCharge = 1.602176634e-19;     ///< e, C
inline constexpr double kBoltzmann = 1.380649e-23;               ///< k_B, J/K
inline constexpr double kAvogadro = 6.02214076e23;               ///< N_A, 1/mol
inline constexpr double kVacuumPermittivity = 8.8541878128e-12;  ///< eps0, F/m
inline constexpr double kPi = 3.14159265358979323846;
/// e / (4 pi eps0) in V Angstrom: 14.399645 (the potential of a unit charge 1 Angstrom away
/// in vacuum).
inline constexpr double kCoulombVoltAngstrom =
    kElementaryCharge / (4.0 * kPi * kVacuumPermittivity) * 1e10;
}  // namespace constants

/// kT/e in volts at @p temperature (kelvin): 0.025692577 V at 298.15 K.
double thermal_voltage(double temperature = 298.15);

/// e^2 / (4 pi eps0 kT) in Angstrom at @p temperature, the vacuum Bjerrum length: the
/// potential in kT/e of a unit charge at r Angstrom in a medium of relative permittivity eps
/// is coulomb_factor() / (eps r). 560.45920 at 298.15 K.
double coulomb_factor(double temperature = 298.15);

/// The Debye screening length 1/kappa in Angstrom of a 1:1 electrolyte of ionic strength
/// @p ionic_strength (mol/L) in a solvent of relative permittivity @p solvent_dielectric at
/// @p temperature (kelvin): sqrt(eps_r eps0 k_B T / (2 N_A e^2 I 1000)); 7.8566 Angstrom at
/// 0.15 M in water (78.54) at 298.15 K, infinite at I = 0. Throws InvalidArgument for
/// I < 0, eps_r <= 0 or T <= 0 (or non-finite values).
double debye_length(double ionic_strength, double solvent_dielectric = 78.54,
                    double temperature = 298.15);

// ---------------------------------------------------------------------------------------
// Charges
// ---------------------------------------------------------------------------------------

/// How assign_charges() charges a structure without file charges.
enum class ChargeModel {
    /// PARSE partial charges (Sitkoff, Sharp & Honig 1994, as in pdb2pqr 3.5.2 --ff=PARSE) on
    /// the atoms of the 20 amino acids (and their protonation-state names, the termini and the
    /// ACE/NME caps); residues without PARSE parameters get the Formal rules. Default.
    Parse,
    /// Formal charges of ionizable groups only (the rules at assign_charges()).
    Formal,
};

/// "parse" or "formal".
const char* charge_model_name(ChargeModel model);

/// The model named @p name ("parse" or "formal", case-sensitive). Throws InvalidArgument
/// naming it for anything else.
ChargeModel charge_model_from_name(const std::string& name);

/// Options of assign_charges(): PARSE partial charges or formal charges of ionizable groups
/// at pH ~7 (the rules are listed at assign_charges() and in
/// docs/properties_electrostatics.md).
struct ChargeOptions {
    ChargeModel model = ChargeModel::Parse;  ///< see ChargeModel
    /// Protonate histidines (HIS +1 split over ND1 and NE2); false (default) leaves HIS
    /// neutral, as at pH 7 most are. Residues named HIP, HSP or HSH are charged either way.
    bool protonate_histidine = false;
    /// +1 on N of the first amino acid of each chain (Parse: its charged N-terminal form;
    /// false gives the neutral form, NH2)
    bool n_terminus = true;
    /// -1 on O/OXT of the last amino acid of each chain (Parse: its charged C-terminal form;
    /// false gives the neutral form, COOH)
    bool c_terminus = true;
    /// Also treat peptide breaks inside a chain (C(i)-N(i+1) farther than 2.0 Angstrom, or
    /// either atom missing) as termini. Off by default: a break is usually a stretch of
    /// residues missing from the model, not a real end of the chain.
    bool termini_at_breaks = false;
    bool phosphates = true;  ///< -1 per phosphodiester (OP1/OP2), -2 per monoester
    bool ions = true;        ///< formal charges of monatomic ions (kept HETATM records)
    /// Warnings: every residue lacking atoms that a rule needs (Parse: heavy atoms of its
    /// PARSE form); Parse also warns once per residue name without PARSE parameters and once
    /// per unknown atom name of a residue name.
    Logger log;
};

/// What assign_charges() did: how many groups each rule charged.
struct ChargeSummary {
    ChargeModel model = ChargeModel::Parse;  ///< the model used
    /// Sum of the group charges (Formal) or of the residues' integer net charges (Parse), e
    /// (an integer)
    double net_charge = 0.0;
    /// Parse: residues charged with PARSE parameters, residues given the Formal rules (no
    /// PARSE parameters; waters and ions not counted), and hydrogen atoms of the input that
    /// carry their own PARSE charge (the other hydrogens' charges are on their heavy atoms).
    std::size_t parse_residues = 0, formal_residues = 0, hydrogens = 0;
    /// Charged side chains (Parse: residues LYS, ARG, HIP, ASP, GLU of the PARSE table).
    std::size_t lys = 0, arg = 0, his = 0, asp = 0, glu = 0;
    /// Charged termini, phosphates, ions (Parse: termini in their charged PARSE form too).
    std::size_t n_termini = 0, c_termini = 0, phosphates = 0, ions = 0;
    std::size_t positive = 0, negative = 0;  ///< groups of charge > 0, < 0
    /// Groups not charged because every atom their rule needs is missing (each warned).
    std::size_t skipped = 0;
    /// Groups charged on fewer atoms than their rule names (e.g. ARG without NH2; each
    /// warned); their charge is split over the atoms present. Parse: residues lacking heavy
    /// atoms of their PARSE form (other than a C-terminal OXT), whose charges were moved to
    /// the nearest present atoms.
    std::size_t incomplete = 0;
    /// One line, e.g. "net charge +0 e: 12 positive, 12 negative groups (7 LYS, 4 ARG, ...)",
    /// preceded for Parse by "PARSE charges on 76 residues (0 by formal rules), ".
    std::string line() const;
};

/// Charges (e) of the atoms of @p structure, one per atom, by ChargeOptions::model.
/// Residues are runs of atoms with the same chain, residue number, insertion code and name.
///
/// ChargeModel::Parse (the table in src/charges_parse.inc, generated from pdb2pqr's PARSE
/// files by scripts/charges_parse_generate.py): each residue of the table gets the charges of its
/// PARSE form, chosen as pdb2pqr does: for HIS the neutral tautomer by pdb2pqr's rule on the
/// hydrogen bonds of its ring nitrogens (HID unless NE2 donates or ND1 only accepts, then
/// HIE; HIP with protonate_histidine; see docs/properties_electrostatics.md), CYX for a CYS whose
/// SG is within 2.5 Angstrom of another SG, the N- and C-terminal forms for the residues that the
/// Formal rules give termini, and, when the residue has hydrogens, the state they show (HIS with
/// HD1 and/or HE2; ASP with HD2 is ASH, GLU with HE2 is GLH, LYS without HZ3 is LYN, ARG without HE
/// is ARN, TYR without HH is TYM). Charges of the form's hydrogens that are not in the structure
/// are added to the heavy atom they are bonded to (the united-atom form), so every complete residue
/// carries its integer net charge (LYS, ARG +1; ASP, GLU -1; HIS 0; termini +1 / -1) and hydrogens
/// that are present keep their own charge, never counted twice. Alternative atom names (1HB, HN,
/// OT1, ...) are recognised. A heavy atom of the form that is missing passes its charge (with
/// its hydrogens') to the nearest present atom towards CA, so the residue keeps its net
/// charge (warned, counted as incomplete; a missing C-terminal OXT is not warned); atoms of
/// names the form does not have get 0 (warned once per residue and atom name). Residues not
/// in the table (ligands, nucleic acids, modified residues) get the Formal rules below
/// (warned once per residue name); waters get 0, ions their formal charge.
///
/// ChargeModel::Formal: formal charges of ionizable groups, zero on atoms of no rule. The
/// rules (each charge split equally over the named atoms that are present; if none is
/// present the group is skipped; both cases warn):
///
/// - LYS: +1 on NZ. ARG: +1 over NE, NH1, NH2 (1/3 each; the guanidinium charge is
///   delocalised over its three nitrogens).
/// - HIS: neutral, or +1 over ND1 and NE2 with ChargeOptions::protonate_histidine;
///   HIP/HSP/HSH: +1 over ND1 and NE2; HID/HIE/HSD/HSE: neutral.
/// - ASP: -1 over OD1, OD2. GLU: -1 over OE1, OE2. (ASH, GLH, LYN, ARN: neutral.)
/// - N-terminus: +1 on N of the first residue of each chain if it is an amino acid (a cap
///   such as ACE before it means no charge). C-terminus: -1 over O and OXT of the last
///   amino acid of each chain (all on O when OXT is missing) unless a cap (NME, NH2, NHE)
///   follows it. An amino acid is one of the standard names (with MSE, SEC, PYL and the
///   protonation-state names above) or any residue with atoms N, CA and C.
/// - Phosphates (any residue with atom P and OP1/OP2/OP3 or O1P/O2P/O3P): -1 over OP1 and
///   OP2 (or O1P, O2P) for a phosphodiester; -2 over the three for a monoester (OP3 or O3P
///   present: 5'-phosphates, SEP, TPO, PTR). A residue with P and O5' or O3' but none of
///   those oxygens is skipped.
/// - Monatomic ions (one-atom residues; only present when HETATM records were kept): by
///   residue name LI NA K RB CS +1, MG CA SR BA ZN MN CO NI CU CD HG FE2 PB +2, FE AL CR +3,
///   CU1 AG +1, F CL BR IOD -1.
/// - Anything else (other ligands, modified residues' extra groups) is neutral.
///
/// Fills @p summary if given. Never throws: a structure without charged atoms gets all zeros
/// (structure_charges() refuses it).
std::vector<double> assign_charges(const Structure& structure, const ChargeOptions& options = {},
                                   ChargeSummary* summary = nullptr);

/// The charges of @p structure: the file's own (PQR, Structure::has_charges) or else
/// assign_charges(). Throws InvalidArgument naming Structure::source for a NaN or infinite
/// file charge (with the atom), for an empty structure, and when a structure without file
/// charges gets no non-zero charge. Fills @p summary (only when the charges are assigned).
std::vector<double> structure_charges(const Structure& structure, const ChargeOptions& options = {},
                                      ChargeSummary* summary = nullptr);

/// What add_polar_hydrogens() did.
struct PolarHydrogenSummary {
    std::size_t placed = 0;            ///< hydrogen atoms added
    std::size_t residues = 0;          ///< residues that got hydrogens
    std::size_t skipped_residues = 0;  ///< residues whose hydrogens could not be placed
    std::vector<std::string> skipped;  ///< their labels, e.g. "LYS A 12"
};

/// @p structure with the charged (polar) hydrogens of the PARSE forms added, so that
/// assign_charges() puts their charges at their own positions instead of on their heavy
/// atoms (PARSE's apolar hydrogens carry no charge). Only residues of the PARSE table without
/// any hydrogen get them; the form is chosen as assign_charges() chooses it (HIE, CYX,
/// termini; ChargeOptions::protonate_histidine, n_terminus, c_terminus apply), so the result
/// gets the same forms and net charges. Each residue's hydrogens follow its atoms, named as
/// in the form (H, H2, H3, HE, HH11, HZ1, HG, ...), element "H", radius 1.1 Angstrom, serial
/// 0. Bond lengths N-H 1.01, O-H 0.96, S-H 1.34 Angstrom; directions from the bonded heavy
/// atoms (found by distance, the previous residue's C for a backbone N): on an sp2 atom with
/// two neighbours (backbone N, HIS, TRP, ARG NE) along the outer bisector; on an sp2 NH2
/// (ARG, ASN, GLN) at 120 degrees in the plane of the group; on sp3 atoms (LYS NZ, the
/// N-terminal N, SER, THR, CYS) at 109.5 degrees, staggered, the first anti to the heavy atom
/// two bonds away (TYR HH in the ring plane, anti to CE1). Rotatable hydrogens (OH, SH, NH3)
/// are thus placed by rule, not by hydrogen-bond optimisation as pdb2pqr does. A residue
/// whose hydrogens cannot all be placed (a missing heavy atom or neighbour) gets none (one
/// warning through ChargeOptions::log lists them; counted in @p summary). Never throws.
Structure add_polar_hydrogens(const Structure& structure, const ChargeOptions& options = {},
                              PolarHydrogenSummary* summary = nullptr);

// ---------------------------------------------------------------------------------------
// Potential
// ---------------------------------------------------------------------------------------

/// Dielectric models of the Coulomb sum.
enum class DielectricModel {
    /// The model that agrees best with APBS where the potential is evaluated
    /// (docs/properties.md): a constant eps = 30 for mesh vertices moved off the surface
    /// (ElectrostaticsOptions::offset != 0, as the APBS samples of the comparison are), and
    /// eps = 12 r on the vertices themselves (offset 0) and for plain points.
    /// ElectrostaticsOptions::dielectric is not used.
    Auto,
    Constant,           ///< eps(r) = ElectrostaticsOptions::dielectric
    DistanceDependent,  ///< eps(r) = ElectrostaticsOptions::dielectric * r (r in Angstrom)
};

/// Options of coulomb_potential(). The defaults (DielectricModel::Auto, 0.15 M of 1:1 salt,
/// evaluated on the vertices themselves) are those that agree best with APBS (linearised
/// Poisson-Boltzmann, protein dielectric 2, solvent 78.54, 0.15 M) on the solvent-excluded
/// surface of proteins: see docs/properties_electrostatics.md for the comparison.
/// ChimeraX `coulombic` is dielectric = 4, ionic_strength = 0, offset = 1.4 (and reports
/// kcal/(mol e): multiply kT/e by 0.5925).
struct ElectrostaticsOptions {
    DielectricModel dielectric_model = DielectricModel::Auto;
    /// eps_r (Constant) or k of eps = k r (DistanceDependent, 1/Angstrom); must be > 0
    /// (checked for every model, used by those two).
    double dielectric = 12.0;
    /// Ionic strength of a 1:1 salt, mol/L; 0 turns the Debye-Hueckel screening off. Must be
    /// in [0, 10].
    double ionic_strength = 0.15;
    /// Relative permittivity of the solvent, used only for the Debye length (the ions are in
    /// the solvent whatever the effective dielectric of the Coulomb term); must be > 0.
    double solvent_dielectric = 78.54;
    /// Temperature, kelvin, for kT and the Debye length; must be in (0, 1000].
    double temperature = 298.15;
    /// Atoms farther than this from a point are left out (a hard truncation, summed over a
    /// cell list); 0 (default) sums all atoms exactly. Must be 0 or > min_distance. With
    /// screening, a cut-off of 4 Debye lengths or more changes little.
    double cutoff = 0.0;
    /// Distances below this (Angstrom) count as this distance, so that a point on or next to
    /// an atom centre gets a large but finite value (a unit charge at distance 0 gives
    /// coulomb_factor() exp(-kappa d) / (eps(d) d) with d = min_distance). The default 1.0 is
    /// below every atomic radius, so it never changes a value on a molecular surface; must be
    /// > 0.
    double min_distance = 1.0;
    /// Mesh functions only: evaluate at each vertex moved this far (Angstrom) along its
    /// outward normal (area-weighted face normals; vertices of no face are not moved), as
    /// ChimeraX `coulombic` does (offset 1.4). 0 (default) evaluates at the vertices. May be
    /// negative; |offset| <= 100.
    double offset = 0.0;
    int threads = 0;  ///< 0: all cores (sums of under 1e6 atom-point pairs use one thread)
    /// Charge rules for structures without file charges (add_coulomb_potential_attribute).
    ChargeOptions charges;
    /// add_coulomb_potential_attribute: for PARSE charges on a structure without file
    /// charges, place the polar hydrogens first (add_polar_hydrogens()), so that their
    /// charges sit at their own positions (closer agreement with APBS; see
    /// docs/properties_electrostatics.md). false keeps the united-atom charges.
    bool polar_hydrogens = true;
    Logger log;         ///< debug figures (pairs, seconds)
    Progress progress;  ///< stage "electrostatics"; false cancels (throws Cancelled)
};

/// The potential in kT/e at each of @p points (Angstrom) of the point charges @p charges
/// (e, one per atom of @p structure, at the atom positions):
///
///   phi(x) = coulomb_factor(T) * sum_i q_i exp(-kappa r_i) / (eps(r_i) r_i),
///   r_i = max(|x - c_i|, min_distance), kappa = 1 / debye_length(I, eps_solvent, T),
///
/// summing atoms with r_i < cutoff only when a cut-off is set. Computed in single precision
/// per atom-point pair, accumulated in double: the error is below 2e-6 times the sum of the
/// magnitudes of the terms. The result does not depend on the number of threads.
///
/// Throws InvalidArgument naming Structure::source for: an empty structure, a charge count
/// that differs from the atom count, NaN or infinite charges or atom positions, non-finite
/// points, options out of range. Throws Cancelled when the progress callback returns false.
std::vector<double> coulomb_potential(const std::vector<Vec3>& points, const Structure& structure,
                                      const std::vector<double>& charges,
                                      const ElectrostaticsOptions& options = {});

/// The potential at the vertices of @p mesh (moved by ElectrostaticsOptions::offset along
/// their normals). Throws as above and InvalidArgument for a mesh without vertices.
std::vector<double> coulomb_potential(const Mesh& mesh, const Structure& structure,
                                      const std::vector<double>& charges,
                                      const ElectrostaticsOptions& options = {});

/// Computes coulomb_potential(mesh, structure, structure_charges(structure, options.charges))
/// (with the polar hydrogens placed first, see ElectrostaticsOptions::polar_hydrogens) and
/// stores it as the Float64 vertex attribute `potential_coulomb` (replacing one of that
/// name). Logs the charge summary (Info) through options.log. Throws as those functions.
void add_coulomb_potential_attribute(Mesh& mesh, const Structure& structure,
                                     const ElectrostaticsOptions& options = {});

}  // namespace molmra
