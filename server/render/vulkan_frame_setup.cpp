// What the Vulkan renderer writes before a pass: frame flags, uniforms, the rays' tile ranges.
// Vulkan structs are zero-filled by `T x{sType}`; the rest of their fields are set by name.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#include "render/level_choice.h"
#include "render/vulkan_renderer_impl.h"

namespace gridleap::vkr {

// The modes of rendering model sections 8-11 as frame flags (a slice is orthographic).
uint32_t VulkanRenderer::mode_flags() const {
  const ModeParams& md = p_.modes;
  uint32_t mode = md.slice                   ? gpu::MODE_SLICE
                  : md.mode == Mode::Mip     ? gpu::MODE_MIP
                  : md.mode == Mode::Minip   ? gpu::MODE_MINIP
                  : md.mode == Mode::Iso     ? gpu::MODE_ISO
                                             : gpu::MODE_DVR;
  uint32_t flags = mode << gpu::FRAME_MODE_SHIFT;
  if (!md.clip.empty() || md.crop) flags |= gpu::FRAME_CUT;
  if (md.jitter && !md.slice) flags |= gpu::FRAME_JITTER;
  if (md.slice) flags |= gpu::FRAME_ORTHO;
  return flags;
}

double VulkanRenderer::view_height() const {
  return p_.modes.slice ? p_.modes.slice->width * p_.height / p_.width : cam_.height;
}

uint32_t VulkanRenderer::frame_flags() const {
  uint32_t flags = mode_flags();
  if (cam_.projection == Projection::Orthographic) flags |= gpu::FRAME_ORTHO;
  // Only emission-absorption has a shading switch (iso always shades, the others never do).
  if (p_.shading && p_.modes.mode == Mode::Dvr && !p_.modes.slice) flags |= gpu::FRAME_SHADING;
  if (p_.full_res) flags |= gpu::FRAME_FULL_RES;
  if (p_.strategy == Strategy::Greedy) flags |= gpu::FRAME_GREEDY;
  if (p_.debug == DebugView::Classification) flags |= gpu::FRAME_DEBUG_CLASS;
  if (p_.debug == DebugView::Lod) flags |= gpu::FRAME_DEBUG_LOD;
  if (!p_.layers) flags |= gpu::FRAME_NO_LAYERS;
  // The last pass max_passes allows may be the one whose image is kept: it completes its rays.
  if (!p_.progressive && frame_pass_ < p_.max_passes) flags |= gpu::FRAME_FINAL_ONLY;
  // A frame's first pass starts every ray afresh: its pipeline reads no ray state (and the
  // buffer needs no clearing), and writes every ray's.
  if (reset_rays_) flags |= gpu::FRAME_FRESH;
  return flags;
}

void VulkanRenderer::write_uniforms(int rw, int rh) {
  gpu::FrameUniforms u{};
  CameraFrame cf = camera_frame(cam_);
  VolumeGeometry geo = volume_geometry(info_.dims, info_.spacing);
  double tan_half = std::tan(cam_.fov_y * M_PI / 360.0);
  u.eye = {float(cam_.eye.x), float(cam_.eye.y), float(cam_.eye.z), 0};
  u.fwd = {float(cf.f.x), float(cf.f.y), float(cf.f.z), float(tan_half)};
  u.right = {float(cf.r.x), float(cf.r.y), float(cf.r.z), float(double(p_.width) / p_.height)};
  u.up = {float(cf.u.x), float(cf.u.y), float(cf.u.z), float(cam_.height)};
  u.half_size = {float(geo.half.x), float(geo.half.y), float(geo.half.z), float(geo.delta)};
  u.params = {float(p_.step), float(p_.ert), 0, 0};
  auto r = cls_.tf().effective_range(info_.value_range);
  double span = r[1] - r[0];
  double vs = span != 0 ? vf_.scale / span : 0.0, vo = span != 0 ? (vf_.offset - r[0]) / span : 0.0;
  double data_span = info_.value_range[1] - info_.value_range[0];
  u.value_map = {float(vs), float(vo), float(1e-6 * std::abs(data_span) / vf_.scale), 0};
  auto inv = pool_->atlas_inv();
  auto per_axis = pool_->atlas_slots();
  u.pool_inv = {inv[0], inv[1], inv[2], 0};
  u.pool_slots = {int32_t(per_axis[0]), int32_t(per_axis[1]), int32_t(per_axis[2]), S_};
  // A preview's rays are those of a frame rw x rh with the same camera; the level of detail
  // stays the frame's, so that its requests are the bricks the full-size passes need.
  u.image = {uint32_t(rw), uint32_t(rh), frame_flags(), 2 * pass_counter_};
  u.misc = {uint32_t(layout_.levels()), uint32_t(b_), cfg_.hash_size, uint32_t(cell_words_.per_axis())};
  u.list = fs_->list_uniform(rw);
  LevelChoice lc(info_, cam_, p_);
  GL_CHECK(lc.levels() == layout_.levels());
  for (int L = 0; L < layout_.levels(); ++L) {
    const LevelLayout& l = layout_.level(L);
    u.levels[L].dims = {int32_t(l.dims[0]), int32_t(l.dims[1]), int32_t(l.dims[2]), lc.stride_log2(L)};
    u.levels[L].grid = {int32_t(l.grid[0]), int32_t(l.grid[1]), int32_t(l.grid[2]), int32_t(l.offset)};
    u.levels[L].lod = {float(lc.from(L)), float(lc.until(L)), 0, 0};
  }
  gpu::ModeFrame mf{};
  mf.fr = u;
  write_mode_uniforms(mf);
  fs_->write_uniforms(mf);
}

void VulkanRenderer::write_mode_uniforms(gpu::ModeFrame& mf) const {
  const ModeParams& md = p_.modes;
  if (md.slice) {
    // The slice as an orthographic view of height width * H / W looking along up x right.
    const SlicePlane& sl = *md.slice;
    glm::dvec3 f = glm::normalize(glm::cross(sl.up, sl.right));
    mf.fr.eye = {float(sl.origin.x), float(sl.origin.y), float(sl.origin.z), 0};
    mf.fr.fwd = {float(f.x), float(f.y), float(f.z), mf.fr.fwd.w};
    mf.fr.right = {float(sl.right.x), float(sl.right.y), float(sl.right.z), mf.fr.right.w};
    mf.fr.up = {float(sl.up.x), float(sl.up.y), float(sl.up.z), float(view_height())};
  }
  mf.md.iso = {float(vf_.scale != 0 ? (md.iso.value_or(0) - vf_.offset) / vf_.scale : 0.0), 0, 0, 0};
  std::array<double, 6> crop = md.crop.value_or(std::array<double, 6>{-1e30, -1e30, -1e30, 1e30, 1e30, 1e30});
  mf.md.crop_lo = {float(crop[0]), float(crop[1]), float(crop[2]), 0};
  mf.md.crop_hi = {float(crop[3]), float(crop[4]), float(crop[5]), 0};
  for (uint32_t i = 0; i < gpu::MAX_CLIP_PLANES; ++i) {
    if (i < md.clip.size()) {
      const auto& c = md.clip[i];
      mf.md.clip[i] = {float(c.normal.x), float(c.normal.y), float(c.normal.z), float(c.offset)};
    } else {
      mf.md.clip[i] = {0, 0, 0, 3e38f};
    }
  }
}

// Before a frame's first pass (and its preview's): from the page table and cell bits the pass
// will read, each tile's range of t where its rays may meet something visible.
void VulkanRenderer::write_tile_ranges(int rw, int rh) {
  RayCamera rc = ray_camera(cam_, rw, rh, double(p_.width) / p_.height);
  TileBounds tb(rc, int(gpu::RAY_TILE));
  VolumeGeometry geo = volume_geometry(info_.dims, info_.spacing);
  const double inf = std::numeric_limits<double>::infinity();
  // A slice's rays are not the camera's.
  if (!ray_bounds_ || p_.modes.slice) {
    tb.add_all(-inf, inf);
  } else {
    VisibleScene sc;
    sc.layout = &layout_;
    sc.pages = pt_.words();
    sc.half = geo.half;
    // The t interval of each level, as the shader's level_at picks them (widened for float
    // rounding: a sample near a boundary may take either level).
    int nl = layout_.levels();
    LevelChoice lc(info_, cam_, p_);
    sc.level_t.assign(size_t(nl), {1.0, 0.0});
    for (int L = 0; L < nl; ++L) {
      double a = lc.from(L), z = lc.until(L);
      if (a < z) sc.level_t[size_t(L)] = {a * (1 - 1e-3), z * (1 + 1e-3)};
    }
    const uint32_t* cw = cells_.as<uint32_t>();
    sc.cells = [&](uint32_t slot, std::vector<uint8_t>& vis) {
      cell_words_.visible(cw + size_t(slot) * cell_words_.words(), p_.modes.mode, vis);
    };
    sc.cells_per_axis = cell_words_.per_axis();
    sc.cell = int(gpu::CELL);
    add_visible(tb, sc);
  }
  // A step to spare either side for the float arithmetic of the shader's sample positions.
  // Mode iso pairs a sample with the one before it, which may lie a coarse step outside the
  // boxes: two steps of the coarsest level sampled to spare.
  double pad = p_.step * geo.delta;
  if (p_.modes.mode == Mode::Iso) pad *= 2.0 * std::ldexp(1.0, p_.full_res ? 0 : layout_.levels() - 1);
  fs_->write_tiles(tb.ranges(pad), tb.tiles_x(), tb.tiles_y());
}

}  // namespace gridleap::vkr
