// Encoders against the model's section 6 computed here: compositing over the background and
// 8-bit rounding by hand, EXR header structure parsed byte by byte from the file layout.
#include "image/encode.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "core/error.h"

using namespace gridleap;
namespace fs = std::filesystem;

namespace {

// A premultiplied test picture: smooth colour ramps, alpha from 0 to 1, a few values out of
// [0, 1] that the 8-bit encoders must clamp.
ImageRGBA picture(int w, int h) {
  ImageRGBA img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float* p = img.px(x, y);
      float a = float(x) / float(w - 1);
      p[0] = a * float(y) / float(h - 1);
      p[1] = a * 0.5f * (1.0f + std::sin(0.2f * float(x + y)));
      p[2] = a * 0.3f;
      p[3] = a;
    }
  img.px(0, 0)[0] = 1.7f;   // clamps to 255
  img.px(1, 0)[1] = -0.4f;  // clamps to 0
  return img;
}

// Model section 6 in the pixels' own (float) precision, so exact ties round as the encoder's.
uint8_t expect8(float c, float a, float bg) {
  float x = c + (1.0f - a) * bg;
  x = std::min(1.0f, std::max(0.0f, x));
  return uint8_t(std::floor(255.0f * x + 0.5f));
}

std::vector<uint8_t> slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}

fs::path temp_dir(const char* tag) {
  fs::path d = fs::temp_directory_path() /
               ("gridleap_image_" + std::string(tag) + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// The EXR header, read straight from the bytes (OpenEXR file layout): attribute name, type,
// size, value, until an empty name.
struct ExrHeader {
  std::map<std::string, std::string> types;
  std::map<std::string, std::string> strings;
  std::map<std::string, int> channels;  // name -> pixel type (0 uint, 1 half, 2 float)
};

ExrHeader parse_exr_header(const std::vector<uint8_t>& b) {
  ExrHeader h;
  EXPECT_GE(b.size(), 8u);
  EXPECT_EQ(b[0], 0x76);
  EXPECT_EQ(b[1], 0x2f);
  EXPECT_EQ(b[2], 0x31);
  EXPECT_EQ(b[3], 0x01);
  size_t p = 8;
  auto cstr = [&] {
    std::string s(reinterpret_cast<const char*>(&b[p]));
    p += s.size() + 1;
    return s;
  };
  auto i32 = [&](size_t at) {
    int32_t v;
    std::memcpy(&v, &b[at], 4);
    return v;
  };
  while (p < b.size() && b[p] != 0) {
    std::string name = cstr(), type = cstr();
    int32_t size = i32(p);
    p += 4;
    h.types[name] = type;
    if (type == "string") h.strings[name] = std::string(reinterpret_cast<const char*>(&b[p]), size);
    if (type == "chlist") {
      size_t q = p;
      while (b[q] != 0) {
        std::string ch(reinterpret_cast<const char*>(&b[q]));
        q += ch.size() + 1;
        h.channels[ch] = i32(q);
        q += 16;
      }
    }
    p += size_t(size);
  }
  return h;
}

}  // namespace

TEST(Encode, PngRoundTripsExactlyOverTheBackground) {
  ImageRGBA img = picture(37, 23);
  const float bg[3] = {0.2f, 0.5f, 1.0f};
  auto bytes = encode_png(img, bg);
  ASSERT_GT(bytes.size(), 8u);
  EXPECT_EQ(bytes[1], 'P');
  int w = 0, h = 0;
  auto rgb = decode_png_rgb8(bytes, &w, &h);
  ASSERT_EQ(w, 37);
  ASSERT_EQ(h, 23);
  ASSERT_EQ(rgb.size(), size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const float* p = img.px(x, y);
        ASSERT_EQ(rgb[(size_t(y) * w + x) * 3 + c], expect8(p[c], p[3], bg[c]))
            << x << "," << y << "," << c;
      }
  EXPECT_EQ(rgb[0], 255);  // 1.7 clamped
}

TEST(Encode, JpegIsCloseToTheCompositedImage) {
  ImageRGBA img = picture(64, 48);
  const float bg[3] = {0, 0, 0};
  auto bytes = encode_jpeg(img, bg, 95);
  EXPECT_EQ(bytes[0], 0xFF);
  EXPECT_EQ(bytes[1], 0xD8);
  int w = 0, h = 0;
  auto rgb = decode_jpeg_rgb8(bytes, &w, &h);
  ASSERT_EQ(w, 64);
  ASSERT_EQ(h, 48);
  double err = 0;
  int worst = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const float* p = img.px(x, y);
        int d = std::abs(int(rgb[(size_t(y) * w + x) * 3 + c]) - int(expect8(p[c], p[3], bg[c])));
        err += d;
        worst = std::max(worst, d);
      }
  EXPECT_LT(err / (w * h * 3), 2.0);
  EXPECT_LT(worst, 40);
  auto low = encode_jpeg(img, bg, 20);
  EXPECT_LT(low.size(), bytes.size());
  EXPECT_THROW(encode_jpeg(img, bg, 0), UsageError);
  EXPECT_THROW(encode_jpeg(img, bg, 101), UsageError);
}

