/// @file mesh.hpp
/// @brief The one concrete mesh type of molmra: an indexed triangle mesh in double
/// precision with per-vertex attributes held as named arrays, and its validation.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace molmra {

/// Vertex and face indices are 32-bit.
using Index = std::uint32_t;
/// The invalid index sentinel.
inline constexpr Index kInvalid = std::numeric_limits<Index>::max();
/// A triangle: three vertex indices, counter-clockwise seen from outside.
using Face = std::array<Index, 3>;
/// A point or vector in Angstrom (or the mesh's own unit).
using Vec3 = Eigen::Vector3d;

/// The storage type an attribute had in its file (PLY property type). Values are always
/// held as doubles; the type is only a hint that writers use to write the values back as
/// they were read. Float64 is the default for computed attributes.
enum class ScalarType : std::uint8_t {
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Float32,
    Float64
};

/// Name of a ScalarType as PLY spells it ("char", "uchar", ..., "double").
std::string_view ply_type_name(ScalarType t);

/// A named per-vertex attribute: @c width doubles per vertex, vertex-major
/// (`data[v * width + c]`). Positions are the attribute "position" of width 3.
struct Attribute {
    std::string name;
    int width = 1;
    ScalarType type = ScalarType::Float64;
    std::vector<double> data;

    double* at(Index v) { return data.data() + static_cast<std::size_t>(v) * width; }
    const double* at(Index v) const { return data.data() + static_cast<std::size_t>(v) * width; }
};

/// An indexed triangle mesh.
///
/// Invariants (checked by molmra::validate): every attribute holds exactly
/// `num_vertices() * width` values; attribute 0 is "position" (width 3); face indices are
/// below `num_vertices()`. Connectivity conditions (manifoldness, orientation) are checked
/// by validate() too, but a Mesh may hold any triangle soup until it is prepared.
class Mesh {
public:
    /// An empty mesh with the "position" attribute.
    Mesh();

    Index num_vertices() const { return num_vertices_; }
    Index num_faces() const { return static_cast<Index>(faces_.size()); }

    std::vector<Face>& faces() { return faces_; }
    const std::vector<Face>& faces() const { return faces_; }

    /// Position of vertex @p v (precondition: v < num_vertices()).
    Vec3 position(Index v) const {
        const double* p = attributes_[0].at(v);
        return {p[0], p[1], p[2]};
    }
    void set_position(Index v, const Vec3& p) {
        double* q = attributes_[0].at(v);
        q[0] = p.x();
        q[1] = p.y();
        q[2] = p.z();
    }
    /// The flat position array, 3 * num_vertices() doubles.
    std::vector<double>& positions() { return attributes_[0].data; }
    const std::vector<double>& positions() const { return attributes_[0].data; }

    /// Appends a vertex at @p p; other attributes get zeros. Returns its index.
    Index add_vertex(const Vec3& p);
    /// Appends a face (no checks; see validate()).
    void add_face(Index a, Index b, Index c) { faces_.push_back({a, b, c}); }
    /// Sets the vertex count; every attribute is resized (new values are zero).
    void resize_vertices(Index n);

    /// All attributes, "position" first.
    std::vector<Attribute>& attributes() { return attributes_; }
    const std::vector<Attribute>& attributes() const { return attributes_; }
    /// Adds a zero-filled attribute. Throws InvalidArgument if the name exists, is empty,
    /// or the width is not in [1, 64].
    Attribute& add_attribute(std::string name, int width = 1,
                             ScalarType type = ScalarType::Float64);
    bool has_attribute(std::string_view name) const;
    /// Throws InvalidArgument if there is no attribute of that name.
    Attribute& attribute(std::string_view name);
    const Attribute& attribute(std::string_view name) const;
    /// Removes an attribute (not "position"); throws InvalidArgument if absent.
    void remove_attribute(std::string_view name);

    /// Sum of all attribute widths (3 for a mesh with positions only).
    int num_components() const;

    /// Axis-aligned bounding box diagonal length (0 for an empty mesh).
    double bbox_diagonal() const;

private:
    Index num_vertices_ = 0;
    std::vector<Face> faces_;
    std::vector<Attribute> attributes_;
};

/// Unit vertex normals: the sum of the (area-weighted) normals of each vertex's faces,
/// normalised; zero for a vertex of no face or of faces of zero total area. Throws
/// InvalidArgument if a face index is not below the vertex count.
std::vector<Vec3> vertex_normals(const Mesh& mesh);

/// What validate() requires beyond the basic invariants.
struct ValidateOptions {
    /// Require a closed surface (no border edges).
    bool require_closed = false;
    /// Require every vertex to be used by a face.
    bool require_no_isolated = true;
    /// Check connectivity (2-manifold, orientation, duplicates); false checks only the
    /// array invariants and finite positions.
    bool check_topology = true;
    /// Threads for the closed-mesh certificate (0: all cores, negative: InvalidArgument);
    /// the verdict does not depend on it.
    int threads = 0;
};

/// Counts of topological features, as computed by analyze().
struct TopologyReport {
    Index vertices = 0, faces = 0, edges = 0;
    Index border_edges = 0;
    Index nonmanifold_edges = 0;     ///< edges with more than two faces
    Index inconsistent_edges = 0;    ///< manifold edges whose two faces disagree in orientation
    Index nonmanifold_vertices = 0;  ///< vertices whose faces form more than one fan
    Index degenerate_faces = 0;      ///< repeated index or zero area
    Index duplicate_faces = 0;       ///< same vertex set as an earlier face
    Index isolated_vertices = 0;     ///< vertices used by no face
    Index components = 0;            ///< connected components (through shared edges and vertices)
    Index bad_indices = 0;           ///< face indices >= vertex count
    Index nonfinite_vertices = 0;    ///< vertices with NaN or infinite positions
    /// Euler characteristic V - E + F over used vertices.
    long long euler() const {
        return static_cast<long long>(vertices) - isolated_vertices - edges + faces;
    }
};

/// Computes a TopologyReport. Never throws on bad content (bad indices are counted).
TopologyReport analyze(const Mesh& mesh);

/// Checks that @p mesh is a valid closed or bordered, consistently oriented 2-manifold
/// without duplicate or degenerate faces, with consistent attribute arrays and finite
/// positions. Throws MeshError naming every kind of violation and its count, and
/// InvalidArgument for a negative `threads`.
/// With `require_closed`, a valid mesh is certified in O(faces) from per-vertex half-edge
/// lists, without sorting (vertices of valence over 64 leave it to the full analysis); only a
/// mesh that fails the certificate gets the full analyze(), which names the problems.
void validate(const Mesh& mesh, const ValidateOptions& options = {});

}  // namespace molmra
