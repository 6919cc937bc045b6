/// @file hierarchy.hpp
/// @brief The multiresolution hierarchy produced by decompose(), and its file format
/// (.mra, documented in docs/format.md).
///
/// Level naming: M^0 is the prepared input (finest), M^K the base (coarsest). Detail level
/// k (0 <= k < K) holds, for every vertex of M^k, its relaxation weights over its ordered
/// 1-ring in M^k and its detail d = f - sum_j w_j f_j for positions and every attribute.
/// Vertices keep their M^0 indices at every level (half-edge collapse sub-samples).
#pragma once

#include <cstdint>
#include <molmra/buffer.hpp>
#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <string>
#include <vector>

namespace molmra {

/// Relaxation weights.
enum class WeightScheme : std::uint8_t {
    Cotangent = 0,  ///< normalized cotangent weights (Roy et al.; default)
    MeanValue = 1,  ///< mean-value coordinates (Floater), always positive
    Uniform = 2,    ///< 1 / valence
};

/// Collapse cost used to order candidates and pick each vertex's parent.
enum class CollapseCost : std::uint8_t {
    Edge = 0,      ///< edge length |v - p| (Roy 2005)
    Quadric = 1,   ///< Garland-Heckbert quadric error of moving v onto p
    Dihedral = 2,  ///< bending of the re-triangulated neighbourhood (thesis 5.3)
};

std::string_view to_string(WeightScheme s);
std::string_view to_string(CollapseCost c);
/// Parses "cotan"/"cotangent", "meanvalue", "uniform"; throws InvalidArgument.
WeightScheme parse_weight_scheme(std::string_view s);
/// Parses "edge", "quadric", "dihedral"; throws InvalidArgument.
CollapseCost parse_collapse_cost(std::string_view s);

/// Name, width and file storage type of one attribute; the hierarchy's components are
/// the attributes' components in order, "position" (width 3) first.
struct AttributeInfo {
    std::string name;
    int width = 1;
    ScalarType type = ScalarType::Float64;
};

/// One detail level k: everything needed to go from M^{k+1} to M^k.
struct Level {
    /// Vertices of M^k, strictly increasing. Every per-row array below follows this order.
    Buffer<Index> rows;
    /// The vertices removed by this level (a subset of rows, no two adjacent in M^k), in
    /// collapse order; the other rows are the vertices of M^{k+1}.
    Buffer<Index> removed;
    /// Per removed vertex (same order as `removed`): the vertex-split record, i.e. the
    /// parent p it was collapsed into and the left and right vertices of the collapsed
    /// edge (faces (v, p, left) and (p, v, right) of M^k); right is kInvalid for a border edge.
    Buffer<Index> parent, left, right;
    /// Per row: 1 if the row's ring is closed (interior vertex), 0 if open (border vertex).
    Buffer<std::uint8_t> closed;
    /// CSR over rows: the ordered (counter-clockwise) 1-ring of rows[i] in M^k is
    /// ring[offsets[i] .. offsets[i+1]) with relaxation weights weights[...].
    Buffer<std::uint32_t> offsets;  ///< rows.size() + 1 entries, offsets[0] == 0
    Buffer<Index> ring;
    /// Relaxation weights, parallel to ring, in single precision: they are normalized to sum 1
    /// in double precision and then rounded, so a row's sum is 1 to about 1e-7. The details are
    /// computed with the rounded values, so reconstruction stays exact (to double rounding).
    Buffer<float> weights;
    /// Per row: the WeightScheme actually used (a fallback may replace the requested one).
    Buffer<std::uint8_t> scheme;
    /// Details, rows.size() * num_components values, row-major.
    Buffer<double> details;
};

/// The complete multiresolution hierarchy.
struct Hierarchy {
    /// Vertices of M^0.
    Index num_vertices = 0;
    std::vector<AttributeInfo> attributes;
    /// Options that produced it (for information).
    CollapseCost cost = CollapseCost::Edge;
    WeightScheme weights = WeightScheme::Cotangent;
    /// Base mesh M^K: its vertices (M^0 indices, increasing), faces (M^0 indices) and the
    /// values of all components at its vertices (base_vertices.size() * num_components()).
    std::vector<Index> base_vertices;
    std::vector<Face> base_faces;
    std::vector<double> base_values;
    /// Detail levels, 0 = finest.
    std::vector<Level> levels;

    int num_components() const;
    int num_levels() const { return static_cast<int>(levels.size()); }
    /// Number of vertices of M^k, 0 <= k <= num_levels().
    Index level_vertices(int k) const;
    /// Offset of attribute @p name's first component; throws InvalidArgument if absent.
    int component_offset(std::string_view name) const;
    /// Bytes held in memory by the hierarchy's arrays.
    std::size_t memory_bytes() const;
};

/// Checks every structural invariant of @p h (sizes, index ranges, CSR offsets, finite
/// values, rows of M^k being exactly the removed plus the survivors); throws IoError
/// prefixed by @p source when one fails. read_hierarchy() calls it.
void validate(const Hierarchy& h, const std::string& source = "hierarchy");

/// Writes @p h to @p path (format in docs/format.md) atomically; gzip-compressed when the
/// name ends in `.gz` (case-insensitive; then built in memory first). Throws IoError.
void write_hierarchy(const std::string& path, const Hierarchy& h);
/// Reads and validates a hierarchy file, plain or gzip-compressed. A corrupt, truncated, foreign or
/// future-version file gives an IoError naming the file and what is wrong.
Hierarchy read_hierarchy(const std::string& path);
/// Serializes to / parses from memory (what write_hierarchy and read_hierarchy use);
/// @p source names the data in error messages.
std::string serialize_hierarchy(const Hierarchy& h);
Hierarchy parse_hierarchy(const std::string& bytes, const std::string& source);

}  // namespace molmra
