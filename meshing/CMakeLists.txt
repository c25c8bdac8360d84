# Filled in by the meshing work: one library, mm_meshing, with its public header under include/multimesh/meshing/.
add_library(mm_meshing
  src/surface_distance.cpp
)
target_include_directories(mm_meshing PUBLIC include)
target_link_libraries(mm_meshing
  PUBLIC mm_data
  PRIVATE TBB::tbb nanoflann::nanoflann)
