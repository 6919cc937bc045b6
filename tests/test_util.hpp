// Shared helpers of the tests.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <molmra/mesh.hpp>
#include <molmra/structure.hpp>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace molmra::test {

namespace fs = std::filesystem;

/// A fresh temporary directory, removed with its content at the end of the test.
class TempDir {
public:
    TempDir() {
        static std::atomic<int> counter{0};
        std::random_device rd;
        for (int attempt = 0; attempt < 100; ++attempt) {
            const fs::path p = fs::temp_directory_path() /
                               ("molmra_test_" + std::to_string(::getpid()) + "_" +
                                std::to_string(counter++) + "_" + std::to_string(rd()));
            if (fs::create_directory(p)) {
                dir_ = p;
                return;
            }
        }
        throw std::runtime_error("cannot create a temporary directory");
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(dir_, ec);
    }
    std::string file(const std::string& name) const { return (dir_ / name).string(); }
    const fs::path& path() const { return dir_; }

private:
    fs::path dir_;
};

constexpr double kPi = 3.14159265358979323846;

/// Signed enclosed volume (positive for a closed outward-oriented mesh).
inline double signed_volume(const Mesh& m) {
    double v = 0.0;
    for (const Face& f : m.faces())
        v += m.position(f[0]).dot(m.position(f[1]).cross(m.position(f[2])));
    return v / 6.0;
}

/// A face rotated so that its smallest index comes first (orientation kept).
inline Face canonical(Face f) {
    while (f[0] > f[1] || f[0] > f[2]) f = {f[1], f[2], f[0]};
    return f;
}

/// Sorted canonical oriented faces.
inline std::vector<Face> face_set(const std::vector<Face>& faces) {
    std::vector<Face> out;
    out.reserve(faces.size());
    for (const Face& f : faces) out.push_back(canonical(f));
    std::sort(out.begin(), out.end());
    return out;
}

/// Largest absolute difference over every attribute value (meshes of equal size).
inline double max_attribute_error(const Mesh& a, const Mesh& b) {
    double e = 0.0;
    for (const Attribute& x : a.attributes()) {
        const Attribute& y = b.attribute(x.name);
        if (x.data.size() != y.data.size()) return INFINITY;
        for (std::size_t i = 0; i < x.data.size(); ++i)
            e = std::max(e, std::abs(x.data[i] - y.data[i]));
    }
    return e;
}

/// Adds a smooth scalar "bumps" (width 1) and a random "noise2" (width 2) attribute.
inline void add_test_attributes(Mesh& m, unsigned seed = 7) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Attribute& s = m.add_attribute("bumps", 1);
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const Vec3 p = m.position(v);
        s.data[v] = std::sin(3 * p.x()) * std::cos(2 * p.y()) + p.z();
    }
    Attribute& n = m.add_attribute("noise2", 2, ScalarType::Float32);
    for (auto& x : n.data) x = u(rng);
}

/// Euler characteristic of every connected component (through shared vertices), sorted.
inline std::vector<long long> component_euler(const Mesh& m) {
    const Index n = m.num_vertices();
    std::vector<Index> parent(n);
    for (Index v = 0; v < n; ++v) parent[v] = v;
    auto find = [&](Index x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    };
    for (const Face& f : m.faces())
        for (int i = 0; i < 3; ++i) parent[find(f[i])] = find(f[(i + 1) % 3]);
    std::vector<long long> chi(n, 0);
    std::vector<std::array<Index, 2>> edges;
    for (const Face& f : m.faces()) {
        chi[find(f[0])] += 1;  // F
        for (int i = 0; i < 3; ++i)
            edges.push_back({std::min(f[i], f[(i + 1) % 3]), std::max(f[i], f[(i + 1) % 3])});
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    for (const auto& e : edges) chi[find(e[0])] -= 1;  // E
    std::vector<char> used(n, 0);
    for (const Face& f : m.faces())
        for (Index c : f) used[c] = 1;
    for (Index v = 0; v < n; ++v)
        if (used[v]) chi[find(v)] += 1;  // V
    std::vector<long long> out;
    for (Index v = 0; v < n; ++v)
        if (used[v] && find(v) == v) out.push_back(chi[v]);
    std::sort(out.begin(), out.end());
    return out;
}

/// Umbrella-Laplacian roughness: mean over vertices of |x_i - mean of neighbours|^2.
inline double roughness(const Mesh& m) {
    std::vector<Vec3> sum(m.num_vertices(), Vec3::Zero());
    std::vector<int> cnt(m.num_vertices(), 0);
    for (const Face& f : m.faces())
        for (int i = 0; i < 3; ++i) {
            const Index a = f[i], b = f[(i + 1) % 3];
            sum[a] += m.position(b);
            ++cnt[a];
            sum[b] += m.position(a);
            ++cnt[b];
        }
    double r = 0.0;
    for (Index v = 0; v < m.num_vertices(); ++v)
        if (cnt[v]) r += (m.position(v) - sum[v] / cnt[v]).squaredNorm();
    return r / m.num_vertices();
}

/// True if @p program is an executable file in a folder of PATH.
inline bool on_path(const std::string& program) {
    const char* path = std::getenv("PATH");
    if (!path) return false;
    std::string p = path;
    std::size_t b = 0;
    while (b <= p.size()) {
        std::size_t e = p.find(':', b);
        if (e == std::string::npos) e = p.size();
        const std::string dir = e > b ? p.substr(b, e - b) : ".";
        if (::access((dir + "/" + program).c_str(), X_OK) == 0) return true;
        b = e + 1;
    }
    return false;
}

/// Mean of @p phi over the vertices whose nearest atom (the mesh's "residue_number"
/// labels) belongs to LYS or ARG (positive) and to ASP or GLU (negative).
struct ChargedRegions {
    double positive = 0.0, negative = 0.0;
    int positive_vertices = 0, negative_vertices = 0;
};
inline ChargedRegions charged_regions(const Mesh& mesh, const Structure& st,
                                      const std::vector<double>& phi) {
    std::map<int, std::string> residue;
    for (const Atom& a : st.atoms) residue[a.residue_number] = a.residue_name;
    const Attribute& rn = mesh.attribute("residue_number");
    ChargedRegions c;
    for (Index v = 0; v < mesh.num_vertices(); ++v) {
        const std::string& r = residue[static_cast<int>(rn.data[v])];
        if (r == "LYS" || r == "ARG") {
            c.positive += phi[v];
            ++c.positive_vertices;
        } else if (r == "ASP" || r == "GLU") {
            c.negative += phi[v];
            ++c.negative_vertices;
        }
    }
    if (c.positive_vertices) c.positive /= c.positive_vertices;
    if (c.negative_vertices) c.negative /= c.negative_vertices;
    return c;
}

}  // namespace molmra::test
