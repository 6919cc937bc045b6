// The software rasterizer: projection, binning of triangles into bands of sample rows, a
// z-buffer of face ids over supersamples with exact integer edge functions, and a resolve pass
// that shades each pixel's visible faces once (Blinn-Phong on interpolated vertex normals).
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <molmra/error.hpp>
#include <molmra/render.hpp>

#include "io_detail.hpp"
#include "render_detail.hpp"
#include "threads.hpp"

namespace molmra {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
// Fixed-point sub-sample precision of the projected vertices: 8 bits.
constexpr int kSubBits = 8;
constexpr std::int64_t kOne = std::int64_t{1} << kSubBits;
constexpr std::int64_t kHalf = kOne / 2;
// Projected coordinates beyond this many samples from the view are not drawn.
constexpr double kMaxCoord = 4.0e6;
// Sample rows per band: the unit of binning and of parallel rasterization.
constexpr int kBandRows = 32;
// Face chunks of the binning pass (a fixed number, so that the order of faces within a band,
// and therefore the image, does not depend on the thread count).
constexpr int kChunks = 64;
// Meshes with fewer faces are rasterized on one thread.
constexpr Index kParallelMin = 16384;
// Images with fewer samples are cleared and shaded on one thread.
constexpr std::size_t kParallelPixels = 65536;

void check_camera(const Camera& c) {
    auto finite = [](const Vec3& v) { return v.allFinite(); };
    if (!finite(c.center) || !std::isfinite(c.radius) || !(c.radius > 0.0))
        fail<InvalidArgument>("camera: the centre must be finite and the radius positive");
    if (!finite(c.forward) || !finite(c.right) || !finite(c.up) ||
        std::abs(c.forward.norm() - 1.0) > 1e-6 || std::abs(c.right.norm() - 1.0) > 1e-6 ||
        std::abs(c.up.norm() - 1.0) > 1e-6 || std::abs(c.forward.dot(c.up)) > 1e-6 ||
        std::abs(c.forward.dot(c.right)) > 1e-6 || std::abs(c.right.dot(c.up)) > 1e-6)
        fail<InvalidArgument>("camera: forward, right and up must be orthonormal");
    if (!(c.margin >= 1.0) || !std::isfinite(c.margin))
        fail<InvalidArgument>("camera: margin ", c.margin, " must be >= 1");
    if (c.projection == Projection::Perspective && !(c.fov_degrees > 0.0 && c.fov_degrees < 120.0))
        fail<InvalidArgument>("camera: field of view ", c.fov_degrees,
                              " is outside (0, 120) degrees");
}

double parse_number(std::string_view s, std::string_view what, std::string_view whole) {
    double v = 0.0;
    if (io_detail::parse_double(s, v) != io_detail::NumStatus::Ok || !std::isfinite(v))
        fail<InvalidArgument>("bad ", what, " '", whole, "'");
    return v;
}

std::string trim(std::string_view s) {
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
    return std::string(s);
}

}  // namespace

View parse_view(std::string_view s) {
    std::string l = trim(s);
    std::transform(l.begin(), l.end(), l.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (l == "front") return {0.0, 0.0};
    if (l == "back") return {180.0, 0.0};
    if (l == "right") return {90.0, 0.0};
    if (l == "left") return {-90.0, 0.0};
    if (l == "top") return {0.0, 90.0};
    if (l == "bottom") return {0.0, -90.0};
    const auto comma = l.find(',');
    if (comma == std::string::npos)
        fail<InvalidArgument>("bad view '", s,
                              "' (front, back, left, right, top, bottom or AZ,EL in degrees)");
    View v;
    v.azimuth = parse_number(trim(std::string_view(l).substr(0, comma)), "view", s);
    v.elevation = parse_number(trim(std::string_view(l).substr(comma + 1)), "view", s);
    if (v.elevation < -90.0 || v.elevation > 90.0)
        fail<InvalidArgument>("bad view '", s, "': elevation must be in [-90, 90] degrees");
    return v;
}

Camera make_camera(const Vec3& center, double radius, const View& view, Projection projection) {
    if (!std::isfinite(view.azimuth) || !(view.elevation >= -90.0 && view.elevation <= 90.0))
        fail<InvalidArgument>("camera: elevation ", view.elevation, " is outside [-90, 90]");
    const double az = view.azimuth * kDeg, el = view.elevation * kDeg;
    const Vec3 dir(std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az));
    Camera c;
    c.center = center;
    c.radius = radius;
    c.projection = projection;
    c.forward = -dir;
    c.up = Vec3(-std::sin(el) * std::sin(az), std::cos(el), -std::sin(el) * std::cos(az));
    c.right = c.forward.cross(c.up);
    // Orthonormalize against rounding.
    c.forward.normalize();
    c.up = (c.up - c.up.dot(c.forward) * c.forward).normalized();
    c.right = c.forward.cross(c.up).normalized();
    check_camera(c);
    return c;
}

