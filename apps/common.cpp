#include "common.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>

namespace molmra::app {

namespace {
// @p text without one leading '+' (unless a sign follows it).
std::string_view strip_plus(std::string_view text) {
    if (text.size() >= 2 && text[0] == '+' && text[1] != '+' && text[1] != '-')
        text.remove_prefix(1);
    return text;
}
}  // namespace

double parse_number(std::string_view text, std::string_view what) {
    const std::string_view t = strip_plus(text);
    double v = 0.0;
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (t.empty() || ec != std::errc() || end != t.data() + t.size() || !std::isfinite(v))
        fail<InvalidArgument>(what, ": '", text, "' is not a number");
    return v;
}

long long parse_integer(std::string_view text, std::string_view what, long long lo, long long hi) {
    const std::string_view t = strip_plus(text);
    long long v = 0;
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (t.empty() || ec != std::errc() || end != t.data() + t.size())
        fail<InvalidArgument>(what, ": '", text, "' is not an integer");
    if (v < lo || v > hi) fail<InvalidArgument>(what, ": ", v, " is outside [", lo, ", ", hi, "]");
    return v;
}

CLI::Validator number_in(double lo, double hi) {
    std::string want = "a number";
    char buf[64];
    if (std::isfinite(lo) && std::isfinite(hi))
        std::snprintf(buf, sizeof buf, " in [%g, %g]", lo, hi);
    else if (std::isfinite(lo))
        std::snprintf(buf, sizeof buf, " >= %g", lo);
    else if (std::isfinite(hi))
        std::snprintf(buf, sizeof buf, " <= %g", hi);
    else
        buf[0] = '\0';
    want += buf;
    return CLI::Validator(
        [lo, hi, want](std::string& text) -> std::string {
            try {
                const double v = parse_number(text, "");
                if (v >= lo && v <= hi) return {};
            } catch (const InvalidArgument&) {  // not a finite number
            }
            return "'" + text + "' is not " + want;
        },
        want);
}

void add_global_options(CLI::App& cmd, GlobalOptions& g) {
    cmd.add_flag("-q,--quiet", g.quiet, "No progress bar and no informational messages");
    cmd.add_option("-j,--threads", g.threads, "Threads (0: all cores)")->check(number_in(0, 4096));
}

ProgressBar::ProgressBar(const GlobalOptions& g)
    : enabled_(!g.quiet && isatty(STDERR_FILENO)), start_(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() {
    finish();
}

Progress ProgressBar::callback() {
    return [this](double fraction, std::string_view stage) {
        if (!enabled_) return true;
        fraction = std::clamp(fraction, 0.0, 1.0);
        const int permille = static_cast<int>(fraction * 1000.0);
        if (permille == last_permille_ && stage == last_stage_) return true;
        last_permille_ = permille;
        last_stage_ = std::string(stage);
        constexpr int width = 40;
        const int filled = static_cast<int>(fraction * width);
        const double secs =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        std::string bar(static_cast<std::size_t>(filled), '#');
        bar.resize(width, '-');
        std::fprintf(stderr, "\r%-12s [%s] %5.1f%% %6.1fs", last_stage_.c_str(), bar.c_str(),
                     fraction * 100.0, secs);
        std::fflush(stderr);
        drawn_ = true;
        return true;
    };
}

void ProgressBar::finish() {
    if (drawn_) {
        std::fprintf(stderr, "\r\033[K");
        std::fflush(stderr);
        drawn_ = false;
    }
}

Logger make_logger(const GlobalOptions&) {
    // Warnings always reach stderr (every repair of an input is reported); informational and
    // debug messages are not shown by the tool.
    return [](LogLevel level, std::string_view msg) {
        if (level != LogLevel::Warning) return;
        clear_line();
        std::fprintf(stderr, "warning: %.*s\n", static_cast<int>(msg.size()), msg.data());
    };
}

Mesh load_prepared_mesh(const std::string& path, const GlobalOptions& g,
                        const PrepareOptions& prep) {
    ReadMeshOptions ro;
    ro.log = make_logger(g);
    Mesh m = read_mesh(path, ro);
    PrepareOptions po = prep;
    po.source = path;
    po.log = make_logger(g);
    prepare(m, po);
    return m;
}

bool is_hierarchy_file(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    char magic[8] = {};
    f.read(magic, 8);
    static const char expected[8] = {'\x89', 'M', 'R', 'A', '\r', '\n', '\x1a', '\n'};
    if (f.gcount() == 8 && std::equal(magic, magic + 8, expected)) return true;
    // A gzip-compressed hierarchy (decompose -o NAME.mra.gz) is known by its name.
    return f.gcount() >= 2 && magic[0] == '\x1f' && magic[1] == '\x8b' &&
           mesh_extension(path) == "mra";
}

std::string mesh_extension(const std::string& path) {
    std::string p = path;
    std::transform(p.begin(), p.end(), p.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (has_gz_suffix(p)) p.resize(p.size() - 3);
    const auto dot = p.find_last_of('.');
    const auto slash = p.find_last_of('/');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
    return p.substr(dot + 1);
}

bool has_gz_suffix(const std::string& path) {
    return path.size() > 3 && path[path.size() - 3] == '.' &&
           std::tolower(static_cast<unsigned char>(path[path.size() - 2])) == 'g' &&
           std::tolower(static_cast<unsigned char>(path[path.size() - 1])) == 'z';
}

void clear_line() {
    if (isatty(STDERR_FILENO)) std::fprintf(stderr, "\r\033[K");
}

void out(const std::string& line) {
    std::cout << line << '\n';
}

void add_structure_options(CLI::App& cmd, StructureCli& s) {
    s.radii_option =
        cmd.add_option("--radii", s.radii,
                       "Radii: protor (FreeSASA's default), bondi (PyMOL's) or a table FILE "
                       "(lines `RES ATOM R` or `ELEMENT R`); PQR input uses its own radii unless "
                       "given")
            ->capture_default_str();
    cmd.add_option("--model", s.model, "Model number (default: the first model)")
        ->check(number_in(0, HUGE_VAL));
    cmd.add_option("--chains", s.chains, "Chains to keep, e.g. A,B (default: all)")->delimiter(',');
    cmd.add_flag("--hetatm", s.hetatm, "Keep HETATM records (ligands, ions)");
    cmd.add_flag("--hydrogens", s.hydrogens, "Keep hydrogen atoms");
    cmd.add_flag("--waters", s.waters, "Keep water molecules");
}

ReadStructureOptions structure_read_options(const StructureCli& s, const GlobalOptions& g) {
    ReadStructureOptions ro;
    ro.model = s.model;
    ro.chains = s.chains;
    ro.hetatm = s.hetatm;
    ro.hydrogens = s.hydrogens;
    ro.waters = s.waters;
    std::string lower = s.radii;
    for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (lower == "protor") {
        ro.radii = RadiiSet::ProtOr;
    } else if (lower == "bondi") {
        ro.radii = RadiiSet::Bondi;
    } else {
        ro.radii = RadiiSet::File;
        ro.radii_file = s.radii;
    }
    ro.pqr_radii = !(s.radii_option && s.radii_option->count() > 0);
    ro.log = make_logger(g);
    return ro;
}

Structure read_structure_cli(const std::string& path, const StructureCli& s,
                             const GlobalOptions& g) {
    return read_structure(path, structure_read_options(s, g));
}

std::string radii_label(const Structure& st, const StructureCli& s) {
    const ReadStructureOptions ro = structure_read_options(s, GlobalOptions{});
    if (st.has_charges && ro.pqr_radii) return "pqr";
    switch (ro.radii) {
        case RadiiSet::ProtOr:
            return "protor";
        case RadiiSet::Bondi:
            return "bondi";
        case RadiiSet::File:
            return "file";
    }
    return "?";
}

void check_output_folder(const std::string& output) {
    const std::filesystem::path parent = std::filesystem::path(output).parent_path();
    std::error_code ec;
    if (!parent.empty() && !std::filesystem::is_directory(parent, ec))
        fail<IoError>(output, ": cannot write: folder ", parent.string(), " does not exist");
}

}  // namespace molmra::app
