# One test executable per module, run through CTest. Tests that read ../shared/data fail when it is
# missing under CI=true and skip elsewhere (see shared_data.h).
#
# Every test is labelled with its module (`ctest -L pipeline`); tests that take more than about
# 10 s in Release on 2 cores are also labelled `slow` (`ctest -LE slow` leaves them out, as the
# sanitizer suite does).
find_package(GTest REQUIRED)
include(GoogleTest)

set(MM_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The shared folder beside the clone")

# mm_add_test(test_<module> LIBS <libraries...> [SLOW <gtest patterns...>])
function(mm_add_test name)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "" "" "LIBS;SLOW")
  string(REGEX REPLACE "^test_" "" module ${name})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE MM_SHARED_DIR="${MM_SHARED_DIR}")
  if(MULTIMESH_TSAN)  # OpenCV and llvmpipe on the calling thread: tsan_serial_libraries.cpp
    target_sources(${name} PRIVATE tsan_serial_libraries.cpp)
    target_link_libraries(${name} PRIVATE opencv_core)
  endif()
  if(ARG_SLOW)
    list(JOIN ARG_SLOW ":" slow)
    gtest_discover_tests(${name} TEST_FILTER "-${slow}" TEST_LIST ${name}_fast
                         DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 LABELS "${module}")
    gtest_discover_tests(${name} TEST_FILTER "${slow}" TEST_LIST ${name}_slow
                         DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
    # Two labels cannot go through gtest_discover_tests' PROPERTIES (the list is flattened into
    # separate arguments): they are set by a file CTest includes after the discovered list.
    set(labels_file ${CMAKE_CURRENT_BINARY_DIR}/${name}_slow_labels.cmake)
    file(WRITE ${labels_file} "if(${name}_slow)\n  set_tests_properties(\${${name}_slow} "
                              "PROPERTIES LABELS \"${module};slow\")\nendif()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${labels_file})
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 LABELS "${module}")
  endif()
endfunction()

# One line per module.
mm_add_test(test_render LIBS mm_render TBB::tbb)
mm_add_test(test_synth LIBS mm_synth mm_render mm_tsdf mm_meshing
            SLOW "SynthFusion.GroundTruthPosesReproduceTheMeshAndOdometryIsWorse")
mm_add_test(test_data LIBS mm_data opencv_core opencv_imgcodecs opencv_imgproc opencv_calib3d)
mm_add_test(test_tsdf LIBS mm_tsdf TBB::tbb)
mm_add_test(test_meshing LIBS mm_meshing TBB::tbb)
mm_add_test(test_deform LIBS mm_deform Ceres::ceres)  # Ceres: the eq. 11 energy test
mm_add_test(test_pgo LIBS mm_pgo mm_data)
# Tests over MPI ranks: one executable each (its own main), run by mpirun on 1, 2 and 3 ranks,
# labelled LABEL; those on SLOW_RANKS ranks are labelled `slow` too (the sanitizer suite leaves them
# out). Outside CI a machine without mpirun skips them (77); under CI=true that is a failure.
function(mm_add_mpi_test name label)
  cmake_parse_arguments(MPI_TEST "" "" "SLOW_RANKS;LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${MPI_TEST_LIBS} mm_mpi GTest::gtest)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE MM_SHARED_DIR="${MM_SHARED_DIR}")
  if(MPIEXEC_EXECUTABLE)
    foreach(n 1 2 3)
      set(labels ${label})
      if(n IN_LIST MPI_TEST_SLOW_RANKS)
        list(APPEND labels slow)
      endif()
      add_test(NAME ${label}.ranks_${n}
               COMMAND ${MPIEXEC_EXECUTABLE} --allow-run-as-root --oversubscribe
                       ${MPIEXEC_NUMPROC_FLAG} ${n} $<TARGET_FILE:${name}>)
      set_tests_properties(${label}.ranks_${n} PROPERTIES LABELS "${labels}" TIMEOUT 900
                           PROCESSORS ${n})
    endforeach()
  else()
    add_test(NAME ${label}.mpirun_missing
             COMMAND sh -c "echo 'mpirun not found (Debian package openmpi-bin)'; [ \"$CI\" != true ] && exit 77; exit 1")
    set_tests_properties(${label}.mpirun_missing PROPERTIES SKIP_RETURN_CODE 77)
  endif()
endfunction()
# The back end over ranks.
mm_add_mpi_test(test_pgo_distributed pgo_distributed LIBS mm_pgo mm_data)
# The whole run over ranks: each count runs two pipelines per test, over 15 minutes under the
# sanitizers on 2 cores, so they are left out there; test_loops runs detection over ranks (as
# threads) under them.
mm_add_mpi_test(test_pipeline_mpi pipeline_mpi SLOW_RANKS 1 2 3
                LIBS mm_pipeline mm_synth nlohmann_json::nlohmann_json)
mm_add_test(test_registration LIBS mm_registration)
mm_add_test(test_pipeline LIBS mm_pipeline mm_synth mm_meshing nlohmann_json::nlohmann_json
            SLOW "PipelineEndToEnd.*")
mm_add_test(test_pipeline_stages LIBS mm_pipeline mm_synth TBB::tbb nlohmann_json::nlohmann_json
            SLOW "FrontEnd.*")
target_compile_definitions(test_pipeline_stages PRIVATE MM_MULTIMESH_BIN="$<TARGET_FILE:multimesh>")
add_dependencies(test_pipeline_stages multimesh)
mm_add_test(test_stage_cache LIBS mm_pipeline mm_synth nlohmann_json::nlohmann_json
            SLOW "StageCacheRun.*")
target_include_directories(test_stage_cache PRIVATE ${PROJECT_SOURCE_DIR}/pipeline/src)
mm_add_test(test_config LIBS mm_pipeline)
target_compile_definitions(test_config PRIVATE MM_MULTIMESH_BIN="$<TARGET_FILE:multimesh>")
add_dependencies(test_config multimesh)
mm_add_test(test_closure_refinement LIBS mm_pipeline mm_synth)
# The command line, through the built executable.
mm_add_test(test_cli LIBS mm_pipeline mm_meshing mm_data nlohmann_json::nlohmann_json)
target_compile_definitions(test_cli PRIVATE MM_MULTIMESH_EXE="$<TARGET_FILE:multimesh>")
add_dependencies(test_cli multimesh)
mm_add_test(test_odometry LIBS mm_odometry mm_pipeline mm_render mm_synth TBB::tbb)
mm_add_test(test_loops LIBS mm_loops mm_render mm_synth TBB::tbb)
mm_add_test(test_submap_registration LIBS mm_pipeline)
mm_add_test(test_odometry_noise LIBS mm_pipeline)
# The run's page, through the built executable and headless Chromium (skipped without it).
mm_add_test(test_report LIBS mm_report mm_deform nlohmann_json::nlohmann_json)
target_compile_definitions(test_report PRIVATE MM_MULTIMESH_EXE="$<TARGET_FILE:multimesh>")
target_include_directories(test_report PRIVATE ${PROJECT_SOURCE_DIR}/report/src)
add_dependencies(test_report multimesh)
# ROS 1 bags: the test writes its bags with the rosbag C++ API (mm_rosbag), and runs the
# executable for import-bag then odometry.
mm_add_test(test_bag LIBS mm_bag mm_synth mm_data mm_rosbag
            opencv_core opencv_imgcodecs opencv_imgproc)  # JPEG messages
target_compile_definitions(test_bag PRIVATE MM_MULTIMESH_EXE="$<TARGET_FILE:multimesh>")
add_dependencies(test_bag multimesh)
mm_add_test(test_grid LIBS mm_grid mm_synth mm_render mm_data yaml-cpp)
target_compile_definitions(test_grid PRIVATE MM_MULTIMESH_BIN="$<TARGET_FILE:multimesh>")
add_dependencies(test_grid multimesh)
# The installed package, from another project (tests/package): installs this tree into a
# temporary prefix, builds a program against multimesh::pipeline there and runs it. Release tree
# only: a sanitizer tree's libraries need its runtime in the consumer too.
if(NOT MULTIMESH_SANITIZE AND NOT MULTIMESH_TSAN)
  add_test(NAME InstalledPackage.AnotherProjectBuildsAndRunsAgainstIt
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                   -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/installed_package
                   -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/package
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/package/check_installed_package.cmake)
  set_tests_properties(InstalledPackage.AnotherProjectBuildsAndRunsAgainstIt
                       PROPERTIES LABELS package TIMEOUT 600)
endif()
