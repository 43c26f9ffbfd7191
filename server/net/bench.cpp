#include "net/bench.h"
#include "net/bench_client.h"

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

namespace gridleap::net {

using namespace benchc;

json bench_serve(const ServeBenchOptions& o) {
  if (o.updates < 1) throw UsageError("--updates: must be at least 1");
  json results = json::array();
  for (int n : o.sessions) {
    if (n < 1 || n > 64) throw UsageError("--sessions: each count must be in 1..64");
    Server server(bench_server_config(o, n));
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
