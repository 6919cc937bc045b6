/// @file decompose.hpp
/// @brief Irregular multiresolution decomposition (thesis 5.1-5.3; Roy, Foufou, Truchetet).
#pragma once

#include <molmra/callbacks.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh.hpp>

namespace molmra {

struct DecomposeOptions {
    /// Collapse cost ordering candidates and choosing parents. Dihedral gave the coarse
    /// levels closest to the input (docs/performance.md, "Collapse costs").
    CollapseCost cost = CollapseCost::Dihedral;
    /// Relaxation weights; see docs/algorithms.md for the fallback rules.
    WeightScheme weights = WeightScheme::Cotangent;
    /// A component stops being simplified when it reaches this many vertices, or more where
    /// its genus needs it (the minimal triangulation size of its genus). Must be >= 4.
    Index min_vertices = 10;
    /// Maximum number of detail levels (0: no limit).
    int max_levels = 0;
    /// Collapses creating a face whose smallest angle is below this (degrees) are refused.
    double min_angle_degrees = 1.0;
    /// Threads (0: all available).
    int threads = 0;
    Logger log;
    Progress progress;
};

/// Decomposes @p mesh (which must satisfy validate(); see prepare()) into a hierarchy of
/// coarser meshes and details for positions and every attribute.
/// Each level removes a maximal independent set of valid half-edge collapses visited by
/// increasing cost. Throws MeshError if the mesh is invalid, InvalidArgument for bad
/// options, Cancelled if the progress callback cancels.
Hierarchy decompose(const Mesh& mesh, const DecomposeOptions& options = {});

}  // namespace molmra
