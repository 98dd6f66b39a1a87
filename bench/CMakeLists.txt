# Google Benchmark targets (not tests). Run bench/run_metrics.sh for the comparison with numpy.
add_executable(bench_metrics bench_metrics.cpp)
target_link_libraries(bench_metrics PRIVATE layerscope::core layerscope_warnings benchmark::benchmark
                      OpenMP::OpenMP_CXX)
