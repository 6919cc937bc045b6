// Shared pieces of the molmra subcommands: global flags, progress bar, logging, mesh input.
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <molmra/callbacks.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh.hpp>
#include <molmra/prepare.hpp>
#include <molmra/structure.hpp>
#include <string>
#include <vector>

namespace molmra::app {

/// Parses all of @p text as a finite number (locale independent, an optional leading '+');
/// throws InvalidArgument "WHAT: 'TEXT' is not a number" otherwise.
double parse_number(std::string_view text, std::string_view what);

/// Parses all of @p text as an integer in [@p lo, @p hi]; throws InvalidArgument naming
/// @p what otherwise.
long long parse_integer(std::string_view text, std::string_view what, long long lo, long long hi);

/// A CLI11 check: the value is a finite number in [@p lo, @p hi] (an infinite bound is open).
/// Its message states the bounds as "a number >= 0", unlike CLI::NonNegativeNumber, which
/// prints the whole double range.
CLI::Validator number_in(double lo, double hi);

/// Flags every subcommand has.
struct GlobalOptions {
    bool quiet = false;
    int threads = 0;
};

/// Adds --quiet and --threads to a subcommand.
void add_global_options(CLI::App& cmd, GlobalOptions& g);

/// A progress bar on stderr, shown only when stderr is a terminal and --quiet is not set.
class ProgressBar {
public:
    explicit ProgressBar(const GlobalOptions& g);
    ~ProgressBar();
    /// The callback to hand to the library (never cancels).
    Progress callback();
    void finish();

private:
    bool enabled_;
    bool drawn_ = false;
    int last_permille_ = -1;
    std::string last_stage_;
    std::chrono::steady_clock::time_point start_;
};

/// Logger writing warnings to stderr (always, also with --quiet); other messages are dropped.
Logger make_logger(const GlobalOptions& g);

/// Reads a mesh file and prepares it (weld, repair, orient) for decomposition, logging
/// every repair as a warning.
Mesh load_prepared_mesh(const std::string& path, const GlobalOptions& g,
                        const PrepareOptions& prep);

/// True if the file starts with the .mra magic, or is gzip data named *.mra.gz.
bool is_hierarchy_file(const std::string& path);

/// Lower-case extension after removing ".gz" ("ply", "obj", ...).
std::string mesh_extension(const std::string& path);
/// True if @p path ends in ".gz" (any case).
bool has_gz_suffix(const std::string& path);

/// Clears the progress bar line on stderr (terminals only).
void clear_line();

/// Restarts the program once with glibc's malloc on transparent huge pages (the tunable
/// glibc.malloc.hugetlb=1), unless it is set already; returns if that cannot be done
/// (apps/huge_pages.cpp). Call first in main().
void use_huge_page_heap(char** argv);

/// Writes one line to stdout.
void out(const std::string& line);

/// Structure selection and radii flags (surface, properties --structure, analyze).
struct StructureCli {
    std::string radii = "protor";
    int model = 0;
    std::vector<std::string> chains;
    bool hetatm = false, hydrogens = false, waters = false;
    CLI::Option* radii_option = nullptr;  ///< set by add_structure_options()
};

/// Adds --radii, --model, --chains, --hetatm, --hydrogens and --waters to a subcommand.
void add_structure_options(CLI::App& cmd, StructureCli& s);

/// Reads a structure with the selection and radii the flags ask for (a PQR file's own radii
/// unless --radii is given); warnings go to stderr.
Structure read_structure_cli(const std::string& path, const StructureCli& s,
                             const GlobalOptions& g);

/// The read options the flags ask for (read_structure_cli() uses them).
ReadStructureOptions structure_read_options(const StructureCli& s, const GlobalOptions& g);

/// Name of the radii a structure read by read_structure_cli() got: "protor", "bondi", "pqr"
/// or "file".
std::string radii_label(const Structure& st, const StructureCli& s);

/// Fails with IoError if the folder of @p output does not exist (checked before long work).
void check_output_folder(const std::string& output);

/// Which per-vertex properties add_properties() computes (properties, analyze).
struct PropertySelection {
    bool curvature = false;
    bool hydrophobicity = false;
    std::string hydrophobicity_scale = "kd";
    std::string electrostatics;  ///< "", "coulomb", "bem" or "apbs"
    /// Both potentials are evaluated this far (Angstrom) out along the vertex normals, as
    /// PyMOL's APBS plugin and ChimeraX colour surfaces (see docs/properties.md).
    double potential_offset = 1.4;
    /// Charges of the built-in potential for structures without file charges: "parse"
    /// (PARSE partial charges) or "formal" (ionizable groups only).
    std::string charges = "parse";
    /// Dielectric of the built-in potential: "auto" (a constant 30 when the potential is
    /// evaluated off the surface, eps = 12 r on it: the settings that agree best with APBS,
    /// docs/properties.md), a number (constant eps_r) or a number followed by r (eps = k r).
    std::string dielectric = "auto";
    std::vector<std::string> maps;    ///< volumetric maps to sample (attribute map_<stem>)
    std::vector<std::string> tables;  ///< CSV tables FILE or FILE:NAME
};

/// Checks every option of @p sel that is parsed later (dielectric, charges, hydrophobicity
/// scale), whether or not it is used, so that a bad value fails before any long work.
/// Throws InvalidArgument.
void check_property_selection(const PropertySelection& sel);

/// Adds the selected properties to @p mesh and returns the names of the attributes added.
/// @p structure (read from @p structure_path with the flags @p sc) is needed for
/// hydrophobicity and electrostatics; without it they are an InvalidArgument.
std::vector<std::string> add_properties(Mesh& mesh, const Structure* structure,
                                        const std::string& structure_path, const StructureCli& sc,
                                        const PropertySelection& sel, const GlobalOptions& g);

/// Per-level statistics of a hierarchy as a JSON array (one object per level: vertices,
/// removed, fallback rows, detail energy per attribute): one line if @p indent is empty, else
/// one object per line indented by it.
std::string level_stats_json(const Hierarchy& h, const std::string& indent);

/// Signature of a subcommand's registration: adds the subcommand to @p app and returns
/// the function that runs it after parsing.
using Register = std::function<std::function<int()>(CLI::App& app)>;

std::function<int()> register_info(CLI::App& app);
std::function<int()> register_decompose(CLI::App& app);
std::function<int()> register_reconstruct(CLI::App& app);
std::function<int()> register_details(CLI::App& app);
std::function<int()> register_surface(CLI::App& app);
std::function<int()> register_properties(CLI::App& app);
std::function<int()> register_analyze(CLI::App& app);
std::function<int()> register_render(CLI::App& app);
std::function<int()> register_plot(CLI::App& app);
std::function<int()> register_view(CLI::App& app);

}  // namespace molmra::app
