// The serve benchmarks of single situations (`gridleap bench serve --scenario`): interaction
// latency under a paced camera, a second viewer of a dataset, warm frames beside a cold one.
#include <boost/asio/steady_timer.hpp>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <deque>
#include <thread>

#include "net/bench.h"
#include "net/bench_client.h"
#include "net/server.h"

namespace gridleap::net {

using namespace benchc;

namespace {

double ms_between(BenchClock::time_point a, BenchClock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

std::string utc_now() {
  std::time_t now = std::time(nullptr);
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return date;
}

json header(const ServeBenchOptions& o) {
  return {{"bench", "serve"},
          {"scenario", o.scenario},
          {"command", o.command},
          {"date", utc_now()},
          {"machine", machine()},
          {"engine", o.renderer.engine == Engine::Vulkan ? "vulkan" : "reference"},
          {"dataset", o.dataset},
          {"size", {o.width, o.height}}};
}

// Opens a session on `dataset` with a still camera and waits for its converged first frame.
double open_converged(BenchClient& c, const ServeBenchOptions& o, const std::string& dataset, double angle, Sample& s) {
  auto t0 = BenchClock::now();
  c.send({{"type", "hello"}, {"protocol", 1}});
  c.send({{"type", "viewport"}, {"width", o.width}, {"height", o.height}});
  c.send({{"type", "options"}, {"settle_ms", 50}});
  c.send({{"type", "camera"}, {"camera", camera_at(angle)}, {"id", 1}, {"moving", false}});
  c.send({{"type", "open"}, {"dataset", dataset}, {"id", 2}});
  c.wait(2, true, s, nullptr, t0);
  double ms = ms_between(t0, BenchClock::now());
  c.read_stats(s);  // the converged frame's own stats follow it
  return ms;
}

// A stream client that sends camera updates on a clock, whatever the frames do, and times each
// update to the first frame that shows it (its input, or a later one's). Asynchronous on one
// thread: one read and one write in flight.
class PacedClient {
 public:
  explicit PacedClient(uint16_t port) : ws_(ioc_), timer_(ioc_) {
    ws_.next_layer().connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws_.handshake("127.0.0.1", "/api/v1/stream");
  }

  void send_now(const json& j) {
    ws_.text(true);
    ws_.write(asio::buffer(j.dump()));
  }
  // Reads (acking frames) until a converged frame of `input`.
  void wait_converged(uint32_t input) {
    FrameHeader h;
    for (;;)
      if (read_message(ws_, buf_, nullptr, &h) && h.input == input && (h.flags & kFlagConverged)) return;
  }

  // Sends `n` moving camera updates `interval` apart (ids first_id..), camera(i) each; returns
  // each one's latency in ms (negative: never shown). Once per client: it leaves the stream
  // with a read outstanding.
  std::vector<double> run(int n, std::chrono::milliseconds interval, uint32_t first_id,
                          const std::function<json(int)>& camera) {
    n_ = n;
    first_id_ = first_id;
    sent_.assign(n, {});
    latency_.assign(n, -1.0);
    camera_ = camera;
    interval_ = interval;
    start_ = BenchClock::now();
    schedule(0);
    read_next();
    ioc_.restart();
    ioc_.run();
    if (!error_.empty()) throw Error("bench serve: " + error_);
    return latency_;
  }

 private:
  FrameHeader decode() {
    std::string d = beast::buffers_to_string(buf_.data());
    return decode_frame(reinterpret_cast<const uint8_t*>(d.data()), d.size());
  }

  void schedule(int i) {
    if (i >= n_) {
      // After the last update: give its frame a moment, then stop.
      timer_.expires_at(BenchClock::now() + std::chrono::seconds(5));
      timer_.async_wait([this](beast::error_code ec) {
        if (!ec) finish();
      });
      return;
    }
    timer_.expires_at(start_ + i * interval_);
    timer_.async_wait([this, i](beast::error_code ec) {
      if (ec) return;
      sent_[i] = BenchClock::now();
      sent_count_ = i + 1;
      write(json{{"type", "camera"}, {"camera", camera_(i)}, {"id", first_id_ + uint32_t(i)}, {"moving", true}}.dump());
      schedule(i + 1);
    });
  }

  void write(std::string msg) {
    out_.push_back(std::move(msg));
    if (!writing_) write_next();
  }
  void write_next() {
    if (out_.empty() || done_) {
      writing_ = false;
      return;
    }
    writing_ = true;
    ws_.text(true);
    ws_.async_write(asio::buffer(out_.front()), [this](beast::error_code ec, size_t) {
      out_.pop_front();
      if (ec) return fail("write: " + ec.message());
      write_next();
    });
  }

  void read_next() {
    buf_.consume(buf_.size());
    ws_.async_read(buf_, [this](beast::error_code ec, size_t) {
      if (done_) return;
      if (ec) return fail("read: " + ec.message());
      auto now = BenchClock::now();
      if (!ws_.got_binary()) {
        auto j = json::parse(beast::buffers_to_string(buf_.data()), nullptr, false);
        if (j.is_object() && j.value("type", "") == "error") return fail("server error: " + j.dump());
        if (j.is_object() && j.value("type", "") == "stats" && std::getenv("GRIDLEAP_BENCH_TRACE"))
          std::fprintf(stderr, "%.0f %s\n", ms_between(start_, now), j.dump().c_str());
        return read_next();
      }
      FrameHeader h = decode();
      write(json{{"type", "ack"}, {"seq", h.seq}}.dump());
      for (int k = 0; k < sent_count_; ++k)
        if (latency_[k] < 0 && first_id_ + uint32_t(k) <= h.input) latency_[k] = ms_between(sent_[k], now);
      if (sent_count_ == n_ && latency_[n_ - 1] >= 0) return finish();
      read_next();
    });
  }

  void fail(const std::string& what) {
    if (error_.empty() && !done_) error_ = what;
    finish();
  }
  void finish() {
    done_ = true;
    timer_.cancel();
    ioc_.stop();
  }

  asio::io_context ioc_;
  websocket::stream<tcp::socket> ws_;
  asio::steady_timer timer_;
  beast::flat_buffer buf_;
  std::deque<std::string> out_;
  bool writing_ = false, done_ = false;
  int n_ = 0, sent_count_ = 0;
  uint32_t first_id_ = 0;
  std::vector<BenchClock::time_point> sent_;
  std::vector<double> latency_;
  std::function<json(int)> camera_;
  std::chrono::milliseconds interval_{150};
  BenchClock::time_point start_;
  std::string error_;
};

}  // namespace

json bench_interaction(const ServeBenchOptions& o) {
  if (o.updates < 1) throw UsageError("--updates: must be at least 1");
  if (o.interval_ms < 1) throw UsageError("--interval-ms: must be at least 1");
  Server server(bench_server_config(o, 1));
  server.start();
  PacedClient c(server.port());
  c.send_now({{"type", "hello"}, {"protocol", 1}});
  c.send_now({{"type", "viewport"}, {"width", o.width}, {"height", o.height}});
  c.send_now({{"type", "camera"}, {"camera", camera_at(0)}, {"id", 1}, {"moving", false}});
  c.send_now({{"type", "open"}, {"dataset", o.dataset}, {"id", 2}});
  c.wait_converged(2);
  // The same turn twice: the first pages in what the view needs, the second is measured.
  auto cam = [&](int i) { return camera_at(0.03 * (i % o.updates + 1)); };
  std::vector<double> lat = c.run(2 * o.updates, std::chrono::milliseconds(o.interval_ms), 10, cam);
  server.stop();
  lat.erase(lat.begin(), lat.begin() + o.updates);
  std::vector<double> shown;
  for (double v : lat)
    if (v >= 0) shown.push_back(v);
  json out = header(o);
  out["interval_ms"] = o.interval_ms;
  out["updates"] = o.updates;
  out["update_to_first_frame_ms"] = percentiles(shown);
  out["updates_never_shown"] = lat.size() - shown.size();
  out["latency_ms"] = lat;
  return out;
}

json bench_second_session(const ServeBenchOptions& o) {
  Server server(bench_server_config(o, 2));
  server.start();
  BenchClient a(server.port()), b(server.port());
  Sample sa, sb;
  double ta = open_converged(a, o, o.dataset, 0.0, sa);
  double tb = open_converged(b, o, o.dataset, 0.2, sb);
  server.stop();
  json out = header(o);
  out["first_session"] = {{"open_to_converged_ms", ta}, {"bricks_loaded", sa.bricks_loaded}};
  out["second_session"] = {{"open_to_converged_ms", tb}, {"bricks_loaded", sb.bricks_loaded}};
  out["speedup"] = tb > 0 ? ta / tb : 0.0;
  out["bricks_ratio"] = sa.bricks_loaded ? double(sb.bricks_loaded) / double(sa.bricks_loaded) : 0.0;
  return out;
}

json bench_cold_neighbour(const ServeBenchOptions& o) {
  if (o.updates < 1) throw UsageError("--updates: must be at least 1");
  std::string cold_id = o.cold_dataset;
  if (cold_id.rfind("procedural:", 0) == 0) cold_id = cold_id.substr(11, cold_id.find('?') - 11);
  ServeBenchOptions oc = o;
  oc.procedural.push_back(o.cold_dataset);
  Server server(bench_server_config(oc, 2));
  server.start();
  BenchClient warm(server.port());
  Sample sw;
  open_converged(warm, o, o.dataset, 0.0, sw);
  // The warm session's still frames: small turns, each converged from bricks it mostly holds.
  uint32_t id = 10;
  auto warm_frames = [&](double base) {
    Sample s;
    std::vector<double> ms;
    for (int i = 0; i < o.updates; ++i) {
      auto t0 = BenchClock::now();
      warm.send({{"type", "camera"}, {"camera", camera_at(base + 0.01 * (i % 2))}, {"id", ++id}, {"moving", false}});
      warm.wait(id, true, s, nullptr, t0);
      ms.push_back(ms_between(t0, BenchClock::now()));
    }
    return ms;
  };
  warm_frames(0.0);  // both cameras' bricks resident
  std::vector<double> alone = warm_frames(0.0);
  // Now a second session opens the cold dataset and keeps turning, so that it pages throughout.
  std::atomic<bool> stop{false};
  std::string cold_error;
  Sample sc;
  std::atomic<int> cold_converged{0};
  std::thread cold([&] {
    try {
      BenchClient c(server.port());
      open_converged(c, o, cold_id, 0.0, sc);
      cold_converged++;
      uint32_t cid = 10;
      for (int i = 1; !stop; ++i) {
        auto t0 = BenchClock::now();
        c.send({{"type", "camera"}, {"camera", camera_at(0.4 * i)}, {"id", ++cid}, {"moving", false}});
        c.wait(cid, true, sc, nullptr, t0);
        cold_converged++;
      }
    } catch (const std::exception& e) {
      if (!stop) cold_error = e.what();
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  std::vector<double> beside = warm_frames(0.0);
  stop = true;
  server.stop();
  cold.join();
  if (!cold_error.empty()) throw Error("bench serve: cold session: " + cold_error);
  json out = header(o);
  out["cold_dataset"] = o.cold_dataset;
  out["warm_alone_ms"] = percentiles(alone);
  out["warm_beside_cold_ms"] = percentiles(beside);
  // The cold session's progress meanwhile: it must page and show frames, not merely wait.
  out["cold_bricks_loaded"] = sc.bricks_loaded;
  out["cold_frames"] = sc.frames;
  out["cold_frames_converged"] = cold_converged.load();
  double p90a = out["warm_alone_ms"]["p90"], p90b = out["warm_beside_cold_ms"]["p90"];
  out["p90_ratio"] = p90a > 0 ? p90b / p90a : 0.0;
  return out;
}

}  // namespace gridleap::net
