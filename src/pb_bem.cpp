// Boundary element solver of the linearised Poisson-Boltzmann equation (see pb_bem.hpp and
// docs/properties_electrostatics.md).
//
// Unknowns at the N boundary vertices: phi (potential) and h (inner normal derivative).
// With G_L = 1/(4 pi r), G_Y = exp(-kappa r)/(4 pi r), eps = eps_out/eps_in and the
// operators V (single layer), K (double layer, normal derivative at y), K' (normal derivative
// at x) and W (both), Juffer's equations are
//   (1 + eps)/2 phi + (K_L - eps K_Y) phi - (V_L - V_Y) h = phi_c,
//   (1 + 1/eps)/2 h - (K'_L - K'_Y/eps) h + (W_L - W_Y) phi = d phi_c / dn,
// with phi_c the Coulomb potential of the charges in eps_in. The kernel differences are at
// most weakly singular; collocation at the vertices with vertex-area weights leaves out the
// self term except for analytic integrals over a flat disc of the vertex's area.
#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <molmra/error.hpp>
#include <molmra/pb_bem.hpp>
#include <molmra/surface.hpp>
#include <string>
#include <unordered_map>
#include <vector>

#include "charges_detail.hpp"
#include "threads.hpp"

namespace molmra {

namespace {

using ArrF = Eigen::Array<float, Eigen::Dynamic, 1>;
using MapF = Eigen::Map<const ArrF>;
constexpr Eigen::Index kChunk = 256;  // sources per vectorised pass (scratch stays in L1)

}  // namespace

// Boundary vertices in structure-of-arrays float form, relative to their centroid (which
// keeps the float differences exact enough), with the quadrature weights w_j / (4 pi).
struct BemSolution::Sources {
    std::vector<float> x, y, z, nx, ny, nz, w;
    Vec3 origin = Vec3::Zero();
};

namespace {

void check_options(const BemOptions& o) {
    auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
    if (!positive(o.solute_dielectric) || !positive(o.solvent_dielectric))
        fail<InvalidArgument>("bem: the dielectrics must be finite and > 0 (got ",
                              o.solute_dielectric, ", ", o.solvent_dielectric, ")");
    if (!std::isfinite(o.ionic_strength) || o.ionic_strength < 0.0)
        fail<InvalidArgument>("bem: ionic strength ", o.ionic_strength, " must be >= 0");
    if (!positive(o.temperature))
        fail<InvalidArgument>("bem: temperature ", o.temperature, " must be > 0");
    if (!(o.tolerance > 0.0 && o.tolerance <= 0.1))
        fail<InvalidArgument>("bem: tolerance ", o.tolerance, " must be in (0, 0.1]");
    if (o.max_iterations < 1)
        fail<InvalidArgument>("bem: max_iterations ", o.max_iterations, " must be >= 1");
    if (o.max_boundary_vertices < 4)
        fail<InvalidArgument>("bem: max_boundary_vertices ", o.max_boundary_vertices,
                              " must be >= 4");
}

// Nearest boundary vertex within a radius, through a uniform grid hash.
class NearestVertex {
public:
    NearestVertex(const std::vector<Vec3>& x, double cell) : x_(x), cell_(cell) {
        for (std::size_t i = 0; i < x.size(); ++i) cells_[key(x[i])].push_back(i);
    }
    // Index of the nearest vertex within sqrt(r2) of @p p (r2 <= cell^2), or x.size().
    std::size_t find(const Vec3& p, double r2) const {
        const long cx = coord(p.x()), cy = coord(p.y()), cz = coord(p.z());
        std::size_t best = x_.size();
        double bd = r2;
        for (long i = cx - 1; i <= cx + 1; ++i)
            for (long j = cy - 1; j <= cy + 1; ++j)
                for (long k = cz - 1; k <= cz + 1; ++k) {
                    const auto it = cells_.find(pack(i, j, k));
                    if (it == cells_.end()) continue;
                    for (std::size_t v : it->second) {
                        const double d = (x_[v] - p).squaredNorm();
                        if (d < bd) {
                            bd = d;
                            best = v;
                        }
                    }
                }
        return best;
    }

private:
    long coord(double v) const { return static_cast<long>(std::floor(v / cell_)); }
    static long long pack(long i, long j, long k) {
        return ((static_cast<long long>(i) & 0x1fffff) << 42) |
               ((static_cast<long long>(j) & 0x1fffff) << 21) |
               (static_cast<long long>(k) & 0x1fffff);
    }
    long long key(const Vec3& p) const { return pack(coord(p.x()), coord(p.y()), coord(p.z())); }
    const std::vector<Vec3>& x_;
    double cell_;
    std::unordered_map<long long, std::vector<std::size_t>> cells_;
};

// Restarted GMRES(m) with Givens rotations on A x = b, A given by @p apply; x holds the
// start and the result. Returns the relative residual; @p iterations counts products.
template <class Apply, class Tick>
double gmres(const Apply& apply, const Eigen::VectorXd& b, Eigen::VectorXd& x, double tol,
             int max_iterations, int& iterations, const Tick& tick) {
    const int m = 150;
    const double bn = b.norm();
    if (bn == 0.0) {
        x.setZero();
        return 0.0;
    }
    iterations = 0;
    double rel = 1.0;
    while (iterations < max_iterations) {
        const Eigen::VectorXd r = b - apply(x);
        const double beta = r.norm();
        rel = beta / bn;
        if (rel <= tol) break;
        Eigen::MatrixXd V(b.size(), m + 1);
        Eigen::MatrixXd H = Eigen::MatrixXd::Zero(m + 1, m);
        Eigen::VectorXd g = Eigen::VectorXd::Zero(m + 1), cs(m), sn(m);
        V.col(0) = r / beta;
        g[0] = beta;
        int k = 0;
        for (; k < m && iterations < max_iterations; ++k) {
            Eigen::VectorXd w = apply(V.col(k));
            ++iterations;
            for (int l = 0; l <= k; ++l) {
                H(l, k) = w.dot(V.col(l));
                w -= H(l, k) * V.col(l);
            }
            H(k + 1, k) = w.norm();
            if (H(k + 1, k) > 0.0) V.col(k + 1) = w / H(k + 1, k);
            for (int l = 0; l < k; ++l) {
                const double t = cs[l] * H(l, k) + sn[l] * H(l + 1, k);
                H(l + 1, k) = -sn[l] * H(l, k) + cs[l] * H(l + 1, k);
                H(l, k) = t;
            }
            const double den = std::hypot(H(k, k), H(k + 1, k));
            cs[k] = den > 0.0 ? H(k, k) / den : 1.0;
            sn[k] = den > 0.0 ? H(k + 1, k) / den : 0.0;
            H(k, k) = den;
            H(k + 1, k) = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] = cs[k] * g[k];
            if (den == 0.0) break;  // breakdown: column k adds nothing, leave it out
            rel = std::abs(g[k + 1]) / bn;
            tick(iterations, rel);
            if (rel <= tol) {
                ++k;
                break;
            }
        }
        // x += V y with H y = g (upper triangular k x k).
        const Eigen::VectorXd y =
            H.topLeftCorner(k, k).triangularView<Eigen::Upper>().solve(g.head(k));
        x += V.leftCols(k) * y;
        if (rel <= tol) {
            rel = (b - apply(x)).norm() / bn;
            if (rel <= tol * 1.5) break;
        }
    }
    return rel;
}

}  // namespace

