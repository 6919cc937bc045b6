#include <gtest/gtest.h>

#include <molmra/decompose.hpp>
#include <molmra/error.hpp>
#include <molmra/reconstruct.hpp>
#include <molmra/shapes.hpp>

#include "test_util.hpp"

using namespace molmra;

namespace {

// Variance of the distance from the centre: the noise of a noisy sphere, blind to the
// uniform shrinkage that removing the finest details of a sphere brings.
double radial_variance(const Mesh& m) {
    double s = 0.0, s2 = 0.0;
    for (Index v = 0; v < m.num_vertices(); ++v) {
        const double r = m.position(v).norm();
        s += r;
        s2 += r * r;
    }
    const double n = m.num_vertices();
    return s2 / n - (s / n) * (s / n);
}

}  // namespace

TEST(Reconstruct, UnitGainsAreExact) {
    Mesh m = make_noisy_sphere(3, 0.05);
    test::add_test_attributes(m);
    const Hierarchy h = decompose(m, {});
    ReconstructOptions o;
    o.gains.assign(h.num_levels(), 1.0);
    o.filter_attributes = {"position", "bumps", "noise2"};
    const Mesh out = reconstruct(h, o);
    EXPECT_LE(test::max_attribute_error(out, m), 1e-12 * m.bbox_diagonal());
}

TEST(Reconstruct, LowpassRoughnessFallsAsLGrows) {
    const Mesh m = make_noisy_sphere(4, 0.03, 5);
    const Hierarchy h = decompose(m, {});
    double last = test::roughness(m);
    for (int L = 1; L <= 4; ++L) {
        ReconstructOptions o;
        o.gains = lowpass_gains(h.num_levels(), L);
        const Mesh out = reconstruct(h, o);
        validate(out);
        const double r = test::roughness(out);
        EXPECT_LT(r, last) << "L = " << L;
        last = r;
    }
}

TEST(Reconstruct, HighpassKeepsFineDetailOnly) {
    const Mesh m = make_noisy_sphere(3, 0.05);
    const Hierarchy h = decompose(m, {});
    ReconstructOptions o;
    o.gains = highpass_gains(h.num_levels(), 0);
    const Mesh hp = reconstruct(h, o);
    validate(hp, {.require_closed = false, .require_no_isolated = true, .check_topology = false});
    // Same connectivity, different geometry.
    EXPECT_EQ(test::face_set(hp.faces()), test::face_set(m.faces()));
    EXPECT_GT(test::max_attribute_error(hp, m), 1e-3);
    // Highpass at the coarsest level keeps everything.
    o.gains = highpass_gains(h.num_levels(), h.num_levels());
    EXPECT_LE(test::max_attribute_error(reconstruct(h, o), m), 1e-12 * m.bbox_diagonal());
}

TEST(Reconstruct, BandAndGainHelpers) {
    EXPECT_EQ(lowpass_gains(4, 2), (std::vector<double>{0, 0, 1, 1}));
    EXPECT_EQ(highpass_gains(4, 1), (std::vector<double>{1, 1, 0, 0}));
    EXPECT_EQ(band_gains(5, 1, 2), (std::vector<double>{0, 1, 1, 0, 0}));
    EXPECT_THROW(lowpass_gains(4, 5), InvalidArgument);
    EXPECT_THROW(band_gains(4, 3, 1), InvalidArgument);
}

TEST(Reconstruct, EnhancementAmplifiesDetails) {
    const Mesh m = make_noisy_sphere(3, 0.05);
    const Hierarchy h = decompose(m, {});
    ReconstructOptions o;
    o.gains.assign(h.num_levels(), 1.0);
    o.gains[0] = 2.0;
    EXPECT_GT(test::roughness(reconstruct(h, o)), test::roughness(m));
}

