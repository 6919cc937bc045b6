/// @file curvature.hpp
/// @brief Discrete curvatures of a triangle mesh (Meyer, Desbrun, Schroeder and Barr 2003):
/// mean curvature from the cotangent mean-curvature normal over mixed Voronoi areas,
/// Gaussian curvature from the angle deficit, principal curvatures, shape index and
/// curvedness. Thesis eq. 2.1 and fig. 2.7; docs/properties.md.
#pragma once

#include <molmra/mesh.hpp>
#include <vector>

namespace molmra {

/// Per-vertex curvatures, each num_vertices() values. Units: 1/Angstrom for mean and
/// principal curvatures and curvedness, 1/Angstrom^2 for Gaussian curvature, when the mesh
/// is in Angstrom; the shape index has no unit.
///
/// Sign convention: with outward-oriented faces (prepare() and surface() give them), a
/// convex region has positive mean curvature and shape index (a sphere of radius R:
/// H = 1/R, K = 1/R^2, shape index 1), a concave pocket negative ones.
struct Curvature {
    /// Mixed Voronoi area of every vertex (Meyer et al. fig. 4); they sum to the mesh area.
    std::vector<double> area;
    /// Signed mean curvature H = (k1 + k2) / 2: half the length of the mean-curvature normal,
    /// signed by its direction against the area-weighted vertex normal.
    std::vector<double> mean;
    /// Gaussian curvature K = k1 k2: angle deficit (2 pi - sum of corner angles, pi - sum on
    /// a border) over the mixed area. Sums of K * area obey Gauss-Bonnet exactly on closed
    /// meshes (2 pi times the Euler characteristic) when no vertex is below the area floor
    /// (CurvatureOptions::min_area_fraction).
    std::vector<double> gaussian;
    /// Principal curvatures k1 >= k2: H +- sqrt(max(H^2 - K, 0)).
    std::vector<double> k1, k2;
    /// Koenderink's shape index (2 / pi) atan((k1 + k2) / (k1 - k2)) in [-1, 1]: 1 for a cap,
    /// 0.5 ridge, 0 saddle, -0.5 rut, -1 cup; 0 where the surface is flat (k1 = k2 = 0).
    std::vector<double> shape_index;
    /// Curvedness sqrt((k1^2 + k2^2) / 2).
    std::vector<double> curvedness;
};

struct CurvatureOptions {
    /// Border vertices: the cotangent formula lacks the faces beyond the border, so their
    /// mean curvature is biased; with `border_from_neighbours` (default) a border vertex takes
    /// the area-weighted mean of its interior neighbours' values (its own values if it has
    /// none), otherwise the one-sided formula is kept.
    bool border_from_neighbours = true;
    /// Area floor, as a fraction of the median mixed area of the mesh's vertices (0 turns it
    /// off). A vertex whose mixed area is below it (clusters of tiny triangles, such as those
    /// at the cusps of a solvent-excluded surface, where the one-vertex values reach 1e7 per
    /// square Angstrom) gets the curvatures of a patch instead: itself and its 1-ring, 2-ring
    /// or 3-ring, the first whose total area reaches the floor, with mean curvature from the
    /// patch's summed mean-curvature normals and Gaussian curvature from its summed angle
    /// deficits, both over the patch's area. Curvature::area keeps the vertex's own area.
    double min_area_fraction = 0.25;
};

/// Curvatures of every vertex of @p mesh. Preconditions: the mesh passes
/// molmra::validate() (an oriented 2-manifold, closed or with borders, no degenerate faces,
/// no isolated vertices); throws MeshError otherwise.
Curvature curvature(const Mesh& mesh, const CurvatureOptions& options = {});

/// Computes curvature() and stores it as Float64 vertex attributes `curvature_mean`,
/// `curvature_gaussian`, `curvature_k1`, `curvature_k2`, `shape_index` and `curvedness`
/// (replacing attributes of those names). Throws as curvature().
void add_curvature_attributes(Mesh& mesh, const CurvatureOptions& options = {});

}  // namespace molmra
