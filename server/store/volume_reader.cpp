#include "store/volume_reader.h"

#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "core/error.h"
#include "store/readers_internal.h"

namespace gridleap {
namespace readers {

namespace {

std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

class FileSource : public ByteSource {
 public:
  FileSource(std::string path, FILE* f) : path_(std::move(path)), f_(f) {}
  ~FileSource() override {
    if (f_) std::fclose(f_);
  }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;

  size_t read(void* dst, size_t n) override {
    size_t got = std::fread(dst, 1, n, f_);
    if (got < n && std::ferror(f_))
      throw Error(path_ + ": read failed: " + errno_text(errno));
    return got;
  }
  void skip(uint64_t n) override {
    if (fseeko(f_, off_t(n), SEEK_CUR) != 0)
      throw Error(path_ + ": seek failed: " + errno_text(errno));
  }

 private:
  std::string path_;
  FILE* f_;
};

class GzipSource : public ByteSource {
 public:
  GzipSource(std::string path, gzFile gz) : path_(std::move(path)), gz_(gz) {}
  ~GzipSource() override {
    if (gz_) gzclose(gz_);
  }
  GzipSource(const GzipSource&) = delete;
  GzipSource& operator=(const GzipSource&) = delete;

  size_t read(void* dst, size_t n) override {
    size_t total = 0;
    auto* p = static_cast<unsigned char*>(dst);
    while (total < n) {
      // gzread takes an unsigned count: feed it at most 1 GiB per call.
      unsigned chunk = unsigned(std::min<size_t>(n - total, size_t(1) << 30));
      int got = gzread(gz_, p + total, chunk);
      if (got < 0) {
        int code = 0;
        const char* msg = gzerror(gz_, &code);
        throw Error(path_ + ": corrupt gzip data: " + (msg ? msg : "unknown zlib error"));
      }
      if (got == 0) break;
      total += size_t(got);
    }
    return total;
  }

 private:
  std::string path_;
  gzFile gz_;
};

}  // namespace

void ByteSource::skip(uint64_t n) {
  unsigned char buf[1 << 16];
  while (n > 0) {
    size_t chunk = size_t(std::min<uint64_t>(n, sizeof buf));
    size_t got = read(buf, chunk);
    if (got == 0) return;  // the caller's next read comes up short and reports it
    n -= got;
  }
}

std::unique_ptr<ByteSource> open_file_source(const std::string& path, uint64_t offset) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw Error(path + ": cannot open: " + errno_text(errno));
  if (offset && fseeko(f, off_t(offset), SEEK_SET) != 0) {
    int err = errno;
    std::fclose(f);
    throw Error(path + ": seek failed: " + errno_text(err));
  }
  return std::make_unique<FileSource>(path, f);
}

std::unique_ptr<ByteSource> open_gzip_source(const std::string& path, uint64_t offset) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw Error(path + ": cannot open: " + errno_text(errno));
  if (offset && fseeko(f, off_t(offset), SEEK_SET) != 0) {
    int err = errno;
    std::fclose(f);
    throw Error(path + ": seek failed: " + errno_text(err));
  }
  // gzdopen reads from the descriptor's current position, which fseeko set (nothing was
  // buffered yet); the FILE is closed once zlib owns a duplicate of the descriptor.
  int fd = dup(fileno(f));
  std::fclose(f);
  if (fd < 0) throw Error(path + ": cannot open: " + errno_text(errno));
  gzFile gz = gzdopen(fd, "rb");
  if (!gz) {
    close(fd);
    throw Error(path + ": cannot open gzip stream");
  }
  gzbuffer(gz, 1 << 18);
  return std::make_unique<GzipSource>(path, gz);
}

bool host_is_big_endian() {
  const uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 0;
}

void byte_swap(void* data, size_t count, size_t elem_size) {
  auto* p = static_cast<unsigned char*>(data);
  if (elem_size < 2) return;
  for (size_t i = 0; i < count; ++i, p += elem_size) std::reverse(p, p + elem_size);
}

uint64_t file_size_of(const std::string& path) {
  std::error_code ec;
  auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path + ": cannot read: " + ec.message());
  return size;
}

StreamReader::StreamReader(StreamLayout layout, std::function<std::unique_ptr<ByteSource>()> open)
    : layout_(std::move(layout)), open_(std::move(open)) {
  restart();
}

void StreamReader::restart() {
  src_.reset();
  src_ = open_();
  pos_ = 0;
  if (layout_.skip) src_->skip(layout_.skip);
}

void StreamReader::read_slices(int64_t z0, int64_t n, void* out) {
  const Dims3& d = layout_.info.dims;
  GL_CHECK(z0 >= 0 && n >= 0 && z0 + n <= d[2]);
  const uint64_t slice_elems = uint64_t(d[0]) * uint64_t(d[1]);
  const size_t ss = layout_.stored_size;
  const uint64_t want = uint64_t(z0) * slice_elems * ss;
  if (want < pos_) restart();
  if (want > pos_) {
    src_->skip(want - pos_);
    pos_ = want;
  }
  const uint64_t elems = uint64_t(n) * slice_elems;
  const uint64_t bytes = elems * ss;
  auto short_read = [&](uint64_t got) {
    uint64_t total = slice_elems * uint64_t(d[2]) * ss;
    throw Error(layout_.path + ": truncated data: expected " + std::to_string(total) +
                " bytes of voxels, the data end after " + std::to_string(pos_ + got) + " bytes");
  };
  if (layout_.convert == Convert::None) {
    uint64_t got = src_->read(out, bytes);
    if (got < bytes) short_read(got);
    pos_ += bytes;
    if (layout_.swap) byte_swap(out, elems, ss);
    return;
  }
  // Converting reads go through a bounded scratch buffer, a chunk at a time.
  constexpr uint64_t kChunkElems = 1 << 18;
  auto* dst = static_cast<float*>(out);
  for (uint64_t done = 0; done < elems;) {
    uint64_t m = std::min(kChunkElems, elems - done);
    scratch_.resize(size_t(m * ss));
    uint64_t got = src_->read(scratch_.data(), m * ss);
    if (got < m * ss) short_read(done * ss + got);
    if (layout_.swap) byte_swap(scratch_.data(), m, ss);
    for (uint64_t i = 0; i < m; ++i) {
      if (layout_.convert == Convert::I32ToF32) {
        int32_t v;
        std::memcpy(&v, scratch_.data() + i * ss, 4);
        dst[done + i] = float(v);
      } else {
        double v;
        std::memcpy(&v, scratch_.data() + i * ss, 8);
        dst[done + i] = float(v);
      }
    }
    done += m;
  }
  pos_ += bytes;
}

}  // namespace readers

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::unique_ptr<VolumeReader> open_volume(const std::string& path, const RawOptions& raw) {
  namespace fs = std::filesystem;
  std::error_code ec;
  auto st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw Error(path + ": no such file or directory");
  if (fs::is_directory(st)) return readers::open_tiff(path, true);
  const std::string l = lower(fs::path(path).filename().string());
  if (ends_with(l, ".tif") || ends_with(l, ".tiff")) return readers::open_tiff(path, false);
  if (ends_with(l, ".nrrd") || ends_with(l, ".nhdr")) return readers::open_nrrd(path);
  if (ends_with(l, ".nii") || ends_with(l, ".nii.gz")) return readers::open_nifti(path);
  return readers::open_raw(path, raw);
}

}  // namespace gridleap
