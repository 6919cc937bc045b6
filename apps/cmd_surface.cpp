// molmra surface IN -o OUT: the molecular surface of a structure file as a closed mesh.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/structure.hpp>
#include <molmra/surface.hpp>
#include <sstream>

#include "common.hpp"
#include "json.hpp"

namespace molmra::app {

namespace {

struct SurfaceCli {
    std::string input, output;
    std::string type = "ses";
    std::string mesher = "auto";
    double probe = 1.4;
    double spacing = 0.0;
    double gaussian_decay = 2.0;
    double gaussian_level = 1.0;
    bool cavities = false;
    bool json = false;
    StructureCli structure;
    GlobalOptions global;
};

SurfaceType parse_type(const std::string& s) {
    if (s == "ses") return SurfaceType::SES;
    if (s == "sas") return SurfaceType::SAS;
    if (s == "vdw") return SurfaceType::VdW;
    if (s == "gaussian") return SurfaceType::Gaussian;
    fail<InvalidArgument>("--type: unknown surface type '", s, "' (ses, sas, vdw or gaussian)");
}

std::string fmt(const char* f, double x) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, x);
    return buf;
}

std::string histogram_text(const SurfaceReport& r) {
    std::size_t total = 0;
    for (std::size_t n : r.min_angle_histogram) total += n;
    std::string s = "  minimum angle:";
    for (std::size_t i = 0; i < r.min_angle_histogram.size(); ++i) {
        const double pct = total ? 100.0 * static_cast<double>(r.min_angle_histogram[i]) /
                                       static_cast<double>(total)
                                 : 0.0;
        char buf[64];
        std::snprintf(buf, sizeof buf, " [%zu,%zu) %.2f%%", 10 * i, 10 * i + 10, pct);
        s += buf;
    }
    return s;
}

std::string json_summary(const SurfaceCli& o, const Structure& st, const Mesh& mesh,
                         const SurfaceReport& r, const std::string& radii, double seconds) {
    std::ostringstream s;
    s << "{\"input\": " << json_string(o.input) << ", \"output\": " << json_string(o.output)
      << ", \"type\": " << json_string(o.type) << ", \"probe\": " << json_number(o.probe)
      << ", \"spacing\": " << json_number(o.spacing) << ", \"radii\": " << json_string(radii)
      << ", \"selection\": {\"model\": " << st.summary.model << ", \"read\": " << st.summary.read
      << ", \"used\": " << st.summary.used << ", \"waters\": " << st.summary.waters
      << ", \"hydrogens\": " << st.summary.hydrogens << ", \"hetatm\": " << st.summary.hetatm
      << ", \"altlocs\": " << st.summary.altlocs
      << ", \"other_chains\": " << st.summary.other_chains
      << ", \"duplicates\": " << st.summary.duplicates
      << ", \"unknown_radii\": " << st.summary.unknown_radii
      << ", \"line\": " << json_string(st.summary.line()) << "}, \"chains\": [";
    for (std::size_t i = 0; i < st.chains.size(); ++i)
        s << (i ? ", " : "") << json_string(st.chains[i]);
    s << "], \"vertices\": " << mesh.num_vertices() << ", \"faces\": " << mesh.num_faces()
      << ", \"area\": " << json_number(r.area) << ", \"volume\": " << json_number(r.volume)
      << ", \"cavities_dropped\": " << r.cavities_dropped << ", \"min_angle_histogram\": [";
    for (std::size_t i = 0; i < r.min_angle_histogram.size(); ++i)
        s << (i ? ", " : "") << r.min_angle_histogram[i];
    s << "], \"components\": [";
    for (std::size_t i = 0; i < r.components.size(); ++i) {
        const SurfaceComponent& c = r.components[i];
        s << (i ? ", " : "") << "{\"vertices\": " << c.vertices << ", \"faces\": " << c.faces
          << ", \"area\": " << json_number(c.area) << ", \"volume\": " << json_number(c.volume)
          << ", \"euler\": " << c.euler << ", \"cavity\": " << (c.cavity ? "true" : "false") << "}";
    }
    s << "], \"seconds\": " << json_number(seconds) << "}";
    return s.str();
}

