// The software renderer, panels, PNG output and the plots.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/plot.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/render.hpp>
#include <molmra/shapes.hpp>
#include <set>
#include <string>
#include <vector>

#include "test_util.hpp"

using namespace molmra;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Small, text-free, unlit renders: colours are exactly the colour map's.
RenderOptions flat_options(int w = 400, int h = 300) {
    RenderOptions o;
    o.width = w;
    o.height = h;
    o.text = false;
    o.lighting = Lighting{1.0, 0.0, 0.0, 0.0, 1.0};
    return o;
}

Mesh with_property(Mesh m, const std::string& name, double value) {
    Attribute& a = m.add_attribute(name);
    for (double& x : a.data) x = value;
    return m;
}

Mesh translated(Mesh m, const Vec3& t) {
    for (Index v = 0; v < m.num_vertices(); ++v) m.set_position(v, m.position(v) + t);
    return m;
}

std::array<int, 3> rgb(const Image& img, int x, int y) {
    const std::uint8_t* p = img.at(x, y);
    return {p[0], p[1], p[2]};
}

std::array<int, 3> to8(const Vec3& c) {
    return {static_cast<int>(std::lround(c[0] * 255)), static_cast<int>(std::lround(c[1] * 255)),
            static_cast<int>(std::lround(c[2] * 255))};
}

void expect_near_rgb(const std::array<int, 3>& a, const std::array<int, 3>& b, int tol) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(a[k], b[k], tol) << "channel " << k;
}

bool is_background(const Image& img, int x, int y, const std::array<int, 3>& bg) {
    return rgb(img, x, y) == bg;
}

// Connected regions (4-neighbours) of pixels that differ from @p bg.
int count_regions(const Image& img, const std::array<int, 3>& bg) {
    std::vector<char> seen(static_cast<std::size_t>(img.width) * img.height, 0);
    int regions = 0;
    std::vector<std::pair<int, int>> stack;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            if (seen[y * img.width + x] || is_background(img, x, y, bg)) continue;
            ++regions;
            stack.push_back({x, y});
            seen[y * img.width + x] = 1;
            while (!stack.empty()) {
                const auto [cx, cy] = stack.back();
                stack.pop_back();
                const int nx[4] = {cx + 1, cx - 1, cx, cx}, ny[4] = {cy, cy, cy + 1, cy - 1};
                for (int k = 0; k < 4; ++k) {
                    if (nx[k] < 0 || ny[k] < 0 || nx[k] >= img.width || ny[k] >= img.height)
                        continue;
                    char& s = seen[ny[k] * img.width + nx[k]];
                    if (s || is_background(img, nx[k], ny[k], bg)) continue;
                    s = 1;
                    stack.push_back({nx[k], ny[k]});
                }
            }
        }
    return regions;
}

std::size_t count(const std::string& s, const std::string& what) {
    std::size_t n = 0;
    for (auto p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
    return n;
}

const Hierarchy& test_hierarchy() {
    static const Hierarchy h = [] {
        Mesh m = make_blob(4, 3, 10.0);
        test::add_test_attributes(m);
        return decompose(m, {});
    }();
    return h;
}

}  // namespace

