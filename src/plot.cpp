// Plots of hierarchy statistics: one list of drawing primitives, emitted as SVG or rasterized.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/plot.hpp>
#include <molmra/reconstruct.hpp>
#include <sstream>

#include "io_detail.hpp"
#include "render_detail.hpp"

namespace molmra {

namespace {

using render_detail::Anchor;

struct Prim {
    enum Kind { Rect, Polyline, Circle, Text } kind = Rect;
    std::vector<double> xy;  // Rect: x0 y0 x1 y1; Polyline: points; Circle: cx cy r; Text: x y
    Vec3 color = Vec3::Zero();
    double width = 1.0;  // Polyline stroke width
    double size = 12.0;  // Text size (px)
    Anchor anchor = Anchor::Start;
    std::string text;
    std::string cls;    // SVG class (data elements)
    std::string attrs;  // further SVG attributes (data-*)
};

struct Chart {
    int width = 0, height = 0;
    std::vector<Prim> prims;

    void rect(double x0, double y0, double x1, double y1, const Vec3& c, std::string cls = "",
              std::string attrs = "") {
        prims.push_back({Prim::Rect,
                         {x0, y0, x1, y1},
                         c,
                         1.0,
                         0.0,
                         Anchor::Start,
                         "",
                         std::move(cls),
                         std::move(attrs)});
    }
    void line(std::vector<double> xy, const Vec3& c, double w, std::string cls = "",
              std::string attrs = "") {
        prims.push_back({Prim::Polyline, std::move(xy), c, w, 0.0, Anchor::Start, "",
                         std::move(cls), std::move(attrs)});
    }
    void circle(double x, double y, double r, const Vec3& c) {
        prims.push_back({Prim::Circle, {x, y, r}, c, 1.0, 0.0, Anchor::Start, "", "", ""});
    }
    void text(double x, double y, std::string s, double size, const Vec3& c,
              Anchor a = Anchor::Start) {
        prims.push_back({Prim::Text, {x, y}, c, 1.0, size, a, std::move(s), "", ""});
    }
};

const Vec3 kInk(0.12, 0.12, 0.14);
const Vec3 kGrid(0.86, 0.86, 0.88);
const Vec3 kBar(0.27, 0.51, 0.71);

Vec3 series_color(std::size_t i) {
    return colormap_color(Colormap::Categorical, (static_cast<double>(i % 10) + 0.5) / 10.0);
}

// An axis mapping values (or their log10) to pixels.
struct Axis {
    double lo = 0, hi = 1;  // in axis units (log10 for log axes)
    double p0 = 0, p1 = 1;  // pixels of lo and hi
    bool log = false;
    double operator()(double v) const {
        const double a = log ? std::log10(v) : v;
        return p0 + (a - lo) / (hi - lo) * (p1 - p0);
    }
};

std::string decade_label(int e) {
    if (e >= 0 && e <= 6) return render_detail::thousands(static_cast<long long>(std::pow(10, e)));
    if (e < 0 && e >= -3) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.*f", -e, std::pow(10.0, e));
        return buf;
    }
    return "1e" + std::to_string(e);
}

struct Frame {
    double left, right, top, bottom;  // plot area in pixels
    double font, small;
};

// Common frame: background, title, axes box, the y label above the axis, the x label below.
Frame frame(Chart& c, const PlotOptions& o, const std::string& title, const std::string& xlabel,
            const std::string& ylabel, double legend_chars = 0.0) {
    c.width = o.width;
    c.height = o.height;
    Frame f;
    f.font = std::max(10.0, std::round(std::min(o.width, o.height) * 0.028));
    f.small = std::max(9.0, std::round(f.font * 0.8));
    f.left = std::round(f.small * 6.5);
    // A legend of names up to legend_chars long goes right of the plot area.
    f.right = o.width - std::round(f.small * (legend_chars > 0 ? 4.5 + 0.62 * legend_chars : 2.0));
    f.top = std::round(f.font * 3.6);
    f.bottom = o.height - std::round(f.small * 3.6);
    c.rect(0, 0, o.width, o.height, Vec3(1, 1, 1), "background");
    c.text(o.width / 2.0, f.font * 1.5, title, f.font * 1.1, kInk, Anchor::Middle);
    c.text(f.left, f.top - f.small * 0.8, ylabel, f.small, kInk, Anchor::Start);
    c.text((f.left + f.right) / 2.0, o.height - f.small * 0.8, xlabel, f.small, kInk,
           Anchor::Middle);
    return f;
}

void box(Chart& c, const Frame& f) {
    c.line({f.left, f.top, f.right, f.top, f.right, f.bottom, f.left, f.bottom, f.left, f.top},
           kInk, 1.0, "axes");
}

// Decade ticks and grid lines of a log y axis.
void log_y_ticks(Chart& c, const Frame& f, const Axis& y) {
    const int e0 = static_cast<int>(std::floor(y.lo + 1e-9)),
              e1 = static_cast<int>(std::ceil(y.hi - 1e-9));
    const int every = std::max(1, (e1 - e0 + 9) / 10);
    for (int e = e0; e <= e1; e += every) {
        const double py = y(std::pow(10.0, e));
        c.line({f.left, py, f.right, py}, kGrid, 1.0);
        c.line({f.left - 4, py, f.left, py}, kInk, 1.0);
        c.text(f.left - 7, py + f.small * 0.35, decade_label(e), f.small, kInk, Anchor::End);
    }
}

// Integer ticks of the x axis at slot centres, at most ~16 labels.
void level_x_ticks(Chart& c, const Frame& f, int n, double slot) {
    const int every = std::max(1, (n + 15) / 16);
    for (int k = 0; k < n; k += every) {
        const double px = f.left + (k + 0.5) * slot;
        c.line({px, f.bottom, px, f.bottom + 4}, kInk, 1.0);
        c.text(px, f.bottom + f.small * 1.3, std::to_string(k), f.small, kInk, Anchor::Middle);
    }
}

void check_plot_options(const PlotOptions& o) {
    if (o.width < 200 || o.height < 200 || o.width > 8192 || o.height > 8192)
        fail<InvalidArgument>("plot: size ", o.width, "x", o.height,
                              " is outside 200..8192 per side");
    if (o.bins < 2 || o.bins > 1000)
        fail<InvalidArgument>("plot: bins ", o.bins, " is outside 2..1000");
}

Chart vertices_chart(const Hierarchy& h, const PlotOptions& o) {
    Chart c;
    const auto stats = level_stats(h);
    const int n = static_cast<int>(stats.size());
    const Frame f =
        frame(c, o, o.title.empty() ? "Vertices per level" : o.title,
              "level k (0 = finest, " + std::to_string(n - 1) + " = base)", "vertices of M^k");
    double vmin = 1e300, vmax = 1.0;
    for (const auto& s : stats) {
        vmin = std::min(vmin, std::max<double>(1.0, s.vertices));
        vmax = std::max(vmax, static_cast<double>(s.vertices));
    }
    Axis y{std::floor(std::log10(vmin)), std::ceil(std::log10(vmax) + 1e-9), f.bottom, f.top, true};
    if (y.hi <= y.lo) y.hi = y.lo + 1;
    log_y_ticks(c, f, y);
    const double slot = (f.right - f.left) / n;
    for (int k = 0; k < n; ++k) {
        const double v = std::max<double>(1.0, stats[k].vertices);
        c.rect(f.left + (k + 0.1) * slot, y(v), f.left + (k + 0.9) * slot, f.bottom, kBar, "bar",
               "data-level=\"" + std::to_string(k) + "\" data-vertices=\"" +
                   std::to_string(stats[k].vertices) + "\"");
    }
    level_x_ticks(c, f, n, slot);
    box(c, f);
    return c;
}

Chart energy_chart(const Hierarchy& h, const PlotOptions& o) {
    const int K = h.num_levels();
    if (K == 0) fail<InvalidArgument>("plot energy: the hierarchy has no detail levels");
    Chart c;
    const auto stats = level_stats(h);
    const std::size_t na = h.attributes.size();
    std::size_t longest = 0;
    for (const auto& a : h.attributes) longest = std::max(longest, a.name.size());
    const Frame f = frame(
        c, o, o.title.empty() ? "Detail energy per level" : o.title, "detail level k (0 = finest)",
        "energy sum |d|^2 of level k / total of the attribute", static_cast<double>(longest));
    std::vector<double> total(na, 0.0);
    for (int k = 0; k < K; ++k)
        for (std::size_t a = 0; a < na; ++a) total[a] += stats[k].energy[a];
    double fmin = 1e300, fmax = 0.0;
    for (int k = 0; k < K; ++k)
        for (std::size_t a = 0; a < na; ++a)
            if (total[a] > 0 && stats[k].energy[a] > 0) {
                const double fr = stats[k].energy[a] / total[a];
                fmin = std::min(fmin, fr);
                fmax = std::max(fmax, fr);
            }
    if (fmax <= 0.0) fmin = 0.1, fmax = 1.0;
    Axis y{std::floor(std::log10(fmin)), std::ceil(std::log10(fmax) - 1e-12), f.bottom, f.top,
           true};
    if (y.hi <= y.lo) y.hi = y.lo + 1;
    log_y_ticks(c, f, y);
    const double slot = (f.right - f.left) / K;
    for (std::size_t a = 0; a < na; ++a) {
        std::vector<double> pts;
        for (int k = 0; k < K; ++k)
            if (total[a] > 0 && stats[k].energy[a] > 0) {
                pts.push_back(f.left + (k + 0.5) * slot);
                pts.push_back(y(stats[k].energy[a] / total[a]));
            }
        if (pts.empty()) continue;
        c.line(pts, series_color(a), 2.0, "series",
               "data-attribute=\"" + h.attributes[a].name + "\"");
        for (std::size_t i = 0; i < pts.size(); i += 2)
            c.circle(pts[i], pts[i + 1], 3.0, series_color(a));
    }
    level_x_ticks(c, f, K, slot);
    box(c, f);
    // Legend, right of the plot area.
    double ly = f.top + f.small * 1.0;
    for (std::size_t a = 0; a < na; ++a) {
        const double lx = f.right + f.small * 1.0;
        c.line({lx, ly - f.small * 0.35, lx + f.small * 2, ly - f.small * 0.35}, series_color(a),
               2.0);
        c.text(lx + f.small * 2.6, ly, h.attributes[a].name, f.small, kInk);
        ly += f.small * 1.4;
    }
    return c;
}

Chart histogram_chart(const Hierarchy& h, const PlotOptions& o) {
    const int K = h.num_levels();
    if (K == 0) fail<InvalidArgument>("plot histogram: the hierarchy has no detail levels");
    if (o.level < -1 || o.level >= K)
        fail<InvalidArgument>("plot histogram: level ", o.level, " is outside 0..", K - 1,
                              " (or -1 for all levels)");
    int ai = -1;
    std::string names;
    for (std::size_t a = 0; a < h.attributes.size(); ++a) {
        if (h.attributes[a].name == o.attribute) ai = static_cast<int>(a);
        names += (names.empty() ? "" : ", ") + h.attributes[a].name;
    }
    if (ai < 0)
        fail<InvalidArgument>("plot histogram: no attribute '", o.attribute,
                              "' in the hierarchy (available: ", names, ")");
    std::vector<double> mags;
    std::size_t zeros = 0;
    for (int k = o.level < 0 ? 0 : o.level; k <= (o.level < 0 ? K - 1 : o.level); ++k) {
        const std::vector<double> full = std::move(detail_magnitudes(h, k)[ai]);
        for (Index r : h.levels[k].rows) {
            const double m = full[r];
            if (m > 0.0 && std::isfinite(m))
                mags.push_back(m);
            else
                ++zeros;
        }
    }
    Chart c;
    const std::string which =
        o.level < 0 ? "all " + std::to_string(K) + " levels" : "level " + std::to_string(o.level);
    const Frame f = frame(
        c, o,
        o.title.empty() ? "Detail magnitudes of " + o.attribute + " (" + which + ")" : o.title,
        "|d| (log scale)" + (zeros
                                 ? ", " + render_detail::thousands(static_cast<long long>(zeros)) +
                                       " zero details not shown"
                                 : std::string()),
        "details");
    double lo = 1.0, hi = 10.0;
    if (!mags.empty()) {
        const auto [mn, mx] = std::minmax_element(mags.begin(), mags.end());
        lo = std::log10(*mn);
        hi = std::log10(*mx);
        if (hi - lo < 1e-9) lo -= 0.5, hi += 0.5;
    }
    std::vector<long long> count(o.bins, 0);
    for (double m : mags) {
        const int b =
            std::clamp(static_cast<int>((std::log10(m) - lo) / (hi - lo) * o.bins), 0, o.bins - 1);
        ++count[b];
    }
    const long long cmax = std::max<long long>(1, *std::max_element(count.begin(), count.end()));
    const Axis x{lo, hi, f.left, f.right, false};
    // Linear count axis with nice ticks.
    const std::vector<double> yt = render_detail::nice_ticks(0.0, static_cast<double>(cmax), 5);
    const double ytop = std::max(static_cast<double>(cmax), yt.empty() ? 1.0 : yt.back()) * 1.05;
    const Axis y{0.0, ytop, f.bottom, f.top, false};
    for (double t : yt) {
        const double py = y(t);
        c.line({f.left, py, f.right, py}, kGrid, 1.0);
        c.line({f.left - 4, py, f.left, py}, kInk, 1.0);
        c.text(f.left - 7, py + f.small * 0.35,
               render_detail::thousands(static_cast<long long>(std::llround(t))), f.small, kInk,
               Anchor::End);
    }
    for (int b = 0; b < o.bins; ++b) {
        if (count[b] == 0) continue;
        const double a0 = lo + (hi - lo) * b / o.bins, a1 = lo + (hi - lo) * (b + 1) / o.bins;
        c.rect(x(a0) + 0.5, y(static_cast<double>(count[b])), x(a1) - 0.5, f.bottom, kBar, "bar",
               "data-count=\"" + std::to_string(count[b]) + "\"");
    }
    // Decade ticks on the log |d| axis (or the bin edges when the range is under a decade).
    for (double t : render_detail::nice_ticks(lo, hi, 6)) {
        const double px = x(t);
        c.line({px, f.bottom, px, f.bottom + 4}, kInk, 1.0);
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.3g", std::pow(10.0, t));
        const bool decade = std::abs(t - std::round(t)) < 1e-9;
        c.text(px, f.bottom + f.small * 1.3,
               decade ? decade_label(static_cast<int>(std::round(t))) : std::string(buf), f.small,
               kInk, Anchor::Middle);
    }
    box(c, f);
    return c;
}

Chart make_chart(const Hierarchy& h, PlotKind kind, const PlotOptions& o) {
    check_plot_options(o);
    switch (kind) {
        case PlotKind::Vertices:
            return vertices_chart(h, o);
        case PlotKind::Energy:
            return energy_chart(h, o);
        case PlotKind::Histogram:
            return histogram_chart(h, o);
    }
    fail<InvalidArgument>("plot: unknown kind");
}

std::string hex(const Vec3& c) {
    char buf[8];
    auto b = [](double v) { return static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * 255)); };
    std::snprintf(buf, sizeof buf, "#%02x%02x%02x", b(c[0]), b(c[1]), b(c[2]));
    return buf;
}

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", v);
    std::string s = buf;
    while (s.size() > 1 && s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
    return s == "-0" ? "0" : s;
}

