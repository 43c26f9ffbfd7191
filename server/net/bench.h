#pragma once
// `gridleap bench serve`: a server in this process and N stream clients on loopback sockets;
// frames per second and latency percentiles from a client update to its first frame and to its
// converged still, for each session count.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "render/frame_renderer.h"

namespace gridleap::net {

struct ServeBenchOptions {
  std::string dataset = "mandelbulb";
  std::vector<int> sessions = {1, 4, 8};
  int width = 256, height = 256;
  int updates = 20;  // per session and phase
  RendererConfig renderer;
  uint64_t cache_mb = 1024;
  std::string data_dir;
  std::vector<std::string> procedural = {"procedural:mandelbulb?size=256",
                                         "procedural:marschner-lobb?size=64"};
  std::string command;  // recorded in the output
  // "sessions" (the counts above), "interaction" (one session, moving updates interval_ms
  // apart), "second-session" (a second session opens what a first one rendered), "cold-neighbour"
  // (warm frames of one session while another pages cold_dataset).
  std::string scenario = "sessions";
  int interval_ms = 150;
  std::string cold_dataset = "procedural:mandelbulb?size=1024";
};

nlohmann::json bench_serve(const ServeBenchOptions& o);
nlohmann::json bench_interaction(const ServeBenchOptions& o);
nlohmann::json bench_second_session(const ServeBenchOptions& o);
nlohmann::json bench_cold_neighbour(const ServeBenchOptions& o);

}  // namespace gridleap::net
