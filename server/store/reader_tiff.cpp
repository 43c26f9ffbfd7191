// TIFF stacks through libtiff: one multi-page file, or a folder of single-page files in
// natural name order (slice_2 before slice_10). Every page must have the first page's size and
// sample type. libtiff's messages go to a per-handle handler (TIFFOpenExt), never to stderr, and
// its last error becomes the Error text.
#include <tiffio.h>

#include <algorithm>
#include <cctype>
#include <cstdarg>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "core/error.h"
#include "store/readers_internal.h"

namespace gridleap::readers {

namespace {

struct TiffMessages {
  std::string last_error;
};

int on_tiff_error(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  char buf[512];
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  auto* m = static_cast<TiffMessages*>(user);
  m->last_error = buf;
  for (char& c : m->last_error)
    if (c == '\n' || c == '\r') c = ' ';
  return 1;  // handled: libtiff's global handler (stderr) stays quiet
}

int on_tiff_warning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// An open TIFF file; move-only.
class TiffFile {
 public:
  TiffFile() = default;
  explicit TiffFile(const std::string& path) : path_(path), msgs_(std::make_unique<TiffMessages>()) {
    TIFFOpenOptions* opts = TIFFOpenOptionsAlloc();
    TIFFOpenOptionsSetErrorHandlerExtR(opts, on_tiff_error, msgs_.get());
    TIFFOpenOptionsSetWarningHandlerExtR(opts, on_tiff_warning, msgs_.get());
    // "m": plain reads rather than a mapping of the whole file, so memory follows the slab.
    tif_ = TIFFOpenExt(path.c_str(), "rm", opts);
    TIFFOpenOptionsFree(opts);
    if (!tif_) throw Error(path + ": cannot open as TIFF: " + last_error());
  }
  TiffFile(TiffFile&& o) noexcept
      : path_(std::move(o.path_)), msgs_(std::move(o.msgs_)), tif_(o.tif_) {
    o.tif_ = nullptr;
  }
  TiffFile& operator=(TiffFile&& o) noexcept {
    if (this != &o) {
      close();
      path_ = std::move(o.path_);
      msgs_ = std::move(o.msgs_);
      tif_ = o.tif_;
      o.tif_ = nullptr;
    }
    return *this;
  }
  ~TiffFile() { close(); }
  TIFF* get() const { return tif_; }
  explicit operator bool() const { return tif_ != nullptr; }
  bool has_error() const { return msgs_ && !msgs_->last_error.empty(); }
  std::string last_error() const {
    return msgs_ && !msgs_->last_error.empty() ? msgs_->last_error : "unreadable TIFF data";
  }

 private:
  void close() {
    if (tif_) TIFFClose(tif_);
    tif_ = nullptr;
  }
  std::string path_;
  std::unique_ptr<TiffMessages> msgs_;
  TIFF* tif_ = nullptr;
};

struct PageFormat {
  uint32_t width = 0, height = 0;
  DType dtype = DType::U8;
};

std::string dims_text(const PageFormat& f) {
  return std::to_string(f.width) + "x" + std::to_string(f.height) + " " + dtype_name(f.dtype);
}

// Reads the current directory's layout; `page` names it in errors.
PageFormat page_format(TIFF* t, const std::string& page) {
  PageFormat f;
  uint16_t bps = 1, fmt = SAMPLEFORMAT_UINT, spp = 1, photo = PHOTOMETRIC_MINISBLACK;
  if (!TIFFGetField(t, TIFFTAG_IMAGEWIDTH, &f.width) || !TIFFGetField(t, TIFFTAG_IMAGELENGTH, &f.height) ||
      f.width == 0 || f.height == 0)
    throw Error(page + ": TIFF page has no image size");
  TIFFGetFieldDefaulted(t, TIFFTAG_BITSPERSAMPLE, &bps);
  TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLEFORMAT, &fmt);
  TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLESPERPIXEL, &spp);
  if (spp != 1)
    throw Error(page + ": TIFF page has " + std::to_string(spp) +
                " samples per pixel (only grayscale, one sample, is supported)");
  if (TIFFGetField(t, TIFFTAG_PHOTOMETRIC, &photo) && photo != PHOTOMETRIC_MINISBLACK &&
      photo != PHOTOMETRIC_MINISWHITE)
    throw Error(page + ": TIFF photometric interpretation " + std::to_string(photo) +
                " is not supported (grayscale only)");
  if (bps == 8 && fmt == SAMPLEFORMAT_UINT) f.dtype = DType::U8;
  else if (bps == 16 && fmt == SAMPLEFORMAT_UINT) f.dtype = DType::U16;
  else if (bps == 16 && fmt == SAMPLEFORMAT_INT) f.dtype = DType::I16;
  else if (bps == 32 && fmt == SAMPLEFORMAT_IEEEFP) f.dtype = DType::F32;
  else {
    const char* kind = fmt == SAMPLEFORMAT_UINT ? "unsigned" : fmt == SAMPLEFORMAT_INT ? "signed"
                       : fmt == SAMPLEFORMAT_IEEEFP ? "float" : "other-format";
    throw Error(page + ": TIFF samples are " + std::to_string(bps) + "-bit " + kind +
                ", not supported (8/16-bit unsigned, 16-bit signed, 32-bit float)");
  }
  return f;
}

