/// @file mesh_io.hpp
/// @brief Reading and writing meshes: PLY (ASCII, binary little and big endian), OBJ, OFF,
/// and gzip-compressed input (`.gz`).
///
/// Readers never crash and never allocate from an unchecked count: every malformed,
/// truncated, empty or hostile file gives an IoError naming the file and the line (text
/// formats) or byte offset (binary PLY). Writers are atomic: they write a temporary file
/// beside the target and rename it, so a failed write leaves no partial output.
#pragma once

#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>

#include <string>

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
Mesh read_mesh(const std::string& path, const ReadMeshOptions& options = {});

struct WriteMeshOptions {
    /// Format; Auto picks it from the extension.
    MeshFormat format = MeshFormat::Auto;
    /// PLY encoding.
    PlyEncoding ply_encoding = PlyEncoding::BinaryLittleEndian;
    /// Comment lines written to the PLY header.
    std::vector<std::string> comments;
};

/// Writes a mesh atomically. PLY writes every attribute back (as read, see read_mesh) with
/// its Attribute::type; OBJ and OFF write positions and faces only. Throws IoError.
void write_mesh(const std::string& path, const Mesh& mesh, const WriteMeshOptions& options = {});

/// Reads a whole file into memory, transparently decompressing gzip data (detected by its
/// magic bytes). Throws IoError naming the file if it cannot be read.
std::string read_file_bytes(const std::string& path);

/// Writes @p bytes to @p path atomically (temporary file in the same folder, then rename).
/// Throws IoError naming the file.
void write_file_atomic(const std::string& path, const std::string& bytes);

}  // namespace molmra
