#include <molmra/error.hpp>
#include <molmra/reconstruct.hpp>

#include "synthesis.hpp"

namespace molmra {

std::vector<std::vector<double>> detail_magnitudes(const Hierarchy& h, int k) {
    const int K = h.num_levels();
    if (k < 0 || k >= K)
        fail<InvalidArgument>("details: level ", k, " is outside 0..", K - 1,
                              " (the hierarchy has ", K, " detail levels)");
    const int nc = h.num_components();
    const Level& L = h.levels[k];
    std::vector<std::vector<double>> out;
    int off = 0;
    for (const auto& a : h.attributes) {
        const std::vector<double> norms = detail::detail_norms(L.details, nc, off, a.width);
        std::vector<double>& full = out.emplace_back(h.num_vertices, 0.0);
        for (std::size_t i = 0; i < L.rows.size(); ++i) full[L.rows[i]] = norms[i];
        off += a.width;
    }
    return out;
}

Mesh detail_map(const Hierarchy& h, int k, const ReconstructOptions& options) {
    auto magnitudes = detail_magnitudes(h, k);
    ReconstructOptions exact;
    exact.threads = options.threads;
    exact.progress = options.progress;
    Mesh m = reconstruct(h, exact);  // M^0: vertices numbered as in the hierarchy
    for (std::size_t a = 0; a < h.attributes.size(); ++a)
        m.add_attribute("detail_" + h.attributes[a].name, 1, ScalarType::Float32).data =
            std::move(magnitudes[a]);
    return m;
}

std::vector<LevelStats> level_stats(const Hierarchy& h) {
    std::vector<LevelStats> out;
    const int nc = h.num_components();
    for (int k = 0; k < h.num_levels(); ++k) {
        const Level& L = h.levels[k];
        LevelStats s;
        s.level = k;
        s.vertices = static_cast<Index>(L.rows.size());
        s.removed = static_cast<Index>(L.removed.size());
        for (std::size_t i = 0; i < L.rows.size(); ++i)
            if (L.scheme[i] != static_cast<std::uint8_t>(h.weights)) ++s.fallback_rows;
        int off = 0;
        for (const auto& a : h.attributes) {
            double e = 0.0;
            for (std::size_t i = 0; i < L.rows.size(); ++i)
                for (int c = 0; c < a.width; ++c) {
                    const double d = L.details[i * nc + off + c];
                    e += d * d;
                }
            s.energy.push_back(e);
            off += a.width;
        }
        out.push_back(std::move(s));
    }
    LevelStats base;
    base.level = h.num_levels();
    base.vertices = static_cast<Index>(h.base_vertices.size());
    base.energy.assign(h.attributes.size(), 0.0);
    out.push_back(base);
    return out;
}

}  // namespace molmra
