// Panels of a hierarchy: levels, low-pass and high-pass filters, detail maps, one camera and
// one colour scale for all.
#include <algorithm>
#include <cmath>
#include <memory>
#include <molmra/error.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/render.hpp>

#include "io_detail.hpp"
#include "render_detail.hpp"

namespace molmra {

namespace {

struct Panel {
    std::shared_ptr<const Mesh> mesh;
    std::vector<double> values;        // per vertex of mesh (colour property), may be empty
    std::vector<double> scale_values;  // the values that set the default range
    std::string caption;
};

std::string attribute_list(const Hierarchy& h) {
    std::string s;
    for (const auto& a : h.attributes) s += (s.empty() ? "" : ", ") + a.name;
    return s;
}

}  // namespace

std::string_view to_string(PanelKind k) {
    switch (k) {
        case PanelKind::Levels:
            return "levels";
        case PanelKind::Lowpass:
            return "lowpass";
        case PanelKind::Highpass:
            return "highpass";
        case PanelKind::Details:
            return "details";
    }
    return "?";
}

PanelSpec parse_panel_spec(std::string_view s) {
    const auto colon = s.find(':');
    const std::string bad = "bad panels '" + std::string(s) +
                            "' (expected KIND:V1,V2,... with KIND levels, lowpass, highpass or "
                            "details, e.g. levels:1,4,6,9)";
    if (colon == std::string_view::npos) fail<InvalidArgument>(bad);
    const std::string_view kind = s.substr(0, colon);
    PanelSpec spec;
    if (kind == "levels") {
        spec.kind = PanelKind::Levels;
    } else if (kind == "lowpass") {
        spec.kind = PanelKind::Lowpass;
    } else if (kind == "highpass") {
        spec.kind = PanelKind::Highpass;
    } else if (kind == "details") {
        spec.kind = PanelKind::Details;
    } else {
        fail<InvalidArgument>(bad);
    }
    std::string_view rest = s.substr(colon + 1);
    while (true) {
        const auto comma = rest.find(',');
        long long v = -1;
        if (io_detail::parse_int(rest.substr(0, comma), v) != io_detail::NumStatus::Ok || v < 0 ||
            v > 1000000)
            fail<InvalidArgument>(bad);
        spec.values.push_back(static_cast<int>(v));
        if (comma == std::string_view::npos) break;
        rest = rest.substr(comma + 1);
    }
    if (spec.values.size() > 64) fail<InvalidArgument>("panels: at most 64 panels");
    return spec;
}

Image render_panels(const Hierarchy& h, const PanelSpec& spec, const RenderOptions& o) {
    using namespace render_detail;
    check_options(o);
    const int K = h.num_levels();
    const int n = static_cast<int>(spec.values.size());
    if (n < 1 || n > 64)
        fail<InvalidArgument>("panels: ", n, " panels requested (1 to 64 are possible)");
    const int max_value = spec.kind == PanelKind::Details ? K - 1 : K;
    for (int v : spec.values)
        if (v < 0 || v > max_value)
            fail<InvalidArgument>("panels ", to_string(spec.kind), ": value ", v, " is outside 0..",
                                  max_value, " (the hierarchy has ", K, " detail levels)");
    const bool details = spec.kind == PanelKind::Details;
    const std::string attr = details && o.color_property.empty() ? "position" : o.color_property;
    bool rgb = false;
    int attr_index = -1;
    if (!attr.empty()) {
        for (std::size_t a = 0; a < h.attributes.size(); ++a)
            if (h.attributes[a].name == attr) attr_index = static_cast<int>(a);
        if (attr_index < 0)
            fail<InvalidArgument>("no vertex property '", attr,
                                  "' in the hierarchy (available: ", attribute_list(h), ")");
        const AttributeInfo& info = h.attributes[attr_index];
        rgb = !details && attr == "color" && (info.width == 3 || info.width == 4) &&
              info.type != ScalarType::Float32 && info.type != ScalarType::Float64;
    }
    auto report = [&](double f) {
        if (o.progress && !o.progress(f, "panels")) fail<Cancelled>("render: cancelled");
    };

    // The meshes and values of every panel.
    ReconstructOptions exact;
    exact.threads = o.threads;
    std::shared_ptr<const Mesh> finest;
    auto get_finest = [&]() {
        if (!finest) finest = std::make_shared<const Mesh>(reconstruct(h, exact));
        return finest;
    };
    std::vector<Panel> panels(n);
    for (int i = 0; i < n; ++i) {
        report(0.5 * i / n);
        const int v = spec.values[i];
        Panel& p = panels[i];
        switch (spec.kind) {
            case PanelKind::Levels: {
                if (v == 0) {
                    p.mesh = get_finest();
                } else {
                    ReconstructOptions r = exact;
                    r.level = v;
                    p.mesh = std::make_shared<const Mesh>(reconstruct(h, r));
                }
                p.caption = "level " + std::to_string(v) + " (" +
                            thousands(p.mesh->num_vertices()) + " vertices)";
                break;
            }
            case PanelKind::Lowpass:
            case PanelKind::Highpass: {
                ReconstructOptions r = exact;
                const bool low = spec.kind == PanelKind::Lowpass;
                r.gains = low ? lowpass_gains(K, v) : highpass_gains(K, v);
                r.filter_attributes = {"position"};
                if (!attr.empty() && attr != "position") r.filter_attributes.push_back(attr);
                p.mesh = std::make_shared<const Mesh>(reconstruct(h, r));
                p.caption =
                    std::string(low ? "low-pass" : "high-pass") + " L = " + std::to_string(v);
                break;
            }
            case PanelKind::Details: {
                p.mesh = get_finest();
                p.values = std::move(detail_magnitudes(h, v)[attr_index]);
                const Level& L = h.levels[v];
                p.scale_values.reserve(L.rows.size());
                for (Index r : L.rows) p.scale_values.push_back(p.values[r]);
                p.caption = "details of level " + std::to_string(v) + " (" +
                            thousands(h.level_vertices(v)) + " vertices)";
                break;
            }
        }
        if (!details && !attr.empty() && !rgb) {
            p.values = property_values(*p.mesh, attr);
            p.scale_values = p.values;
        }
    }

    // One colour scale for all panels.
    std::optional<ColorScale> scale;
    if (!attr.empty() && !rgb) {
        std::vector<double> all;
        for (const Panel& p : panels)
            all.insert(all.end(), p.scale_values.begin(), p.scale_values.end());
        const AttributeInfo& info = h.attributes[attr_index];
        const ScalarType type = details || info.width != 1 ? ScalarType::Float64 : info.type;
        scale =
            make_color_scale(details ? "|d " + attr + "|" : attr, type, all, o.colormap, o.range);
    }

    const RenderLayout layout = render_layout(o, o.colorbar && scale.has_value());
    Image img = blank_figure(o);
    const Camera cam = o.camera ? *o.camera : fit_camera(*get_finest(), o.view, o.projection);
    const int cols = n <= 3 ? n : static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
    const int rows = (n + cols - 1) / cols;
    const Rect grid = layout.view;
    const double cw = grid.width / static_cast<double>(cols);
    const double ch = grid.height / static_cast<double>(rows);
    const int caption_h = o.text ? std::clamp(static_cast<int>(std::lround(ch * 0.09)), 14, 48) : 0;
    const bool want_text = o.text;
    std::unique_ptr<Font> font = want_text ? Font::open(o.font, o.log) : nullptr;
    const Vec3 ink = ink_for(o.background);
    RenderOptions inner = o;
    inner.progress = nullptr;
    for (int i = 0; i < n; ++i) {
        const int r = i / cols, c = i % cols;
        const int x0 = grid.x + static_cast<int>(std::lround(c * cw));
        const int x1 = grid.x + static_cast<int>(std::lround((c + 1) * cw));
        const int y0 = grid.y + static_cast<int>(std::lround(r * ch));
        const int y1 = grid.y + static_cast<int>(std::lround((r + 1) * ch));
        const int pad = 2;
        const Rect view{x0 + pad, y0 + pad, std::max(1, x1 - x0 - 2 * pad),
                        std::max(1, y1 - y0 - 2 * pad - caption_h)};
        const Panel& p = panels[i];
        SurfaceColors colors;
        colors.uniform = {static_cast<float>(o.surface_color[0]),
                          static_cast<float>(o.surface_color[1]),
                          static_cast<float>(o.surface_color[2])};
        if (rgb) {
            RenderOptions ro = o;
            ro.color_property = attr;
            colors = surface_colors(*p.mesh, ro, nullptr);
        } else if (scale) {
            colors.rgb.resize(p.values.size());
            for (std::size_t v = 0; v < p.values.size(); ++v) {
                const Vec3 col = scale->color(p.values[v]);
                colors.rgb[v] = {static_cast<float>(col[0]), static_cast<float>(col[1]),
                                 static_cast<float>(col[2])};
            }
            colors.nearest = scale->colormap == Colormap::Categorical;
        }
        draw_mesh(img, view, *p.mesh, colors, cam, inner);
        if (font && caption_h > 0)
            font->draw(img, p.caption, (x0 + x1) / 2.0, y1 - pad - caption_h * 0.3,
                       std::max(9, static_cast<int>(std::lround(caption_h * 0.6))), ink,
                       Anchor::Middle);
        report(0.5 + 0.5 * (i + 1) / n);
    }
    draw_title_and_colorbar(img, layout, o.title, scale ? &*scale : nullptr, font.get(), o.width,
                            o.height, ink);
    return img;
}

}  // namespace molmra
