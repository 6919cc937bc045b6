// openmesh_decimate: the peer program of the decomposition benchmark.
//
//   openmesh_decimate IN.{ply,off,obj,stl} --target N
//
// Reads a triangle mesh with OpenMesh::IO::read_mesh into a TriMesh_ArrayKernelT<>, then decimates
// it with OpenMesh's DecimaterT and ModQuadricT as the priority module (default settings: no error
// bound, i.e. unset_max_err(), no other modules) down to N vertices, and prints one line of JSON:
//
//   {"input_vertices":..,"output_vertices":..,"read_seconds":..,"decimate_seconds":..,"total_seconds":..}
//
// decimate_seconds covers decimater.initialize() (which initialises the quadric module),
// decimate_to() and garbage_collection(); total_seconds covers reading and decimation.
// Times are measured with std::chrono::steady_clock.

#include <OpenMesh/Core/IO/MeshIO.hh>  // must precede the mesh kernel headers
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <charconv>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <string>
#include <string_view>

namespace {

using Mesh = OpenMesh::TriMesh_ArrayKernelT<>;
using Decimater = OpenMesh::Decimater::DecimaterT<Mesh>;
using ModQuadric = OpenMesh::Decimater::ModQuadricT<Mesh>::Handle;
using Clock = std::chrono::steady_clock;

double seconds(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
}

int usage(const char* argv0) {
    std::fprintf(stderr, "usage: %s IN.{ply,off,obj,stl} --target N\n", argv0);
    return 2;
}

bool parse_count(std::string_view s, std::size_t& out) {
    const char* first = s.data();
    const char* last = s.data() + s.size();
    auto [ptr, ec] = std::from_chars(first, last, out);
    return ec == std::errc() && ptr == last && !s.empty();
}

}  // namespace

int main(int argc, char** argv) {
    std::string input;
    std::size_t target = 0;
    bool have_target = false;
    for (int i = 1; i < argc; ++i) {
        const std::string_view arg(argv[i]);
        if (arg == "--target" && i + 1 < argc) {
            have_target = parse_count(argv[++i], target);
            if (!have_target) return usage(argv[0]);
        } else if (arg.substr(0, 9) == "--target=") {
            have_target = parse_count(arg.substr(9), target);
            if (!have_target) return usage(argv[0]);
        } else if (arg == "-h" || arg == "--help") {
            usage(argv[0]);
            return 0;
        } else if (arg.substr(0, 1) != "-" && input.empty()) {
            input = std::string(arg);
        } else {
            return usage(argv[0]);
        }
    }
    if (input.empty() || !have_target) return usage(argv[0]);

    Mesh mesh;
    const auto t0 = Clock::now();
    OpenMesh::IO::Options opt;
    if (!OpenMesh::IO::read_mesh(mesh, input, opt)) {
        std::fprintf(stderr, "openmesh_decimate: cannot read mesh '%s'\n", input.c_str());
        return 1;
    }
    const auto t1 = Clock::now();
    const std::size_t input_vertices = mesh.n_vertices();

    const auto t2 = Clock::now();
    {
        Decimater decimater(mesh);  // requests vertex/edge/face status
        ModQuadric quadric;
        decimater.add(quadric);
        decimater.module(quadric).unset_max_err();  // the default: priority module, no error bound
        if (!decimater.initialize()) {
            std::fprintf(stderr, "openmesh_decimate: decimater initialisation failed\n");
            return 1;
        }
        decimater.decimate_to(target);
        mesh.garbage_collection();
    }
    const auto t3 = Clock::now();

    std::printf(
        "{\"input_vertices\":%zu,\"output_vertices\":%zu,\"read_seconds\":%.6f,"
        "\"decimate_seconds\":%.6f,\"total_seconds\":%.6f}\n",
        input_vertices, static_cast<std::size_t>(mesh.n_vertices()), seconds(t0, t1),
        seconds(t2, t3), seconds(t0, t3));
    return 0;
}