int run(const SurfaceCli& o) {
    const std::string ext = mesh_extension(o.output);
    if (ext != "ply" && ext != "obj" && ext != "off")
        fail<InvalidArgument>(
            o.output, ": the output of surface must be a .ply, .obj or .off file (optionally .gz)");
    check_output_folder(o.output);  // before the surface work
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    const Structure st = read_structure_cli(o.input, o.structure, o.global);
    const std::string radii = radii_label(st, o.structure);

    SurfaceOptions so;
    so.type = parse_type(o.type);
    so.mesher = o.mesher == "dual"    ? SurfaceMesher::Dual
                : o.mesher == "tetra" ? SurfaceMesher::Tetra
                                      : SurfaceMesher::Auto;
    so.probe = o.probe;
    so.spacing = o.spacing;
    so.cavities = o.cavities;
    so.gaussian_decay = o.gaussian_decay;
    so.gaussian_level = o.gaussian_level;
    so.threads = o.global.threads;
    so.log = make_logger(o.global);
    ProgressBar bar(o.global);
    so.progress = bar.callback();
    SurfaceReport report;
    const Mesh mesh = surface(st, so, &report);
    bar.finish();

    // The chain table goes into the PLY header: "chain_index K is chain NAME".
    WriteMeshOptions wo;
    wo.threads = o.global.threads;
    wo.comments.push_back("molmra surface of " + o.input + ": type " + o.type + ", probe " +
                          fmt("%g", o.probe) + " A, spacing " +
                          (o.spacing > 0 ? fmt("%g", o.spacing) + " A" : std::string("default")) +
                          ", radii " + radii);
    wo.comments.push_back("molmra selection: " + st.summary.line());
    for (std::size_t i = 0; i < st.chains.size(); ++i)
        wo.comments.push_back("molmra chain_index " + std::to_string(i) + " chain \"" +
                              st.chains[i] + "\"");
    write_mesh(o.output, mesh, wo);
    const double secs = std::chrono::duration<double>(clock::now() - t0).count();

    if (o.json) {
        out(json_summary(o, st, mesh, report, radii, secs));
        return 0;
    }
    if (o.global.quiet) return 0;
    char buf[512];
    out(o.input + ": " + st.summary.line());
    const std::size_t outer = static_cast<std::size_t>(
        std::count_if(report.components.begin(), report.components.end(),
                      [](const SurfaceComponent& c) { return !c.cavity; }));
    std::snprintf(buf, sizeof buf,
                  "%s: %s surface of %zu atoms: %u vertices, %u faces, %zu component%s (%zu outer, "
                  "%zu cavities kept, %zu dropped)",
                  o.output.c_str(), o.type.c_str(), st.atoms.size(), mesh.num_vertices(),
                  mesh.num_faces(), report.components.size(),
                  report.components.size() == 1 ? "" : "s", outer, report.components.size() - outer,
                  report.cavities_dropped);
    out(buf);
    std::snprintf(buf, sizeof buf, "  area %.2f A^2, volume %.2f A^3; %.2f s", report.area,
                  report.volume, secs);
    out(buf);
    out(histogram_text(report));
    out("  component  vertices     faces        area (A^2)      volume (A^3)  euler  kind");
    for (std::size_t i = 0; i < report.components.size(); ++i) {
        const SurfaceComponent& c = report.components[i];
        std::snprintf(buf, sizeof buf, "  %9zu %9zu %9zu %17.2f %17.2f %6lld  %s", i, c.vertices,
                      c.faces, c.area, c.volume, c.euler, c.cavity ? "cavity" : "outer");
        out(buf);
    }
    return 0;
}

}  // namespace

std::function<int()> register_surface(CLI::App& app) {
    auto o = std::make_shared<SurfaceCli>();
    CLI::App* cmd = app.add_subcommand(
        "surface", "Molecular surface (SES, SAS, vdW, Gaussian) of a structure as a closed mesh");
    cmd->add_option("IN", o->input,
                    "Input structure (.pdb, .ent, .cif, .mmcif, .pqr, optionally .gz)")
        ->required();
    cmd->add_option("-o,--output", o->output,
                    "Output mesh (.ply, .obj, .off, optionally .gz); PLY keeps the atom labels")
        ->required();
    cmd->add_option("--type", o->type,
                    "Surface: ses (solvent-excluded), sas (solvent-accessible), vdw, gaussian")
        ->check(CLI::IsMember({"ses", "sas", "vdw", "gaussian"}))
        ->capture_default_str();
    cmd->add_option("--probe", o->probe, "Probe radius in Angstrom (ses, sas)")
        ->check(CLI::Range(0.0, 20.0))
        ->capture_default_str();
    cmd->add_option("--spacing", o->spacing,
                    "Grid spacing in Angstrom (0: the default of the type)")
        ->check(CLI::Range(0.0, 10.0))
        ->capture_default_str();
    cmd->add_option("--gaussian-decay", o->gaussian_decay,
                    "Gaussian surface: decay of exp(-d (|x-c|^2/r^2 - 1))")
        ->check(CLI::Range(0.1, 50.0))
        ->capture_default_str();
    cmd->add_option("--gaussian-level", o->gaussian_level, "Gaussian surface: level of the sum")
        ->check(CLI::Range(1e-3, 1e3))
        ->capture_default_str();
    cmd->add_option("--mesher", o->mesher,
                    "Contouring: auto (dual for ses, tetra otherwise), dual (dual marching "
                    "cubes) or tetra (marching tetrahedra)")
        ->check(CLI::IsMember({"auto", "dual", "tetra"}))
        ->capture_default_str();
    cmd->add_flag("--cavities", o->cavities, "Keep interior cavities (dropped by default)");
    add_structure_options(*cmd, o->structure);
    cmd->add_flag("--json", o->json, "Print the summary as JSON");
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
