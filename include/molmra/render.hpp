/// @file render.hpp
/// @brief Offscreen rendering of shaded triangle meshes coloured by a vertex property, panels
/// of a hierarchy's levels and filters, and PNG images. See docs/render.md.
///
/// The renderer is a software rasterizer (no GPU, no display): a z-buffer over 2x2
/// supersamples per pixel with exact integer edge functions (no cracks between triangles),
/// Blinn-Phong shading of interpolated vertex normals with a headlight and a key light, and
/// OpenMP over bands of rows. Text (titles, captions, colour-bar labels) is drawn with
/// FreeType and the DejaVu Sans font of Debian's fonts-dejavu-core.
#pragma once

#include <array>
#include <cstdint>
#include <molmra/buffer.hpp>
#include <molmra/callbacks.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace molmra {

/// An 8-bit sRGB image with straight (not premultiplied) alpha: rows top to bottom, pixels
/// left to right, `pixels[4 * (y * width + x) + c]` for c = R, G, B, A.
struct Image {
    int width = 0, height = 0;
    Buffer<std::uint8_t> pixels;

    Image() = default;
    /// A @p w x @p h image filled with @p rgba. Throws InvalidArgument unless both sides are
    /// in [1, 32768].
    Image(int w, int h, std::array<std::uint8_t, 4> rgba = {255, 255, 255, 255});

    std::uint8_t* at(int x, int y) {
        return pixels.data() + 4 * (static_cast<std::size_t>(y) * width + x);
    }
    const std::uint8_t* at(int x, int y) const {
        return pixels.data() + 4 * (static_cast<std::size_t>(y) * width + x);
    }
};

/// Encodes @p image as PNG (8-bit RGB, or RGBA when some pixel is not opaque) with libpng.
/// Throws InvalidArgument for an empty image, IoError if libpng fails.
std::string encode_png(const Image& image);
/// Decodes PNG bytes of any colour type and bit depth to 8-bit RGBA; @p source names the data
/// in error messages. Throws IoError.
Image decode_png(std::string_view bytes, const std::string& source = "png");
/// Writes @p image as a PNG file atomically (temporary file in the target folder, then
/// rename). Throws IoError naming the file (unwritable folder, ...), InvalidArgument for a
/// name ending in `.gz`.
void write_png(const std::string& path, const Image& image);
/// Reads a PNG file. Throws IoError naming the file.
Image read_png(const std::string& path);

/// Colour maps. Auto chooses per property (see make_color_scale()).
enum class Colormap : std::uint8_t {
    Auto,
    Viridis,      ///< sequential: matplotlib's viridis (its published 256-entry table)
    Coolwarm,     ///< diverging blue - light grey - red (Moreland 2009, matplotlib's coolwarm)
    RdBu,         ///< diverging red - white - blue (ColorBrewer RdBu, 11 classes): red low
    RdBuR,        ///< RdBu reversed: blue low, red high (matplotlib's RdBu_r)
    Gray,         ///< black to white
    Categorical,  ///< matplotlib's tab10, one colour per distinct value (cycling after 10)
};

std::string_view to_string(Colormap c);
/// Parses "auto", "viridis", "coolwarm", "rdbu", "rdbu_r", "gray" (or "grey"), "categorical"
/// (or "tab10"), case-insensitively. Throws InvalidArgument listing the names.
Colormap parse_colormap(std::string_view name);
/// The sRGB colour (components in [0, 1]) of @p t in [0, 1] (clamped; NaN gives 0) under
/// @p map, interpolated linearly between the map's control points. Auto means viridis here.
/// Categorical: colour floor(t * 9.999) of tab10 (use ColorScale for category values).
Vec3 colormap_color(Colormap map, double t);

/// How the values of one property become colours: the resolved colour map (never Auto) and
/// the value range mapped to its ends (values outside are clamped).
struct ColorScale {
    Colormap colormap = Colormap::Viridis;
    double lo = 0.0, hi = 1.0;
    /// Categorical only: the distinct values in increasing order; value categories[i] gets
    /// tab10 colour i mod 10.
    std::vector<double> categories;
    /// Name shown over the colour bar (the property name).
    std::string label;

    /// Colour of @p value; NaN gives mid grey.
    Vec3 color(double value) const;
    /// True for the diverging maps (Coolwarm, RdBu, RdBuR).
    bool diverging() const;
};

