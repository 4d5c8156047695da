# Tests: unit tests of host modules, and end-to-end tests that run the renderer on PoCL.
# PoCL keeps one kernel cache (POCL_CACHE_DIR, default ~/.cache/pocl) for all tests; it writes each
# entry to a temporary name and renames it into place, so parallel ctest runs can share it.
# Every test's CHECK and REQUIRE (check.h), and the helpers of harness.h; a test that opens no
# device links them too, as the harness opens one only when asked.
add_library(snell_test_harness STATIC check.c harness.c)
target_link_libraries(snell_test_harness PUBLIC snell_probe)
target_include_directories(snell_test_harness PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")

function(snell_test name)
  add_executable(${name} ${name}.c)
  target_link_libraries(${name} PRIVATE snell_test_harness)
endfunction()

snell_test(test_render)
add_test(NAME render_properties COMMAND test_render "${CMAKE_SOURCE_DIR}/scenes")

add_executable(exr_probe exr_probe.c)
target_link_libraries(exr_probe PRIVATE snell_core)
add_test(NAME cli COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh" $<TARGET_FILE:snell> $<TARGET_FILE:exr_probe>
         "${CMAKE_SOURCE_DIR}/scenes" $<BOOL:${SNELL_SANITIZE}>)

# Host modules on their own (no OpenCL device needed).
foreach(t test_image test_metrics test_reference test_cmd)
  snell_test(${t})
endforeach()
add_test(NAME test_image COMMAND test_image "${CMAKE_CURRENT_SOURCE_DIR}/data/exr_zip_equal_size.f32")
add_test(NAME test_metrics COMMAND test_metrics)
add_test(NAME test_reference COMMAND test_reference)
add_test(NAME cmd_helpers COMMAND test_cmd)
# Issue 16: the host modules' includes and calls form no cycle, and no command file uses another.
add_test(NAME host_layering COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_layering.sh" "${CMAKE_SOURCE_DIR}/host"
         $<TARGET_FILE:snell_core>)
set_property(TEST host_layering APPEND PROPERTY LABELS unit)

# Issue 10: partial renders merged (no device: test_merge; end to end: merge_cli) and, when MPI
# was found, mpirun -np N against one process, failed and killed ranks, Ctrl-C (mpi_render).
snell_test(test_merge)
add_test(NAME test_merge COMMAND test_merge)
add_test(NAME merge_cli COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_merge.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes")
# issue 27: sobol parts merge with their estimate (each part's odd samples' means, odd.R/G/B)
add_test(NAME merge_cli_sobol COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_merge.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes")
set_tests_properties(merge_cli_sobol PROPERTIES ENVIRONMENT SN_TEST_SAMPLER=sobol)
if(SNELL_WITH_MPI)
  # The sanitizer build runs the quick subset (equality, merge, a rank without a device).
  set(mpi_mode "")
  if(SNELL_SANITIZE)
    set(mpi_mode quick)
  endif()
  add_test(NAME mpi_render COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_mpi.sh" $<TARGET_FILE:snell>
           $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes" "${MPIEXEC_EXECUTABLE}" ${mpi_mode})
endif()

snell_test(test_fresnel)
add_test(NAME fresnel_snell COMMAND test_fresnel)

snell_test(test_materials)
add_test(NAME materials COMMAND test_materials)

snell_test(test_specialize)
add_test(NAME specialized_equals_all_features COMMAND test_specialize "${CMAKE_SOURCE_DIR}/scenes")
snell_test(test_lanes)
add_test(NAME lanes_equal_scalar COMMAND test_lanes "${CMAKE_SOURCE_DIR}/scenes" "${CMAKE_SOURCE_DIR}/scenes/bench")
# Issue 25: the BVH gives the flat loops' bits (bundled and generated scenes, 1/16 lanes, double)
snell_test(test_bvh)
add_test(NAME bvh_equals_flat COMMAND test_bvh "${CMAKE_SOURCE_DIR}/scenes" "${CMAKE_SOURCE_DIR}/scenes/bench")
# tools/gen_scene (every family loads, counts, determinism) and bench_scale / mitsuba_peer's parts
add_test(NAME scale_tools COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_scale.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/tools")

# Issue 6: float against double on every bundled scene; compare/reference/converge end to end.
snell_test(test_precision)
add_test(NAME float_vs_double COMMAND test_precision "${CMAKE_SOURCE_DIR}/scenes")
set_tests_properties(float_vs_double PROPERTIES SKIP_RETURN_CODE 77)
snell_test(test_compare)
add_test(NAME compare COMMAND test_compare)
snell_test(test_fit)
add_test(NAME fit COMMAND test_fit)
add_test(NAME analysis_cli COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_analysis.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe>)

snell_test(test_intersect)
add_test(NAME intersect_vs_reference COMMAND test_intersect)
# the same tables through the BVH: a box never culls what the exact solve hits
add_test(NAME intersect_vs_reference_bvh COMMAND test_intersect)
set_tests_properties(intersect_vs_reference_bvh PROPERTIES ENVIRONMENT SN_TEST_ACCEL=bvh)

snell_test(test_nee)
add_test(NAME nee_unbiased COMMAND test_nee "${CMAKE_SOURCE_DIR}/scenes")
add_test(NAME nee_shapes COMMAND test_nee "${CMAKE_CURRENT_SOURCE_DIR}/data/nee-shapes" --gain 2)
add_test(NAME nee_inside COMMAND test_nee "${CMAKE_CURRENT_SOURCE_DIR}/data/nee-inside")
snell_test(test_disk_light)
add_test(NAME nee_disk_irradiance COMMAND test_disk_light)

# Issue 7, bad input. The scene loader under libFuzzer (tests/fuzz): libFuzzer needs clang while
# the main build may use gcc, so a custom command compiles the fuzzer with clang from the few host
# files a loaded scene goes through, with ASan and UBSan. fuzz_scene_loader runs it for 60 s
# (skipped, exit 77, where clang or its libFuzzer runtime is missing); fuzz_regressions replays the
# seed corpus and every kept finding through the same target in this build, gcc or not.
add_executable(fuzz_replay fuzz/replay.c fuzz/fuzz_scene.c)
target_link_libraries(fuzz_replay PRIVATE snell_core)
add_test(NAME fuzz_regressions COMMAND fuzz_replay "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions"
         "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus")

option(SNELL_FUZZ "Build the libFuzzer scene-loader target with clang when clang and libFuzzer are available" ON)
set(SNELL_FUZZER "${CMAKE_CURRENT_BINARY_DIR}/fuzz_scene")
set(snell_fuzz_ok FALSE)
if(SNELL_FUZZ)
  find_program(SNELL_CLANG NAMES clang clang-14 clang-15 clang-16)
  if(SNELL_CLANG)
    set(probe "${CMAKE_CURRENT_BINARY_DIR}/fuzz_probe.c")
    file(WRITE "${probe}" "#include <stddef.h>\n#include <stdint.h>\nint LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n")
    execute_process(COMMAND "${SNELL_CLANG}" -fsanitize=fuzzer,address,undefined "${probe}" -o "${probe}.out"
                    RESULT_VARIABLE probe_rc OUTPUT_QUIET ERROR_QUIET)
    if(probe_rc EQUAL 0)
      set(snell_fuzz_ok TRUE)
    endif()
  endif()
  if(NOT snell_fuzz_ok)
    message(STATUS "fuzz_scene: no clang with libFuzzer (install clang libclang-rt-14-dev); fuzz_scene_loader will skip")
  endif()
endif()
if(snell_fuzz_ok)
  set(fuzz_sources fuzz/fuzz_scene.c ../host/scene.c ../host/pack.c ../host/feature_set.c ../host/lights.c
                   ../host/util.c)
  list(TRANSFORM fuzz_sources PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/")
  set(fuzz_werror "")
  if(SNELL_WERROR)
    set(fuzz_werror -Werror)
  endif()
  set(opencl_includes "")
  foreach(dir ${OpenCL_INCLUDE_DIRS})
    list(APPEND opencl_includes "-I${dir}")
  endforeach()
  add_custom_command(
    OUTPUT "${SNELL_FUZZER}"
    COMMAND "${SNELL_CLANG}" -std=c11 -g -O1 -Wall -Wextra ${fuzz_werror} -fsanitize=fuzzer,address,undefined
            -fno-sanitize-recover=undefined -fno-omit-frame-pointer -D_XOPEN_SOURCE=700
            -DCL_TARGET_OPENCL_VERSION=120 "-I${CMAKE_SOURCE_DIR}/host" "-I${CMAKE_SOURCE_DIR}/kernels"
            ${opencl_includes} ${JANSSON_CFLAGS} ${fuzz_sources} -o "${SNELL_FUZZER}" ${JANSSON_LDFLAGS} -lm
    DEPENDS ${fuzz_sources} "${CMAKE_SOURCE_DIR}/host/scene.h" "${CMAKE_SOURCE_DIR}/host/pack.h"
            "${CMAKE_SOURCE_DIR}/host/feature_set.h" "${CMAKE_SOURCE_DIR}/host/lights.h" "${CMAKE_SOURCE_DIR}/host/util.h"
            "${CMAKE_SOURCE_DIR}/kernels/layout.h"
    COMMENT "Building the scene-loader fuzzer with clang (libFuzzer, ASan, UBSan)"
    VERBATIM)
  add_custom_target(fuzz_scene ALL DEPENDS "${SNELL_FUZZER}")
endif()
add_test(NAME fuzz_scene_loader COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzz.sh" "${SNELL_FUZZER}"
         "${CMAKE_CURRENT_SOURCE_DIR}/fuzz" "${CMAKE_CURRENT_BINARY_DIR}/fuzz-run")
# Already ASan+UBSan-instrumented; running it again in the sanitizer build would only double the time.
set_tests_properties(fuzz_scene_loader PROPERTIES SKIP_RETURN_CODE 77 LABELS no-asan)

# The kernel program as GPUs' OpenCL compilers see it (there is no GPU here): clang to SPIR, PTX and
# GCN at one lane, float and double, warnings as errors; skipped (77) without clang's GPU back ends.
# It does not depend on the host build, so the sanitizer build leaves it out.
find_program(SNELL_CL_CLANG NAMES clang clang-14 clang-15 clang-16)
if(NOT SNELL_CL_CLANG)
  set(SNELL_CL_CLANG clang)
endif()
add_test(NAME kernels_compile_for_gpus COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_gpu_compile.sh" "${SNELL_CL_CLANG}"
         ${SNELL_KERNEL_PATHS})
set_tests_properties(kernels_compile_for_gpus PROPERTIES SKIP_RETURN_CODE 77 LABELS "no-asan;portability")

add_executable(test_stability stability/test_stability.c)
target_link_libraries(test_stability PRIVATE snell_test_harness)
add_test(NAME stability_suite COMMAND test_stability "${CMAKE_SOURCE_DIR}/scenes" $<TARGET_FILE:snell>)
add_test(NAME stability_suite_bvh COMMAND test_stability "${CMAKE_SOURCE_DIR}/scenes")
set_tests_properties(stability_suite_bvh PROPERTIES ENVIRONMENT SN_TEST_ACCEL=bvh)
# The suite's own check: with every render failing and the binary's stderr (its --stats) lost, each
# case must fail its row instead of leaving the table.
add_test(NAME stability_self_check COMMAND test_stability --self-check "${CMAKE_SOURCE_DIR}/scenes"
         "sh -c 'exec \"$0\" \"$@\" 2>/dev/null' $<TARGET_FILE:snell>")

# Hostile scene files against the binary: size, depth, huge strings and numbers, wrong types in
# every field; bounded time and memory (the RSS bound is not checked under ASan).
add_executable(test_hostile test_hostile.c)
target_link_libraries(test_hostile PRIVATE PkgConfig::JANSSON)
add_test(NAME hostile_scenes COMMAND test_hostile $<TARGET_FILE:snell> $<BOOL:${SNELL_SANITIZE}>)

# A device without fp64 asked for double precision (PoCL has fp64: the device's flag is cleared).
snell_test(test_fp64)
add_test(NAME no_fp64_device COMMAND test_fp64)

# Issue 27: the sampler against independent references, and the bits of sobol renders.
snell_test(test_sampler)
add_test(NAME sampler_properties COMMAND test_sampler "${CMAKE_SOURCE_DIR}/scenes")

# Issue 14: the error an image estimates for itself against its true error (docs/validation.md).
snell_test(test_estimate)
add_test(NAME estimate_vs_truth COMMAND test_estimate "${CMAKE_SOURCE_DIR}/scenes" "${CMAKE_SOURCE_DIR}/scenes/bench")
add_test(NAME target_error COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_target.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes")

# Issue 14: adaptive sampling's plan (no device) and the renders it drives.
# and the three under the sobol sampler (issue 27: its estimate is as honest)
add_test(NAME estimate_vs_truth_sobol COMMAND test_estimate "${CMAKE_SOURCE_DIR}/scenes" "${CMAKE_SOURCE_DIR}/scenes/bench")
add_test(NAME target_error_sobol COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_target.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes")
set_tests_properties(estimate_vs_truth_sobol target_error_sobol PROPERTIES ENVIRONMENT SN_TEST_SAMPLER=sobol)
snell_test(test_adaptive_plan)
add_test(NAME adaptive_plan COMMAND test_adaptive_plan)
add_test(NAME adaptive_render COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_adaptive.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes")
add_test(NAME adaptive_render_sobol COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_adaptive.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes")
set_tests_properties(adaptive_render_sobol PROPERTIES ENVIRONMENT SN_TEST_SAMPLER=sobol)
# sobol is the default (issue 27): these three keep testing independent samples by name
set_tests_properties(merge_cli target_error adaptive_render PROPERTIES ENVIRONMENT SN_TEST_SAMPLER=independent)

# Shadow rays leave out the spheres around their light: which spheres lights.c marks.
snell_test(test_lights)
add_test(NAME lights_inside COMMAND test_lights)

# Issue 24: no test without a TIMEOUT (tests/check_timeouts.cmake lists them with ctest).
add_test(NAME timeouts_set COMMAND "${CMAKE_COMMAND}" -DCTEST=${CMAKE_CTEST_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR}
         -P "${CMAKE_CURRENT_SOURCE_DIR}/check_timeouts.cmake")

# Labels: `ctest -L unit` is the fast tier for the edit-compile-test loop (host code only, no
# OpenCL device, a few seconds); `device` renders through PoCL; `slow` runs a minute or so; `mpi`
# needs mpirun; `fuzz` is the fuzzer; `portability` compiles the kernels for GPU back ends. The
# whole suite stays the CI gate. A test added without a label here is still run by `ctest`.
set_property(TEST test_image test_metrics test_reference cmd_helpers test_merge compare fit fuzz_regressions
             adaptive_plan lights_inside timeouts_set APPEND PROPERTY LABELS unit)
foreach(t render_properties sampler_properties cli merge_cli merge_cli_sobol fresnel_snell materials specialized_equals_all_features
          lanes_equal_scalar float_vs_double analysis_cli intersect_vs_reference nee_unbiased stability_suite
          stability_self_check hostile_scenes no_fp64_device estimate_vs_truth target_error nee_shapes nee_inside
          nee_disk_irradiance adaptive_render bvh_equals_flat intersect_vs_reference_bvh stability_suite_bvh
          estimate_vs_truth_sobol target_error_sobol adaptive_render_sobol)
  if(TEST ${t})
    set_property(TEST ${t} APPEND PROPERTY LABELS device)
  endif()
endforeach()
set_property(TEST lanes_equal_scalar intersect_vs_reference stability_suite hostile_scenes intersect_vs_reference_bvh
             stability_suite_bvh APPEND PROPERTY LABELS slow)
set_property(TEST fuzz_scene_loader APPEND PROPERTY LABELS fuzz slow)
if(TEST mpi_render)
  set_property(TEST mpi_render APPEND PROPERTY LABELS mpi device)
endif()

# Issue 24: every test has a TIMEOUT, about 5x its time in the release build on the project's 2
# cores while other work shares them (docs/testing.md has the figures), at most 900 s; the
# sanitizer build, slower, doubles it (still at most 900). timeouts_set fails when a test lacks
# one, so a test added without it is caught: give it one here.
function(snell_timeout seconds)
  if(SNELL_SANITIZE)
    math(EXPR seconds "${seconds} * 2")
  endif()
  if(seconds GREATER 900)
    set(seconds 900)
  endif()
  foreach(t ${ARGN})
    if(TEST ${t})
      set_tests_properties(${t} PROPERTIES TIMEOUT ${seconds})
    endif()
  endforeach()
endfunction()
# Release times (s) in one tools/setup test with two other engineers' suites on the machine:
# lanes_equal_scalar 513, stability_suite 234, intersect_vs_reference 66, fuzz_scene_loader 63,
# mpi_render 63, cli 62, estimate_vs_truth 60, kernels_compile_for_gpus 46, hostile_scenes 45,
# nee_unbiased 29, target_error 26, adaptive_render 23, analysis_cli 15, merge_cli 13,
# float_vs_double 12, the rest under 10 (render_properties 7 to 52). With a cold PoCL cache and two
# busy loops besides, the kernel builds dominate: lanes_equal_scalar 685, materials 125,
# float_vs_double past 200 (its old timeout), nee_inside 66, nee_shapes 58, nee_disk_irradiance 32.
snell_timeout(30 test_image test_metrics cmd_helpers test_merge compare fit adaptive_plan lights_inside
              fuzz_regressions timeouts_set)
snell_timeout(60 test_reference host_layering no_fp64_device stability_self_check)
snell_timeout(120 fresnel_snell)
snell_timeout(200 target_error)
snell_timeout(600 sampler_properties)
snell_timeout(300 estimate_vs_truth_sobol adaptive_render_sobol)
snell_timeout(200 target_error_sobol)
snell_timeout(300 merge_cli merge_cli_sobol analysis_cli adaptive_render render_properties cli mpi_render fuzz_scene_loader
              kernels_compile_for_gpus estimate_vs_truth nee_shapes nee_inside nee_disk_irradiance scale_tools)
snell_timeout(400 intersect_vs_reference nee_unbiased intersect_vs_reference_bvh)
# bvh_equals_flat: 22 s warm, 167 s with a cold cache on loaded cores; stability_suite_bvh as stability_suite
snell_timeout(600 materials specialized_equals_all_features hostile_scenes bvh_equals_flat)
snell_timeout(900 lanes_equal_scalar stability_suite float_vs_double stability_suite_bvh)

# Issue 26: --display-server against a fake viewer that speaks tev's protocol (tests/fake_tev.c).
add_executable(fake_tev fake_tev.c)
target_link_libraries(fake_tev PRIVATE snell_core)
add_test(NAME display_server COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/test_display.sh" $<TARGET_FILE:snell>
         $<TARGET_FILE:exr_probe> "${CMAKE_SOURCE_DIR}/scenes" $<TARGET_FILE:fake_tev> "${MPIEXEC_EXECUTABLE}")
set_property(TEST display_server APPEND PROPERTY LABELS device)
snell_timeout(300 display_server)