std::string to_svg(const Chart& c) {
    std::ostringstream s;
    s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << c.width << "\" height=\""
      << c.height << "\" viewBox=\"0 0 " << c.width << " " << c.height
      << "\" font-family=\"DejaVu Sans, Verdana, sans-serif\">\n";
    for (const Prim& p : c.prims) {
        const std::string cls = p.cls.empty() ? "" : " class=\"" + p.cls + "\"";
        const std::string extra = p.attrs.empty() ? "" : " " + p.attrs;
        switch (p.kind) {
            case Prim::Rect:
                s << "<rect" << cls << extra << " x=\"" << num(std::min(p.xy[0], p.xy[2]))
                  << "\" y=\"" << num(std::min(p.xy[1], p.xy[3])) << "\" width=\""
                  << num(std::abs(p.xy[2] - p.xy[0])) << "\" height=\""
                  << num(std::abs(p.xy[3] - p.xy[1])) << "\" fill=\"" << hex(p.color) << "\"/>\n";
                break;
            case Prim::Polyline: {
                s << "<polyline" << cls << extra << " fill=\"none\" stroke=\"" << hex(p.color)
                  << "\" stroke-width=\"" << num(p.width)
                  << "\" stroke-linejoin=\"round\" points=\"";
                for (std::size_t i = 0; i + 1 < p.xy.size(); i += 2)
                    s << (i ? " " : "") << num(p.xy[i]) << "," << num(p.xy[i + 1]);
                s << "\"/>\n";
                break;
            }
            case Prim::Circle:
                s << "<circle cx=\"" << num(p.xy[0]) << "\" cy=\"" << num(p.xy[1]) << "\" r=\""
                  << num(p.xy[2]) << "\" fill=\"" << hex(p.color) << "\"/>\n";
                break;
            case Prim::Text: {
                const char* anchor = p.anchor == Anchor::Start    ? "start"
                                     : p.anchor == Anchor::Middle ? "middle"
                                                                  : "end";
                s << "<text x=\"" << num(p.xy[0]) << "\" y=\"" << num(p.xy[1]) << "\" font-size=\""
                  << num(p.size) << "\" text-anchor=\"" << anchor << "\" fill=\"" << hex(p.color)
                  << "\">" << io_detail::escape_xml(p.text) << "</text>\n";
                break;
            }
        }
    }
    s << "</svg>\n";
    return s.str();
}

