// `gridleap serve` as a process (SIGTERM drains and exits within 5 s, refusals at start), and a
// store whose bricks are corrupt: the frame fails with an error, the server goes on.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <thread>

#include "client.h"
#include "image/encode.h"
#include "store/importer.h"
#include "store/store_format.h"
#include "test_paths.h"

using namespace gridleap;
using namespace gridleap::test;
using namespace std::chrono_literals;

namespace {

struct Child {
  pid_t pid = -1;
  int out = -1, err = -1;
  ~Child() {
    if (pid > 0) {
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
    }
    if (out >= 0) close(out);
    if (err >= 0) close(err);
  }
};

void spawn(Child& c, const std::vector<std::string>& args) {
  int o[2], e[2];
  ASSERT_EQ(pipe(o), 0);
  ASSERT_EQ(pipe(e), 0);
  c.pid = fork();
  ASSERT_GE(c.pid, 0);
  if (c.pid == 0) {
    dup2(o[1], 1);
    dup2(e[1], 2);
    close(o[0]);
    close(e[0]);
    std::vector<char*> argv;
    std::string bin = gridleap::test::gridleap_bin();
    argv.push_back(bin.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    setenv("ASAN_OPTIONS", "detect_leaks=0", 1);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  close(o[1]);
  close(e[1]);
  c.out = o[0];
  c.err = e[0];
}

std::string read_line(int fd, std::chrono::seconds timeout) {
  std::string s;
  auto end = std::chrono::steady_clock::now() + timeout;
  char ch;
  while (std::chrono::steady_clock::now() < end) {
    fd_set set;
    FD_ZERO(&set);
    FD_SET(fd, &set);
    timeval tv{0, 100000};
    if (select(fd + 1, &set, nullptr, nullptr, &tv) <= 0) continue;
    if (read(fd, &ch, 1) != 1) break;
    if (ch == '\n') return s;
    s += ch;
  }
  return s;
}

std::string read_all(int fd) {
  std::string s;
  char buf[4096];
  ssize_t n;
  while ((n = read(fd, buf, sizeof buf)) > 0) s.append(buf, size_t(n));
  return s;
}

int wait_exit(pid_t pid, std::chrono::milliseconds timeout, bool* exited) {
  auto end = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      *exited = true;
      return status;
    }
    std::this_thread::sleep_for(20ms);
  }
  *exited = false;
  return 0;
}

std::vector<std::string> serve_args() {
  return {"serve", "--listen", "127.0.0.1:0", "--engine", "reference", "--threads", "2", "--pool-mb", "64",
          "--procedural", "procedural:marschner-lobb?size=32", "--procedural", "procedural:mandelbulb?size=48"};
}

}  // namespace

TEST(ServeProcess, SigtermDrainsWithinFiveSeconds) {
  Child c;
  spawn(c, serve_args());
  std::string line = read_line(c.out, 60s);
  ASSERT_NE(line.find("listening on http://127.0.0.1:"), std::string::npos) << line;
  uint16_t port = uint16_t(std::stoi(line.substr(line.rfind(':') + 1)));
  EXPECT_EQ(http_get(port, "/readyz").status, 200);
  StreamClient s(port);
  s.start("mandelbulb", 96, 96);
  s.read_until([](const Message& m) { return m.binary; });
  auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(kill(c.pid, SIGTERM), 0);
  bool exited = false;
  int status = wait_exit(c.pid, 5s, &exited);
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(exited) << "still running 5 s after SIGTERM";
  c.pid = -1;
  EXPECT_TRUE(WIFEXITED(status)) << status;
  EXPECT_EQ(WEXITSTATUS(status), 0) << read_all(c.err);
  EXPECT_LT(secs, 5.0);
  // The stream was told, then closed.
  bool told = false;
  try {
    for (;;) {
      auto m = s.read(3s);
      if (!m) break;
      if (m->type() == "error" && m->j["code"] == "shutting_down") told = true;
    }
  } catch (const std::exception&) {
  }
  EXPECT_TRUE(told);
}

TEST(ServeProcess, RefusesNonLoopbackWithoutToken) {
  Child c;
  auto args = serve_args();
  args[2] = "0.0.0.0:0";
  spawn(c, args);
  bool exited = false;
  int status = wait_exit(c.pid, 30s, &exited);
  ASSERT_TRUE(exited);
  c.pid = -1;
  EXPECT_EQ(WEXITSTATUS(status), 2);
  std::string err = read_all(c.err);
  EXPECT_NE(err.find("--token"), std::string::npos) << err;
  EXPECT_EQ(err.find('\n'), err.size() - 1) << "not one line: " << err;
}

