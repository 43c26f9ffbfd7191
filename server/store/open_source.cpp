#include "store/brick_source.h"
#include "store/procedural.h"
#include "store/store.h"
#include "store/zarr_source.h"

namespace gridleap {

std::shared_ptr<BrickSource> open_source(const std::string& spec, uint64_t cache_bytes) {
  if (spec.rfind("procedural:", 0) == 0) return open_procedural(spec);
  if (auto z = open_ome_zarr(spec, cache_bytes)) return z;
  return std::make_shared<StoreSource>(spec, cache_bytes);
}

}  // namespace gridleap
