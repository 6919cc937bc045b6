// Drawing primitives, FreeType text, the colour bar and PNG encoding (libpng's simplified API,
// which reports errors through return codes: no setjmp/longjmp across C++ frames).
#include <ft2build.h>
#include FT_FREETYPE_H
#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>

#include "io_detail.hpp"
#include "render_detail.hpp"

namespace molmra {

Image::Image(int w, int h, std::array<std::uint8_t, 4> rgba) : width(w), height(h) {
    if (w < 1 || h < 1 || w > 32768 || h > 32768)
        fail<InvalidArgument>("image size ", w, "x", h, " is outside 1..32768");
    pixels.resize(static_cast<std::size_t>(w) * h * 4);
    for (std::size_t i = 0; i < pixels.size(); i += 4) std::memcpy(&pixels[i], rgba.data(), 4);
}

std::string encode_png(const Image& image) {
    if (image.width < 1 || image.height < 1 ||
        image.pixels.size() != static_cast<std::size_t>(image.width) * image.height * 4)
        fail<InvalidArgument>("encode_png: empty or inconsistent image (", image.width, "x",
                              image.height, ")");
    bool opaque = true;
    for (std::size_t i = 3; i < image.pixels.size(); i += 4)
        if (image.pixels[i] != 255) {
            opaque = false;
            break;
        }
    Buffer<std::uint8_t> rgb;
    const void* data = image.pixels.data();
    png_image png;
    std::memset(&png, 0, sizeof png);
    png.version = PNG_IMAGE_VERSION;
    png.width = static_cast<png_uint_32>(image.width);
    png.height = static_cast<png_uint_32>(image.height);
    png.format = PNG_FORMAT_RGBA;
    if (opaque) {
        rgb.resize(static_cast<std::size_t>(image.width) * image.height * 3);
        for (std::size_t i = 0, j = 0; i < image.pixels.size(); i += 4, j += 3)
            std::memcpy(&rgb[j], &image.pixels[i], 3);
        data = rgb.data();
        png.format = PNG_FORMAT_RGB;
    }
    png_alloc_size_t size = PNG_IMAGE_PNG_SIZE_MAX(png);
    std::string out(size, '\0');
    if (!png_image_write_to_memory(&png, out.data(), &size, 0, data, 0, nullptr)) {
        const std::string msg = png.message;
        png_image_free(&png);
        fail<IoError>("PNG encoding failed: ", msg);
    }
    out.resize(size);
    return out;
}

Image decode_png(std::string_view bytes, const std::string& source) {
    png_image png;
    std::memset(&png, 0, sizeof png);
    png.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_memory(&png, bytes.data(), bytes.size())) {
        const std::string msg = png.message;
        png_image_free(&png);
        fail<IoError>(source, ": not a readable PNG (", msg, ")");
    }
    if (png.width < 1 || png.height < 1 || png.width > 32768 || png.height > 32768) {
        png_image_free(&png);
        fail<IoError>(source, ": PNG size ", png.width, "x", png.height, " is not supported");
    }
    png.format = PNG_FORMAT_RGBA;
    Image img(static_cast<int>(png.width), static_cast<int>(png.height));
    if (!png_image_finish_read(&png, nullptr, img.pixels.data(), 0, nullptr)) {
        const std::string msg = png.message;
        png_image_free(&png);
        fail<IoError>(source, ": corrupt PNG (", msg, ")");
    }
    return img;
}

void write_png(const std::string& path, const Image& image) {
    if (io_detail::ends_with_ci(path, ".gz"))
        fail<InvalidArgument>(path,
                              ": PNG images are not gzip-compressed (PNG compresses "
                              "itself); use a .png name");
    write_file_atomic(path, encode_png(image));
}

Image read_png(const std::string& path) {
    return decode_png(read_file_bytes(path), path);
}

