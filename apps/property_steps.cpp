// The property steps shared by `molmra properties` and `molmra analyze`.
#include <cctype>
#include <filesystem>
#include <molmra/apbs.hpp>
#include <molmra/curvature.hpp>
#include <molmra/electrostatics.hpp>
#include <molmra/error.hpp>
#include <molmra/hydrophobicity.hpp>
#include <molmra/pb_bem.hpp>
#include <molmra/property_table.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/volume_map.hpp>
#include <sstream>

#include "common.hpp"
#include "json.hpp"

namespace molmra::app {

namespace {

// --dielectric: "auto", "30" (constant) or "12r" (distance-dependent); see PropertySelection.
void set_dielectric(const PropertySelection& sel, ElectrostaticsOptions& eo) {
    std::string_view d = sel.dielectric;
    if (d == "auto") {
        // The library's choice by the offset (DielectricModel::Auto, docs/properties.md).
        eo.dielectric_model = DielectricModel::Auto;
        return;
    }
    const bool per_r = !d.empty() && (d.back() == 'r' || d.back() == 'R');
    if (per_r) d.remove_suffix(1);
    const double k = parse_number(d, "--dielectric");
    if (!(k > 0.0) || k > 1e4)
        fail<InvalidArgument>(
            "--dielectric: '", sel.dielectric,
            "' must be auto, a number in (0, 1e4] or such a number followed by r");
    eo.dielectric_model = per_r ? DielectricModel::DistanceDependent : DielectricModel::Constant;
    eo.dielectric = k;
}

// "map_" + the file's stem without .gz and extension, with characters outside [A-Za-z0-9_]
// replaced by '_' (PLY property names).
std::string map_attribute_name(const std::string& path) {
    std::filesystem::path p(path);
    if (p.extension() == ".gz") p = p.stem();
    std::string stem = p.stem().string();
    for (char& c : stem)
        if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_') c = '_';
    return "map_" + stem;
}

// The structure of a built-in potential: a PQR file's charges (and radii) include its
// hydrogens, so it is read again with them when they were not selected.
Structure potential_structure(const Structure& structure, const std::string& path,
                              const StructureCli& sc, const GlobalOptions& g) {
    if (!structure.has_charges || sc.hydrogens) return structure;
    StructureCli with_h = sc;
    with_h.hydrogens = true;
    return read_structure_cli(path, with_h, g);
}

}  // namespace

void check_property_selection(const PropertySelection& sel) {
    ElectrostaticsOptions eo;
    set_dielectric(sel, eo);
    (void)charge_model_from_name(sel.charges);
    (void)parse_hydrophobicity_scale(sel.hydrophobicity_scale);
}

std::vector<std::string> add_properties(Mesh& mesh, const Structure* structure,
                                        const std::string& structure_path, const StructureCli& sc,
                                        const PropertySelection& sel, const GlobalOptions& g) {
    std::vector<std::string> added;
    auto need_structure = [&](const char* what) {
        if (!structure)
            fail<InvalidArgument>(what, " needs the structure of the mesh (--structure FILE)");
    };
    if (sel.curvature) {
        add_curvature_attributes(mesh);
        for (const char* n : {"curvature_mean", "curvature_gaussian", "curvature_k1",
                              "curvature_k2", "shape_index", "curvedness"})
            added.push_back(n);
    }
    if (sel.hydrophobicity) {
        need_structure("--hydrophobicity");
        HydrophobicityOptions ho;
        ho.scale = parse_hydrophobicity_scale(sel.hydrophobicity_scale);
        ho.threads = g.threads;
        ho.log = make_logger(g);
        add_hydrophobicity_attributes(mesh, *structure, ho);
        added.push_back(hydropathy_attribute_name(ho.scale));
        added.push_back(hydrophobicity_field_attribute_name(ho.scale));
    }
    // The potentials need the mesh to be a surface of the structure (hydrophobicity makes the
    // same test on its own nearest-atom pass).
    if (!sel.electrostatics.empty() && !sel.hydrophobicity && structure)
        check_mesh_fits(mesh, *structure, "--electrostatics " + sel.electrostatics,
                        MeshFitOptions{.log = make_logger(g)});
    if (sel.electrostatics == "coulomb") {
        need_structure("--electrostatics coulomb");
        ElectrostaticsOptions eo;
        eo.offset = sel.potential_offset;
        set_dielectric(sel, eo);
        eo.charges.model = charge_model_from_name(sel.charges);
        eo.threads = g.threads;
        eo.log = make_logger(g);
        ProgressBar bar(g);
        eo.progress = bar.callback();
        add_coulomb_potential_attribute(mesh,
                                        potential_structure(*structure, structure_path, sc, g), eo);
        bar.finish();
        added.push_back("potential_coulomb");
    } else if (sel.electrostatics == "bem") {
        need_structure("--electrostatics bem");
        BemOptions bo;
        bo.offset = sel.potential_offset;
        bo.charges.model = charge_model_from_name(sel.charges);
        bo.threads = g.threads;
        bo.log = make_logger(g);
        ProgressBar bar(g);
        bo.progress = bar.callback();
        add_bem_potential_attribute(mesh, potential_structure(*structure, structure_path, sc, g),
                                    bo);
        bar.finish();
        added.push_back("potential_bem");
    } else if (sel.electrostatics == "apbs") {
        need_structure("--electrostatics apbs");
        ApbsOptions ao;
        ao.structure = structure_read_options(sc, g);
        ao.sample_offset = sel.potential_offset;
        ao.threads = g.threads;
        ao.log = make_logger(g);
        ProgressBar bar(g);
        ao.progress = bar.callback();
        ApbsReport report;
        add_apbs_potential_attribute(mesh, structure_path, ao, &report);
        bar.finish();
        added.push_back("potential_apbs");
    } else if (!sel.electrostatics.empty()) {
        fail<InvalidArgument>("--electrostatics: unknown method '", sel.electrostatics,
                              "' (coulomb, bem or apbs)");
    }
    for (const std::string& path : sel.maps) {
        ReadMapOptions ro;
        ro.log = make_logger(g);
        const VolumeMap map = read_volume_map(path, ro);
        SampleOptions so;
        so.threads = g.threads;
        so.log = make_logger(g);
        const std::string name = map_attribute_name(path);
        add_map_attribute(mesh, map, name, so);
        added.push_back(name);
    }
    for (const std::string& spec : sel.tables) {
        // FILE or FILE:NAME (a ':' followed by a name without '/').
        std::string file = spec, name;
        const auto colon = spec.rfind(':');
        if (colon != std::string::npos && colon + 1 < spec.size() &&
            spec.find('/', colon) == std::string::npos) {
            file = spec.substr(0, colon);
            name = spec.substr(colon + 1);
        }
        ImportTableOptions to;
        to.name = name;
        to.log = make_logger(g);
        const std::size_t before = mesh.attributes().size();
        import_vertex_property(mesh, file, to);
        added.push_back(mesh.attributes().size() > before ? mesh.attributes().back().name : name);
    }
    return added;
}

std::string level_stats_json(const Hierarchy& h, const std::string& indent) {
    const auto stats = level_stats(h);
    std::ostringstream s;
    s << "[";
    for (std::size_t i = 0; i < stats.size(); ++i) {
        const auto& st = stats[i];
        s << (i ? ", " : "") << (indent.empty() ? "" : "\n") << indent << "{\"level\": " << st.level
          << ", \"vertices\": " << st.vertices << ", \"removed\": " << st.removed
          << ", \"fallback_rows\": " << st.fallback_rows << ", \"energy\": {";
        for (std::size_t a = 0; a < h.attributes.size(); ++a)
            s << (a ? ", " : "") << json_string(h.attributes[a].name) << ": "
              << json_number(st.energy[a]);
        s << "}}";
    }
    s << "]";
    return s.str();
}

}  // namespace molmra::app
