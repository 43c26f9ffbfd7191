// Every SOURCE read where it lies: one store and its OME-Zarr exports (Zarr v2, and v3 sharded)
// on disk, served by nginx and uploaded to moto (S3 with SigV4). A converged render is the same
// PNG byte for byte from all nine, `info` and `extract` agree, a batch job reads a URL, and an
// `import` of a remote export gives a store whose every level equals the original's. Bad input
// over both transports (wrong secret, 403, invalid metadata, a truncated chunk, the server gone
// mid-read) fails with one line naming the URL and the problem, and writes nothing.
#include <algorithm>
#include <nlohmann/json.hpp>

#include "store/zarr_source.h"

#include "remote_servers.h"
#include "store_test_util.h"

using namespace gltest;
namespace fs = std::filesystem;

namespace {

nlohmann::json read_json(const std::string& p) { return nlohmann::json::parse(slurp(p)); }
void write_json(const std::string& p, const nlohmann::json& j) { std::ofstream(p) << j.dump(); }

// Damaged copies of the exports, each with what its error must say.
struct BadCase {
  std::string name, expect;
};
std::vector<BadCase> make_bad_copies(const TempDir& d) {
  auto copy = [&](const char* from, const std::string& to) {
    fs::copy(d.file(from), d.file(to), fs::copy_options::recursive);
    return d.file(to);
  };
  std::string p = copy("v2.ome.zarr", "nomulti.ome.zarr");
  auto attrs = read_json(p + "/.zattrs");
  attrs.erase("multiscales");
  write_json(p + "/.zattrs", attrs);
  p = copy("v2.ome.zarr", "shapes.ome.zarr");
  auto arr = read_json(p + "/1/.zarray");
  arr["shape"][2] = 48;  // level 1 wider than level 0 allows
  write_json(p + "/1/.zarray", arr);
  p = copy("v2.ome.zarr", "codec.ome.zarr");
  arr = read_json(p + "/0/.zarray");
  arr["compressor"] = {{"id", "lzma"}};
  write_json(p + "/0/.zarray", arr);
  p = copy("v3s.ome.zarr", "dtype.ome.zarr");
  arr = read_json(p + "/0/zarr.json");
  arr["data_type"] = "float64";
  write_json(p + "/0/zarr.json", arr);
  return {{"nomulti.ome.zarr", "multiscales"}, {"shapes.ome.zarr", "contradicts"},
          {"codec.ome.zarr", "0/.zarray: field 'compressor'"}, {"dtype.ome.zarr", "'float64' is not supported"}};
}

// Every chunk object of every level cut to half its length (the metadata kept), so whatever
// level a frame reads, its first chunk fails.
void truncate_every_chunk(const std::string& image) {
  int n = 0;
  for (auto& e : fs::recursive_directory_iterator(image))
    if (e.is_regular_file() && e.path().filename().string()[0] != '.' && e.path().filename() != "zarr.json") {
      fs::resize_file(e.path(), fs::file_size(e.path()) / 2);
      ++n;
    }
  GL_CHECK(n > 4);
}

// nginx and moto start once for the suite (moto takes a second or two).
class RemoteSources : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    data = new TempDir;
    store = make_test_store(*data, "vol.glstore");
    for (auto [name, args] : {std::pair{"v2", "--zarr-version 2 --chunk 16"},
                              std::pair{"v3s", "--zarr-version 3 --chunk 16 --shard 32"}}) {
      auto r = run_gridleap("export " + store + " -o " + data->file(std::string(name) + ".ome.zarr") + " " + args, *data);
      GL_CHECK(r.rc == 0);
    }
    bad = make_bad_copies(*data);
    fs::copy(data->file("v2.ome.zarr"), data->file("trunc.ome.zarr"), fs::copy_options::recursive);
    truncate_every_chunk(data->file("trunc.ome.zarr"));
    fs::create_directories(data->file("forbidden"));
    fs::copy(data->file("v3s.ome.zarr"), data->file("forbidden/v3s.ome.zarr"), fs::copy_options::recursive);
    nginx = new Nginx(data->path.string());
    std::vector<std::string> puts = {"vol.glstore=" + store};
    for (std::string name : {"v2.ome.zarr", "v3s.ome.zarr", "trunc.ome.zarr"}) puts.push_back("img/" + name + "=" + data->file(name));
    for (auto& b : bad) puts.push_back("img/" + b.name + "=" + data->file(b.name));
    moto = new Moto("lab", puts);
  }
  static void TearDownTestSuite() {
    delete moto;
    delete nginx;
    delete data;
  }
  void SetUp() override {
    if (!nginx->why_not.empty()) GTEST_SKIP() << nginx->why_not;
    if (!moto->why_not.empty()) GTEST_SKIP() << moto->why_not;
    env = moto->env(moto->secret_key);
  }
  // The nine places: {file, nginx, S3} x {store, v2 export, v3 sharded export}.
  static std::vector<std::string> sources() {
    std::vector<std::string> s;
    for (const char* name : {"vol.glstore", "v2.ome.zarr", "v3s.ome.zarr"}) {
      std::string key = std::string(name).find("zarr") != std::string::npos ? std::string("img/") + name : name;
      s.push_back(data->file(name));
      s.push_back(nginx->url(name));
      s.push_back("s3://lab/" + key);
    }
    return s;
  }
  std::string ok(const std::string& args) {
    auto r = run_gridleap(args, work, env);
    EXPECT_EQ(r.rc, 0) << args << "\n" << r.err;
    return r.out;
  }
  std::string extract(const std::string& src, int level) {
    std::string out = work.file("x.raw");
    fs::remove(out);
    ok("extract '" + src + "' --level " + std::to_string(level) + " -o " + out);
    return slurp(out);
  }
  static TempDir* data;
  static std::string store;
  static std::vector<BadCase> bad;
  static Nginx* nginx;
  static Moto* moto;
  TempDir work;
  std::vector<std::string> env;
};

