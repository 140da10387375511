add_executable(pipeline_bench pipeline_bench.cc)
target_link_libraries(pipeline_bench PRIVATE benchmark::benchmark dage_core_classical dage_fuse dage_mesh dage_datasets)
target_compile_definitions(pipeline_bench PRIVATE DAGE_BENCH_SHARED_DIR="${DAGE_SHARED_DIR}")
