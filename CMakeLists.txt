cmake_minimum_required(VERSION 3.20)
project(molmra VERSION 0.1.0 DESCRIPTION "Multiresolution analysis of macromolecular surfaces" LANGUAGES CXX)

option(MOLMRA_BUILD_APPS "Build the molmra command-line tool" ON)
option(MOLMRA_BUILD_TESTS "Build the tests" ON)
option(MOLMRA_BUILD_BENCHMARKS "Build the benchmarks (needs Google Benchmark; OpenMesh for the peer)" ON)
option(MOLMRA_WERROR "Treat warnings as errors" OFF)
option(MOLMRA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MOLMRA_BUILD_VIEWER "Build the browser viewer page (viewer/: node, npm, viewer/node_modules) into molmra view" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
# PNG output and text of the renderer and plots (src/render_*.cpp, src/plot.cpp): libpng-dev,
# libfreetype-dev; used privately.
find_package(PNG REQUIRED)
find_package(Freetype REQUIRED)
# gemmi (Debian 12 gemmi-dev 0.5.7) is header-only, ships no CMake package and needs the
# PEGTL headers (tao-pegtl-dev, not a declared dependency of gemmi-dev) for mmCIF and zlib
# for its gz.hpp. Used privately by src/structure_gemmi.cpp only.
find_path(GEMMI_INCLUDE_DIR gemmi/version.hpp)
find_path(PEGTL_INCLUDE_DIR tao/pegtl.hpp)
if(NOT GEMMI_INCLUDE_DIR OR NOT PEGTL_INCLUDE_DIR)
  message(FATAL_ERROR "gemmi headers not found: install gemmi-dev and tao-pegtl-dev (scripts/install-deps.sh)")
endif()
file(STRINGS "${GEMMI_INCLUDE_DIR}/gemmi/version.hpp" _gemmi_version REGEX "define GEMMI_VERSION ")
string(REGEX REPLACE ".*\"([0-9.]+)\".*" "\\1" GEMMI_VERSION "${_gemmi_version}")
if(GEMMI_VERSION VERSION_LESS 0.5)
  message(FATAL_ERROR "gemmi ${GEMMI_VERSION} found, 0.5 or later needed")
endif()
message(STATUS "gemmi ${GEMMI_VERSION} (header-only): ${GEMMI_INCLUDE_DIR}")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Warnings and sanitizers are set per target through this interface library, never globally.
add_library(molmra_build_flags INTERFACE)
target_compile_options(molmra_build_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(MOLMRA_WERROR)
  target_compile_options(molmra_build_flags INTERFACE -Werror)
endif()
if(MOLMRA_SANITIZE)
  target_compile_options(molmra_build_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(molmra_build_flags INTERFACE -fsanitize=address,undefined)
endif()

add_library(molmra
  src/buffer.cpp
  src/mesh.cpp
  src/halfedge.cpp
  src/mesh_io.cpp
  src/io_ply.cpp
  src/io_obj_off.cpp
  src/prepare.cpp
  src/shapes.cpp
  src/hierarchy.cpp
  src/hierarchy_io.cpp
  src/weights.cpp
  src/decompose.cpp
  src/reconstruct.cpp
  src/details.cpp
  src/curvature.cpp
  src/render.cpp
  src/render_canvas.cpp
  src/render_colormap.cpp
  src/render_panels.cpp
  src/plot.cpp
  src/electrostatics.cpp
  src/pb_bem.cpp
  src/hydrophobicity.cpp
  src/property_table.cpp
  src/volume_map.cpp src/apbs.cpp
  src/structure.cpp
  src/structure_gemmi.cpp
  src/structure_pqr.cpp
  src/structure_radii.cpp
  src/surface.cpp
  src/surface_geometry.cpp
  src/surface_mesh_edit.cpp
)
add_library(molmra::molmra ALIAS molmra)
target_compile_features(molmra PUBLIC cxx_std_20)
set_target_properties(molmra PROPERTIES CXX_EXTENSIONS OFF POSITION_INDEPENDENT_CODE ON)
target_include_directories(molmra
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(molmra PUBLIC Eigen3::Eigen PRIVATE ZLIB::ZLIB OpenMP::OpenMP_CXX $<BUILD_INTERFACE:molmra_build_flags>)
target_link_libraries(molmra PRIVATE PNG::PNG Freetype::Freetype)
# sqrt without errno, so that the fan arithmetic of the decomposition vectorizes (the library
# never reads errno after a math function).
target_compile_options(molmra PRIVATE -fno-math-errno)
target_include_directories(molmra SYSTEM PRIVATE $<BUILD_INTERFACE:${GEMMI_INCLUDE_DIR}> $<BUILD_INTERFACE:${PEGTL_INCLUDE_DIR}>)

# The viewer page (docs/viewer.md): `npm run build` in viewer/ makes one HTML file, which is
# compiled into the library as a char array (src/view.cpp). No network at build time: the
# npm packages must already be in viewer/node_modules (scripts/install-deps.sh runs npm ci).
target_sources(molmra PRIVATE src/view.cpp)
if(MOLMRA_BUILD_VIEWER)
  set(_viewer ${PROJECT_SOURCE_DIR}/viewer)
  find_program(MOLMRA_NPM npm)
  find_program(MOLMRA_NODE node)
  if(NOT MOLMRA_NPM OR NOT MOLMRA_NODE)
    message(FATAL_ERROR "the viewer needs node and npm: run scripts/install-deps.sh (or configure with -DMOLMRA_BUILD_VIEWER=OFF)")
  endif()
  if(NOT EXISTS ${_viewer}/node_modules/three/package.json OR NOT EXISTS ${_viewer}/node_modules/esbuild/package.json)
    message(FATAL_ERROR "viewer/node_modules is missing: run scripts/install-deps.sh (npm ci in viewer/), or configure with -DMOLMRA_BUILD_VIEWER=OFF")
  endif()
  if(${_viewer}/package-lock.json IS_NEWER_THAN ${_viewer}/node_modules)
    message(FATAL_ERROR "viewer/node_modules is older than viewer/package-lock.json: run scripts/install-deps.sh")
  endif()
  set(MOLMRA_VIEWER_SOURCES
    ${_viewer}/package.json ${_viewer}/package-lock.json ${_viewer}/build.mjs
    ${_viewer}/src/index.html ${_viewer}/src/main.js ${_viewer}/src/load.js ${_viewer}/src/mra.js
    ${_viewer}/src/reconstruct.js ${_viewer}/src/colormap.js)
  set(_page ${CMAKE_BINARY_DIR}/viewer/viewer.html)
  add_custom_command(OUTPUT ${_page}
    COMMAND ${MOLMRA_NPM} run --silent --no-update-notifier build -- ${_page}
    WORKING_DIRECTORY ${_viewer}
    DEPENDS ${MOLMRA_VIEWER_SOURCES}
    COMMENT "Building the viewer page (npm run build in viewer/)" VERBATIM)
  add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/viewer/viewer_page.cpp
    COMMAND ${CMAKE_COMMAND} -DINPUT=${_page} -DOUTPUT=${CMAKE_BINARY_DIR}/viewer/viewer_page.cpp -P ${_viewer}/embed.cmake
    DEPENDS ${_page} ${_viewer}/embed.cmake
    COMMENT "Embedding the viewer page" VERBATIM)
  target_sources(molmra PRIVATE ${CMAKE_BINARY_DIR}/viewer/viewer_page.cpp)
  # only view.cpp needs to know: toggling the option recompiles nothing else
  set_source_files_properties(src/view.cpp PROPERTIES COMPILE_DEFINITIONS MOLMRA_HAVE_VIEWER)
endif()

# The programs' allocation policy (large blocks on transparent huge pages); linked into the
# CLI and the surface benchmark, not into the library.
add_library(molmra_huge_pages OBJECT apps/huge_pages.cpp)
target_link_libraries(molmra_huge_pages PRIVATE molmra_build_flags)

if(MOLMRA_BUILD_APPS)
  find_package(CLI11 REQUIRED)
  add_executable(molmra_cli
    apps/main.cpp
    apps/common.cpp
    apps/cmd_info.cpp
    apps/cmd_decompose.cpp
    apps/cmd_reconstruct.cpp
    apps/cmd_details.cpp
    apps/cmd_surface.cpp
    apps/cmd_properties.cpp
    apps/property_steps.cpp
    apps/cmd_analyze.cpp
    apps/cmd_render.cpp
    apps/cmd_view.cpp
  )
  set_target_properties(molmra_cli PROPERTIES OUTPUT_NAME molmra)
  target_link_libraries(molmra_cli PRIVATE molmra::molmra CLI11::CLI11 molmra_build_flags
    molmra_huge_pages)
  install(TARGETS molmra_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

if(MOLMRA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(MOLMRA_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

# Installable package: find_package(molmra) gives molmra::molmra.
include(CMakePackageConfigHelpers)
install(TARGETS molmra molmra_build_flags EXPORT molmraTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/molmra DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT molmraTargets NAMESPACE molmra:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/molmra)
configure_package_config_file(cmake/molmraConfig.cmake.in ${CMAKE_BINARY_DIR}/molmraConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/molmra)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/molmraConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/molmraConfig.cmake ${CMAKE_BINARY_DIR}/molmraConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/molmra)
