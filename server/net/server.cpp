// The server in Beast's shape: a Listener accepts on a strand per connection (listener.cpp); an
// HttpSession reads requests and answers them through the routes (http_session.cpp,
// http_routes.cpp); an upgrade becomes a WebsocketSession (websocket_session.cpp); what they
// all share is a SharedState (shared_state.cpp). This file starts and stops them.
#include "net/server.h"

#include <chrono>
#include <csignal>
#include <cstdio>
#include <optional>
#include <thread>

#include "core/error.h"
#include "net/beast.h"
#include "net/listener.h"
#include "net/shared_state.h"

namespace gridleap::net {

bool is_loopback_host(const std::string& host) {
  if (host == "localhost") return true;
  boost::system::error_code ec;
  auto a = asio::ip::make_address(host, ec);
  return !ec && a.is_loopback();
}

void parse_listen(const std::string& s, std::string* host, uint16_t* port) {
  std::string h = "127.0.0.1", p = s;
  if (!s.empty() && s[0] == '[') {
    auto close = s.find(']');
    if (close == std::string::npos || close + 1 >= s.size() || s[close + 1] != ':')
      throw UsageError("--listen: expected [ADDRESS]:PORT, got '" + s + "'");
    h = s.substr(1, close - 1);
    p = s.substr(close + 2);
  } else if (auto c = s.rfind(':'); c != std::string::npos) {
    h = s.substr(0, c);
    p = s.substr(c + 1);
  }
  if (p.empty() || p.size() > 5 || p.find_first_not_of("0123456789") != std::string::npos || std::stoul(p) > 65535)
    throw UsageError("--listen: bad port in '" + s + "'");
  if (h != "localhost") {
    boost::system::error_code ec;
    asio::ip::make_address(h, ec);
    if (ec) throw UsageError("--listen: '" + h + "' is not an IP address");
  }
  *host = h;
  *port = uint16_t(std::stoul(p));
}

struct Server::Impl {
  std::shared_ptr<SharedState> sh;
  asio::io_context ioc;
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work;
  std::shared_ptr<Listener> listener;
  std::vector<std::thread> threads;
  uint16_t port = 0;
  bool started = false, stopped = false;
};

Server::Server(ServerConfig cfg) : impl_(std::make_unique<Impl>()) {
  if (!is_loopback_host(cfg.host) && cfg.token.empty())
    throw UsageError("--listen: " + cfg.host + " is not a loopback address; it needs --token");
  if (cfg.max_sessions < 1) throw UsageError("--max-sessions: must be at least 1");
  if (cfg.io_threads < 1) cfg.io_threads = 1;
  impl_->sh = std::make_shared<SharedState>(std::move(cfg));
}

Server::~Server() { stop(); }

void Server::start() {
  auto& I = *impl_;
  if (I.started) return;
  const auto& cfg = I.sh->cfg;
  std::string host = cfg.host == "localhost" ? "127.0.0.1" : cfg.host;
  tcp::endpoint ep(asio::ip::make_address(host), cfg.port);
  I.listener = std::make_shared<Listener>(I.ioc, ep, I.sh);
  I.port = I.listener->port();
  I.sh->render.start();
  I.listener->run();
  I.work.emplace(I.ioc.get_executor());
  for (int i = 0; i < cfg.io_threads; ++i) I.threads.emplace_back([&I] { I.ioc.run(); });
  I.started = true;
}

uint16_t Server::port() const { return impl_->port; }

std::string Server::url() const {
  std::string h = impl_->sh->cfg.host;
  if (h.find(':') != std::string::npos) h = "[" + h + "]";
  return "http://" + h + ":" + std::to_string(impl_->port);
}

void Server::stop() {
  auto& I = *impl_;
  if (!I.started || I.stopped) return;
  I.stopped = true;
  auto& sh = *I.sh;
  sh.draining = true;
  I.listener->stop();
  sh.shutdown_sessions();
  // The render thread finishes its pass and answers waiting renders with 503.
  sh.render.stop();
  sh.jobs.stop();  // the movie frame under way finishes; waiting jobs are dropped
  auto deadline = Clock::now() + std::chrono::milliseconds(1500);
  while (sh.streams.load() > 0 && Clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  // Give answers in flight a moment to leave, then stop whatever is left.
  I.work.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  I.ioc.stop();
  for (auto& t : I.threads) t.join();
  I.threads.clear();
}

void Server::run_until_signal(const std::function<void()>& on_started) {
  // Block the signals in this thread before any other starts, so only sigwait sees them.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  start();
  if (on_started) on_started();
  int sig = 0;
  sigwait(&set, &sig);
  std::fprintf(stderr, "gridleap serve: %s, draining\n", sig == SIGTERM ? "SIGTERM" : "SIGINT");
  stop();
}

}  // namespace gridleap::net
