/// @file prepare.hpp
/// @brief Input preparation: turns a messy mesh (triangle soups, PyMOL exports) into a
/// valid, consistently oriented 2-manifold that decompose() accepts.
#pragma once

#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <string>

namespace molmra {

struct PrepareOptions {
    /// Vertices closer than `weld_tolerance * bbox diagonal` are merged (attributes of the
    /// first one kept). 0 merges exactly coincident positions only. Negative disables welding.
    /// NaN and infinity are an InvalidArgument.
    /// Exactly coincident vertices always merge together; the others are clustered greedily
    /// in index order (a vertex joins the nearest earlier kept vertex within the tolerance),
    /// so chains of close vertices do not collapse into one.
    double weld_tolerance = 1e-7;
    /// Faces whose area is at most `degenerate_area * diag^2` (diag: bounding box diagonal)
    /// are removed, as are faces with a repeated vertex. The default only catches faces that
    /// are flat to rounding error; 0 removes exactly zero-area faces only.
    double degenerate_area = 1e-14;
    /// Keep only the largest connected component (by face count).
    bool largest_component = false;
    /// Orient each closed component outward (positive enclosed volume).
    bool orient_outward = true;
    /// Name used in messages (usually the input file name).
    std::string source = "mesh";
    /// Receives one warning per kind of repair, with its count.
    Logger log;
};

/// What prepare() did; every non-zero count was also logged as a warning.
struct PrepareReport {
    Index welded_vertices = 0;
    Index degenerate_faces_removed = 0;
    Index duplicate_faces_removed = 0;
    Index nonmanifold_edges_cut = 0;
    Index nonmanifold_vertices_split = 0;
    Index faces_flipped = 0;
    Index components_flipped = 0;
    Index isolated_vertices_removed = 0;
    Index components = 0;
    Index components_dropped = 0;
};

/// Prepares @p mesh in place: welds duplicate vertices, removes degenerate and duplicate
/// faces, cuts non-manifold edges and splits non-manifold vertices (duplicating the
/// vertex per fan), orients every component consistently (and outward where closed),
/// removes unreferenced vertices, optionally keeps the largest component. On return
/// validate(mesh) holds. Throws MeshError (naming `options.source` and counting what is
/// wrong) when a repair is impossible, e.g. a non-orientable component or an empty result.
///
/// Details: faces around an edge with more than two faces are sorted by angle about it and
/// paired so that each pair bounds a wedge of interior (two solids touching along an edge
/// become two closed solids); faces that cannot be paired are cut off along the edge (in
/// rare configurations, such as a fin standing on a surface, a face is detached entirely).
/// Orientation: within each component the orientation of the majority of faces is kept;
/// faces_flipped counts the others. Vertex order is kept (split copies are appended), so a
/// valid mesh comes back unchanged. Debug-level log messages give the time of each phase.
PrepareReport prepare(Mesh& mesh, const PrepareOptions& options = {});

}  // namespace molmra
