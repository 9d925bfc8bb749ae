cmake_minimum_required(VERSION 3.18)
project(orbitnet VERSION 0.1.0 LANGUAGES CXX)

option(ORBIT_WITH_OSMESA "Build the OSMesa fallback backend (loaded at run time)" ON)
option(ORBIT_BUILD_TESTS "Build the C++ tests (ctest)" OFF)
# Triangle budgets at import (load(max_triangles=N), --max-triangles); default ON when found.
find_package(meshoptimizer CONFIG QUIET)
option(ORBIT_WITH_MESHOPTIMIZER "Simplify meshes to a triangle budget with meshoptimizer" ${meshoptimizer_FOUND})
if(DEFINED SKBUILD)
  set(_orbit_python_default ON)
else()
  set(_orbit_python_default OFF)
endif()
option(ORBIT_BUILD_PYTHON "Build the Python module orbitnet._render" ${_orbit_python_default})

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
find_package(assimp REQUIRED)
# Textures: built-in codecs (Debian's header-only libstb-dev, plus an SGI reader) in every build;
# OpenImageIO, for the formats they do not read, as a plugin loaded on first need (liborbit_oiio.so),
# so that no binary links its ~260 shared libraries. Default ON where found.
# Debian's OpenImageIO CMake package references /usr/include/opencv4: use pkg-config.
pkg_check_modules(OIIO QUIET IMPORTED_TARGET OpenImageIO)
option(ORBIT_WITH_OIIO "Build the OpenImageIO plugin for texture formats stb does not read" ${OIIO_FOUND})
if(ORBIT_WITH_OIIO AND NOT OIIO_FOUND)
  message(FATAL_ERROR "ORBIT_WITH_OIIO is ON but OpenImageIO was not found "
          "(Debian: apt-get install libopenimageio-dev; or -DORBIT_WITH_OIIO=OFF)")
endif()
find_path(STB_INCLUDE_DIR stb/stb_image.h REQUIRED DOC "Debian: apt-get install libstb-dev")
foreach(_stb stb_image stb_image_write)
  file(STRINGS "${STB_INCLUDE_DIR}/stb/${_stb}.h" _stb_line LIMIT_COUNT 1 REGEX " - v[0-9.]+")
  string(REGEX MATCH "v([0-9.]+)" _ "${_stb_line}")
  string(TOUPPER "${_stb}" _stb_upper)
  set(ORBIT_${_stb_upper}_VERSION "${CMAKE_MATCH_1}")
endforeach()
message(STATUS "orbitnet: OpenImageIO plugin ${ORBIT_WITH_OIIO}, stb_image ${ORBIT_STB_IMAGE_VERSION}")
find_package(glm REQUIRED)
find_path(GLCOREARB_INCLUDE_DIR GL/glcorearb.h REQUIRED)
if(ORBIT_WITH_MESHOPTIMIZER AND NOT meshoptimizer_FOUND)
  message(FATAL_ERROR "ORBIT_WITH_MESHOPTIMIZER is ON but meshoptimizer was not found "
          "(Debian: apt-get install libmeshoptimizer-dev; or -DORBIT_WITH_MESHOPTIMIZER=OFF)")
endif()
if(ORBIT_WITH_OSMESA)
  find_path(OSMESA_INCLUDE_DIR GL/osmesa.h)
  if(NOT OSMESA_INCLUDE_DIR)
    message(WARNING "GL/osmesa.h not found: building without the OSMesa backend")
    set(ORBIT_WITH_OSMESA OFF)
  endif()
endif()

# Shaders are embedded into the library at build time.
set(SHADER_HEADER "${CMAKE_CURRENT_BINARY_DIR}/generated/orbit_shaders.hpp")
file(GLOB SHADER_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.vert"
     "${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.frag")
