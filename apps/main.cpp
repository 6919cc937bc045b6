// molmra: multiresolution analysis of macromolecular surfaces (command-line tool).
#include <malloc.h>

#include <csignal>
#include <cstdio>
#include <exception>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <string>
#include <string_view>

#include "common.hpp"

namespace {

struct Subcommand {
    const char* name;
    molmra::app::Register add;
};

// The table of subcommands, in pipeline order.
const Subcommand kSubcommands[] = {
    {"surface", molmra::app::register_surface},
    {"properties", molmra::app::register_properties},
    {"info", molmra::app::register_info},
    {"decompose", molmra::app::register_decompose},
    {"reconstruct", molmra::app::register_reconstruct},
    {"details", molmra::app::register_details},
    {"analyze", molmra::app::register_analyze},
    {"render", molmra::app::register_render},
    {"plot", molmra::app::register_plot},
    {"view", molmra::app::register_view},
};

// SIGINT, SIGTERM, SIGHUP: the temporary files of unfinished outputs go, then the default
// action of the signal (the exit status tells the caller what happened).
extern "C" void on_fatal_signal(int sig) {
    molmra::remove_unfinished_files();
    std::signal(sig, SIG_DFL);
    std::raise(sig);
}

}  // namespace

int main(int argc, char** argv) {
    molmra::app::use_huge_page_heap(argv);
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) std::signal(sig, on_fatal_signal);
    // Large blocks from the heap rather than fresh mappings: memory freed by one stage is
    // reused by the next without new page faults, which cost microseconds per 4 KiB page on
    // virtual machines. (The library's largest arrays are Buffers, mapped with huge pages.)
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    CLI::App app{"molmra: multiresolution (wavelet) analysis of macromolecular surfaces"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "molmra 0.1.0");
    std::vector<std::pair<CLI::App*, std::function<int()>>> runners;
    for (const Subcommand& s : kSubcommands) {
        auto run = s.add(app);
        runners.emplace_back(app.get_subcommand(s.name), std::move(run));
    }
    // "--name=" with nothing after the '=': CLI11 would take the next argument as the value.
    for (int i = 1; i < argc; ++i) {
        const std::string_view a = argv[i];
        if (a == "--") break;
        if (a.size() > 3 && a.substr(0, 2) == "--" && a.back() == '=') {
            const std::string name(a.substr(0, a.size() - 1));
            std::fprintf(stderr,
                         "molmra: error: option %s has an empty value (write %s=VALUE or %s "
                         "VALUE; an empty text as %s \"\")\n",
                         name.c_str(), name.c_str(), name.c_str(), name.c_str());
            return 1;
        }
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return 1;
    }
    try {
        for (auto& [cmd, run] : runners)
            if (cmd->parsed()) return run();
    } catch (const molmra::Error& e) {
        molmra::app::clear_line();
        std::fprintf(stderr, "molmra: error: %s\n", e.what());
        return 1;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "molmra: error: out of memory\n");
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "molmra: error: %s\n", e.what());
        return 1;
    }
    return 1;
}
