// molmra properties MESH -o OUT.ply: per-vertex surface properties as PLY vertex properties.
#include <cstdio>
#include <memory>
#include <molmra/curvature.hpp>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/prepare.hpp>

#include "common.hpp"

namespace molmra::app {

namespace {

struct PropertiesCli {
    std::string input, output;
    bool curvature = false;
    bool all = false;
    bool ascii = false;
    GlobalOptions global;
};

int run(const PropertiesCli& o) {
    if (mesh_extension(o.output) != "ply")
        fail<InvalidArgument>(o.output,
                              ": properties are vertex properties and need a .ply output");
    if (!o.curvature && !o.all)
        fail<InvalidArgument>("properties: choose what to compute (--curvature or --all)");
    Mesh m = load_prepared_mesh(o.input, o.global, PrepareOptions{});
    std::string what;
    if (o.curvature || o.all) {
        add_curvature_attributes(m);
        what +=
            "curvature_mean, curvature_gaussian, curvature_k1, curvature_k2, shape_index, "
            "curvedness";
    }
    WriteMeshOptions w;
    if (o.ascii) w.ply_encoding = PlyEncoding::Ascii;
    w.comments.push_back("molmra properties of " + o.input);
    write_mesh(o.output, m, w);
    if (!o.global.quiet)
        out(o.output + ": " + std::to_string(m.num_vertices()) + " vertices with " + what);
    return 0;
}

}  // namespace

std::function<int()> register_properties(CLI::App& app) {
    auto o = std::make_shared<PropertiesCli>();
    CLI::App* cmd = app.add_subcommand(
        "properties", "Per-vertex surface properties of a mesh, written as PLY vertex properties");
    cmd->add_option("MESH", o->input, "Input mesh (.ply, .obj, .off, optionally .gz)")->required();
    cmd->add_option("-o,--output", o->output, "Output mesh (.ply)")->required();
    cmd->add_flag(
        "--curvature", o->curvature,
        "Mean, Gaussian and principal curvatures, shape index and curvedness (Meyer et al. 2003)");
    cmd->add_flag("--all", o->all, "Every property available");
    cmd->add_flag("--ascii", o->ascii, "Write ASCII PLY");
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