TEST(ServeProcess, RefusesAMissingDataFolder) {
  Child c;
  auto args = serve_args();
  args.push_back("--data");
  args.push_back("/nonexistent/gridleap");
  spawn(c, args);
  bool exited = false;
  int status = wait_exit(c.pid, 30s, &exited);
  ASSERT_TRUE(exited);
  c.pid = -1;
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_NE(read_all(c.err).find("--data"), std::string::npos);
}

namespace {

// A ramp of n^3 voxels imported into DIR/NAME.glstore with `brick`^3 disk bricks.
std::string import_ramp(const std::filesystem::path& dir, const std::string& name, int n, int64_t brick) {
  std::vector<uint8_t> vox(size_t(n) * n * n);
  for (size_t i = 0; i < vox.size(); ++i) vox[i] = uint8_t((i * 7) % 251);
  std::string raw = (dir / (name + ".raw")).string();
  {
    std::ofstream f(raw, std::ios::binary);
    f.write(reinterpret_cast<const char*>(vox.data()), std::streamsize(vox.size()));
  }
  RawOptions ro;
  ro.dims = Dims3{n, n, n};
  ro.dtype = DType::U8;
  ImportOptions io;
  io.brick = brick;
  io.progress = false;
  std::string store = (dir / (name + ".glstore")).string();
  import_volume(raw, ro, io, store);
  std::filesystem::remove(raw);
  return store;
}

// Overwrites the compressed bytes of every brick of a store in place (the index and its CRC stay
// intact), as a failing disk or a careless copy would.
void corrupt_bricks(const std::string& path) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(0, std::ios::end);
  auto size = uint64_t(f.tellg());
  uint8_t foot[store::kFooterBytes];
  f.seekg(std::streamoff(size - store::kFooterBytes));
  f.read(reinterpret_cast<char*>(foot), sizeof foot);
  store::Footer ft;
  ASSERT_TRUE(store::decode_footer(foot, ft));
  for (uint64_t i = 0; i < ft.entries; ++i) {
    uint8_t e[store::kEntryBytes];
    f.seekg(std::streamoff(ft.index_offset + i * store::kEntryBytes));
    f.read(reinterpret_cast<char*>(e), sizeof e);
    store::IndexEntry ent = store::decode_entry(e);
    std::vector<char> junk(ent.csize, char(0x5A));
    f.seekp(std::streamoff(ent.offset));
    f.write(junk.data(), std::streamsize(junk.size()));
  }
}

// Every file of a folder with its bytes: what a crash must not change.
std::map<std::string, std::vector<uint8_t>> folder_bytes(const std::filesystem::path& dir) {
  std::map<std::string, std::vector<uint8_t>> m;
  for (auto& e : std::filesystem::directory_iterator(dir)) {
    std::ifstream f(e.path(), std::ios::binary);
    m[e.path().filename().string()] = std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
  }
  return m;
}

uint16_t listening_port(Child& c) {
  std::string line = read_line(c.out, 60s);
  EXPECT_NE(line.find("listening on http://127.0.0.1:"), std::string::npos) << line;
  if (line.find("listening on") == std::string::npos) return 0;
  return uint16_t(std::stoi(line.substr(line.rfind(':') + 1)));
}

}  // namespace

TEST(CorruptStore, FrameFailsServerGoesOn) {
  auto dir = temp_dir("corrupt");
  // A 40^3 ramp, imported with 32^3 disk bricks.
  std::string good = import_ramp(dir, "good", 40, 32), bad = (dir / "bad.glstore").string();
  std::filesystem::copy_file(good, bad);
  corrupt_bricks(bad);
  auto cfg = test_config();
  cfg.data_dir = dir.string();
  net::Server server(cfg);
  server.start();
  uint16_t port = server.port();
  auto list = http_get(port, "/api/v1/datasets").parse();
  std::set<std::string> ids;
  for (auto& d : list) ids.insert(d["id"]);
  EXPECT_TRUE(ids.count("good") && ids.count("bad")) << list.dump();
  // HTTP: the good store renders, the bad one answers 500 with the reason.
  EXPECT_EQ(http_request(port, http::verb::post, "/api/v1/render", R"({"dataset":"good","width":24,"height":24})").status,
            200);
  auto r = http_request(port, http::verb::post, "/api/v1/render", R"({"dataset":"bad","width":24,"height":24})");
  EXPECT_EQ(r.status, 500) << r.body;
  EXPECT_NE(r.body.find("render_failed"), std::string::npos) << r.body;
  // Stream: an error message, then the session goes on with another dataset.
  StreamClient s(port);
  s.start("bad", 24, 24);
  auto e = s.expect_error("render_failed");
  EXPECT_NE(e.j["message"].get<std::string>().find("bad"), std::string::npos) << e.j.dump();
  s.send({{"type", "open"}, {"dataset", "good"}, {"id", 9}});
  s.converged_frame(9);
  EXPECT_EQ(http_get(port, "/livez").status, 200);
  server.stop();
  std::filesystem::remove_all(dir);
}

