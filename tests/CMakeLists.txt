# tests: GoogleTest suites per concern (lib, xray, dem, reports, regression), the CLI cases
# (cli/cases.sh runs the real binary; Python checks with numpy/scipy), and the find_package consumer.
# It may include every room.
include(GoogleTest)

# Unit suites, listed explicitly.
add_executable(layerscope_lib_tests
  lib/test_stats.cpp
  lib/test_psd.cpp
  lib/test_washboard.cpp
  lib/test_store.cpp
  lib/test_compare.cpp
  lib/test_defects.cpp
  lib/test_select.cpp
  lib/test_heap.cpp)
target_link_libraries(layerscope_lib_tests PRIVATE layerscope::core layerscope_warnings
                      GTest::gtest_main fmt::fmt PkgConfig::FFTW3 TIFF::TIFF hdf5::hdf5
                      nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
target_include_directories(layerscope_lib_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(layerscope_lib_tests PRIVATE
  LAYERSCOPE_FIXTURES="${PROJECT_SOURCE_DIR}/fixtures")
gtest_discover_tests(layerscope_lib_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")

# One test per fixed bug, library and DEM engine alike (regression/test_regressions.cpp).
add_executable(layerscope_regression_tests regression/test_regressions.cpp)
target_link_libraries(layerscope_regression_tests PRIVATE layerscope::core layerscope::dem
                      layerscope_warnings GTest::gtest_main TIFF::TIFF)
target_include_directories(layerscope_regression_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
gtest_discover_tests(layerscope_regression_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")

add_executable(layerscope_xray_tests xray/test_xray.cpp xray/test_budget.cpp)
target_link_libraries(layerscope_xray_tests PRIVATE layerscope::xray layerscope::core layerscope_warnings
                      GTest::gtest_main PkgConfig::XRL TIFF::TIFF)
target_include_directories(layerscope_xray_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(layerscope_xray_tests PRIVATE
  LAYERSCOPE_FIXTURES="${PROJECT_SOURCE_DIR}/fixtures")
gtest_discover_tests(layerscope_xray_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")

# The DEM engine by subject; dem_test_util.hpp holds the helpers they share.
add_executable(layerscope_dem_tests
  dem/test_contact_law.cpp
  dem/test_time_step.cpp
  dem/test_size_distribution.cpp
  dem/test_bulk.cpp
  dem/test_threads.cpp
  dem/test_guard.cpp
  dem/test_walls.cpp
  dem/test_neighbours.cpp
  dem/test_force_plan.cpp
  dem/test_checkpoint.cpp
  dem/test_vtk.cpp
  dem/test_lammps_data.cpp
  dem/test_depth.cpp
  dem/test_pair_batch.cpp
  dem/test_narrow_period.cpp
  dem/test_hopper.cpp)
# The vectorised pair kernels are internal to dem_core; their test includes the header directly.
target_include_directories(layerscope_dem_tests PRIVATE ${PROJECT_SOURCE_DIR}/dem_core/src)
target_link_libraries(layerscope_dem_tests PRIVATE layerscope::dem layerscope::core layerscope_warnings
                      GTest::gtest_main OpenMP::OpenMP_CXX ZLIB::ZLIB)
# Each DEM test uses both cores (OpenMP); two at once oversubscribe them and run several times
# slower, so ctest gives each the two processors.
gtest_discover_tests(layerscope_dem_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2" PROCESSORS 2)

add_executable(layerscope_reports_tests reports/test_reports.cpp)
find_package(PNG QUIET)
layerscope_require(PNG_FOUND libpng-dev)
target_include_directories(layerscope_reports_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(layerscope_reports_tests PRIVATE layerscope::reports layerscope::core
                      layerscope_warnings GTest::gtest_main PNG::PNG)
gtest_discover_tests(layerscope_reports_tests DISCOVERY_TIMEOUT 60)

# CLI behaviour through CTest: each case runs the real binary (tests/cli/cases.sh).
set(_cli ${CMAKE_CURRENT_SOURCE_DIR}/cli/cases.sh)
set(_cli_cases
  version help_every_subcommand unknown_option_exit2
  metrics_table metrics_json_matches_scipy metrics_csv metrics_set_cdf
  metrics_missing_file metrics_not_a_map metrics_nonfloat_tiff metrics_h5_without_depth
  metrics_nan_pixels metrics_tiny_map metrics_set_mixed_shapes metrics_set_mixed_pixel_sizes
  metrics_no_overwrite metrics_zero_pixel_size
  psd_csv_sums_to_variance psd_store_h5py psd_store_refuses_twice
  washboard_prediction washboard_detection washboard_bad_rpm
  report_fixture_study report_in_browser report_refuses_bad_input report_maps_on_command_line
  demo_writes_tables demo_refuses_existing
  xray_help xray_curve_matches_python xray_spectrum_csv xray_roundtrip_cli xray_bad_config
  xray_missing_stack xray_gain_cli xray_budget_matches_python xray_budget_bad_input counts_do_not_wrap
  xray_calibrate_cli xray_invert_systematics
  dem_depth_hand_dump dem_depth_lammps dem_spread_quick_cohesion dem_spread_resume
  dem_spread_hopper dem_repose_monotone dem_calibrate_repose)
foreach(_case IN LISTS _cli_cases)
  add_test(NAME cli.${_case} COMMAND bash ${_cli} ${_case})
  set_tests_properties(cli.${_case} PROPERTIES ENVIRONMENT
    "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;PY=/usr/bin/python3;HELPERS=${CMAKE_CURRENT_SOURCE_DIR}/cli")
endforeach()
# Sweeps (tests/cli/sweep_cases.sh); the engines' cases are skipped (77) where the engine is not
# installed.
set(_sweep_cases sweep_plan sweep_bad_input sweep_local_jobs sweep_kill_resume sweep_parallel
    sweep_repose sweep_slurm_scripts sweep_slurm_cluster)
foreach(_case IN LISTS _sweep_cases)
  add_test(NAME cli.${_case} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/sweep_cases.sh ${_case})
  set_tests_properties(cli.${_case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 ENVIRONMENT
    "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;PY=/usr/bin/python3;HELPERS=${CMAKE_CURRENT_SOURCE_DIR}/cli")
endforeach()
# Experiment against simulation (tests/cli/compare_cases.sh).
set(_compare_cases compare_matches_scipy compare_bad_input compare_block_average
    compare_study_manifest compare_self_identification)
foreach(_case IN LISTS _compare_cases)
  add_test(NAME cli.${_case} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/compare_cases.sh ${_case})
  set_tests_properties(cli.${_case} PROPERTIES TIMEOUT 900 ENVIRONMENT
    "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;PY=/usr/bin/python3;HELPERS=${CMAKE_CURRENT_SOURCE_DIR}/cli")
endforeach()
set_tests_properties(cli.compare_self_identification PROPERTIES PROCESSORS 2)
# LAMMPS both ways (tests/cli/lammps_cases.sh): skipped (77) where lmp is not installed.
set(_lammps_cases lammps_exact_cross_check lammps_narrow_cross_check lammps_touching_roller lammps_quick_deck_mpirun
    lammps_bad_data)
foreach(_case IN LISTS _lammps_cases)
  add_test(NAME cli.${_case} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/lammps_cases.sh ${_case})
  set_tests_properties(cli.${_case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 ENVIRONMENT
    "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;PY=/usr/bin/python3;HELPERS=${CMAKE_CURRENT_SOURCE_DIR}/cli")
endforeach()
set_tests_properties(cli.lammps_quick_deck_mpirun cli.lammps_exact_cross_check
                     cli.lammps_narrow_cross_check PROPERTIES PROCESSORS 2)
# Reliability (tests/cli/reliability_cases.sh).
set(_reliability_cases sizes_checked_before_allocation grid_keys_bounded bad_particle_named
    outputs_all_or_nothing gain_reads_every_frame spread_sigkill_resume full_disk
    concurrent_writers)
foreach(_case IN LISTS _reliability_cases)
  add_test(NAME cli.${_case} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/reliability_cases.sh ${_case})
  set_tests_properties(cli.${_case} PROPERTIES TIMEOUT 600 ENVIRONMENT
    "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;PY=/usr/bin/python3;HELPERS=${CMAKE_CURRENT_SOURCE_DIR}/cli")
endforeach()
# These run dem spread (OpenMP on both cores): next to another test they oversubscribe the cores.
set_tests_properties(cli.spread_sigkill_resume cli.concurrent_writers PROPERTIES PROCESSORS 2)
# Defects and DEM renders (tests/cli/defects_cases.sh).
set(_defects_cases defects_matches_scipy defects_overlay defects_bad_input render_discs
    render_spread_report)
foreach(_case IN LISTS _defects_cases)
  add_test(NAME cli.${_case} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/defects_cases.sh ${_case})
  set_tests_properties(cli.${_case} PROPERTIES ENVIRONMENT
    "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;PY=/usr/bin/python3;HELPERS=${CMAKE_CURRENT_SOURCE_DIR}/cli")
endforeach()
# The member runs use both cores.
set_tests_properties(cli.sweep_local_jobs cli.sweep_kill_resume cli.sweep_parallel
                     cli.sweep_repose cli.sweep_slurm_cluster PROPERTIES PROCESSORS 2)
set_tests_properties(cli.dem_depth_lammps PROPERTIES SKIP_RETURN_CODE 77)
set_tests_properties(cli.report_in_browser PROPERTIES SKIP_RETURN_CODE 77 ENVIRONMENT
  "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;PY=/usr/bin/python3;HELPERS=${CMAKE_CURRENT_SOURCE_DIR}/cli;ARTIFACTS=${PROJECT_BINARY_DIR}/artifacts")
# The DEM runs use both cores (OpenMP); two at once would oversubscribe them, so ctest -j2 runs
# each of these alone.
set_tests_properties(cli.dem_spread_resume cli.demo_writes_tables cli.dem_spread_hopper
                     cli.render_spread_report
                     PROPERTIES TIMEOUT 900 PROCESSORS 2)
# These small DEM cases gain little from a second thread (alone on the machine, 2026-12-25:
# 33, 20, 61 and 11 s on one thread against 25, 14, 60 and 10 s on two): one thread each, so
# ctest -j2 runs another test beside them without oversubscribing the cores. Their thread counts
# are not what they check; the resume cases above compare runs on one and two threads.
set_tests_properties(cli.dem_spread_quick_cohesion cli.dem_repose_monotone
                     cli.dem_calibrate_repose PROPERTIES TIMEOUT 900)
set_tests_properties(cli.dem_spread_quick_cohesion cli.dem_repose_monotone
                     cli.dem_calibrate_repose cli.full_disk
                     PROPERTIES ENVIRONMENT_MODIFICATION "OMP_NUM_THREADS=set:1")

# The Python module (python/): pytest against the CLI and numpy/scipy, and `pip install .` into a
# fresh virtual environment. Skipped, with the reason, when the module is not built or
# scikit-build-core cannot be had.
if(TARGET layerscope_python)
  add_test(NAME python.pytest
           COMMAND ${LAYERSCOPE_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${CMAKE_CURRENT_SOURCE_DIR}/python/test_layerscope.py)
  set_tests_properties(python.pytest PROPERTIES ENVIRONMENT
    "PYTHONPATH=$<TARGET_FILE_DIR:layerscope_python>;LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures;DOCS=${PROJECT_SOURCE_DIR}/docs")
  add_test(NAME python.pip_install
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python/pip_install.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.pip_install PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1800 PROCESSORS 2
    ENVIRONMENT "LAYERSCOPE=$<TARGET_FILE:layerscope>;FIXTURES=${PROJECT_SOURCE_DIR}/fixtures")
else()
  add_test(NAME python.pytest COMMAND sh -c "echo 'SKIPPED: the Python module is not built (pybind11-dev, python3-dev)'; exit 77")
  set_tests_properties(python.pytest PROPERTIES SKIP_RETURN_CODE 77)
endif()

# The installed package: installs this build into a temporary prefix, then configures, builds and
# runs tests/consumer against it (find_package(layerscope), a metric on a map made in memory).
# Needs the libraries built (run after cmake --build).
add_test(NAME consumer.find_package
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
          -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR} -DCONFIG=$<CONFIG>
          "-DGENERATOR=${CMAKE_GENERATOR}" "-DCXX_COMPILER=${CMAKE_CXX_COMPILER}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
set_tests_properties(consumer.find_package PROPERTIES TIMEOUT 600)

# The whole suite again under AddressSanitizer + UndefinedBehaviorSanitizer (GCC; but the Python
# module and the package consumer) and every libFuzzer harness for 20 s (clang), each in a tree
# of its own (tests/sanitized.sh). The harnesses are skipped, with the reason, without clang.
if(NOT LAYERSCOPE_SANITIZE)
  set(_san bash ${CMAKE_CURRENT_SOURCE_DIR}/sanitized.sh)
  add_test(NAME sanitized.build COMMAND ${_san} build ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/asan)
  set_tests_properties(sanitized.build PROPERTIES FIXTURES_SETUP asan PROCESSORS 2 TIMEOUT 3600)
  add_test(NAME sanitized.suite COMMAND ${_san} suite ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/asan)
  set_tests_properties(sanitized.suite PROPERTIES FIXTURES_REQUIRED asan PROCESSORS 2 TIMEOUT 5400)
  add_test(NAME fuzz.build COMMAND ${_san} fuzz-build ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/fuzz)
  set_tests_properties(fuzz.build PROPERTIES FIXTURES_SETUP fuzz PROCESSORS 2 TIMEOUT 3600
                       SKIP_RETURN_CODE 77)
  add_test(NAME fuzz.classify COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_fuzz_classify.py)
  file(STRINGS ${PROJECT_SOURCE_DIR}/fuzz/harnesses.txt _harnesses REGEX "^[a-z0-9_]+$")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/fuzz/harnesses.txt)
  foreach(_h IN LISTS _harnesses)
    add_test(NAME fuzz.${_h}
             COMMAND ${_san} fuzz ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/fuzz ${_h} 20)
    set_tests_properties(fuzz.${_h} PROPERTIES FIXTURES_REQUIRED fuzz TIMEOUT 300
                         SKIP_RETURN_CODE 77)
  endforeach()
endif()

# Under ASan + UBSan everything runs 3-10 times slower: the CLI cases' timeouts are tripled there.
if(LAYERSCOPE_SANITIZE)
  get_directory_property(_all_tests TESTS)
  foreach(_t IN LISTS _all_tests)
    get_test_property(${_t} TIMEOUT _timeout)
    if(NOT _timeout)
      set(_timeout 300)
    endif()
    math(EXPR _timeout "${_timeout} * 3")
    set_tests_properties(${_t} PROPERTIES TIMEOUT ${_timeout})
  endforeach()
endif()
