#include <spng.h>

#include <cstdlib>
#include <memory>

#include "core/error.h"
#include "image/encode.h"

namespace gridleap {
namespace {

struct CtxDeleter {
  void operator()(spng_ctx* c) const { spng_ctx_free(c); }
};
using Ctx = std::unique_ptr<spng_ctx, CtxDeleter>;

void check(int rc, const char* what) {
  if (rc != 0) throw Error(std::string("png: ") + what + ": " + spng_strerror(rc));
}

}  // namespace

std::vector<uint8_t> encode_png(const ImageRGBA& img, const float background[3]) {
  if (img.width < 1 || img.height < 1) throw Error("png: empty image");
  return encode_png_rgb8(to_rgb8(img, background), img.width, img.height);
}

std::vector<uint8_t> encode_png_rgb8(const std::vector<uint8_t>& rgb, int width, int height) {
  if (width < 1 || height < 1 || rgb.size() != size_t(width) * size_t(height) * 3) throw Error("png: bad image size");
  Ctx ctx(spng_ctx_new(SPNG_CTX_ENCODER));
  if (!ctx) throw Error("png: out of memory");
  check(spng_set_option(ctx.get(), SPNG_ENCODE_TO_BUFFER, 1), "encoder option");
  // Fast deflate and the one "up" filter: 12x less time than zlib's default level with the
  // adaptive filter choice, for about 30 % more bytes on volume renderings (a 1080p frame:
  // 40 ms instead of 495 ms here). Frames are encoded once per pass or batch frame, on cores
  // that raycast too.
  check(spng_set_option(ctx.get(), SPNG_IMG_COMPRESSION_LEVEL, 1), "compression level");
  check(spng_set_option(ctx.get(), SPNG_FILTER_CHOICE, SPNG_FILTER_CHOICE_UP), "filter choice");
  spng_ihdr ihdr{};
  ihdr.width = uint32_t(width);
  ihdr.height = uint32_t(height);
  ihdr.bit_depth = 8;
  ihdr.color_type = SPNG_COLOR_TYPE_TRUECOLOR;
  check(spng_set_ihdr(ctx.get(), &ihdr), "header");
  check(spng_encode_image(ctx.get(), rgb.data(), rgb.size(), SPNG_FMT_PNG, SPNG_ENCODE_FINALIZE),
        "encode");
  size_t len = 0;
  int err = 0;
  void* buf = spng_get_png_buffer(ctx.get(), &len, &err);
  check(err, "buffer");
  if (!buf) throw Error("png: encoder returned no data");
  std::vector<uint8_t> out(static_cast<uint8_t*>(buf), static_cast<uint8_t*>(buf) + len);
  std::free(buf);  // spng hands the buffer over; it was allocated with malloc
  return out;
}

std::vector<uint8_t> decode_png_rgb8(const std::vector<uint8_t>& bytes, int* w, int* h) {
  Ctx ctx(spng_ctx_new(0));
  if (!ctx) throw Error("png: out of memory");
  check(spng_set_png_buffer(ctx.get(), bytes.data(), bytes.size()), "input");
  spng_ihdr ihdr{};
  check(spng_get_ihdr(ctx.get(), &ihdr), "header");
  size_t len = 0;
  check(spng_decoded_image_size(ctx.get(), SPNG_FMT_RGB8, &len), "size");
  std::vector<uint8_t> out(len);
  check(spng_decode_image(ctx.get(), out.data(), out.size(), SPNG_FMT_RGB8, 0), "decode");
  *w = int(ihdr.width);
  *h = int(ihdr.height);
  return out;
}

}  // namespace gridleap