// Decodes the current directory into out (width*height voxels, host order).
void read_page(const TiffFile& tf, const PageFormat& f, const std::string& page, void* out) {
  TIFF* t = tf.get();
  const size_t es = dtype_size(f.dtype);
  const size_t row_bytes = size_t(f.width) * es;
  auto* dst = static_cast<unsigned char*>(out);
  if (TIFFIsTiled(t)) {
    uint32_t tw = 0, th = 0;
    TIFFGetField(t, TIFFTAG_TILEWIDTH, &tw);
    TIFFGetField(t, TIFFTAG_TILELENGTH, &th);
    if (tw == 0 || th == 0) throw Error(page + ": TIFF tile size missing");
    std::vector<unsigned char> buf(size_t(TIFFTileSize(t)));
    for (uint32_t y = 0; y < f.height; y += th)
      for (uint32_t x = 0; x < f.width; x += tw) {
        if (TIFFReadTile(t, buf.data(), x, y, 0, 0) < 0)
          throw Error(page + ": corrupt TIFF tile: " + tf.last_error());
        uint32_t w = std::min(tw, f.width - x), h = std::min(th, f.height - y);
        for (uint32_t r = 0; r < h; ++r)
          std::memcpy(dst + (size_t(y + r) * f.width + x) * es, buf.data() + size_t(r) * tw * es,
                      size_t(w) * es);
      }
    return;
  }
  uint32_t rps = f.height;
  TIFFGetFieldDefaulted(t, TIFFTAG_ROWSPERSTRIP, &rps);
  rps = std::clamp<uint32_t>(rps, 1, f.height);
  const uint32_t strips = (f.height + rps - 1) / rps;
  if (TIFFNumberOfStrips(t) < strips) throw Error(page + ": TIFF page lacks strips");
  for (uint32_t s = 0; s < strips; ++s) {
    uint32_t rows = std::min(rps, f.height - s * rps);
    tmsize_t want = tmsize_t(size_t(rows) * row_bytes);
    tmsize_t got = TIFFReadEncodedStrip(t, s, dst + size_t(s) * rps * row_bytes, want);
    if (got < 0) throw Error(page + ": corrupt TIFF strip: " + tf.last_error());
    if (got < want) throw Error(page + ": truncated TIFF strip " + std::to_string(s));
  }
}

// "spacing=" of an ImageJ description, with the pixel size from X/YResolution.
void imagej_spacing(TIFF* t, std::array<double, 3>& spacing) {
  char* desc = nullptr;
  if (!TIFFGetField(t, TIFFTAG_IMAGEDESCRIPTION, &desc) || !desc) return;
  std::string d(desc);
  if (d.rfind("ImageJ=", 0) != 0) return;
  size_t at = d.find("\nspacing=");
  float xr = 0, yr = 0;
  if (at == std::string::npos || !TIFFGetField(t, TIFFTAG_XRESOLUTION, &xr) ||
      !TIFFGetField(t, TIFFTAG_YRESOLUTION, &yr) || !(xr > 0) || !(yr > 0))
    return;
  double z = std::atof(d.c_str() + at + 9);
  if (!(z > 0)) return;
  spacing = {1.0 / xr, 1.0 / yr, z};
}

// Natural order: digit runs compare by value, so slice_2 < slice_10.
bool natural_less(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit((unsigned char)a[i]) && std::isdigit((unsigned char)b[j])) {
      size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit((unsigned char)a[i2])) ++i2;
      while (j2 < b.size() && std::isdigit((unsigned char)b[j2])) ++j2;
      std::string na = a.substr(i, i2 - i), nb = b.substr(j, j2 - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if ((a.size() - i) != (b.size() - j)) return a.size() - i < b.size() - j;
  return a < b;
}

