/// @file surface.hpp
/// @brief Molecular surfaces as closed triangle meshes: solvent-excluded (SES),
/// solvent-accessible (SAS), van der Waals (vdW) and Gaussian surfaces of a Structure.
///
/// All lengths are in Angstrom, areas in Angstrom^2, volumes in Angstrom^3. The algorithm
/// (a sparse grid on the exact distance to the union of balls, contoured by dual marching
/// cubes or marching tetrahedra, projection of every vertex onto the exact surface, crease
/// refinement and a clean-up pass) is described in docs/surfaces.md.
#pragma once

#include <array>
#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <molmra/structure.hpp>
#include <vector>

namespace molmra {

/// The kind of molecular surface.
enum class SurfaceType {
    SES,       ///< solvent-excluded (Connolly) surface of a probe of radius `probe`
    SAS,       ///< solvent-accessible surface: union of spheres of radius r_i + probe
    VdW,       ///< van der Waals surface: union of spheres of radius r_i
    Gaussian,  ///< level set of a sum of atomic Gaussians
};

/// How the grid is contoured (docs/surfaces.md).
enum class SurfaceMesher {
    Auto,   ///< Dual for SES, Tetra for SAS, vdW and Gaussian
    Dual,   ///< dual marching cubes: one vertex per cell polygon, projected onto the surface;
            ///< about half the vertices of Tetra at the same spacing, well-shaped triangles
    Tetra,  ///< marching tetrahedra (Kuhn subdivision), then relaxation where needed
};

struct SurfaceOptions {
    SurfaceType type = SurfaceType::SES;
    double probe = 1.4;  ///< probe radius, Angstrom (SES and SAS); must be >= 0
    /// Grid spacing in Angstrom; 0 picks the default of the type: 0.5 for SES and Gaussian,
    /// 0.25 for SAS and 0.3 for vdW (their creases and narrow gaps need a finer grid for 0.5 %
    /// area accuracy against FreeSASA, see docs/surfaces.md).
    /// Must be 0 or in (0, 10].
    double spacing = 0.0;
    bool cavities = false;  ///< keep interior cavity components (dropped by default)
    /// Gaussian surface: atom i contributes exp(-decay * (|x - c_i|^2 / r_i^2 - 1)) and the
    /// surface is the level set of the sum at `gaussian_level` (ChimeraX-like defaults).
    /// Contributions below e^-9 times min(level, 1) are cut off. decay must be in [0.1, 50]
    /// (smaller ones reach so far that the sums become very slow; larger ones make creases
    /// sharper than the grid resolves) and level in [0.001, 1000].
    double gaussian_decay = 2.0;
    double gaussian_level = 1.0;
    SurfaceMesher mesher = SurfaceMesher::Auto;
    /// Improve triangle quality (edge collapses and flips keeping vertices on the surface).
    bool cleanup = true;
    /// Insert vertices on the creases (circles where two spheres meet) of SAS and vdW.
    bool creases = true;
    int threads = 0;  ///< 0: all cores
    /// Refuse (InvalidArgument) when the estimated memory exceeds this many bytes; 0 uses
    /// 80 % of the physical memory.
    double max_memory_bytes = 0.0;
    Logger log;
    Progress progress;
};

/// Per-component figures of a surface mesh.
struct SurfaceComponent {
    std::size_t vertices = 0, faces = 0;
    double area = 0.0;    ///< Angstrom^2
    double volume = 0.0;  ///< enclosed volume, Angstrom^3 (negative for a cavity's inner wall)
    long long euler = 0;  ///< V - E + F
    bool cavity = false;
};

struct SurfaceReport {
    std::vector<SurfaceComponent> components;  ///< outer components first, by area
    double area = 0.0, volume = 0.0;           ///< totals of the kept components
    std::size_t cavities_dropped = 0;
    /// Triangles by minimum angle: [0,10), [10,20), [20,30), [30,40), [40,50), [50,60] degrees.
    std::array<std::size_t, 6> min_angle_histogram{};
    double spacing = 0.0;  ///< grid spacing used, Angstrom
    /// Largest distance of a vertex from the exact surface, Angstrom (SES, SAS, vdW: distance
    /// to the exact surface; Gaussian: |level - field| / |gradient|).
    double max_surface_error = 0.0;
    std::size_t blocks = 0;  ///< grid blocks (8^3 cells) visited near the surface
    /// Dual mesher: pairs of vertices that two quads would have joined by two edges, mended
    /// by a vertex inserted on one of them (docs/surfaces.md).
    std::size_t doubled_edges_split = 0;
    double seconds_field = 0.0;  ///< time of the field evaluation and contouring
    double seconds_total = 0.0;
};

/// The surface of @p structure's atoms (positions and radii in Angstrom): a closed,
/// consistently outward-oriented 2-manifold per component with no degenerate triangles
/// (molmra::validate passes), with Int32 vertex attributes "atom_serial", "residue_number"
/// and "chain_index" of each vertex's nearest atom (for SES and vdW: nearest atom surface;
/// SAS: nearest expanded sphere). Fills @p report if given.
///
/// Throws InvalidArgument for an empty structure, non-finite or negative atom radii, a probe
/// < 0, a spacing < 0 or > 10, Gaussian parameters <= 0, the dual mesher asked for a SAS or
/// vdW surface, or a grid whose estimated memory exceeds the limit; Cancelled if the progress
/// callback returns false.
Mesh surface(const Structure& structure, const SurfaceOptions& options = {},
             SurfaceReport* report = nullptr);

}  // namespace molmra