Camera fit_camera(const Mesh& mesh, const View& view, Projection projection) {
    const Index n = mesh.num_vertices();
    if (n == 0) fail<InvalidArgument>("fit_camera: the mesh has no vertices");
    Vec3 lo = mesh.position(0), hi = lo;
    for (Index v = 1; v < n; ++v) {
        const Vec3 p = mesh.position(v);
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    if (!lo.allFinite() || !hi.allFinite())
        fail<InvalidArgument>("fit_camera: the mesh has non-finite positions");
    // Extents whose squares overflow or vanish cannot be framed (an image of the background).
    const double extent = (hi - lo).maxCoeff();
    if (!(extent < 1e100))
        fail<InvalidArgument>("fit_camera: the mesh spans ", extent, ", too large to draw");
    if (extent > 0.0 && extent < 1e-100)
        fail<InvalidArgument>("fit_camera: the mesh spans only ", extent, ", too small to draw");
    const Vec3 c = 0.5 * (lo + hi);
    double r2 = 0.0;
    for (Index v = 0; v < n; ++v) r2 = std::max(r2, (mesh.position(v) - c).squaredNorm());
    double r = std::sqrt(r2);
    if (!(r > 0.0)) r = std::max(1e-9, std::abs(c.norm()) * 1e-9);
    return make_camera(c, r, view, projection);
}

RenderLayout render_layout(const RenderOptions& o, bool with_colorbar) {
    RenderLayout l;
    const int W = o.width, H = o.height;
    int top = 0;
    if (!o.title.empty() && o.text) {
        top = std::max(18, static_cast<int>(std::lround(H * 0.07)));
        l.title = {0, 0, W, top};
    }
    int band = 0;
    if (with_colorbar) {
        band = std::clamp(static_cast<int>(std::lround(W * 0.13)), 48, W / 2);
        const int bw = std::max(6, static_cast<int>(std::lround(std::min(W, H) * 0.025)));
        const int bh = std::max(8, static_cast<int>(std::lround((H - top) * 0.6)));
        l.colorbar = {W - band + std::max(4, static_cast<int>(std::lround(band * 0.1))),
                      top + (H - top - bh) / 2, bw, bh};
    }
    l.view = {0, top, W - band, H - top};
    return l;
}

Vec3 project_point(const Camera& cam, const Rect& view, const Vec3& p) {
    check_camera(cam);
    const double half = std::min(view.width, view.height) / 2.0 / cam.margin;
    const double cx = view.x + view.width / 2.0, cy = view.y + view.height / 2.0;
    if (cam.projection == Projection::Perspective) {
        const double a = cam.fov_degrees * kDeg / 2.0;
        const Vec3 d = p - (cam.center - cam.forward * (cam.radius / std::sin(a)));
        const double z = d.dot(cam.forward);
        if (!(z > 0.0)) return {NAN, NAN, z};
        const double f = half / std::tan(a) / z;
        return {cx + f * d.dot(cam.right), cy - f * d.dot(cam.up), z};
    }
    const Vec3 d = p - cam.center;
    const double s = half / cam.radius;
    return {cx + s * d.dot(cam.right), cy - s * d.dot(cam.up), d.dot(cam.forward)};
}

namespace render_detail {

std::vector<double> property_values(const Mesh& mesh, const std::string& name) {
    if (!mesh.has_attribute(name)) {
        std::string list;
        for (const Attribute& a : mesh.attributes())
            if (a.name != "position") list += (list.empty() ? "" : ", ") + a.name;
        fail<InvalidArgument>(
            "no vertex property '", name, "' to colour by (",
            list.empty() ? std::string("the mesh has no vertex properties") : "available: " + list,
            ")");
    }
    const Attribute& a = mesh.attribute(name);
    std::vector<double> v(mesh.num_vertices());
    for (Index i = 0; i < mesh.num_vertices(); ++i) {
        const double* p = a.at(i);
        if (a.width == 1) {
            v[i] = p[0];
        } else {
            double s = 0.0;
            for (int c = 0; c < a.width; ++c) s += p[c] * p[c];
            v[i] = std::sqrt(s);
        }
    }
    return v;
}

bool is_rgb_attribute(const Mesh& mesh, const std::string& name) {
    if (!mesh.has_attribute(name)) return false;
    const Attribute& a = mesh.attribute(name);
    return name == "color" && (a.width == 3 || a.width == 4) && a.type != ScalarType::Float32 &&
           a.type != ScalarType::Float64;
}

SurfaceColors surface_colors(const Mesh& mesh, const RenderOptions& o, const ColorScale* scale) {
    SurfaceColors s;
    s.uniform = {static_cast<float>(o.surface_color[0]), static_cast<float>(o.surface_color[1]),
                 static_cast<float>(o.surface_color[2])};
    if (o.color_property.empty()) return s;
    const Index n = mesh.num_vertices();
    s.rgb.resize(n);
    if (is_rgb_attribute(mesh, o.color_property)) {
        const Attribute& a = mesh.attribute(o.color_property);
        for (Index v = 0; v < n; ++v)
            for (int c = 0; c < 3; ++c)
                s.rgb[v][c] = static_cast<float>(std::clamp(a.at(v)[c] / 255.0, 0.0, 1.0));
        return s;
    }
    const std::vector<double> values = property_values(mesh, o.color_property);
    for (Index v = 0; v < n; ++v) {
        const Vec3 c = scale->color(values[v]);
        s.rgb[v] = {static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2])};
    }
    s.nearest = scale->colormap == Colormap::Categorical;
    return s;
}

