#pragma once
// Test-side writers of every input format, written independently of the readers: NRRD headers
// by hand, the NIfTI-1 header filled field by field from nifti1.h's struct, TIFF through
// libtiff's writer, gzip through zlib. Plus known test volumes and a temp folder.
#include <nifti/nifti1.h>
#include <tiffio.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/dtype.h"
#include "core/levels.h"

namespace testfmt {

using gridleap::Dims3;
using gridleap::DType;

// A volume held as native little-endian bytes (the test machine is little-endian; checked).
struct TestVolume {
  Dims3 dims{};
  DType dtype = DType::U8;
  std::vector<unsigned char> bytes;
  size_t esize() const { return gridleap::dtype_size(dtype); }
  size_t voxels() const { return size_t(dims[0] * dims[1] * dims[2]); }
  const unsigned char* slice(int64_t z) const { return bytes.data() + size_t(z) * dims[0] * dims[1] * esize(); }
};

inline bool little_endian_host() {
  uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

// Values spread over the whole type range (negatives for int16, fractions and sign for float),
// drawn from a fixed seed so every run writes the same file. With `exact_means`, floats are
// quarters in [-250, 250]: means of 2..8 children stay exact in float through several levels,
// whatever the order of summation, so a pyramid can be compared bit for bit.
inline TestVolume make_volume(Dims3 dims, DType t, uint32_t seed = 1, bool exact_means = false) {
  TestVolume v;
  v.dims = dims;
  v.dtype = t;
  v.bytes.resize(v.voxels() * v.esize());
  std::mt19937 rng(seed);
  for (size_t i = 0; i < v.voxels(); ++i) {
    uint32_t r = rng();
    unsigned char* p = v.bytes.data() + i * v.esize();
    switch (t) {
      case DType::U8: { uint8_t x = uint8_t(r); std::memcpy(p, &x, 1); break; }
      case DType::U16: { uint16_t x = uint16_t(r); std::memcpy(p, &x, 2); break; }
      case DType::I16: { int16_t x = int16_t(uint16_t(r)); std::memcpy(p, &x, 2); break; }
      case DType::F32: {
        float x = exact_means ? (float(r % 2001u) - 1000.0f) / 4.0f
                              : (float(r % 2000001u) - 1000000.0f) / 64.0f;  // exact in float
        std::memcpy(p, &x, 4);
        break;
      }
    }
  }
  return v;
}

inline std::vector<unsigned char> swapped(const std::vector<unsigned char>& in, size_t es) {
  std::vector<unsigned char> out(in);
  for (size_t i = 0; i + es <= out.size(); i += es) std::reverse(out.begin() + i, out.begin() + i + es);
  return out;
}

inline void write_file(const std::string& path, const void* data, size_t n) {
  std::ofstream f(path, std::ios::binary);
  f.write(static_cast<const char*>(data), std::streamsize(n));
  if (!f) throw std::runtime_error("test: cannot write " + path);
}
inline void write_file(const std::string& path, const std::string& s) { write_file(path, s.data(), s.size()); }
inline void append_file(const std::string& path, const void* data, size_t n) {
  std::ofstream f(path, std::ios::binary | std::ios::app);
  f.write(static_cast<const char*>(data), std::streamsize(n));
  if (!f) throw std::runtime_error("test: cannot write " + path);
}

inline std::vector<unsigned char> read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<unsigned char>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// gzip (RFC 1952) of `data` through zlib's deflate.
inline std::vector<unsigned char> gzip_bytes(const void* data, size_t n) {
  z_stream zs{};
  if (deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)
    throw std::runtime_error("test: deflateInit2");
  std::vector<unsigned char> out(deflateBound(&zs, uLong(n)) + 64);
  zs.next_in = static_cast<Bytef*>(const_cast<void*>(data));
  zs.avail_in = uInt(n);
  zs.next_out = out.data();
  zs.avail_out = uInt(out.size());
  int rc = deflate(&zs, Z_FINISH);
  deflateEnd(&zs);
  if (rc != Z_STREAM_END) throw std::runtime_error("test: deflate");
  out.resize(zs.total_out);
  return out;
}

// ---- raw

inline void write_raw(const std::string& path, const TestVolume& v, bool big_endian = false) {
  auto b = big_endian ? swapped(v.bytes, v.esize()) : v.bytes;
  write_file(path, b.data(), b.size());
}

// ---- NRRD

inline const char* nrrd_type(DType t) {
  switch (t) {
    case DType::U8: return "uchar";
    case DType::U16: return "ushort";
    case DType::I16: return "short";
    case DType::F32: return "float";
  }
  return "?";
}

struct NrrdOptions {
  bool gzip = false;
  bool detached = false;       // .nhdr + data file named data_name beside it
  bool big_endian = false;
  bool space_directions = false;  // spacing as space direction vectors instead of "spacings"
  std::string data_name;       // detached data file name (default: header stem + .raw[.gz])
  std::array<double, 3> spacing{1, 1, 1};
};

// Writes a NRRD0004 header by hand, then the data attached or in a detached file. Returns the
// path of the data file.
inline std::string write_nrrd(const std::string& path, const TestVolume& v, const NrrdOptions& o) {
  char buf[512];
  std::string h = "NRRD0004\n# written by the gridleap tests\n";
  h += std::string("type: ") + nrrd_type(v.dtype) + "\n";
  h += "dimension: 3\n";
  std::snprintf(buf, sizeof buf, "sizes: %lld %lld %lld\n", (long long)v.dims[0], (long long)v.dims[1],
                (long long)v.dims[2]);
  h += buf;
  if (o.space_directions) {
    h += "space: left-posterior-superior\n";
    // Rotated axes: only the vector lengths are the spacing.
    std::snprintf(buf, sizeof buf, "space directions: (0,%.17g,0) (%.17g,0,0) (0,0,%.17g)\n",
                  o.spacing[0], o.spacing[1], o.spacing[2]);
    h += buf;
    h += "space origin: (10,20,30)\n";
  } else {
    std::snprintf(buf, sizeof buf, "spacings: %.17g %.17g %.17g\n", o.spacing[0], o.spacing[1], o.spacing[2]);
    h += buf;
  }
  if (v.esize() > 1) h += o.big_endian ? "endian: big\n" : "endian: little\n";
  h += o.gzip ? "encoding: gzip\n" : "encoding: raw\n";
  auto data = o.big_endian ? swapped(v.bytes, v.esize()) : v.bytes;
  if (o.gzip) data = gzip_bytes(data.data(), data.size());
  if (o.detached) {
    std::string name = o.data_name;
    if (name.empty())
      name = std::filesystem::path(path).stem().string() + (o.gzip ? ".raw.gz" : ".raw");
    h += "data file: " + name + "\n";
    write_file(path, h);
    std::string dp = (std::filesystem::path(path).parent_path() / name).string();
    write_file(dp, data.data(), data.size());
    return dp;
  }
  h += "\n";
  write_file(path, h);
  append_file(path, data.data(), data.size());
  return path;
}

// ---- NIfTI-1

struct NiftiOptions {
  bool gzip = false;
  std::array<float, 3> pixdim{1, 1, 1};
  float scl_slope = 0, scl_inter = 0;
  short qform_code = 0, sform_code = 0;
  float quatern[3]{0, 0, 0};  // b, c, d
  float qoffset[3]{0, 0, 0};
  float qfac = 1;
  float srow[3][4]{};
  short datatype = 0;  // 0: from the volume's dtype
  short ndim = 3;
  short dim4 = 1;
};

inline short nifti_datatype(DType t) {
  switch (t) {
    case DType::U8: return DT_UINT8;
    case DType::U16: return DT_UINT16;
    case DType::I16: return DT_INT16;
    case DType::F32: return DT_FLOAT32;
  }
  return 0;
}

inline nifti_1_header nifti_header(const Dims3& dims, short datatype, short bitpix, const NiftiOptions& o) {
  nifti_1_header h;
  std::memset(&h, 0, sizeof h);
  h.sizeof_hdr = 348;
  h.dim[0] = o.ndim;
  h.dim[1] = short(dims[0]);
  h.dim[2] = short(dims[1]);
  h.dim[3] = short(dims[2]);
  for (int i = 4; i < 8; ++i) h.dim[i] = 1;
  h.dim[4] = o.dim4;
  h.datatype = datatype;
  h.bitpix = bitpix;
  h.pixdim[0] = o.qfac;
  h.pixdim[1] = o.pixdim[0];
  h.pixdim[2] = o.pixdim[1];
  h.pixdim[3] = o.pixdim[2];
  h.vox_offset = 352;
  h.scl_slope = o.scl_slope;
  h.scl_inter = o.scl_inter;
  h.qform_code = o.qform_code;
  h.sform_code = o.sform_code;
  h.quatern_b = o.quatern[0];
  h.quatern_c = o.quatern[1];
  h.quatern_d = o.quatern[2];
  h.qoffset_x = o.qoffset[0];
  h.qoffset_y = o.qoffset[1];
  h.qoffset_z = o.qoffset[2];
  for (int c = 0; c < 4; ++c) {
    h.srow_x[c] = o.srow[0][c];
    h.srow_y[c] = o.srow[1][c];
    h.srow_z[c] = o.srow[2][c];
  }
  std::memcpy(h.magic, "n+1", 4);
  return h;
}

// The header as a big-endian machine writes it: every numeric field byte-reversed in place.
inline nifti_1_header nifti_header_big_endian(nifti_1_header h) {
  auto rev = [](auto& x) {
    auto* p = reinterpret_cast<unsigned char*>(&x);
    std::reverse(p, p + sizeof x);
  };
  rev(h.sizeof_hdr);
  rev(h.extents);
  rev(h.session_error);
  for (auto& d : h.dim) rev(d);
  rev(h.intent_p1);
  rev(h.intent_p2);
  rev(h.intent_p3);
  rev(h.intent_code);
  rev(h.datatype);
  rev(h.bitpix);
  rev(h.slice_start);
  for (auto& d : h.pixdim) rev(d);
  rev(h.vox_offset);
  rev(h.scl_slope);
  rev(h.scl_inter);
  rev(h.slice_end);
  rev(h.cal_max);
  rev(h.cal_min);
  rev(h.slice_duration);
  rev(h.toffset);
  rev(h.glmax);
  rev(h.glmin);
  rev(h.qform_code);
  rev(h.sform_code);
  rev(h.quatern_b);
  rev(h.quatern_c);
  rev(h.quatern_d);
  rev(h.qoffset_x);
  rev(h.qoffset_y);
  rev(h.qoffset_z);
  for (auto& v : h.srow_x) rev(v);
  for (auto& v : h.srow_y) rev(v);
  for (auto& v : h.srow_z) rev(v);
  return h;
}

// Header, the 4-byte extension flag (none), then the voxels; gzip'd whole for .nii.gz.
inline void write_nifti_bytes(const std::string& path, const nifti_1_header& h, const void* data,
                              size_t n, bool gzip) {
  std::vector<unsigned char> file(sizeof h + 4 + n, 0);
  std::memcpy(file.data(), &h, sizeof h);
  std::memcpy(file.data() + 352, data, n);
  if (gzip) file = gzip_bytes(file.data(), file.size());
  write_file(path, file.data(), file.size());
}

inline void write_nifti(const std::string& path, const TestVolume& v, const NiftiOptions& o) {
  static_assert(sizeof(nifti_1_header) == 348);
  short dt = o.datatype ? o.datatype : nifti_datatype(v.dtype);
  auto h = nifti_header(v.dims, dt, short(8 * v.esize()), o);
  write_nifti_bytes(path, h, v.bytes.data(), v.bytes.size(), o.gzip);
}

// ---- TIFF (libtiff's writer)

struct TiffPage {
  uint32_t width = 0, height = 0;
  uint16_t bits = 8, format = SAMPLEFORMAT_UINT;
  const unsigned char* data = nullptr;
};

inline uint16_t tiff_format(DType t) {
  return t == DType::F32 ? SAMPLEFORMAT_IEEEFP : t == DType::I16 ? SAMPLEFORMAT_INT : SAMPLEFORMAT_UINT;
}

struct TiffWriteOptions {
  uint16_t compression = COMPRESSION_NONE;
  uint32_t rows_per_strip = 3;   // several strips per page, last one short
  uint32_t tile = 0;             // >0: tiled pages of this edge (multiple of 16)
  std::string description;       // ImageDescription, e.g. an ImageJ header
  float xres = 0, yres = 0;
  bool big_endian = false;
};

inline void write_tiff_pages(const std::string& path, const std::vector<TiffPage>& pages,
                             const TiffWriteOptions& o = {}) {
  TIFF* t = TIFFOpen(path.c_str(), o.big_endian ? "wb" : "wl");
  if (!t) throw std::runtime_error("test: TIFFOpen " + path);
  for (const TiffPage& p : pages) {
    size_t es = p.bits / 8;
    TIFFSetField(t, TIFFTAG_IMAGEWIDTH, p.width);
    TIFFSetField(t, TIFFTAG_IMAGELENGTH, p.height);
    TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, p.bits);
    TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, p.format);
    TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, uint16_t(1));
    TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
    TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(t, TIFFTAG_COMPRESSION, o.compression);
    if (pages.size() > 1) TIFFSetField(t, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);
    if (!o.description.empty()) TIFFSetField(t, TIFFTAG_IMAGEDESCRIPTION, o.description.c_str());
    if (o.xres > 0) {
      TIFFSetField(t, TIFFTAG_XRESOLUTION, o.xres);
      TIFFSetField(t, TIFFTAG_YRESOLUTION, o.yres);
      TIFFSetField(t, TIFFTAG_RESOLUTIONUNIT, uint16_t(RESUNIT_NONE));
    }
    if (o.tile) {
      TIFFSetField(t, TIFFTAG_TILEWIDTH, o.tile);
      TIFFSetField(t, TIFFTAG_TILELENGTH, o.tile);
      std::vector<unsigned char> tile(size_t(o.tile) * o.tile * es);
      for (uint32_t y = 0; y < p.height; y += o.tile)
        for (uint32_t x = 0; x < p.width; x += o.tile) {
          std::fill(tile.begin(), tile.end(), 0);
          for (uint32_t r = 0; r < o.tile && y + r < p.height; ++r) {
            uint32_t w = std::min(o.tile, p.width - x);
            std::memcpy(tile.data() + size_t(r) * o.tile * es,
                        p.data + (size_t(y + r) * p.width + x) * es, w * es);
          }
          if (TIFFWriteTile(t, tile.data(), x, y, 0, 0) < 0) throw std::runtime_error("test: TIFFWriteTile");
        }
    } else {
      TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, o.rows_per_strip);
      // libtiff byte-swaps the row in place when the file's order differs: hand it a copy.
      std::vector<unsigned char> row(size_t(p.width) * es);
      for (uint32_t y = 0; y < p.height; ++y) {
        std::memcpy(row.data(), p.data + size_t(y) * p.width * es, row.size());
        if (TIFFWriteScanline(t, row.data(), y, 0) < 0) throw std::runtime_error("test: TIFFWriteScanline");
      }
    }
    if (!TIFFWriteDirectory(t)) throw std::runtime_error("test: TIFFWriteDirectory");
  }
  TIFFClose(t);
}

