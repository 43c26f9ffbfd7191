#include "render/reference_renderer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/thread_pool.h"
#include "core/volume.h"
#include "render/level_choice.h"
#include "render/reference_brick_cache.h"
#include "render/render_params.h"

namespace gridleap {
namespace {

// Debug classification colours per class code, as the paper's Figure 3: green leapt (empty),
// blue saturated, red sampled densely; rays that missed the volume stay transparent.
constexpr float kColours[4][4] = {{0, 0, 0, 0}, {0, 1, 0, 1}, {0, 0, 1, 1}, {1, 0, 0, 1}};

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

using reference::BrickCache;
using reference::BrickPtr;
using reference::kGhost;

// Reconstruction of one level at a time for one worker: remembers the brick it last used.
class Sampler {
 public:
  Sampler(BrickCache& cache, const Dims3& dims) : cache_(cache), b_(cache.brick()),
                                                  e_(cache.edge()) {
    set_level(0, dims);
    while ((1 << shift_) < b_) ++shift_;  // b is a power of two
  }

  // Samples level `level` (of voxel counts `dims`) from now on.
  void set_level(int level, const Dims3& dims) {
    if (level == level_ && cur_) return;
    level_ = level;
    for (int a = 0; a < 3; ++a) nmax_[a] = double(dims[a] - 1);
    cur_.reset();
  }

  // Makes the brick holding voxel floor(clamp(c)) current; returns the clamped c.
  glm::dvec3 bind(const glm::dvec3& c) {
    glm::dvec3 cc;
    int64_t bi[3];
    for (int a = 0; a < 3; ++a) {
      cc[a] = std::clamp(c[a], 0.0, nmax_[a]);
      bi[a] = int64_t(cc[a]) >> shift_;  // cc >= 0: truncation is floor
    }
    if (!cur_ || bi[0] != cur_idx_[0] || bi[1] != cur_idx_[1] || bi[2] != cur_idx_[2]) {
      cur_ = cache_.get(level_, bi[0], bi[1], bi[2]);
      for (int a = 0; a < 3; ++a) {
        cur_idx_[a] = bi[a];
        origin_[a] = bi[a] * b_ - kGhost;
      }
      data_ = cur_->v.data();
    }
    return cc;
  }

  // Trilinear value at voxel coordinates c (clamped to the edge), from the current brick; c must
  // lie within one voxel of the point the brick was bound for.
  double value(const glm::dvec3& c) const {
    int64_t i0[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
      double ca = std::clamp(c[a], 0.0, nmax_[a]);
      double fl = std::floor(ca);
      f[a] = ca - fl;
      i0[a] = int64_t(fl) - origin_[a];
      GL_CHECK(i0[a] >= 0 && i0[a] + 1 < e_);
    }
    auto at = [&](int dx, int dy, int dz) {
      return double(data_[size_t(i0[0] + dx) + size_t(e_) * (size_t(i0[1] + dy) +
                                                            size_t(e_) * size_t(i0[2] + dz))]);
    };
    double c00 = at(0, 0, 0) * (1 - f[0]) + at(1, 0, 0) * f[0];
    double c10 = at(0, 1, 0) * (1 - f[0]) + at(1, 1, 0) * f[0];
    double c01 = at(0, 0, 1) * (1 - f[0]) + at(1, 0, 1) * f[0];
    double c11 = at(0, 1, 1) * (1 - f[0]) + at(1, 1, 1) * f[0];
    double c0 = c00 * (1 - f[1]) + c10 * f[1];
    double c1 = c01 * (1 - f[1]) + c11 * f[1];
    return c0 * (1 - f[2]) + c1 * f[2];
  }