void draw_mesh(Image& img, const Rect& target, const Mesh& mesh, const SurfaceColors& colors,
               const Camera& cam, const RenderOptions& o, double progress_lo, double progress_hi) {
    check_camera(cam);
    const int ss = o.supersample;
    const int SW = target.width * ss, SH = target.height * ss;
    if (SW <= 0 || SH <= 0) return;
    const Index nv = mesh.num_vertices(), nf = mesh.num_faces();
    const auto& faces = mesh.faces();
    const int threads = detail::thread_count(o.threads);
    const bool par = nf >= kParallelMin && threads > 1;
    const bool par_px = static_cast<std::size_t>(SW) * SH >= kParallelPixels && threads > 1;
    auto report = [&](double f) {
        if (o.progress && !o.progress(progress_lo + f * (progress_hi - progress_lo), "render"))
            fail<Cancelled>("render: cancelled");
    };
    report(0.0);

    // 1. Projection to sample coordinates (origin: the target's top left corner).
    const bool persp = cam.projection == Projection::Perspective;
    const double half = std::min(SW, SH) / 2.0 / cam.margin;
    const double tan_half = std::tan(cam.fov_degrees * kDeg / 2.0);
    const double dist = persp ? cam.radius / std::sin(cam.fov_degrees * kDeg / 2.0) : 0.0;
    const Vec3 eye = cam.center - cam.forward * dist;
    const double scale = persp ? half / tan_half : half / cam.radius;
    const double near = persp ? dist * 1e-3 : 0.0;
    Buffer<double> sx(nv), sy(nv);
    Buffer<float> key(nv), invw(nv, 1.0f);  // depth key (smaller: nearer), 1 / eye depth
    Buffer<std::int32_t> fx(nv), fy(nv);
    Buffer<std::uint8_t> ok(nv);
#pragma omp parallel for schedule(static) num_threads(threads) if (par)
    for (std::int64_t i = 0; i < static_cast<std::int64_t>(nv); ++i) {
        const Index v = static_cast<Index>(i);
        const Vec3 p = mesh.position(v);
        double x, y, k;
        bool good = p.allFinite();
        if (persp) {
            const Vec3 d = p - eye;
            const double z = d.dot(cam.forward);
            good = good && z > near;
            const double w = good ? 1.0 / z : 0.0;
            x = SW / 2.0 + scale * d.dot(cam.right) * w;
            y = SH / 2.0 - scale * d.dot(cam.up) * w;
            k = -w;
            invw[v] = static_cast<float>(w);
        } else {
            const Vec3 d = p - cam.center;
            x = SW / 2.0 + scale * d.dot(cam.right);
            y = SH / 2.0 - scale * d.dot(cam.up);
            k = d.dot(cam.forward);
        }
        good = good && std::abs(x) < kMaxCoord && std::abs(y) < kMaxCoord;
        sx[v] = x;
        sy[v] = y;
        key[v] = static_cast<float>(k);
        ok[v] = good;
        fx[v] = good ? static_cast<std::int32_t>(std::lround(x * kOne)) : 0;
        fy[v] = good ? static_cast<std::int32_t>(std::lround(y * kOne)) : 0;
    }

    // 2. Binning: the bands of sample rows each face may cover, counted per chunk of faces.
    const int nb = (SH + kBandRows - 1) / kBandRows;
    Buffer<std::int32_t> band_lo(nf, 0), band_hi(nf, -1);
    auto sample_range = [](std::int64_t lo, std::int64_t hi, int n, int& a, int& b) {
        // Samples i whose centre i * kOne + kHalf lies in [lo, hi] (arithmetic shifts: floor).
        a = static_cast<int>(std::max<std::int64_t>(0, -((kHalf - lo) >> kSubBits)));
        b = static_cast<int>(std::min<std::int64_t>(n - 1, (hi - kHalf) >> kSubBits));
    };
    std::vector<std::int64_t> counts(static_cast<std::size_t>(kChunks) * nb, 0);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (par)
    for (int ch = 0; ch < kChunks; ++ch) {
        const Index f0 = static_cast<Index>(static_cast<std::uint64_t>(nf) * ch / kChunks);
        const Index f1 = static_cast<Index>(static_cast<std::uint64_t>(nf) * (ch + 1) / kChunks);
        std::int64_t* cnt = counts.data() + static_cast<std::size_t>(ch) * nb;
        for (Index f = f0; f < f1; ++f) {
            const Face& t = faces[f];
            if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
            if (!ok[t[0]] || !ok[t[1]] || !ok[t[2]]) continue;
            const std::int64_t x0 = fx[t[0]], y0 = fy[t[0]], x1 = fx[t[1]], y1 = fy[t[1]],
                               x2 = fx[t[2]], y2 = fy[t[2]];
            if ((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0) == 0) continue;
            int ya, yb, xa, xb;
            sample_range(std::min({y0, y1, y2}), std::max({y0, y1, y2}), SH, ya, yb);
            sample_range(std::min({x0, x1, x2}), std::max({x0, x1, x2}), SW, xa, xb);
            if (ya > yb || xa > xb) continue;
            band_lo[f] = ya / kBandRows;
            band_hi[f] = yb / kBandRows;
            for (int b = band_lo[f]; b <= band_hi[f]; ++b) ++cnt[b];
        }
    }
    // Offsets band-major, chunks in order within a band: faces in increasing index order.
    std::vector<std::int64_t> offset(static_cast<std::size_t>(kChunks) * nb + 1, 0);
    std::vector<std::int64_t> band_start(nb + 1, 0);
    {
        std::int64_t total = 0;
        for (int b = 0; b < nb; ++b) {
            band_start[b] = total;
            for (int ch = 0; ch < kChunks; ++ch) {
                offset[static_cast<std::size_t>(ch) * nb + b] = total;
                total += counts[static_cast<std::size_t>(ch) * nb + b];
            }
        }
        band_start[nb] = total;
    }
    Buffer<Index> binned(static_cast<std::size_t>(band_start[nb]));
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (par)
    for (int ch = 0; ch < kChunks; ++ch) {
        const Index f0 = static_cast<Index>(static_cast<std::uint64_t>(nf) * ch / kChunks);
        const Index f1 = static_cast<Index>(static_cast<std::uint64_t>(nf) * (ch + 1) / kChunks);
        std::int64_t* off = offset.data() + static_cast<std::size_t>(ch) * nb;
        for (Index f = f0; f < f1; ++f)
            for (int b = band_lo[f]; b <= band_hi[f]; ++b) binned[off[b]++] = f;
    }
    report(0.25);

    // 3. Rasterization into the z-buffer of face ids, one band per task.
    const std::size_t nsamples = static_cast<std::size_t>(SW) * SH;
    Buffer<float> zbuf(nsamples);  // cleared band by band below
    Buffer<Index> ids(nsamples);
    std::atomic<int> bands_done{0};
    std::atomic<bool> cancelled{false};
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (par || par_px)
    for (int b = 0; b < nb; ++b) {
        if (cancelled.load(std::memory_order_relaxed)) continue;
        const int row0 = b * kBandRows, row1 = std::min(SH, row0 + kBandRows) - 1;
        std::fill(zbuf.begin() + static_cast<std::ptrdiff_t>(row0) * SW,
                  zbuf.begin() + static_cast<std::ptrdiff_t>(row1 + 1) * SW,
                  std::numeric_limits<float>::infinity());
        std::fill(ids.begin() + static_cast<std::ptrdiff_t>(row0) * SW,
                  ids.begin() + static_cast<std::ptrdiff_t>(row1 + 1) * SW, kInvalid);
        for (std::int64_t i = band_start[b]; i < band_start[b + 1]; ++i) {
            const Index f = binned[i];
            const Face& t = faces[f];
            Index a = t[0], bb = t[1], c = t[2];
            std::int64_t x0 = fx[a], y0 = fy[a], x1 = fx[bb], y1 = fy[bb], x2 = fx[c], y2 = fy[c];
            std::int64_t area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
            if (area < 0) {  // seen from behind or mirrored: swap to a positive orientation
                std::swap(bb, c);
                std::swap(x1, x2);
                std::swap(y1, y2);
                area = -area;
            }
            int ya, yb, xa, xb;
            sample_range(std::min({y0, y1, y2}), std::max({y0, y1, y2}), SH, ya, yb);
            sample_range(std::min({x0, x1, x2}), std::max({x0, x1, x2}), SW, xa, xb);
            ya = std::max(ya, row0);
            yb = std::min(yb, row1);
            if (ya > yb || xa > xb) continue;
            // Edge functions E_k(p) = (q - p_k) x (p_{k+1} - p_k) style, positive inside;
            // a sample exactly on an edge belongs to one of its two triangles only (an
            // asymmetric tie rule on the edge direction), so there are no cracks or overlaps.
            const std::int64_t ex[3] = {x1 - x0, x2 - x1, x0 - x2};
            const std::int64_t ey[3] = {y1 - y0, y2 - y1, y0 - y2};
            const std::int64_t ox[3] = {x0, x1, x2}, oy[3] = {y0, y1, y2};
            std::int64_t bias[3];
            for (int k = 0; k < 3; ++k) bias[k] = (ey[k] > 0 || (ey[k] == 0 && ex[k] > 0)) ? 0 : -1;
            const std::int64_t px0 = (std::int64_t{xa} << kSubBits) + kHalf;
            const double inv_area = 1.0 / static_cast<double>(area);
            // Vertex weights: E_1 (edge 1->2) weights vertex 0, E_2 vertex 1, E_0 vertex 2.
            const double z0 = key[a], z1 = key[bb], z2 = key[c];
            for (int y = ya; y <= yb; ++y) {
                const std::int64_t py = (std::int64_t{y} << kSubBits) + kHalf;
                std::int64_t e[3];
                for (int k = 0; k < 3; ++k) e[k] = ex[k] * (py - oy[k]) - ey[k] * (px0 - ox[k]);
                const std::int64_t step[3] = {-ey[0] * kOne, -ey[1] * kOne, -ey[2] * kOne};
                float* zrow = zbuf.data() + static_cast<std::size_t>(y) * SW;
                Index* irow = ids.data() + static_cast<std::size_t>(y) * SW;
                for (int x = xa; x <= xb; ++x) {
                    if (((e[0] + bias[0]) | (e[1] + bias[1]) | (e[2] + bias[2])) >= 0) {
                        const float z = static_cast<float>((static_cast<double>(e[1]) * z0 +
                                                            static_cast<double>(e[2]) * z1 +
                                                            static_cast<double>(e[0]) * z2) *
                                                           inv_area);
                        if (z < zrow[x]) {
                            zrow[x] = z;
                            irow[x] = f;
                        }
                    }
                    e[0] += step[0];
                    e[1] += step[1];
                    e[2] += step[2];
                }
            }
        }
        const int done = ++bands_done;
        if (omp_get_thread_num() == 0 && o.progress &&
            !o.progress(progress_lo + (0.25 + 0.6 * done / nb) * (progress_hi - progress_lo),
                        "render"))
            cancelled = true;
    }
    if (cancelled) fail<Cancelled>("render: cancelled");
    report(0.85);

    // 4. Vertex normals (area-weighted face normals) for shading.
    Buffer<Vec3> vn(nv, Vec3::Zero());
    for (const Face& t : faces) {
        if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
        const Vec3 p0 = mesh.position(t[0]);
        const Vec3 n = (mesh.position(t[1]) - p0).cross(mesh.position(t[2]) - p0);
        if (!n.allFinite()) continue;
        for (Index v : t) vn[v] += n;
    }

    // 5. Resolve: each pixel shades each of its visible faces once, at the mean position of
    // the samples it covers, and averages by coverage.
    const Lighting& L = o.lighting;
    const Vec3 view_dir = -cam.forward;
    const Vec3 key_dir = (-0.45 * cam.right + 0.55 * cam.up + 0.70 * view_dir).normalized();
    const Vec3 half_dir = (key_dir + view_dir).normalized();
    auto shade = [&](Index f, double qx, double qy) -> Vec3 {
        const Face& t = faces[f];
        const double ax = sx[t[0]], ay = sy[t[0]];
        const double d = (sx[t[1]] - ax) * (sy[t[2]] - ay) - (sy[t[1]] - ay) * (sx[t[2]] - ax);
        double l1 = ((qx - ax) * (sy[t[2]] - ay) - (qy - ay) * (sx[t[2]] - ax)) / d;
        double l2 = ((sx[t[1]] - ax) * (qy - ay) - (sy[t[1]] - ay) * (qx - ax)) / d;
        l1 = std::clamp(std::isfinite(l1) ? l1 : 1.0 / 3.0, 0.0, 1.0);
        l2 = std::clamp(std::isfinite(l2) ? l2 : 1.0 / 3.0, 0.0, 1.0);
        double l[3] = {std::max(0.0, 1.0 - l1 - l2), l1, l2};
        if (persp)
            for (int k = 0; k < 3; ++k) l[k] *= invw[t[k]];
        const double sum = l[0] + l[1] + l[2];
        for (double& x : l) x = sum > 0.0 ? x / sum : 1.0 / 3.0;
        Vec3 n = l[0] * vn[t[0]] + l[1] * vn[t[1]] + l[2] * vn[t[2]];
        if (!(n.squaredNorm() > 1e-300)) {
            const Vec3 p0 = mesh.position(t[0]);
            n = (mesh.position(t[1]) - p0).cross(mesh.position(t[2]) - p0);
        }
        const double nn = n.norm();
        n = nn > 0.0 ? Vec3(n / nn) : view_dir;
        if (n.dot(view_dir) < 0.0) n = -n;  // two-sided
        Vec3 base;
        if (colors.rgb.empty()) {
            base = {colors.uniform[0], colors.uniform[1], colors.uniform[2]};
        } else if (colors.nearest) {
            const int k = l[0] >= l[1] && l[0] >= l[2] ? 0 : (l[1] >= l[2] ? 1 : 2);
            const auto& c = colors.rgb[t[k]];
            base = {c[0], c[1], c[2]};
        } else {
            base = Vec3::Zero();
            for (int k = 0; k < 3; ++k) {
                const auto& c = colors.rgb[t[k]];
                base += l[k] * Vec3(c[0], c[1], c[2]);
            }
        }
        const double diffuse = L.ambient + L.headlight * std::max(0.0, n.dot(view_dir)) +
                               L.key * std::max(0.0, n.dot(key_dir));
        const double spec = L.specular > 0.0
                                ? L.specular * std::pow(std::max(0.0, n.dot(half_dir)), L.shininess)
                                : 0.0;
        Vec3 out = base * diffuse + Vec3::Constant(spec);
        for (int k = 0; k < 3; ++k) out[k] = std::clamp(out[k], 0.0, 1.0);
        return out;
    };
    const int n_ss = ss * ss;
#pragma omp parallel for schedule(dynamic, 8) num_threads(threads) if (par_px)
    for (int y = 0; y < target.height; ++y) {
        const int Y = target.y + y;
        if (Y < 0 || Y >= img.height) continue;
        Index fid[16];
        int cnt[16];
        double mx[16], my[16];
        for (int x = 0; x < target.width; ++x) {
            const int X = target.x + x;
            if (X < 0 || X >= img.width) continue;
            int nd = 0, covered = 0;
            for (int j = 0; j < ss; ++j) {
                const Index* irow = ids.data() + static_cast<std::size_t>(y * ss + j) * SW;
                for (int i = 0; i < ss; ++i) {
                    const Index f = irow[x * ss + i];
                    if (f == kInvalid) continue;
                    ++covered;
                    const double qx = x * ss + i + 0.5, qy = y * ss + j + 0.5;
                    int k = 0;
                    while (k < nd && fid[k] != f) ++k;
                    if (k == nd) {
                        fid[nd] = f;
                        cnt[nd] = 0;
                        mx[nd] = my[nd] = 0.0;
                        ++nd;
                    }
                    ++cnt[k];
                    mx[k] += qx;
                    my[k] += qy;
                }
            }
            if (covered == 0) continue;
            Vec3 c = Vec3::Zero();
            for (int k = 0; k < nd; ++k)
                c += cnt[k] * shade(fid[k], mx[k] / cnt[k], my[k] / cnt[k]);
            blend(img, X, Y, c / covered, static_cast<double>(covered) / n_ss);
        }
    }
    report(1.0);
}

}  // namespace render_detail