TEST(Reconstruct, DenoiseMovesTowardsTheCleanSurface) {
    const Mesh noisy = make_noisy_sphere(4, 0.02, 11);
    const Hierarchy h = decompose(noisy, {});
    ReconstructOptions o;
    o.denoise = Denoise{};
    const Mesh den = reconstruct(h, o);
    EXPECT_LT(radial_variance(den), 0.5 * radial_variance(noisy))
        << radial_variance(den) << " " << radial_variance(noisy);
    EXPECT_LT(test::roughness(den), test::roughness(noisy));
    // A zero threshold changes nothing.
    o.denoise = Denoise{0.0};
    EXPECT_LE(test::max_attribute_error(reconstruct(h, o), noisy), 1e-12 * noisy.bbox_diagonal());
}

TEST(Reconstruct, FiltersOnlyChosenAttributes) {
    Mesh m = make_noisy_sphere(3, 0.05);
    test::add_test_attributes(m);
    const Hierarchy h = decompose(m, {});
    ReconstructOptions o;
    o.gains = lowpass_gains(h.num_levels(), 3);
    o.filter_attributes = {"bumps"};
    const Mesh out = reconstruct(h, o);
    // positions and noise2 exact, bumps smoothed
    double pos_err = 0.0, noise_err = 0.0, bump_err = 0.0;
    for (std::size_t i = 0; i < m.positions().size(); ++i)
        pos_err = std::max(pos_err, std::abs(m.positions()[i] - out.positions()[i]));
    for (std::size_t i = 0; i < m.attribute("noise2").data.size(); ++i)
        noise_err = std::max(
            noise_err, std::abs(m.attribute("noise2").data[i] - out.attribute("noise2").data[i]));
    for (std::size_t i = 0; i < m.attribute("bumps").data.size(); ++i)
        bump_err = std::max(
            bump_err, std::abs(m.attribute("bumps").data[i] - out.attribute("bumps").data[i]));
    EXPECT_LE(pos_err, 1e-12);
    EXPECT_LE(noise_err, 1e-12);
    EXPECT_GT(bump_err, 1e-6);
    o.filter_attributes = {"nope"};
    EXPECT_THROW(reconstruct(h, o), InvalidArgument);
}

TEST(Reconstruct, RejectsBadLevel) {
    const Hierarchy h = decompose(make_icosphere(2), {});
    ReconstructOptions o;
    o.level = h.num_levels() + 1;
    EXPECT_THROW(reconstruct(h, o), InvalidArgument);
    o.level = -1;
    EXPECT_THROW(reconstruct(h, o), InvalidArgument);
    EXPECT_THROW(detail_map(h, h.num_levels()), InvalidArgument);
}

TEST(Reconstruct, DetailMapMarksTheLevelsVertices) {
    const Mesh m = make_noisy_sphere(3, 0.05);
    const Hierarchy h = decompose(m, {});
    for (int k : {0, 2}) {
        const Mesh d = detail_map(h, k);
        validate(d);
        const Attribute& a = d.attribute("detail_position");
        Index nonzero = 0;
        for (double x : a.data) nonzero += x > 0.0;
        EXPECT_LE(nonzero, h.level_vertices(k));
        EXPECT_GT(nonzero, h.level_vertices(k) / 2);
    }
}

TEST(Reconstruct, LevelStats) {
    Mesh m = make_noisy_sphere(3, 0.05);
    test::add_test_attributes(m);
    const Hierarchy h = decompose(m, {});
    const auto stats = level_stats(h);
    ASSERT_EQ(static_cast<int>(stats.size()), h.num_levels() + 1);
    for (int k = 0; k < h.num_levels(); ++k) {
        EXPECT_EQ(stats[k].vertices, h.level_vertices(k));
        EXPECT_EQ(stats[k].vertices - stats[k].removed, h.level_vertices(k + 1));
        ASSERT_EQ(stats[k].energy.size(), 3u);
        EXPECT_GT(stats[k].energy[0], 0.0);
    }
}

TEST(Reconstruct, ThreadCountDoesNotChangeTheResult) {
    const Mesh m = make_noisy_sphere(4, 0.05);
    const Hierarchy h = decompose(m, {});
    ReconstructOptions a, b;
    a.threads = 1;
    b.threads = 2;
    a.gains = b.gains = lowpass_gains(h.num_levels(), 2);
    EXPECT_EQ(reconstruct(h, a).positions(), reconstruct(h, b).positions());
}
