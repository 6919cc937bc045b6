find_package(benchmark REQUIRED)
add_executable(molmra_bench bench_mra.cpp)
target_link_libraries(molmra_bench PRIVATE molmra::molmra benchmark::benchmark molmra_build_flags)

# Speed of the renderer (docs/render.md).
add_executable(molmra_bench_render bench_render.cpp)
target_link_libraries(molmra_bench_render PRIVATE molmra::molmra benchmark::benchmark molmra_build_flags)

add_executable(molmra_gen_mesh gen_mesh.cpp)
target_link_libraries(molmra_gen_mesh PRIVATE molmra::molmra molmra_build_flags)

# The peer of the decomposition bar: OpenMesh's Decimater with ModQuadric.
find_package(OpenMesh QUIET)
if(OpenMesh_FOUND)
  add_executable(openmesh_decimate openmesh_decimate.cpp)
  target_link_libraries(openmesh_decimate PRIVATE OpenMeshCore OpenMeshTools)
  target_compile_features(openmesh_decimate PRIVATE cxx_std_20)
else()
  message(STATUS "OpenMesh not found: the peer benchmark is not built")
endif()

# Quality of the collapse costs (docs/algorithms.md).
add_executable(molmra_cost_quality cost_quality.cpp)
target_link_libraries(molmra_cost_quality PRIVATE molmra::molmra OpenMP::OpenMP_CXX molmra_build_flags)

# Molecular surface timing (benchmarks/surface_bench.sh).
add_executable(molmra_bench_surface bench_surface.cpp)
target_link_libraries(molmra_bench_surface PRIVATE molmra::molmra molmra_build_flags molmra_huge_pages)

# Built-in electrostatics, atom-point pairs per second (docs/properties_electrostatics.md).
add_executable(molmra_bench_electrostatics bench_electrostatics.cpp)
target_link_libraries(molmra_bench_electrostatics PRIVATE molmra::molmra benchmark::benchmark molmra_build_flags)
