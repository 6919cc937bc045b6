// molmra view IN.mra -o OUT.html: the interactive browser viewer, one self-contained page.
#include <cctype>
#include <cstdio>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/view.hpp>

#include "common.hpp"

namespace molmra::app {

namespace {

struct ViewCli {
    std::string input, output, title;
    GlobalOptions global;
};

int run(const ViewCli& o) {
    if (!viewer_available())
        fail<InvalidArgument>(
            "this molmra was built without the viewer (configure with -DMOLMRA_BUILD_VIEWER=ON "
            "after scripts/install-deps.sh)");
    std::string lower = o.output;
    for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (!lower.ends_with(".html") && !lower.ends_with(".htm"))
        fail<InvalidArgument>(o.output, ": the viewer is written as an .html file");
    check_output_folder(o.output);
    if (!is_hierarchy_file(o.input)) {
        // read_hierarchy() names a missing or unreadable file; a mesh gets a hint.
        const std::string e = mesh_extension(o.input);
        if (e == "ply" || e == "obj" || e == "off")
            fail<InvalidArgument>(o.input,
                                  ": the viewer shows a hierarchy: run `molmra decompose` first");
    }
    const Hierarchy h = read_hierarchy(o.input);
    ViewOptions v;
    v.title = o.title.empty() ? o.input : o.title;
    const std::string page = viewer_html(h, v);
    write_file_atomic(o.output, page);
    if (!o.global.quiet) {
        char buf[512];
        std::snprintf(buf, sizeof buf, "%s: viewer of %u vertices, %d detail levels (%.1f MB)",
                      o.output.c_str(), h.num_vertices, h.num_levels(),
                      static_cast<double>(page.size()) / 1e6);
        out(buf);
    }
    return 0;
}

}  // namespace

std::function<int()> register_view(CLI::App& app) {
    auto o = std::make_shared<ViewCli>();
    CLI::App* cmd = app.add_subcommand(
        "view", "Write an interactive viewer of a hierarchy: one self-contained HTML page");
    cmd->add_option("IN", o->input, "Hierarchy (.mra)")->required();
    cmd->add_option("-o,--output", o->output, "Output page (.html)")->required();
    cmd->add_option("--title", o->title, "Title of the page (default: the input's name)");
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
