// Generated test shapes: icosphere (and its noisy / blob variants), torus, double torus,
// open patch, and mesh concatenation. Every closed shape is outward-oriented.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <molmra/error.hpp>
#include <molmra/shapes.hpp>
#include <random>
#include <utility>
#include <vector>

namespace molmra {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Uniform double in [0, 1) from a std::mt19937 (whose output sequence the standard fixes,
// unlike the distributions, so shapes are identical on every platform).
double uniform01(std::mt19937& rng) {
    return static_cast<double>(rng()) * (1.0 / 4294967296.0);
}

Vec3 get(const std::vector<double>& pos, Index v) {
    const std::size_t i = static_cast<std::size_t>(v) * 3;
    return {pos[i], pos[i + 1], pos[i + 2]};
}

void put(std::vector<double>& pos, Index v, const Vec3& p) {
    const std::size_t i = static_cast<std::size_t>(v) * 3;
    pos[i] = p.x();
    pos[i + 1] = p.y();
    pos[i + 2] = p.z();
}

// Edge -> midpoint map for one 1:4 subdivision step of a closed 2-manifold. Each edge is
// stored at its lower vertex, which has exactly as many slots as it has outgoing
// half-edges towards higher vertices (one per edge on a closed manifold), so a lookup
// scans at most a handful of entries and no hashing is needed.
class MidpointMap {
public:
    MidpointMap(Index num_vertices, const std::vector<Face>& faces) : start_(num_vertices + 1, 0) {
        for (const Face& f : faces)
            for (int i = 0; i < 3; ++i) {
                const Index a = f[i], b = f[(i + 1) % 3];
                if (a < b) ++start_[a + 1];
            }
        for (Index v = 0; v < num_vertices; ++v) start_[v + 1] += start_[v];
        slots_.assign(start_[num_vertices], Slot{kInvalid, kInvalid});
    }
    // Midpoint index of edge (a, b); calls make() to create it on first use.
    template <class Make>
    Index get(Index a, Index b, Make&& make) {
        if (a > b) std::swap(a, b);
        for (Index s = start_[a]; s < start_[a + 1]; ++s) {
            if (slots_[s].other == b) return slots_[s].mid;
            if (slots_[s].other == kInvalid) {
                slots_[s] = {b, make(a, b)};
                return slots_[s].mid;
            }
        }
        fail<Error>("internal error: midpoint map overflow (not a closed 2-manifold)");
    }

private:
    struct Slot {
        Index other, mid;
    };
    std::vector<Index> start_;
    std::vector<Slot> slots_;
};

// Fills a Mesh from position and face arrays.
Mesh build(std::vector<double>&& pos, std::vector<Face>&& faces) {
    Mesh m;
    const Index n = static_cast<Index>(pos.size() / 3);
    m.positions() = std::move(pos);
    m.resize_vertices(n);  // sets the count; the position array has the right size already
    m.faces() = std::move(faces);
    return m;
}

}  // namespace

Mesh make_icosphere(int subdivisions, double radius) {
    if (subdivisions < 0 || subdivisions > 12)
        fail<InvalidArgument>("make_icosphere: subdivisions must be in [0, 12], got ",
                              subdivisions);
    if (!(radius > 0.0) || !std::isfinite(radius))
        fail<InvalidArgument>("make_icosphere: radius must be positive and finite, got ", radius);

    // Final vertex count 10 * 4^s + 2, known up front so positions are allocated once.
    const std::size_t pow4 = std::size_t{1} << (2 * subdivisions);
    const std::size_t final_vertices = 10 * pow4 + 2;
    std::vector<double> pos;
    pos.reserve(final_vertices * 3);  // vertices are appended in index order

    const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
    const double base[12][3] = {{-1, phi, 0}, {1, phi, 0}, {-1, -phi, 0}, {1, -phi, 0},
                                {0, -1, phi}, {0, 1, phi}, {0, -1, -phi}, {0, 1, -phi},
                                {phi, 0, -1}, {phi, 0, 1}, {-phi, 0, -1}, {-phi, 0, 1}};
    auto append = [&](const Vec3& p) {
        pos.push_back(p.x());
        pos.push_back(p.y());
        pos.push_back(p.z());
    };
    for (const auto& b : base) append(Vec3(b[0], b[1], b[2]).normalized() * radius);
    std::vector<Face> faces = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                               {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                               {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                               {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    // Make every face counter-clockwise seen from outside (normal along the centroid).
    for (Face& f : faces) {
        const Vec3 a = get(pos, f[0]), b = get(pos, f[1]), c = get(pos, f[2]);
        if ((b - a).cross(c - a).dot(a + b + c) < 0.0) std::swap(f[1], f[2]);
    }

    Index nv = 12;
    std::vector<Face> next;
    for (int level = 0; level < subdivisions; ++level) {
        MidpointMap mids(nv, faces);
        auto make = [&](Index a, Index b) {
            append((get(pos, a) + get(pos, b)).normalized() * radius);
            return nv++;
        };
        next.clear();
        next.reserve(faces.size() * 4);
        for (const Face& f : faces) {
            const Index m0 = mids.get(f[0], f[1], make);
            const Index m1 = mids.get(f[1], f[2], make);
            const Index m2 = mids.get(f[2], f[0], make);
            next.push_back({f[0], m0, m2});
            next.push_back({m0, f[1], m1});
            next.push_back({m2, m1, f[2]});
            next.push_back({m0, m1, m2});
        }
        faces.swap(next);
    }
    return build(std::move(pos), std::move(faces));
}

Mesh make_noisy_sphere(int subdivisions, double amplitude, std::uint32_t seed, double radius) {
    if (!(amplitude >= 0.0 && amplitude < 1.0))
        fail<InvalidArgument>("make_noisy_sphere: amplitude must be in [0, 1), got ", amplitude);
    Mesh m = make_icosphere(subdivisions, radius);
    std::mt19937 rng(seed);
    // Radial scaling by a positive factor keeps the surface star-shaped, hence embedded,
    // and keeps every face's orientation.
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const double s = 1.0 + amplitude * (2.0 * uniform01(rng) - 1.0);
        m.set_position(v, m.position(v) * s);
    }
    return m;
}

Mesh make_blob(int subdivisions, std::uint32_t seed, double radius) {
    Mesh m = make_icosphere(subdivisions, 1.0);
    if (!(radius > 0.0) || !std::isfinite(radius))
        fail<InvalidArgument>("make_blob: radius must be positive and finite, got ", radius);

    // Bumps are compactly supported polynomials (1 - d^2 / rho^2)^4 of the chord distance d
    // on the unit sphere: C^3-smooth, no exponential, and most vertices see few bumps.
    struct Bump {
        Vec3 centre;
        double amplitude, inv_rho2;
    };
    std::mt19937 rng(seed);
    constexpr int kBumps = 30;
    std::vector<Bump> bumps;
    bumps.reserve(kBumps);
    for (int k = 0; k < kBumps; ++k) {
        const double z = 2.0 * uniform01(rng) - 1.0, phi = 2.0 * kPi * uniform01(rng);
        const double rho_xy = std::sqrt(std::max(0.0, 1.0 - z * z));
        const Vec3 c(rho_xy * std::cos(phi), rho_xy * std::sin(phi), z);
        // A few wide lobes and many small knobs and pits; signs alternate so that both
        // bulges and dents occur.
        const bool wide = k < 6;
        const double rho = wide ? 0.8 + 0.6 * uniform01(rng) : 0.2 + 0.4 * uniform01(rng);
        const double mag = wide ? 0.15 + 0.2 * uniform01(rng) : 0.05 + 0.15 * uniform01(rng);
        const double a = (k % 2 == 0) ? mag : -0.7 * mag;
        bumps.push_back({c, a, 1.0 / (rho * rho)});
    }

    std::vector<double>& pos = m.positions();
    const long long n = m.num_vertices();
#pragma omp parallel for schedule(static)
    for (long long v = 0; v < n; ++v) {
        const std::size_t i = static_cast<std::size_t>(v) * 3;
        const Vec3 u(pos[i], pos[i + 1], pos[i + 2]);
        double f = 1.0;
        for (const Bump& b : bumps) {
            const double t = 1.0 - (u - b.centre).squaredNorm() * b.inv_rho2;
            if (t > 0.0) f += b.amplitude * (t * t) * (t * t);
        }
        // Smooth maximum with 0.3: the radius stays positive (star-shaped surface).
        f = 0.5 * (f + 0.3 + std::sqrt((f - 0.3) * (f - 0.3) + 0.01));
        const Vec3 p = u * (radius * f);
        pos[i] = p.x();
        pos[i + 1] = p.y();
        pos[i + 2] = p.z();
    }
    return m;
}

namespace {

// Appends a torus grid (nu x nv vertices) centred at @p centre; returns the index of its
// first vertex. Vertex (i, j) is first + i * nv + j, at major angle 2 pi i / nu and minor
// angle 2 pi j / nv. Faces are appended unless @p skip(i, j) says the quad is left out.
template <class Skip>
Index append_torus(std::vector<double>& pos, std::vector<Face>& faces, int nu, int nv, double R,
                   double r, const Vec3& centre, Skip&& skip) {
    const Index first = static_cast<Index>(pos.size() / 3);
    pos.resize(pos.size() + static_cast<std::size_t>(nu) * nv * 3);
    for (int i = 0; i < nu; ++i) {
        const double u = 2.0 * kPi * i / nu;
        for (int j = 0; j < nv; ++j) {
            const double w = 2.0 * kPi * j / nv;
            const double rr = R + r * std::cos(w);
            put(pos, first + static_cast<Index>(i * nv + j),
                centre + Vec3(rr * std::cos(u), rr * std::sin(u), r * std::sin(w)));
        }
    }
    auto id = [&](int i, int j) { return first + static_cast<Index>((i % nu) * nv + (j % nv)); };
    for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
            if (skip(i, j)) continue;
            // d/du x d/dv points outward, so (i,j) -> (i+1,j) -> (i+1,j+1) is ccw from outside.
            // The diagonal alternates to avoid a directional bias.
            const Index a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
            if ((i + j) % 2 == 0) {
                faces.push_back({a, b, c});
                faces.push_back({a, c, d});
            } else {
                faces.push_back({a, b, d});
                faces.push_back({b, c, d});
            }
        }
    return first;
}

}  // namespace

Mesh make_torus(int nu, int nv, double R, double r) {
    if (nu < 3 || nv < 3)
        fail<InvalidArgument>("make_torus: nu and nv must be >= 3, got ", nu, " x ", nv);
    if (!(r > 0.0) || !(R > r) || !std::isfinite(R))
        fail<InvalidArgument>("make_torus: radii must satisfy R > r > 0, got R = ", R, ", r = ", r);
    std::vector<double> pos;
    std::vector<Face> faces;
    append_torus(pos, faces, nu, nv, R, r, Vec3::Zero(), [](int, int) { return false; });
    return build(std::move(pos), std::move(faces));
}

Mesh make_double_torus(int resolution) {
    // Two tori side by side along x; a k x k patch of quads is cut out of each where they
    // face each other, and the two square holes are joined by a short tube whose cross
    // section blends from the square towards a circle in the middle.
    if (resolution < 8 || resolution > 4096)
        fail<InvalidArgument>("make_double_torus: resolution must be in [8, 4096], got ",
                              resolution);
    const double R = 1.2, r = 0.5;
    const int nv = resolution;  // minor circle
    const int nu =
        2 * static_cast<int>(std::lround(0.5 * nv * (R + r) / r));  // even; square outer quads
    int k = std::max(2, nv / 4);
    if (k % 2) ++k;                       // even, so that the hole is centred on the outer equator
    const double h = 2.0 * kPi * r / nv;  // grid spacing at the hole
    const double gap = k * h;             // tube length
    const double c = R + r + 0.5 * gap;   // centre offset

    // Hole of torus A around (u, v) = (0, 0), of torus B around (pi, 0) (they face each other).
    const int ia0 = nu - k / 2, ib0 = nu / 2 - k / 2, j0 = nv - k / 2;
    auto in_patch = [&](int i, int j, int i0) {
        const int di = ((i - i0) % nu + nu) % nu, dj = ((j - j0) % nv + nv) % nv;
        return di < k && dj < k;
    };
    std::vector<double> pos;
    std::vector<Face> faces;
    const Index a0 = append_torus(pos, faces, nu, nv, R, r, Vec3(-c, 0, 0),
                                  [&](int i, int j) { return in_patch(i, j, ia0); });
    const Index b0 = append_torus(pos, faces, nu, nv, R, r, Vec3(c, 0, 0),
                                  [&](int i, int j) { return in_patch(i, j, ib0); });
    auto vid = [&](Index first, int i, int j) {
        return first + static_cast<Index>((((i % nu) + nu) % nu) * nv + ((j % nv) + nv) % nv);
    };

    // Boundary loops, in corresponding order. Patch offset (di, dj) of A is at y ~ di,
    // z ~ dj; on B the major angle runs the other way (y ~ -di), so A's (di, dj) faces B's
    // (k - di, dj).
    std::vector<std::pair<int, int>> loop;  // (di, dj) around the square
    for (int t = 0; t < k; ++t) loop.emplace_back(t, 0);
    for (int t = 0; t < k; ++t) loop.emplace_back(k, t);
    for (int t = k; t > 0; --t) loop.emplace_back(t, k);
    for (int t = k; t > 0; --t) loop.emplace_back(0, t);
    const std::size_t L = loop.size();
    const int rings = std::max(2, static_cast<int>(std::lround(gap / h)));
    std::vector<std::vector<Index>> ring(static_cast<std::size_t>(rings) + 1,
                                         std::vector<Index>(L));
    for (std::size_t l = 0; l < L; ++l) {
        ring[0][l] = vid(a0, ia0 + loop[l].first, j0 + loop[l].second);
        ring[static_cast<std::size_t>(rings)][l] =
            vid(b0, ib0 + k - loop[l].first, j0 + loop[l].second);
    }
    // Mean distance of the loop from the tube axis (the x axis), for the circular blend.
    double mean_radius = 0.0;
    for (std::size_t l = 0; l < L; ++l) mean_radius += get(pos, ring[0][l]).tail<2>().norm();
    mean_radius /= static_cast<double>(L);
    for (int t = 1; t < rings; ++t) {
        const double s = static_cast<double>(t) / rings;
        const double blend = 0.6 * std::sin(kPi * s);
        for (std::size_t l = 0; l < L; ++l) {
            const Vec3 pa = get(pos, ring[0][l]),
                       pb = get(pos, ring[static_cast<std::size_t>(rings)][l]);
            Vec3 p = (1.0 - s) * pa + s * pb;
            const Eigen::Vector2d yz = p.tail<2>();
            const double n = yz.norm();
            if (n > 0.0) p.tail<2>() = (1.0 - blend) * yz + blend * (mean_radius / n) * yz;
            const Index id = static_cast<Index>(pos.size() / 3);
            pos.resize(pos.size() + 3);
            put(pos, id, p);
            ring[static_cast<std::size_t>(t)][l] = id;
        }
    }
    // Orientation of the tube: opposite to torus A's face along the first loop edge.
    bool flip = false;
    for (const Face& f : faces)
        for (int e = 0; e < 3; ++e)
            if (f[e] == ring[0][0] && f[(e + 1) % 3] == ring[0][1]) flip = true;
    for (int t = 0; t < rings; ++t)
        for (std::size_t l = 0; l < L; ++l) {
            const std::size_t m = (l + 1) % L;
            const auto& r0 = ring[static_cast<std::size_t>(t)];
            const auto& r1 = ring[static_cast<std::size_t>(t) + 1];
            Face f1{r0[l], r0[m], r1[m]}, f2{r0[l], r1[m], r1[l]};
            if (flip) {
                std::swap(f1[1], f1[2]);
                std::swap(f2[1], f2[2]);
            }
            faces.push_back(f1);
            faces.push_back(f2);
        }

    // Drop the vertices inside the holes.
    const Index n = static_cast<Index>(pos.size() / 3);
    std::vector<Index> remap(n, kInvalid);
    for (const Face& f : faces)
        for (Index v : f) remap[v] = 0;
    Index next = 0;
    for (Index v = 0; v < n; ++v)
        if (remap[v] == 0) {
            remap[v] = next;
            put(pos, next, get(pos, v));
            ++next;
        }
    pos.resize(static_cast<std::size_t>(next) * 3);
    for (Face& f : faces)
        for (Index& v : f) v = remap[v];
    return build(std::move(pos), std::move(faces));
}

Mesh make_patch(int n, double amplitude) {
    if (n < 1 || n > 30000) fail<InvalidArgument>("make_patch: n must be in [1, 30000], got ", n);
    if (!std::isfinite(amplitude)) fail<InvalidArgument>("make_patch: amplitude must be finite");
    const std::size_t side = static_cast<std::size_t>(n) + 1;
    std::vector<double> pos(side * side * 3);
    // The patch spans [-pi, pi]^2.
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
            const double x = -kPi + 2.0 * kPi * i / n, y = -kPi + 2.0 * kPi * j / n;
            put(pos, static_cast<Index>(static_cast<std::size_t>(j) * side + i),
                Vec3(x, y, amplitude * std::sin(x) * std::cos(y)));
        }
    std::vector<Face> faces;
    faces.reserve(static_cast<std::size_t>(n) * n * 2);
    auto id = [&](int i, int j) {
        return static_cast<Index>(static_cast<std::size_t>(j) * side + i);
    };
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            // Normals along +z.
            faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    return build(std::move(pos), std::move(faces));
}

Mesh merge_meshes(const Mesh& a, const Mesh& b) {
    const auto& aa = a.attributes();
    const auto& ba = b.attributes();
    if (aa.size() != ba.size())
        fail<InvalidArgument>("merge_meshes: the meshes have ", aa.size(), " and ", ba.size(),
                              " attributes");
    if (static_cast<std::size_t>(a.num_vertices()) + b.num_vertices() >= kInvalid)
        fail<InvalidArgument>("merge_meshes: too many vertices for 32-bit indices");
    Mesh m = a;
    const Index shift = a.num_vertices();
    for (auto& attr : m.attributes()) {
        const Attribute* other = nullptr;
        for (const auto& x : ba)
            if (x.name == attr.name) other = &x;
        if (!other)
            fail<InvalidArgument>("merge_meshes: the second mesh has no attribute '", attr.name,
                                  "'");
        if (other->width != attr.width)
            fail<InvalidArgument>("merge_meshes: attribute '", attr.name, "' has widths ",
                                  attr.width, " and ", other->width);
        attr.data.insert(attr.data.end(), other->data.begin(), other->data.end());
    }
    // Set the count (the arrays already hold the right sizes, resize keeps them).
    m.resize_vertices(shift + b.num_vertices());
    m.faces().reserve(a.faces().size() + b.faces().size());
    for (Face f : b.faces()) {
        for (Index& v : f) v += shift;
        m.faces().push_back(f);
    }
    return m;
}

}  // namespace molmra