TEST(Encode, ExrIsHalfRgbaPremultipliedWithLayersAndAttributes) {
  ImageRGBA img = picture(19, 11);
  img.px(3, 4)[2] = 1000.5f;  // beyond [0, 1]: kept (no clamp, no background)
  ExrExtras ex;
  std::vector<float> depth(19 * 11), cls(19 * 11);
  for (size_t i = 0; i < depth.size(); ++i) {
    depth[i] = 0.123456789f * float(i);
    cls[i] = float(i % 4);
  }
  depth[5] = std::numeric_limits<float>::infinity();
  ex.layers["depth"] = depth;
  ex.layers["classification"] = cls;
  ex.attributes["gridleap.camera"] = R"({"eye":[0,0,2]})";
  ex.attributes["gridleap.source"] = "procedural:mandelbulb?size=64";
  auto bytes = encode_exr(img, ex);

  ExrHeader h = parse_exr_header(bytes);
  EXPECT_EQ(h.channels["R"], 1);
  EXPECT_EQ(h.channels["G"], 1);
  EXPECT_EQ(h.channels["B"], 1);
  EXPECT_EQ(h.channels["A"], 1);
  EXPECT_EQ(h.channels["depth"], 2);
  EXPECT_EQ(h.channels["classification"], 2);
  EXPECT_EQ(h.channels.size(), 6u);
  EXPECT_EQ(h.types["dataWindow"], "box2i");
  EXPECT_EQ(h.strings["gridleap.camera"], R"({"eye":[0,0,2]})");
  EXPECT_EQ(h.strings["gridleap.source"], "procedural:mandelbulb?size=64");

  // Values, through the OpenEXR library.
  ImageRGBA back = decode_exr_rgba(bytes);
  ASSERT_EQ(back.width, 19);
  ASSERT_EQ(back.height, 11);
  for (size_t i = 0; i < img.rgba.size(); ++i) {
    float v = img.rgba[i];
    // Half precision: 11 significant bits.
    float tol = std::max(std::abs(v) * (1.0f / 1024.0f), 1e-7f);
    ASSERT_NEAR(back.rgba[i], v, tol) << i;
  }
  EXPECT_NEAR(back.px(3, 4)[2], 1000.5f, 0.5f);
  ExrExtras got = decode_exr_extras(bytes);
  ASSERT_EQ(got.layers.size(), 2u);
  EXPECT_EQ(got.layers["depth"], depth);  // float layers are exact
  EXPECT_EQ(got.layers["classification"], cls);
  EXPECT_EQ(got.attributes["gridleap.source"], "procedural:mandelbulb?size=64");

  ExrExtras bad;
  bad.layers["depth"] = std::vector<float>(3);
  EXPECT_THROW(encode_exr(img, bad), Error);
  EXPECT_THROW(decode_exr_rgba(std::vector<uint8_t>(bytes.begin(), bytes.begin() + 40)), Error);
}

TEST(Encode, FormatFromNameOrPath) {
  EXPECT_EQ(parse_image_format("png"), ImageFormat::Png);
  EXPECT_EQ(parse_image_format("out/frame.PNG"), ImageFormat::Png);
  EXPECT_EQ(parse_image_format("a.jpg"), ImageFormat::Jpeg);
  EXPECT_EQ(parse_image_format("jpeg"), ImageFormat::Jpeg);
  EXPECT_EQ(parse_image_format("/x/y.z/frame.exr"), ImageFormat::Exr);
  EXPECT_THROW(parse_image_format("frame.tiff"), UsageError);
  EXPECT_THROW(parse_image_format("dir.png/frame"), UsageError);
  const float bg[3] = {0, 0, 0};
  ImageRGBA img = picture(8, 8);
  EXPECT_EQ(encode_image(img, ImageFormat::Png, bg), encode_png(img, bg));
}

TEST(Encode, WriteFileAtomicReplacesAndCleansUp) {
  fs::path d = temp_dir("atomic");
  fs::path f = d / "frame.png";
  write_file_atomic(f.string(), {1, 2, 3});
  EXPECT_EQ(slurp(f), (std::vector<uint8_t>{1, 2, 3}));
  write_file_atomic(f.string(), {9, 8});
  EXPECT_EQ(slurp(f), (std::vector<uint8_t>{9, 8}));
  int files = 0;
  for (auto& e : fs::directory_iterator(d)) ++files, (void)e;
  EXPECT_EQ(files, 1);  // no temporary left behind

  // A missing folder: a one-line error naming the path.
  try {
    write_file_atomic((d / "nope" / "x.png").string(), {1});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nope/x.png"), std::string::npos) << e.what();
  }
  // The target is a folder: rename fails, the temporary is removed.
  fs::create_directories(d / "sub");
  EXPECT_THROW(write_file_atomic((d / "sub").string(), {1}), Error);
  files = 0;
  for (auto& e : fs::directory_iterator(d)) ++files, (void)e;
  EXPECT_EQ(files, 2);
  fs::remove_all(d);
}
