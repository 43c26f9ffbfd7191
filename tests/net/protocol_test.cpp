// proto/: the frame test vectors (written by proto/vectors/make_vectors.py with Python's struct)
// decoded and re-encoded in C++, and the schemas applied to good and bad messages.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "net/protocol.h"
#include "test_paths.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace gridleap;
using namespace gridleap::net;

namespace {

std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

std::string hex(const uint8_t* p, size_t n) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (size_t i = 0; i < n; ++i) {
    s += d[p[i] >> 4];
    s += d[p[i] & 15];
  }
  return s;
}

fs::path vectors() { return fs::path(gridleap::test::source_dir()) / "proto" / "vectors"; }

}  // namespace

TEST(FrameVectors, DecodeEveryVector) {
  int good = 0, bad = 0;
  for (auto& e : fs::directory_iterator(vectors())) {
    if (e.path().extension() != ".bin") continue;
    SCOPED_TRACE(e.path().filename().string());
    auto bytes = read_bytes(e.path());
    json want = json::parse(std::ifstream(fs::path(e.path()).replace_extension(".json")));
    if (want.contains("error")) {
      try {
        decode_frame(bytes.data(), bytes.size());
        ADD_FAILURE() << "decoded a bad vector";
      } catch (const FrameError& err) {
        EXPECT_EQ(err.field(), want["error"].get<std::string>()) << err.what();
      }
      bad++;
      continue;
    }
    size_t off = 0;
    FrameHeader h = decode_frame(bytes.data(), bytes.size(), &off);
    const json& w = want["header"];
    EXPECT_EQ(h.version, w["version"].get<int>());
    EXPECT_EQ(h.header_size, w["header_size"].get<int>());
    EXPECT_EQ(h.seq, w["seq"].get<uint32_t>());
    EXPECT_EQ(h.input, w["input"].get<uint32_t>());
    EXPECT_EQ(h.pass, w["pass"].get<int>());
    EXPECT_EQ(h.flags, w["flags"].get<int>());
    EXPECT_EQ(bool(h.flags & kFlagConverged), w["converged"].get<bool>());
    EXPECT_EQ(bool(h.flags & kFlagMoving), w["moving"].get<bool>());
    EXPECT_EQ(h.width, w["width"].get<uint32_t>());
    EXPECT_EQ(h.height, w["height"].get<uint32_t>());
    EXPECT_EQ(codec_name(h.codec), w["codec"].get<std::string>());
    EXPECT_EQ(h.quality, w["quality"].get<int>());
    EXPECT_EQ(h.server_time_us, w["server_time_us"].get<uint64_t>());
    EXPECT_EQ(h.payload_length, w["payload_length"].get<uint32_t>());
    EXPECT_EQ(h.render_us, w["render_us"].get<uint32_t>());
    EXPECT_EQ(off, size_t(h.header_size));
    EXPECT_EQ(hex(bytes.data() + off, bytes.size() - off), want["payload_hex"].get<std::string>());
    // Our encoder writes exactly the vector (48-byte headers only).
    if (h.header_size == kFrameHeaderSize) {
      auto again = encode_frame(h, bytes.data() + off, bytes.size() - off);
      EXPECT_EQ(again, bytes);
    }
    good++;
  }
  EXPECT_GE(good, 5);
  EXPECT_GE(bad, 7);
}

TEST(FrameVectors, PatchSeq) {
  FrameHeader h;
  h.seq = 1;
  uint8_t p[3] = {1, 2, 3};
  auto f = encode_frame(h, p, 3);
  patch_frame_seq(f, 0xA1B2C3D4u);
  EXPECT_EQ(decode_frame(f.data(), f.size()).seq, 0xA1B2C3D4u);
  EXPECT_EQ(f[8], 0xD4);  // little-endian
}

TEST(Schemas, AcceptsGoodMessages) {
  Schemas s;
  for (auto& [name, msg] : std::vector<std::pair<std::string, json>>{
           {"hello", {{"type", "hello"}, {"protocol", 1}, {"token", "x"}}},
           {"open", {{"type", "open"}, {"dataset", "mandelbulb"}}},
           {"camera", {{"type", "camera"}, {"id", 3}, {"camera", {{"eye", {0, 0, 2}}, {"fov_y", 40}}}}},
           {"tf", {{"type", "tf"}, {"tf", {{"colors", {{0, 0, 0, 0}, {1, 1, 1, 1}}}, {"opacity", {{0, 0}, {1, 0.5}}}}}}},
           {"tf", {{"type", "tf"}, {"tf", {{"RGBPoints", {0, 0, 0, 0, 1, 1, 1, 1}}}}}},
           {"viewport", {{"type", "viewport"}, {"width", 640}, {"height", 480}, {"dpr", 2}}},
           {"options", {{"type", "options"}, {"shading", true}, {"quality", {{"moving", 50}}}, {"still_format", "jpeg"}}},
           {"ack", {{"type", "ack"}, {"seq", 12}}},
           {"render-request", {{"dataset", "x"}, {"width", 64}, {"format", "exr"}}},
       }) {
    EXPECT_NO_THROW(s.validate(name, msg, name)) << msg.dump();
  }
}

TEST(Schemas, RejectsBadMessagesNamingTheField) {
  Schemas s;
  auto reject = [&](const std::string& name, const json& msg, const std::string& needle) {
    try {
      s.validate(name, msg, name);
      ADD_FAILURE() << "accepted " << msg.dump();
    } catch (const UsageError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  reject("camera", {{"type", "camera"}, {"camera", {{"eye", {0, 0}}}}}, "eye");
  reject("camera", {{"type", "camera"}, {"camera", {{"eye", {0, 0, 1}}, {"fov_y", 200}}}}, "fov_y");
  reject("camera", {{"type", "camera"}, {"camera", {{"eye", {0, 0, 1}}, {"zoom", 2}}}}, "camera");
  reject("open", {{"type", "open"}, {"dataset", "../../etc/passwd"}}, "dataset");
  reject("viewport", {{"type", "viewport"}, {"width", 9000}, {"height", 10}}, "width");
  reject("ack", {{"type", "ack"}}, "seq");
  reject("hello", {{"type", "hello"}, {"protocol", "one"}}, "protocol");
  reject("render-request", {{"dataset", "x"}, {"format", "gif"}}, "format");
  reject("render-request", {{"dataset", "x"}, {"width", 0}}, "width");
}

TEST(Schemas, EveryFileIsEmbedded) {
  int n = 0;
  for (auto& e : fs::directory_iterator(fs::path(gridleap::test::source_dir()) / "proto" / "schemas")) {
    std::string rel = "schemas/" + e.path().filename().string();
    ASSERT_NE(proto_file(rel), nullptr) << rel;
    n++;
  }
  EXPECT_GE(n, 14);
  ASSERT_NE(proto_file("openapi.json"), nullptr);
  json api = json::parse(*proto_file("openapi.json"));
  EXPECT_EQ(api["openapi"].get<std::string>().substr(0, 2), "3.");
}

TEST(Token, ConstantTimeEqual) {
  EXPECT_TRUE(constant_time_equal("secret", "secret"));
  EXPECT_FALSE(constant_time_equal("secret", "secreT"));
  EXPECT_FALSE(constant_time_equal("secret", "secret2"));
  EXPECT_FALSE(constant_time_equal("", "x"));
  EXPECT_TRUE(constant_time_equal("", ""));
}
