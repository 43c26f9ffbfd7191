// The catalog: a data folder's datasets told by content (stores without the .glstore name,
// OME-Zarr folders; junk, partial outputs and hidden files left out), a catalog file (ids to
// sources, channel and time, default TF, checked against its schema, errors naming the field),
// and what clients see: ids, never the paths or URLs, in descriptions and in errors. Through a
// live server: the dataset list, a default TF applied, a corrupt chunk failing one frame (named
// by the dataset and the chunk's key) and a remote source's server going down mid-stream
// (retries, then an error) while the session and the server go on; transport figures in the
// stream's stats and /metrics.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <fstream>

#include "client.h"
#include "core/error.h"
#include "core/tf.h"
#include "net/catalog.h"
#include "store/importer.h"
#include "store/remote_servers.h"
#include "store/zarr_writer.h"

using namespace gridleap;
using namespace gridleap::test;
namespace fs = std::filesystem;

namespace {

const char* kSpec = "procedural:mandelbulb?size=32";

struct Folder {
  fs::path path;
  Folder() {
    std::string t = (fs::temp_directory_path() / "gridleap-catalog-XXXXXX").string();
    if (!::mkdtemp(t.data())) throw std::runtime_error("mkdtemp");
    path = t;
  }
  ~Folder() { fs::remove_all(path); }
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

void make_store(const std::string& out) {
  ImportOptions o;
  o.brick = 16;
  o.threads = 2;
  o.progress = false;
  import_volume(kSpec, RawOptions{}, o, out);
}

void make_zarr(const std::string& out, int version) {
  auto src = open_source(kSpec, 16 << 20);
  ZarrWriteOptions o;
  o.zarr_version = version;
  o.chunk = 16;
  write_ome_zarr(*src, out, o);
}

void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

// Every voxel of level 0.
std::vector<uint8_t> voxels(BrickSource& s) {
  const Dims3 d = s.info().dims;
  std::vector<uint8_t> v(size_t(d[0] * d[1] * d[2]) * dtype_size(s.info().dtype));
  s.read_box(0, {0, 0, 0}, d, v.data());
  return v;
}

}  // namespace

TEST(Catalog, DataFolderListsStoresAndOmeZarrByContentNotByName) {
  Folder f;
  make_store(f / "vol.glstore");
  make_store(f / "plain");  // imported with -o plain
  make_zarr(f / "img.ome.zarr", 3);
  make_zarr(f / "zimg", 2);
  write(f / "notes.txt", "not a dataset");
  write(f / "fake.glstore", "GLSTORX this is text");
  fs::copy_file(f / "vol.glstore", f / "next.glstore.123.partial");
  fs::copy_file(f / "vol.glstore", f / ".hidden");
  fs::create_directories(f / "empty");
  fs::create_directories(f / "group.zarr");
  write(f / "group.zarr/.zgroup", "{\"zarr_format\": 2}");  // a Zarr group that is no image: listed, fails to open

  EXPECT_EQ(net::data_entry_kind(f / "plain"), "store");
  EXPECT_EQ(net::data_entry_kind(f / "zimg"), "ome-zarr");
  EXPECT_EQ(net::data_entry_kind(f / "fake.glstore"), "");
  EXPECT_EQ(net::data_entry_kind(f / "empty"), "");

  net::Catalog cat(f.path.string(), {}, 16 << 20);
  EXPECT_EQ(cat.ids(), (std::vector<std::string>{"group", "img", "plain", "vol", "zimg"}));
  auto want = voxels(*open_source(kSpec, 16 << 20));
  for (const char* id : {"img", "plain", "vol", "zimg"}) {
    SCOPED_TRACE(id);
    auto j = cat.describe(id);
    EXPECT_EQ(j["id"], id);
    EXPECT_EQ(j["kind"], std::string(id).find("img") != std::string::npos ? "ome-zarr" : "store");
    EXPECT_EQ(j["dims"], (nlohmann::json{32, 32, 32}));
    EXPECT_EQ(j.dump().find(f.path.string()), std::string::npos) << j.dump();
    EXPECT_EQ(voxels(*cat.source(id)), want);
  }
  std::string err = error_of([&] { cat.source("group"); });
  EXPECT_EQ(err.rfind("dataset 'group'", 0), 0u) << err;
  EXPECT_EQ(err.find(f.path.string()), std::string::npos) << err;
  // A store that goes away leaves the list.
  fs::remove(f / "plain");
  auto ids = cat.ids();
  EXPECT_EQ(std::count(ids.begin(), ids.end(), "plain"), 0);
}

TEST(Catalog, CatalogFileMapsIdsToSourcesWithChannelAndDefaultTf) {
  Folder f;
  fs::create_directories(f / "stores");
  make_store(f / "stores/vol.glstore");
  make_zarr(f / "img.ome.zarr", 3);
  make_store(f / "img.glstore");  // in the data folder too: the catalog file's "img" wins
  nlohmann::json tf = {{"colors", {{0, 1, 0, 0, }, {1, 0, 0, 1}}}, {"opacity", {{0, 0}, {1, 0.5}}}};
  write(f / "catalog.json", nlohmann::json{{"datasets",
                                            {{"brain", {{"source", "stores/vol.glstore"}, {"tf", tf}, {"title", "A brain"}}},
                                             {"img", {{"source", f / "img.ome.zarr"}, {"channel", 0}, {"time", 0}}},
                                             {"bulb", {{"source", kSpec}}}}}}
                                .dump());
  net::Catalog cat(f.path.string(), {}, 16 << 20, f / "catalog.json");
  EXPECT_EQ(cat.ids(), (std::vector<std::string>{"brain", "bulb", "img"}));
  auto brain = cat.describe("brain");
  EXPECT_EQ(brain["kind"], "store");
  EXPECT_EQ(brain["title"], "A brain");
  EXPECT_EQ(brain["tf"], tf);
  ASSERT_TRUE(cat.default_tf("brain"));
  EXPECT_EQ(tf_to_json(*cat.default_tf("brain")), tf_to_json(tf_from_json(tf)));
  EXPECT_FALSE(cat.default_tf("img"));
  EXPECT_EQ(cat.describe("img")["kind"], "ome-zarr");
  EXPECT_EQ(cat.describe("bulb")["kind"], "procedural");
  auto want = voxels(*open_source(kSpec, 16 << 20));
  for (const char* id : {"brain", "img", "bulb"}) {
    EXPECT_EQ(voxels(*cat.source(id)), want) << id;
    EXPECT_EQ(cat.describe(id).dump().find(f.path.string()), std::string::npos) << id;
  }
}

TEST(Catalog, BadCatalogFilesAreUsageErrorsNamingTheField) {
  Folder f;
  const std::string file = f / "c.json";
  auto err = [&](const std::string& text) {
    write(file, text);
    return error_of([&] { net::Catalog cat("", {kSpec}, 16 << 20, file); });
  };
  const std::string pre = "--catalog: " + file + ": ";
  EXPECT_EQ(err("{oops").rfind(pre + "not valid JSON", 0), 0u) << err("{oops");
  std::string e = err(R"({"datasets": {"a": {"channel": 1}}})");
  EXPECT_EQ(e.rfind(pre, 0), 0u) << e;
  EXPECT_NE(e.find("source"), std::string::npos) << e;
  e = err(R"({"datasets": {"../etc": {"source": "x.glstore"}}})");
  EXPECT_EQ(e.rfind(pre, 0), 0u) << e;
  e = err(R"({"datasets": {"a": {"source": "x.glstore", "secret": "s"}}})");
  EXPECT_EQ(e.rfind(pre + "[datasets][a]: ", 0), 0u) << e;
  EXPECT_NE(e.find("'secret'"), std::string::npos) << e;
  e = err(R"({"datasets": {"a": {"source": "x.glstore", "channel": -1}}})");
  EXPECT_EQ(e.rfind(pre + "[datasets][a][channel]: ", 0), 0u) << e;
  e = err(R"({"datasets": {"a": {"source": "x.glstore", "tf": {"colors": [[0.5,0,0,0],[0.2,1,1,1]], "opacity": [[0,0],[1,1]]}}}})");
  EXPECT_EQ(e.rfind(pre + "datasets.a.tf", 0), 0u) << e;
  e = err(R"({"datasets": {"mandelbulb": {"source": "x.glstore"}}})");
  EXPECT_EQ(e, pre + "datasets.mandelbulb: the id is taken by a --procedural dataset");
  EXPECT_EQ(error_of([&] { net::Catalog cat("", {}, 1, f / "missing.json"); }),
            "--catalog: cannot read '" + (f / "missing.json") + "'");
  write(file, "[]");
  EXPECT_THROW(net::Catalog("", {}, 1, file), UsageError);
}

TEST(Catalog, ErrorsNameTheIdNeverWhereTheDataLie) {
  Folder f;
  make_store(f / "vol.glstore");
  fs::create_directories(f / "broken.ome.zarr");
  write(f / "broken.ome.zarr/zarr.json", R"({"zarr_format": 3, "node_type": "group", "attributes": {}})");
  ::setenv("GRIDLEAP_HTTP_ATTEMPTS", "1", 1);
  write(f / "c.json", nlohmann::json{{"datasets",
                                      {{"gone", {{"source", "http://reader:pw123@127.0.0.1:9/lab/x.glstore"}}},
                                       {"broken", {{"source", f / "broken.ome.zarr"}}},
                                       {"sel", {{"source", f / "vol.glstore"}, {"channel", 1}}}}}}
                          .dump());
  net::Catalog cat("", {}, 16 << 20, f / "c.json");
  std::string e = error_of([&] { cat.source("gone"); });
  ::unsetenv("GRIDLEAP_HTTP_ATTEMPTS");
  EXPECT_EQ(e.rfind("dataset 'gone': ", 0), 0u) << e;
  for (const char* leak : {"127.0.0.1", "pw123", "reader", "lab/x"}) EXPECT_EQ(e.find(leak), std::string::npos) << e;
  EXPECT_EQ(cat.public_message("gone", "http://127.0.0.1:9/lab/x.glstore: Couldn't resolve host name (Could not resolve "
                                       "host: lab.s3.example.org) after 4 attempts (HTTP 503 Slow Down)"),
            "dataset 'gone': Couldn't resolve host name after 4 attempts (HTTP 503 Slow Down)");
  e = error_of([&] { cat.source("broken"); });
  EXPECT_EQ(e.rfind("dataset 'broken', object zarr.json: ", 0), 0u) << e;
  EXPECT_EQ(e.find(f.path.string()), std::string::npos) << e;
  e = error_of([&] { cat.source("sel"); });
  EXPECT_EQ(e, "dataset 'sel': channel and time select within an OME-Zarr image, and this is none");
  EXPECT_EQ(cat.public_message("sel", "x"), "x");
  EXPECT_EQ(cat.public_message("sel", f / "vol.glstore" + "/k: bad"), "dataset 'sel', object k: bad");
}

namespace {

// A live server whose data folder holds an OME-Zarr export with every chunk truncated, and a
// catalog file naming a Mandelbulb store "brain" with a default TF.
class CatalogServer : public ::testing::Test {
 protected:
  void SetUp() override {
    make_zarr(f / "bad.ome.zarr", 2);
    int chunks = 0;
    for (auto& e : fs::recursive_directory_iterator(f / "bad.ome.zarr"))
      if (e.is_regular_file() && e.path().filename().string()[0] != '.') {
        fs::resize_file(e.path(), fs::file_size(e.path()) / 2);
        ++chunks;
      }
    ASSERT_GT(chunks, 4);
    make_store(f / "bulb.glstore");
    write(f / "c.json", nlohmann::json{{"datasets", {{"brain", {{"source", f / "bulb.glstore"}, {"tf", tf_json}}}}}}.dump());
    auto cfg = test_config();
    cfg.data_dir = (f / "data");
    fs::create_directories(cfg.data_dir);
    fs::rename(f / "bad.ome.zarr", f / "data/bad.ome.zarr");
    cfg.catalog_file = f / "c.json";
    server = std::make_unique<net::Server>(cfg);
    server->start();
    port = server->port();
  }
  Folder f;
  nlohmann::json tf_json = {{"colors", {{0, 0.2, 0.4, 1}, {1, 1, 0.8, 0.3}}}, {"opacity", {{0, 0}, {0.3, 0.05}, {1, 0.9}}}};
  std::unique_ptr<net::Server> server;
  uint16_t port = 0;
};

}  // namespace

TEST_F(CatalogServer, ClientsSeeIdsOnlyAndTheDefaultTfApplies) {
  auto list = http_get(port, "/api/v1/datasets");
  ASSERT_EQ(list.status, 200);
  EXPECT_EQ(list.body.find(f.path.string()), std::string::npos) << list.body;
  std::vector<std::string> ids;
  for (auto& d : list.parse()) ids.push_back(d["id"]);
  EXPECT_EQ(ids, (std::vector<std::string>{"bad", "brain", "mandelbulb", "marschner-lobb"}));
  nlohmann::json req = {{"dataset", "brain"}, {"width", 32}, {"height", 24}, {"format", "png"}};
  auto implicit = http_request(port, http::verb::post, "/api/v1/render", req.dump());
  req["tf"] = tf_json;
  auto explicit_tf = http_request(port, http::verb::post, "/api/v1/render", req.dump());
  req["tf"] = tf_to_json(default_tf());
  auto grey = http_request(port, http::verb::post, "/api/v1/render", req.dump());
  ASSERT_EQ(implicit.status, 200) << implicit.body;
  EXPECT_EQ(implicit.body, explicit_tf.body);
  EXPECT_NE(implicit.body, grey.body);
}

TEST_F(CatalogServer, CorruptChunkFailsTheFrameNamingItAndTheSessionGoesOn) {
  nlohmann::json req = {{"dataset", "bad"}, {"width", 32}, {"height", 24}};
  auto r = http_request(port, http::verb::post, "/api/v1/render", req.dump());
  EXPECT_EQ(r.status, 500) << r.body;
  EXPECT_NE(r.body.find("render failed: dataset 'bad', object "), std::string::npos) << r.body;
  EXPECT_EQ(r.body.find(f.path.string()), std::string::npos) << r.body;

  StreamClient c(port);
  c.start("bad", 24, 24);
  auto e = c.expect_error("render_failed");
  std::string msg = e.j.value("message", "");
  EXPECT_EQ(msg.rfind("frame failed: dataset 'bad', object ", 0), 0u) << e.j.dump();
  EXPECT_EQ(msg.find(f.path.string()), std::string::npos) << msg;
  c.send({{"type", "open"}, {"dataset", "marschner-lobb"}, {"id", 7}});
  c.expect("opened");
  c.converged_frame(7);
  EXPECT_EQ(http_get(port, "/livez").status, 200);
}

TEST(CatalogRemote, ServerDownMidStreamRetriesThenFailsAndTheSessionGoesOn) {
  Folder f;
  fs::create_directories(f / "www");
  make_store(f / "www/bulb.glstore");
  gltest::Nginx nginx(f / "www");
  if (!nginx.why_not.empty()) GTEST_SKIP() << nginx.why_not;
  const std::string url = nginx.url("bulb.glstore");
  write(f / "c.json", nlohmann::json{{"datasets", {{"remote", {{"source", url}}}, {"later", {{"source", url}}}}}}.dump());
  auto cfg = test_config();
  cfg.catalog_file = f / "c.json";
  net::Server server(cfg);
  server.start();
  const uint16_t port = server.port();

  StreamClient c(port);
  c.start("remote", 24, 24);
  c.read_until([](const Message& m) { return m.binary && (m.h.flags & net::kFlagConverged); });
  auto stats = c.expect("stats");
  ASSERT_TRUE(stats.j.contains("transport")) << stats.j.dump();
  EXPECT_GT(stats.j["transport"]["requests"].get<uint64_t>(), 2u);
  EXPECT_GT(stats.j["transport"]["bytes"].get<uint64_t>(), 0u);
  EXPECT_GT(stats.j["transport"]["latency_ms"].get<double>(), 0.0);
  auto metrics = http_get(port, "/metrics").body;
  auto value = [&](const std::string& name) {
    size_t at = metrics.find("\n" + name + " ");
    return at == std::string::npos ? -1.0 : std::stod(metrics.substr(at + name.size() + 2));
  };
  EXPECT_GE(value("gridleap_fetch_requests_total"), stats.j["transport"]["requests"].get<double>());
  EXPECT_GT(value("gridleap_fetch_bytes_total"), 0.0);
  EXPECT_GT(value("gridleap_fetch_seconds_total"), 0.0);
  EXPECT_EQ(value("gridleap_fetch_retries_total"), 0.0);

  // "later" is opened (its index read) while the server is up; its bricks are fetched only when
  // a frame needs them, after the server went away.
  ASSERT_EQ(http_get(port, "/api/v1/datasets/later").status, 200);
  nginx.proc.stop();
  c.send({{"type", "open"}, {"dataset", "later"}, {"id", 3}});
  c.expect("opened");
  auto e = c.expect_error("render_failed");
  std::string msg = e.j.value("message", "");
  EXPECT_EQ(msg.rfind("frame failed: dataset 'later': ", 0), 0u) << msg;
  EXPECT_NE(msg.find("after 4 attempts"), std::string::npos) << msg;
  EXPECT_EQ(msg.find("127.0.0.1"), std::string::npos) << msg;
  c.send({{"type", "open"}, {"dataset", "marschner-lobb"}, {"id", 4}});
  c.expect("opened");
  c.converged_frame(4);
  metrics = http_get(port, "/metrics").body;
  EXPECT_GE(value("gridleap_fetch_retries_total"), 3.0);
}
