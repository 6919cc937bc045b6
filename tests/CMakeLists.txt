find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(molmra_tests
  test_main.cpp
  test_mesh.cpp
  test_halfedge.cpp
  test_shapes.cpp
  test_mesh_io.cpp
  test_prepare.cpp
  test_hierarchy_io.cpp
  test_decompose.cpp
  test_reconstruct.cpp
  test_readme.cpp
  test_curvature.cpp
  test_analysis.cpp
  test_render.cpp
  test_electrostatics.cpp
  test_pb_bem.cpp
  test_hydrophobicity.cpp
  test_volume_map.cpp
  test_structure.cpp
  test_surface.cpp
  test_huge_pages.cpp
)
# The programs' allocation policy too (tested in test_huge_pages.cpp).
target_link_libraries(molmra_tests PRIVATE molmra::molmra GTest::gtest OpenMP::OpenMP_CXX molmra_build_flags
  molmra_huge_pages)
target_compile_definitions(molmra_tests PRIVATE MOLMRA_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  MOLMRA_EXAMPLES="${PROJECT_SOURCE_DIR}/examples")
gtest_discover_tests(molmra_tests DISCOVERY_TIMEOUT 60)

if(MOLMRA_BUILD_APPS)
  add_test(NAME cli_end_to_end
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:molmra_cli> ${CMAKE_CURRENT_SOURCE_DIR}/data ${PROJECT_SOURCE_DIR}/examples)
endif()

# The viewer end to end in headless chromium (tests/viewer_test.mjs, docs/viewer.md).
if(MOLMRA_BUILD_APPS AND MOLMRA_BUILD_VIEWER)
  add_test(NAME viewer_end_to_end
    COMMAND ${MOLMRA_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/viewer_test.mjs $<TARGET_FILE:molmra_cli> ${CMAKE_CURRENT_SOURCE_DIR}/data ${PROJECT_SOURCE_DIR}/viewer)
endif()
