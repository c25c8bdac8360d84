// OSMesa loaded at run time (osmesa_api.h).

#include "osmesa_api.h"

#include <dlfcn.h>

#include <stdexcept>
#include <string>

namespace mm::render::detail {
namespace {

OsMesaApi load_osmesa() {
  // Debian 12's libosmesa6 has soname libOSMesa.so.8; the unversioned name is the dev package's.
  void* library = nullptr;
  std::string why;
  for (const char* name : {"libOSMesa.so.8", "libOSMesa.so"}) {
    library = dlopen(name, RTLD_NOW | RTLD_LOCAL);
    if (library) break;
    const char* error = dlerror();
    why += std::string(why.empty() ? "" : "; ") + (error ? error : name);
  }
  if (!library) {
    throw std::runtime_error("OSMesa: cannot load libOSMesa.so.8 (package libosmesa6): " + why);
  }
  OsMesaApi api;
  const char* missing = nullptr;
#define MM_OSMESA_LOAD(name)                                              \
  api.name = reinterpret_cast<decltype(api.name)>(dlsym(library, #name)); \
  if (!api.name && !missing) missing = #name;
  MM_OSMESA_FUNCTIONS(MM_OSMESA_LOAD)
#undef MM_OSMESA_LOAD
  if (missing) {
    dlclose(library);
    throw std::runtime_error(std::string("OSMesa: libOSMesa.so.8 has no function ") + missing);
  }
  // The library stays loaded for the life of the process: contexts may be made at any time.
  return api;
}

}  // namespace

const OsMesaApi& osmesa_api() {
  static const OsMesaApi api = load_osmesa();
  return api;
}

}  // namespace mm::render::detail