BemSolution::BemSolution(const Mesh& boundary, const std::vector<Vec3>& positions,
                         const std::vector<double>& charges, const BemOptions& options) {
    check_options(options);
    const auto t0 = std::chrono::steady_clock::now();
    if (boundary.num_vertices() == 0 || boundary.num_faces() == 0)
        fail<InvalidArgument>("bem: the boundary mesh is empty");
    if (static_cast<std::size_t>(boundary.num_vertices()) > options.max_boundary_vertices)
        fail<InvalidArgument>("bem: the boundary has ", boundary.num_vertices(),
                              " vertices, more than max_boundary_vertices (",
                              options.max_boundary_vertices,
                              "): the O(N^2) solver would take hours; use a coarser boundary "
                              "spacing or APBS (--electrostatics apbs)");
    validate(boundary, ValidateOptions{.require_closed = true});
    if (positions.size() != charges.size())
        fail<InvalidArgument>("bem: ", charges.size(), " charges for ", positions.size(),
                              " positions");
    for (std::size_t k = 0; k < charges.size(); ++k) {
        if (!std::isfinite(charges[k]) || !positions[k].allFinite())
            fail<InvalidArgument>("bem: charge ", k, " has a non-finite value or position");
        if (charges[k] == 0.0) continue;
        qpos_.push_back(positions[k]);
        q_.push_back(charges[k]);
    }
    const std::size_t n = boundary.num_vertices();
    threads_ = detail::thread_count(options.threads);
    eps_in_ = options.solute_dielectric;
    const double eps = options.solvent_dielectric / options.solute_dielectric;
    eps_ratio_ = eps;
    kappa_ = options.ionic_strength > 0.0
                 ? 1.0 / debye_length(options.ionic_strength, options.solvent_dielectric,
                                      options.temperature)
                 : 0.0;
    coulomb_ = coulomb_factor(options.temperature);
    x_.resize(n);
    for (std::size_t i = 0; i < n; ++i) x_[i] = boundary.position(static_cast<Index>(i));
    n_ = vertex_normals(boundary);
    w_.assign(n, 0.0);
    double edge_sum = 0.0;
    for (const Face& f : boundary.faces()) {
        const Vec3 a = x_[f[0]], b = x_[f[1]], c = x_[f[2]];
        const double area = 0.5 * (b - a).cross(c - a).norm();
        for (const Index v : f) w_[v] += area / 3.0;
        edge_sum += (b - a).norm() + (c - b).norm() + (a - c).norm();
    }
    const double mean_edge = edge_sum / (3.0 * static_cast<double>(boundary.num_faces()));
    near2_ = mean_edge * mean_edge;
    const double inv4pi = 1.0 / (4.0 * constants::kPi);
    // Self terms: the kernel differences integrated over a flat disc of the vertex's area.
    std::vector<double> s_v(n), s_w(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double r = std::sqrt(w_[i] / constants::kPi);
        s_v[i] = kappa_ > 0.0 ? 0.5 * (r - (1.0 - std::exp(-kappa_ * r)) / kappa_) : 0.0;
        s_w[i] = 0.25 * kappa_ * kappa_ * r;
        w_[i] *= inv4pi;
    }
    report_.boundary_vertices = n;
    report_.charges = q_.size();

    // Right-hand side: phi_c and its normal derivative at the vertices.
    Eigen::VectorXd rhs(2 * n);
    const double cq = coulomb_ / eps_in_;
#pragma omp parallel for schedule(static) num_threads(threads_)
    for (std::size_t i = 0; i < n; ++i) {
        double p = 0.0, d = 0.0;
        for (std::size_t k = 0; k < q_.size(); ++k) {
            const Vec3 r = x_[i] - qpos_[k];
            const double r2 = r.squaredNorm();
            const double ir = 1.0 / std::sqrt(r2);
            p += q_[k] * ir;
            d -= q_[k] * r.dot(n_[i]) * ir * ir * ir;
        }
        rhs[i] = cq * p;
        rhs[n + i] = cq * d;
    }

    // Sources in float, relative to the centroid.
    auto src = std::make_shared<Sources>();
    Sources& s = *src;
    for (const Vec3& p : x_) s.origin += p;
    s.origin /= static_cast<double>(n);
    auto fill = [&](std::vector<float>& v, auto get) {
        v.resize(n);
        for (std::size_t j = 0; j < n; ++j) v[j] = static_cast<float>(get(j));
    };
    fill(s.x, [&](std::size_t j) { return x_[j].x() - s.origin.x(); });
    fill(s.y, [&](std::size_t j) { return x_[j].y() - s.origin.y(); });
    fill(s.z, [&](std::size_t j) { return x_[j].z() - s.origin.z(); });
    fill(s.nx, [&](std::size_t j) { return n_[j].x(); });
    fill(s.ny, [&](std::size_t j) { return n_[j].y(); });
    fill(s.nz, [&](std::size_t j) { return n_[j].z(); });
    fill(s.w, [&](std::size_t j) { return w_[j]; });
    src_ = src;
    const Eigen::Index ni = static_cast<Eigen::Index>(n);
    const float kf = static_cast<float>(kappa_), ef = static_cast<float>(eps);
    const double d1 = 0.5 * (1.0 + eps), d2 = 0.5 * (1.0 + 1.0 / eps);
    std::vector<float> wp(n), wh(n);
    // Per-thread accumulators of the transposed pair terms (each pair is computed once).
    std::vector<std::vector<double>> acc1(threads_, std::vector<double>(n)),
        acc2(threads_, std::vector<double>(n));
    // y = D^-1 A x with D the diagonal (Jacobi scaling of the two blocks). The pair (i, j),
    // i < j, gives target i the source j and target j the source i: d changes sign, so
    // d.n_j and d.n_i swap roles with a minus, and r, exp(-kappa r) and the W kernel are shared.
    auto apply = [&](const Eigen::VectorXd& v) {
        for (std::size_t j = 0; j < n; ++j) {
            wp[j] = static_cast<float>(w_[j] * v[j]);
            wh[j] = static_cast<float>(w_[j] * v[n + j]);
        }
#pragma omp parallel num_threads(threads_)
        {
            const int t = omp_get_thread_num();
            double* a1 = acc1[t].data();
            double* a2 = acc2[t].data();
            std::fill(a1, a1 + n, 0.0);
            std::fill(a2, a2 + n, 0.0);
            // Per-thread scratch: no allocation in the loop.
            ArrF dx(kChunk), dy(kChunk), dz(kChunk), ir(kChunk), kr(kChunk), e(kChunk), ekr(kChunk),
                ka(kChunk), kc(kChunk), dny(kChunk), dnx(kChunk), wk(kChunk);
#pragma omp for schedule(dynamic, 16)
            for (std::size_t i = 0; i < n; ++i) {
                const float px = s.x[i], py = s.y[i], pz = s.z[i];
                const float qx = s.nx[i], qy = s.ny[i], qz = s.nz[i];
                const float pi = wp[i], hi = wh[i];
                double r1 = 0.0, r2 = 0.0;
                for (Eigen::Index b = static_cast<Eigen::Index>(i) + 1; b < ni; b += kChunk) {
                    const Eigen::Index len = std::min(kChunk, ni - b);
                    const MapF X(s.x.data() + b, len), Y(s.y.data() + b, len),
                        Z(s.z.data() + b, len), NX(s.nx.data() + b, len), NY(s.ny.data() + b, len),
                        NZ(s.nz.data() + b, len), P(wp.data() + b, len), Hh(wh.data() + b, len);
                    auto Dx = dx.head(len), Dy = dy.head(len), Dz = dz.head(len);
                    auto Ir = ir.head(len), Kr = kr.head(len), E = e.head(len);
                    auto Ekr = ekr.head(len), Ka = ka.head(len), Kc = kc.head(len),
                         Dny = dny.head(len), Dnx = dnx.head(len), Wk = wk.head(len);
                    Dx = px - X;
                    Dy = py - Y;
                    Dz = pz - Z;
                    Ir = Dx.square() + Dy.square() + Dz.square();  // r^2 first
                    Kr = Ir;
                    Ir = (Kr > 1e-12f).select(Kr.rsqrt(), 0.0f);  // coincident points give 0
                    Kr = kf * Kr * Ir;
                    E = (-Kr).exp();
                    Ekr = E * (1.0f + Kr);
                    Ka = Ir * Ir * Ir;  // 1/r^3
                    Wk = Dx * NX + Dy * NY + Dz * NZ;
                    Dny = Wk;
                    Dnx = Dx * qx + Dy * qy + Dz * qz;
                    Wk = Dnx * Dny * Ka * Ir * Ir * (E * (3.0f + 3.0f * Kr + Kr * Kr) - 3.0f) +
                         (qx * NX + qy * NY + qz * NZ) * Ka * (1.0f - Ekr);
                    Kc = Ka * (1.0f - Ekr / ef);  // K' difference without d.n_x
                    Ka = Ka * (1.0f - ef * Ekr);  // K difference without d.n_y
                    E = Ir * (1.0f - E);          // V difference
                    r1 += (Dny * Ka * P - E * Hh).sum();
                    r2 += (Dnx * Kc * Hh + Wk * P).sum();
                    Eigen::Map<Eigen::ArrayXd>(a1 + b, len) +=
                        (-(Dnx * Ka) * pi - E * hi).cast<double>();
                    Eigen::Map<Eigen::ArrayXd>(a2 + b, len) +=
                        (-(Dny * Kc) * hi + Wk * pi).cast<double>();
                }
                a1[i] += r1;
                a2[i] += r2;
            }
        }
        Eigen::VectorXd y(2 * n);
        for (std::size_t i = 0; i < n; ++i) {
            double r1 = 0.0, r2 = 0.0;
            for (int t = 0; t < threads_; ++t) {
                r1 += acc1[t][i];
                r2 += acc2[t][i];
            }
            y[i] = (d1 * v[i] + r1 - s_v[i] * v[n + i]) / d1;
            y[n + i] = (d2 * v[n + i] + r2 + s_w[i] * v[i]) / d2;
        }
        return y;
    };
    Eigen::VectorXd b(2 * n);
    b.head(n) = rhs.head(n) / d1;
    b.tail(n) = rhs.tail(n) / d2;
    Eigen::VectorXd sol = Eigen::VectorXd::Zero(2 * n);
    if (options.progress && !options.progress(0.0, "bem")) fail<Cancelled>("bem: cancelled");
    // Progress: the larger of the share of the iterations used and the residual's fall on a
    // log scale (1 at the tolerance; GMRES's residual falls about geometrically), never
    // going back.
    double shown = 0.0;
    auto tick = [&](int it, double rel) {
        double f = it / static_cast<double>(options.max_iterations);
        if (rel > 0.0 && rel < 1.0 && options.tolerance < 1.0)
            f = std::max(f, std::log(rel) / std::log(options.tolerance));
        shown = std::max(shown, std::min(0.99, f));
        if (options.progress && !options.progress(shown, "bem")) fail<Cancelled>("bem: cancelled");
    };
    int iterations = 0;
    const double rel =
        gmres(apply, b, sol, options.tolerance, options.max_iterations, iterations, tick);
    report_.iterations = iterations;
    report_.residual = rel;
    if (!(rel <= options.tolerance * 1.5))
        fail<InvalidArgument>("bem: GMRES did not converge in ", options.max_iterations,
                              " iterations (relative residual ", rel, ", tolerance ",
                              options.tolerance,
                              "); is the boundary a closed surface around "
                              "the charges?");
    phi_.assign(sol.data(), sol.data() + n);
    dphi_.assign(sol.data() + n, sol.data() + 2 * n);
    report_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (options.progress) options.progress(1.0, "bem");
    log_message(options.log, LogLevel::Info,
                "bem: " + std::to_string(n) + " boundary vertices, " + std::to_string(q_.size()) +
                    " charges, " + std::to_string(iterations) + " iterations (relative residual " +
                    std::to_string(rel) + "), " + std::to_string(report_.seconds) + " s");
}

