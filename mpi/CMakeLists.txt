# mm_mpi: the ranks of an mpirun as an mm::Exchange (Debian's Open MPI). MPI stays inside src/.
add_library(mm_mpi src/mpi_exchange.cpp)
target_include_directories(mm_mpi PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(mm_mpi PUBLIC mm_data PRIVATE MPI::MPI_CXX)
