// molmra analyze IN -o OUTDIR: the whole main job in one command: surface, properties,
// decomposition, the levels and filters of thesis chapter 6, detail maps and a summary JSON.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <molmra/decompose.hpp>
#include <molmra/electrostatics.hpp>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/plot.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/render.hpp>
#include <molmra/surface.hpp>
#include <optional>
#include <sstream>
#include <string_view>

#include "common.hpp"
#include "json.hpp"

namespace molmra::app {

namespace {

namespace fs = std::filesystem;

struct AnalyzeCli {
    std::string input, output;
    double probe = 1.4;
    double spacing = 0.0;
    bool cavities = false;
    std::string electrostatics = "coulomb";
    std::string charges = "parse";
    std::string dielectric = "auto";
    std::vector<std::string> maps;
    std::vector<int> levels = {1, 4, 6, 9};
    std::vector<int> lowpass = {1, 2, 5, 10};
    std::vector<int> highpass = {1, 3, 6, 10};
    std::vector<int> details = {1, 2, 4, 10};
    bool figures = true;
    bool force = false;
    StructureCli structure;
    GlobalOptions global;
};

// The output folder is built beside OUTDIR under a temporary name and renamed into place at
// the end, so a failed run leaves no partial output. An existing OUTDIR is replaced only if
// it is empty or a previous analyze output (it holds summary.json), or with --force.
class OutputFolder {
public:
    OutputFolder(const std::string& path, bool force, const Logger& log) : final_(path) {
        std::error_code ec;
        if (fs::exists(final_, ec)) {
            if (!fs::is_directory(final_, ec)) fail<IoError>(path, ": exists and is not a folder");
            const bool empty = fs::is_empty(final_, ec);
            if (!empty && !force && !fs::exists(final_ / "summary.json", ec))
                fail<IoError>(path,
                              ": folder exists and is not an earlier analyze output (no "
                              "summary.json); choose another folder or pass --force");
        }
        fs::path parent = final_.parent_path();
        if (parent.empty()) parent = ".";
        if (!fs::is_directory(parent, ec))
            fail<IoError>(path, ": cannot write: folder ", parent.string(), " does not exist");
        remove_stale(parent, log);
        tmp_ = parent / (final_.filename().string() + ".partial-" + std::to_string(getpid()));
        fs::remove_all(tmp_, ec);
        if (!fs::create_directory(tmp_, ec))
            fail<IoError>(tmp_.string(), ": cannot create folder: ", ec.message());
    }
    ~OutputFolder() {
        if (!committed_) {
            std::error_code ec;
            fs::remove_all(tmp_, ec);
        }
    }
    std::string file(const std::string& name) const { return (tmp_ / name).string(); }
    std::string final_name(const std::string& name) const { return (final_ / name).string(); }
    void commit() {
        std::error_code ec;
        fs::path old;
        if (fs::exists(final_, ec)) {
            old = final_.string() + ".old-" + std::to_string(getpid());
            fs::rename(final_, old, ec);
            if (ec) fail<IoError>(final_.string(), ": cannot replace: ", ec.message());
        }
        fs::rename(tmp_, final_, ec);
        if (ec) {
            if (!old.empty()) fs::rename(old, final_, ec);
            fail<IoError>(final_.string(), ": cannot move the results into place");
        }
        committed_ = true;
        if (!old.empty()) fs::remove_all(old, ec);
    }

private:
    // The PID of a folder named NAME + tag + digits (NAME.partial-PID, NAME.old-PID), if
    // @p file is one.
    static std::optional<pid_t> tagged_pid(std::string_view file, std::string_view name,
                                           std::string_view tag) {
        if (file.size() <= name.size() + tag.size() || file.substr(0, name.size()) != name ||
            file.substr(name.size(), tag.size()) != tag)
            return std::nullopt;
        const std::string_view digits = file.substr(name.size() + tag.size());
        int pid = 0;
        const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), pid);
        if (ec != std::errc() || end != digits.data() + digits.size() || pid <= 0)
            return std::nullopt;
        return static_cast<pid_t>(pid);
    }
    // Folders NAME.partial-PID and NAME.old-PID of runs that were killed (PID no longer
    // running): removed, with a warning each.
    void remove_stale(const fs::path& parent, const Logger& log) const {
        std::error_code ec;
        const std::string name = final_.filename().string();
        std::vector<fs::path> stale;
        for (const auto& e : fs::directory_iterator(parent, ec)) {
            const std::string f = e.path().filename().string();
            std::optional<pid_t> pid = tagged_pid(f, name, ".partial-");
            if (!pid) pid = tagged_pid(f, name, ".old-");
            if (pid && ::kill(*pid, 0) != 0 && errno == ESRCH && e.is_directory(ec))
                stale.push_back(e.path());
        }
        for (const fs::path& p : stale) {
            fs::remove_all(p, ec);
            log_message(log, LogLevel::Warning,
                        p.string() + ": removed, left by an interrupted run");
        }
    }
    fs::path final_, tmp_;
    bool committed_ = false;
};

