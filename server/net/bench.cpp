#include "net/bench.h"

#include <algorithm>
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <mutex>
#include <thread>

#include "core/error.h"
#include "net/protocol.h"
#include "net/server.h"

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;
using BenchClock = std::chrono::steady_clock;

namespace gridleap::net {

namespace {

struct Sample {
  std::vector<double> first_ms, converged_ms, still_first_ms;
  uint64_t frames = 0, bytes = 0;
};

class BenchClient {
 public:
  explicit BenchClient(uint16_t port) : ws_(ioc_) {
    ws_.next_layer().connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws_.handshake("127.0.0.1", "/api/v1/stream");
  }
  void send(const json& j) {
    ws_.text(true);
    ws_.write(asio::buffer(j.dump()));
  }
  // Reads until a frame with this input (and converged, if asked) arrives; acks every frame.
  void wait(uint32_t input, bool want_converged, Sample& s, double* first_ms, BenchClock::time_point t0) {
    bool first = false;
    for (;;) {
      buf_.consume(buf_.size());
      ws_.read(buf_);
      if (!ws_.got_binary()) {
        auto j = json::parse(beast::buffers_to_string(buf_.data()));
        if (j.value("type", "") == "error") throw Error("bench serve: server error: " + j.dump());
        continue;
      }
      std::string d = beast::buffers_to_string(buf_.data());
      FrameHeader h = decode_frame(reinterpret_cast<const uint8_t*>(d.data()), d.size());
      s.frames++;
      s.bytes += d.size();
      send({{"type", "ack"}, {"seq", h.seq}});
      if (h.input != input) continue;
      double ms = std::chrono::duration<double, std::milli>(BenchClock::now() - t0).count();
      if (!first) {
        first = true;
        if (first_ms) *first_ms = ms;
      }
      if (!want_converged) return;
      if (h.flags & kFlagConverged) {
        s.converged_ms.push_back(ms);
        return;
      }
    }
  }

 private:
  asio::io_context ioc_;
  websocket::stream<tcp::socket> ws_;
  beast::flat_buffer buf_;
};

json camera_at(double a) {
  return {{"eye", {2.2 * std::sin(a), 0.5, 2.2 * std::cos(a)}}, {"target", {0, 0, 0}}, {"up", {0, 1, 0}}};
}

json percentiles(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[std::min(v.size() - 1, size_t(std::floor(p * (v.size() - 1) + 0.5)))]; };
  double sum = 0;
  for (double x : v) sum += x;
  return {{"p50", q(0.5)}, {"p90", q(0.9)}, {"p99", q(0.99)}, {"max", v.back()}, {"mean", sum / v.size()},
          {"n", v.size()}};
}

std::string machine() {
  std::ifstream f("/proc/cpuinfo");
  std::string line, model;
  int cpus = 0;
  while (std::getline(f, line)) {
    if (line.rfind("model name", 0) == 0 && model.empty()) model = line.substr(line.find(':') + 2);
    if (line.rfind("processor", 0) == 0) cpus++;
  }
  return model + ", " + std::to_string(cpus) + " logical CPUs";
}

}  // namespace

json bench_serve(const ServeBenchOptions& o) {
  if (o.updates < 1) throw UsageError("--updates: must be at least 1");
  json results = json::array();
  for (int n : o.sessions) {
    if (n < 1 || n > 64) throw UsageError("--sessions: each count must be in 1..64");
    ServerConfig cfg;
    cfg.port = 0;
    cfg.renderer = o.renderer;
    cfg.cache_mb = o.cache_mb;
    cfg.data_dir = o.data_dir;
    cfg.procedural = o.procedural;
    cfg.max_sessions = n + 1;
    cfg.max_messages_per_second = 10000;
    Server server(cfg);
    server.start();
    std::vector<Sample> samples(n);
    std::vector<std::string> errors(n);
    std::vector<std::thread> threads;
    std::mutex mu;
    auto t_start = BenchClock::now();
    for (int s = 0; s < n; ++s)
      threads.emplace_back([&, s] {
        try {
          BenchClient c(server.port());
          c.send({{"type", "hello"}, {"protocol", 1}});
          c.send({{"type", "viewport"}, {"width", o.width}, {"height", o.height}});
          c.send({{"type", "options"}, {"settle_ms", 50}});
          c.send({{"type", "camera"}, {"camera", camera_at(s)}, {"id", 1}, {"moving", false}});
          c.send({{"type", "open"}, {"dataset", o.dataset}, {"id", 2}});
          Sample& sm = samples[s];
          c.wait(2, true, sm, nullptr, BenchClock::now());
          sm.converged_ms.clear();  // the cold first frame is not an interaction
          uint32_t id = 10;
          // Interaction: moving updates, each waits only for its first (cheap) frame.
          for (int i = 0; i < o.updates; ++i) {
            auto t0 = BenchClock::now();
            double first = 0;
            c.send({{"type", "camera"}, {"camera", camera_at(s + 0.05 * i)}, {"id", ++id}, {"moving", true}});
            c.wait(id, false, sm, &first, t0);
            sm.first_ms.push_back(first);
          }
          // Stills: each update waits for its converged frame.
          for (int i = 0; i < o.updates; ++i) {
            auto t0 = BenchClock::now();
            double first = 0;
            c.send({{"type", "camera"}, {"camera", camera_at(s + 1 + 0.3 * i)}, {"id", ++id}, {"moving", false}});
            c.wait(id, true, sm, &first, t0);
            sm.still_first_ms.push_back(first);
          }
        } catch (const std::exception& e) {
          std::lock_guard lk(mu);
          errors[s] = e.what();
        }
      });
    for (auto& t : threads) t.join();
    double secs = std::chrono::duration<double>(BenchClock::now() - t_start).count();
    server.stop();
    for (auto& e : errors)
      if (!e.empty()) throw Error("bench serve: " + e);
    Sample all;
    for (auto& s : samples) {
      all.frames += s.frames;
      all.bytes += s.bytes;
      all.first_ms.insert(all.first_ms.end(), s.first_ms.begin(), s.first_ms.end());
      all.converged_ms.insert(all.converged_ms.end(), s.converged_ms.begin(), s.converged_ms.end());
      all.still_first_ms.insert(all.still_first_ms.end(), s.still_first_ms.begin(), s.still_first_ms.end());
    }
    results.push_back({{"sessions", n},
                       {"seconds", secs},
                       {"frames", all.frames},
                       {"frames_per_second", all.frames / secs},
                       {"megabytes_per_second", all.bytes / secs / 1e6},
                       {"interaction_to_first_frame_ms", percentiles(all.first_ms)},
                       {"still_to_first_frame_ms", percentiles(all.still_first_ms)},
                       {"interaction_to_converged_ms", percentiles(all.converged_ms)}});
  }
  std::time_t now = std::time(nullptr);
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return {{"bench", "serve"},
          {"command", o.command},
          {"date", date},
          {"machine", machine()},
          {"engine", o.renderer.engine == Engine::Vulkan ? "vulkan" : "reference"},
          {"dataset", o.dataset},
          {"size", {o.width, o.height}},
          {"updates_per_phase", o.updates},
          {"results", results}};
}

}  // namespace gridleap::net