std::vector<double> BemSolution::potential(const std::vector<Vec3>& points) const {
    for (std::size_t p = 0; p < points.size(); ++p)
        if (!points[p].allFinite()) fail<InvalidArgument>("bem: point ", p, " is not finite");
    const std::size_t n = x_.size();
    const NearestVertex near(x_, std::sqrt(near2_));
    const Sources& s = *src_;
    std::vector<float> wp(n), wh(n);
    for (std::size_t j = 0; j < n; ++j) {
        wp[j] = static_cast<float>(w_[j] * phi_[j]);
        wh[j] = static_cast<float>(w_[j] * dphi_[j]);
    }
    const Eigen::Index ni = static_cast<Eigen::Index>(n);
    const float kf = static_cast<float>(kappa_), inv_eps = static_cast<float>(1.0 / eps_ratio_);
    std::vector<double> out(points.size());
#pragma omp parallel num_threads(threads_)
    {
        ArrF dx(kChunk), dy(kChunk), dz(kChunk), ir(kChunk), kr(kChunk), e(kChunk), dl(kChunk);
#pragma omp for schedule(dynamic, 64)
        for (std::size_t p = 0; p < points.size(); ++p) {
            const std::size_t v = near.find(points[p], near2_);
            if (v < n) {
                out[p] = phi_[v];
                continue;
            }
            const Vec3 rel = points[p] - s.origin;
            const float px = static_cast<float>(rel.x()), py = static_cast<float>(rel.y()),
                        pz = static_cast<float>(rel.z());
            double ext = 0.0, in = 0.0, solid = 0.0;
            for (Eigen::Index b = 0; b < ni; b += kChunk) {
                const Eigen::Index len = std::min(kChunk, ni - b);
                const MapF X(s.x.data() + b, len), Y(s.y.data() + b, len), Z(s.z.data() + b, len),
                    NX(s.nx.data() + b, len), NY(s.ny.data() + b, len), NZ(s.nz.data() + b, len),
                    P(wp.data() + b, len), H(wh.data() + b, len), W(s.w.data() + b, len);
                auto Dx = dx.head(len), Dy = dy.head(len), Dz = dz.head(len);
                auto Ir = ir.head(len), Kr = kr.head(len), E = e.head(len), Dl = dl.head(len);
                Dx = px - X;
                Dy = py - Y;
                Dz = pz - Z;
                Kr = Dx.square() + Dy.square() + Dz.square();
                Ir = Kr.rsqrt();
                Kr = kf * Kr * Ir;
                E = (-Kr).exp();
                Dl = (Dx * NX + Dy * NY + Dz * NZ) * Ir * Ir * Ir;  // double layer kernel
                ext += (E * (1.0f + Kr) * Dl * P - inv_eps * E * Ir * H).sum();
                in += (Ir * H - Dl * P).sum();
                solid += (Dl * W).sum();
            }
            if (solid < -0.5) {  // inside the boundary: Coulomb sum plus reaction field
                double c = 0.0;
                for (std::size_t k = 0; k < q_.size(); ++k)
                    c += q_[k] / std::max((points[p] - qpos_[k]).norm(), 1e-6);
                out[p] = coulomb_ / eps_in_ * c + in;
            } else {
                out[p] = ext;
            }
        }
    }
    return out;
}