/// Resolves the colour scale of a property named @p name, stored as @p type, with per-vertex
/// @p values (non-finite values are ignored).
///
/// Colour map (when @p map is Auto):
/// - Categorical for an integer-typed property (@p type not Float32/Float64) with at most 10
///   distinct values (chain_index, labels);
/// - else diverging Coolwarm, centred on zero, for a signed quantity: a name in
///   {curvature_mean, curvature_gaussian, curvature_k1, curvature_k2, shape_index}, a name
///   containing "potential" or "charge", or any property whose default range (2nd to 98th
///   percentile) has lo < 0 < hi;
/// - else sequential Viridis.
///
/// Range (when @p range is not given): the 2nd to 98th percentile of the values (robust to
/// outliers); for a diverging map it is made symmetric, [-m, m] with m = max(|lo|, |hi|);
/// shape_index always gets [-1, 1], its natural range. A degenerate range (lo == hi) is
/// widened to lo +- max(|lo| * 1e-3, 1e-12) (+-0.5 for a diverging map at zero). A given
/// @p range is used as is. Throws InvalidArgument for a given range with !(lo < hi) or
/// non-finite ends, or when no value is finite.
ColorScale make_color_scale(std::string_view name, ScalarType type,
                            const std::vector<double>& values, Colormap map = Colormap::Auto,
                            std::optional<std::pair<double, double>> range = std::nullopt);

/// A viewing direction, in degrees. The camera sits on the direction
/// (cos el sin az, sin el, cos el cos az) from the mesh centre and looks back at it; screen
/// up is the direction of increasing elevation. (0, 0) looks along -z with +y up and +x to
/// the right, as molecular viewers (PyMOL) start.
struct View {
    double azimuth = 0.0;
    double elevation = 0.0;
};

/// Parses "front" (0, 0), "back" (180, 0), "right" (90, 0), "left" (-90, 0), "top" (0, 90),
/// "bottom" (0, -90) or "AZ,EL" (degrees, elevation in [-90, 90]). Throws InvalidArgument.
View parse_view(std::string_view s);

enum class Projection : std::uint8_t { Orthographic, Perspective };

/// A camera looking at a sphere (centre, radius) that it fits into the view rectangle; the
/// same camera renders several meshes (panels) at the same place and scale.
struct Camera {
    Vec3 center = Vec3::Zero();
    /// Radius of the sphere that fills the view (world units).
    double radius = 1.0;
    /// Orthonormal frame: forward is the viewing direction (from the eye to the centre),
    /// right and up span the screen (right = forward x up).
    Vec3 forward{0.0, 0.0, -1.0};
    Vec3 right{1.0, 0.0, 0.0};
    Vec3 up{0.0, 1.0, 0.0};
    Projection projection = Projection::Orthographic;
    /// Perspective: full angle (degrees) under which the eye sees the sphere; the eye sits at
    /// distance radius / sin(fov / 2) from the centre. In (0, 120).
    double fov_degrees = 30.0;
    /// The sphere's diameter spans 1 / margin of the view rectangle's smaller side (>= 1).
    double margin = 1.04;
};

/// A camera for @p view around the sphere (@p center, @p radius). Throws InvalidArgument for a
/// radius that is not positive and finite or an elevation outside [-90, 90].
Camera make_camera(const Vec3& center, double radius, const View& view = {},
                   Projection projection = Projection::Orthographic);
/// A camera fitted to @p mesh: the sphere centred on the bounding box centre through the
/// farthest vertex. Throws InvalidArgument for a mesh without vertices.
Camera fit_camera(const Mesh& mesh, const View& view = {},
                  Projection projection = Projection::Orthographic);

/// Lighting of the surface: colour = base * (ambient + headlight max(0, n.v) + key max(0, n.l))
/// + specular max(0, n.h)^shininess (v: towards the eye, l: the key light, above left of the
/// eye, h: their half vector), clamped to [0, 1]. Faces seen from behind are lit like front
/// faces (two-sided). Setting ambient = 1 and the rest 0 gives flat, unlit colours.
struct Lighting {
    double ambient = 0.28;
    double headlight = 0.62;
    double key = 0.22;
    double specular = 0.12;
    double shininess = 40.0;
};

