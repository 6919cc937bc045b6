// The library example of README.md, as written there (with real paths).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <molmra/decompose.hpp>
#include <molmra/mesh_io.hpp>
#include <molmra/prepare.hpp>
#include <molmra/reconstruct.hpp>

TEST(Readme, LibraryExampleRuns) {
    const auto dir =
        std::filesystem::temp_directory_path() / ("molmra_readme_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const std::string surface = std::string(MOLMRA_EXAMPLES) + "/1ubq_pymol.obj.gz";
    const std::string mra = (dir / "surface.mra").string(), smooth = (dir / "smooth.ply").string();

    // --- README.md, "Library" ---
    molmra::Mesh mesh = molmra::read_mesh(surface);
    molmra::prepare(mesh);  // repairs, logs every repair
    molmra::Hierarchy h = molmra::decompose(mesh, molmra::DecomposeOptions{});
    molmra::write_hierarchy(mra, h);
    molmra::ReconstructOptions r;
    r.gains = molmra::lowpass_gains(h.num_levels(), 3);
    molmra::write_mesh(smooth, molmra::reconstruct(h, r));
    // ---

    const molmra::Mesh back = molmra::read_mesh(smooth);
    EXPECT_EQ(back.num_vertices(), mesh.num_vertices());
    EXPECT_EQ(molmra::read_hierarchy(mra).num_levels(), h.num_levels());
    std::filesystem::remove_all(dir);
}
