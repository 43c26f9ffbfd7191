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
};

nlohmann::json bench_serve(const ServeBenchOptions& o);

}  // namespace gridleap::net
