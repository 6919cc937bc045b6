// molmra properties MESH [--structure IN] -o OUT.ply: per-vertex surface properties as PLY
// vertex properties (curvature, hydrophobicity, electrostatics, maps, imported tables).
#include <cstdio>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/prepare.hpp>

#include "common.hpp"

namespace molmra::app {

namespace {

struct PropertiesCli {
    std::string input, output, structure;
    PropertySelection sel;
    bool all = false;
    bool ascii = false;
    StructureCli structure_flags;
    GlobalOptions global;
};

int run(PropertiesCli o) {
    if (mesh_extension(o.output) != "ply")
        fail<InvalidArgument>(o.output,
                              ": properties are vertex properties and need a .ply output");
    check_output_folder(o.output);
    check_property_selection(o.sel);
    if (o.all) {
        o.sel.curvature = true;
        if (!o.structure.empty()) {
            o.sel.hydrophobicity = true;
            if (o.sel.electrostatics.empty()) o.sel.electrostatics = "coulomb";
        }
    }
    if (!o.sel.curvature && !o.sel.hydrophobicity && o.sel.electrostatics.empty() &&
        o.sel.maps.empty() && o.sel.tables.empty())
        fail<InvalidArgument>(
            "properties: choose what to compute (--curvature, --hydrophobicity, "
            "--electrostatics, --map, --table or --all)");
    Mesh m = load_prepared_mesh(o.input, o.global, PrepareOptions{});
    Structure st;
    if (!o.structure.empty()) st = read_structure_cli(o.structure, o.structure_flags, o.global);
    const std::vector<std::string> added = add_properties(
        m, o.structure.empty() ? nullptr : &st, o.structure, o.structure_flags, o.sel, o.global);
    WriteMeshOptions w;
    w.threads = o.global.threads;
    if (o.ascii) w.ply_encoding = PlyEncoding::Ascii;
    w.comments.push_back("molmra properties of " + o.input +
                         (o.structure.empty() ? std::string() : " with structure " + o.structure));
    write_mesh(o.output, m, w);
    if (!o.global.quiet) {
        std::string what;
        for (const std::string& a : added) what += (what.empty() ? "" : ", ") + a;
        out(o.output + ": " + std::to_string(m.num_vertices()) + " vertices with " + what);
    }
    return 0;
}

}  // namespace

std::function<int()> register_properties(CLI::App& app) {
    auto o = std::make_shared<PropertiesCli>();
    CLI::App* cmd = app.add_subcommand(
        "properties", "Per-vertex surface properties of a mesh, written as PLY vertex properties");
    cmd->add_option("MESH", o->input, "Input mesh (.ply, .obj, .off, optionally .gz)")->required();
    cmd->add_option("-o,--output", o->output, "Output mesh (.ply)")->required();
    cmd->add_option("--structure", o->structure,
                    "Structure the mesh was made from (.pdb, .cif, .pqr, optionally .gz): "
                    "needed by --hydrophobicity and --electrostatics");
    cmd->add_flag(
        "--curvature", o->sel.curvature,
        "Mean, Gaussian and principal curvatures, shape index and curvedness (Meyer et al. 2003)");
    cmd->add_flag("--hydrophobicity", o->sel.hydrophobicity,
                  "Hydropathy of the nearest atom's residue and a smooth hydrophobicity field");
    cmd->add_option("--scale", o->sel.hydrophobicity_scale,
                    "Hydrophobicity scale: kd (Kyte-Doolittle), eisenberg, ww (Wimley-White "
                    "octanol) or hw (Hopp-Woods)")
        ->capture_default_str();
    cmd->add_option("--electrostatics", o->sel.electrostatics,
                    "Electrostatic potential in kT/e: coulomb (built-in screened Coulomb sum), "
                    "bem (built-in Poisson-Boltzmann solver, boundary elements) or apbs "
                    "(pdb2pqr + APBS)")
        ->check(CLI::IsMember({"coulomb", "bem", "apbs"}));
    cmd->add_option("--charges", o->sel.charges,
                    "Charges of the built-in potential for PDB/mmCIF input: parse (PARSE partial "
                    "charges on amino acids, formal rules elsewhere) or formal (formal charges "
                    "of ionizable groups only); PQR input always uses the file's charges")
        ->check(CLI::IsMember({"parse", "formal"}))
        ->capture_default_str();
    cmd->add_option("--dielectric", o->sel.dielectric,
                    "Dielectric of the built-in potential: auto (constant 30 off the surface, "
                    "12 r on it), a constant (e.g. 4) or k r (e.g. 12r)")
        ->capture_default_str();
    cmd->add_option("--potential-offset", o->sel.potential_offset,
                    "Evaluate the potential this far out along the vertex normals, Angstrom")
        ->check(CLI::Range(-10.0, 10.0))
        ->capture_default_str();
    cmd->add_option("--map", o->sel.maps,
                    "Volumetric map (.dx, .ccp4, .mrc, .map, optionally .gz) to interpolate at "
                    "the vertices (attribute map_<name>); repeatable");
    cmd->add_option("--table", o->sel.tables,
                    "CSV table `vertex,value` to import, FILE or FILE:NAME (default name: the "
                    "header's second column); repeatable");
    cmd->add_flag("--all", o->all,
                  "Curvature, and with --structure also hydrophobicity and Coulomb "
                  "electrostatics (unless --electrostatics says otherwise)");
    cmd->add_flag("--ascii", o->ascii, "Write ASCII PLY");
    add_structure_options(*cmd, o->structure_flags);
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
