#pragma once
// One HTTP connection (Beast's http_session): reads requests with bounded parsers, answers each
// through the routes (a render answers later, from the render thread, posted back to this
// connection's strand), keeps the connection alive as the client asks, and hands an upgrade to
// /api/v1/stream over to a WebsocketSession.
#include <memory>
#include <optional>

#include "net/beast.h"

namespace gridleap::net {

class SharedState;

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& socket, std::shared_ptr<SharedState> sh);
  void run();

 private:
  void do_read();
  void on_read(beast::error_code ec, std::size_t);
  void upgrade(Request req);
  void write(Response res);
  void do_close();

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::shared_ptr<SharedState> sh_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<Response> res_;
};

}  // namespace gridleap::net
