// Binary frame messages (proto/frame.md) as the clients' decoders read them: what decodes
// re-encodes to a message that decodes to the same header and payload.
#include <cstring>

#include "fuzz_util.h"
#include "net/protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t n) {
  using namespace gridleap::net;
  try {
    size_t off = 0;
    FrameHeader h = decode_frame(data, n, &off);
    GL_CHECK(off <= n && n - off == h.payload_length);
    auto again = encode_frame(h, data + off, n - off);
    size_t off2 = 0;
    FrameHeader h2 = decode_frame(again.data(), again.size(), &off2);
    GL_CHECK(h2.seq == h.seq && h2.input == h.input && h2.width == h.width && h2.height == h.height &&
             h2.codec == h.codec && h2.payload_length == h.payload_length && h2.flags == h.flags);
    GL_CHECK(std::memcmp(again.data() + off2, data + off, n - off) == 0 || n == off);
  } catch (const FrameError&) {
  }
  return 0;
}
