// Internal: the synthesis loop shared by reconstruct() and detail_map().
#pragma once

#include <molmra/callbacks.hpp>
#include <molmra/hierarchy.hpp>
#include <span>
#include <string>
#include <vector>

namespace molmra::detail {

struct SynthesisOptions {
    int level = 0;
    std::vector<double> gains;
    std::vector<char> mask;  // per component: 1 if the gains apply (empty: all)
    const std::vector<std::vector<double>>* details = nullptr;  // replaces the levels' details
    int threads = 0;
    Progress progress;
};

/// Per row of @p details (rows x @p nc values), the norm of components [off, off + width).
std::vector<double> detail_norms(std::span<const double> details, int nc, int off, int width);
/// The median of @p x (the upper one for an even count; 0 for none).
double median(std::vector<double> x);

/// Component mask of the named attributes ("position" if @p names is empty).
std::vector<char> filter_mask(const Hierarchy& h, const std::vector<std::string>& names);
/// Copy of all levels' details, soft-thresholded on the masked attributes.
std::vector<std::vector<double>> denoised_details(const Hierarchy& h, const std::vector<char>& mask,
                                                  double threshold);
/// Values of all components at every vertex of M^level (num_vertices x num_components,
/// entries of vertices not in M^level are unspecified).
void synthesize(const Hierarchy& h, const SynthesisOptions& opt, Buffer<double>& values);
/// Faces of M^k (M^0 indices), from the ordered rings of level k or the base.
std::vector<Face> level_faces(const Hierarchy& h, int k);
/// The mesh M^k with compact vertex numbering (increasing M^0 index).
Mesh make_level_mesh(const Hierarchy& h, int k, const Buffer<double>& values);

}  // namespace molmra::detail
