#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "store/object_store.h"
#include "store/object_store_remote.h"

namespace gridleap {
namespace {

// A file, or a folder whose keys are relative paths below it.
class FileObjectStore final : public ObjectStore {
 public:
  // A root that is a file (a .glstore) stays open: its readers ask for many ranges of it, and
  // one open() per range would cost as much as a small read.
  explicit FileObjectStore(std::string root) : root_(std::move(root)) {
    struct stat st{};
    if (::stat(root_.c_str(), &st) == 0 && S_ISREG(st.st_mode)) root_fd_ = ::open(root_.c_str(), O_RDONLY | O_CLOEXEC);
  }
  ~FileObjectStore() override {
    if (root_fd_ >= 0) ::close(root_fd_);
  }
  FileObjectStore(const FileObjectStore&) = delete;
  FileObjectStore& operator=(const FileObjectStore&) = delete;

  std::optional<std::vector<uint8_t>> get(const std::string& key) override {
    int fd = open_fd(key, true);
    if (fd < 0) return std::nullopt;
    struct stat st{};
    if (::fstat(fd, &st) != 0) {
      ::close(fd);
      throw Error(url(key) + ": stat failed: " + std::strerror(errno));
    }
    std::vector<uint8_t> out(size_t(st.st_size));
    try {
      read_at(fd, out.data(), out.size(), 0, key);
    } catch (...) {
      ::close(fd);
      throw;
    }
    ::close(fd);
    return out;
  }

  std::vector<uint8_t> get_range(const std::string& key, uint64_t offset, uint64_t length) override {
    std::vector<uint8_t> out(length);
    if (key.empty() && root_fd_ >= 0) {
      read_at(root_fd_, out.data(), out.size(), offset, key);
      return out;
    }
    int fd = open_fd(key, false);
    try {
      read_at(fd, out.data(), out.size(), offset, key);
    } catch (...) {
      ::close(fd);
      throw;
    }
    ::close(fd);
    return out;
  }

  uint64_t size(const std::string& key) override {
    struct stat st{};
    if (::stat(path(key).c_str(), &st) != 0) throw Error(url(key) + ": " + std::strerror(errno));
    return uint64_t(st.st_size);
  }

  std::string url(const std::string& key) const override { return path(key); }

 private:
  std::string path(const std::string& key) const { return key.empty() ? root_ : root_ + "/" + key; }

  // -1 when missing and missing_ok; Error otherwise.
  int open_fd(const std::string& key, bool missing_ok) const {
    int fd = ::open(path(key).c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
      if (missing_ok && errno == ENOENT) return -1;
      throw Error(url(key) + ": cannot open: " + std::strerror(errno));
    }
    return fd;
  }

  void read_at(int fd, uint8_t* p, size_t n, uint64_t off, const std::string& key) const {
    while (n > 0) {
      ssize_t r = ::pread(fd, p, n, off_t(off));
      if (r < 0) {
        if (errno == EINTR) continue;
        throw Error(url(key) + ": read failed: " + std::strerror(errno));
      }
      if (r == 0) throw Error(url(key) + ": truncated (unexpected end of file)");
      p += r;
      n -= size_t(r);
      off += uint64_t(r);
    }
  }

  std::string root_;
  int root_fd_ = -1;
};

}  // namespace

bool is_remote_url(const std::string& spec) {
  return spec.rfind("http://", 0) == 0 || spec.rfind("https://", 0) == 0 || spec.rfind("s3://", 0) == 0;
}

std::unique_ptr<ObjectStore> open_object_store(const std::string& url) {
  if (url.rfind("http://", 0) == 0 || url.rfind("https://", 0) == 0) return open_http_store(url);
  if (url.rfind("s3://", 0) == 0) return open_s3_store(url);
  std::string p = url.rfind("file://", 0) == 0 ? url.substr(7) : url;
  if (p.find("://") != std::string::npos) throw UsageError(url + ": unknown URL scheme (file, http, https, s3)");
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  return std::make_unique<FileObjectStore>(p);
}

}  // namespace gridleap
