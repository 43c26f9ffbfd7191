#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <half.h>

#include <algorithm>
#include <cstring>
#include <exception>

#include "core/error.h"
#include "image/encode.h"

namespace gridleap {
namespace {

// OpenEXR streams over memory, so encoded frames never touch a file.
class MemOStream final : public Imf::OStream {
 public:
  MemOStream() : Imf::OStream("memory") {}
  void write(const char c[], int n) override {
    if (pos_ + n > buf_.size()) buf_.resize(pos_ + n);
    std::memcpy(buf_.data() + pos_, c, size_t(n));
    pos_ += uint64_t(n);
  }
  uint64_t tellp() override { return pos_; }
  void seekp(uint64_t pos) override { pos_ = pos; }
  std::vector<uint8_t> take() { return std::move(buf_); }

 private:
  std::vector<uint8_t> buf_;
  uint64_t pos_ = 0;
};

class MemIStream final : public Imf::IStream {
 public:
  explicit MemIStream(const std::vector<uint8_t>& b) : Imf::IStream("memory"), b_(b) {}
  bool read(char c[], int n) override {
    if (n < 0 || pos_ + uint64_t(n) > b_.size()) throw Iex::InputExc("unexpected end of file");
    std::memcpy(c, b_.data() + pos_, size_t(n));
    pos_ += uint64_t(n);
    return pos_ < b_.size();
  }
  uint64_t tellg() override { return pos_; }
  void seekg(uint64_t pos) override { pos_ = pos; }

 private:
  const std::vector<uint8_t>& b_;
  uint64_t pos_ = 0;
};

const char* kRgba[4] = {"R", "G", "B", "A"};

}  // namespace

std::vector<uint8_t> encode_exr(const ImageRGBA& img, const ExrExtras& extras) {
  const int W = img.width, H = img.height;
  if (W < 1 || H < 1) throw Error("exr: empty image");
  const size_t npx = size_t(W) * H;
  for (const auto& [name, layer] : extras.layers) {
    if (layer.size() != npx)
      throw Error("exr: layer '" + name + "' has " + std::to_string(layer.size()) +
                  " values, expected " + std::to_string(npx));
    if (name.empty() || std::find(std::begin(kRgba), std::end(kRgba), name) != std::end(kRgba))
      throw Error("exr: layer name '" + name + "' is reserved");
  }
  try {
    Imf::Header header(W, H);
    for (const char* c : kRgba) header.channels().insert(c, Imf::Channel(Imf::HALF));
    for (const auto& kv : extras.layers) header.channels().insert(kv.first, Imf::Channel(Imf::FLOAT));
    for (const auto& [k, v] : extras.attributes) header.insert(k, Imf::StringAttribute(v));
    std::vector<half> halves(npx * 4);
    for (size_t i = 0; i < npx * 4; ++i) halves[i] = half(img.rgba[i]);
    Imf::FrameBuffer fb;
    const size_t hs = sizeof(half);
    for (int c = 0; c < 4; ++c)
      fb.insert(kRgba[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halves.data() + c), 4 * hs,
                                     4 * hs * W));
    for (const auto& [name, layer] : extras.layers)
      fb.insert(name, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(layer.data())),
                                 sizeof(float), sizeof(float) * W));
    MemOStream os;
    {
      Imf::OutputFile file(os, header);
      file.setFrameBuffer(fb);
      file.writePixels(H);
    }
    return os.take();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(std::string("exr: ") + e.what());
  }
}

ImageRGBA decode_exr_rgba(const std::vector<uint8_t>& bytes) {
  try {
    MemIStream is(bytes);
    Imf::InputFile file(is);
    Imath::Box2i dw = file.header().dataWindow();
    const int W = dw.max.x - dw.min.x + 1, H = dw.max.y - dw.min.y + 1;
    if (W < 1 || H < 1) throw Error("exr: empty data window");
    ImageRGBA img(W, H);
    Imf::FrameBuffer fb;
    const size_t xs = 4 * sizeof(float), ys = xs * size_t(W);
    // Slices address pixel (x, y) of the data window as base + x*xs + y*ys.
    char* base = reinterpret_cast<char*>(img.rgba.data()) - ptrdiff_t(dw.min.x) * ptrdiff_t(xs) -
                 ptrdiff_t(dw.min.y) * ptrdiff_t(ys);
    for (int c = 0; c < 4; ++c)
      fb.insert(kRgba[c], Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xs, ys, 1, 1,
                                     c == 3 ? 1.0 : 0.0));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return img;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(std::string("exr: ") + e.what());
  }
}

ExrExtras decode_exr_extras(const std::vector<uint8_t>& bytes) {
  try {
    MemIStream is(bytes);
    Imf::InputFile file(is);
    const Imf::Header& hd = file.header();
    Imath::Box2i dw = hd.dataWindow();
    const int W = dw.max.x - dw.min.x + 1, H = dw.max.y - dw.min.y + 1;
    ExrExtras ex;
    for (auto it = hd.begin(); it != hd.end(); ++it)
      if (const auto* sa = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
        ex.attributes[it.name()] = sa->value();
    Imf::FrameBuffer fb;
    const size_t xs = sizeof(float), ys = xs * size_t(W);
    for (auto it = hd.channels().begin(); it != hd.channels().end(); ++it) {
      std::string name = it.name();
      if (std::find(std::begin(kRgba), std::end(kRgba), name) != std::end(kRgba)) continue;
      auto& layer = ex.layers[name];
      layer.assign(size_t(W) * H, 0.0f);
      char* base = reinterpret_cast<char*>(layer.data()) - ptrdiff_t(dw.min.x) * ptrdiff_t(xs) -
                   ptrdiff_t(dw.min.y) * ptrdiff_t(ys);
      fb.insert(name, Imf::Slice(Imf::FLOAT, base, xs, ys));
    }
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return ex;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(std::string("exr: ") + e.what());
  }
}

}  // namespace gridleap
