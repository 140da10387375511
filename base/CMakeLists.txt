# Foundations every other folder may use: errors, atomic files, content hashing, the options
# model, progress and cancellation, fault injection, thread settings. Depends on nothing of dage.
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
find_library(XXHASH_LIBRARY xxhash REQUIRED)
add_library(dage_base atomic_file.cc path_exists.cc content_hash.cc options_model.cc progress.cc fault.cc threads.cc job_pool.cc)
target_include_directories(dage_base SYSTEM PRIVATE ${XXHASH_INCLUDE_DIR})
target_link_libraries(dage_base PUBLIC nlohmann_json::nlohmann_json PRIVATE ${XXHASH_LIBRARY} opencv_core OpenMP::OpenMP_CXX)
