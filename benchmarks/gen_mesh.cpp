// Writes a generated protein-like blob mesh for the benchmarks:
//   molmra_gen_mesh OUT.{ply,off} SUBDIVISIONS [SEED]
// Subdivisions 8 gives 655,362 vertices, 9 gives 2,621,442; see shapes.hpp.
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/shapes.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: molmra_gen_mesh OUT.{ply,off} SUBDIVISIONS [SEED]\n");
        return 2;
    }
    try {
        const int s = std::atoi(argv[2]);
        const auto seed = static_cast<std::uint32_t>(argc > 3 ? std::atoi(argv[3]) : 1);
        if (s < 0 || s > 10) molmra::fail<molmra::InvalidArgument>("subdivisions must be in 0..10");
        const molmra::Mesh m = molmra::make_blob(s, seed);
        molmra::write_mesh(argv[1], m);
        std::printf("%u vertices, %u faces\n", m.num_vertices(), m.num_faces());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "molmra_gen_mesh: %s\n", e.what());
        return 1;
    }
    return 0;
}
