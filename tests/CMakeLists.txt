# One test executable per module, run through CTest. Tests that read ../shared/data fail when it is
# missing under CI=true and skip elsewhere (see shared_data.h).
find_package(GTest REQUIRED)
include(GoogleTest)

set(MM_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The shared folder beside the clone")

function(mm_add_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE MM_SHARED_DIR="${MM_SHARED_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endfunction()

# One line per module.
mm_add_test(test_render mm_render TBB::tbb)
mm_add_test(test_synth mm_synth mm_render mm_tsdf mm_meshing)
mm_add_test(test_data mm_data)
mm_add_test(test_tsdf mm_tsdf TBB::tbb)
mm_add_test(test_meshing mm_meshing TBB::tbb)
mm_add_test(test_deform mm_deform)
mm_add_test(test_pgo mm_pgo mm_data)
mm_add_test(test_registration mm_registration)
mm_add_test(test_pipeline mm_pipeline mm_synth mm_meshing)
mm_add_test(test_pipeline_stages mm_pipeline mm_synth nlohmann_json::nlohmann_json)
target_compile_definitions(test_pipeline_stages PRIVATE MM_MULTIMESH_BIN="$<TARGET_FILE:multimesh>")
add_dependencies(test_pipeline_stages multimesh)
mm_add_test(test_config mm_pipeline)
mm_add_test(test_loops mm_loops mm_render mm_synth TBB::tbb)