class TiffStackReader : public VolumeReader {
 public:
  // Multi-page file.
  explicit TiffStackReader(const std::string& path) : path_(path), folder_(false) {
    cur_ = TiffFile(path);
    int pages = 0;
    do {
      std::string page = page_name(pages);
      PageFormat f = page_format(cur_.get(), page);
      if (pages == 0) {
        fmt_ = f;
        imagej_spacing(cur_.get(), info_.spacing);
      } else {
        check_same(f, page);
      }
      ++pages;
    } while (TIFFReadDirectory(cur_.get()));
    if (cur_.has_error())
      throw Error(path + ": corrupt TIFF directory chain: " + cur_.last_error());
    finish(pages);
    info_.metadata["format"] = "tiff";
    cur_dir_ = pages - 1;
  }

  // Folder of single-page files.
  TiffStackReader(const std::string& dir, std::vector<std::string> files)
      : path_(dir), folder_(true), files_(std::move(files)) {
    for (size_t i = 0; i < files_.size(); ++i) {
      TiffFile tf(files_[i]);
      PageFormat f = page_format(tf.get(), files_[i]);
      if (TIFFReadDirectory(tf.get()))
        throw Error(files_[i] + ": has more than one page (a folder stack takes single-page TIFFs)");
      if (i == 0) {
        fmt_ = f;
        imagej_spacing(tf.get(), info_.spacing);
      } else {
        check_same(f, files_[i]);
      }
    }
    finish(int(files_.size()));
    info_.metadata["format"] = "tiff-folder";
  }

  const VolumeInfo& info() const override { return info_; }

  void read_slices(int64_t z0, int64_t n, void* out) override {
    GL_CHECK(z0 >= 0 && n >= 0 && z0 + n <= info_.dims[2]);
    const size_t slice = size_t(fmt_.width) * fmt_.height * dtype_size(fmt_.dtype);
    for (int64_t k = 0; k < n; ++k) {
      int64_t z = z0 + k;
      void* dst = static_cast<unsigned char*>(out) + size_t(k) * slice;
      if (folder_) {
        TiffFile tf(files_[size_t(z)]);
        PageFormat f = page_format(tf.get(), files_[size_t(z)]);
        check_same(f, files_[size_t(z)]);
        read_page(tf, f, files_[size_t(z)], dst);
        continue;
      }
      std::string page = page_name(int(z));
      if (z == cur_dir_ + 1) {
        if (!TIFFReadDirectory(cur_.get()))
          throw Error(page + ": cannot read TIFF directory: " + cur_.last_error());
      } else if (z != cur_dir_) {
        if (!TIFFSetDirectory(cur_.get(), tdir_t(z)))
          throw Error(page + ": cannot read TIFF directory: " + cur_.last_error());
      }
      cur_dir_ = z;
      PageFormat f = page_format(cur_.get(), page);
      check_same(f, page);
      read_page(cur_, f, page, dst);
    }
  }

 private:
  std::string page_name(int z) const { return path_ + ": page " + std::to_string(z + 1); }

  void check_same(const PageFormat& f, const std::string& page) const {
    if (f.width != fmt_.width || f.height != fmt_.height || f.dtype != fmt_.dtype)
      throw Error(page + ": TIFF page is " + dims_text(f) + ", the first page is " + dims_text(fmt_));
  }

  void finish(int pages) {
    info_.dims = {int64_t(fmt_.width), int64_t(fmt_.height), int64_t(pages)};
    info_.dtype = fmt_.dtype;
  }

  std::string path_;
  bool folder_;
  std::vector<std::string> files_;
  PageFormat fmt_;
  VolumeInfo info_;
  TiffFile cur_;
  int64_t cur_dir_ = 0;
};

bool is_tiff_name(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  for (char& c : e) c = char(std::tolower((unsigned char)c));
  return e == ".tif" || e == ".tiff";
}

}  // namespace

std::unique_ptr<VolumeReader> open_tiff(const std::string& path, bool folder) {
  namespace fs = std::filesystem;
  if (!folder) return std::make_unique<TiffStackReader>(path);
  std::vector<std::string> names;
  std::error_code ec;
  for (auto it = fs::directory_iterator(path, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
    const fs::path& p = it->path();
    if (p.filename().string().rfind(".", 0) == 0 || !is_tiff_name(p)) continue;
    if (!it->is_regular_file(ec)) continue;
    names.push_back(p.filename().string());
  }
  if (ec) throw Error(path + ": cannot list folder: " + ec.message());
  if (names.empty()) throw Error(path + ": folder holds no .tif/.tiff files");
  std::sort(names.begin(), names.end(), natural_less);
  std::vector<std::string> files;
  for (auto& n : names) files.push_back((fs::path(path) / n).string());
  return std::make_unique<TiffStackReader>(path, std::move(files));
}

}  // namespace gridleap::readers
