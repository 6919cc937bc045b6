/// @file hydrophobicity.hpp
/// @brief Per-vertex hydrophobicity of a molecular surface from the residues of a Structure:
/// the value of the residue of the nearest atom (MaSIF convention) and a smooth field of
/// atomic contributions with a Gaussian distance decay; and the nearest-atom query (AtomGrid,
/// nearest_atoms) that other per-atom properties reuse. See docs/properties.md.
///
/// Sign convention: for every scale, positive means hydrophobic. Kyte-Doolittle and Eisenberg
/// are used as published; the Wimley-White octanol scale (a transfer free energy, negative =
/// hydrophobic) and the Hopp-Woods scale (a hydrophilicity, positive = hydrophilic) are
/// negated.
///
/// Scales (values per residue, positive = hydrophobic as stored here):
///
/// | residue | KyteDoolittle | Eisenberg | WimleyWhiteOctanol | HoppWoods |
/// |---|---|---|---|---|
/// | ILE | 4.5 | 1.38 | 1.12 | 1.8 |
/// | VAL | 4.2 | 1.08 | 0.46 | 1.5 |
/// | LEU | 3.8 | 1.06 | 1.25 | 1.8 |
/// | PHE | 2.8 | 1.19 | 1.71 | 2.5 |
/// | CYS | 2.5 | 0.29 | 0.02 | 1.0 |
/// | MET | 1.9 | 0.64 | 0.67 | 1.3 |
/// | ALA | 1.8 | 0.62 | -0.50 | 0.5 |
/// | GLY | -0.4 | 0.48 | -1.15 | 0.0 |
/// | THR | -0.7 | -0.05 | -0.25 | 0.4 |
/// | SER | -0.8 | -0.18 | -0.46 | -0.3 |
/// | TRP | -0.9 | 0.81 | 2.09 | 3.4 |
/// | TYR | -1.3 | 0.26 | 0.71 | 2.3 |
/// | PRO | -1.6 | 0.12 | -0.14 | 0.0 |
/// | HIS | -3.2 | -0.40 | -2.33 (His+; -0.11 His0) | 0.5 |
/// | GLU | -3.5 | -0.74 | -3.63 (Glu-; -0.11 Glu0) | -3.0 |
/// | GLN | -3.5 | -0.85 | -0.77 | -0.2 |
/// | ASP | -3.5 | -0.90 | -3.64 (Asp-; -0.43 Asp0) | -3.0 |
/// | ASN | -3.5 | -0.78 | -0.85 | -0.2 |
/// | LYS | -3.9 | -1.50 | -2.80 (Lys+) | -3.0 |
/// | ARG | -4.5 | -2.53 | -1.81 (Arg+) | -3.0 |
///
/// Sources: Kyte and Doolittle, J. Mol. Biol. 157:105 (1982); Eisenberg, Schwarz, Komaromy and
/// Wall, J. Mol. Biol. 179:125 (1984), normalised consensus scale; Wimley, Creamer and White,
/// Biochemistry 35:5109 (1996), whole-residue water-to-octanol free energies in kcal/mol
/// (here -dG_woct); Hopp and Woods, PNAS 78:3824 (1981), hydrophilicity (here negated).
///
/// Residue names (upper-cased and trimmed): the 20 standard names; protonation and force-field
/// variants map to their parent (HID, HIE, HIP, HSD, HSE, HSP, HISD, HISE, HISH, HISA, HISB ->
/// HIS; ASH, ASPH -> ASP; GLH, GLUH -> GLU; LYN, LYSH, LYSN -> LYS; CYX, CYM, CYS2, CYSH ->
/// CYS; Amber terminal names NALA, CALA, ... -> ALA, ...), where the Wimley-White scale takes
/// the neutral values for the explicitly neutral names (HID, HIE, HSD, HSE, HISD, HISE, HISA,
/// HISB -> His0, ASH, ASPH -> Asp0, GLH, GLUH -> Glu0) and the charged ones otherwise (as
/// ChimeraX's Wimley-White attribute file does for plain HIS, ASP, GLU); modified amino acids
/// map to their parent (MSE -> MET, SEC -> CYS, PYL -> LYS, SEP -> SER, TPO -> THR, PTR -> TYR,
/// HYP -> PRO, MLY, M3L, ALY, KCX -> LYS, CSO, CSD, CME, OCS -> CYS, NLE -> LEU, FME -> MET,
/// PCA -> GLU, D-amino acids DAL, DLE, ... -> their L form); ASX and GLX take the mean of ASP
/// and ASN, GLU and GLN. Nucleotides (A, C, G, U, T, I, N, DA, DC, DG, DT, DU, DI, DN, RA, RC,
/// RG, RU and the Amber 5'/3' variants), waters (HOH, WAT, DOD, H2O, SOL, TIP3) and peptide
/// caps (ACE, NME, NMA, NH2) get 0 without a warning: the scales are defined for amino acids
/// only and 0 is their neutral point. Any other name (ligands, ions, UNK) gets 0 with one
/// warning per residue name.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <molmra/structure.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace molmra {