// Bricks overwritten on disk while sessions stream the store: a frame that needs them fails with
// an error naming the store, one drawn from bricks decoded before is the intact store's picture
// (as a server on a pristine copy renders it), never one of the corrupt bytes; the sessions and
// the server go on (other datasets stream). Small caches make later frames read the disk again.
TEST(CorruptStore, BricksCorruptedWhileSessionsRunFailThoseFrames) {
  auto dir = temp_dir("corrupt_live"), pristine = temp_dir("corrupt_live_pristine");
  std::string store = import_ramp(dir, "ramp", 128, 16);
  std::filesystem::copy_file(store, pristine / "ramp.glstore");
  auto cfg = test_config();
  cfg.data_dir = dir.string();
  cfg.cache_mb = 1;
  cfg.renderer.pool_mb = 1;
  net::Server server(cfg);
  server.start();
  cfg.data_dir = pristine.string();
  net::Server intact(cfg);
  intact.start();
  uint16_t port = server.port();
  StreamClient a(port), b(port);
  // Views large enough to sample level 0 (rendering-model §12), whose bricks outgrow the cache.
  a.start("ramp", 128, 128);
  b.start("ramp", 144, 96);
  a.converged_frame(0);
  b.converged_frame(0);
  corrupt_bricks(store);
  int failed[2] = {0, 0};
  for (int i = 1; i <= 3; ++i) {
    for (int k = 0; k < 2; ++k) {
      StreamClient& c = k ? b : a;
      json cam = {{"eye", {2.2 * std::sin(0.7 * i + k), 0.5, 2.2 * std::cos(0.7 * i + k)}}};
      c.send({{"type", "camera"}, {"camera", cam}, {"id", i}, {"moving", false}});
      auto m = c.read_until([&](const Message& m) {
        return m.type() == "error" || (m.binary && m.h.input == uint32_t(i) && (m.h.flags & net::kFlagConverged));
      });
      if (m.binary) {
        json req = {{"dataset", "ramp"}, {"camera", cam}, {"width", m.h.width}, {"height", m.h.height}};
        auto r = http_request(intact.port(), http::verb::post, "/api/v1/render", req.dump());
        ASSERT_EQ(r.status, 200);
        int w, h, w2, h2;
        EXPECT_EQ(decode_png_rgb8(m.payload, &w, &h),
                  decode_png_rgb8(std::vector<uint8_t>(r.body.begin(), r.body.end()), &w2, &h2))
            << "a frame that is not the intact store's picture";
        continue;
      }
      EXPECT_EQ(m.j["code"], "render_failed") << m.j.dump();
      EXPECT_NE(m.j["message"].get<std::string>().find("ramp"), std::string::npos) << m.j.dump();
      EXPECT_FALSE(m.j.value("fatal", false)) << m.j.dump();
      ++failed[k];
    }
  }
  EXPECT_GE(failed[0], 1) << "no frame of session A read a corrupt brick";
  EXPECT_GE(failed[1], 1) << "no frame of session B read a corrupt brick";
  std::printf("frames failed after the corruption: A %d of 3, B %d of 3\n", failed[0], failed[1]);
  // The sessions live on: each opens another dataset and streams it.
  for (StreamClient* c : {&a, &b}) {
    c->send({{"type", "open"}, {"dataset", "marschner-lobb"}, {"id", 9}});
    c->converged_frame(9);
  }
  EXPECT_EQ(http_get(port, "/livez").status, 200);
  EXPECT_EQ(http_get(port, "/readyz").status, 200);
  server.stop();
  intact.stop();
  std::filesystem::remove_all(dir);
  std::filesystem::remove_all(pristine);
}

