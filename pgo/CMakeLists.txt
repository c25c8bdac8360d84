# mm_pgo: robust pose-graph optimisation (seed section 3.1 (1) and (2)). Ceres stays inside src/.
add_library(mm_pgo
  src/chordal_residual.cpp
  src/graph_checks.cpp
  src/relaxation_systems.cpp
  src/chordal_init.cpp
  src/ceres_solver.cpp
  src/newton_refine.cpp
  src/gnc.cpp
  src/optimize.cpp
  src/robust_init.cpp
  src/distributed_graph.cpp
  src/distributed_cg.cpp
  src/distributed_descent.cpp
  src/distributed.cpp
  src/trajectory_metrics.cpp
  src/outliers.cpp
)
# CHOLMOD (SuiteSparse, a dependency of Debian's libceres-dev) for the second-order polish.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
target_include_directories(mm_pgo PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include> PRIVATE src ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(mm_pgo
  PUBLIC mm_data Eigen3::Eigen
  PRIVATE Ceres::ceres Boost::headers spdlog::spdlog ${CHOLMOD_LIBRARY})
