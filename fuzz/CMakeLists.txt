# Harnesses for every reader of outside data (docs/reliability.md). Two builds of the same files:
# - the fuzz tree (-DMULTIMESH_FUZZ=ON, clang: `make fuzz`): libFuzzer binaries fuzz_<harness>
#   with ASan and UBSan, run by scripts/fuzz.sh;
# - the normal tree: replay_<harness>, the same harness with a small main that runs it once on each
#   seed and each kept regression case, as the CTest tests fuzz_replay_<harness>.
set(MM_FUZZ_HARNESSES
  dataset_yaml config_yaml config_set image_list tum_trajectory loop_closures g2o ply obj_assimp
  depth_png color_image)
set(MM_FUZZ_CONFIG_HARNESSES config_yaml config_set)

add_library(mm_fuzz_input STATIC fuzz_input.cpp)
target_include_directories(mm_fuzz_input PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mm_fuzz_input PUBLIC mm_data PRIVATE spdlog::spdlog)

if(MULTIMESH_FUZZ)
  # The config reader alone: the whole pipeline library (OpenVDB, Ceres, Embree) is not needed to
  # fuzz a YAML reader, and its headers need only Eigen and our own headers.
  add_library(mm_fuzz_config STATIC ${PROJECT_SOURCE_DIR}/pipeline/src/config.cpp
                                    ${PROJECT_SOURCE_DIR}/pipeline/src/tracking_model_options.cpp
                                    ${PROJECT_SOURCE_DIR}/odometry/src/options.cpp
                                    ${PROJECT_SOURCE_DIR}/loops/src/options.cpp)
  target_include_directories(mm_fuzz_config PUBLIC
    ${PROJECT_SOURCE_DIR}/pipeline/include ${PROJECT_SOURCE_DIR}/tsdf/include
    ${PROJECT_SOURCE_DIR}/pgo/include ${PROJECT_SOURCE_DIR}/registration/include
    ${PROJECT_SOURCE_DIR}/deform/include ${PROJECT_SOURCE_DIR}/odometry/include
    ${PROJECT_SOURCE_DIR}/loops/include)
  target_link_libraries(mm_fuzz_config PUBLIC mm_data PRIVATE yaml-cpp spdlog::spdlog)
  set(MM_FUZZ_CONFIG_LIBRARY mm_fuzz_config)
else()
  set(MM_FUZZ_CONFIG_LIBRARY mm_pipeline)
endif()

add_custom_target(fuzz)
foreach(harness ${MM_FUZZ_HARNESSES})
  if(MULTIMESH_FUZZ)
    set(target fuzz_${harness})
    add_executable(${target} fuzz_${harness}.cpp)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    add_dependencies(fuzz ${target})
  else()
    set(target replay_${harness})
    add_executable(${target} fuzz_${harness}.cpp replay_main.cpp)
    add_test(NAME fuzz_replay_${harness}
             COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${harness}
                     ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${harness})
  endif()
  target_link_libraries(${target} PRIVATE mm_fuzz_input)
  if(harness IN_LIST MM_FUZZ_CONFIG_HARNESSES)
    target_link_libraries(${target} PRIVATE ${MM_FUZZ_CONFIG_LIBRARY})
  endif()
endforeach()
