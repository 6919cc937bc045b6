// molmra reconstruct IN.mra -o OUT: exact or filtered reconstruction of any level.
#include <cstdio>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/hierarchy.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/reconstruct.hpp>
#include <sstream>

#include "common.hpp"

namespace molmra::app {

namespace {

struct ReconstructCli {
    std::string input, output;
    int level = 0;
    int lowpass = -1, highpass = -1;
    std::string band, gains, denoise, attributes;
    bool ascii = false;
    GlobalOptions global;
};

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> parts;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, sep)) parts.push_back(item);
    return parts;
}

int parse_level(const std::string& s, const char* what) {
    return static_cast<int>(parse_integer(s, what, 0, 1 << 20));
}

// Fills the filter part of ReconstructOptions from the CLI flags.
void apply_filters(const Hierarchy& h, const std::string& band, int lowpass, int highpass,
                   const std::string& gains, const std::string& denoise,
                   const std::string& attributes, ReconstructOptions& r) {
    const int K = h.num_levels();
    const int nfilters = (lowpass >= 0) + (highpass >= 0) + !band.empty() + !gains.empty();
    if (nfilters > 1)
        fail<InvalidArgument>("choose one of --lowpass, --highpass, --band and --gains");
    if (lowpass >= 0) r.gains = lowpass_gains(K, lowpass);
    if (highpass >= 0) r.gains = highpass_gains(K, highpass);
    if (!band.empty()) {
        const auto parts = split(band, ':');
        if (parts.size() != 2) fail<InvalidArgument>("--band: expected A:B, got '", band, "'");
        r.gains = band_gains(K, parse_level(parts[0], "--band"), parse_level(parts[1], "--band"));
    }
    if (!gains.empty()) {
        for (const auto& g : split(gains, ',')) r.gains.push_back(parse_number(g, "--gains"));
        if (static_cast<int>(r.gains.size()) > K)
            fail<InvalidArgument>("--gains: ", r.gains.size(),
                                  " gains given but the hierarchy has ", K, " detail levels");
    }
    if (!denoise.empty()) {
        Denoise d;
        if (denoise != "auto") {
            d.threshold = parse_number(denoise, "--denoise");
            if (d.threshold < 0)
                fail<InvalidArgument>("--denoise: the threshold must be >= 0 or 'auto'");
        }
        r.denoise = d;
    }
    if (!attributes.empty()) r.filter_attributes = split(attributes, ',');
    for (const auto& a : r.filter_attributes)
        (void)h.component_offset(a);  // throws for unknown names
}

int run(const ReconstructCli& o) {
    const Hierarchy h = read_hierarchy(o.input);
    ReconstructOptions r;
    r.level = o.level;
    if (o.level < 0 || o.level > h.num_levels())
        fail<InvalidArgument>("--level ", o.level, " is outside 0..", h.num_levels(), " (", o.input,
                              " has ", h.num_levels(), " detail levels)");
    apply_filters(h, o.band, o.lowpass, o.highpass, o.gains, o.denoise, o.attributes, r);
    r.threads = o.global.threads;
    ProgressBar bar(o.global);
    r.progress = bar.callback();
    const Mesh m = reconstruct(h, r);
    bar.finish();
    WriteMeshOptions w;
    w.threads = o.global.threads;
    if (o.ascii) w.ply_encoding = PlyEncoding::Ascii;
    w.comments.push_back("molmra reconstruct level " + std::to_string(o.level) + " of " + o.input);
    write_mesh(o.output, m, w);
    if (!o.global.quiet) {
        char buf[256];
        std::snprintf(buf, sizeof buf, "%s: level %d, %u vertices, %u faces", o.output.c_str(),
                      o.level, m.num_vertices(), m.num_faces());
        out(buf);
    }
    return 0;
}

}  // namespace

std::function<int()> register_reconstruct(CLI::App& app) {
    auto o = std::make_shared<ReconstructCli>();
    CLI::App* cmd = app.add_subcommand("reconstruct",
                                       "Reconstruct a level of a hierarchy, exactly or filtered");
    cmd->add_option("IN", o->input, "Hierarchy (.mra)")->required();
    cmd->add_option("-o,--output", o->output, "Output mesh (.ply, .obj, .off)")->required();
    cmd->add_option("--level", o->level, "Output level (0: finest, the input)")
        ->capture_default_str();
    cmd->add_option("--lowpass", o->lowpass, "Zero detail levels k < L");
    cmd->add_option("--highpass", o->highpass, "Zero detail levels k > L");
    cmd->add_option("--band", o->band, "Keep only detail levels A..B (A:B)");
    cmd->add_option("--gains", o->gains,
                    "Gain per detail level g0,g1,... (missing levels: 1; > 1 enhances)");
    cmd->add_option("--denoise", o->denoise, "Soft-threshold details: 'auto' or a threshold");
    cmd->add_option("--attributes", o->attributes,
                    "Attributes the filters apply to (default: position)");
    cmd->add_flag("--ascii", o->ascii, "Write ASCII PLY");
    add_global_options(*cmd, o->global);
    return [o]() { return run(*o); };
}

}  // namespace molmra::app