void add_bem_potential_attribute(Mesh& mesh, const Structure& structure, const BemOptions& options,
                                 BemReport* report) {
    check_options(options);
    if (mesh.num_vertices() == 0)
        fail<InvalidArgument>("bem: the mesh has no vertices (structure ", structure.source, ")");
    if (!std::isfinite(options.offset) || std::abs(options.offset) > 100.0)
        fail<InvalidArgument>("bem: offset ", options.offset, " must be finite, |offset| <= 100");
    if (!(options.spacing >= 0.3 && options.spacing <= 3.0))
        fail<InvalidArgument>("bem: boundary spacing ", options.spacing,
                              " must be in [0.3, 3] Angstrom");
    std::vector<double> q;
    const Structure charged = detail::charged_structure(structure, options.charges,
                                                        options.polar_hydrogens, options.log, q);
    SurfaceOptions so;
    so.type = SurfaceType::SES;
    so.probe = options.probe;
    so.spacing = options.spacing;
    so.threads = options.threads;
    const Mesh boundary = surface(structure, so);
    std::vector<Vec3> pos(charged.atoms.size());
    for (std::size_t i = 0; i < pos.size(); ++i) pos[i] = charged.atoms[i].position;
    const BemSolution sol(boundary, pos, q, options);
    std::vector<Vec3> pts(mesh.num_vertices());
    for (Index v = 0; v < mesh.num_vertices(); ++v) pts[v] = mesh.position(v);
    if (options.offset != 0.0) {
        const std::vector<Vec3> nrm = vertex_normals(mesh);
        for (Index v = 0; v < mesh.num_vertices(); ++v) pts[v] += options.offset * nrm[v];
    }
    std::vector<double> phi = sol.potential(pts);
    if (mesh.has_attribute("potential_bem")) mesh.remove_attribute("potential_bem");
    mesh.add_attribute("potential_bem", 1, ScalarType::Float64).data = std::move(phi);
    if (report) *report = sol.report();
}

}  // namespace molmra