inline std::vector<TiffPage> tiff_pages_of(const TestVolume& v) {
  std::vector<TiffPage> pages;
  for (int64_t z = 0; z < v.dims[2]; ++z)
    pages.push_back({uint32_t(v.dims[0]), uint32_t(v.dims[1]), uint16_t(8 * v.esize()),
                     tiff_format(v.dtype), v.slice(z)});
  return pages;
}

// One single-page file per slice, names `prefix` + number (zero-padded to `pad` digits).
inline void write_tiff_folder(const std::string& dir, const TestVolume& v, int pad = 3,
                              const std::string& prefix = "slice_", const TiffWriteOptions& o = {}) {
  std::filesystem::create_directories(dir);
  auto pages = tiff_pages_of(v);
  for (size_t z = 0; z < pages.size(); ++z) {
    char num[32];
    std::snprintf(num, sizeof num, "%0*zu", pad, z);
    write_tiff_pages((std::filesystem::path(dir) / (prefix + num + ".tif")).string(), {pages[z]}, o);
  }
}

// ---- temp folder

class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "gridleap-test-XXXXXX").string();
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    if (!mkdtemp(buf.data())) throw std::runtime_error("test: mkdtemp");
    path_ = buf.data();
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return (std::filesystem::path(path_) / name).string(); }

 private:
  std::string path_;
};

}  // namespace testfmt
