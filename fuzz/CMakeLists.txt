# libFuzzer targets for every reader of outside data, built with clang and AddressSanitizer +
# UndefinedBehaviorSanitizer in a build folder of their own:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DDAGE_FUZZ=ON && cmake --build build-fuzz
#   ./build-fuzz/fuzz/fuzz_ply -max_total_time=600 build-fuzz/fuzz/corpus/ply
# ctest in that folder runs each target for DAGE_FUZZ_SECONDS (default 30) on its seed corpus.
set(DAGE_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz target runs under ctest")
set(corpus_root ${CMAKE_CURRENT_BINARY_DIR}/corpus)

add_library(dage_fuzz_readers INTERFACE)
target_link_libraries(dage_fuzz_readers INTERFACE dage_workspace dage_formats dage_net_base dage_datasets dage_scan_io)

set(targets colmap_text colmap_binary ply safetensors manifest net_config dataset_text scan_files)
foreach(t ${targets})
  add_executable(fuzz_${t} fuzz_${t}.cc)
  target_link_libraries(fuzz_${t} PRIVATE dage_fuzz_readers)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  # Seeds: the committed ones, plus real files from ../shared where a format has them.
  file(MAKE_DIRECTORY ${corpus_root}/${t})
  file(GLOB seeds ${CMAKE_CURRENT_SOURCE_DIR}/seeds/${t}/*)
  file(COPY ${seeds} DESTINATION ${corpus_root}/${t})
  add_test(NAME fuzz_${t} COMMAND fuzz_${t} -max_total_time=${DAGE_FUZZ_SECONDS} -rss_limit_mb=4096 -max_len=65536
           -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/crash-${t}- ${corpus_root}/${t})
  set_tests_properties(fuzz_${t} PROPERTIES TIMEOUT 600)
endforeach()
# Regression inputs: every crash found became a file under regressions/<target>/, replayed as a test.
foreach(t ${targets})
  file(GLOB reg ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t}/*)
  if(reg)
    add_test(NAME fuzz_${t}_regressions COMMAND fuzz_${t} ${reg})
  endif()
endforeach()

# dataset_text picks its format by the first byte modulo 7: 'F' (70) = Middlebury, 'G' (71) = 7-Scenes.
set(sep "\n====\n")
if(EXISTS ${DAGE_SHARED_DIR}/datasets/templeSparseRing/templeSR_par.txt)
  file(READ ${DAGE_SHARED_DIR}/datasets/templeSparseRing/templeSR_par.txt par)
  file(WRITE ${corpus_root}/dataset_text/shared_temple_par.txt "F${par}")
endif()
if(EXISTS ${DAGE_SHARED_DIR}/datasets/7scenes-seq/frame-000000.pose.txt)
  file(READ ${DAGE_SHARED_DIR}/datasets/7scenes-seq/frame-000000.pose.txt pose)
  file(READ ${DAGE_SHARED_DIR}/datasets/7scenes-seq/camera-intrinsics.txt k)
  file(WRITE ${corpus_root}/dataset_text/shared_7scenes.txt "G${pose}${sep}${k}")
endif()
if(EXISTS ${DAGE_SHARED_DIR}/dage/tiny-config.json)
  file(COPY ${DAGE_SHARED_DIR}/dage/tiny-config.json DESTINATION ${corpus_root}/net_config)
endif()