/// A uniform cell grid over the atom centres of a Structure, for nearest-atom and
/// within-radius queries. Built once in O(atoms); queries are const and thread-safe.
/// The cell size adapts so the grid never has more than about 4 cells per atom (plus a
/// constant), whatever the spread of the atoms.
class AtomGrid {
public:
    /// Builds the grid over the centres and radii of @p structure's atoms. Throws
    /// InvalidArgument, naming structure.source, for an empty structure, more than 2^32 - 1
    /// atoms, or an atom with non-finite coordinates or a non-finite or negative radius.
    explicit AtomGrid(const Structure& structure);

    std::size_t size() const { return centre_.size(); }
    const Vec3& centre(Index atom) const { return centre_[atom]; }
    double radius(Index atom) const { return radius_[atom]; }
    double max_radius() const { return rmax_; }

    /// The atom whose surface is nearest to @p x, i.e. minimising |x - c_i| - r_i (the rule
    /// surface() uses for its vertex labels on SES and vdW surfaces); ties go to the lowest
    /// atom index. @p distance, if given, receives that minimum in Angstrom (negative inside
    /// an atom). @p x must be finite.
    Index nearest(const Vec3& x, double* distance = nullptr) const;

    /// Calls `f(atom, d)` for every atom whose centre lies within @p radius of @p x (closed
    /// ball), with d = |x - c_atom|, in no particular order.
    template <class F>
    void for_each_within(const Vec3& x, double radius, F&& f) const {
        visit(x, radius, [&](std::uint32_t slot, double d2) { f(items_[slot], std::sqrt(d2)); });
    }

private:
    // Calls f(slot, squared distance) for the atoms within radius of x; slot indexes the
    // cell-ordered arrays (items_, sorted_centre_, sorted_radius_).
    template <class F>
    void visit(const Vec3& x, double radius, F&& f) const {
        int lo[3], hi[3];
        cell_range(x, radius, lo, hi);
        const double r2 = radius * radius;
        for (int k = lo[2]; k <= hi[2]; ++k) {
            const double gz = gap2(x[2], k, 2);
            if (gz > r2) continue;
            for (int j = lo[1]; j <= hi[1]; ++j) {
                const double gy = gz + gap2(x[1], j, 1);
                if (gy > r2) continue;
                for (int i = lo[0]; i <= hi[0]; ++i) {
                    if (gy + gap2(x[0], i, 0) > r2) continue;
                    const std::size_t c = cell_index(i, j, k);
                    for (std::uint32_t s = start_[c]; s < start_[c + 1]; ++s) {
                        const double d2 = (x - sorted_centre_[s]).squaredNorm();
                        if (d2 <= r2) f(s, d2);
                    }
                }
            }
        }
    }
    void cell_range(const Vec3& x, double radius, int lo[3], int hi[3]) const;
    // Squared distance along axis a from coordinate v to the slab of cell c (0 inside).
    double gap2(double v, int c, int a) const {
        const double l = origin_[a] + c * cell_, h = l + cell_;
        const double d = v < l ? l - v : (v > h ? v - h : 0.0);
        return d * d;
    }
    std::size_t cell_index(int i, int j, int k) const {
        return static_cast<std::size_t>(i) +
               static_cast<std::size_t>(n_[0]) *
                   (static_cast<std::size_t>(j) + static_cast<std::size_t>(n_[1]) * k);
    }
    std::vector<Vec3> centre_;
    std::vector<double> radius_;
    double rmax_ = 0.0;
    Vec3 origin_ = Vec3::Zero(), hi_ = Vec3::Zero();  // bounding box of the centres
    double cell_ = 1.0;
    int n_[3] = {1, 1, 1};
    std::vector<std::uint32_t> start_;   // CSR: atoms of cell c are items_[start_[c], start_[c+1])
    std::vector<Index> items_;           // atom index of each slot
    std::vector<Vec3> sorted_centre_;    // centres in slot order
    std::vector<double> sorted_radius_;  // radii in slot order
};

