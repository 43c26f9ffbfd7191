#pragma once
// The Beast and Asio names the server's files share (Beast's examples' beast.hpp and net.hpp),
// kept to server/net: nothing outside this library includes a network header.
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <functional>

namespace gridleap::net {

namespace beast = boost::beast;
namespace http = beast::http;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;
// Answers one request; callable from any thread (the session posts the write to its strand).
using Send = std::function<void(Response)>;

// The Server header of every answer and of the WebSocket handshake.
inline constexpr const char* kServerName = "gridleap/" GRIDLEAP_VERSION;

}  // namespace gridleap::net