TempDir* RemoteSources::data = nullptr;
std::string RemoteSources::store;
std::vector<BadCase> RemoteSources::bad;
Nginx* RemoteSources::nginx = nullptr;
Moto* RemoteSources::moto = nullptr;

}  // namespace

TEST_F(RemoteSources, ConvergedRenderIsTheSameFromEveryPlace) {
  const std::string args = " --engine reference --size 80x56 -o ";
  ok("render " + store + args + work.file("want.png"));
  const std::string want = slurp(work.file("want.png"));
  ASSERT_GT(want.size(), 100u);
  for (const std::string& src : sources()) {
    fs::remove(work.file("got.png"));
    ok("render '" + src + "'" + args + work.file("got.png"));
    EXPECT_TRUE(slurp(work.file("got.png")) == want) << src;
  }
}

TEST_F(RemoteSources, VulkanRenderOfTheShardedExportOverS3EqualsTheLocalStore) {
  const std::string args = " --engine vulkan --size 80x56 -o ";
  ok("render " + store + args + work.file("want.png"));
  ok("render s3://lab/img/v3s.ome.zarr" + args + work.file("got.png"));
  EXPECT_TRUE(slurp(work.file("got.png")) == slurp(work.file("want.png")));
}

TEST_F(RemoteSources, InfoAndExtractAgreeWithTheLocalCopies) {
  for (const char* name : {"v2.ome.zarr", "v3s.ome.zarr"}) {
    SCOPED_TRACE(name);
    auto local = nlohmann::json::parse(ok("info " + data->file(name)));
    for (std::string url : {nginx->url(name), "s3://lab/img/" + std::string(name)}) {
      auto remote = nlohmann::json::parse(ok("info " + url));
      EXPECT_EQ(remote["source"], url);
      for (auto* j : {&local, &remote}) j->erase("source");
      EXPECT_EQ(remote, local) << url;
    }
  }
  const std::string box = " --level 1 --box 3,5,7,29,31,30 -o ";
  ok("extract " + store + box + work.file("want.raw"));
  ok("extract s3://lab/img/v2.ome.zarr" + box + work.file("s3.raw"));
  ok("extract " + nginx->url("v3s.ome.zarr") + box + work.file("http.raw"));
  EXPECT_FALSE(slurp(work.file("want.raw")).empty());
  EXPECT_TRUE(slurp(work.file("s3.raw")) == slurp(work.file("want.raw")));
  EXPECT_TRUE(slurp(work.file("http.raw")) == slurp(work.file("want.raw")));
}

TEST_F(RemoteSources, ImportOfARemoteExportEqualsTheOriginalAtEveryLevel) {
  const size_t levels = nlohmann::json::parse(ok("info " + store))["levels"].size();
  ASSERT_GE(levels, 3u);
  for (std::string url : {nginx->url("v2.ome.zarr"), std::string("s3://lab/img/v3s.ome.zarr")}) {
    SCOPED_TRACE(url);
    std::string back = work.file("back.glstore");
    fs::remove(back);
    ok("import " + url + " -q --brick 16 -o " + back);
    ASSERT_EQ(nlohmann::json::parse(ok("info " + back))["levels"].size(), levels);
    for (int L = 0; L < int(levels); ++L) {
      std::string want = extract(store, L);
      ASSERT_FALSE(want.empty());
      EXPECT_TRUE(extract(back, L) == want) << "level " << L;
    }
  }
}

