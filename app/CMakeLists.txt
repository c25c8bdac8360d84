# The multimesh command line: one file per command (cmd_<name>.cpp), registered in main.cpp.
add_executable(multimesh
  main.cpp
  cmd_run.cpp
  cmd_synth.cpp
  cmd_split.cpp
  cmd_render.cpp
  cmd_pgo.cpp
  cmd_eval_traj.cpp
  cmd_map.cpp
  config_args.cpp
  dataset_args.cpp
  cmd_odometry.cpp
  cmd_loops.cpp
  cmd_import_bag.cpp
  cmd_report.cpp
  cmd_grid.cpp
)
target_link_libraries(multimesh PRIVATE mm_synth mm_render)
target_link_libraries(multimesh PRIVATE mm_pgo mm_mpi)
target_link_libraries(multimesh PRIVATE mm_tsdf mm_meshing)
target_link_libraries(multimesh PRIVATE mm_data CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
target_link_libraries(multimesh PRIVATE mm_pipeline TBB::tbb)
target_link_libraries(multimesh PRIVATE mm_odometry)
target_link_libraries(multimesh PRIVATE mm_loops)
target_link_libraries(multimesh PRIVATE mm_bag)
target_link_libraries(multimesh PRIVATE mm_report)
target_link_libraries(multimesh PRIVATE mm_grid)
# One unity file: every command includes CLI11, JSON and spdlog, whose inline code one file per
# command compiled eleven times (about 60 % of the program's build time).
set_target_properties(multimesh PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)

# multimesh --version names the commit: version.h is regenerated at every build (version.cmake).
add_custom_target(multimesh_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/generated/version.h -DVERSION=${PROJECT_VERSION}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/version.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/generated/version.h
  COMMENT "multimesh version and commit")
add_dependencies(multimesh multimesh_version)
target_include_directories(multimesh PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
