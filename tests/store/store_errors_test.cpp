#include <fstream>

#include "store/importer.h"
#include "store/store.h"
#include "store_test_util.h"

using namespace gridleap;
using namespace gltest;

namespace {

std::string make_store(const TempDir& dir, const char* name = "s.glstore") {
  Vol v = random_volume(DType::U16, {40, 30, 20}, 9);
  MemReader reader(v);
  ImportOptions o;
  o.brick = 16;
  o.progress = false;
  std::string path = dir.file(name);
  import_volume(reader, o, path);
  return path;
}

void flip_byte(const std::string& path, uint64_t off) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(std::streamoff(off));
  char c;
  f.read(&c, 1);
  c = char(c ^ 0x5a);
  f.seekp(std::streamoff(off));
  f.write(&c, 1);
}

std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(StoreErrors, CorruptBrickIsAChecksumError) {
  TempDir dir;
  std::string path = make_store(dir);
  uint64_t off;
  {
    Store s(path);
    auto& e = s.entry(0, {1, 0, 1});
    off = e.offset + e.csize / 2;
  }
  flip_byte(path, off);
  auto src = open_source(path);
  std::vector<uint16_t> buf(40 * 30 * 20);
  std::string msg = error_of([&] { src->read_box(0, {0, 0, 0}, {40, 30, 20}, buf.data()); });
  EXPECT_EQ(msg, path + ": brick (level 0, 1,0,1) checksum mismatch");
  // Bricks elsewhere still read.
  EXPECT_NO_THROW(src->read_box(0, {0, 0, 0}, {16, 16, 16}, buf.data()));
}

TEST(StoreErrors, TruncatedIndexNamesTheFile) {
  TempDir dir;
  std::string path = make_store(dir);
  auto size = std::filesystem::file_size(path);
  for (uint64_t cut : {uint64_t(1), uint64_t(60), size / 2, size - 10}) {
    std::filesystem::copy_file(path, dir.file("t.glstore"), std::filesystem::copy_options::overwrite_existing);
    std::filesystem::resize_file(dir.file("t.glstore"), size - cut);
    std::string msg = error_of([&] { open_source(dir.file("t.glstore")); });
    EXPECT_NE(msg.find(dir.file("t.glstore") + ": "), std::string::npos) << msg;
    EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  }
}

TEST(StoreErrors, CorruptIndexAndHeaderAreDetected) {
  TempDir dir;
  std::string path = make_store(dir);
  auto size = std::filesystem::file_size(path);
  std::filesystem::copy_file(path, dir.file("i.glstore"));
  flip_byte(dir.file("i.glstore"), size - store::kFooterBytes - 20);
  EXPECT_EQ(error_of([&] { open_source(dir.file("i.glstore")); }), dir.file("i.glstore") + ": index checksum mismatch");
  std::filesystem::copy_file(path, dir.file("h.glstore"));
  flip_byte(dir.file("h.glstore"), store::kPreludeBytes + 5);
  EXPECT_EQ(error_of([&] { open_source(dir.file("h.glstore")); }), dir.file("h.glstore") + ": header checksum mismatch");
  std::filesystem::copy_file(path, dir.file("m.glstore"));
  flip_byte(dir.file("m.glstore"), 0);
  EXPECT_EQ(error_of([&] { open_source(dir.file("m.glstore")); }),
            dir.file("m.glstore") + ": not a gridleap store (bad magic)");
}

TEST(StoreErrors, MissingFileAndNotAStore) {
  TempDir dir;
  std::string msg = error_of([&] { open_source(dir.file("nope.glstore")); });
  EXPECT_EQ(msg.rfind(dir.file("nope.glstore") + ": cannot open store", 0), 0u) << msg;
  { std::ofstream(dir.file("tiny.glstore")) << "hello"; }
  msg = error_of([&] { open_source(dir.file("tiny.glstore")); });
  EXPECT_EQ(msg.rfind(dir.file("tiny.glstore") + ": truncated", 0), 0u) << msg;
  msg = error_of([&] { open_source(dir.path.string()); });
  EXPECT_NE(msg.find("directory"), std::string::npos) << msg;
}