/// For every vertex of @p mesh, the index into structure.atoms of the atom whose surface is
/// nearest (AtomGrid::nearest; ties to the lowest index), computed in parallel. On a surface()
/// mesh this is the atom of its "atom_serial"/"residue_number" labels (SAS labels add the
/// probe to every radius, which does not change the minimising atom).
/// @p distances, if given, receives |x - c_i| - r_i of that atom per vertex.
/// Throws InvalidArgument as AtomGrid, or for a vertex with a non-finite position.
std::vector<Index> nearest_atoms(const Mesh& mesh, const Structure& structure,
                                 std::vector<double>* distances = nullptr);

/// Options of check_mesh_fits().
struct MeshFitOptions {
    /// A vertex farther than this from every atom surface (|x - c_i| - r_i, Angstrom, > 0)
    /// is "far".
    double max_distance = 10.0;
    /// More than this fraction of far vertices (in [0, 1]) is an error; fewer give one warning.
    double max_far_fraction = 0.01;
    Logger log;  ///< the warning for far vertices below the limit
};

/// Checks that @p mesh belongs to @p structure (is a surface of its atoms, in its
/// coordinates), as every per-atom property needs; @p who prefixes the messages (e.g.
/// "electrostatics"). Throws InvalidArgument naming structure.source when the bounding boxes
/// are disjoint (the atoms' grown by the largest radius + max_distance), when more than
/// max_far_fraction of the vertices are farther than max_distance from every atom surface, for
/// an empty structure or mesh, a non-finite vertex, bad atoms (see AtomGrid) or options out of
/// range. hydrophobicity() makes the same test on its own nearest-atom pass.
void check_mesh_fits(const Mesh& mesh, const Structure& structure, std::string_view who,
                     const MeshFitOptions& options = {});

/// Residue hydrophobicity scales; see the file comment for values and sources.
enum class HydrophobicityScale { KyteDoolittle, Eisenberg, WimleyWhiteOctanol, HoppWoods };

/// "kyte_doolittle", "eisenberg", "wimley_white_octanol", "hopp_woods".
std::string_view hydrophobicity_scale_name(HydrophobicityScale scale);

/// Parses a scale name (case-insensitive): the names of hydrophobicity_scale_name() and the
/// short forms "kd", "eisenberg", "ww", "hw" (also "wimley_white", "hopp-woods" with '-' for
/// '_'). Throws InvalidArgument listing the valid names otherwise.
HydrophobicityScale parse_hydrophobicity_scale(std::string_view name);

/// Smallest and largest value of @p scale over its residues (positive = hydrophobic).
std::pair<double, double> hydrophobicity_range(HydrophobicityScale scale);

/// The value of residue @p residue_name (case and surrounding blanks ignored) in @p scale,
/// after the name mapping of the file comment: 0 for nucleotides, waters and caps;
/// std::nullopt for a name the mapping does not know.
std::optional<double> residue_hydrophobicity(HydrophobicityScale scale,
                                             std::string_view residue_name);