struct Stats {
    double min = 0, max = 0, mean = 0;
    std::size_t finite = 0;
};

Stats stats_of(const Attribute& a) {
    Stats s;
    double sum = 0;
    bool first = true;
    for (double x : a.data) {
        if (!std::isfinite(x)) continue;
        if (first) s.min = s.max = x;
        first = false;
        s.min = std::min(s.min, x);
        s.max = std::max(s.max, x);
        sum += x;
        ++s.finite;
    }
    if (s.finite) s.mean = sum / static_cast<double>(s.finite);
    return s;
}

// Integer labels (atom serial, residue, chain) are carried through the hierarchy but are not
// signals to filter.
bool is_label(ScalarType t) {
    return t != ScalarType::Float64 && t != ScalarType::Float32;
}

std::string int_list_json(const std::vector<int>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
    return s + "]";
}

// The figures of thesis chapter 6 from one hierarchy (same camera in every panel), the
// surface coloured by each property, and the hierarchy plots. Returns the file names.
std::vector<std::string> write_figures(const AnalyzeCli& o, const Hierarchy& h, const Mesh& mesh,
                                       const std::vector<std::string>& props,
                                       const OutputFolder& dir) {
    std::vector<std::string> files;
    const int K = h.num_levels();
    RenderOptions ro;
    ro.threads = o.global.threads;
    ro.log = make_logger(o.global);
    ro.camera = fit_camera(mesh, ro.view, ro.projection);
    struct Row {
        PanelKind kind;
        const std::vector<int>* values;
        int max_value;
        const char* name;
        const char* title;
    };
    const Row rows[] = {
        {PanelKind::Levels, &o.levels, K, "levels", "Levels M^k (thesis fig. 6.1)"},
        {PanelKind::Lowpass, &o.lowpass, K, "lowpass", "Low-pass filters (thesis fig. 6.3)"},
        {PanelKind::Highpass, &o.highpass, K, "highpass", "High-pass filters (thesis fig. 6.4)"},
        {PanelKind::Details, &o.details, K - 1, "details",
         "Detail magnitudes of position (thesis fig. 6.2)"},
    };
    for (const Row& r : rows) {
        PanelSpec spec;
        spec.kind = r.kind;
        for (int v : *r.values)
            if (v >= 0 && v <= r.max_value) spec.values.push_back(v);
        if (spec.values.empty()) continue;
        RenderOptions po = ro;
        po.title = r.title;
        const std::string name = std::string("figure_") + r.name + ".png";
        write_png(dir.file(name), render_panels(h, spec, po));
        files.push_back(name);
    }
    for (const std::string& p : props) {
        if (p == "curvature_k1" || p == "curvature_k2" || p == "curvature_gaussian") continue;
        RenderOptions po = ro;
        po.color_property = p;
        po.title = p;
        const std::string name = "surface_" + p + ".png";
        write_png(dir.file(name), render(mesh, po));
        files.push_back(name);
    }
    if (K > 0) {
        for (PlotKind k : {PlotKind::Vertices, PlotKind::Energy, PlotKind::Histogram}) {
            const std::string name = "plot_" + std::string(to_string(k)) + ".svg";
            PlotOptions plo;
            plo.log = make_logger(o.global);
            write_plot(dir.file(name), h, k, plo);
            files.push_back(name);
        }
    }
    return files;
}

