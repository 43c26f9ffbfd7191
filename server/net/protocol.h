#pragma once
// The stream protocol as proto/ writes it down: the binary frame header (proto/frame.md), the
// limits, and validation of JSON against proto/schemas (compiled into the binary).
#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.h"

namespace gridleap::net {

constexpr uint32_t kFrameMagic = 0x52464C47;  // "GLFR" little-endian
constexpr uint16_t kProtocolVersion = 1;
constexpr uint16_t kFrameHeaderSize = 48;
constexpr size_t kMaxMessageBytes = 64 * 1024;
constexpr int kMaxViewport = 8192;
constexpr int kMaxUnackedFrames = 2;

enum class Codec : uint8_t { Jpeg = 1, Png = 2 };
enum FrameFlag : uint16_t { kFlagConverged = 1, kFlagMoving = 2 };

struct FrameHeader {
  uint16_t version = kProtocolVersion;
  uint16_t header_size = kFrameHeaderSize;
  uint32_t seq = 0;
  uint32_t input = 0;
  uint16_t pass = 0;
  uint16_t flags = 0;
  uint32_t width = 0, height = 0;
  Codec codec = Codec::Png;
  uint8_t quality = 0;
  uint64_t server_time_us = 0;
  uint32_t payload_length = 0;
  uint32_t render_us = 0;
};

// A frame message that breaks proto/frame.md; field() names what is wrong ("magic", ...).
class FrameError : public Error {
 public:
  FrameError(std::string field, const std::string& msg) : Error(msg), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// Header then payload; h.payload_length is set from n.
std::vector<uint8_t> encode_frame(FrameHeader h, const uint8_t* payload, size_t n);
// Throws FrameError. *payload_offset receives where the payload starts.
FrameHeader decode_frame(const uint8_t* data, size_t n, size_t* payload_offset = nullptr);
// Overwrites the seq field of an encoded frame (the sender numbers frames when it sends them).
void patch_frame_seq(std::vector<uint8_t>& frame, uint32_t seq);
const char* codec_name(Codec c);

// A file of proto/ by its path below proto/ ("schemas/camera.schema.json", "openapi.json");
// nullptr if there is none.
const std::string_view* proto_file(std::string_view path);
std::vector<std::string> proto_files();

// Every schema of proto/schemas, parsed once; validate() is thread-safe.
class Schemas {
 public:
  Schemas();
  ~Schemas();
  Schemas(const Schemas&) = delete;
  Schemas& operator=(const Schemas&) = delete;
  // name: "camera" for schemas/camera.schema.json. Throws UsageError "<what>: <where>: <why>".
  void validate(const std::string& name, const nlohmann::json& doc, const std::string& what) const;
  bool has(const std::string& name) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Same result as a == b, in time that depends only on the lengths (token checks).
bool constant_time_equal(std::string_view a, std::string_view b);

}  // namespace gridleap::net
