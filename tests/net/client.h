#pragma once
// Test clients over real loopback sockets: a synchronous HTTP client and a WebSocket stream
// client (Boost.Beast), plus helpers to start a server on a free port with the reference engine.
#include <gtest/gtest.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "net/protocol.h"
#include "net/server.h"
#include "test_paths.h"

namespace gridleap::test {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using json = nlohmann::json;

// Small sources keep the suite quick under ASan.
inline std::vector<std::string> test_procedural() {
  return {"procedural:marschner-lobb?size=32", "procedural:mandelbulb?size=48"};
}

inline net::ServerConfig test_config() {
  net::ServerConfig c;
  c.port = 0;
  c.renderer.engine = Engine::Reference;
  c.renderer.threads = 2;
  c.renderer.pool_mb = 64;
  c.cache_mb = 64;
  c.procedural = test_procedural();
  c.web_root = std::string(gridleap::test::source_dir()) + "/client/web";
  c.max_messages_per_second = 1000;
  return c;
}

struct HttpResult {
  int status = 0;
  std::string body;
  std::map<std::string, std::string> headers;
  json parse() const { return json::parse(body); }
};

inline HttpResult http_request(uint16_t port, http::verb verb, const std::string& target,
                               const std::string& body = "",
                               const std::map<std::string, std::string>& headers = {}) {
  asio::io_context ioc;
  beast::tcp_stream stream(ioc);
  stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::string_body> req{verb, target, 11};
  req.set(http::field::host, "127.0.0.1");
  for (auto& [k, v] : headers) req.set(k, v);
  if (!body.empty() || verb == http::verb::post) {
    req.set(http::field::content_type, "application/json");
    req.body() = body;
    req.prepare_payload();
  }
  stream.expires_after(std::chrono::seconds(120));
  http::write(stream, req);
  beast::flat_buffer buf;
  http::response_parser<http::string_body> parser;
  parser.body_limit(256u << 20);
  http::read(stream, buf, parser);
  auto& res = parser.get();
  HttpResult r;
  r.status = int(res.result_int());
  r.body = res.body();
  for (auto& f : res) r.headers[std::string(f.name_string())] = std::string(f.value());
  beast::error_code ec;
  stream.socket().shutdown(tcp::socket::shutdown_both, ec);
  return r;
}

inline HttpResult http_get(uint16_t port, const std::string& target,
                           const std::map<std::string, std::string>& headers = {}) {
  return http_request(port, http::verb::get, target, "", headers);
}

struct Message {
  bool binary = false;
  json j;  // text messages
  net::FrameHeader h;  // binary messages
  std::vector<uint8_t> payload;
  std::string type() const { return binary ? "frame" : j.value("type", ""); }
};

class StreamClient {
 public:
  explicit StreamClient(uint16_t port, std::optional<std::string> bearer = {}) : ws_(ioc_) {
    ws_.next_layer().connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws_.set_option(websocket::stream_base::decorator([bearer](websocket::request_type& req) {
      if (bearer) req.set(http::field::authorization, "Bearer " + *bearer);
    }));
    ws_.handshake("127.0.0.1", "/api/v1/stream");
  }
  ~StreamClient() {
    beast::error_code ec;
    ws_.next_layer().close(ec);
  }

  void send(const json& j) { send_text(j.dump()); }
  void send_text(const std::string& s) {
    ws_.text(true);
    ws_.write(asio::buffer(s));
  }
  void send_binary(const std::vector<uint8_t>& b) {
    ws_.binary(true);
    ws_.write(asio::buffer(b));
  }

  // The next message within timeout; nullopt on timeout. Throws on a closed socket.
  std::optional<Message> read(std::chrono::milliseconds timeout = std::chrono::seconds(60)) {
    if (!reading_) {
      reading_ = true;
      got_ = false;
      ws_.async_read(buf_, [this](beast::error_code ec, std::size_t) {
        got_ = true;
        reading_ = false;
        ec_ = ec;
      });
    }
    ioc_.restart();
    ioc_.run_for(timeout);
    if (!got_) return std::nullopt;
    if (ec_) throw beast::system_error(ec_);
    Message m;
    m.binary = ws_.got_binary();
    std::string data = beast::buffers_to_string(buf_.data());
    buf_.consume(buf_.size());
    if (m.binary) {
      size_t off = 0;
      m.h = net::decode_frame(reinterpret_cast<const uint8_t*>(data.data()), data.size(), &off);
      m.payload.assign(data.begin() + off, data.end());
    } else {
      m.j = json::parse(data);
    }
    return m;
  }

  // Reads until pred(message) holds (acking frames when ack is set); fails the test on timeout.
  Message read_until(const std::function<bool(const Message&)>& pred, bool ack = true,
                     std::chrono::milliseconds timeout = std::chrono::seconds(120),
                     std::vector<Message>* seen = nullptr) {
    auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
      if (left.count() <= 0) throw std::runtime_error("timed out waiting for a message");
      auto m = read(left);
      if (!m) throw std::runtime_error("timed out waiting for a message");
      if (m->binary && ack) send({{"type", "ack"}, {"seq", m->h.seq}});
      if (seen) seen->push_back(*m);
      if (pred(*m)) return *m;
    }
  }
  Message expect(const std::string& type) {
    return read_until([&](const Message& m) { return m.type() == type; });
  }
  Message expect_error(const std::string& code) {
    auto m = read_until([](const Message& m) { return m.type() == "error"; });
    EXPECT_EQ(m.j.value("code", ""), code) << m.j.dump();
    return m;
  }

  json hello() {
    send({{"type", "hello"}, {"protocol", 1}});
    return expect("welcome").j;
  }
  // hello, open, viewport: the stream is running afterwards.
  json start(const std::string& dataset, int w, int h) {
    hello();
    send({{"type", "viewport"}, {"width", w}, {"height", h}});
    send({{"type", "open"}, {"dataset", dataset}});
    return expect("opened").j;
  }
  Message converged_frame(uint32_t input) {
    return read_until([&](const Message& m) {
      return m.binary && (m.h.flags & net::kFlagConverged) && m.h.input == input;
    });
  }

 private:
  asio::io_context ioc_;
  websocket::stream<tcp::socket> ws_;
  beast::flat_buffer buf_;
  bool reading_ = false, got_ = false;
  beast::error_code ec_;
};

// Resident set of this process, bytes.
inline uint64_t rss_bytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
  return 0;
}

// The value of an unlabelled Prometheus series.
inline double metric(const std::string& text, const std::string& name) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(name + " ", 0) == 0) return std::stod(line.substr(name.size() + 1));
  throw std::runtime_error("no metric " + name);
}

inline std::filesystem::path temp_dir(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() /
           ("gridleap_net_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

}  // namespace gridleap::test
