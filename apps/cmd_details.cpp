// molmra details IN.mra -o OUT.ply: per-vertex detail magnitudes on the full mesh.
#include <cstdio>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/reconstruct.hpp>

#include "common.hpp"

namespace molmra::app {

namespace {

struct DetailsCli {
    std::string input, output;
    int level = -1;
    bool ascii = false;
    GlobalOptions global;
};

int run(const DetailsCli& o) {
    if (mesh_extension(o.output) != "ply")
        fail<InvalidArgument>(o.output,
                              ": detail maps are vertex properties and need a .ply output");
    const Hierarchy h = read_hierarchy(o.input);
    const int K = h.num_levels();
    if (K == 0) fail<InvalidArgument>(o.input, ": the hierarchy has no detail levels");
    if (o.level >= K) fail<InvalidArgument>("--level ", o.level, " is outside 0..", K - 1);
    ReconstructOptions r;
    r.threads = o.global.threads;
    Mesh m;
    if (o.level >= 0) {
        m = detail_map(h, o.level, r);
    } else {
        // All levels on one exact reconstruction: attributes detail_<attr>_<k>.
        ProgressBar bar(o.global);
        r.progress = bar.callback();
        m = reconstruct(h, r);
        for (int k = 0; k < K; ++k) {
            auto magnitudes = detail_magnitudes(h, k);
            for (std::size_t a = 0; a < h.attributes.size(); ++a)
                m.add_attribute("detail_" + h.attributes[a].name + "_" + std::to_string(k), 1,
                                ScalarType::Float32)
                    .data = std::move(magnitudes[a]);
        }
    }
    WriteMeshOptions w;
    w.threads = o.global.threads;
    if (o.ascii) w.ply_encoding = PlyEncoding::Ascii;
    w.comments.push_back("molmra detail magnitudes of " + o.input);
    write_mesh(o.output, m, w);
    if (!o.global.quiet) {
        char buf[256];
        std::snprintf(buf, sizeof buf, "%s: detail magnitudes of %s on %u vertices",
                      o.output.c_str(),
                      o.level >= 0 ? ("level " + std::to_string(o.level)).c_str() : "all levels",
                      m.num_vertices());
        out(buf);
    }
    return 0;
}

}  // namespace

std::function<int()> register_details(CLI::App& app) {
    auto o = std::make_shared<DetailsCli>();
    CLI::App* cmd = app.add_subcommand(
        "details", "Write detail magnitudes as vertex properties of the full mesh (PLY)");
    cmd->add_option("IN", o->input, "Hierarchy (.mra)")->required();
    cmd->add_option("-o,--output", o->output, "Output mesh (.ply)")->required();
    cmd->add_option("--level", o->level, "Detail level (default: all levels, one property each)")
        ->check(number_in(0, HUGE_VAL));
    cmd->add_flag("--ascii", o->ascii, "Write ASCII PLY");
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
