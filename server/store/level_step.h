#pragma once
// Each level's reference step (rendering model section 12), for renderers choosing levels:
// delta_L over level 0's delta. 2^L for the levels of section 2 (a store's, a procedural
// field's, and those built beyond a source's own pyramid); for a level a source brings (an
// OME-Zarr dataset) its smallest voxel edge in world units over level 0's, every level being
// placed in level 0's world box.
#include "store/brick_source.h"

namespace gridleap {

// How many of info.levels the source brings itself (1 for sources with section 2 levels).
int own_levels(const SourceInfo& info);
double level_step(const SourceInfo& info, int level);

}  // namespace gridleap
