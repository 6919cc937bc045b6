/// @file mesh_io.hpp
/// @brief Reading and writing meshes: PLY (ASCII, binary little and big endian), OBJ, OFF,
/// and gzip-compressed input (`.gz`).
///
/// Readers never crash and never allocate from an unchecked count: every malformed,
/// truncated, empty or hostile file gives an IoError naming the file and the line (text
/// formats) or byte offset (binary PLY). Writers are atomic: they write a temporary file
/// beside the target and rename it, so a failed write leaves no partial output.
#pragma once

#include <cstdint>
#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <string>
#include <string_view>

namespace molmra {

/// Mesh file formats.
enum class MeshFormat { Auto, Ply, Obj, Off };

/// PLY encodings for writing.
enum class PlyEncoding { Ascii, BinaryLittleEndian, BinaryBigEndian };

struct ReadMeshOptions {
    /// Format; Auto picks it from the extension (after removing `.gz`), else from the content.
    MeshFormat format = MeshFormat::Auto;
    /// Polygons with more than three corners are triangulated as fans; a warning is logged.
    Logger log;
};

/// Reads a mesh. PLY: every per-vertex scalar property becomes an attribute (x, y, z become
/// "position"; nx, ny, nz become "normal"; red, green, blue [, alpha] become "color" of
/// width 3 or 4; `name_0 ... name_k` become one attribute "name" of width k+1; any other
/// property becomes a width-1 attribute of its own name) with its PLY type kept as
/// Attribute::type; list properties of vertices and non-vertex elements other than
/// "face" are skipped with a warning. OBJ: `v` and `f` records (with `v/vt/vn` forms and
/// negative indices); other records are ignored. OFF: OFF and COFF.
/// Throws IoError on any malformed input. Does not weld, repair or validate topology
/// (see prepare()), but rejects NaN or infinite coordinates and out-of-range indices.
///
/// Details:
/// - Input starting with the gzip magic bytes is decompressed first (whatever its name);
///   more than 16 GiB of decompressed data is refused.
/// - A mesh needs at least one vertex and one face ("no vertices", "no faces" errors).
/// - A UTF-8 byte order mark before OBJ or OFF text is skipped.
/// - PLY: the face list may be named `vertex_indices` or `vertex_index`; other face
///   properties are skipped with a warning. `name_k` properties form a group only when
///   k runs over 0..K (K >= 1, at most 64 components) and no property is named `name`
///   itself. Properties of mixed types in one attribute get the smallest type holding
///   them all. A property whose name clashes with a built attribute ("position", "normal",
///   "color") is renamed `name_1` with a warning. ASCII values of integer types must be
///   integral and within their type's range; float values are rounded to float. Data
///   after the last element gives a warning, not an error.
/// - OFF: also NOFF and CNOFF (normals become "normal"); the header keyword may be
///   omitted. COFF colours become "color" (width 3 or 4, from the first vertex), of type
///   UInt8 if all are integers in 0..255, else Float64.
Mesh read_mesh(const std::string& path, const ReadMeshOptions& options = {});

struct WriteMeshOptions {
    /// Format; Auto picks it from the extension.
    MeshFormat format = MeshFormat::Auto;
    /// PLY encoding.
    PlyEncoding ply_encoding = PlyEncoding::BinaryLittleEndian;
    /// Comment lines written to the PLY header.
    std::vector<std::string> comments;
    /// Threads formatting binary PLY records (0: all available); the bytes do not depend
    /// on it.
    int threads = 0;
};

/// Writes a mesh atomically. PLY writes every attribute back (as read, see read_mesh) with
/// its Attribute::type; OBJ and OFF write positions and faces only. Throws IoError.
///
/// Details:
/// - A path ending in `.gz` is written gzip-compressed (Auto takes the format from the
///   extension before `.gz`).
/// - Values are converted to their Attribute::type: integer types round to nearest (halves
///   away from zero) and clamp to the type's range, NaN becomes 0; Float32 rounds to
///   nearest, values beyond the float range become +-infinity. Float64 values are exact
///   in every encoding (ASCII prints them like `%.17g`); Float32 values in ASCII are
///   printed in their shortest exact form.
/// - PLY attribute names map back to properties as read_mesh maps them: "position" to
///   x, y, z; "normal" (width 3) to nx, ny, nz; "color" (width 3 or 4) to red, green,
///   blue [, alpha]; other attributes of width k > 1 to `name_0 ... name_{k-1}`. A name
///   that is not a PLY token (empty, spaces, non-ASCII) or a property name used twice is
///   an IoError. Faces are `property list uchar int vertex_indices` (`uint` from 2^31
///   vertices). Newlines in comments become spaces.
/// - The mesh must satisfy the array invariants (attribute sizes, face indices below the
///   vertex count); it may be empty. OBJ and OFF print coordinates like `%.17g`.
void write_mesh(const std::string& path, const Mesh& mesh, const WriteMeshOptions& options = {});

/// Reads a whole file into memory, transparently decompressing gzip data (detected by its
/// magic bytes). Throws IoError naming the file if it cannot be read.
std::string read_file_bytes(const std::string& path);

/// Writes @p bytes to @p path atomically (temporary file `path.tmp.XXXXXX` in the same
/// folder, then rename; no fsync). The file gets the permissions of the file it replaces,
/// else 0666 minus the umask. On failure the temporary file is removed. Throws IoError
/// naming the file.
void write_file_atomic(const std::string& path, std::string_view bytes);

/// A file written piece by piece and replaced atomically, like write_file_atomic(), for
/// content too large to assemble in memory first. The temporary file exists from
/// construction; commit() renames it onto the path; destruction without commit() (an
/// exception while writing) removes it. Every method throws IoError naming the file.
class AtomicFile {
public:
    explicit AtomicFile(const std::string& path);
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;
    /// Appends @p n bytes at the end of what was written.
    void append(const char* data, std::size_t n);
    /// Overwrites @p n bytes at @p offset, which must lie within what was appended.
    void write_at(std::uint64_t offset, const char* data, std::size_t n);
    /// Bytes appended so far.
    std::uint64_t size() const { return size_; }
    /// Closes the file and renames it onto the path.
    void commit();

private:
    std::string path_;
    std::string temp_;
    int fd_ = -1;
    std::uint64_t size_ = 0;
    int slot_ = -1;  // in the table of remove_unfinished_files()
};

/// Removes the temporary files of the AtomicFile writes in progress (up to 64 at once are
/// known). Async-signal-safe, for signal handlers: the command-line tool calls it on SIGINT,
/// SIGTERM and SIGHUP before it dies of the signal, so that an interrupted write leaves
/// neither the output nor a partial temporary file.
void remove_unfinished_files() noexcept;

}  // namespace molmra
