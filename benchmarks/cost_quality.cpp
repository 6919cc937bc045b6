// Which collapse cost gives coarse levels closest to the input?
//   molmra_cost_quality MESH [MESH ...]
// For each cost, every level M^k is compared with M^0: the mean and the maximum
// (Hausdorff) distance, sampled at the vertices of M^0 (to M^k) and at the face centroids of
// M^k (to M^0), relative to the bounding-box diagonal; values are interpolated in log(V) to
// equal vertex counts V0/2, V0/4, ... so that the costs are compared at the same size.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <molmra/decompose.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/prepare.hpp>
#include <molmra/reconstruct.hpp>
#include <string>
#include <vector>

using namespace molmra;

namespace {

double point_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    // Ericson, Real-Time Collision Detection, closest point on triangle.
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return ap.norm();
    const Vec3 bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return bp.norm();
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + ab * (d1 / (d1 - d3)))).norm();
    const Vec3 cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return cp.norm();
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + ac * (d2 / (d2 - d6)))).norm();
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).norm();
    const double denom = 1.0 / (va + vb + vc);
    return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

// Distances from points to a mesh (brute force over faces; the inputs are small).
std::vector<double> distances(const std::vector<Vec3>& pts, const Mesh& m) {
    std::vector<double> d(pts.size());
    const long long n = static_cast<long long>(pts.size());
#pragma omp parallel for schedule(dynamic, 64)
    for (long long i = 0; i < n; ++i) {
        double best = INFINITY;
        for (const Face& f : m.faces())
            best = std::min(
                best, point_triangle(pts[i], m.position(f[0]), m.position(f[1]), m.position(f[2])));
        d[i] = best;
    }
    return d;
}

struct Sample {
    double vertices, mean, hausdorff;
};

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: molmra_cost_quality MESH [MESH ...]\n");
        return 2;
    }
    try {
        for (int a = 1; a < argc; ++a) {
            Mesh m0 = read_mesh(argv[a]);
            prepare(m0);
            const double diag = m0.bbox_diagonal();
            std::vector<Vec3> verts0(m0.num_vertices());
            for (Index v = 0; v < m0.num_vertices(); ++v) verts0[v] = m0.position(v);
            std::printf("%s: %u vertices\n", argv[a], m0.num_vertices());
            std::printf("%-9s %9s %12s %12s\n", "cost", "vertices", "mean/diag", "hausdorff/diag");
            for (CollapseCost c :
                 {CollapseCost::Edge, CollapseCost::Quadric, CollapseCost::Dihedral}) {
                DecomposeOptions o;
                o.cost = c;
                const Hierarchy h = decompose(m0, o);
                std::vector<Sample> samples;
                for (int k = 1; k <= h.num_levels(); ++k) {
                    ReconstructOptions r;
                    r.level = k;
                    const Mesh mk = reconstruct(h, r);
                    if (mk.num_vertices() < m0.num_vertices() / 40) break;
                    const std::vector<double> d0 = distances(verts0, mk);
                    std::vector<Vec3> centroids;
                    for (const Face& f : mk.faces())
                        centroids.push_back(
                            (mk.position(f[0]) + mk.position(f[1]) + mk.position(f[2])) / 3.0);
                    const std::vector<double> d1 = distances(centroids, m0);
                    double sum = 0, mx = 0;
                    for (double x : d0) sum += x, mx = std::max(mx, x);
                    for (double x : d1) sum += x, mx = std::max(mx, x);
                    samples.push_back({static_cast<double>(mk.num_vertices()),
                                       sum / static_cast<double>(d0.size() + d1.size()) / diag,
                                       mx / diag});
                }
                for (int t = 1; t <= 5; ++t) {
                    const double target = m0.num_vertices() / std::pow(2.0, t);
                    for (std::size_t i = 1; i < samples.size(); ++i) {
                        if (samples[i].vertices <= target && samples[i - 1].vertices >= target) {
                            const double u =
                                std::log(samples[i - 1].vertices / target) /
                                std::log(samples[i - 1].vertices / samples[i].vertices);
                            const double mean =
                                samples[i - 1].mean + u * (samples[i].mean - samples[i - 1].mean);
                            const double haus =
                                samples[i - 1].hausdorff +
                                u * (samples[i].hausdorff - samples[i - 1].hausdorff);
                            std::printf("%-9s %9.0f %12.3e %12.3e\n",
                                        std::string(to_string(c)).c_str(), target, mean, haus);
                            break;
                        }
                    }
                }
            }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "molmra_cost_quality: %s\n", e.what());
        return 1;
    }
    return 0;
}
