// Writes a generated protein-like surface for the benchmarks:
//   molmra_gen_mesh OUT.{ply,off} VERTICES [SEED]
// A geodesic sphere of frequency f (10 f^2 + 2 vertices, the f giving the vertex count
// closest to VERTICES) whose vertices are displaced radially by smooth bumps and jittered
// tangentially, so that the triangles are irregular as in real molecular surfaces.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <random>
#include <string>
#include <vector>

using namespace molmra;

namespace {

Mesh geodesic(int f) {
    // Icosahedron.
    const double t = (1.0 + std::sqrt(5.0)) / 2.0;
    const std::vector<Vec3> V = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                 {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                 {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    const std::vector<Face> F = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    Mesh m;
    // Shared vertices: corners once, edge-interior points once per icosahedron edge, face
    // interior points per face. Key points by rounded coordinates of the unnormalized point.
    std::vector<Index> corner(12);
    for (int i = 0; i < 12; ++i) corner[i] = m.add_vertex(V[i].normalized());
    std::vector<std::array<Index, 2>> edge_keys;
    std::vector<std::vector<Index>> edge_points;
    auto edge_vertex = [&](Index a, Index b,
                           int i) -> Index {  // point i of f-1 interior points from a to b
        const bool flip = a > b;
        const Index lo = flip ? b : a, hi = flip ? a : b;
        const int k = flip ? f - i : i;
        for (std::size_t e = 0; e < edge_keys.size(); ++e)
            if (edge_keys[e][0] == lo && edge_keys[e][1] == hi) return edge_points[e][k - 1];
        edge_keys.push_back({lo, hi});
        std::vector<Index> pts;
        for (int j = 1; j < f; ++j)
            pts.push_back(m.add_vertex((V[lo] + (V[hi] - V[lo]) * (double(j) / f)).normalized()));
        edge_points.push_back(pts);
        return edge_points.back()[k - 1];
    };
    for (const Face& tri : F) {
        const Vec3 A = V[tri[0]], B = V[tri[1]], C = V[tri[2]];
        // grid(i, j): point A + i/f (B - A) + j/f (C - A), i + j <= f
        std::vector<std::vector<Index>> g(f + 1);
        for (int i = 0; i <= f; ++i) {
            g[i].resize(f + 1 - i);
            for (int j = 0; j <= f - i; ++j) {
                Index id;
                if (i == 0 && j == 0)
                    id = corner[tri[0]];
                else if (i == f)
                    id = corner[tri[1]];
                else if (j == f)
                    id = corner[tri[2]];
                else if (j == 0)
                    id = edge_vertex(tri[0], tri[1], i);
                else if (i == 0)
                    id = edge_vertex(tri[0], tri[2], j);
                else if (i + j == f)
                    id = edge_vertex(tri[1], tri[2], j);
                else
                    id = m.add_vertex(
                        (A + (B - A) * (double(i) / f) + (C - A) * (double(j) / f)).normalized());
                g[i][j] = id;
            }
        }
        for (int i = 0; i < f; ++i)
            for (int j = 0; j < f - i; ++j) {
                m.add_face(g[i][j], g[i + 1][j], g[i][j + 1]);
                if (i + j + 1 < f) m.add_face(g[i + 1][j], g[i + 1][j + 1], g[i][j + 1]);
            }
    }
    return m;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: molmra_gen_mesh OUT.{ply,off} VERTICES [SEED]\n");
        return 2;
    }
    try {
        const double target = std::atof(argv[2]);
        if (!(target >= 12 && target <= 2e8)) fail<InvalidArgument>("VERTICES must be in 12..2e8");
        const int f = std::max(1, static_cast<int>(std::lround(std::sqrt((target - 2) / 10.0))));
        std::mt19937 rng(static_cast<unsigned>(argc > 3 ? std::atoi(argv[3]) : 1));
        std::uniform_real_distribution<double> u(-1.0, 1.0);
        Mesh m = geodesic(f);
        // Bumps: random centres on the sphere, Gaussian profiles; radius 20 (Angstrom-like).
        std::vector<std::pair<Vec3, double>> bumps;
        for (int b = 0; b < 40; ++b)
            bumps.push_back({Vec3(u(rng), u(rng), u(rng)).normalized(), u(rng)});
        const double h = 1.0 / f;  // edge length on the unit sphere, roughly
        for (Index v = 0; v < m.num_vertices(); ++v) {
            Vec3 p = m.position(v);
            // tangential jitter of up to 30 % of an edge
            Vec3 j(u(rng), u(rng), u(rng));
            j -= p * p.dot(j);
            p = (p + 0.3 * h * j).normalized();
            double r = 1.0;
            for (const auto& [c, a] : bumps)
                r += 0.12 * a * std::exp(-(p - c).squaredNorm() / 0.05);
            m.set_position(v, 20.0 * r * p);
        }
        write_mesh(argv[1], m);
        std::printf("%u vertices, %u faces\n", m.num_vertices(), m.num_faces());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "molmra_gen_mesh: %s\n", e.what());
        return 1;
    }
    return 0;
}