int run(const AnalyzeCli& o) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    auto since = [](clock::time_point a) {
        return std::chrono::duration<double>(clock::now() - a).count();
    };
    // The property options are checked before any work (some are used only later).
    PropertySelection sel;
    sel.curvature = true;
    sel.hydrophobicity = true;
    sel.electrostatics = o.electrostatics == "none" ? "" : o.electrostatics;
    sel.maps = o.maps;
    sel.charges = o.charges;
    sel.dielectric = o.dielectric;
    check_property_selection(sel);
    OutputFolder dir(o.output, o.force, make_logger(o.global));
    std::vector<std::string> written;
    std::ostringstream timing;
    auto say = [&](const std::string& line) {
        if (!o.global.quiet) out(line);
    };

    // 1. Structure and surface.
    const Structure st = read_structure_cli(o.input, o.structure, o.global);
    say(o.input + ": " + st.summary.line());
    SurfaceOptions so;
    so.probe = o.probe;
    so.spacing = o.spacing;
    so.cavities = o.cavities;
    so.threads = o.global.threads;
    so.log = make_logger(o.global);
    SurfaceReport report;
    Mesh mesh;
    {
        ProgressBar bar(o.global);
        so.progress = bar.callback();
        mesh = surface(st, so, &report);
        bar.finish();
    }
    const double t_surface = since(t0);
    char buf[512];
    std::snprintf(buf, sizeof buf, "surface: %u vertices, %u faces, area %.2f A^2, volume %.2f A^3",
                  mesh.num_vertices(), mesh.num_faces(), report.area, report.volume);
    say(buf);

    // 2. Properties.
    const auto t1 = clock::now();
    std::vector<std::string> skipped;  // outputs left out, listed in summary.json
    if ((sel.electrostatics == "coulomb" || sel.electrostatics == "bem") && !st.has_charges) {
        // A structure without charged atoms (a small neutral ligand, say) has no built-in
        // potential: the rest of the job goes on without it.
        ChargeOptions co;
        co.model = charge_model_from_name(sel.charges);
        const std::vector<double> q = assign_charges(st, co);
        if (std::all_of(q.begin(), q.end(), [](double x) { return x == 0.0; })) {
            std::fprintf(stderr,
                         "warning: %s: no atom gets a charge (%s charges; use a PQR file for "
                         "your own), so potential_%s is skipped\n",
                         o.input.c_str(), sel.charges.c_str(), sel.electrostatics.c_str());
            skipped.push_back("potential_" + sel.electrostatics);
            sel.electrostatics.clear();
        }
    }
    const std::vector<std::string> props =
        add_properties(mesh, &st, o.input, o.structure, sel, o.global);
    const double t_properties = since(t1);
    say("properties: " + std::to_string(props.size()) + " vertex properties");
    WriteMeshOptions wo;
    wo.threads = o.global.threads;
    wo.comments.push_back("molmra analyze of " + o.input + ": ses, probe " +
                          std::to_string(o.probe) + " A, radii " + radii_label(st, o.structure));
    for (std::size_t i = 0; i < st.chains.size(); ++i)
        wo.comments.push_back("molmra chain_index " + std::to_string(i) + " chain \"" +
                              st.chains[i] + "\"");
    write_mesh(dir.file("surface.ply"), mesh, wo);
    written.push_back("surface.ply");

    // 3. Decomposition.
    const auto t2 = clock::now();
    DecomposeOptions d;
    d.threads = o.global.threads;
    d.log = make_logger(o.global);
    Hierarchy h;
    {
        ProgressBar bar(o.global);
        d.progress = bar.callback();
        h = decompose(mesh, d);
        bar.finish();
    }
    write_hierarchy(dir.file("hierarchy.mra"), h);
    written.push_back("hierarchy.mra");
    const double t_decompose = since(t2);
    const int K = h.num_levels();
    std::snprintf(buf, sizeof buf, "decompose: %d detail levels, base %zu vertices", K,
                  h.base_vertices.size());
    say(buf);

    // 4. Levels, filters and detail maps (thesis figures 6.1 to 6.4).
    const auto t3 = clock::now();
    std::vector<std::string> filtered;  // position and every non-label property
    for (const AttributeInfo& a : h.attributes)
        if (!is_label(a.type)) filtered.push_back(a.name);
    const std::size_t first_level_skip = skipped.size();
    auto write_reconstruction = [&](const std::string& name, ReconstructOptions r) {
        r.threads = o.global.threads;
        r.filter_attributes = filtered;
        const Mesh m = reconstruct(h, r);
        WriteMeshOptions w = wo;
        w.comments.push_back("molmra " + name + " of hierarchy.mra");
        write_mesh(dir.file(name + ".ply"), m, w);
        written.push_back(name + ".ply");
    };
    // An output for a level beyond the hierarchy (k > last) is skipped and listed.
    auto beyond = [&](const char* name, int k, int last) {
        if (k <= last) return false;
        skipped.push_back(name + std::to_string(k));
        return true;
    };
    for (int k : o.levels) {
        if (beyond("level_", k, K)) continue;
        ReconstructOptions r;
        r.level = k;
        write_reconstruction("level_" + std::to_string(k), r);
    }
    for (int L : o.lowpass) {
        if (beyond("lowpass_", L, K)) continue;
        ReconstructOptions r;
        r.gains = lowpass_gains(K, L);
        write_reconstruction("lowpass_" + std::to_string(L), r);
    }
    for (int L : o.highpass) {
        if (beyond("highpass_", L, K)) continue;
        ReconstructOptions r;
        r.gains = highpass_gains(K, L);
        write_reconstruction("highpass_" + std::to_string(L), r);
    }
    for (int k : o.details) {
        if (beyond("details_", k, K - 1)) continue;
        ReconstructOptions r;
        r.threads = o.global.threads;
        const Mesh m = detail_map(h, k, r);
        write_mesh(dir.file("details_" + std::to_string(k) + ".ply"), m, wo);
        written.push_back("details_" + std::to_string(k) + ".ply");
    }
    for (std::size_t i = first_level_skip; i < skipped.size(); ++i)
        std::fprintf(stderr, "warning: %s skipped: the hierarchy has %d detail levels\n",
                     skipped[i].c_str(), K);
    const double t_filters = since(t3);

    // 5. Figures.
    const auto t4 = clock::now();
    if (o.figures) {
        const std::vector<std::string> figs = write_figures(o, h, mesh, props, dir);
        written.insert(written.end(), figs.begin(), figs.end());
    }
    const double t_figures = since(t4);

    // 6. Summary.
    std::ostringstream s;
    s << "{\n  \"input\": " << json_string(o.input)
      << ",\n  \"selection\": " << json_string(st.summary.line())
      << ",\n  \"atoms\": " << st.atoms.size()
      << ",\n  \"radii\": " << json_string(radii_label(st, o.structure))
      << ",\n  \"surface\": {\"type\": \"ses\", \"probe\": " << json_number(o.probe)
      << ", \"spacing\": " << json_number(report.spacing)
      << ", \"vertices\": " << mesh.num_vertices() << ", \"faces\": " << mesh.num_faces()
      << ", \"area\": " << json_number(report.area)
      << ", \"volume\": " << json_number(report.volume)
      << ", \"components\": " << report.components.size()
      << ", \"cavities_dropped\": " << report.cavities_dropped << "},\n  \"properties\": {";
    bool first = true;
    for (const Attribute& a : mesh.attributes()) {
        if (a.name == "position" || a.width != 1) continue;
        const Stats ps = stats_of(a);
        s << (first ? "" : ", ") << "\n    " << json_string(a.name)
          << ": {\"min\": " << json_number(ps.min) << ", \"max\": " << json_number(ps.max)
          << ", \"mean\": " << json_number(ps.mean)
          << ", \"label\": " << (is_label(a.type) ? "true" : "false") << "}";
        first = false;
    }
    s << "\n  },\n  \"hierarchy\": " << level_stats_json(h, "    ") << ",\n  \"filters\": {"
      << "\"levels\": " << int_list_json(o.levels) << ", \"lowpass\": " << int_list_json(o.lowpass)
      << ", \"highpass\": " << int_list_json(o.highpass)
      << ", \"details\": " << int_list_json(o.details) << ", \"filtered_attributes\": [";
    for (std::size_t i = 0; i < filtered.size(); ++i)
        s << (i ? ", " : "") << json_string(filtered[i]);
    s << "]},\n  \"skipped\": [";
    for (std::size_t i = 0; i < skipped.size(); ++i)
        s << (i ? ", " : "") << json_string(skipped[i]);
    s << "],\n  \"outputs\": [";
    for (std::size_t i = 0; i < written.size(); ++i)
        s << (i ? ", " : "") << json_string(written[i]);
    s << "],\n  \"seconds\": {\"surface\": " << json_number(t_surface)
      << ", \"properties\": " << json_number(t_properties)
      << ", \"decompose\": " << json_number(t_decompose)
      << ", \"levels_filters_details\": " << json_number(t_filters)
      << ", \"figures\": " << json_number(t_figures) << ", \"total\": " << json_number(since(t0))
      << "}\n}\n";
    {
        std::ofstream f(dir.file("summary.json"), std::ios::binary);
        f << s.str();
        if (!f) fail<IoError>(dir.final_name("summary.json"), ": cannot write");
    }
    dir.commit();
    std::snprintf(buf, sizeof buf,
                  "%s: %zu files (summary.json, surface.ply, hierarchy.mra, ...); %.1f s",
                  o.output.c_str(), written.size() + 1, since(t0));
    say(buf);
    return 0;
}

}  // namespace

