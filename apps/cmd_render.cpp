// molmra render IN -o OUT.png: offscreen figures of a mesh or hierarchy (levels, filters,
// detail maps as panels); molmra plot IN.mra -o OUT.svg|png: plots of hierarchy statistics.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/plot.hpp>
#include <molmra/prepare.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/render.hpp>

#include "common.hpp"

namespace molmra::app {

namespace {

// "1600x1200" -> (1600, 1200).
std::pair<int, int> parse_size(const std::string& s) {
    const auto x = s.find_first_of("xX");
    if (x == std::string::npos)
        fail<InvalidArgument>("bad --size '", s, "' (expected WIDTHxHEIGHT, e.g. 1600x1200)");
    auto number = [&](const std::string& t) {
        return static_cast<int>(parse_integer(t, "--size " + s, 1, 100000));
    };
    return {number(s.substr(0, x)), number(s.substr(x + 1))};
}

// "a:b" -> (a, b), a < b.
std::pair<double, double> parse_range(const std::string& s) {
    const std::string bad = "bad --range '" + s + "' (expected LO:HI with LO < HI, e.g. -0.5:0.5)";
    // The separator is the first ':' (numbers contain none).
    const auto c = s.find(':');
    if (c == std::string::npos) fail<InvalidArgument>(bad);
    const double a = parse_number(s.substr(0, c), bad), b = parse_number(s.substr(c + 1), bad);
    if (!(a < b)) fail<InvalidArgument>(bad);
    return {a, b};
}

// "white", "black", "#rrggbb" -> sRGB in [0, 1].
Vec3 parse_color(const std::string& s) {
    if (s == "white") return {1.0, 1.0, 1.0};
    if (s == "black") return {0.0, 0.0, 0.0};
    if (s.size() == 7 && s[0] == '#' &&
        std::all_of(s.begin() + 1, s.end(), [](unsigned char ch) { return std::isxdigit(ch); })) {
        Vec3 c;
        for (int k = 0; k < 3; ++k) c[k] = std::stoi(s.substr(1 + 2 * k, 2), nullptr, 16) / 255.0;
        return c;
    }
    fail<InvalidArgument>("bad --background '", s, "' (white, black or #rrggbb)");
}

struct RenderCli {
    std::string input, output;
    std::string color, colormap = "auto", range, view = "front", size = "1600x1200", title;
    std::string panels, background = "white";
    int level = -1;
    int supersample = 2;
    bool perspective = false, transparent = false, no_colorbar = false, raw = false;
    GlobalOptions global;
};

int run_render(const RenderCli& o) {
    if (mesh_extension(o.output) != "png" || has_gz_suffix(o.output))
        fail<InvalidArgument>(o.output, ": the image is written as PNG (.png, not .gz)");
    RenderOptions r;
    std::tie(r.width, r.height) = parse_size(o.size);
    r.color_property = o.color;
    r.colormap = parse_colormap(o.colormap);
    if (!o.range.empty()) r.range = parse_range(o.range);
    r.view = parse_view(o.view);
    r.projection = o.perspective ? Projection::Perspective : Projection::Orthographic;
    r.title = o.title;
    r.background = parse_color(o.background);
    r.transparent = o.transparent;
    r.colorbar = !o.no_colorbar;
    r.supersample = o.supersample;
    r.threads = o.global.threads;
    r.log = make_logger(o.global);
    const auto start = std::chrono::steady_clock::now();
    const bool hierarchy = is_hierarchy_file(o.input) || mesh_extension(o.input) == "mra";
    if (!o.panels.empty() && !hierarchy)
        fail<InvalidArgument>("--panels needs a hierarchy (.mra) input, not ", o.input);
    if (o.level >= 0 && !hierarchy)
        fail<InvalidArgument>("--level needs a hierarchy (.mra) input, not ", o.input);
    Image img;
    std::string what;
    ProgressBar bar(o.global);
    r.progress = bar.callback();
    if (hierarchy) {
        const Hierarchy h = read_hierarchy(o.input);
        if (!o.panels.empty()) {
            if (o.level >= 0) fail<InvalidArgument>("--level and --panels exclude each other");
            const PanelSpec spec = parse_panel_spec(o.panels);
            img = render_panels(h, spec, r);
            what = std::to_string(spec.values.size()) + " panels (" +
                   std::string(to_string(spec.kind)) + ")";
            if (spec.kind == PanelKind::Details)
                what += ", detail magnitudes of " + (o.color.empty() ? "position" : o.color);
        } else {
            const int level = std::max(0, o.level);
            if (level > h.num_levels())
                fail<InvalidArgument>("--level ", level, " is outside 0..", h.num_levels());
            ReconstructOptions ro;
            ro.level = level;
            ro.threads = o.global.threads;
            const Mesh m = reconstruct(h, ro);
            img = render(m, r);
            what = "level " + std::to_string(level) + ", " + std::to_string(m.num_faces()) +
                   " triangles";
        }
    } else {
        ReadMeshOptions ro;
        ro.log = make_logger(o.global);
        Mesh m = read_mesh(o.input, ro);
        if (!o.raw && m.num_vertices() > m.num_faces()) {
            // More vertices than faces: a triangle soup (PyMOL exports) or a mesh with many
            // unwelded seams; welding gives it smooth shading. (A closed welded surface has
            // about half as many vertices as faces and is drawn as read, without the cost.)
            PrepareOptions po;
            po.source = o.input;
            po.log = make_logger(o.global);
            Mesh prepared = m;
            try {
                prepare(prepared, po);
                m = std::move(prepared);
            } catch (const MeshError& e) {
                r.log(LogLevel::Warning, std::string(e.what()) + "; rendering the mesh as read");
            }
        }
        try {
            img = render(m, r);
        } catch (const InvalidArgument& e) {  // about the mesh: name its file
            fail<InvalidArgument>(o.input, ": ", e.what());
        }
        what = std::to_string(m.num_faces()) + " triangles";
    }
    bar.finish();
    write_png(o.output, img);
    if (!o.global.quiet) {
        const double secs =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        char buf[128];
        std::snprintf(buf, sizeof buf, "%dx%d, %.2f s", img.width, img.height, secs);
        const bool by_details = what.find("detail magnitudes") != std::string::npos;
        out(o.output + ": " + what +
            (o.color.empty() || by_details ? "" : ", coloured by " + o.color) + ", " + buf);
    }
    return 0;
}

struct PlotCli {
    std::string input, output, kind = "vertices", attribute = "position", size = "960x640", title;
    int level = -1, bins = 40;
    GlobalOptions global;
};

int run_plot(const PlotCli& o) {
    const std::string ext = mesh_extension(o.output);
    if ((ext != "svg" && ext != "png") || has_gz_suffix(o.output))
        fail<InvalidArgument>(o.output, ": a plot is written as .svg or .png (not .gz)");
    PlotOptions p;
    std::tie(p.width, p.height) = parse_size(o.size);
    p.title = o.title;
    p.attribute = o.attribute;
    p.level = o.level;
    p.bins = o.bins;
    p.log = make_logger(o.global);
    const PlotKind kind = parse_plot_kind(o.kind);
    const Hierarchy h = read_hierarchy(o.input);
    write_plot(o.output, h, kind, p);
    if (!o.global.quiet) out(o.output + ": " + std::string(to_string(kind)) + " plot");
    return 0;
}

}  // namespace

std::function<int()> register_render(CLI::App& app) {
    auto o = std::make_shared<RenderCli>();
    CLI::App* cmd = app.add_subcommand(
        "render",
        "Render a mesh or hierarchy to a PNG figure (software rasterizer, docs/render.md)");
    cmd->add_option("IN", o->input, "Mesh (.ply, .obj, .off, optionally .gz) or hierarchy (.mra)")
        ->required();
    cmd->add_option("-o,--output", o->output, "Output image (.png)")->required();
    cmd->add_option("--color", o->color,
                    "Vertex property colouring the surface (default: uniform grey); with "
                    "--panels details: the attribute whose details are shown");
    cmd->add_option("--colormap", o->colormap,
                    "auto, viridis, coolwarm, rdbu, rdbu_r, gray, categorical (default auto: "
                    "diverging for signed properties, viridis otherwise)");
    cmd->add_option("--range", o->range,
                    "Value range LO:HI of the colour map (default: 2nd-98th percentile, "
                    "symmetric for diverging maps); write --range=-1:1 for a negative LO");
    cmd->add_option("--view", o->view, "front, back, left, right, top, bottom or AZ,EL degrees");
    cmd->add_option("--size", o->size, "Image size WIDTHxHEIGHT (default 1600x1200)");
    cmd->add_option("--title", o->title, "Title at the top");
    cmd->add_option("--panels", o->panels,
                    "Grid of panels of a hierarchy: levels:K1,K2,..., lowpass:L1,..., "
                    "highpass:L1,... or details:K1,...");
    cmd->add_option("--level", o->level, "Level of a hierarchy to render (default 0, the finest)")
        ->check(number_in(0, HUGE_VAL));
    cmd->add_option("--background", o->background, "white, black or #rrggbb");
    cmd->add_option("--supersample", o->supersample, "Samples per pixel side, 1 to 4 (default 2)");
    cmd->add_flag("--perspective", o->perspective, "Perspective instead of orthographic camera");
    cmd->add_flag("--transparent", o->transparent, "Transparent background (RGBA PNG)");
    cmd->add_flag("--no-colorbar", o->no_colorbar, "No colour bar");
    cmd->add_flag("--raw", o->raw,
                  "Render a mesh file as read (a mesh with more vertices than faces is "
                  "otherwise welded and repaired first, for smooth shading of triangle soups)");
    add_global_options(*cmd, o->global);
    return [o]() { return run_render(*o); };
}

std::function<int()> register_plot(CLI::App& app) {
    auto o = std::make_shared<PlotCli>();
    CLI::App* cmd = app.add_subcommand(
        "plot", "Plot hierarchy statistics as SVG or PNG (vertices, energy, histogram)");
    cmd->add_option("IN", o->input, "Hierarchy (.mra)")->required();
    cmd->add_option("-o,--output", o->output, "Output plot (.svg or .png)")->required();
    cmd->add_option("--kind", o->kind,
                    "vertices (per level), energy (detail energy per level and attribute) or "
                    "histogram (of detail magnitudes); default vertices");
    cmd->add_option("--attribute", o->attribute, "Histogram: attribute (default position)");
    cmd->add_option("--level", o->level, "Histogram: one detail level (default: all)")
        ->check(number_in(0, HUGE_VAL));
    cmd->add_option("--bins", o->bins, "Histogram: number of bins (default 40)");
    cmd->add_option("--size", o->size, "Plot size WIDTHxHEIGHT (default 960x640)");
    cmd->add_option("--title", o->title, "Title (default: one naming the plot)");
    add_global_options(*cmd, o->global);
    return [o]() { return run_plot(*o); };
}

}  // namespace molmra::app
