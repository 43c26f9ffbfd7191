#pragma once
// The stream client of the serve benchmarks (bench.cpp, bench_scenarios.cpp): blocking reads
// over a real loopback WebSocket, an ack for every frame. Internal to server/net.
#include <algorithm>
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.h"
#include "net/bench.h"
#include "net/protocol.h"
#include "net/server.h"

namespace gridleap::net::benchc {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using nlohmann::json;
using BenchClock = std::chrono::steady_clock;


struct Sample {
  std::vector<double> first_ms, converged_ms, still_first_ms;
  uint64_t frames = 0, bytes = 0;
  uint64_t bricks_loaded = 0;  // summed over the stats messages read
};

// Reads one message of a bench stream: a frame (acked, its header in *h; true) or a text
// (false; a stats message is counted into *s). Throws on the server's error message.
inline bool read_message(websocket::stream<tcp::socket>& ws, beast::flat_buffer& buf, Sample* s, FrameHeader* h,
                         bool* stats = nullptr) {
  buf.consume(buf.size());
  ws.read(buf);
  if (stats) *stats = false;
  if (!ws.got_binary()) {
    auto j = json::parse(beast::buffers_to_string(buf.data()));
    if (j.value("type", "") == "error") throw Error("bench serve: server error: " + j.dump());
    if (j.value("type", "") == "stats") {
      if (s) s->bricks_loaded += j.value("bricks_loaded", uint64_t(0));
      if (stats) *stats = true;
    }
    return false;
  }
  std::string d = beast::buffers_to_string(buf.data());
  *h = decode_frame(reinterpret_cast<const uint8_t*>(d.data()), d.size());
  if (s) {
    s->frames++;
    s->bytes += d.size();
  }
  ws.text(true);
  ws.write(asio::buffer(json{{"type", "ack"}, {"seq", h->seq}}.dump()));
  return true;
}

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
  // Reads messages up to the next stats message (acking frames), counting it into s.
  void read_stats(Sample& s) {
    FrameHeader h;
    bool stats = false;
    while (read_message(ws_, buf_, &s, &h, &stats) || !stats) {
    }
  }
  // Reads until a frame with this input (and converged, if asked) arrives; acks every frame.
  void wait(uint32_t input, bool want_converged, Sample& s, double* first_ms, BenchClock::time_point t0) {
    bool first = false;
    for (;;) {
      FrameHeader h;
      if (!read_message(ws_, buf_, &s, &h)) continue;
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

inline json camera_at(double a) {
  return {{"eye", {2.2 * std::sin(a), 0.5, 2.2 * std::cos(a)}}, {"target", {0, 0, 0}}, {"up", {0, 1, 0}}};
}

inline json percentiles(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[std::min(v.size() - 1, size_t(std::floor(p * (v.size() - 1) + 0.5)))]; };
  double sum = 0;
  for (double x : v) sum += x;
  return {{"p50", q(0.5)}, {"p90", q(0.9)}, {"p99", q(0.99)}, {"max", v.back()}, {"mean", sum / v.size()},
          {"n", v.size()}};
}

inline std::string machine() {
  std::ifstream f("/proc/cpuinfo");
  std::string line, model;
  int cpus = 0;
  while (std::getline(f, line)) {
    if (line.rfind("model name", 0) == 0 && model.empty()) model = line.substr(line.find(':') + 2);
    if (line.rfind("processor", 0) == 0) cpus++;
  }
  return model + ", " + std::to_string(cpus) + " logical CPUs";
}


// An in-process server for `sessions` bench clients on a free loopback port.
inline ServerConfig bench_server_config(const ServeBenchOptions& o, int sessions) {
  ServerConfig cfg;
  cfg.port = 0;
  cfg.renderer = o.renderer;
  cfg.cache_mb = o.cache_mb;
  cfg.data_dir = o.data_dir;
  cfg.procedural = o.procedural;
  cfg.max_sessions = sessions + 1;
  cfg.max_messages_per_second = 10000;
  return cfg;
}

}  // namespace gridleap::net::benchc