TEST_F(RemoteSources, BatchJobReadsItsDatasetByUrl) {
  auto job = [&](const std::string& dataset, const std::string& name) {
    nlohmann::json j = {{"dataset", dataset}, {"width", 48}, {"height", 32}, {"format", "png"},
                        {"options", {{"engine", "reference"}, {"threads", 2}}},
                        {"camera_path", {{"orbit", {{"frames", 2}, {"axis", {0, 0, 1}}, {"elevation", 20}, {"distance", 2.2}}}}}};
    std::ofstream(work.file(name + ".json")) << j.dump();
    ok("batch " + work.file(name + ".json") + " -o " + work.file(name));
  };
  job(store, "local");
  job(nginx->url("v3s.ome.zarr"), "http");
  job("s3://lab/vol.glstore", "s3");
  for (const char* f : {"frame_00000.png", "frame_00001.png"}) {
    std::string want = slurp(work.path / "local" / f);
    ASSERT_FALSE(want.empty()) << f;
    EXPECT_TRUE(slurp(work.path / "http" / f) == want) << f;
    EXPECT_TRUE(slurp(work.path / "s3" / f) == want) << f;
  }
}

// Each bad input through `render` and `import` (an OME-Zarr) or `info` (a store, which import
// does not take): exit status 1, one line on stderr naming the location and the problem, never
// a credential, and no output file (nor a partial one).
class RemoteBadInput : public RemoteSources {
 protected:
  void expect_refused(const std::string& src, const std::string& expect, const std::vector<std::string>& with_env) {
    SCOPED_TRACE(src);
    const bool zarr = src.find(".ome.zarr") != std::string::npos;
    for (std::string cmd : {"render '" + src + "' --engine reference --size 32x24 -o " + work.file("out.png"),
                            zarr ? "import '" + src + "' -q -o " + work.file("out.glstore") : "info '" + src + "'"}) {
      auto r = run_gridleap(cmd, work, with_env);
      EXPECT_EQ(r.rc, 1) << cmd << "\n" << r.err;
      EXPECT_NE(r.err.find(expect), std::string::npos) << r.err;
      EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
      EXPECT_EQ(r.err.find(moto->secret_key), std::string::npos) << r.err;
    }
    for (auto& e : fs::directory_iterator(work.path))
      EXPECT_EQ(e.path().filename().string().rfind("out", 0), std::string::npos) << e.path();
  }
};

TEST_F(RemoteBadInput, WrongSecretAndForbiddenAreRefused) {
  const std::string wrong = "not-the-secret-0123456789";
  for (const char* key : {"img/v3s.ome.zarr", "img/v2.ome.zarr", "vol.glstore"})
    expect_refused("s3://lab/" + std::string(key), "HTTP 403 Forbidden: SignatureDoesNotMatch", moto->env(wrong));
  expect_refused(nginx->url("forbidden/v3s.ome.zarr"), nginx->url("forbidden/v3s.ome.zarr") + "/zarr.json: HTTP 403 Forbidden", env);
}

TEST_F(RemoteBadInput, InvalidMetadataNamesTheObjectAndTheField) {
  for (auto& b : bad) {
    expect_refused(nginx->url(b.name), b.expect, env);
    expect_refused("s3://lab/img/" + b.name, b.expect, env);
  }
  auto r = run_gridleap("info " + nginx->url("codec.ome.zarr"), work);
  EXPECT_EQ(r.err, "gridleap info: " + nginx->url("codec.ome.zarr") +
                       "/0/.zarray: field 'compressor': unknown compressor 'lzma'\n");
}

TEST_F(RemoteBadInput, TruncatedChunkFailsTheFrameNamingTheChunk) {
  // The message names a chunk's own URL: the image's, then the level's path and the chunk's.
  for (std::string url : {nginx->url("trunc.ome.zarr"), std::string("s3://lab/img/trunc.ome.zarr")}) {
    auto r = run_gridleap("render " + url + " --engine reference --size 32x24 -o " + work.file("out.png"), work, env);
    std::string named;
    for (const char* level : {"/0/", "/1/", "/2/"})
      if (r.err.find(url + level) != std::string::npos) named = url + level;
    EXPECT_FALSE(named.empty()) << r.err;
    // An adaptive render and an import meet different levels' chunks first: both name one.
    expect_refused(url, url + "/", env);
    expect_refused(url, "corrupt or truncated", env);
  }
}