std::function<int()> register_analyze(CLI::App& app) {
    auto o = std::make_shared<AnalyzeCli>();
    CLI::App* cmd = app.add_subcommand(
        "analyze",
        "The whole job: surface, properties, decomposition, levels, filters, detail maps, "
        "figures and a summary JSON, into one folder");
    cmd->add_option("IN", o->input,
                    "Input structure (.pdb, .ent, .cif, .mmcif, .pqr, optionally .gz)")
        ->required();
    cmd->add_option("-o,--output", o->output,
                    "Output folder (created; replaced if it holds an "
                    "earlier analyze output)")
        ->required();
    cmd->add_option("--probe", o->probe, "Probe radius in Angstrom")
        ->check(CLI::Range(0.0, 20.0))
        ->capture_default_str();
    cmd->add_option("--spacing", o->spacing, "Surface grid spacing in Angstrom (0: default)")
        ->check(CLI::Range(0.0, 10.0))
        ->capture_default_str();
    cmd->add_flag("--cavities", o->cavities, "Keep interior cavities");
    cmd->add_option("--electrostatics", o->electrostatics,
                    "Electrostatic potential: coulomb (built-in Coulomb sum), bem (built-in "
                    "Poisson-Boltzmann solver), apbs (pdb2pqr + APBS) or none")
        ->check(CLI::IsMember({"coulomb", "bem", "apbs", "none"}))
        ->capture_default_str();
    cmd->add_option("--charges", o->charges,
                    "Charges of the built-in potential for PDB/mmCIF input: parse (PARSE partial "
                    "charges) or formal (formal charges of ionizable groups)")
        ->check(CLI::IsMember({"parse", "formal"}))
        ->capture_default_str();
    cmd->add_option("--dielectric", o->dielectric,
                    "Dielectric of the built-in potential: auto, a constant (e.g. 30) or k r "
                    "(e.g. 12r)")
        ->capture_default_str();
    cmd->add_option("--map", o->maps,
                    "Volumetric map(s) to sample at the vertices (.dx, .ccp4, "
                    ".mrc, .map)");
    cmd->add_option("--levels", o->levels, "Levels to write (thesis fig. 6.1)")
        ->check(number_in(0, HUGE_VAL))
        ->delimiter(',')
        ->capture_default_str();
    cmd->add_option("--lowpass", o->lowpass, "Low-pass filters L (thesis fig. 6.3)")
        ->check(number_in(0, HUGE_VAL))
        ->delimiter(',')
        ->capture_default_str();
    cmd->add_option("--highpass", o->highpass, "High-pass filters L (thesis fig. 6.4)")
        ->check(number_in(0, HUGE_VAL))
        ->delimiter(',')
        ->capture_default_str();
    cmd->add_option("--details", o->details, "Detail maps of levels k (thesis fig. 6.2)")
        ->check(number_in(0, HUGE_VAL))
        ->delimiter(',')
        ->capture_default_str();
    cmd->add_flag("!--no-figures", o->figures, "Do not render the PNG figures");
    cmd->add_flag("--force", o->force, "Replace the output folder whatever it holds");
    add_structure_options(*cmd, o->structure);
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
