#include "store/zarr_codecs.h"

#include <blosc.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>

#include "core/error.h"

namespace gridleap::zarr {

namespace {

const uint32_t* crc32c_table() {
  static const auto table = [] {
    static uint32_t t[256];
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0x82F63B78u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

size_t elements(const std::vector<int64_t>& shape) {
  size_t n = 1;
  for (auto s : shape) n *= size_t(s);
  return n;
}

void byteswap(std::vector<uint8_t>& v, size_t width) {
  if (width == 1) return;
  for (size_t i = 0; i + width <= v.size(); i += width) std::reverse(v.begin() + i, v.begin() + i + width);
}

std::vector<uint8_t> zstd_decode(const std::vector<uint8_t>& in, const std::string& where) {
  std::vector<uint8_t> out;
  unsigned long long known = ZSTD_getFrameContentSize(in.data(), in.size());
  if (known == ZSTD_CONTENTSIZE_ERROR) throw Error(where + ": zstd: not a zstd frame");
  if (known != ZSTD_CONTENTSIZE_UNKNOWN) {
    out.resize(size_t(known));
    size_t r = ZSTD_decompress(out.data(), out.size(), in.data(), in.size());
    if (ZSTD_isError(r) || r != out.size()) throw Error(where + ": zstd: " + (ZSTD_isError(r) ? ZSTD_getErrorName(r) : "short frame"));
    return out;
  }
  ZSTD_DStream* ds = ZSTD_createDStream();
  ZSTD_inBuffer ib{in.data(), in.size(), 0};
  size_t r = 1;
  out.resize(std::max<size_t>(in.size() * 4, 1 << 16));
  size_t pos = 0;
  while (true) {
    ZSTD_outBuffer ob{out.data() + pos, out.size() - pos, 0};
    r = ZSTD_decompressStream(ds, &ob, &ib);
    pos += ob.pos;
    if (ZSTD_isError(r)) break;
    if (r == 0 && ib.pos == ib.size) break;
    if (ib.pos == ib.size && ob.pos < ob.size) break;  // truncated: needs input that is not there
    if (pos == out.size()) out.resize(out.size() * 2);
  }
  ZSTD_freeDStream(ds);
  if (ZSTD_isError(r)) throw Error(where + ": zstd: " + ZSTD_getErrorName(r));
  if (r != 0) throw Error(where + ": zstd: truncated frame");
  out.resize(pos);
  return out;
}

// gzip and zlib streams alike (zlib detects the header).
std::vector<uint8_t> inflate_all(const std::vector<uint8_t>& in, const std::string& name, const std::string& where) {
  z_stream zs{};
  if (inflateInit2(&zs, 32 + MAX_WBITS) != Z_OK) throw Error(where + ": " + name + ": cannot initialise zlib");
  std::vector<uint8_t> out(std::max<size_t>(in.size() * 4, 1 << 16));
  zs.next_in = const_cast<Bytef*>(in.data());
  zs.avail_in = uInt(in.size());
  int r;
  do {
    if (zs.total_out == out.size()) out.resize(out.size() * 2);
    zs.next_out = out.data() + zs.total_out;
    zs.avail_out = uInt(out.size() - zs.total_out);
    r = inflate(&zs, Z_NO_FLUSH);
  } while (r == Z_OK || (r == Z_BUF_ERROR && zs.avail_out == 0));
  size_t n = zs.total_out;
  inflateEnd(&zs);
  if (r != Z_STREAM_END)
    throw Error(where + ": " + name + ": " + (r == Z_BUF_ERROR ? "truncated stream" : "corrupt stream"));
  out.resize(n);
  return out;
}

std::vector<uint8_t> deflate_all(const std::vector<uint8_t>& in, bool gzip) {
  z_stream zs{};
  GL_CHECK(deflateInit2(&zs, 6, Z_DEFLATED, gzip ? 16 + MAX_WBITS : MAX_WBITS, 8, Z_DEFAULT_STRATEGY) == Z_OK);
  std::vector<uint8_t> out(deflateBound(&zs, uLong(in.size())) + 32);
  zs.next_in = const_cast<Bytef*>(in.data());
  zs.avail_in = uInt(in.size());
  zs.next_out = out.data();
  zs.avail_out = uInt(out.size());
  GL_CHECK(deflate(&zs, Z_FINISH) == Z_STREAM_END);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

std::vector<uint8_t> decode_bytes_bytes(const std::vector<Codec>& codecs, std::vector<uint8_t> data,
                                        const std::string& where) {
  for (auto it = codecs.rbegin(); it != codecs.rend(); ++it) {
    const std::string& n = it->name;
    if (n == "blosc") {
      size_t nbytes = 0;
      if (blosc_cbuffer_validate(data.data(), data.size(), &nbytes) != 0)
        throw Error(where + ": blosc: corrupt or truncated buffer");
      std::vector<uint8_t> out(nbytes);
      int r = nbytes ? blosc_decompress_ctx(data.data(), out.data(), out.size(), 1) : 0;
      if (r < 0 || size_t(r) != nbytes) throw Error(where + ": blosc: does not decode");
      data = std::move(out);
    } else if (n == "zstd") {
      data = zstd_decode(data, where);
    } else if (n == "gzip" || n == "zlib") {
      data = inflate_all(data, n, where);
    } else if (n == "crc32c") {
      if (data.size() < 4) throw Error(where + ": crc32c: truncated (no checksum)");
      uint32_t want;
      std::memcpy(&want, data.data() + data.size() - 4, 4);
      data.resize(data.size() - 4);
      if (crc32c(data.data(), data.size()) != want) throw Error(where + ": crc32c checksum mismatch");
    } else {
      GL_CHECK(false);  // the metadata parser admits only the codecs above
    }
  }
  return data;
}

std::vector<uint8_t> encode_bytes_bytes(const std::vector<Codec>& codecs, std::vector<uint8_t> data, size_t typesize) {
  for (auto& c : codecs) {
    if (c.name == "blosc") {
      std::vector<uint8_t> out(data.size() + BLOSC_MAX_OVERHEAD);
      int r = blosc_compress_ctx(5, BLOSC_SHUFFLE, typesize, data.size(), data.data(), out.data(), out.size(), "lz4", 0, 1);
      GL_CHECK(r > 0);
      out.resize(size_t(r));
      data = std::move(out);
    } else if (c.name == "zstd") {
      std::vector<uint8_t> out(ZSTD_compressBound(data.size()));
      size_t r = ZSTD_compress(out.data(), out.size(), data.data(), data.size(), 3);
      GL_CHECK(!ZSTD_isError(r));
      out.resize(r);
      data = std::move(out);
    } else if (c.name == "gzip" || c.name == "zlib") {
      data = deflate_all(data, c.name == "gzip");
    } else if (c.name == "crc32c") {
      uint32_t crc = crc32c(data.data(), data.size());
      const auto* p = reinterpret_cast<const uint8_t*>(&crc);
      data.insert(data.end(), p, p + 4);
    } else {
      GL_CHECK(false);
    }
  }
  return data;
}

// C-order strides (in elements) of shape.
std::vector<size_t> strides_of(const std::vector<int64_t>& shape) {
  std::vector<size_t> st(shape.size(), 1);
  for (int i = int(shape.size()) - 2; i >= 0; --i) st[i] = st[i + 1] * size_t(shape[i + 1]);
  return st;
}

// dst[idx] = src[permuted idx]: src_stride[a] is the stride in src of dst's axis a.
void permute_copy(const uint8_t* src, uint8_t* dst, const std::vector<int64_t>& shape,
                  const std::vector<size_t>& src_stride, size_t width) {
  const size_t nd = shape.size(), n = elements(shape);
  std::vector<int64_t> idx(nd, 0);
  size_t off = 0;
  for (size_t i = 0; i < n; ++i) {
    std::memcpy(dst + i * width, src + off * width, width);
    for (int a = int(nd) - 1; a >= 0; --a) {
      if (++idx[a] < shape[a]) {
        off += src_stride[a];
        break;
      }
      off -= src_stride[a] * size_t(shape[a] - 1);
      idx[a] = 0;
    }
  }
}

}  // namespace

uint32_t crc32c(const uint8_t* data, size_t n) {
  const uint32_t* t = crc32c_table();
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) c = t[(c ^ data[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::vector<uint8_t> decode_chunk(const CodecChain& chain, std::vector<uint8_t> stored,
                                  const std::vector<int64_t>& shape, DType dtype, const std::string& where) {
  GL_CHECK(chain.array_bytes.name == "bytes");
  const size_t width = dtype_size(dtype);
  std::vector<uint8_t> data = decode_bytes_bytes(chain.bytes_bytes, std::move(stored), where);
  if (data.size() != elements(shape) * width)
    throw Error(where + ": decodes to " + std::to_string(data.size()) + " bytes, the chunk has " +
                std::to_string(elements(shape) * width) + " (truncated or corrupt chunk)");
  if (chain.array_bytes.big_endian) byteswap(data, width);
  // Undo the transposes, last first: encoded axis i is decoded axis order[i].
  std::vector<int64_t> cur = shape;
  std::vector<std::vector<int64_t>> shapes{cur};
  for (auto& t : chain.array_array) {
    std::vector<int64_t> next(cur.size());
    for (size_t i = 0; i < cur.size(); ++i) next[i] = cur[t.order[i]];
    shapes.push_back(next);
    cur = next;
  }
  for (size_t k = chain.array_array.size(); k-- > 0;) {
    const auto& order = chain.array_array[k].order;
    const auto& enc_shape = shapes[k + 1];
    const auto& dec_shape = shapes[k];
    std::vector<size_t> es = strides_of(enc_shape), ss(dec_shape.size());
    for (size_t i = 0; i < order.size(); ++i) ss[order[i]] = es[i];
    std::vector<uint8_t> out(data.size());
    permute_copy(data.data(), out.data(), dec_shape, ss, width);
    data = std::move(out);
  }
  return data;
}

std::vector<uint8_t> encode_chunk(const CodecChain& chain, const uint8_t* array, const std::vector<int64_t>& shape,
                                  DType dtype) {
  GL_CHECK(chain.array_bytes.name == "bytes");
  const size_t width = dtype_size(dtype);
  std::vector<uint8_t> data(array, array + elements(shape) * width);
  std::vector<int64_t> cur = shape;
  for (auto& t : chain.array_array) {
    std::vector<int64_t> next(cur.size());
    for (size_t i = 0; i < cur.size(); ++i) next[i] = cur[t.order[i]];
    std::vector<size_t> cs = strides_of(cur), ss(cur.size());
    for (size_t i = 0; i < cur.size(); ++i) ss[i] = cs[t.order[i]];
    std::vector<uint8_t> out(data.size());
    permute_copy(data.data(), out.data(), next, ss, width);
    data = std::move(out);
    cur = next;
  }
  if (chain.array_bytes.big_endian) byteswap(data, width);
  return encode_bytes_bytes(chain.bytes_bytes, std::move(data), width);
}

size_t shard_index_bytes(const Sharding& s, size_t n) {
  size_t b = n * 16;
  for (auto& c : s.index_codecs.bytes_bytes)
    if (c.name == "crc32c") b += 4;
  return b;
}

std::vector<uint64_t> decode_shard_index(const Sharding& s, std::vector<uint8_t> stored, size_t n,
                                         const std::string& where) {
  std::vector<uint8_t> raw = decode_chunk(s.index_codecs, std::move(stored), {int64_t(n), 16}, DType::U8, where + " (shard index)");
  if (raw.size() != n * 16) throw Error(where + ": shard index has the wrong size");
  if (s.index_codecs.array_bytes.big_endian) byteswap(raw, 8);
  std::vector<uint64_t> out(n * 2);
  std::memcpy(out.data(), raw.data(), raw.size());
  return out;
}

std::vector<uint8_t> encode_shard_index(const Sharding& s, const std::vector<uint64_t>& pairs) {
  std::vector<uint8_t> raw(pairs.size() * 8);
  std::memcpy(raw.data(), pairs.data(), raw.size());
  if (s.index_codecs.array_bytes.big_endian) byteswap(raw, 8);
  return encode_bytes_bytes(s.index_codecs.bytes_bytes, std::move(raw), 8);
}

}  // namespace gridleap::zarr
