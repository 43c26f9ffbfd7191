#pragma once
// Accepts connections (Beast's listener): each gets a strand of its own and an HttpSession.
#include <cstdint>
#include <memory>

#include "net/beast.h"

namespace gridleap::net {

class SharedState;

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  // Binds and listens on ep. Throws Error naming --listen if it cannot.
  Listener(asio::io_context& ioc, tcp::endpoint ep, std::shared_ptr<SharedState> sh);
  uint16_t port() const { return acceptor_.local_endpoint().port(); }
  void run() { do_accept(); }
  // Closes the acceptor on its strand; connections already accepted go on.
  void stop();

 private:
  void do_accept();
  void on_accept(beast::error_code ec, tcp::socket socket);

  asio::io_context& ioc_;
  tcp::acceptor acceptor_;
  std::shared_ptr<SharedState> sh_;
};

}  // namespace gridleap::net
