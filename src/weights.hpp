// Internal: relaxation weights of one vertex over its ordered 1-ring.
#pragma once

#include <cstddef>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh.hpp>

namespace molmra::detail {

/// Writes the relaxation weights of the vertex at @p x over its ordered ccw ring
/// (@p ring[0..n), closed or open) into @p w (n values, summing to 1) and returns the
/// scheme actually used. Rules (docs/algorithms.md):
/// - open ring (border vertex): chord-length interpolation between the two border
///   neighbours ring[0] and ring[n-1], zero weight on the others, whatever the scheme;
/// - Cotangent: w_j ~ cot a_j + cot b_j; unusable when a ring triangle is degenerate,
///   the sum is not clearly positive, or sum |w| > 3 sum w: then MeanValue;
/// - MeanValue: w_j ~ (tan(t_{j-1}/2) + tan(t_j/2)) / |x_j - x|; unusable when an angle
///   t is within 1e-6 of pi or an edge has zero length: then Uniform.
/// Normalizes @p w to sum 1; false (weights unusable) if a value is not finite, the sum is not
/// clearly positive (<= 1e-8 sum|w|) or sum|w| > 3 sum w.
bool normalize_weights(std::size_t n, double* w);

/// Cotangents of the corner angles of triangle (p0, p1, p2) into cot[0..3); NaN for all three
/// when a corner's sine is below 1e-10 (degenerate triangle).
void face_cotangents(const Vec3& p0, const Vec3& p1, const Vec3& p2, double* cot);

WeightScheme relaxation_weights(const Vec3& x, const Vec3* ring, std::size_t n, bool closed,
                                WeightScheme requested, double* w);

}  // namespace molmra::detail
