#include "image/encode.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "core/error.h"

namespace gridleap {

ImageFormat parse_image_format(const std::string& name_or_path) {
  std::string s = name_or_path;
  auto dot = s.find_last_of('.');
  auto slash = s.find_last_of('/');
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) s = s.substr(dot + 1);
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  if (s == "png") return ImageFormat::Png;
  if (s == "jpg" || s == "jpeg") return ImageFormat::Jpeg;
  if (s == "exr") return ImageFormat::Exr;
  throw UsageError("'" + name_or_path + "': unknown image format (expected png, jpg/jpeg or exr)");
}

std::vector<uint8_t> encode_image(const ImageRGBA& img, ImageFormat f, const float background[3],
                                  int quality, const ExrExtras& extras) {
  switch (f) {
    case ImageFormat::Png: return encode_png(img, background);
    case ImageFormat::Jpeg: return encode_jpeg(img, background, quality);
    case ImageFormat::Exr: return encode_exr(img, extras);
  }
  throw UsageError("image format: unknown");
}

namespace {

std::string sys_error(const std::string& path, const char* what) {
  return path + ": " + what + ": " + std::strerror(errno);
}

}  // namespace

void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes) {
  namespace fs = std::filesystem;
  fs::path target(path);
  fs::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  // The temporary lives beside the target so the rename stays on one file system.
  std::string tmpl = (dir / ("." + target.filename().string() + ".tmp.XXXXXX")).string();
  std::vector<char> name(tmpl.begin(), tmpl.end());
  name.push_back('\0');
  int fd = ::mkstemp(name.data());
  if (fd < 0) throw Error(sys_error(path, "cannot create a temporary file"));
  std::string tmp(name.data());
  auto fail = [&](const char* what) {
    std::string msg = sys_error(path, what);
    ::close(fd);
    ::unlink(tmp.c_str());
    throw Error(msg);
  };
  if (::fchmod(fd, 0644) != 0) fail("cannot set permissions");
  size_t off = 0;
  while (off < bytes.size()) {
    ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("write failed");
    }
    off += size_t(n);
  }
  if (::fsync(fd) != 0) fail("fsync failed");
  if (::close(fd) != 0) {
    std::string msg = sys_error(path, "close failed");
    ::unlink(tmp.c_str());
    throw Error(msg);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    std::string msg = sys_error(path, "rename failed");
    ::unlink(tmp.c_str());
    throw Error(msg);
  }
  // Make the rename itself durable.
  int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

}  // namespace gridleap