TEST(RenderCamera, NamedViews) {
    const Camera front = make_camera(Vec3::Zero(), 1.0, parse_view("front"));
    EXPECT_NEAR((front.forward - Vec3(0, 0, -1)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((front.up - Vec3(0, 1, 0)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((front.right - Vec3(1, 0, 0)).norm(), 0.0, 1e-12);
    const Camera top = make_camera(Vec3::Zero(), 1.0, parse_view("top"));
    EXPECT_NEAR((top.forward - Vec3(0, -1, 0)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((top.up - Vec3(0, 0, -1)).norm(), 0.0, 1e-12);
    const Camera right = make_camera(Vec3::Zero(), 1.0, parse_view("right"));
    EXPECT_NEAR((right.forward - Vec3(-1, 0, 0)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((right.right - Vec3(0, 0, -1)).norm(), 0.0, 1e-12);
    const View v = parse_view(" 30, -45 ");
    EXPECT_DOUBLE_EQ(v.azimuth, 30.0);
    EXPECT_DOUBLE_EQ(v.elevation, -45.0);
    EXPECT_THROW(parse_view("sideways"), InvalidArgument);
    EXPECT_THROW(parse_view("30,100"), InvalidArgument);
    EXPECT_THROW(parse_view("30,x"), InvalidArgument);
    EXPECT_THROW(fit_camera(Mesh{}), InvalidArgument);
}

// A sphere seen front-on covers pi r^2 pixels, r the projected radius (coverage measured by
// the alpha of a transparent background, so anti-aliased edges count their fraction).
TEST(RenderSilhouette, SphereCoverage) {
    const Mesh sphere = make_icosphere(5, 2.0);
    for (Projection proj : {Projection::Orthographic, Projection::Perspective}) {
        RenderOptions o = flat_options(400, 300);
        o.transparent = true;
        o.projection = proj;
        const Image img = render(sphere, o);
        ASSERT_EQ(img.width, 400);
        ASSERT_EQ(img.height, 300);
        const Camera cam = fit_camera(sphere, {}, proj);
        EXPECT_NEAR(cam.radius, 2.0, 1e-9);
        double covered = 0.0, mx = 0.0, my = 0.0;
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                const double a = img.at(x, y)[3] / 255.0;
                covered += a;
                mx += a * (x + 0.5);
                my += a * (y + 0.5);
            }
        const double r = 300 / 2.0 / cam.margin;  // the sphere fills the smaller side
        const double expected = kPi * r * r;
        EXPECT_NEAR(covered / expected, 1.0, 0.01) << "projection " << static_cast<int>(proj);
        EXPECT_NEAR(covered / (400.0 * 300.0), expected / (400.0 * 300.0), 0.005);
        EXPECT_NEAR(mx / covered, 200.0, 0.5);
        EXPECT_NEAR(my / covered, 150.0, 0.5);
    }
}

// Two spheres: where they overlap, the nearer one's colour wins, whatever the face order.
TEST(RenderZBuffer, NearerSphereWins) {
    for (double z : {1.5, -1.5}) {
        const Mesh big = with_property(make_icosphere(4, 1.0), "which", 0.0);
        const Mesh small =
            with_property(translated(make_icosphere(4, 0.5), Vec3(0.4, 0.2, z)), "which", 1.0);
        for (int order = 0; order < 2; ++order) {
            const Mesh m = order == 0 ? merge_meshes(big, small) : merge_meshes(small, big);
            RenderOptions o = flat_options();
            o.color_property = "which";
            o.colormap = Colormap::Gray;
            o.range = std::make_pair(0.0, 1.0);
            o.colorbar = false;
            const Image img = render(m, o);
            const Camera cam = fit_camera(m);
            const Rect view = render_layout(o, false).view;
            const Vec3 c = project_point(cam, view, Vec3(0.4, 0.2, z));
            const Vec3 b = project_point(cam, view, Vec3(-0.6, -0.5, 0.0));
            const int expect_small = z > 0 ? 255 : 0;  // the camera looks from +z
            EXPECT_EQ(rgb(img, static_cast<int>(c[0]), static_cast<int>(c[1]))[0], expect_small)
                << "z " << z << " order " << order;
            EXPECT_EQ(rgb(img, static_cast<int>(b[0]), static_cast<int>(b[1]))[0], 0);
            // The small sphere's whole disc (inside the big one's) is white when in front.
            if (z > 0) {
                const double rpx = project_point(cam, view, Vec3(0.4 + 0.45, 0.2, z))[0] - c[0];
                int white = 0, total = 0;
                for (int dy = -10; dy <= 10; ++dy)
                    for (int dx = -10; dx <= 10; ++dx) {
                        if (dx * dx + dy * dy > 100) continue;
                        const double s = rpx / 10.0;
                        ++total;
                        white += rgb(img, static_cast<int>(c[0] + dx * s),
                                     static_cast<int>(c[1] + dy * s))[0] == 255;
                    }
                EXPECT_EQ(white, total);
            }
        }
    }
}

TEST(RenderColorbar, EndsMatchColormap) {
    Mesh m = make_icosphere(3, 1.0);
    Attribute& a = m.add_attribute("height");
    for (Index v = 0; v < m.num_vertices(); ++v) a.data[v] = m.position(v).y();
    for (Colormap map : {Colormap::Viridis, Colormap::Coolwarm, Colormap::RdBu, Colormap::Gray}) {
        RenderOptions o = flat_options(500, 400);
        o.color_property = "height";
        o.colormap = map;
        o.range = std::make_pair(-0.5, 0.5);
        o.text = true;
        const Image img = render(m, o);
        const Rect bar = render_layout(o, true).colorbar;
        ASSERT_GT(bar.width, 0);
        const int x = bar.x + bar.width / 2;
        expect_near_rgb(rgb(img, x, bar.y + bar.height - 1), to8(colormap_color(map, 0.0)), 1);
        expect_near_rgb(rgb(img, x, bar.y), to8(colormap_color(map, 1.0)), 1);
        // The top of the sphere (y > 0.5) has the top colour of the map (flat lighting).
        const Vec3 top =
            project_point(fit_camera(m), render_layout(o, true).view, Vec3(0.0, 0.9, 0.3));
        expect_near_rgb(rgb(img, static_cast<int>(top[0]), static_cast<int>(top[1])),
                        to8(colormap_color(map, 1.0)), 1);
    }
    // Without a property there is no colour bar: the figure is the view.
    RenderOptions o = flat_options();
    EXPECT_EQ(render_layout(o, false).view.width, o.width);
}

// A property growing linearly along x on a flat patch gives colours monotone along x.
TEST(RenderColor, LinearGradientIsMonotone) {
    Mesh m = make_patch(100, 0.0);
    Attribute& g = m.add_attribute("gx");
    for (Index v = 0; v < m.num_vertices(); ++v) g.data[v] = m.position(v).x() + 10.0;
    for (Colormap map : {Colormap::Viridis, Colormap::Gray}) {
        RenderOptions o;  // default lighting: constant on a flat face-on patch
        o.width = 400;
        o.height = 300;
        o.text = false;
        o.colorbar = false;
        o.color_property = "gx";
        o.colormap = map;
        const Image img = render(m, o);
        const Camera cam = fit_camera(m);
        const Rect view = render_layout(o, false).view;
        const int x0 = static_cast<int>(project_point(cam, view, Vec3(-3.0, 0, 0))[0]);
        const int x1 = static_cast<int>(project_point(cam, view, Vec3(3.0, 0, 0))[0]);
        const int y = img.height / 2;
        int prev = -1;
        for (int x = x0; x <= x1; ++x) {
            const int gch = rgb(img, x, y)[1];  // green grows along viridis and gray
            EXPECT_GE(gch, prev) << "x " << x;
            prev = gch;
        }
        EXPECT_GT(rgb(img, x1, y)[1] - rgb(img, x0, y)[1], 120);
    }
    // Auto: the range of x straddles zero, so the map is diverging: blue left, red right.
    m.add_attribute("x").data = std::vector<double>(m.num_vertices());
    for (Index v = 0; v < m.num_vertices(); ++v) m.attribute("x").data[v] = m.position(v).x();
    RenderOptions o = flat_options();
    o.color_property = "x";
    const Image img = render(m, o);
    const Camera cam = fit_camera(m);
    const Rect view = render_layout(o, true).view;
    const Vec3 l = project_point(cam, view, Vec3(-3.0, 0, 0));
    const Vec3 r = project_point(cam, view, Vec3(3.0, 0, 0));
    const auto cl = rgb(img, static_cast<int>(l[0]), static_cast<int>(l[1]));
    const auto cr = rgb(img, static_cast<int>(r[0]), static_cast<int>(r[1]));
    EXPECT_GT(cl[2], cl[0]);
    EXPECT_GT(cr[0], cr[2]);
}

TEST(RenderColorScale, AutoRules) {
    const std::vector<double> pos = {0.1, 0.2, 0.5, 0.9, 1.2};
    ColorScale s = make_color_scale("curvedness", ScalarType::Float64, pos);
    EXPECT_EQ(s.colormap, Colormap::Viridis);
    std::vector<double> ramp;
    for (int i = 0; i <= 100; ++i) ramp.push_back(i);
    s = make_color_scale("anything", ScalarType::Float64, ramp);
    EXPECT_NEAR(s.lo, 2.0, 1e-9);  // 2nd and 98th percentiles
    EXPECT_NEAR(s.hi, 98.0, 1e-9);
    s = make_color_scale("shape_index", ScalarType::Float64, {0.2, 0.4});
    EXPECT_EQ(s.colormap, Colormap::Coolwarm);
    EXPECT_EQ(s.lo, -1.0);
    EXPECT_EQ(s.hi, 1.0);
    s = make_color_scale("curvature_mean", ScalarType::Float64, {0.2, 0.3, 0.4});
    EXPECT_TRUE(s.diverging());
    EXPECT_NEAR(s.lo, -s.hi, 1e-12);
    std::vector<double> straddle;
    for (int i = 0; i <= 100; ++i) straddle.push_back(i - 30.0);
    s = make_color_scale("x", ScalarType::Float32, straddle);
    EXPECT_EQ(s.colormap, Colormap::Coolwarm);
    EXPECT_NEAR(s.hi, 68.0, 1e-9);
    EXPECT_NEAR(s.lo, -68.0, 1e-9);
    EXPECT_NEAR(s.color(0.0)[0], colormap_color(Colormap::Coolwarm, 0.5)[0], 1e-12);
    // Potentials: red negative, blue positive (RdBu), centred on zero.
    s = make_color_scale("potential_coulomb", ScalarType::Float64, {-2.0, 0.5, 1.0});
    EXPECT_EQ(s.colormap, Colormap::RdBu);
    EXPECT_NEAR(s.lo, -s.hi, 1e-12);
    EXPECT_GT(s.color(s.lo)[0], s.color(s.lo)[2]);  // red end
    EXPECT_GT(s.color(s.hi)[2], s.color(s.hi)[0]);  // blue end
    s = make_color_scale("chain_index", ScalarType::Int32, {0, 1, 1, 2, 0});
    EXPECT_EQ(s.colormap, Colormap::Categorical);
    EXPECT_EQ(s.categories, (std::vector<double>{0, 1, 2}));
    EXPECT_NE(s.color(0.0), s.color(1.0));
    s = make_color_scale("x", ScalarType::Float64, {1, 2, 3}, Colormap::Gray,
                         std::make_pair(0.0, 10.0));
    EXPECT_EQ(s.lo, 0.0);
    EXPECT_EQ(s.hi, 10.0);
    s = make_color_scale("flat", ScalarType::Float64, {3.0, 3.0});
    EXPECT_LT(s.lo, s.hi);
    EXPECT_THROW(make_color_scale("x", ScalarType::Float64, {NAN}), InvalidArgument);
    EXPECT_THROW(
        make_color_scale("x", ScalarType::Float64, {1.0}, Colormap::Auto, std::make_pair(1.0, 1.0)),
        InvalidArgument);
    EXPECT_EQ(parse_colormap("RdBu_r"), Colormap::RdBuR);
    EXPECT_EQ(parse_colormap("grey"), Colormap::Gray);
    EXPECT_THROW(parse_colormap("jet"), InvalidArgument);
    // The published end points of viridis.
    EXPECT_NEAR(colormap_color(Colormap::Viridis, 0.0)[0], 0.267004, 1e-9);
    EXPECT_NEAR(colormap_color(Colormap::Viridis, 1.0)[1], 0.906157, 1e-9);
    EXPECT_NEAR(colormap_color(Colormap::Viridis, 0.5)[1], 0.5 * (0.562866 + 0.565498), 1e-3);
}

TEST(RenderImage, DeterministicAcrossThreads) {
    Mesh m = make_blob(6, 2, 10.0);  // 81,920 faces: the parallel path
    test::add_test_attributes(m);
    RenderOptions o;
    o.width = 320;
    o.height = 240;
    o.color_property = "bumps";
    o.title = "blob";
    o.view = parse_view("30,20");
    o.threads = 1;
    const Image one = render(m, o);
    o.threads = 2;
    const Image two = render(m, o);
    EXPECT_TRUE(one.pixels == two.pixels);
}

TEST(RenderImage, ErrorsAreClear) {
    EXPECT_THROW(render(Mesh{}), InvalidArgument);
    const Mesh m = make_icosphere(2);
    RenderOptions o = flat_options();
    o.color_property = "nope";
    Mesh with = m;
    with.add_attribute("charge");
    try {
        render(with, o);
        FAIL() << "expected InvalidArgument";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("'nope'"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("available: charge"), std::string::npos) << e.what();
    }
    o = flat_options(8, 300);
    EXPECT_THROW(render(m, o), InvalidArgument);
    o = flat_options();
    o.supersample = 5;
    EXPECT_THROW(render(m, o), InvalidArgument);
    o = flat_options();
    o.range = std::make_pair(2.0, 1.0);
    EXPECT_THROW(render(m, o), InvalidArgument);
    o = flat_options();
    o.text = true;
    o.title = "t";
    o.font = "/no/such/font.ttf";
    EXPECT_THROW(render(m, o), IoError);
    Mesh bad = m;
    bad.add_face(0, 1, 100000);
    EXPECT_THROW(render(bad, flat_options()), InvalidArgument);
    o = flat_options();
    o.progress = [](double, std::string_view) { return false; };
    EXPECT_THROW(render(m, o), Cancelled);
    // Finite coordinates whose extent cannot be framed (its square overflows or vanishes):
    // an error, not an image of the background. Ordinary tiny and huge scales still draw.
    for (double scale : {1e300, 1e-300, 1e-120, 1e120}) {
        Mesh scaled = m;
        for (Index v = 0; v < scaled.num_vertices(); ++v)
            scaled.set_position(v, scaled.position(v) * scale);
        EXPECT_THROW(render(scaled, flat_options()), InvalidArgument) << scale;
    }
    for (double scale : {1e-6, 1e6}) {
        Mesh scaled = m;
        for (Index v = 0; v < scaled.num_vertices(); ++v)
            scaled.set_position(v, scaled.position(v) * scale);
        EXPECT_NO_THROW(render(scaled, flat_options())) << scale;
    }
}

TEST(RenderPng, RoundTripAndAtomicWrite) {
    test::TempDir dir;
    RenderOptions o = flat_options(64, 48);
    o.transparent = true;
    const Image img = render(make_icosphere(2), o);
    const std::string path = dir.file("a.png");
    write_png(path, img);
    const Image back = read_png(path);
    EXPECT_EQ(back.width, 64);
    EXPECT_EQ(back.height, 48);
    EXPECT_TRUE(back.pixels == img.pixels);  // RGBA kept
    EXPECT_EQ(img.at(0, 0)[3], 0);
    o.transparent = false;
    const Image opaque = render(make_icosphere(2), o);
    const Image back2 = decode_png(encode_png(opaque));
    EXPECT_TRUE(back2.pixels == opaque.pixels);
    EXPECT_THROW(write_png(dir.file("no/such/dir/x.png"), img), IoError);
    // PNG compresses itself: a .gz name is refused, and nothing is written.
    EXPECT_THROW(write_png(dir.file("x.png.gz"), img), InvalidArgument);
    EXPECT_FALSE(std::filesystem::exists(dir.file("x.png.gz")));
    EXPECT_FALSE(std::filesystem::exists(dir.file("no/such/dir")));
    EXPECT_THROW(decode_png("not a png", "x"), IoError);
    EXPECT_THROW(read_png(dir.file("missing.png")), IoError);
    EXPECT_THROW(encode_png(Image{}), InvalidArgument);
    std::size_t entries = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path()))
        ++entries;
    EXPECT_EQ(entries, 1u);  // no temporary files left
}

TEST(RenderPanels, GridOfLevels) {
    const Hierarchy& h = test_hierarchy();
    ASSERT_GE(h.num_levels(), 4);
    RenderOptions o = flat_options(600, 400);
    const PanelSpec spec = parse_panel_spec("levels:0,2,4");
    const Image img = render_panels(h, spec, o);
    EXPECT_EQ(img.width, 600);
    EXPECT_EQ(img.height, 400);
    EXPECT_EQ(count_regions(img, {255, 255, 255}), 3);
    // With a property: one more region, the shared colour bar; and the other kinds.
    o.color_property = "bumps";
    for (const char* s : {"levels:1,3", "lowpass:1,3", "highpass:1,3", "details:0,1"}) {
        const Image p = render_panels(h, parse_panel_spec(s), o);
        EXPECT_EQ(p.width, 600);
        EXPECT_EQ(count_regions(p, {255, 255, 255}), 3) << s;
    }
    // Captions and title draw (text on): the image is still the requested size.
    o.text = true;
    o.title = "levels";
    const Image t = render_panels(h, parse_panel_spec("levels:0,1,2,3"), o);
    EXPECT_EQ(t.width, 600);
    EXPECT_EQ(t.height, 400);
}

TEST(RenderPanels, BadSpecs) {
    const Hierarchy& h = test_hierarchy();
    const int K = h.num_levels();
    const RenderOptions o = flat_options(200, 200);
    EXPECT_THROW(render_panels(h, parse_panel_spec("levels:" + std::to_string(K + 1)), o),
                 InvalidArgument);
    EXPECT_THROW(render_panels(h, parse_panel_spec("details:" + std::to_string(K)), o),
                 InvalidArgument);
    EXPECT_THROW(render_panels(h, PanelSpec{}, o), InvalidArgument);
    RenderOptions p = o;
    p.color_property = "nope";
    EXPECT_THROW(render_panels(h, parse_panel_spec("levels:1"), p), InvalidArgument);
    for (const char* s : {"levels", "levels:", "foo:1", "levels:1,a", "levels:-1", "levels:1,,2"})
        EXPECT_THROW(parse_panel_spec(s), InvalidArgument) << s;
    EXPECT_EQ(parse_panel_spec("details:1,2,4").values, (std::vector<int>{1, 2, 4}));
}

TEST(PlotSvg, OneElementPerLevel) {
    const Hierarchy& h = test_hierarchy();
    const int K = h.num_levels();
    const std::string v = plot_svg(h, PlotKind::Vertices);
    EXPECT_EQ(v.rfind("<?xml", 0), 0u);
    EXPECT_EQ(count(v, "<svg"), 1u);
    EXPECT_EQ(count(v, "</svg>"), 1u);
    EXPECT_EQ(count(v, "class=\"bar\""), static_cast<std::size_t>(K + 1));
    EXPECT_EQ(count(v, "<text"), count(v, "</text>"));
    EXPECT_EQ(count(v, "<rect") + count(v, "<polyline") + count(v, "<circle"),
              count(v, "/>"));  // every shape element is closed
    EXPECT_NE(v.find("data-vertices=\"" + std::to_string(h.num_vertices) + "\""),
              std::string::npos);
    const std::string e = plot_svg(h, PlotKind::Energy);
    EXPECT_EQ(count(e, "class=\"series\""), h.attributes.size());
    for (const auto& a : h.attributes)
        EXPECT_NE(e.find("data-attribute=\"" + a.name + "\""), std::string::npos);
    PlotOptions po;
    po.bins = 20;
    const std::string hist = plot_svg(h, PlotKind::Histogram, po);
    std::size_t total = 0, nonzero = 0;
    for (auto p = hist.find("data-count=\""); p != std::string::npos;
         p = hist.find("data-count=\"", p + 1))
        total += std::stoul(hist.substr(p + 12));
    for (int k = 0; k < K; ++k) {
        const auto mags = detail_magnitudes(h, k)[0];
        for (Index r : h.levels[k].rows) nonzero += mags[r] > 0.0;
    }
    EXPECT_EQ(total, nonzero);
    EXPECT_LE(count(hist, "class=\"bar\""), 20u);
    EXPECT_GE(count(hist, "class=\"bar\""), 2u);
}

TEST(PlotPng, NonTrivialImages) {
    const Hierarchy& h = test_hierarchy();
    test::TempDir dir;
    for (PlotKind k : {PlotKind::Vertices, PlotKind::Energy, PlotKind::Histogram}) {
        const std::string path = dir.file(std::string(to_string(k)) + ".png");
        PlotOptions o;
        o.width = 480;
        o.height = 320;
        write_plot(path, h, k, o);
        const Image img = read_png(path);
        EXPECT_EQ(img.width, 480);
        EXPECT_EQ(img.height, 320);
        std::set<std::array<int, 3>> colors;
        for (int y = 0; y < img.height; y += 2)
            for (int x = 0; x < img.width; x += 2) colors.insert(rgb(img, x, y));
        EXPECT_GT(colors.size(), 10u) << to_string(k);
        write_plot(dir.file(std::string(to_string(k)) + ".svg"), h, k, o);
        EXPECT_GT(std::filesystem::file_size(dir.file(std::string(to_string(k)) + ".svg")), 500u);
    }
}

TEST(PlotSvg, BadInputsThrow) {
    const Hierarchy& h = test_hierarchy();
    test::TempDir dir;
    EXPECT_THROW(write_plot(dir.file("x.txt"), h, PlotKind::Vertices), InvalidArgument);
    PlotOptions o;
    o.bins = 1;
    EXPECT_THROW(plot_svg(h, PlotKind::Histogram, o), InvalidArgument);
    o = {};
    o.level = h.num_levels();
    EXPECT_THROW(plot_svg(h, PlotKind::Histogram, o), InvalidArgument);
    o = {};
    o.attribute = "nope";
    EXPECT_THROW(plot_svg(h, PlotKind::Histogram, o), InvalidArgument);
    o = {};
    o.width = 10;
    EXPECT_THROW(plot_svg(h, PlotKind::Vertices, o), InvalidArgument);
    EXPECT_THROW(parse_plot_kind("pie"), InvalidArgument);
    Hierarchy none;
    none.num_vertices = 4;
    none.attributes = {{"position", 3, ScalarType::Float64}};
    EXPECT_THROW(plot_svg(none, PlotKind::Energy), InvalidArgument);
    EXPECT_THROW(write_plot(dir.file("no/dir/x.svg"), h, PlotKind::Vertices), IoError);
}
