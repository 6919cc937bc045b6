// Shared pieces of the molmra subcommands: global flags, progress bar, logging, mesh input.
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <molmra/callbacks.hpp>
#include <molmra/mesh.hpp>
#include <molmra/prepare.hpp>
#include <string>
#include <vector>

namespace molmra::app {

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

/// True if the file starts with the .mra magic.
bool is_hierarchy_file(const std::string& path);

/// Lower-case extension after removing ".gz" ("ply", "obj", ...).
std::string mesh_extension(const std::string& path);

/// Clears the progress bar line on stderr (terminals only).
void clear_line();

/// Writes one line to stdout.
void out(const std::string& line);

/// Signature of a subcommand's registration: adds the subcommand to @p app and returns
/// the function that runs it after parsing.
using Register = std::function<std::function<int()>(CLI::App& app)>;

std::function<int()> register_info(CLI::App& app);
std::function<int()> register_decompose(CLI::App& app);
std::function<int()> register_reconstruct(CLI::App& app);
std::function<int()> register_details(CLI::App& app);
std::function<int()> register_surface(CLI::App& app);
std::function<int()> register_properties(CLI::App& app);

}  // namespace molmra::app
