#include "net/listener.h"

#include <string>

#include "core/error.h"
#include "net/http_session.h"

namespace gridleap::net {

Listener::Listener(asio::io_context& ioc, tcp::endpoint ep, std::shared_ptr<SharedState> sh)
    : ioc_(ioc), acceptor_(asio::make_strand(ioc)), sh_(std::move(sh)) {
  beast::error_code ec;
  acceptor_.open(ep.protocol(), ec);
  if (!ec) acceptor_.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) acceptor_.bind(ep, ec);
  if (!ec) acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  if (ec)
    throw Error("--listen: cannot listen on " + ep.address().to_string() + ":" + std::to_string(ep.port()) + ": " +
                ec.message());
}

void Listener::stop() {
  asio::post(acceptor_.get_executor(), [self = shared_from_this()] {
    beast::error_code ec;
    self->acceptor_.close(ec);
  });
}

void Listener::do_accept() {
  acceptor_.async_accept(asio::make_strand(ioc_), beast::bind_front_handler(&Listener::on_accept, shared_from_this()));
}

void Listener::on_accept(beast::error_code ec, tcp::socket socket) {
  if (ec == asio::error::operation_aborted || !acceptor_.is_open()) return;
  // A failed accept (out of descriptors, a reset) costs that connection only.
  if (!ec) std::make_shared<HttpSession>(std::move(socket), sh_)->run();
  do_accept();
}

}  // namespace gridleap::net
