/// @file shapes.hpp
/// @brief Generated test shapes with known properties (area, Euler characteristic).
///
/// All shapes are valid, consistently outward-oriented 2-manifolds (validate() holds) and
/// deterministic. Out-of-range arguments throw InvalidArgument.
#pragma once

#include <cstdint>
#include <molmra/mesh.hpp>

namespace molmra {

/// Icosahedron subdivided @p subdivisions times 1:4 and projected on the sphere of radius
/// @p radius: 10 * 4^s + 2 vertices, Euler characteristic 2. @p subdivisions in [0, 12],
/// @p radius > 0.
Mesh make_icosphere(int subdivisions, double radius = 1.0);

/// Icosphere whose vertices are displaced radially by uniform noise of amplitude
/// @p amplitude * radius (deterministic for a given @p seed). @p amplitude in [0, 1), so the
/// surface stays star-shaped (embedded).
Mesh make_noisy_sphere(int subdivisions, double amplitude, std::uint32_t seed = 1,
                       double radius = 1.0);

/// A protein-like blob: icosphere displaced radially by a sum of 30 smooth, compactly
/// supported bumps and dents of random centres and sizes (deterministic for @p seed); the
/// radius stays positive, so the surface is star-shaped. Used for large benchmarks
/// (subdivisions 9: 2.6M vertices in well under a second in a Release build).
Mesh make_blob(int subdivisions, std::uint32_t seed = 1, double radius = 20.0);

/// Torus with @p nu x @p nv vertices, major radius @p R and minor radius @p r (Euler 0).
/// Vertex (i, j) = i * nv + j lies at major angle 2 pi i / nu, minor angle 2 pi j / nv.
/// Requires nu, nv >= 3 and R > r > 0.
Mesh make_torus(int nu, int nv, double R = 2.0, double r = 0.7);

/// A closed genus-2 surface (Euler characteristic -2), built by contouring-free
/// construction: two tori joined. @p resolution controls its vertex count (>= 8).
/// Construction: two tori (R = 1.2, r = 0.5, @p resolution vertices around the minor
/// circle) side by side along x; a square patch of quads is cut out of each where they face
/// each other, and a short tube joins the two holes. The vertex count grows as
/// resolution^2 (about 7 * resolution^2). @p resolution in [8, 4096].
Mesh make_double_torus(int resolution);

/// An open square patch of (n+1)^2 vertices on a wavy height field z = a sin(x) cos(y),
/// with one border loop (Euler characteristic 1). x and y span [-pi, pi]; vertex
/// (i, j) = j * (n + 1) + i; normals point up (+z). @p n in [1, 30000].
Mesh make_patch(int n, double amplitude = 0.2);

/// Concatenates @p b to @p a (indices of b shifted); attributes must match by name and
/// width (their order may differ; a's order is kept), otherwise InvalidArgument.
Mesh merge_meshes(const Mesh& a, const Mesh& b);

}  // namespace molmra
