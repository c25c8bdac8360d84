# Filled in by the tsdf work: one library, mm_tsdf, with its public header under include/multimesh/tsdf/.
add_library(mm_tsdf
  src/tsdf_volume.cpp
)
target_include_directories(mm_tsdf PUBLIC include)
# OpenVDB stays out of the public header (pimpl); meshing/ includes vdb_grids.h and links it too.
target_link_libraries(mm_tsdf
  PUBLIC mm_data
  PRIVATE OpenVDB::openvdb TBB::tbb)