struct RenderOptions {
    /// Size of the whole figure in pixels (with title and colour bar), each side in
    /// [16, 16384].
    int width = 1600, height = 1200;
    /// Vertex property colouring the surface (a mesh attribute: width 1 used as is, width 3
    /// "color" of an integer type used as RGB 0..255, other widths as the per-vertex
    /// Euclidean norm). Empty: uniform surface_color. For render_panels of kind Details: the
    /// attribute whose detail magnitudes are shown (empty: "position").
    std::string color_property;
    /// Colour map; Auto follows the rules of make_color_scale().
    Colormap colormap = Colormap::Auto;
    /// Value range mapped to the colour map's ends; default as in make_color_scale().
    std::optional<std::pair<double, double>> range;
    /// Viewing direction (ignored when camera is set).
    View view;
    Projection projection = Projection::Orthographic;
    /// Camera; default: fit_camera(mesh, view, projection) (render_panels: fitted to M^0).
    std::optional<Camera> camera;
    /// Colour bar on the right (only when colouring by a property).
    bool colorbar = true;
    /// Title at the top (empty: none).
    std::string title;
    /// Background colour (sRGB in [0, 1]).
    Vec3 background{1.0, 1.0, 1.0};
    /// Transparent background: alpha is the surface coverage of each pixel (PNG with alpha).
    bool transparent = false;
    /// Surface colour without a property.
    Vec3 surface_color{0.78, 0.78, 0.80};
    /// Supersamples per pixel side (1 to 4): 2 averages 2x2 samples per pixel.
    int supersample = 2;
    Lighting lighting;
    /// TrueType font; empty: /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf. If the default
    /// font is missing, text is left out with a warning to @p log; a font given here that
    /// cannot be loaded is an IoError.
    std::string font;
    /// Draw text (title, captions, colour-bar labels).
    bool text = true;
    /// Threads (0: all available). The image does not depend on the thread count.
    int threads = 0;
    Logger log;
    Progress progress;
};

/// A rectangle in pixels (x, y: top left corner).
struct Rect {
    int x = 0, y = 0, width = 0, height = 0;
};

/// Where render() puts things in the figure.
struct RenderLayout {
    Rect view;      ///< the mesh's rectangle (the camera's sphere fits into it)
    Rect colorbar;  ///< the colour bar's gradient (width 0 without a bar); bottom row = lo
    Rect title;     ///< the title's band (height 0 without a title)
};

/// The layout render() uses for @p options, with or without a colour bar.
RenderLayout render_layout(const RenderOptions& options, bool with_colorbar);

/// Where @p camera puts the world point @p p when drawing into the rectangle @p view (as
/// render() and render_panels() do): x and y in pixels of the figure (x right, y down; pixel
/// (i, j) spans [i, i + 1) x [j, j + 1)) and z the depth along the viewing direction
/// (orthographic: from the centre; perspective: from the eye). Perspective: x and y are NaN for
/// a point not in front of the eye.
Vec3 project_point(const Camera& camera, const Rect& view, const Vec3& p);

/// Renders @p mesh (any triangle mesh; closed or open, soups render faceted). Throws
/// InvalidArgument for a mesh without faces, an unknown colour property (the message lists the
/// available ones), options out of range; IoError for an unreadable font given in options;
/// Cancelled if the progress callback cancels.
Image render(const Mesh& mesh, const RenderOptions& options = {});

/// What each panel of render_panels() shows.
enum class PanelKind : std::uint8_t {
    Levels,    ///< value k: the mesh M^k, reconstruct(h, {.level = k})
    Lowpass,   ///< value L: M^0 with gains lowpass_gains(K, L) (the L finest levels removed)
    Highpass,  ///< value L: M^0 with gains highpass_gains(K, L) (details of levels > L removed)
    Details,   ///< value k: detail magnitude of level k (0 off M^k) as a property of M^0
};

std::string_view to_string(PanelKind k);

struct PanelSpec {
    PanelKind kind = PanelKind::Levels;
    /// One panel per value, in this order (1 to 64 panels).
    std::vector<int> values;
};

/// Parses "KIND:V1,V2,..." with KIND levels, lowpass, highpass or details, e.g.
/// "levels:1,4,6,9". Throws InvalidArgument.
PanelSpec parse_panel_spec(std::string_view s);

/// A grid of panels of @p h (2 columns up to 4 panels, 3 up to 9, ...), each with a caption
/// ("level 4 (12,345 vertices)"), all seen by the same camera (options.camera, else fitted to
/// M^0) and, when colouring by a property, coloured with one scale shared by every panel (its
/// default range from the values of all panels) shown by one colour bar. Lowpass and highpass
/// filter "position" and the colour property. options.width x options.height is the whole
/// figure; every panel's mesh is kept in memory until it is drawn. Throws InvalidArgument for
/// values outside their range (levels 0..K, lowpass and
/// highpass 0..K, details 0..K-1) and as render().
Image render_panels(const Hierarchy& h, const PanelSpec& spec, const RenderOptions& options = {});

}  // namespace molmra
