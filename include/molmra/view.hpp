/// @file view.hpp
/// @brief The interactive browser viewer: one self-contained HTML page with a hierarchy
/// embedded (docs/viewer.md).
///
/// The page is built from viewer/ (three.js, bundled by esbuild) at build time and compiled
/// into the library when CMake's MOLMRA_BUILD_VIEWER is ON. The hierarchy goes into the page
/// as its .mra bytes (serialize_hierarchy(), docs/format.md), gzip-compressed and base64
/// encoded; the page decompresses and parses them itself and reconstructs levels and
/// per-level gains with the same arithmetic as reconstruct().
#pragma once

#include <molmra/hierarchy.hpp>
#include <string>

namespace molmra {

/// Options of viewer_html().
struct ViewOptions {
    /// Title of the page (shown in the tab and the panel); HTML-escaped. Empty: "molmra
    /// hierarchy".
    std::string title;
    /// zlib compression level of the embedded hierarchy, 1 (fastest) .. 9 (smallest). The
    /// details are doubles that compress little: level 6 is 1% smaller and 3x slower than 1.
    int compression = 1;
};

/// True if this build embeds the viewer page (MOLMRA_BUILD_VIEWER was ON).
bool viewer_available();

/// The viewer page with @p h embedded: a complete HTML document that needs no network
/// access. Its size is about 0.6 MB plus 4/3 of the gzip-compressed .mra file.
/// Throws InvalidArgument if the build has no viewer (viewer_available() is false) or
/// options.compression is outside 1..9, IoError if @p h is invalid (as serialize_hierarchy()).
std::string viewer_html(const Hierarchy& h, const ViewOptions& options = {});

/// Writes viewer_html(h, options) to @p path atomically (temporary file in the target's
/// folder, then rename: a failure leaves no partial file). Throws as viewer_html(), and
/// IoError naming the file if it cannot be written.
void write_viewer(const std::string& path, const Hierarchy& h, const ViewOptions& options = {});

}  // namespace molmra
