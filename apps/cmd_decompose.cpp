// molmra decompose IN -o OUT.mra: multiresolution decomposition of a mesh.
#include <chrono>
#include <cstdio>
#include <memory>
#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>

#include "common.hpp"

namespace molmra::app {

namespace {

struct DecomposeCli {
    std::string input, output;
    std::string cost = "dihedral", weights = "cotan";
    Index min_vertices = 10;
    int max_levels = 0;
    bool largest = false;
    bool timing = false;
    double weld = 1e-7;
    double min_angle = 1.0;
    GlobalOptions global;
};

int run(const DecomposeCli& o) {
    if (mesh_extension(o.output) != "mra")
        fail<InvalidArgument>(o.output, ": the output of decompose must be a .mra file");
    DecomposeOptions d;
    d.cost = parse_collapse_cost(o.cost);
    d.weights = parse_weight_scheme(o.weights);
    d.min_vertices = o.min_vertices;
    d.max_levels = o.max_levels;
    d.min_angle_degrees = o.min_angle;
    d.threads = o.global.threads;
    d.log = make_logger(o.global);
    if (o.timing) {  // --timing also prints the decomposer's own phase times
        d.log = [inner = d.log](LogLevel level, std::string_view msg) {
            if (level == LogLevel::Debug && msg.starts_with("decompose phases"))
                std::fprintf(stderr, "timing: %.*s\n", static_cast<int>(msg.size()), msg.data());
            else if (inner)
                inner(level, msg);
        };
    }
    PrepareOptions p;
    p.weld_tolerance = o.weld;
    p.largest_component = o.largest;
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    const Mesh mesh = load_prepared_mesh(o.input, o.global, p);
    const auto t1 = clock::now();
    ProgressBar bar(o.global);
    d.progress = bar.callback();
    const Hierarchy h = decompose(mesh, d);
    bar.finish();
    const auto t2 = clock::now();
    write_hierarchy(o.output, h);
    const auto t3 = clock::now();
    const double secs = std::chrono::duration<double>(t3 - t0).count();
    if (o.timing) {
        auto s = [](clock::time_point a, clock::time_point b) {
            return std::chrono::duration<double>(b - a).count();
        };
        std::fprintf(stderr, "timing: read+prepare %.3f s, decompose %.3f s, write %.3f s\n",
                     s(t0, t1), s(t1, t2), s(t2, t3));
    }
    if (!o.global.quiet) {
        char buf[256];
        std::snprintf(buf, sizeof buf,
                      "%s: %u vertices, %u faces -> %d levels, base %zu vertices; %.2f s",
                      o.output.c_str(), mesh.num_vertices(), mesh.num_faces(), h.num_levels(),
                      h.base_vertices.size(), secs);
        out(buf);
    }
    return 0;
}

}  // namespace

std::function<int()> register_decompose(CLI::App& app) {
    auto o = std::make_shared<DecomposeCli>();
    CLI::App* cmd =
        app.add_subcommand("decompose", "Decompose a mesh into a multiresolution hierarchy (.mra)");
    cmd->add_option("IN", o->input, "Input mesh (.ply, .obj, .off, optionally .gz)")->required();
    cmd->add_option("-o,--output", o->output, "Output hierarchy (.mra)")->required();
    cmd->add_option("--cost", o->cost, "Collapse cost: edge, quadric or dihedral")
        ->check(CLI::IsMember({"edge", "quadric", "dihedral"}))
        ->capture_default_str();
    cmd->add_option("--weights", o->weights, "Relaxation weights: cotan, meanvalue or uniform")
        ->check(CLI::IsMember({"cotan", "cotangent", "meanvalue", "uniform"}))
        ->capture_default_str();
    cmd->add_option("--min-vertices", o->min_vertices,
                    "Stop a component at this many vertices (>= 4)")
        ->check(CLI::Range(4u, 4000000000u))
        ->capture_default_str();
    cmd->add_option("--max-levels", o->max_levels, "Maximum number of detail levels (0: no limit)")
        ->check(number_in(0, HUGE_VAL))
        ->capture_default_str();
    cmd->add_flag("--largest-component", o->largest, "Keep only the largest connected component");
    cmd->add_option("--weld-tolerance", o->weld,
                    "Weld vertices closer than this fraction of the bounding-box diagonal "
                    "(0: coincident vertices only; negative: no welding)")
        ->check(number_in(-HUGE_VAL, 1.0))
        ->capture_default_str();
    cmd->add_option("--min-angle", o->min_angle,
                    "Refuse collapses creating angles below this (degrees)")
        ->check(CLI::Range(0.0, 59.0))
        ->capture_default_str();
    cmd->add_flag("--timing", o->timing, "Print the time of each stage on stderr");
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
