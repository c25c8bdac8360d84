// The assimp mesh path (OBJ, and every other extension read_mesh hands to assimp).

#include "fuzz_mesh_checks.h"
#include "multimesh/data/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = mm::fuzz::write_input("mesh.obj", data, size);
  mm::fuzz::expect_result_or_input_error([&] { mm::fuzz::check_mesh(mm::read_mesh(file)); });
  return 0;
}
