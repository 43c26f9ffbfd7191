#include <turbojpeg.h>

#include <memory>

#include "core/error.h"
#include "image/encode.h"

namespace gridleap {
namespace {

struct TjDeleter {
  void operator()(void* h) const { tjDestroy(h); }
};
using Tj = std::unique_ptr<void, TjDeleter>;

[[noreturn]] void fail(void* h, const char* what) {
  throw Error(std::string("jpeg: ") + what + ": " + tjGetErrorStr2(h));
}

}  // namespace

std::vector<uint8_t> encode_jpeg(const ImageRGBA& img, const float background[3], int quality) {
  if (quality < 1 || quality > 100) throw UsageError("jpeg quality: must be in 1..100");
  if (img.width < 1 || img.height < 1) throw Error("jpeg: empty image");
  return encode_jpeg_rgb8(to_rgb8(img, background), img.width, img.height, quality);
}

std::vector<uint8_t> encode_jpeg_rgb8(const std::vector<uint8_t>& rgb, int width, int height, int quality) {
  if (quality < 1 || quality > 100) throw UsageError("jpeg quality: must be in 1..100");
  if (width < 1 || height < 1 || rgb.size() != size_t(width) * size_t(height) * 3) throw Error("jpeg: bad image size");
  Tj tj(tjInitCompress());
  if (!tj) throw Error("jpeg: cannot create a compressor");
  unsigned char* buf = nullptr;
  unsigned long len = 0;
  // Full-resolution chroma: volume renderings have thin coloured edges that 4:2:0 smears.
  if (tjCompress2(tj.get(), rgb.data(), width, 0, height, TJPF_RGB, &buf, &len,
                  TJSAMP_444, quality, 0) != 0) {
    if (buf) tjFree(buf);
    fail(tj.get(), "encode");
  }
  std::vector<uint8_t> out(buf, buf + len);
  tjFree(buf);
  return out;
}

std::vector<uint8_t> decode_jpeg_rgb8(const std::vector<uint8_t>& bytes, int* w, int* h) {
  Tj tj(tjInitDecompress());
  if (!tj) throw Error("jpeg: cannot create a decompressor");
  int width = 0, height = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(tj.get(), bytes.data(), bytes.size(), &width, &height, &subsamp,
                          &colorspace) != 0)
    fail(tj.get(), "header");
  std::vector<uint8_t> out(size_t(width) * height * 3);
  if (tjDecompress2(tj.get(), bytes.data(), bytes.size(), out.data(), width, 0, height, TJPF_RGB,
                    0) != 0)
    fail(tj.get(), "decode");
  *w = width;
  *h = height;
  return out;
}

}  // namespace gridleap