Image render(const Mesh& mesh, const RenderOptions& options) {
    using namespace render_detail;
    check_options(options);
    if (mesh.num_faces() == 0 || mesh.num_vertices() == 0)
        fail<InvalidArgument>("render: the mesh is empty (no faces to draw)");
    for (const Face& f : mesh.faces())
        if (f[0] >= mesh.num_vertices() || f[1] >= mesh.num_vertices() ||
            f[2] >= mesh.num_vertices())
            fail<InvalidArgument>("render: a face refers to a vertex beyond the ",
                                  mesh.num_vertices(), " vertices");
    const bool by_property = !options.color_property.empty();
    std::optional<ColorScale> scale;
    if (by_property && !is_rgb_attribute(mesh, options.color_property)) {
        std::vector<double> values = property_values(mesh, options.color_property);
        const Attribute& a = mesh.attribute(options.color_property);
        scale =
            make_color_scale(options.color_property, a.width == 1 ? a.type : ScalarType::Float64,
                             values, options.colormap, options.range);
    }
    const SurfaceColors colors = surface_colors(mesh, options, scale ? &*scale : nullptr);
    const RenderLayout layout = render_layout(options, options.colorbar && scale.has_value());
    Image img = blank_figure(options);
    const Camera cam =
        options.camera ? *options.camera : fit_camera(mesh, options.view, options.projection);
    draw_mesh(img, layout.view, mesh, colors, cam, options, 0.0, 0.98);
    const bool want_text = options.text && (layout.title.height > 0 || layout.colorbar.width > 0);
    std::unique_ptr<Font> font = want_text ? Font::open(options.font, options.log) : nullptr;
    const Vec3 ink = ink_for(options.background);
    draw_title_and_colorbar(img, layout, options.title, scale ? &*scale : nullptr, font.get(),
                            options.width, options.height, ink);
    if (options.progress && !options.progress(1.0, "render")) fail<Cancelled>("render: cancelled");
    return img;
}

}  // namespace molmra
