// The viewer page: the page built from viewer/ (embedded by CMake as a char array, see
// viewer/embed.cmake) with the title and the gzip-compressed, base64-encoded .mra bytes filled in.
#include <algorithm>
#include <cstddef>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/view.hpp>
#include <string_view>

#include "io_detail.hpp"

#ifdef MOLMRA_HAVE_VIEWER
namespace molmra::detail {
// Generated at build time from the built viewer page (viewer_page.cpp in the build tree).
extern const unsigned char kViewerPage[];
extern const std::size_t kViewerPageSize;
}  // namespace molmra::detail
#endif

namespace molmra {

namespace {

constexpr std::string_view kTitleMark = "<!--MOLMRA_TITLE-->";
constexpr std::string_view kDataMark = "<!--MOLMRA_DATA-->";

// Base64 (RFC 4648, with padding) in lines of 76 characters.
std::string base64(std::string_view in) {
    static constexpr char kAlphabet[] =
        "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    const std::size_t groups = (in.size() + 2) / 3;
    out.reserve(groups * 4 + groups / 19 + 2);
    auto byte = [&](std::size_t i) -> unsigned {
        return i < in.size() ? static_cast<unsigned char>(in[i]) : 0u;
    };
    for (std::size_t g = 0; g < groups; ++g) {
        const std::size_t i = 3 * g;
        const unsigned v = (byte(i) << 16) | (byte(i + 1) << 8) | byte(i + 2);
        out += kAlphabet[(v >> 18) & 63];
        out += kAlphabet[(v >> 12) & 63];
        out += i + 1 < in.size() ? kAlphabet[(v >> 6) & 63] : '=';
        out += i + 2 < in.size() ? kAlphabet[v & 63] : '=';
        if (g % 19 == 18) out += '\n';
    }
    return out;
}

// The page with the one occurrence of @p mark replaced by @p text.
void replace_mark(std::string& page, std::string_view mark, std::string_view text) {
    const std::size_t at = page.find(mark);
    if (at == std::string::npos || page.find(mark, at + 1) != std::string::npos)
        fail<Error>("view: the embedded page does not hold ", mark, " exactly once");
    page.replace(at, mark.size(), text);
}

// The built page with its placeholders; fails in a build without the viewer.
std::string_view viewer_page() {
#ifdef MOLMRA_HAVE_VIEWER
    return {reinterpret_cast<const char*>(detail::kViewerPage), detail::kViewerPageSize};
#else
    fail<InvalidArgument>(
        "this molmra was built without the viewer (CMake option MOLMRA_BUILD_VIEWER=OFF)");
#endif
}

}  // namespace

bool viewer_available() {
#ifdef MOLMRA_HAVE_VIEWER
    return true;
#else
    return false;
#endif
}

std::string viewer_html(const Hierarchy& h, const ViewOptions& options) {
    if (options.compression < 1 || options.compression > 9)
        fail<InvalidArgument>("view: compression level ", options.compression, " is outside 1..9");
    std::string page(viewer_page());
    // serialize_hierarchy() validates; its bytes and the gzip stream are freed at the ';'
    const std::string data =
        base64(io_detail::gzip_compress("view", serialize_hierarchy(h), options.compression));
    // Title first: the title mark precedes the data mark in the page.
    replace_mark(page, kTitleMark,
                 io_detail::escape_xml(options.title.empty() ? "molmra hierarchy" : options.title));
    replace_mark(page, kDataMark, data);
    return page;
}

void write_viewer(const std::string& path, const Hierarchy& h, const ViewOptions& options) {
    write_file_atomic(path, viewer_html(h, options));
}

}  // namespace molmra
