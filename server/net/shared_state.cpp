#include "net/shared_state.h"

#include <vector>

#include "net/websocket_session.h"

namespace gridleap::net {

SharedState::SharedState(ServerConfig c)
    : cfg(std::move(c)),
      catalog(cfg.data_dir, cfg.procedural, cfg.cache_mb << 20, cfg.catalog_file),
      render(catalog, metrics, cfg.renderer, cfg.max_http_renders),
      jobs(catalog, cfg.renderer, cfg.jobs_dir) {}

bool SharedState::bearer_ok(const Request& req) const {
  if (cfg.token.empty()) return true;
  auto it = req.find(http::field::authorization);
  if (it == req.end()) return false;
  std::string_view v(it->value().data(), it->value().size());
  const std::string_view pre = "Bearer ";
  if (v.substr(0, pre.size()) != pre) return false;
  return token_ok(v.substr(pre.size()));
}

uint64_t SharedState::join(std::weak_ptr<WebsocketSession> s) {
  std::lock_guard lk(mu_);
  uint64_t id = next_session_++;
  sessions_[id] = std::move(s);
  return id;
}

void SharedState::leave(uint64_t id) {
  std::lock_guard lk(mu_);
  sessions_.erase(id);
}

void SharedState::shutdown_sessions() {
  std::vector<std::shared_ptr<WebsocketSession>> live;
  {
    std::lock_guard lk(mu_);
    for (auto& [id, w] : sessions_)
      if (auto s = w.lock()) live.push_back(s);
  }
  // Outside the lock: a session that ends here leaves, which takes it.
  for (auto& s : live) s->shutdown();
}

}  // namespace gridleap::net
