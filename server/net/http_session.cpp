#include "net/http_session.h"

#include <boost/beast/websocket/rfc6455.hpp>
#include <chrono>
#include <string>

#include "net/http_routes.h"
#include "net/shared_state.h"
#include "net/websocket_session.h"

namespace gridleap::net {

HttpSession::HttpSession(tcp::socket&& socket, std::shared_ptr<SharedState> sh)
    : stream_(std::move(socket)), sh_(std::move(sh)) {}

void HttpSession::run() {
  asio::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::do_read, shared_from_this()));
}

void HttpSession::do_read() {
  parser_.emplace();
  parser_->body_limit(kMaxMessageBytes);
  parser_->header_limit(16 * 1024);
  stream_.expires_after(std::chrono::seconds(30));
  http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::on_read, shared_from_this()));
}

void HttpSession::on_read(beast::error_code ec, std::size_t) {
  if (ec == http::error::end_of_stream) return do_close();
  if (ec == http::error::body_limit || ec == http::error::header_limit) {
    Request req;
    req.version(11);
    req.keep_alive(false);
    sh_->metrics.count_http(413);
    return write(error_response(req, http::status::payload_too_large, "too_large",
                                "request over " + std::to_string(kMaxMessageBytes) + " bytes"));
  }
  if (ec) {
    // Bytes that are not HTTP get a 400; a timeout, a reset or a clean close gets nothing.
    if (ec != beast::error::timeout && ec != asio::error::operation_aborted && !parser_->is_header_done() &&
        buffer_.size() > 0) {
      Request req;
      req.version(11);
      req.keep_alive(false);
      return write(error_response(req, http::status::bad_request, "bad_request", "malformed HTTP: " + ec.message()));
    }
    return;
  }
  Request req = parser_->release();
  if (beast::websocket::is_upgrade(req)) return upgrade(std::move(req));
  auto self = shared_from_this();
  handle_request(sh_, std::move(req), [self](Response res) {
    asio::post(self->stream_.get_executor(), [self, res = std::move(res)]() mutable { self->write(std::move(res)); });
  });
}

void HttpSession::upgrade(Request req) {
  auto reject = [&](http::status st, const std::string& code, const std::string& msg) {
    sh_->metrics.sessions_rejected++;
    sh_->metrics.count_http(int(st));
    write(error_response(req, st, code, msg));
  };
  std::string path(req.target().substr(0, req.target().find('?')));
  if (path != "/api/v1/stream") return reject(http::status::not_found, "not_found", "WebSocket only at /api/v1/stream");
  if (sh_->draining) return reject(http::status::service_unavailable, "shutting_down", "server shutting down");
  bool has_auth = req.find(http::field::authorization) != req.end();
  if (has_auth && !sh_->bearer_ok(req)) return reject(http::status::unauthorized, "unauthorized", "wrong bearer token");
  if (++sh_->streams > sh_->cfg.max_sessions) {
    sh_->streams--;
    return reject(http::status::service_unavailable, "too_many_sessions",
                  "at most " + std::to_string(sh_->cfg.max_sessions) + " stream sessions");
  }
  // Without a header the token may still come in the hello message.
  bool authed = sh_->cfg.token.empty() || has_auth;
  stream_.expires_never();
  std::make_shared<WebsocketSession>(stream_.release_socket(), sh_, authed)->run(std::move(req));
}

void HttpSession::write(Response res) {
  res_ = std::make_shared<Response>(std::move(res));
  bool keep = res_->keep_alive();
  http::async_write(stream_, *res_, [self = shared_from_this(), keep](beast::error_code ec, std::size_t) {
    if (ec) return;
    if (!keep || self->sh_->draining) return self->do_close();
    self->do_read();
  });
}

void HttpSession::do_close() {
  beast::error_code ec;
  stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
}

}  // namespace gridleap::net