// `gridleap serve` killed (SIGKILL) while it streams a store and renders over HTTP: started
// again on the same port it answers /readyz and lists the store within 2 s, streams it, and the
// data folder is byte for byte what it was (a server never writes there).
TEST(ServeProcess, KilledMidStreamRestartsWithinTwoSecondsStoresUntouched) {
  auto dir = temp_dir("killed");
  import_ramp(dir, "ramp", 96, 16);
  auto before = folder_bytes(dir);
  auto args = serve_args();
  args.insert(args.end(), {"--data", dir.string()});
  Child c;
  spawn(c, args);
  uint16_t port = listening_port(c);
  ASSERT_NE(port, 0);
  {
    StreamClient s(port), t(port);
    s.start("ramp", 96, 96);
    t.start("mandelbulb", 64, 64);
    s.read_until([](const Message& m) { return m.binary; });
    std::thread http([port] {
      try {
        http_request(port, http::verb::post, "/api/v1/render", R"({"dataset":"ramp","width":128,"height":128})");
      } catch (const std::exception&) {
      }
    });
    std::this_thread::sleep_for(20ms);
    ASSERT_EQ(kill(c.pid, SIGKILL), 0);
    waitpid(c.pid, nullptr, 0);
    c.pid = -1;
    http.join();
  }
  args[2] = "127.0.0.1:" + std::to_string(port);
  auto t0 = std::chrono::steady_clock::now();
  Child again;
  spawn(again, args);
  ASSERT_EQ(listening_port(again), port);
  int ready = 0;
  while (ready != 200 && std::chrono::steady_clock::now() - t0 < 5s) {
    ready = http_get(port, "/readyz").status;
    if (ready != 200) std::this_thread::sleep_for(10ms);
  }
  auto list = http_get(port, "/api/v1/datasets").parse();
  double serving_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(ready, 200);
  EXPECT_NE(list.dump().find("\"ramp\""), std::string::npos) << list.dump();
  EXPECT_LT(serving_s, 2.0) << "from the restart to a ready server listing the store";
  StreamClient s(port);
  s.start("ramp", 48, 48);
  s.converged_frame(0);
  double frame_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("restarted: ready and listing after %.3f s, first converged frame after %.3f s\n", serving_s, frame_s);
  EXPECT_TRUE(folder_bytes(dir) == before) << "the data folder changed";
  std::filesystem::remove_all(dir);
}

TEST(ServeProcess, RenderEndpointMatchesGridleapRender) {
  // The same request through `gridleap render` and POST /api/v1/render gives the same picture.
  auto dir = temp_dir("same_as_render");
  json cam = {{"eye", {1.4, 0.6, 1.7}}, {"target", {0, 0, 0}}, {"up", {0, 1, 0}}, {"fov_y", 35}};
  json tf = {{"colors", {{0, 0, 0, 1}, {1, 1, 0.5, 0}}}, {"opacity", {{0, 0}, {0.5, 0.2}, {1, 0.9}}}};
  std::ofstream(dir / "cam.json") << cam.dump();
  std::ofstream(dir / "tf.json") << tf.dump();
  std::string out = (dir / "cli.png").string();
  Child c;
  spawn(c, {"render", "procedural:marschner-lobb?size=32", "-o", out, "--camera", (dir / "cam.json").string(),
            "--tf", (dir / "tf.json").string(), "--size", "36x28", "--engine", "reference", "--shading"});
  bool exited = false;
  int status = wait_exit(c.pid, 120s, &exited);
  ASSERT_TRUE(exited);
  c.pid = -1;
  ASSERT_EQ(WEXITSTATUS(status), 0) << read_all(c.err);
  std::ifstream f(out, std::ios::binary);
  std::vector<uint8_t> cli_png{std::istreambuf_iterator<char>(f), {}};

  net::Server server(test_config());
  server.start();
  json req = {{"dataset", "marschner-lobb"}, {"camera", cam}, {"tf", tf}, {"width", 36}, {"height", 28},
              {"shading", true}, {"format", "png"}};
  auto r = http_request(server.port(), http::verb::post, "/api/v1/render", req.dump());
  ASSERT_EQ(r.status, 200) << r.body;
  int w1, h1, w2, h2;
  auto a = decode_png_rgb8(cli_png, &w1, &h1);
  auto b = decode_png_rgb8(std::vector<uint8_t>(r.body.begin(), r.body.end()), &w2, &h2);
  EXPECT_EQ(w1, 36);
  EXPECT_EQ(h1, 28);
  EXPECT_EQ(w2, w1);
  EXPECT_EQ(h2, h1);
  EXPECT_EQ(a, b);
  server.stop();
  std::filesystem::remove_all(dir);
}
