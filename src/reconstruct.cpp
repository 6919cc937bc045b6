#include <omp.h>

#include <algorithm>
#include <cmath>
#include <molmra/error.hpp>
#include <molmra/reconstruct.hpp>
#include <span>
#include <type_traits>

#include "synthesis.hpp"
#include "threads.hpp"

namespace molmra {

std::vector<double> lowpass_gains(int num_levels, int L) {
    if (L < 0 || L > num_levels)
        fail<InvalidArgument>("low-pass level ", L, " is outside 0..", num_levels);
    std::vector<double> g(num_levels, 1.0);
    for (int k = 0; k < std::min(L, num_levels); ++k) g[k] = 0.0;
    return g;
}

std::vector<double> highpass_gains(int num_levels, int L) {
    if (L < 0 || L > num_levels)
        fail<InvalidArgument>("high-pass level ", L, " is outside 0..", num_levels);
    std::vector<double> g(num_levels, 1.0);
    for (int k = L + 1; k < num_levels; ++k) g[k] = 0.0;
    return g;
}

std::vector<double> band_gains(int num_levels, int A, int B) {
    if (A < 0 || B < A || B > num_levels)
        fail<InvalidArgument>("band ", A, ":", B, " is not within 0..", num_levels);
    std::vector<double> g(num_levels, 0.0);
    for (int k = A; k <= std::min(B, num_levels - 1); ++k) g[k] = 1.0;
    return g;
}

namespace detail {

// Loops shorter than this run on one thread: spawning threads costs more than it saves.
constexpr std::ptrdiff_t kParallelMin = 16384;

std::vector<char> filter_mask(const Hierarchy& h, const std::vector<std::string>& names) {
    std::vector<char> mask(h.num_components(), 0);
    std::vector<std::string> use = names;
    if (use.empty()) use.push_back("position");
    for (const std::string& name : use) {
        const int off = h.component_offset(name);
        int width = 0;
        for (const auto& a : h.attributes)
            if (a.name == name) width = a.width;
        for (int c = 0; c < width; ++c) mask[off + c] = 1;
    }
    return mask;
}

std::vector<double> detail_norms(std::span<const double> details, int nc, int off, int width) {
    const std::size_t rows = details.size() / static_cast<std::size_t>(nc);
    std::vector<double> out(rows);
    for (std::size_t i = 0; i < rows; ++i) {
        const double* d = details.data() + i * nc + off;
        double s = 0.0;
        for (int c = 0; c < width; ++c) s += d[c] * d[c];
        out[i] = std::sqrt(s);
    }
    return out;
}

double median(std::vector<double> x) {
    if (x.empty()) return 0.0;
    const auto mid = x.begin() + static_cast<std::ptrdiff_t>(x.size() / 2);
    std::nth_element(x.begin(), mid, x.end());
    return *mid;
}

// Soft-threshold of the details of every filtered attribute, in a copy.
std::vector<std::vector<double>> denoised_details(const Hierarchy& h, const std::vector<char>& mask,
                                                  double threshold) {
    const int nc = h.num_components();
    std::vector<std::vector<double>> out(h.levels.size());
    for (std::size_t k = 0; k < h.levels.size(); ++k)
        out[k].assign(h.levels[k].details.begin(), h.levels[k].details.end());
    if (h.levels.empty()) return out;
    const bool automatic = threshold < 0.0;
    int off = 0;
    for (const auto& a : h.attributes) {
        const int w = a.width;
        if (mask[off]) {
            // auto: sigma = median |d| / 0.6745 over the finest level
            const double T =
                automatic ? median(detail_norms(out[0], nc, off, w)) / 0.6745 : threshold;
            for (auto& d : out) {
                const std::vector<double> mags = detail_norms(d, nc, off, w);
                // With auto, only noise-dominated levels (median detail below the threshold)
                // are thresholded: soft shrinkage of the large coarse details would bias the shape.
                if (automatic && median(mags) > T) continue;
                for (std::size_t i = 0; i < mags.size(); ++i) {
                    const double f = mags[i] > T ? (1.0 - T / mags[i]) : 0.0;
                    for (int c = 0; c < w; ++c) d[i * nc + off + c] *= f;
                }
            }
        }
        off += w;
    }
    return out;
}

void synthesize(const Hierarchy& h, const SynthesisOptions& opt, Buffer<double>& values) {
    const int nc = h.num_components();
    const int K = h.num_levels();
    if (opt.level < 0 || opt.level > K)
        fail<InvalidArgument>("level ", opt.level, " is outside 0..", K);
    const int threads = detail::thread_count(opt.threads);
    values.resize(static_cast<std::size_t>(h.num_vertices) * nc);
    std::fill(values.begin(), values.end(), 0.0);
    for (std::size_t i = 0; i < h.base_vertices.size(); ++i)
        std::copy_n(h.base_values.begin() + static_cast<std::ptrdiff_t>(i * nc), nc,
                    values.begin() + static_cast<std::ptrdiff_t>(h.base_vertices[i]) * nc);
    Buffer<double> tmp;
    std::vector<double> gain(nc, 1.0);
    Buffer<std::uint8_t> mark(h.num_vertices, 0);
    Buffer<Index> new_rows, old_rows;
    // The levels grow from the base down: size the scratch for the finest one at once
    // (growing mapped blocks level by level would map, fault and copy them again each time).
    if (opt.level < K) {
        const std::size_t most = h.levels[opt.level].rows.size();
        new_rows.reserve(most);
        old_rows.reserve(most);
        tmp.reserve(most * static_cast<std::size_t>(nc));
    }
    for (int k = K - 1; k >= opt.level; --k) {
        const Level& L = h.levels[k];
        const double* details = opt.details ? (*opt.details)[k].data() : L.details.data();
        const double gk = k < static_cast<int>(opt.gains.size()) ? opt.gains[k] : 1.0;
        for (int c = 0; c < nc; ++c) gain[c] = opt.mask.empty() || opt.mask[c] ? gk : 1.0;
        const std::ptrdiff_t nrows = static_cast<std::ptrdiff_t>(L.rows.size());
        // Rows of the removed vertices (phase 1) and of the survivors (phase 2).
        for (Index v : L.removed) mark[v] = 1;
        new_rows.clear();
        old_rows.clear();
        for (std::ptrdiff_t i = 0; i < nrows; ++i)
            (mark[L.rows[i]] ? new_rows : old_rows).push_back(static_cast<Index>(i));
        for (Index v : L.removed) mark[v] = 0;
        const std::ptrdiff_t nnew = static_cast<std::ptrdiff_t>(new_rows.size());
        const std::ptrdiff_t nold = static_cast<std::ptrdiff_t>(old_rows.size());
        double* val = values.data();
        const double* g = gain.data();
        // f = g d_i + sum_j w_ij f_j; the common widths get a fixed-size inner loop.
        auto relax_n = [&](auto width, std::ptrdiff_t i, double* f) {
            constexpr int W = decltype(width)::value;
            const int n = W > 0 ? W : nc;
            const double* d = details + static_cast<std::size_t>(i) * n;
            for (int c = 0; c < n; ++c) f[c] = g[c] * d[c];
            for (std::uint32_t j = L.offsets[i]; j < L.offsets[i + 1]; ++j) {
                const double w = L.weights[j];
                const double* fj = val + static_cast<std::size_t>(L.ring[j]) * n;
                for (int c = 0; c < n; ++c) f[c] += w * fj[c];
            }
        };
        auto relax = [&](std::ptrdiff_t i, double* f) {
            switch (nc) {
                case 3:
                    relax_n(std::integral_constant<int, 3>{}, i, f);
                    break;
                case 4:
                    relax_n(std::integral_constant<int, 4>{}, i, f);
                    break;
                case 5:
                    relax_n(std::integral_constant<int, 5>{}, i, f);
                    break;
                case 6:
                    relax_n(std::integral_constant<int, 6>{}, i, f);
                    break;
                default:
                    relax_n(std::integral_constant<int, 0>{}, i, f);
                    break;
            }
        };
        // New vertices first: their rings hold survivors only.
#pragma omp parallel for schedule(static) num_threads(threads) if (nrows > kParallelMin)
        for (std::ptrdiff_t t = 0; t < nnew; ++t) {
            const Index i = new_rows[t];
            relax(i, val + static_cast<std::size_t>(L.rows[i]) * nc);
        }
        // Then the survivors, from their rings (now including the new vertices).
        tmp.resize(static_cast<std::size_t>(nold) * nc);
        double* tp = tmp.data();
#pragma omp parallel for schedule(static) num_threads(threads) if (nrows > kParallelMin)
        for (std::ptrdiff_t t = 0; t < nold; ++t)
            relax(old_rows[t], tp + static_cast<std::size_t>(t) * nc);
#pragma omp parallel for schedule(static) num_threads(threads) if (nrows > kParallelMin)
        for (std::ptrdiff_t t = 0; t < nold; ++t)
            std::copy_n(tp + static_cast<std::size_t>(t) * nc, nc,
                        val + static_cast<std::size_t>(L.rows[old_rows[t]]) * nc);
        if (opt.progress &&
            !opt.progress(static_cast<double>(K - k) / std::max(1, K - opt.level), "reconstruct"))
            fail<Cancelled>("reconstruct: cancelled");
    }
}

std::vector<Face> level_faces(const Hierarchy& h, int k) {
    if (k == h.num_levels()) return h.base_faces;
    const Level& L = h.levels[k];
    std::vector<Face> faces;
    faces.reserve(L.ring.size() / 3 + 4);
    for (std::size_t i = 0; i < L.rows.size(); ++i) {
        const Index v = L.rows[i];
        const std::uint32_t b = L.offsets[i], e = L.offsets[i + 1];
        const std::uint32_t n = e - b;
        const std::uint32_t pairs = L.closed[i] ? n : (n > 0 ? n - 1 : 0);
        for (std::uint32_t j = 0; j < pairs; ++j) {
            const Index a = L.ring[b + j], c = L.ring[b + (j + 1) % n];
            if (v < a && v < c) faces.push_back({v, a, c});
        }
    }
    return faces;
}

Mesh make_level_mesh(const Hierarchy& h, int k, const Buffer<double>& values) {
    const int nc = h.num_components();
    // rows and base vertices are increasing
    const std::span<const Index> sorted = k == h.num_levels()
                                              ? std::span<const Index>(h.base_vertices)
                                              : std::span<const Index>(h.levels[k].rows);
    const bool identity = sorted.size() == h.num_vertices;  // M^0: vertices 0..n-1
    std::vector<Index> map;
    if (!identity) {
        map.assign(h.num_vertices, kInvalid);
        for (std::size_t i = 0; i < sorted.size(); ++i) map[sorted[i]] = static_cast<Index>(i);
    }
    Mesh m;
    for (std::size_t a = 1; a < h.attributes.size(); ++a)
        m.add_attribute(h.attributes[a].name, h.attributes[a].width, h.attributes[a].type);
    m.attributes()[0].type = h.attributes[0].type;
    m.resize_vertices(static_cast<Index>(sorted.size()));
    int off = 0;
    for (auto& a : m.attributes()) {
        for (std::size_t i = 0; i < sorted.size(); ++i)
            for (int c = 0; c < a.width; ++c)
                a.data[i * a.width + c] =
                    values[static_cast<std::size_t>(sorted[i]) * nc + off + c];
        off += a.width;
    }
    std::vector<Face> faces = level_faces(h, k);
    if (!identity)
        for (Face& f : faces)
            for (Index& c : f) c = map[c];
    m.faces() = std::move(faces);
    return m;
}

}  // namespace detail

Mesh reconstruct(const Hierarchy& h, const ReconstructOptions& options) {
    const int K = h.num_levels();
    if (options.level < 0 || options.level > K)
        fail<InvalidArgument>("reconstruct: level ", options.level, " is outside 0..", K);
    for (double g : options.gains)
        if (!std::isfinite(g)) fail<InvalidArgument>("reconstruct: gains must be finite");
    detail::SynthesisOptions so;
    so.level = options.level;
    so.gains = options.gains;
    so.threads = options.threads;
    so.progress = options.progress;
    so.mask = detail::filter_mask(h, options.filter_attributes);
    std::vector<std::vector<double>> denoised;
    if (options.denoise) {
        denoised = detail::denoised_details(h, so.mask, options.denoise->threshold);
        so.details = &denoised;
    }
    Buffer<double> values;
    detail::synthesize(h, so, values);
    return detail::make_level_mesh(h, options.level, values);
}

}  // namespace molmra
