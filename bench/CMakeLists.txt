# Google Benchmark targets (not tests). Run bench/run_metrics.sh for the comparison with numpy.
add_executable(bench_metrics bench_metrics.cpp)
target_link_libraries(bench_metrics PRIVATE layerscope::core layerscope_warnings benchmark::benchmark
                      OpenMP::OpenMP_CXX)
add_executable(bench_stack_sum bench_stack_sum.cpp)
target_link_libraries(bench_stack_sum PRIVATE layerscope::xray layerscope_warnings)
add_executable(bench_dem bench_dem.cpp)
target_link_libraries(bench_dem PRIVATE layerscope::dem layerscope_warnings benchmark::benchmark
                      OpenMP::OpenMP_CXX)
add_executable(bench_dem_seed bench_dem_seed.cpp)
target_link_libraries(bench_dem_seed PRIVATE layerscope::dem layerscope_warnings OpenMP::OpenMP_CXX)
# The pair kernel alone (internal header from dem_core/src).
add_executable(bench_pair_kernel bench_pair_kernel.cpp)
target_include_directories(bench_pair_kernel PRIVATE ${PROJECT_SOURCE_DIR}/dem_core/src)
target_link_libraries(bench_pair_kernel PRIVATE layerscope::dem layerscope_warnings)
# Figure rendering (PLplot) and figure CSVs.
add_executable(bench_reports bench_reports.cpp)
target_link_libraries(bench_reports PRIVATE layerscope::reports layerscope_warnings
                      benchmark::benchmark)
