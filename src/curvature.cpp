#include <algorithm>
#include <cmath>
#include <cstdint>
#include <molmra/curvature.hpp>
#include <molmra/error.hpp>
#include <molmra/halfedge.hpp>

namespace molmra {

namespace {

constexpr double kPi = 3.14159265358979323846;

// k1, k2, shape index and curvedness from H and K.
void principal(double H, double K, double& k1, double& k2, double& si, double& c) {
    const double d = std::sqrt(std::max(H * H - K, 0.0));
    k1 = H + d;
    k2 = H - d;
    si = k1 == 0.0 && k2 == 0.0 ? 0.0 : (2.0 / kPi) * std::atan2(k1 + k2, k1 - k2);
    c = std::sqrt(0.5 * (k1 * k1 + k2 * k2));
}

}  // namespace

Curvature curvature(const Mesh& mesh, const CurvatureOptions& options) {
    validate(mesh);
    const Index n = mesh.num_vertices();
    const Connectivity C(n, mesh.faces());
    Curvature out;
    out.area.assign(n, 0.0);
    std::vector<Vec3> hn(n, Vec3::Zero()), normal(n, Vec3::Zero());
    std::vector<double> angles(n, 0.0);
    for (const Face& f : mesh.faces()) {
        const Vec3 p[3] = {mesh.position(f[0]), mesh.position(f[1]), mesh.position(f[2])};
        const Vec3 nf = (p[1] - p[0]).cross(p[2] - p[0]);
        const double dbl = nf.norm();  // twice the area; > 0 (validate: no degenerate faces)
        double cot[3], ang[3];
        for (int i = 0; i < 3; ++i) {
            const Vec3 u = p[(i + 1) % 3] - p[i], w = p[(i + 2) % 3] - p[i];
            cot[i] = u.dot(w) / dbl;
            ang[i] = std::atan2(dbl, u.dot(w));
        }
        const bool obtuse = ang[0] > kPi / 2 || ang[1] > kPi / 2 || ang[2] > kPi / 2;
        for (int i = 0; i < 3; ++i) {
            const int j = (i + 1) % 3, k = (i + 2) % 3;
            const Index vi = f[i];
            // Edge (i, j) is opposite corner k, edge (i, k) opposite corner j.
            hn[vi] += cot[k] * (p[i] - p[j]) + cot[j] * (p[i] - p[k]);
            normal[vi] += nf;
            angles[vi] += ang[i];
            if (!obtuse) {
                out.area[vi] +=
                    ((p[i] - p[k]).squaredNorm() * cot[j] + (p[i] - p[j]).squaredNorm() * cot[k]) /
                    8.0;
            } else {
                out.area[vi] += ang[i] > kPi / 2 ? dbl / 4.0 : dbl / 8.0;
            }
        }
    }
    if (!(options.min_area_fraction >= 0.0 && options.min_area_fraction <= 1.0))
        fail<InvalidArgument>("curvature: min_area_fraction ", options.min_area_fraction,
                              " is outside [0, 1]");
    std::vector<double> deficit(n);
    for (Index v = 0; v < n; ++v) deficit[v] = (C.is_border(v) ? kPi : 2.0 * kPi) - angles[v];
    double floor = 0.0;
    if (options.min_area_fraction > 0.0 && n > 0) {
        std::vector<double> a = out.area;
        std::nth_element(a.begin(), a.begin() + n / 2, a.end());
        floor = options.min_area_fraction * a[n / 2];
    }
    out.mean.assign(n, 0.0);
    out.gaussian.assign(n, 0.0);
    std::vector<Index> patch, nb;
    std::vector<std::uint8_t> in_patch(n, 0);
    for (Index v = 0; v < n; ++v) {
        double A = out.area[v], D = deficit[v];
        Vec3 Hn = hn[v], N = normal[v];
        if (A < floor) {
            // Grow the patch ring by ring until it has the floor's area (at most 3 rings).
            patch.assign(1, v);
            in_patch[v] = 1;
            std::size_t begin = 0;
            for (int r = 0; r < 3 && A < floor; ++r) {
                const std::size_t end = patch.size();
                for (std::size_t i = begin; i < end; ++i) {
                    C.ring(patch[i], nb);
                    for (const Index u : nb) {
                        if (in_patch[u]) continue;
                        in_patch[u] = 1;
                        patch.push_back(u);
                        A += out.area[u];
                        D += deficit[u];
                        Hn += hn[u];
                        N += normal[u];
                    }
                }
                begin = end;
            }
            for (const Index u : patch) in_patch[u] = 0;
        }
        const Vec3 K = Hn / (2.0 * A);  // mean-curvature normal, 2 H n
        const double H = 0.5 * K.norm();
        out.mean[v] = K.dot(N) < 0.0 ? -H : H;
        out.gaussian[v] = D / A;
    }
    if (options.border_from_neighbours) {
        const std::vector<double> mean = out.mean, gauss = out.gaussian;
        std::vector<Index> ring;
        for (Index v = 0; v < n; ++v) {
            if (!C.is_border(v)) continue;
            C.ring(v, ring);
            double w = 0.0, h = 0.0, g = 0.0;
            for (const Index u : ring) {
                if (C.is_border(u)) continue;
                w += out.area[u];
                h += out.area[u] * mean[u];
                g += out.area[u] * gauss[u];
            }
            if (w > 0.0) {
                out.mean[v] = h / w;
                out.gaussian[v] = g / w;
            }
        }
    }
    out.k1.resize(n);
    out.k2.resize(n);
    out.shape_index.resize(n);
    out.curvedness.resize(n);
    for (Index v = 0; v < n; ++v)
        principal(out.mean[v], out.gaussian[v], out.k1[v], out.k2[v], out.shape_index[v],
                  out.curvedness[v]);
    return out;
}

void add_curvature_attributes(Mesh& mesh, const CurvatureOptions& options) {
    const Curvature c = curvature(mesh, options);
    auto put = [&](const char* name, const std::vector<double>& values) {
        if (mesh.has_attribute(name)) mesh.remove_attribute(name);
        mesh.add_attribute(name, 1, ScalarType::Float64).data = values;
    };
    put("curvature_mean", c.mean);
    put("curvature_gaussian", c.gaussian);
    put("curvature_k1", c.k1);
    put("curvature_k2", c.k2);
    put("shape_index", c.shape_index);
    put("curvedness", c.curvedness);
}

}  // namespace molmra
