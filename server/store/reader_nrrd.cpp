// NRRD (.nrrd attached, .nhdr detached): teem parses the header without reading the data
// (NrrdIoState::skipData), then the voxels are streamed from the data file ourselves.
#include <teem/nrrd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "store/readers_internal.h"

namespace gridleap::readers {

namespace {

// biff's report is a stack of lines, outermost first; the last one says what went wrong.
std::string take_biff() {
  char* raw = biffGetDone(NRRD);
  std::string all = raw ? raw : "";
  std::free(raw);
  std::string last;
  size_t start = 0;
  while (start < all.size()) {
    size_t end = all.find('\n', start);
    if (end == std::string::npos) end = all.size();
    std::string line = all.substr(start, end - start);
    if (line.find_first_not_of(" \t") != std::string::npos) last = line;
    start = end + 1;
  }
  // Drop "[nrrd] function: " prefixes.
  if (last.rfind("[", 0) == 0) {
    size_t close = last.find("] ");
    if (close != std::string::npos) last = last.substr(close + 2);
  }
  size_t colon = last.find(": ");
  if (colon != std::string::npos && last.find(' ') > colon) last = last.substr(colon + 2);
  return last.empty() ? "malformed header" : last;
}

struct NrrdHandle {
  Nrrd* nrrd = nrrdNew();
  NrrdIoState* nio = nrrdIoStateNew();
  FILE* header = nullptr;
  ~NrrdHandle() {
    if (nio && nio->dataFile && nio->dataFile != header) std::fclose(nio->dataFile);
    if (nio) nio->dataFile = nullptr;
    if (header) std::fclose(header);
    nrrdIoStateNix(nio);
    nrrdNuke(nrrd);
  }
};

}  // namespace

std::unique_ptr<VolumeReader> open_nrrd(const std::string& path) {
  namespace fs = std::filesystem;
  NrrdHandle h;
  h.nio->skipData = 1;
  // Keeps the data file open after the header, positioned past any line/byte skips.
  h.nio->keepNrrdDataFileOpen = 1;
  std::string dir = fs::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  h.nio->path = airStrdup(dir.c_str());
  h.header = std::fopen(path.c_str(), "rb");
  if (!h.header) throw Error(path + ": cannot open");
  // teem leaks its line buffer when the first line is not a NRRD magic (found by fuzzing), so
  // that case is refused before it reads anything.
  char magic[7] = {};
  if (std::fread(magic, 1, sizeof magic, h.header) != sizeof magic || std::memcmp(magic, "NRRD000", 7) != 0)
    throw Error(path + ": not a NRRD file (no NRRD000x magic)");
  std::rewind(h.header);
  if (nrrdRead(h.nrrd, h.header, h.nio)) {
    std::string why = take_biff();
    // teem opens the data file while reading the header; that failure is not the header's.
    if (why.find("couldn't open") != std::string::npos) throw Error(path + ": NRRD data: " + why);
    throw Error(path + ": malformed NRRD header: " + why);
  }

  const Nrrd* n = h.nrrd;
  const NrrdIoState* nio = h.nio;
  if (n->dim != 3)
    throw Error(path + ": dimension " + std::to_string(n->dim) +
                " is not supported (only 3D scalar volumes)");
  DType dt;
  switch (n->type) {
    case nrrdTypeUChar: dt = DType::U8; break;
    case nrrdTypeUShort: dt = DType::U16; break;
    case nrrdTypeShort: dt = DType::I16; break;
    case nrrdTypeFloat: dt = DType::F32; break;
    default:
      throw Error(path + ": NRRD type '" + airEnumStr(nrrdType, n->type) +
                  "' is not supported (uchar, ushort, short or float)");
  }
  const bool gzip = nio->encoding == nrrdEncodingGzip;
  if (!gzip && nio->encoding != nrrdEncodingRaw)
    throw Error(path + ": NRRD encoding '" + nio->encoding->name +
                "' is not supported (raw or gzip)");
  if (nio->dataFNFormat || nio->dataFNArr->len > 1)
    throw Error(path + ": NRRD data split over several files is not supported");
  if (!nio->dataFile) throw Error(path + ": NRRD data file could not be opened");

  StreamLayout lay;
  lay.info.dtype = dt;
  for (int a = 0; a < 3; ++a) {
    lay.info.dims[a] = int64_t(n->axis[a].size);
    double sp = 1;
    double vec[NRRD_SPACE_DIM_MAX];
    int status = nrrdSpacingCalculate(n, unsigned(a), &sp, vec);
    if (status == nrrdSpacingStatusNone || status == nrrdSpacingStatusUnknown ||
        !std::isfinite(sp) || !(sp > 0))
      sp = 1;
    lay.info.spacing[a] = sp;
  }
  std::string data_path = path;
  if (nio->dataFNArr->len == 1) {
    fs::path p(nio->dataFN[0]);
    data_path = p.is_absolute() ? p.string() : (fs::path(dir) / p).string();
  }
  lay.path = data_path;
  lay.info.metadata["format"] = "nrrd";
  lay.stored_size = dtype_size(dt);
  if (lay.stored_size > 1) {
    if (nio->endian == airEndianUnknown)
      throw Error(path + ": NRRD header lacks the 'endian' field needed for type " +
                  airEnumStr(nrrdType, n->type));
    lay.swap = nio->endian != airMyEndian();
  }
  off_t offset = ftello(nio->dataFile);
  if (offset < 0) throw Error(data_path + ": cannot tell the data position");
  const uint64_t bytes = uint64_t(lay.info.dims[0]) * uint64_t(lay.info.dims[1]) *
                         uint64_t(lay.info.dims[2]) * lay.stored_size;
  if (gzip) {
    if (nio->byteSkip < 0)
      throw Error(path + ": 'byte skip: -1' cannot be used with gzip encoding");
    lay.skip = uint64_t(nio->byteSkip);  // counted in the decompressed stream
    uint64_t off = uint64_t(offset);
    return std::make_unique<StreamReader>(std::move(lay),
                                          [data_path, off] { return open_gzip_source(data_path, off); });
  }
  const uint64_t size = file_size_of(data_path);
  if (size < uint64_t(offset) + bytes)
    throw Error(data_path + ": truncated data: " + std::to_string(bytes) +
                " bytes of voxels expected after byte " + std::to_string(offset) + ", file has " +
                std::to_string(size));
  uint64_t off = uint64_t(offset);
  return std::make_unique<StreamReader>(std::move(lay),
                                        [data_path, off] { return open_file_source(data_path, off); });
}

}  // namespace gridleap::readers