add_custom_command(
  OUTPUT "${SHADER_HEADER}"
  COMMAND ${CMAKE_COMMAND} -DSHADER_DIR=${CMAKE_CURRENT_SOURCE_DIR}/shaders
          -DOUTPUT=${SHADER_HEADER} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_shaders.cmake
  DEPENDS ${SHADER_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_shaders.cmake
  COMMENT "Embedding shaders")

# The import cache keys its entries with a digest of the import path's sources (rebuilt when one changes).
set(IMPORT_DIGEST_HEADER "${CMAKE_CURRENT_BINARY_DIR}/generated/orbit_import_digest.hpp")
set(IMPORT_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/include/orbit/mesh.hpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/image_builtin.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/image_io.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/image_oiio_plugin.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/import_assimp.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/import_cache.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/import_isolated.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/mesh.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src/simplify.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/renderer/tools/orbit_import.cpp)
string(REPLACE ";" "|" _import_sources_arg "${IMPORT_SOURCES}")
add_custom_command(
  OUTPUT "${IMPORT_DIGEST_HEADER}"
  COMMAND ${CMAKE_COMMAND} "-DSOURCES=${_import_sources_arg}" -DOUTPUT=${IMPORT_DIGEST_HEADER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/source_digest.cmake
  DEPENDS ${IMPORT_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/source_digest.cmake
  COMMENT "Digest of the import sources" VERBATIM)

# The engine: no Python, no torch.
add_library(orbit_render STATIC
  renderer/src/context.cpp
  renderer/src/context_egl.cpp
  renderer/src/context_osmesa.cpp
  renderer/src/image_builtin.cpp
  renderer/src/image_io.cpp
  renderer/src/import_assimp.cpp
  renderer/src/import_cache.cpp
  renderer/src/import_isolated.cpp
  renderer/src/memory_limit.cpp
  renderer/src/mesh.cpp
  renderer/src/mesh_files.cpp
  renderer/src/mesh_transform.cpp
  renderer/src/render_checks.cpp
  renderer/src/renderer.cpp
  renderer/src/sha256.cpp
  renderer/src/simplify.cpp
  renderer/src/texture_resample.cpp
  "${SHADER_HEADER}" "${IMPORT_DIGEST_HEADER}")
target_compile_definitions(orbit_render PRIVATE ORBIT_VERSION="${PROJECT_VERSION}")
target_include_directories(orbit_render
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/renderer/include ${GLCOREARB_INCLUDE_DIR}
  PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated ${STB_INCLUDE_DIR})
target_link_libraries(orbit_render
  PUBLIC PkgConfig::EGL
  PRIVATE assimp::assimp glm::glm ${CMAKE_DL_LIBS})
set_source_files_properties(renderer/src/image_builtin.cpp PROPERTIES COMPILE_DEFINITIONS
  "ORBIT_STB_IMAGE_VERSION=\"${ORBIT_STB_IMAGE_VERSION}\";ORBIT_STB_IMAGE_WRITE_VERSION=\"${ORBIT_STB_IMAGE_WRITE_VERSION}\"")
if(ORBIT_WITH_OIIO)
  # Loaded with dlopen by image_io.cpp from the folder of the binary (or its bin/).
  add_library(orbit_oiio MODULE renderer/src/image_oiio_plugin.cpp)
  target_link_libraries(orbit_oiio PRIVATE PkgConfig::OIIO)
  set_target_properties(orbit_oiio PROPERTIES CXX_VISIBILITY_PRESET hidden)
  target_compile_options(orbit_oiio PRIVATE -Wall -Wextra)
  target_compile_definitions(orbit_render PRIVATE ORBIT_WITH_OIIO=1 ORBIT_OIIO_VERSION="${OIIO_VERSION}")
  add_dependencies(orbit_render orbit_oiio)
endif()
if(ORBIT_WITH_MESHOPTIMIZER)
  target_compile_definitions(orbit_render PRIVATE ORBIT_WITH_MESHOPTIMIZER=1)
  target_link_libraries(orbit_render PRIVATE meshoptimizer::meshoptimizer)
endif()
message(STATUS "orbitnet: meshoptimizer simplification ${ORBIT_WITH_MESHOPTIMIZER}")
if(ORBIT_WITH_OSMESA)
  target_compile_definitions(orbit_render PRIVATE ORBIT_WITH_OSMESA=1)
  target_include_directories(orbit_render PRIVATE ${OSMESA_INCLUDE_DIR})
endif()
target_compile_options(orbit_render PRIVATE -Wall -Wextra)

# Import helper: runs assimp in a child process (crash and hang isolation).
add_executable(orbit_import renderer/tools/orbit_import.cpp)
target_link_libraries(orbit_import PRIVATE orbit_render)
add_executable(render_orbits renderer/tools/render_orbits.cpp)
target_link_libraries(render_orbits PRIVATE orbit_render)
set_target_properties(orbit_import render_orbits PROPERTIES
  BUILD_RPATH_USE_ORIGIN ON INSTALL_RPATH "$ORIGIN")

if(ORBIT_BUILD_PYTHON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_render MODULE bindings/render_module.cpp)
  target_link_libraries(_render PRIVATE orbit_render)
  install(TARGETS _render LIBRARY DESTINATION orbitnet)
  # The helper and the CLI travel inside the package; `render_orbits` on PATH execs the latter.
  install(TARGETS orbit_import render_orbits RUNTIME DESTINATION orbitnet/bin)
  if(ORBIT_WITH_OIIO)
    install(TARGETS orbit_oiio LIBRARY DESTINATION orbitnet/bin)
  endif()
else()
  install(TARGETS orbit_import render_orbits RUNTIME DESTINATION bin)
  if(ORBIT_WITH_OIIO)
    install(TARGETS orbit_oiio LIBRARY DESTINATION bin)
  endif()
endif()

if(ORBIT_BUILD_TESTS)
  enable_testing()
  add_executable(test_core renderer/tests/test_core.cpp)
  target_link_libraries(test_core PRIVATE orbit_render)
  target_compile_definitions(test_core PRIVATE
    ORBIT_IMPORT_HELPER="$<TARGET_FILE:orbit_import>"
    ORBIT_TORCS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../shared/data/torcs-cars")
  add_test(NAME core COMMAND test_core)
  # The mesh cache's free list, without a GL context (the header is private to the library).
  add_executable(test_range_allocator renderer/tests/test_range_allocator.cpp)
  target_include_directories(test_range_allocator PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src)
  target_link_libraries(test_range_allocator PRIVATE orbit_render)
  target_compile_options(test_range_allocator PRIVATE -Wall -Wextra)
  add_test(NAME range_allocator COMMAND test_range_allocator)
  # The import cache, without a GL context (its private header lies beside the sources).
  add_executable(test_import_cache renderer/tests/test_import_cache.cpp)
  target_include_directories(test_import_cache PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src)
  target_link_libraries(test_import_cache PRIVATE orbit_render)
  target_compile_options(test_import_cache PRIVATE -Wall -Wextra)
  add_test(NAME import_cache COMMAND test_import_cache)
  # The built-in image decoders against OpenImageIO (TORCS's SGI textures, PNG): same pixels.
  add_executable(test_image_decode renderer/tests/test_image_decode.cpp)
  target_include_directories(test_image_decode PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/renderer/src)
  target_link_libraries(test_image_decode PRIVATE orbit_render)
  target_compile_options(test_image_decode PRIVATE -Wall -Wextra)
  target_compile_definitions(test_image_decode PRIVATE
    ORBIT_TORCS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../shared/data/torcs-cars")
  add_test(NAME image_decode COMMAND test_image_decode)
  add_test(NAME render_orbits_help COMMAND render_orbits --help)
  add_test(NAME render_orbits_bad_size COMMAND render_orbits --size 0 -o out x.obj)
  set_tests_properties(render_orbits_bad_size PROPERTIES WILL_FAIL ON)
endif()