TEST(RemoteServerDown, MidReadRetriesThenFailsNamingTheChunk) {
  TempDir data;
  std::string store = make_test_store(data, "vol.glstore");
  auto r = run_gridleap("export " + store + " -o " + data.file("v.ome.zarr") + " --zarr-version 3 --chunk 16 --shard 32", data);
  ASSERT_EQ(r.rc, 0) << r.err;
  Nginx nginx(data.path.string());
  if (!nginx.why_not.empty()) GTEST_SKIP() << nginx.why_not;
  gridleap::ZarrSource src(nginx.url("v.ome.zarr"), 64 << 20);
  std::vector<uint8_t> brick(16 * 16 * 16);
  src.read_brick(2, {0, 0, 0}, 16, 0, brick.data());
  nginx.proc.stop();
  std::string err = error_of([&] { src.read_brick(0, {3, 3, 3}, 16, 0, brick.data()); });
  EXPECT_EQ(err.rfind(nginx.url("v.ome.zarr/0/c/1/1/1") + ": Couldn't connect to server", 0), 0u) << err;
  EXPECT_NE(err.find("after 4 attempts"), std::string::npos) << err;
  EXPECT_GE(src.cache_stats().fetch_retries, 3u);  // 3 for each request that failed
}

// What telling a remote image from a .glstore read is not read again by the source: one
// request for the root metadata, and one for each level's, however the image is opened.
TEST_F(RemoteSources, OpeningAnImageReadsEachMetadataObjectOnce) {
  size_t root = nginx->requests_for("v3s.ome.zarr/zarr.json"), lv = nginx->requests_for("v3s.ome.zarr/0/zarr.json");
  auto src = open_source(nginx->url("v3s.ome.zarr"), 64 << 20);
  EXPECT_EQ(src->info().levels.size(), ZarrSource(data->file("v3s.ome.zarr"), 64 << 20).info().levels.size());
  EXPECT_EQ(nginx->requests_for("v3s.ome.zarr/zarr.json") - root, 1u);
  EXPECT_EQ(nginx->requests_for("v3s.ome.zarr/0/zarr.json") - lv, 1u);
  // A v2 image answers the probe for zarr.json with 404, then .zattrs: each asked once.
  size_t z3 = nginx->requests_for("v2.ome.zarr/zarr.json"), za = nginx->requests_for("v2.ome.zarr/.zattrs");
  open_source(nginx->url("v2.ome.zarr"), 64 << 20);
  EXPECT_EQ(nginx->requests_for("v2.ome.zarr/zarr.json") - z3, 1u);
  EXPECT_EQ(nginx->requests_for("v2.ome.zarr/.zattrs") - za, 1u);
}

TEST_F(RemoteSources, FetchAheadBringsAnImagesChunksTogetherAndTheReadsFetchNoMore) {
  for (const char* name : {"v2.ome.zarr", "v3s.ome.zarr"}) {
    SCOPED_TRACE(name);
    ZarrSource remote(nginx->url(name), 64 << 20), local(data->file(name), 64 << 20);
    // Every render brick of 16 (2 ghosts) of level 0: each touches several chunks of 16.
    std::vector<std::pair<int, Dims3>> list;
    Dims3 g = brick_grid(remote.info().levels[0].dims, 16);
    for (int64_t z = 0; z < g[2]; ++z)
      for (int64_t y = 0; y < g[1]; ++y)
        for (int64_t x = 0; x < g[0]; ++x) list.push_back({0, {x, y, z}});
    uint64_t before = remote.cache_stats().fetch_requests;
    remote.fetch_ahead(list, 16, 2);
    CacheStats ahead = remote.cache_stats();
    const uint64_t chunks = ahead.misses;
    EXPECT_GT(chunks, 8u);
    EXPECT_GE(ahead.fetch_requests - before, 1u);
    // Sharded: a shard's chunks come in coalesced ranges, not one request each.
    if (std::string(name) == "v3s.ome.zarr") {
      EXPECT_LT(ahead.fetch_requests - before, chunks);
    }
    std::vector<uint8_t> a(20 * 20 * 20 * 4), b(a.size());
    for (auto& [level, bk] : list) {
      remote.read_brick(level, bk, 16, 2, a.data());
      local.read_brick(level, bk, 16, 2, b.data());
      ASSERT_EQ(a, b);
    }
    EXPECT_EQ(remote.cache_stats().fetch_requests, ahead.fetch_requests);  // every chunk was there
    EXPECT_EQ(remote.cache_stats().misses, chunks);
  }
}
