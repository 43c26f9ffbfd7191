#pragma once
// The frame loop every front end drives (render, serve, batch): set a scene, run passes until
// converged, read the picture after each pass. No Vulkan or network types here.
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/tf.h"
#include "store/brick_source.h"

namespace gridleap {

enum class Engine { Vulkan, Reference };
enum class Strategy { Greedy, Global };  // Algorithms 2 and 3 of the design reference
enum class DebugView { None, Classification, Lod };
// How the Vulkan renderer holds its brick pool: a storage texel buffer of 2x2-corner records
// with trilinear interpolation in the shader (fastest on CPU drivers, up to the device's texel
// limit), or the 3D image atlas with hardware filtering (the layout of GPUs). Auto picks the
// buffer on CPU devices where it fits, else the atlas.
enum class PoolLayout { Auto, TexelBuffer, Atlas };
const char* pool_layout_name(PoolLayout l);
// "auto", "buffer", "atlas"; UsageError naming `what` otherwise.
PoolLayout parse_pool_layout(const std::string& s, const std::string& what);

// How samples become a pixel (rendering model section 8).
enum class Mode { Dvr, Mip, Minip, Iso };
const char* mode_name(Mode m);

// A clip plane (model section 9): world points p with normal . p <= offset are kept.
struct ClipPlane {
  glm::dvec3 normal{0, 0, 1};
  double offset = 0;
  bool operator==(const ClipPlane&) const = default;
};
inline constexpr int kMaxClipPlanes = 6;

// A slice (model section 11): the plane through origin spanned by the orthonormal right and up,
// width world units across the image.
struct SlicePlane {
  glm::dvec3 origin{0, 0, 0}, right{1, 0, 0}, up{0, 1, 0};
  double width = 1;
  bool operator==(const SlicePlane&) const = default;
};

// What the modes of sections 8-11 add to a frame; the defaults leave a frame as section 5 draws it.
struct ModeParams {
  Mode mode = Mode::Dvr;
  std::optional<double> iso;  // data units; required by mode iso
  std::vector<ClipPlane> clip;
  std::optional<std::array<double, 6>> crop;  // u0x, u0y, u0z, u1x, u1y, u1z (texture coordinates)
  bool jitter = false;
  std::optional<SlicePlane> slice;  // a slice instead of the camera's rays
  bool operator==(const ModeParams&) const = default;
};

// Per-frame parameters (may change between frames of one renderer).
struct FrameParams {
  int width = 512, height = 512;
  double step = 0.5;         // in finest voxels (model section 5)
  double ert = 0.99;         // early ray termination threshold
  double pixel_error = 1.0;  // LOD error bound in pixels
  bool shading = false;
  bool full_res = false;     // force level 0 everywhere
  int max_passes = 1000;
  Strategy strategy = Strategy::Greedy;
  DebugView debug = DebugView::None;
  // > 1: the frame's first pass is a preview at 1/preview of the width and height, scaled up
  // (nearest) to the frame: a first, coarse picture in a fraction of a full pass, whose ray
  // requests start the paging. The passes after it are full size and start their rays afresh.
  int preview = 0;
  ModeParams modes;
  // The per-pixel layers (depth_layer(), lod_layer(), class_layer()). A stream that only shows
  // the colour leaves them off: a renderer then keeps no float4 per pixel for them.
  bool layers = true;
  // The images of unfinished passes are shown (a stream, a viewer). Off where only the converged
  // frame is used (render, batch): rays that lacked data stop once the pass can take no more of
  // their requests, so unfinished passes cost less and their images are incomplete. Converged
  // frames are the same bytes either way.
  bool progressive = true;
};

// The preview factor of a cold frame (every brick missing) where the caller starts one: the
// render CLI, batch frames on Vulkan, a stream session's first frame.
inline constexpr int kColdPreview = 8;

// Per-renderer resources (fixed for the renderer's lifetime).
struct RendererConfig {
  Engine engine = Engine::Vulkan;
  int brick = 32;                // render brick edge b: 16, 32, 64
  uint64_t pool_mb = 256;        // GPU brick pool
  PoolLayout pool_layout = PoolLayout::Auto;
  uint32_t hash_size = 4096;     // entries of the missing-brick hash table
  int device = -1;               // Vulkan physical device index; -1: best (or GRIDLEAP_DEVICE)
  int threads = 0;               // decode / reference worker threads; 0: all cores
  bool validation = false;       // VK_LAYER_KHRONOS_validation; messages fail the frame
  // How long a frame's first pass waits for the background classification of a new TF (bricks
  // not yet classified count as missing, so the pass is coarser); < 0: until it has finished,
  // which makes first passes independent of timing (tests that compare them).
  int classify_wait_ms = 30;
  // How long a pass waits for the bricks the last pass asked for, at most: it waits as long as
  // the last raycast took, so that loading has at least half the time even where raycasts and
  // loads share the cores (a CPU driver), and a slow source still never stops the passes; a
  // frame's first pass never waits, and the pass after a preview waits for all the preview
  // asked for (up to this bound). < 0: until every one has loaded, which makes the passes of
  // a frame independent of timing (tests that compare them).
  int page_wait_ms = 10000;
  // Loaded bricks with data that may wait to be taken (host memory beside the shared pool);
  // 0: four staging buffers' worth (a staging buffer holds min(budget, 64 MiB): at most
  // 256 MiB). Each pass takes them all, so this is also the most bricks a pass gains: too few
  // make a cold frame of a large source take hundreds of passes.
  size_t page_ready_max = 0;
  // How far below the render thread the pager's loaders run (nice steps, 0..19), where cores
  // raycast too (lavapipe). A single renderer's loads go at the same priority as its raycasts
  // (0): a brick loaded sooner saves raycasts of rays that would wait for it (the 8192^3
  // Mandelbulb at 960x540 converges in 18 passes, not 26-36 at 5); a server's sessions that
  // interact come before another's paging (19).
  int pager_niceness = 0;
  // Its frames are mostly final-only (FrameParams::progressive off: render, batch): the pipeline
  // variants it compiles ahead are theirs. Either way a final-only pass whose variant is still
  // compiling runs the usual one, which saves less work but gives the same frame.
  bool final_only_frames = false;
};

enum class PassControl { Go, Stop, Yield };

// The CPU time this process has used so far, all threads (RUSAGE_SELF), in ms.
double process_cpu_ms();

struct PassStats {
  double raycast_ms = 0, readback_ms = 0, io_ms = 0, decompress_ms = 0, upload_ms = 0,
         classify_ms = 0, bounds_ms = 0, total_ms = 0;  // bounds: the rays' tile ranges (ray_bounds.h)
  // load: the pager's threads' time reading bricks (through the host cache: I/O, decompression
  // and rebricking) since the last pass, summed over its threads, mostly hidden behind
  // raycasting; page_wait: how long the pass waited for bricks before it started.
  double load_ms = 0, page_wait_ms = 0;
  // The process's CPU time over the pass, every thread's (the driver's, the loaders', other
  // sessions'): on a CPU driver, where raycasting and loading share the cores, wall time can be
  // no lower than this over the cores.
  double cpu_ms = 0;
  uint64_t bricks_requested = 0, requests_dropped = 0, bricks_loaded = 0, bricks_evicted = 0;
  uint64_t working_set_bricks = 0, working_set_bytes = 0;
  uint64_t cache_hits = 0, cache_misses = 0;
  uint64_t rays_finished = 0, samples = 0;
  bool cancelled = false;  // stopped part-way by the control hook: its picture is not whole
  bool yielded = false;    // paused part-way by the control hook: the next pass() goes on with it
  nlohmann::json to_json() const;
  void accumulate(const PassStats& o);  // sums times and counts; working set takes the max
};

struct FrameStats {
  bool converged = false;
  int passes = 0;
  std::vector<PassStats> per_pass;
  PassStats total;
  nlohmann::json to_json() const;  // {converged, passes, total: {...}, per_pass: [...]}
};

class FrameRenderer {
 public:
  virtual ~FrameRenderer() = default;
  // Starts a new frame. Keeps what the pool already holds; a TF change starts reclassification.
  // Throws UsageError on bad parameters.
  virtual void begin_frame(const Camera& cam, const TransferFunction& tf, const FrameParams& p) = 0;
  // Runs one pass; the image after it is whole (coarse where data are missing). Returns true
  // when the frame has converged (model section 7). Throws Error on I/O or device failure.
  virtual bool pass(PassStats* stats) = 0;
  virtual const ImageRGBA& image() const = 0;
  // Extra per-pixel layers of the last pass: depth where A first reached 0.5 (inf if never),
  // mean level sampled, classification code (0 none, 1 empty-leapt, 2 saturated, 3 dense).
  virtual const std::vector<float>& depth_layer() const = 0;
  virtual const std::vector<float>& lod_layer() const = 0;
  virtual const std::vector<float>& class_layer() const = 0;
  virtual const BrickSource& source() const = 0;
  // False while the bricks the last pass asked for are still loading and none has arrived: a
  // pass now would show what the last one did. Schedulers of several renderers on one thread
  // pass over such a renderer instead of waiting for it.
  virtual bool refine_ready() const { return true; }
  // Asked between parts of a pass (a renderer that cannot cut its passes never asks). Stop ends
  // the pass there (PassStats::cancelled; the picture is not whole and the next pass starts the
  // frame's rays afresh): a scheduler drops a frame that a newer update made stale. Yield pauses
  // it (PassStats::yielded): the next pass() goes on where it stopped, after taking in what
  // other renderers changed in the shared pool meanwhile, so one thread can serve another
  // session in the middle of a long pass without losing it. begin_frame drops a paused pass.
  virtual void set_control(std::function<PassControl()> hook) { (void)hook; }
  // The last pass's picture as 8-bit RGB over `background` (to_rgb8 of image()), without the
  // float copy where the renderer can read its output directly.
  virtual std::vector<uint8_t> rgb8(const float background[3]) const { return to_rgb8(image(), background); }
  // The device brick pool this renderer samples, for a server's metrics: `id` is the same for
  // renderers that share one pool (null: none), its bytes on the device, and the bytes of its
  // slots that hold a brick. Safe while other threads' renderers use the pool.
  struct PoolUse {
    const void* id = nullptr;
    uint64_t capacity_bytes = 0, resident_bytes = 0;
  };
  virtual PoolUse pool_use() const { return {}; }
};

std::unique_ptr<FrameRenderer> make_renderer(std::shared_ptr<BrickSource> src,
                                             const RendererConfig& cfg);

// Runs passes until converged or p.max_passes; fills stats.
FrameStats render_frame(FrameRenderer& r, const Camera& cam, const TransferFunction& tf,
                        const FrameParams& p);

}  // namespace gridleap