/// Name of the nearest-atom attribute: "kd_hydropathy" for Kyte-Doolittle,
/// "hydropathy_eisenberg", "hydropathy_wimley_white", "hydropathy_hopp_woods" otherwise.
std::string hydropathy_attribute_name(HydrophobicityScale scale);
/// Name of the field attribute: "hydrophobicity_field" for Kyte-Doolittle,
/// "hydrophobicity_field_eisenberg", "hydrophobicity_field_wimley_white",
/// "hydrophobicity_field_hopp_woods" otherwise.
std::string hydrophobicity_field_attribute_name(HydrophobicityScale scale);

/// What hydrophobicity() computes.
enum class HydrophobicityMode {
    /// The scale value of the residue of the nearest atom (AtomGrid::nearest), as MaSIF.
    NearestAtom,
    /// The smooth field: every atom i carries h_i, the value of its residue, and
    /// field(x) = sum_i h_i w(d_i) / sum_i w(d_i), d_i = |x - c_i| (atom centre), with
    /// w(d) = exp(-d^2 / (2 decay_length^2)) S(d) and S a C1 smoothstep taper from 1 at
    /// d = 0.8 cutoff to 0 at d = cutoff (S(d) = t^2 (3 - 2t), t = (cutoff - d) / (0.2 cutoff)
    /// clamped to [0, 1]). A convex combination of residue values: it lies within
    /// hydrophobicity_range() and is continuous (C1 in x). A vertex with no atom centre
    /// within the cutoff takes its NearestAtom value. A Gaussian-weighted local mean of the
    /// residue values, in the spirit of molecular lipophilicity potentials with a smooth
    /// distance function.
    Field,
};

/// Options of hydrophobicity() and add_hydrophobicity_attributes().
struct HydrophobicityOptions {
    HydrophobicityScale scale = HydrophobicityScale::KyteDoolittle;
    /// Which values hydrophobicity() returns (add_hydrophobicity_attributes() stores both).
    HydrophobicityMode mode = HydrophobicityMode::NearestAtom;
    /// Field: standard deviation of the Gaussian decay, Angstrom; in (0, 10].
    double decay_length = 1.5;
    /// Field: atoms farther than this from a vertex (centre distance) do not contribute,
    /// Angstrom; in (0, 30]. The taper starts at 0.8 * cutoff.
    double cutoff = 5.0;
    /// Mesh/structure mismatch test: a vertex farther than this from every atom surface
    /// (|x - c_i| - r_i, Angstrom, > 0) is "far".
    double max_distance = 10.0;
    /// More than this fraction of far vertices (in [0, 1]) is an InvalidArgument; fewer give
    /// one warning.
    double max_far_fraction = 0.01;
    int threads = 0;  ///< 0: all cores
    /// One warning per residue name not in the scale (its atoms get 0) and one for far
    /// vertices below the limit.
    Logger log;
};

/// Per-vertex hydrophobicity of @p mesh (in Angstrom, in the coordinates of @p structure)
/// under options.scale and options.mode; num_vertices() values. The mesh may be any point set
/// (faces are not used).
///
/// Throws InvalidArgument, naming structure.source and the problem, for: an empty structure;
/// a mesh without vertices; a vertex with a non-finite position; bad atoms (see AtomGrid);
/// options out of range; a mesh that does not belong to the structure: bounding boxes
/// disjoint (the mesh's and the atoms' grown by max_radius + max_distance), or more than
/// max_far_fraction of the vertices farther than max_distance from every atom surface.
std::vector<double> hydrophobicity(const Mesh& mesh, const Structure& structure,
                                   const HydrophobicityOptions& options = {});

/// Computes both modes (one nearest-atom pass) and stores them as Float64 vertex attributes
/// hydropathy_attribute_name(options.scale) (e.g. "kd_hydropathy") and
/// hydrophobicity_field_attribute_name(options.scale) (e.g. "hydrophobicity_field"),
/// replacing attributes of those names; options.mode is ignored. Throws as hydrophobicity();
/// the mesh is unchanged then.
void add_hydrophobicity_attributes(Mesh& mesh, const Structure& structure,
                                   const HydrophobicityOptions& options = {});

}  // namespace molmra
