#pragma once
// What every connection of one server shares: its configuration, the catalog, metrics, schemas
// render service and movie jobs, the drain flag, and the live stream sessions (so stop() can close them).
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string_view>

#include "net/beast.h"
#include "net/catalog.h"
#include "net/job_service.h"
#include "net/metrics.h"
#include "net/protocol.h"
#include "net/render_service.h"
#include "net/server.h"

namespace gridleap::net {

class WebsocketSession;

class SharedState {
 public:
  explicit SharedState(ServerConfig c);

  const ServerConfig cfg;
  Catalog catalog;
  Metrics metrics;
  Schemas schemas;
  RenderService render;
  JobService jobs;
  std::atomic<bool> draining{false};
  std::atomic<int> streams{0};  // slots taken, from upgrade to session end

  bool token_ok(std::string_view t) const { return constant_time_equal(t, cfg.token); }
  // An Authorization: Bearer header, when a token is set.
  bool bearer_ok(const Request& req) const;

  // A stream session joins once its handshake is done and leaves when it ends; join returns
  // its id.
  uint64_t join(std::weak_ptr<WebsocketSession> s);
  void leave(uint64_t id);
  // Tells every live session that the server is going away (from Server::stop).
  void shutdown_sessions();

 private:
  std::mutex mu_;
  std::map<uint64_t, std::weak_ptr<WebsocketSession>> sessions_;
  uint64_t next_session_ = 1;
};

}  // namespace gridleap::net
