cmake_minimum_required(VERSION 3.25)
project(snell VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(SNELL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# Warnings fail the build in CI and development (tools/setup test turns it on), not in a user's
# build, where a newer compiler may warn of what ours does not.
option(SNELL_WERROR "Treat compiler warnings as errors" OFF)

find_package(OpenCL REQUIRED)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED) # the --display-server sender
find_package(PkgConfig REQUIRED)
pkg_check_modules(OPENEXR REQUIRED IMPORTED_TARGET OpenEXR)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson)
# MPI (Open MPI: libopenmpi-dev): `mpirun -np N snell render` renders one image on N ranks. The
# binary still runs without mpirun; -DSNELL_WITH_MPI=OFF builds without it.
find_package(MPI COMPONENTS C QUIET)
option(SNELL_WITH_MPI "Render across MPI ranks (mpirun -np N snell render)" ${MPI_C_FOUND})
if(SNELL_WITH_MPI AND NOT MPI_C_FOUND)
  message(FATAL_ERROR "SNELL_WITH_MPI is ON but no MPI was found (Debian: apt-get install libopenmpi-dev openmpi-bin)")
endif()
message(STATUS "snell: MPI rendering ${SNELL_WITH_MPI}")

# Messages are built with snprintf into fixed buffers; truncating an over-long path is intended.
add_compile_options(-Wall -Wextra -Wno-format-truncation)
if(SNELL_WERROR)
  add_compile_options(-Werror)
endif()
add_compile_definitions(_XOPEN_SOURCE=700 SNELL_VERSION="${PROJECT_VERSION}")
if(SNELL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Kernel sources, in the order they are concatenated into one program: the shared layout header,
# helpers, primitives, scene traversal, materials, the entry kernel.
set(SNELL_KERNELS
  kernels/layout.h
  kernels/real.cl
  kernels/rng.cl
  kernels/sampler.cl
  kernels/camera.cl
  kernels/hit.cl
  kernels/sphere.cl
  kernels/plane.cl
  kernels/capped.cl
  kernels/cylinder.cl
  kernels/frustum.cl
  kernels/bvh.cl
  kernels/scene.cl
  kernels/diffuse.cl
  kernels/mirror.cl
  kernels/dielectric.cl
  kernels/nee.cl
  kernels/render.cl
  kernels/probe.cl)
list(TRANSFORM SNELL_KERNELS PREPEND "${CMAKE_SOURCE_DIR}/" OUTPUT_VARIABLE SNELL_KERNEL_PATHS)
set(SNELL_EMBEDDED "${CMAKE_BINARY_DIR}/kernel_sources.c")
add_custom_command(
  OUTPUT "${SNELL_EMBEDDED}"
  COMMAND ${CMAKE_COMMAND} "-DFILES=${SNELL_KERNEL_PATHS}" "-DOUT=${SNELL_EMBEDDED}"
          -P "${CMAKE_SOURCE_DIR}/cmake/embed_kernels.cmake"
  DEPENDS ${SNELL_KERNEL_PATHS} "${CMAKE_SOURCE_DIR}/cmake/embed_kernels.cmake"
  COMMENT "Embedding kernel sources"
  VERBATIM)

add_library(snell_core STATIC
  host/scene.c
  host/feature_set.c
  host/pack.c
  host/bvh.c
  host/lights.c
  host/cl_device.c
  host/render.c
  host/merge.c
  host/adaptive.c
  host/estimate.c
  host/image.c
  host/metrics.c
  host/progress.c
  host/util.c
  host/tempfiles.c
  host/launcher.c
  host/session.c
  host/cmd_util.c
  host/display.c
  host/cmd_render.c
  host/cmd_compare.c
  host/cmd_reference.c
  host/cmd_converge.c
  host/cmd_merge.c
  host/cmd_devices.c
  host/fit.c
  host/cmd_info.c
  "${SNELL_EMBEDDED}")
target_include_directories(snell_core PUBLIC host kernels)
target_link_libraries(snell_core PUBLIC OpenCL::OpenCL PNG::PNG PkgConfig::OPENEXR PkgConfig::JANSSON Threads::Threads m)
target_compile_definitions(snell_core PUBLIC CL_TARGET_OPENCL_VERSION=120)
if(SNELL_WITH_MPI)
  target_sources(snell_core PRIVATE host/cmd_render_mpi.c)
  target_link_libraries(snell_core PUBLIC MPI::MPI_C)
  target_compile_definitions(snell_core PUBLIC SNELL_WITH_MPI=1)
endif()

add_executable(snell host/main.c)
target_link_libraries(snell PRIVATE snell_core)

# For the tests only, so never in the binary: the probe kernels' host side (the kernels' own
# intersections on arrays of rays) and the double-precision reference they are checked against.
add_library(snell_probe STATIC host/probe.c host/reference/intersect_ref.c)
target_include_directories(snell_probe PUBLIC host/reference)
target_link_libraries(snell_probe PUBLIC snell_core)
set_target_properties(snell PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}")

enable_testing()
add_subdirectory(tests)
