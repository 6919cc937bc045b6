/// @file reconstruct.hpp
/// @brief Synthesis (thesis eq. 5.3) and the filters of thesis chapter 6.
#pragma once

#include <molmra/callbacks.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh.hpp>
#include <optional>
#include <string>
#include <vector>

namespace molmra {

/// Soft-threshold denoising of details.
struct Denoise {
    /// Threshold (same unit as the attribute); a negative value means "auto": T = sigma =
    /// median|d| / 0.6745 over the finest level's details (the robust noise estimate; the
    /// universal threshold sigma sqrt(2 ln n) was measured to over-smooth, docs/algorithms.md).
    /// Applied per attribute to the detail vector norm: d <- d (1 - T/|d|) where |d| > T, else 0.
    /// With "auto", only noise-dominated levels (median |d| of the level below T) are thresholded,
    /// so that soft shrinkage of the large coarse details does not shrink the shape; an explicit
    /// threshold applies to every level.
    double threshold = -1.0;
};

struct ReconstructOptions {
    /// Level of the output mesh M^k (0 = finest, num_levels() = base).
    int level = 0;
    /// Gain per detail level (missing levels have gain 1). Set by the helpers below or
    /// directly; g > 1 enhances.
    std::vector<double> gains;
    /// Optional denoising, applied before the gains.
    std::optional<Denoise> denoise;
    /// Attributes the gains and denoising apply to (others are reconstructed exactly).
    /// Empty: "position" only.
    std::vector<std::string> filter_attributes;
    /// Threads (0: all available).
    int threads = 0;
    Progress progress;
};

/// Gains of a low-pass filter: detail levels k < L get 0.
std::vector<double> lowpass_gains(int num_levels, int L);
/// Gains of a high-pass filter: detail levels k > L get 0.
std::vector<double> highpass_gains(int num_levels, int L);
/// Gains of a band-pass filter: only levels A <= k <= B keep their details.
std::vector<double> band_gains(int num_levels, int A, int B);

/// Reconstructs M^level with its own connectivity and the (filtered) values of all
/// attributes. Vertices are renumbered compactly in increasing M^0 index order; the
/// attribute "mra_vertex" is not added. With level 0 and unit gains the result equals
/// the decomposed mesh to rounding (faces as the same set of oriented triangles).
/// Throws InvalidArgument for a bad level or attribute name.
Mesh reconstruct(const Hierarchy& h, const ReconstructOptions& options = {});

/// Detail magnitudes of detail level @p k: per attribute (in the hierarchy's order), one value
/// per vertex of M^0, |d| of that attribute's components at the vertices of M^k, 0 elsewhere.
/// Throws InvalidArgument if k is not in 0..num_levels()-1.
std::vector<std::vector<double>> detail_magnitudes(const Hierarchy& h, int k);

/// Per-vertex detail magnitude of detail level @p k on the full mesh M^0: attribute
/// "detail_<attr>" (|d| of each attribute's components) for every attribute, 0 at vertices
/// not in M^k. The mesh is M^0 reconstructed exactly.
Mesh detail_map(const Hierarchy& h, int k, const ReconstructOptions& options = {});

/// Per-level statistics.
struct LevelStats {
    int level = 0;
    Index vertices = 0;          ///< vertices of M^k
    Index removed = 0;           ///< vertices removed going to M^{k+1}
    Index fallback_rows = 0;     ///< rows whose weights fell back from the requested scheme
    std::vector<double> energy;  ///< per attribute: sum over rows of |d|^2
};
std::vector<LevelStats> level_stats(const Hierarchy& h);

}  // namespace molmra
