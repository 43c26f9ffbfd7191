#pragma once
// Shared machinery of the input readers (volume_reader.cpp and reader_*.cpp); not an interface
// for other libraries.
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "store/volume_reader.h"

namespace gridleap::readers {

// A forward-only source of bytes: the voxel data of one input, already positioned at its first
// voxel. read() returns fewer bytes than asked only at the end of the data.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  virtual size_t read(void* dst, size_t n) = 0;
  // Skips n bytes forward; the default reads them into a small scratch buffer (gzip streams).
  virtual void skip(uint64_t n);
};

// Plain file from byte offset `offset`; skip() seeks. Throws Error naming the file.
std::unique_ptr<ByteSource> open_file_source(const std::string& path, uint64_t offset);
// gzip stream from the compressed file's byte offset `offset` (attached NRRD gzip data).
std::unique_ptr<ByteSource> open_gzip_source(const std::string& path, uint64_t offset);

// How stored elements become the voxels read_slices returns.
enum class Convert { None, I32ToF32, F64ToF32 };

struct StreamLayout {
  std::string path;            // named in errors (the file holding the data)
  VolumeInfo info;             // what info() reports; info.dtype is the output dtype
  size_t stored_size = 0;      // bytes per element as stored
  bool swap = false;           // stored byte order differs from the host
  Convert convert = Convert::None;
  uint64_t skip = 0;           // bytes to drop from the source before the first voxel
};

// A reader over one sequential byte stream. Forward jumps skip, backward jumps reopen the
// stream through `open` (the import reads strictly forward, so that is never paid there).
class StreamReader : public VolumeReader {
 public:
  StreamReader(StreamLayout layout, std::function<std::unique_ptr<ByteSource>()> open);
  const VolumeInfo& info() const override { return layout_.info; }
  void read_slices(int64_t z0, int64_t n, void* out) override;

 private:
  void restart();
  StreamLayout layout_;
  std::function<std::unique_ptr<ByteSource>()> open_;
  std::unique_ptr<ByteSource> src_;
  uint64_t pos_ = 0;  // bytes of voxel data consumed
  std::vector<unsigned char> scratch_;
};

void byte_swap(void* data, size_t count, size_t elem_size);
bool host_is_big_endian();
// Size of a regular file; throws Error naming it when it cannot be read.
uint64_t file_size_of(const std::string& path);

std::unique_ptr<VolumeReader> open_raw(const std::string& path, const RawOptions& raw);
std::unique_ptr<VolumeReader> open_nrrd(const std::string& path);
std::unique_ptr<VolumeReader> open_nifti(const std::string& path);
// `path` is a multi-page file or a folder of single-page files.
std::unique_ptr<VolumeReader> open_tiff(const std::string& path, bool folder);

}  // namespace gridleap::readers