 private:
  BrickCache& cache_;
  int b_, e_, shift_ = 0, level_ = 0;
  double nmax_[3];
  BrickPtr cur_;
  int64_t cur_idx_[3] = {-1, -1, -1};
  int64_t origin_[3] = {0, 0, 0};
  const float* data_ = nullptr;
};

// The TF evaluated exactly (no table): piecewise linear, constant past the ends, as
// TransferFunction::color_at/opacity_at but with a binary search.
template <size_t N>
std::array<double, N - 1> piecewise(const std::vector<std::array<double, N>>& pts, double s) {
  std::array<double, N - 1> out{};
  if (pts.empty()) return out;
  const auto* p = &pts.front();
  if (s <= pts.front()[0]) p = &pts.front();
  else if (s >= pts.back()[0]) p = &pts.back();
  else {
    auto it = std::lower_bound(pts.begin(), pts.end(), s,
                               [](const std::array<double, N>& q, double v) { return q[0] < v; });
    const auto& a = *(it - 1);
    const auto& b = *it;
    double w = (b[0] > a[0]) ? (s - a[0]) / (b[0] - a[0]) : 1.0;
    for (size_t k = 1; k < N; ++k) out[k - 1] = a[k] + w * (b[k] - a[k]);
    return out;
  }
  for (size_t k = 1; k < N; ++k) out[k - 1] = (*p)[k];
  return out;
}

// The lod debug view's colour of a mean level (the Vulkan renderer's): level 0 white, through
// yellow to red at the coarsest level.
void lod_colour(float mean_lod, int levels, float* out) {
  float f = levels > 1 ? mean_lod / float(levels - 1) : 0.0f;
  out[0] = 1.0f;
  out[1] = std::clamp(1.0f - f, 0.0f, 1.0f);
  out[2] = std::clamp(1.0f - 2.0f * f, 0.0f, 1.0f);
  out[3] = 1.0f;
}

void validate_tf(const TransferFunction& tf) {
  if (tf.colors.empty()) throw UsageError("tf.colors: needs at least one point");
  if (tf.opacity.empty()) throw UsageError("tf.opacity: needs at least one point");
  if (tf.range && !((*tf.range)[1] > (*tf.range)[0]))
    throw UsageError("tf.range: hi must be greater than lo");
}

// Model section 9: whether world point p (texture coordinate u) survives the clip planes and crop.
bool kept(const ModeParams& m, const glm::dvec3& p, const glm::dvec3& u) {
  for (const auto& c : m.clip)
    if (glm::dot(c.normal, p) > c.offset) return false;
  if (m.crop) {
    const auto& b = *m.crop;
    for (int a = 0; a < 3; ++a)
      if (u[a] < b[a] || u[a] > b[a + 3]) return false;
  }
  return true;
}

// Where the ray o + t·d enters and leaves the box [-h, h], from t = 0 on; false if it misses.
bool box_span(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& h, double* t0_out,
              double* t1_out) {
  double t0 = -std::numeric_limits<double>::infinity();
  double t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) {
      if (o[a] < -h[a] || o[a] > h[a]) return false;
      continue;
    }
    double ta = (-h[a] - o[a]) / d[a], tb = (h[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  t0 = std::max(t0, 0.0);
  *t0_out = t0;
  *t1_out = t1;
  return t1 > t0;
}

// What one ray has gathered so far.
struct RayAccum {
  double C[3] = {0, 0, 0}, A = 0;
  float depth = std::numeric_limits<float>::infinity();
  bool dense = false, saturated = false;
  // DVR: levels weighted by what each sample adds to A; the other modes: each sample's level.
  double lod_sum = 0;
  uint64_t taken = 0;
  // MIP / MinIP: the extreme s so far; iso: the previous kept sample's value and t.
  double m = 0, v_prev = 0, t_prev = 0;
  bool have_m = false, have_prev = false;
};

// The ray on the level it samples now; changes whenever the level does.
struct RayLevel {
  int level = -1;
  glm::dvec3 n = glm::dvec3(1.0), to_world = glm::dvec3(1.0);
  // c = u·n − 0.5 with u = (o + t·d + h)/(2h), as one affine function of t.
  glm::dvec3 c_at0 = glm::dvec3(0.0), c_per_t = glm::dvec3(0.0);
  double rel = 0;  // the sample spacing over δ
};

// Model section 5's light: a head light (l = h = -direction); gradients shorter than grad_eps
// leave a sample unshaded.
struct Lighting {
  glm::dvec3 l;
  double grad_eps;
};

// The shaded colour of a sample at clamped voxel coordinates cc (model section 5).
std::array<double, 3> shade(const Sampler& sm, const Lighting& li, const RayLevel& rl,
                            std::array<double, 3> rgb, const glm::dvec3& cc) {
  glm::dvec3 g;
  for (int ax = 0; ax < 3; ++ax) {
    glm::dvec3 e(0.0);
    e[ax] = 1.0;
    g[ax] = (sm.value(cc + e) - sm.value(cc - e)) / 2.0;
  }
  double gl = glm::length(g);
  if (gl >= li.grad_eps && gl > 0) {
    // The normal is the world-space gradient's: anisotropic voxels tilt it.
    glm::dvec3 gw = g * rl.to_world;
    glm::dvec3 nn = -gw / glm::length(gw);
    double ndl = std::abs(glm::dot(nn, li.l));  // h = l, so n.h = n.l
    double diffuse = 0.3 + 0.7 * ndl, spec = 0.2 * std::pow(ndl, 20.0);
    for (int ch = 0; ch < 3; ++ch) rgb[ch] = rgb[ch] * diffuse + spec;
  }
  return rgb;
}

// MIP / MinIP: keeps the extreme s.
void take_extreme(RayAccum& acc, Mode mode, double s) {
  if (!acc.have_m || (mode == Mode::Mip ? s > acc.m : s < acc.m)) acc.m = s;
  acc.have_m = acc.dense = true;
}

class ReferenceRenderer final : public FrameRenderer {
 public:
  ReferenceRenderer(std::shared_ptr<BrickSource> src, const RendererConfig& cfg)
      : src_(std::move(src)), pool_(cfg.threads) {
    if (!src_) throw UsageError("reference renderer: no brick source");
    if (cfg.brick != 16 && cfg.brick != 32 && cfg.brick != 64)
      throw UsageError("brick: must be 16, 32 or 64");
    const auto& info = src_->info();
    for (int a = 0; a < 3; ++a)
      if (info.dims[a] < 1) throw Error("source " + info.spec + ": empty volume");
    geo_ = volume_geometry(info.dims, info.spacing);
    cache_ = std::make_unique<BrickCache>(src_, cfg.brick, std::max<uint64_t>(cfg.pool_mb, 1) << 20);
  }

  void begin_frame(const Camera& cam, const TransferFunction& tf, const FrameParams& p) override {
    validate_camera(cam);
    validate_frame_params(p);
    validate_tf(tf);
    cam_ = cam;
    tf_ = tf;
    params_ = p;
    range_ = tf.effective_range(src_->info().value_range);
    levels_ = std::make_unique<LevelChoice>(src_->info(), cam, p);
    done_ = false;
    started_ = true;
  }

  bool pass(PassStats* stats) override {
    GL_CHECK(started_);
    PassStats st;
    if (!done_) render(&st);
    if (stats) *stats = st;
    return true;
  }

  const ImageRGBA& image() const override { return image_; }
  const std::vector<float>& depth_layer() const override { return depth_; }
  const std::vector<float>& lod_layer() const override { return lod_; }
  const std::vector<float>& class_layer() const override { return class_; }
  const BrickSource& source() const override { return *src_; }

 private:
  double normalise(double v) const {
    double lo = range_[0], hi = range_[1];
    // A constant dataset without a TF range maps to s = 0, as the Vulkan renderer does.
    if (!(hi > lo)) return 0.0;
    return std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
  }

  void render(PassStats* st) {
    auto t_start = Clock::now();
    const int W = params_.width, H = params_.height;
    image_ = ImageRGBA(W, H);
    depth_.assign(size_t(W) * H, std::numeric_limits<float>::infinity());
    lod_.assign(size_t(W) * H, 0.0f);
    class_.assign(size_t(W) * H, 0.0f);
    CacheStats cs0 = src_->cache_stats();
    std::atomic<uint64_t> samples{0};
    CameraFrame fr = camera_frame(cam_);
    pool_.parallel_for(size_t(H), [&](size_t row) {
      Sampler sm(*cache_, src_->info().dims);
      uint64_t n = 0;
      for (int px = 0; px < W; ++px)
        n += params_.modes.slice ? trace_slice(sm, px, int(row)) : trace(sm, fr, px, int(row));
      samples += n;
    });
    CacheStats cs1 = src_->cache_stats();
    uint64_t touched = 0, loaded = 0;
    cache_->take_counts(&touched, &loaded);
    st->samples = samples.load();
    st->rays_finished = uint64_t(W) * H;
    st->bricks_loaded = loaded;
    st->working_set_bricks = touched;
    st->working_set_bytes = touched * cache_->brick_bytes();
    st->cache_hits = cs1.hits - cs0.hits;
    st->cache_misses = cs1.misses - cs0.misses;
    st->io_ms = cs1.io_ms - cs0.io_ms;
    st->decompress_ms = cs1.decompress_ms - cs0.decompress_ms;
    st->raycast_ms = st->total_ms = ms_since(t_start);
    done_ = true;
  }

  // One pixel of a slice, model section 11: the TF colour of the value at the pixel's point,
  // opaque; nothing outside the box or where clipped. Returns the number of samples taken.
  uint64_t trace_slice(Sampler& sm, int px, int py) {
    const int W = params_.width, H = params_.height;
    const SlicePlane& sl = *params_.modes.slice;
    double x = (2.0 * (px + 0.5) / W - 1.0) * sl.width / 2.0;
    double y = (1.0 - 2.0 * (py + 0.5) / H) * (sl.width * H / W) / 2.0;
    glm::dvec3 p = sl.origin + x * sl.right + y * sl.up;
    glm::dvec3 u = (p + geo_.half) / (2.0 * geo_.half);
    for (int a = 0; a < 3; ++a)
      if (u[a] < 0 || u[a] > 1) return 0;
    if (!kept(params_.modes, p, u)) return 0;
    // The level the slice's pixel size asks for (one for the whole slice: it is orthographic).
    const SourceInfo& info = src_->info();
    const int L = levels_->level_at(0.0);
    const Dims3& dims = L < int(info.levels.size()) ? info.levels[size_t(L)].dims : info.dims;
    sm.set_level(L, dims);
    glm::dvec3 c = u * glm::dvec3(double(dims[0]), double(dims[1]), double(dims[2])) - 0.5;
    auto rgb = piecewise(tf_.colors, normalise(sm.value(sm.bind(c))));
    size_t idx = size_t(py) * W + px;
    class_[idx] = 3.0f;
    lod_[idx] = float(L);
    float* out = image_.px(px, py);
    for (int ch = 0; ch < 3; ++ch) out[ch] = float(rgb[ch]);
    out[3] = 1.0f;
    return 1;
  }

  // One ray, model sections 4 and 5. Returns the number of samples taken.
  uint64_t trace(Sampler& sm, const CameraFrame& fr, int px, int py) {
    const int W = params_.width, H = params_.height;
    Ray ray = camera_ray(cam_, fr, px, py, W, H);
    double t0 = 0, t1 = 0;
    if (!box_span(ray.origin, ray.dir, geo_.half, &t0, &t1)) return 0;
    const double jit =
        params_.modes.jitter ? pixel_jitter(uint32_t(px) + uint32_t(W) * uint32_t(py)) : 0.5;
    RayAccum acc = march(sm, ray, t0, t1, jit);
    write_pixel(px, py, acc);
    return acc.taken;
  }

  // The samples of the ray over [t0, t1), composited as the mode asks.
  RayAccum march(Sampler& sm, const Ray& ray, double t0, double t1, double jit) {
    const glm::dvec3 o = ray.origin, d = ray.dir;
    const double delta_step = params_.step * geo_.delta;  // Δ
    // "1e-6 of the value range": the dataset's range, whatever window the TF shows.
    const auto& vr = src_->info().value_range;
    const Lighting li{-d, 1e-6 * std::abs(vr[1] - vr[0])};
    const ModeParams& md = params_.modes;
    const bool cut = !md.clip.empty() || md.crop.has_value();
    // The level of detail of each sample and where the samples lie: render/level_choice.h.
    const LevelChoice& lc = *levels_;
    auto t_of = [&](uint64_t q) { return t0 + (double(q) + jit) * delta_step; };
    RayAccum acc;
    RayLevel rl;  // set at the first sample
    for (uint64_t k = 0;;) {
      int L = 0;
      k = lc.next_sample(k, t_of, &L);
      const double t = t_of(k);
      if (!(t < t1)) break;
      const uint64_t stride = uint64_t(1) << lc.stride_log2(L);
      if (L != rl.level) enter_level(sm, ray, L, stride, &rl);
      k += stride;
      glm::dvec3 c = rl.c_at0 + t * rl.c_per_t;
      if (cut && !kept(md, o + t * d, (c + 0.5) / rl.n)) {
        acc.have_prev = false;  // a cut-away sample adds nothing and pairs with nothing
        continue;
      }
      ++acc.taken;
      glm::dvec3 cc = sm.bind(c);
      double v = sm.value(cc);
      double s = normalise(v);
      if (md.mode != Mode::Dvr) acc.lod_sum += L;
      if (md.mode == Mode::Mip || md.mode == Mode::Minip) {
        take_extreme(acc, md.mode, s);
        continue;
      }
      if (md.mode == Mode::Iso ? take_iso(sm, li, rl, v, t, acc)
                               : take_dvr(sm, li, rl, s, cc, t, L, acc))
        break;
    }
    if (acc.have_m) {
      // Model section 8: opacity of the extreme without the step correction.
      acc.A = piecewise(tf_.opacity, acc.m)[0];
      auto rgb = piecewise(tf_.colors, acc.m);
      for (int ch = 0; ch < 3; ++ch) acc.C[ch] = acc.A * rgb[ch];
    }
    return acc;
  }

  // Makes level L (sampled every `stride` steps) the ray's.
  void enter_level(Sampler& sm, const Ray& ray, int L, uint64_t stride, RayLevel* rl) {
    const SourceInfo& info = src_->info();
    const glm::dvec3 o = ray.origin, d = ray.dir, h = geo_.half;
    rl->level = L;
    const Dims3& dims = L < int(info.levels.size()) ? info.levels[size_t(L)].dims : info.dims;
    rl->n = {double(dims[0]), double(dims[1]), double(dims[2])};
    // Voxel units to world units per axis: a voxel of axis a is 2·half_a/n_a wide.
    rl->to_world = rl->n / (2.0 * h);
    rl->c_at0 = (o + h) / (2.0 * h) * rl->n - 0.5;
    rl->c_per_t = d / (2.0 * h) * rl->n;
    rl->rel = params_.step * double(stride);
    sm.set_level(L, dims);
  }

  // Iso: the sample of value v at t against the previous one; true once the surface is hit.
  bool take_iso(Sampler& sm, const Lighting& li, const RayLevel& rl, double v, double t,
                RayAccum& acc) {
    const double iso = *params_.modes.iso;
    bool hit = acc.have_prev && (acc.v_prev - iso) * (v - iso) <= 0 && acc.v_prev != v;
    if (!hit) {
      acc.have_prev = true;
      acc.v_prev = v;
      acc.t_prev = t;
      return false;
    }
    // Model section 8: the crossing between the two samples, shaded on the level of the later.
    double ts = acc.t_prev + (t - acc.t_prev) * (iso - acc.v_prev) / (v - acc.v_prev);
    glm::dvec3 cs = sm.bind(rl.c_at0 + ts * rl.c_per_t);
    auto rgb = shade(sm, li, rl, piecewise(tf_.colors, normalise(iso)), cs);
    for (int ch = 0; ch < 3; ++ch) acc.C[ch] = rgb[ch];
    acc.A = 1;
    acc.depth = float(ts);
    acc.dense = acc.saturated = true;
    return true;
  }

  // DVR: composites the sample of normalised value s at t (clamped voxel coordinates cc, level
  // L); true once the ray is saturated (early ray termination).
  bool take_dvr(const Sampler& sm, const Lighting& li, const RayLevel& rl, double s,
                const glm::dvec3& cc, double t, int L, RayAccum& acc) {
    double a = piecewise(tf_.opacity, s)[0];
    if (a <= 0) return false;
    acc.dense = true;
    double alpha = a >= 1 ? 1.0 : 1.0 - std::pow(1.0 - a, rl.rel);
    auto rgb = piecewise(tf_.colors, s);
    if (params_.shading) rgb = shade(sm, li, rl, rgb, cc);
    double w = (1.0 - acc.A) * alpha;
    acc.lod_sum += w * L;
    for (int ch = 0; ch < 3; ++ch) acc.C[ch] += w * rgb[ch];
    acc.A += w;
    if (acc.A >= 0.5 && std::isinf(acc.depth)) acc.depth = float(t);
    if (acc.A >= params_.ert) {
      acc.saturated = true;
      return true;
    }
    return false;
  }

  // The ray's colour, depth, level and class into the frame's image and layers.
  void write_pixel(int px, int py, const RayAccum& acc) {
    const int W = params_.width;
    const ModeParams& md = params_.modes;
    size_t idx = size_t(py) * W + px;
    depth_[idx] = acc.depth;
    // DVR: the mean level of the samples weighted by what each added to A (the level of what
    // the pixel shows); the other modes: the mean level of the samples taken. As the Vulkan
    // renderer's layer.
    const bool shows = md.mode == Mode::Dvr ? acc.A > 0 : acc.taken > 0;
    const float mean_lod = !shows                 ? 0.0f
                           : md.mode == Mode::Dvr ? float(acc.lod_sum / acc.A)
                                                  : float(acc.lod_sum / double(acc.taken));
    lod_[idx] = mean_lod;
    class_[idx] = acc.taken == 0 ? 0.0f : acc.saturated ? 2.0f : acc.dense ? 3.0f : 1.0f;
    float* out = image_.px(px, py);
    switch (params_.debug) {
      case DebugView::None:
        for (int ch = 0; ch < 3; ++ch) out[ch] = float(acc.C[ch]);
        out[3] = float(acc.A);
        break;
      case DebugView::Classification: {
        std::copy(kColours[int(class_[idx])], kColours[int(class_[idx])] + 4, out);
        break;
      }
      case DebugView::Lod:
        if (shows) lod_colour(mean_lod, levels_->levels(), out);
        break;
    }
  }

  std::shared_ptr<BrickSource> src_;
  ThreadPool pool_;
  VolumeGeometry geo_;
  std::unique_ptr<BrickCache> cache_;
  std::unique_ptr<LevelChoice> levels_;
  Camera cam_;
  TransferFunction tf_;
  FrameParams params_;
  std::array<double, 2> range_{0, 1};
  bool started_ = false, done_ = false;
  ImageRGBA image_;
  std::vector<float> depth_, lod_, class_;
};

}  // namespace

std::unique_ptr<FrameRenderer> make_reference_renderer(std::shared_ptr<BrickSource> src,
                                                       const RendererConfig& cfg) {
  return std::make_unique<ReferenceRenderer>(std::move(src), cfg);
}

}  // namespace gridleap