namespace render_detail {

namespace {

std::uint8_t to8(double v) {
    return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

// Decodes UTF-8 (invalid bytes become U+FFFD).
std::vector<char32_t> utf8(std::string_view s) {
    std::vector<char32_t> out;
    for (std::size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        // Continuation bytes after the lead byte; -1 for a byte that cannot lead.
        const int n = c < 0x80         ? 0
                      : (c >> 5) == 6  ? 1
                      : (c >> 4) == 14 ? 2
                      : (c >> 3) == 30 ? 3
                                       : -1;
        if (n < 0 || i + n >= s.size() + (n == 0)) {  // bad lead byte or truncated sequence
            out.push_back(0xFFFD);
            ++i;
            continue;
        }
        char32_t cp = n == 0 ? c : (c & (0x3F >> n));
        bool ok = true;
        for (int k = 1; k <= n; ++k) {
            const unsigned char d = static_cast<unsigned char>(s[i + k]);
            if ((d >> 6) != 2) ok = false;
            cp = (cp << 6) | (d & 0x3F);
        }
        out.push_back(ok ? cp : 0xFFFD);
        i += ok ? n + 1 : 1;
    }
    return out;
}

}  // namespace

void blend(Image& img, int x, int y, const Vec3& c, double a) {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height || !(a > 0.0)) return;
    a = std::min(a, 1.0);
    std::uint8_t* p = img.at(x, y);
    const double da = p[3] / 255.0;
    const double oa = a + da * (1.0 - a);
    for (int k = 0; k < 3; ++k) {
        const double d = p[k] / 255.0;
        p[k] = to8(oa > 0.0 ? (c[k] * a + d * da * (1.0 - a)) / oa : 0.0);
    }
    p[3] = to8(oa);
}

void fill_rect(Image& img, double x0, double y0, double x1, double y1, const Vec3& c,
               double alpha) {
    if (x1 < x0) std::swap(x0, x1);
    if (y1 < y0) std::swap(y0, y1);
    const int ix0 = std::max(0, static_cast<int>(std::floor(x0)));
    const int iy0 = std::max(0, static_cast<int>(std::floor(y0)));
    const int ix1 = std::min(img.width, static_cast<int>(std::ceil(x1)));
    const int iy1 = std::min(img.height, static_cast<int>(std::ceil(y1)));
    for (int y = iy0; y < iy1; ++y) {
        const double cy = std::min<double>(y + 1, y1) - std::max<double>(y, y0);
        for (int x = ix0; x < ix1; ++x) {
            const double cx = std::min<double>(x + 1, x1) - std::max<double>(x, x0);
            blend(img, x, y, c, alpha * cx * cy);
        }
    }
}

void draw_line(Image& img, double x0, double y0, double x1, double y1, double w, const Vec3& c) {
    const double r = w / 2.0;
    const int ix0 = static_cast<int>(std::floor(std::min(x0, x1) - r - 1));
    const int ix1 = static_cast<int>(std::ceil(std::max(x0, x1) + r + 1));
    const int iy0 = static_cast<int>(std::floor(std::min(y0, y1) - r - 1));
    const int iy1 = static_cast<int>(std::ceil(std::max(y0, y1) + r + 1));
    const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
    for (int y = std::max(0, iy0); y <= std::min(img.height - 1, iy1); ++y)
        for (int x = std::max(0, ix0); x <= std::min(img.width - 1, ix1); ++x) {
            const double px = x + 0.5 - x0, py = y + 0.5 - y0;
            const double t = len2 > 0.0 ? std::clamp((px * dx + py * dy) / len2, 0.0, 1.0) : 0.0;
            const double d = std::hypot(px - t * dx, py - t * dy);
            blend(img, x, y, c, std::clamp(r + 0.5 - d, 0.0, 1.0));
        }
}

void fill_circle(Image& img, double cx, double cy, double r, const Vec3& c) {
    for (int y = std::max(0, static_cast<int>(cy - r - 1));
         y <= std::min(img.height - 1, static_cast<int>(cy + r + 1)); ++y)
        for (int x = std::max(0, static_cast<int>(cx - r - 1));
             x <= std::min(img.width - 1, static_cast<int>(cx + r + 1)); ++x) {
            const double d = std::hypot(x + 0.5 - cx, y + 0.5 - cy);
            blend(img, x, y, c, std::clamp(r + 0.5 - d, 0.0, 1.0));
        }
}

std::unique_ptr<Font> Font::open(const std::string& path, const Logger& log) {
    std::unique_ptr<Font> f(new Font());
    const std::string file = path.empty() ? std::string(kDefaultFont) : path;
    if (path.empty() && !std::filesystem::exists(file)) {
        log_message(log, LogLevel::Warning,
                    std::string("font ") + file +
                        " not found (Debian package fonts-dejavu-core): text is left out");
        return f;
    }
    FT_Library lib = nullptr;
    if (FT_Init_FreeType(&lib) != 0) fail<IoError>(file, ": cannot initialise FreeType");
    f->library_ = lib;
    FT_Face face = nullptr;
    if (FT_New_Face(lib, file.c_str(), 0, &face) != 0)
        fail<IoError>(file, ": cannot load the font (missing or not a TrueType/OpenType file)");
    f->face_ = face;
    return f;
}

Font::~Font() {
    if (face_) FT_Done_Face(static_cast<FT_Face>(face_));
    if (library_) FT_Done_FreeType(static_cast<FT_Library>(library_));
}

void Font::set_size(int px) {
    px = std::clamp(px, 4, 512);
    if (px == size_) return;
    FT_Set_Pixel_Sizes(static_cast<FT_Face>(face_), 0, static_cast<FT_UInt>(px));
    size_ = px;
}

double Font::width(std::string_view text, int px) {
    if (!ok()) return 0.0;
    set_size(px);
    FT_Face face = static_cast<FT_Face>(face_);
    double w = 0.0;
    FT_UInt prev = 0;
    for (char32_t cp : utf8(text)) {
        const FT_UInt gi = FT_Get_Char_Index(face, cp);
        if (prev && gi && FT_HAS_KERNING(face)) {
            FT_Vector k;
            if (FT_Get_Kerning(face, prev, gi, FT_KERNING_DEFAULT, &k) == 0)
                w += static_cast<double>(k.x) / 64.0;
        }
        if (FT_Load_Glyph(face, gi, FT_LOAD_DEFAULT) == 0)
            w += static_cast<double>(face->glyph->advance.x) / 64.0;
        prev = gi;
    }
    return w;
}

void Font::draw(Image& img, std::string_view text, double x, double y, int px, const Vec3& c,
                Anchor anchor) {
    if (!ok() || text.empty()) return;
    if (anchor != Anchor::Start) {
        const double w = width(text, px);
        x -= anchor == Anchor::Middle ? w / 2.0 : w;
    }
    set_size(px);
    FT_Face face = static_cast<FT_Face>(face_);
    double pen = std::round(x);
    const int base = static_cast<int>(std::lround(y));
    FT_UInt prev = 0;
    for (char32_t cp : utf8(text)) {
        const FT_UInt gi = FT_Get_Char_Index(face, cp);
        if (prev && gi && FT_HAS_KERNING(face)) {
            FT_Vector k;
            if (FT_Get_Kerning(face, prev, gi, FT_KERNING_DEFAULT, &k) == 0)
                pen += static_cast<double>(k.x) / 64.0;
        }
        prev = gi;
        if (FT_Load_Glyph(face, gi, FT_LOAD_RENDER) != 0) continue;
        const FT_GlyphSlot g = face->glyph;
        const FT_Bitmap& bm = g->bitmap;
        const int ox = static_cast<int>(std::lround(pen)) + g->bitmap_left;
        const int oy = base - g->bitmap_top;
        if (bm.pixel_mode == FT_PIXEL_MODE_GRAY)
            for (unsigned r = 0; r < bm.rows; ++r)
                for (unsigned col = 0; col < bm.width; ++col) {
                    const unsigned char v = bm.buffer[static_cast<int>(r) * bm.pitch + col];
                    if (v)
                        blend(img, ox + static_cast<int>(col), oy + static_cast<int>(r), c,
                              v / 255.0);
                }
        pen += static_cast<double>(g->advance.x) / 64.0;
    }
}

void draw_colorbar(Image& img, const Rect& bar, const ColorScale& scale, Font* font, int px,
                   const Vec3& ink) {
    if (bar.width <= 0 || bar.height <= 1) return;
    const bool text = font && font->ok();
    const Vec3 frame = ink * 0.6 + Vec3(0.5, 0.5, 0.5) * 0.4;
    if (scale.colormap == Colormap::Categorical && !scale.categories.empty()) {
        const int n = static_cast<int>(scale.categories.size());
        const double cell = std::min(bar.height / static_cast<double>(n), px * 1.6);
        for (int i = 0; i < n; ++i) {
            const double y0 = bar.y + i * cell;
            fill_rect(img, bar.x, y0 + 1, bar.x + bar.width, y0 + cell - 1,
                      scale.color(scale.categories[i]));
            if (text)
                font->draw(img, tick_label(scale.categories[i], 1.0), bar.x + bar.width + 6,
                           y0 + cell / 2 + px * 0.35, px, ink);
        }
        if (text)
            font->draw(img, scale.label,
                       std::max(4.0, std::min<double>(
                                         bar.x, img.width - 4 - font->width(scale.label, px))),
                       bar.y - px * 0.8, px, ink);
        return;
    }
    // The gradient: bottom row t = 0 (lo), top row t = 1 (hi).
    for (int r = 0; r < bar.height; ++r) {
        const double t = static_cast<double>(bar.height - 1 - r) / (bar.height - 1);
        const Vec3 c = colormap_color(scale.colormap, t);
        for (int x = bar.x; x < bar.x + bar.width; ++x) blend(img, x, bar.y + r, c, 1.0);
    }
    fill_rect(img, bar.x - 1, bar.y - 1, bar.x + bar.width + 1, bar.y, frame);
    fill_rect(img, bar.x - 1, bar.y + bar.height, bar.x + bar.width + 1, bar.y + bar.height + 1,
              frame);
    fill_rect(img, bar.x - 1, bar.y, bar.x, bar.y + bar.height, frame);
    fill_rect(img, bar.x + bar.width, bar.y, bar.x + bar.width + 1, bar.y + bar.height, frame);
    if (!text) return;
    // The label over the bar, moved left (and shrunk if need be) to stay inside the image.
    int lpx = px;
    while (lpx > 8 && font->width(scale.label, lpx) > img.width - 8) --lpx;
    const double lx =
        std::max(4.0, std::min<double>(bar.x, img.width - 4 - font->width(scale.label, lpx)));
    font->draw(img, scale.label, lx, bar.y - px * 0.9, lpx, ink);
    const std::vector<double> ticks = nice_ticks(scale.lo, scale.hi, 6);
    const double step = ticks.size() > 1 ? ticks[1] - ticks[0] : std::abs(scale.hi - scale.lo);
    for (double t : ticks) {
        const double f = (t - scale.lo) / (scale.hi - scale.lo);
        const double y = bar.y + (bar.height - 1) * (1.0 - f) + 0.5;
        fill_rect(img, bar.x + bar.width, y - 0.5, bar.x + bar.width + 5, y + 0.5, frame);
        font->draw(img, tick_label(t, step), bar.x + bar.width + 8, y + px * 0.36, px, ink);
    }
}

Vec3 ink_for(const Vec3& background) {
    const double lum = 0.2126 * background[0] + 0.7152 * background[1] + 0.0722 * background[2];
    return lum > 0.5 ? Vec3(0.1, 0.1, 0.12) : Vec3(0.94, 0.94, 0.94);
}

void draw_title_and_colorbar(Image& img, const RenderLayout& layout, const std::string& title,
                             const ColorScale* scale, Font* font, int width, int height,
                             const Vec3& ink) {
    if (font && layout.title.height > 0)
        font->draw(img, title, layout.title.width / 2.0,
                   layout.title.y + layout.title.height * 0.68,
                   std::max(10, static_cast<int>(std::lround(layout.title.height * 0.5))), ink,
                   Anchor::Middle);
    if (layout.colorbar.width > 0 && scale)
        draw_colorbar(img, layout.colorbar, *scale, font,
                      std::max(9, static_cast<int>(std::lround(std::min(width, height) * 0.022))),
                      ink);
}

void check_options(const RenderOptions& o) {
    if (o.width < 16 || o.height < 16 || o.width > 16384 || o.height > 16384)
        fail<InvalidArgument>("render: image size ", o.width, "x", o.height,
                              " is outside 16..16384 pixels per side");
    if (o.supersample < 1 || o.supersample > 4)
        fail<InvalidArgument>("render: supersample ", o.supersample, " is outside 1..4");
    for (int k = 0; k < 3; ++k)
        if (!(o.background[k] >= 0.0 && o.background[k] <= 1.0) ||
            !(o.surface_color[k] >= 0.0 && o.surface_color[k] <= 1.0))
            fail<InvalidArgument>("render: colours must have components in [0, 1]");
    if (o.threads < 0) fail<InvalidArgument>("render: threads must be >= 0");
    if (o.range) {
        const auto [a, b] = *o.range;
        if (!std::isfinite(a) || !std::isfinite(b) || !(a < b))
            fail<InvalidArgument>("render: colour range ", a, ":", b,
                                  " is not an increasing pair of finite numbers");
    }
}

Image blank_figure(const RenderOptions& o) {
    return Image(o.width, o.height,
                 {to8(o.background[0]), to8(o.background[1]), to8(o.background[2]),
                  static_cast<std::uint8_t>(o.transparent ? 0 : 255)});
}

}  // namespace render_detail

}  // namespace molmra
