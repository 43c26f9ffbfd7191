// NIfTI-1 (.nii, .nii.gz) through nifticlib: the 348-byte header is read and checked here so
// that a bad file gets one precise line (nifticlib prints some complaints to stderr on its own
// paths), then nifti_convert_nhdr2nim derives the image fields and the q/s-form matrices, and
// the voxels are streamed through znzlib (gzip read sequentially).
#include <nifti1_io.h>

#include <cmath>
#include <cstring>

#include "core/error.h"
#include "store/readers_internal.h"

namespace gridleap::readers {

namespace {

class ZnzSource : public ByteSource {
 public:
  ZnzSource(std::string path, znzFile f) : path_(std::move(path)), f_(f) {}
  ~ZnzSource() override {
    if (!znz_isnull(f_)) znzclose(f_);
  }
  ZnzSource(const ZnzSource&) = delete;
  ZnzSource& operator=(const ZnzSource&) = delete;
  size_t read(void* dst, size_t n) override {
    size_t got = znzread(dst, 1, n, f_);
    // znzread hands zlib's -1 back cast to size_t.
    if (got > n) throw Error(path_ + ": corrupt gzip data");
    return got;
  }

 private:
  std::string path_;
  znzFile f_;
};

znzFile open_znz(const std::string& path, bool gz) {
  znzFile f = znzopen(path.c_str(), "rb", gz ? 1 : 0);
  if (znz_isnull(f)) throw Error(path + ": cannot open");
  return f;
}

struct NimDeleter {
  void operator()(nifti_image* p) const { nifti_image_free(p); }
};

nlohmann::json mat44_json(const mat44& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) row.push_back(double(m.m[r][c]));
    rows.push_back(row);
  }
  return rows;
}

}  // namespace

std::unique_ptr<VolumeReader> open_nifti(const std::string& path) {
  nifti_set_debug_level(0);
  const bool gz = nifti_is_gzfile(path.c_str()) != 0;
  nifti_1_header raw{};
  static_assert(sizeof(nifti_1_header) == 348);
  {
    ZnzSource src(path, open_znz(path, gz));
    size_t got = src.read(&raw, sizeof raw);
    if (got < sizeof raw)
      throw Error(path + ": truncated NIfTI header (" + std::to_string(got) + " of 348 bytes)");
  }
  nifti_1_header h = raw;
  bool swapped = false;
  if (h.sizeof_hdr != 348) {
    int32_t s = h.sizeof_hdr;
    byte_swap(&s, 1, 4);
    if (s != 348)
      throw Error(path + ": not a NIfTI-1 file (sizeof_hdr is " + std::to_string(h.sizeof_hdr) +
                  ", not 348)");
    swap_nifti_header(&h, 1);
    swapped = true;
  }
  if (std::memcmp(h.magic, "n+1", 4) != 0) {
    if (std::memcmp(h.magic, "ni1", 4) == 0)
      throw Error(path + ": NIfTI header names a separate .img data file (magic 'ni1'); "
                         "a single-file .nii is expected");
    throw Error(path + ": malformed NIfTI-1 header (magic is not 'n+1')");
  }
  if (h.dim[0] < 1 || h.dim[0] > 7)
    throw Error(path + ": malformed NIfTI-1 header (dim[0] = " + std::to_string(h.dim[0]) + ")");
  for (int i = 1; i <= h.dim[0]; ++i)
    if (h.dim[i] < 1)
      throw Error(path + ": malformed NIfTI-1 header (dim[" + std::to_string(i) +
                  "] = " + std::to_string(h.dim[i]) + ")");
  for (int i = 4; i <= h.dim[0]; ++i)
    if (h.dim[i] != 1)
      throw Error(path + ": " + std::to_string(h.dim[0]) + "D NIfTI image (dim[" +
                  std::to_string(i) + "] = " + std::to_string(h.dim[i]) +
                  ") is not supported (3D only)");
  DType dt;
  Convert conv = Convert::None;
  switch (h.datatype) {
    case DT_UINT8: dt = DType::U8; break;
    case DT_INT16: dt = DType::I16; break;
    case DT_UINT16: dt = DType::U16; break;
    case DT_FLOAT32: dt = DType::F32; break;
    case DT_INT32: dt = DType::F32; conv = Convert::I32ToF32; break;
    case DT_FLOAT64: dt = DType::F32; conv = Convert::F64ToF32; break;
    default:
      throw Error(path + ": NIfTI datatype " + nifti_datatype_string(h.datatype) + " (" +
                  std::to_string(h.datatype) +
                  ") is not supported (uint8, int16, uint16, float32; int32 and float64 "
                  "are read as float32)");
  }
  // Below 2^53 (exact in the header's float, and a byte offset the file could have): larger
  // values would not convert to an offset at all (found by fuzzing).
  if (!(h.vox_offset >= 352) || !(h.vox_offset < 0x1p53) || h.vox_offset != std::floor(h.vox_offset))
    throw Error(path + ": malformed NIfTI-1 header (vox_offset = " + std::to_string(h.vox_offset) +
                ")");
  if (!nifti_hdr_looks_good(&h))  // host order; nifti_convert_nhdr2nim swaps for itself
    throw Error(path + ": malformed NIfTI-1 header (rejected by nifticlib)");
  std::unique_ptr<nifti_image, NimDeleter> nim(nifti_convert_nhdr2nim(raw, path.c_str()));
  if (!nim) throw Error(path + ": malformed NIfTI-1 header");

  StreamLayout lay;
  lay.path = path;
  lay.info.dims = {int64_t(h.dim[1]), int64_t(h.dim[0] >= 2 ? h.dim[2] : 1),
                   int64_t(h.dim[0] >= 3 ? h.dim[3] : 1)};
  lay.info.dtype = dt;
  const double pix[3] = {nim->dx, nim->dy, nim->dz};
  for (int a = 0; a < 3; ++a) {
    double s = std::fabs(pix[a]);
    lay.info.spacing[a] = (std::isfinite(s) && s > 0) ? s : 1.0;
  }
  lay.stored_size = size_t(nim->nbyper);
  lay.convert = conv;
  lay.swap = swapped;
  const bool use_sform = nim->sform_code > 0;
  lay.info.metadata["format"] = "nifti1";
  lay.info.metadata["nifti"] = {
      {"affine", mat44_json(use_sform ? nim->sto_xyz : nim->qto_xyz)},
      {"affine_source", use_sform ? "sform" : (nim->qform_code > 0 ? "qform" : "pixdim")},
      {"scl_slope", double(nim->scl_slope)},
      {"scl_inter", double(nim->scl_inter)},
      {"datatype", nifti_datatype_string(h.datatype)},
      {"qform_code", nim->qform_code},
      {"sform_code", nim->sform_code},
  };
  const uint64_t offset = uint64_t(h.vox_offset);
  lay.skip = offset;
  if (!gz) {
    const uint64_t bytes = uint64_t(lay.info.dims[0]) * uint64_t(lay.info.dims[1]) *
                           uint64_t(lay.info.dims[2]) * lay.stored_size;
    const uint64_t size = file_size_of(path);
    if (size < offset + bytes)
      throw Error(path + ": truncated data: " + std::to_string(bytes) +
                  " bytes of voxels expected after byte " + std::to_string(offset) +
                  ", file has " + std::to_string(size));
  }
  return std::make_unique<StreamReader>(std::move(lay), [path, gz]() -> std::unique_ptr<ByteSource> {
    return std::make_unique<ZnzSource>(path, open_znz(path, gz));
  });
}

}  // namespace gridleap::readers
