#include "net/protocol.h"

#include <cstring>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

namespace gridleap::net {

extern const std::pair<std::string_view, std::string_view> kProtoFiles[];
extern const int kProtoFileCount;

namespace {

template <class T>
void put(uint8_t* p, T v) {
  for (size_t i = 0; i < sizeof(T); ++i) p[i] = uint8_t(uint64_t(v) >> (8 * i));
}
template <class T>
T get(const uint8_t* p) {
  uint64_t v = 0;
  for (size_t i = 0; i < sizeof(T); ++i) v |= uint64_t(p[i]) << (8 * i);
  return T(v);
}

}  // namespace

const char* codec_name(Codec c) { return c == Codec::Jpeg ? "jpeg" : "png"; }

std::vector<uint8_t> encode_frame(FrameHeader h, const uint8_t* payload, size_t n) {
  GL_CHECK(n <= UINT32_MAX);
  h.header_size = kFrameHeaderSize;
  h.payload_length = uint32_t(n);
  std::vector<uint8_t> out(kFrameHeaderSize + n);
  uint8_t* p = out.data();
  put<uint32_t>(p + 0, kFrameMagic);
  put<uint16_t>(p + 4, h.version);
  put<uint16_t>(p + 6, h.header_size);
  put<uint32_t>(p + 8, h.seq);
  put<uint32_t>(p + 12, h.input);
  put<uint16_t>(p + 16, h.pass);
  put<uint16_t>(p + 18, h.flags);
  put<uint32_t>(p + 20, h.width);
  put<uint32_t>(p + 24, h.height);
  p[28] = uint8_t(h.codec);
  p[29] = h.quality;
  put<uint16_t>(p + 30, 0);
  put<uint64_t>(p + 32, h.server_time_us);
  put<uint32_t>(p + 40, h.payload_length);
  put<uint32_t>(p + 44, h.render_us);
  if (n) std::memcpy(p + kFrameHeaderSize, payload, n);
  return out;
}

void patch_frame_seq(std::vector<uint8_t>& frame, uint32_t seq) {
  GL_CHECK(frame.size() >= kFrameHeaderSize);
  put<uint32_t>(frame.data() + 8, seq);
}

FrameHeader decode_frame(const uint8_t* p, size_t n, size_t* payload_offset) {
  if (n < kFrameHeaderSize)
    throw FrameError("header", "frame: " + std::to_string(n) + " bytes, shorter than the 48-byte header");
  if (get<uint32_t>(p) != kFrameMagic) throw FrameError("magic", "frame: bad magic");
  FrameHeader h;
  h.version = get<uint16_t>(p + 4);
  if (h.version != kProtocolVersion)
    throw FrameError("version", "frame: unknown protocol version " + std::to_string(h.version));
  h.header_size = get<uint16_t>(p + 6);
  if (h.header_size < kFrameHeaderSize)
    throw FrameError("header_size", "frame: header_size " + std::to_string(h.header_size) + " below 48");
  h.seq = get<uint32_t>(p + 8);
  h.input = get<uint32_t>(p + 12);
  h.pass = get<uint16_t>(p + 16);
  h.flags = get<uint16_t>(p + 18);
  h.width = get<uint32_t>(p + 20);
  h.height = get<uint32_t>(p + 24);
  if (p[28] != uint8_t(Codec::Jpeg) && p[28] != uint8_t(Codec::Png))
    throw FrameError("codec", "frame: unknown codec " + std::to_string(p[28]));
  h.codec = Codec(p[28]);
  h.quality = p[29];
  h.server_time_us = get<uint64_t>(p + 32);
  h.payload_length = get<uint32_t>(p + 40);
  h.render_us = get<uint32_t>(p + 44);
  if (n < h.header_size || n - h.header_size != h.payload_length)
    throw FrameError("payload_length", "frame: payload_length " + std::to_string(h.payload_length) +
                                           " does not match the " + std::to_string(n) + "-byte message");
  if (payload_offset) *payload_offset = h.header_size;
  return h;
}

const std::string_view* proto_file(std::string_view path) {
  for (int i = 0; i < kProtoFileCount; ++i)
    if (kProtoFiles[i].first == path) return &kProtoFiles[i].second;
  return nullptr;
}

std::vector<std::string> proto_files() {
  std::vector<std::string> r;
  for (int i = 0; i < kProtoFileCount; ++i) r.emplace_back(kProtoFiles[i].first);
  return r;
}

struct Schemas::Impl {
  std::map<std::string, nlohmann::json> docs;  // "camera.schema.json" -> parsed
  std::map<std::string, std::unique_ptr<valijson::Schema>> schemas;  // "camera" -> compiled
};

Schemas::Schemas() : impl_(std::make_unique<Impl>()) {
  const std::string prefix = "schemas/", suffix = ".schema.json";
  for (int i = 0; i < kProtoFileCount; ++i) {
    std::string path(kProtoFiles[i].first);
    if (path.rfind(prefix, 0) != 0) continue;
    impl_->docs[path.substr(prefix.size())] = nlohmann::json::parse(kProtoFiles[i].second);
  }
  // $refs name sibling files ("common.schema.json#/definitions/camera").
  auto fetch = [this](const std::string& uri) -> const nlohmann::json* {
    std::string file = uri.substr(0, uri.find('#'));
    auto it = impl_->docs.find(file);
    if (it == impl_->docs.end()) throw Error("proto: schema refers to unknown file '" + uri + "'");
    return new nlohmann::json(it->second);
  };
  auto release = [](const nlohmann::json* d) { delete d; };
  for (auto& [file, doc] : impl_->docs) {
    std::string name = file.substr(0, file.size() - suffix.size());
    auto schema = std::make_unique<valijson::Schema>();
    valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
    valijson::adapters::NlohmannJsonAdapter adapter(doc);
    parser.populateSchema(adapter, *schema, fetch, release);
    impl_->schemas[name] = std::move(schema);
  }
}

Schemas::~Schemas() = default;

bool Schemas::has(const std::string& name) const { return impl_->schemas.count(name) > 0; }

void Schemas::validate(const std::string& name, const nlohmann::json& doc,
                       const std::string& what) const {
  auto it = impl_->schemas.find(name);
  GL_CHECK(it != impl_->schemas.end());
  valijson::Validator validator;
  valijson::ValidationResults results;
  valijson::adapters::NlohmannJsonAdapter target(doc);
  if (validator.validate(*it->second, target, &results)) return;
  // The deepest context is the most specific complaint ("<root>.camera.eye: ...").
  valijson::ValidationResults::Error err, best;
  size_t depth = 0;
  bool first = true;
  while (results.popError(err)) {
    if (first || err.context.size() > depth) {
      best = err;
      depth = err.context.size();
      first = false;
    }
  }
  std::string where;
  for (size_t i = 1; i < best.context.size(); ++i) {
    const std::string& c = best.context[i];
    if (!c.empty() && c.front() == '[')
      where += c;
    else
      where += (where.empty() ? "" : ".") + c;
  }
  std::string desc = best.description;
  throw UsageError(what + ": " + (where.empty() ? "" : where + ": ") + desc);
}

bool constant_time_equal(std::string_view a, std::string_view b) {
  // Compare over the longer length so the time does not tell how many leading bytes matched.
  size_t n = std::max(a.size(), b.size());
  unsigned diff = unsigned(a.size() != b.size());
  for (size_t i = 0; i < n; ++i) {
    unsigned char x = i < a.size() ? a[i] : 0, y = i < b.size() ? b[i] : 0;
    diff |= unsigned(x ^ y);
  }
  return diff == 0;
}

}  // namespace gridleap::net
