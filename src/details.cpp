#include <molmra/error.hpp>
#include <molmra/reconstruct.hpp>

#include <cmath>

#include "synthesis.hpp"

namespace molmra {

Mesh detail_map(const Hierarchy& h, int k, const ReconstructOptions& options) {
    const int K = h.num_levels();
    if (k < 0 || k >= K) fail<InvalidArgument>("details: level ", k, " is outside 0..", K - 1, " (the hierarchy has ", K, " detail levels)");
    detail::SynthesisOptions so;
    so.level = 0;
    so.threads = options.threads;
    so.progress = options.progress;
    std::vector<double> values;
    detail::synthesize(h, so, values);
    Mesh m = detail::make_level_mesh(h, 0, values);
    const int nc = h.num_components();
    const Level& L = h.levels[k];
    int off = 0;
    for (const auto& a : h.attributes) {
        Attribute& out = m.add_attribute("detail_" + a.name, 1, ScalarType::Float32);
        for (std::size_t i = 0; i < L.rows.size(); ++i) {
            double s = 0.0;
            for (int c = 0; c < a.width; ++c) {
                const double d = L.details[i * nc + off + c];
                s += d * d;
            }
            out.data[L.rows[i]] = std::sqrt(s);  // M^0 vertices are numbered as in the hierarchy
        }
        off += a.width;
    }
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
