/// @file shapes.hpp
/// @brief Generated test shapes with known properties (area, Euler characteristic).
///
/// All shapes are valid, consistently outward-oriented 2-manifolds (validate() holds).
#pragma once

#include <molmra/mesh.hpp>

#include <cstdint>

namespace molmra {

/// Icosahedron subdivided @p subdivisions times 1:4 and projected on the sphere of radius
/// @p radius: 10 * 4^s + 2 vertices, Euler characteristic 2.
Mesh make_icosphere(int subdivisions, double radius = 1.0);

/// Icosphere whose vertices are displaced radially by uniform noise of amplitude
/// @p amplitude * radius (deterministic for a given @p seed).
Mesh make_noisy_sphere(int subdivisions, double amplitude, std::uint32_t seed = 1, double radius = 1.0);

/// A protein-like blob: icosphere displaced radially by a sum of smooth bumps of random
/// centres and sizes (deterministic for @p seed). Used for large benchmarks.
Mesh make_blob(int subdivisions, std::uint32_t seed = 1, double radius = 20.0);

/// Torus with @p nu x @p nv vertices, major radius @p R and minor radius @p r (Euler 0).
Mesh make_torus(int nu, int nv, double R = 2.0, double r = 0.7);

/// A closed genus-2 surface (Euler characteristic -2), built by contouring-free
/// construction: two tori joined. @p resolution controls its vertex count (>= 8).
Mesh make_double_torus(int resolution);

/// An open square patch of (n+1)^2 vertices on a wavy height field z = a sin(x) cos(y),
/// with one border loop (Euler characteristic 1).
Mesh make_patch(int n, double amplitude = 0.2);

/// Concatenates @p b to @p a (indices of b shifted); attributes must match by name.
Mesh merge_meshes(const Mesh& a, const Mesh& b);

}  // namespace molmra