Image rasterize(const Chart& c, const PlotOptions& o) {
    Image img(c.width, c.height);
    std::unique_ptr<render_detail::Font> font = render_detail::Font::open(o.font, o.log);
    for (const Prim& p : c.prims) {
        switch (p.kind) {
            case Prim::Rect:
                render_detail::fill_rect(img, p.xy[0], p.xy[1], p.xy[2], p.xy[3], p.color);
                break;
            case Prim::Polyline:
                for (std::size_t i = 0; i + 3 < p.xy.size(); i += 2)
                    render_detail::draw_line(img, p.xy[i], p.xy[i + 1], p.xy[i + 2], p.xy[i + 3],
                                             p.width, p.color);
                break;
            case Prim::Circle:
                render_detail::fill_circle(img, p.xy[0], p.xy[1], p.xy[2], p.color);
                break;
            case Prim::Text:
                font->draw(img, p.text, p.xy[0], p.xy[1], static_cast<int>(std::lround(p.size)),
                           p.color, p.anchor);
                break;
        }
    }
    return img;
}

}  // namespace

std::string_view to_string(PlotKind k) {
    switch (k) {
        case PlotKind::Vertices:
            return "vertices";
        case PlotKind::Energy:
            return "energy";
        case PlotKind::Histogram:
            return "histogram";
    }
    return "?";
}

PlotKind parse_plot_kind(std::string_view s) {
    if (s == "vertices") return PlotKind::Vertices;
    if (s == "energy") return PlotKind::Energy;
    if (s == "histogram") return PlotKind::Histogram;
    fail<InvalidArgument>("unknown plot kind '", s, "' (vertices, energy or histogram)");
}

std::string plot_svg(const Hierarchy& h, PlotKind kind, const PlotOptions& options) {
    return to_svg(make_chart(h, kind, options));
}

Image plot_image(const Hierarchy& h, PlotKind kind, const PlotOptions& options) {
    return rasterize(make_chart(h, kind, options), options);
}

void write_plot(const std::string& path, const Hierarchy& h, PlotKind kind,
                const PlotOptions& options) {
    std::string ext;
    if (const auto dot = path.find_last_of('.');
        dot != std::string::npos && path.find('/', dot) == std::string::npos)
        ext = path.substr(dot + 1);
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
    if (ext == "svg")
        write_file_atomic(path, plot_svg(h, kind, options));
    else if (ext == "png")
        write_png(path, plot_image(h, kind, options));
    else
        fail<InvalidArgument>(path, ": a plot is written as .svg or .png");
}

}  // namespace molmra
