// Times molmra::surface on one structure and prints one JSON line:
//   molmra_bench_surface FILE [TYPE=ses] [SPACING=0] [THREADS=0] [RADII=file|occupancy] [cavities]
// RADII "occupancy" reads ATOM/HETATM records directly and takes each atom's radius from the
// occupancy column (FreeSASA's `--format=pdb` output, so that both programs see the same atoms
// and radii); "file" (default) uses molmra::read_structure with ProtOr radii. "cavities" keeps
// the interior cavity walls (FreeSASA counts their area).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <molmra/error.hpp>
#include <molmra/structure.hpp>
#include <molmra/surface.hpp>
#include <string>

using namespace molmra;

namespace {

Structure occupancy_radii(const std::string& path) {
    Structure s;
    s.source = path;
    s.chains = {"A"};
    std::ifstream in(path);
    if (!in) fail<IoError>(path, ": cannot open");
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
        if (line.rfind("ATOM", 0) != 0 && line.rfind("HETATM", 0) != 0) continue;
        if (line.size() < 60) continue;
        Atom a;
        a.serial = ++n;
        a.position = Vec3(std::stod(line.substr(30, 8)), std::stod(line.substr(38, 8)),
                          std::stod(line.substr(46, 8)));
        a.radius = std::stod(line.substr(54, 6));
        s.atoms.push_back(a);
    }
    return s;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr,
                     "usage: %s FILE [ses|sas|vdw|gaussian] [SPACING] [THREADS] [file|occupancy]\n",
                     argv[0]);
        return 2;
    }
    try {
        const std::string path = argv[1];
        const std::string type = argc > 2 ? argv[2] : "ses";
        SurfaceOptions o;
        o.type = type == "sas"        ? SurfaceType::SAS
                 : type == "vdw"      ? SurfaceType::VdW
                 : type == "gaussian" ? SurfaceType::Gaussian
                                      : SurfaceType::SES;
        o.spacing = argc > 3 ? std::atof(argv[3]) : 0.0;
        o.threads = argc > 4 ? std::atoi(argv[4]) : 0;
        const bool occ = argc > 5 && std::string(argv[5]) == "occupancy";
        o.cavities = argc > 6 && std::string(argv[6]) == "cavities";
        const auto t0 = std::chrono::steady_clock::now();
        const Structure s = occ ? occupancy_radii(path) : read_structure(path);
        const auto t1 = std::chrono::steady_clock::now();
        SurfaceReport r;
        const Mesh m = surface(s, o, &r);
        const auto t2 = std::chrono::steady_clock::now();
        std::size_t faces = 0;
        for (std::size_t c : r.min_angle_histogram) faces += c;
        validate(m, ValidateOptions{true, true, true});
        std::printf(
            "{\"file\":\"%s\",\"type\":\"%s\",\"atoms\":%zu,\"spacing\":%.3f,\"threads\":%d,"
            "\"vertices\":%u,\"faces\":%u,\"components\":%zu,\"area\":%.3f,\"volume\":%.3f,"
            "\"min_angle_lt10\":%.5f,\"max_surface_error\":%.3g,\"read_seconds\":%.3f,"
            "\"surface_seconds\":%.3f,\"valid\":true}\n",
            path.c_str(), type.c_str(), s.atoms.size(), r.spacing, o.threads, m.num_vertices(),
            m.num_faces(), r.components.size(), r.area, r.volume,
            faces ? static_cast<double>(r.min_angle_histogram[0]) / static_cast<double>(faces)
                  : 0.0,
            r.max_surface_error, std::chrono::duration<double>(t1 - t0).count(),
            std::chrono::duration<double>(t2 - t1).count());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
    return 0;
}
