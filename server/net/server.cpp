// The server in Beast's style: a listener accepts on a strand per connection; an http_session
// reads requests with bounded parsers and answers them (or hands a render to the render thread
// and answers when it is done); an upgrade becomes a websocket_session, which parses, validates
// and applies client messages and sends frames under flow control (at most kMaxUnackedFrames
// unacknowledged, newest frame wins). Errors travel as error codes on the async path.
#include "net/server.h"

#include <boost/asio.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "net/catalog.h"
#include "net/metrics.h"
#include "net/protocol.h"
#include "net/render_service.h"

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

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
  if (p.empty() || p.size() > 5 || p.find_first_not_of("0123456789") != std::string::npos ||
      std::stoul(p) > 65535)
    throw UsageError("--listen: bad port in '" + s + "'");
  if (h != "localhost") {
    boost::system::error_code ec;
    asio::ip::make_address(h, ec);
    if (ec) throw UsageError("--listen: '" + h + "' is not an IP address");
  }
  *host = h;
  *port = uint16_t(std::stoul(p));
}

namespace {

using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;
using Send = std::function<void(Response)>;

const char* kServerName = "gridleap/" GRIDLEAP_VERSION;

class WebsocketSession;

constexpr const char* kClientTypes[] = {"hello", "open", "camera", "tf", "viewport", "options", "ack"};

// What every session shares.
struct Shared {
  ServerConfig cfg;
  Catalog catalog;
  Metrics metrics;
  Schemas schemas;
  RenderService render;
  std::atomic<bool> draining{false};
  std::atomic<int> streams{0};  // slots taken, from upgrade to session end
  std::mutex mu;
  std::map<uint64_t, std::weak_ptr<WebsocketSession>> sessions;
  uint64_t next_session = 1;

  explicit Shared(ServerConfig c)
      : cfg(std::move(c)),
        catalog(cfg.data_dir, cfg.procedural, cfg.cache_mb << 20),
        render(catalog, metrics, cfg.renderer, cfg.max_http_renders) {}

  bool token_ok(std::string_view t) const { return constant_time_equal(t, cfg.token); }
  // An Authorization: Bearer header, when a token is set.
  bool bearer_ok(const Request& req) const {
    if (cfg.token.empty()) return true;
    auto it = req.find(http::field::authorization);
    if (it == req.end()) return false;
    std::string_view v(it->value().data(), it->value().size());
    const std::string_view pre = "Bearer ";
    if (v.substr(0, pre.size()) != pre) return false;
    return token_ok(v.substr(pre.size()));
  }
};

Response make_response(const Request& req, http::status st, std::string body, const std::string& type) {
  Response res{st, req.version()};
  res.set(http::field::server, kServerName);
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

Response json_response(const Request& req, http::status st, const nlohmann::json& j) {
  return make_response(req, st, j.dump(), "application/json");
}

Response error_response(const Request& req, http::status st, const std::string& code,
                        const std::string& msg) {
  return json_response(req, st, {{"error", {{"code", code}, {"message", msg}}}});
}

std::string mime_type(const std::string& path) {
  auto ext = std::filesystem::path(path).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  return "application/octet-stream";
}

// Only plain relative names below the web root: no "..", no hidden files, no tests.
bool safe_static_path(const std::string& p) {
  if (p.empty() || p[0] != '/' || p.size() > 256) return false;
  for (char c : p)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '/' || c == '.' || c == '_' || c == '-'))
      return false;
  if (p.find("..") != std::string::npos || p.find("//") != std::string::npos ||
      p.find("/.") != std::string::npos)
    return false;
  return p.rfind("/tests/", 0) != 0;
}

void handle_render(const std::shared_ptr<Shared>& sh, const Request& req, Send send) {
  nlohmann::json body;
  try {
    body = nlohmann::json::parse(req.body());
  } catch (const std::exception& e) {
    return send(error_response(req, http::status::bad_request, "malformed_json",
                               std::string("request body: ") + e.what()));
  }
  RenderRequest rr;
  try {
    sh->schemas.validate("render-request", body, "request body");
    rr.dataset = body["dataset"];
    if (!sh->catalog.contains(rr.dataset))
      return send(error_response(req, http::status::not_found, "unknown_dataset",
                                 "dataset '" + rr.dataset + "' is not in the catalog"));
    if (body.contains("camera")) rr.camera = camera_from_json(body["camera"], "camera");
    if (body.contains("tf")) rr.tf = tf_from_json(body["tf"], "tf");
    rr.params.width = body.value("width", 512);
    rr.params.height = body.value("height", 512);
    rr.params.full_res = body.value("full_res", false);
    rr.params.shading = body.value("shading", false);
    rr.params.step = body.value("step", rr.params.step);
    rr.params.ert = body.value("ert", rr.params.ert);
    rr.params.pixel_error = body.value("pixel_error", rr.params.pixel_error);
    rr.params.max_passes = body.value("max_passes", rr.params.max_passes);
    rr.format = parse_image_format(body.value("format", std::string("png")));
    rr.quality = body.value("quality", 90);
    if (body.contains("background"))
      for (int i = 0; i < 3; ++i) rr.background[i] = body["background"][i].get<float>();
  } catch (const UsageError& e) {
    return send(error_response(req, http::status::bad_request, "bad_request", e.what()));
  }
  auto started = std::make_shared<Request>(req);  // headers for the answer
  started->body().clear();
  bool ok = sh->render.submit(std::move(rr), [send, started](RenderResult r) {
    if (r.status != 200) {
      auto st = http::status(r.status);
      const char* code = r.status == 400 ? "bad_request" : r.status == 503 ? "unavailable" : "render_failed";
      return send(error_response(*started, st, code, r.error));
    }
    Response res{http::status::ok, started->version()};
    res.set(http::field::server, kServerName);
    res.set(http::field::content_type, r.content_type);
    res.set(http::field::cache_control, "no-store");
    nlohmann::json stats = r.stats.to_json();
    stats.erase("per_pass");  // a header stays short; the total holds the sums
    res.set("X-Gridleap-Stats", stats.dump());
    res.keep_alive(started->keep_alive());
    res.body().assign(reinterpret_cast<const char*>(r.bytes.data()), r.bytes.size());
    res.prepare_payload();
    send(std::move(res));
  });
  if (!ok)
    send(error_response(req, http::status::service_unavailable, "busy",
                        sh->draining ? "server shutting down" : "render queue full"));
}

void handle_http(const std::shared_ptr<Shared>& sh, Request&& req, Send send) {
  std::string target(req.target());
  std::string path = target.substr(0, target.find('?'));
  std::string query = target.find('?') == std::string::npos ? "" : target.substr(target.find('?') + 1);
  auto counted = [sh, send](Response r) {
    sh->metrics.count_http(int(r.result_int()));
    send(std::move(r));
  };
  bool get = req.method() == http::verb::get || req.method() == http::verb::head;
  if (path == "/livez") return counted(make_response(req, http::status::ok, "ok\n", "text/plain"));
  if (path == "/readyz") {
    bool ready = sh->render.running() && !sh->draining;
    return counted(make_response(req, ready ? http::status::ok : http::status::service_unavailable,
                                 ready ? "ready\n" : "not ready\n", "text/plain"));
  }
  if (path == "/openapi.json") {
    const std::string_view* doc = proto_file("openapi.json");
    if (!doc) return counted(error_response(req, http::status::not_found, "not_found", "no OpenAPI document"));
    return counted(make_response(req, http::status::ok, std::string(*doc), "application/json"));
  }
  if (path.rfind("/proto/", 0) == 0) {
    const std::string_view* doc = proto_file(path.substr(7));
    if (!doc) return counted(error_response(req, http::status::not_found, "not_found", "no such file: " + path));
    return counted(make_response(req, http::status::ok, std::string(*doc),
                                 path.size() > 3 && path.substr(path.size() - 3) == ".md" ? "text/markdown; charset=utf-8"
                                                                                           : "application/json"));
  }
  bool api = path == "/metrics" || path.rfind("/api/", 0) == 0;
  if (api && !sh->bearer_ok(req)) {
    auto r = error_response(req, http::status::unauthorized, "unauthorized",
                            "missing or wrong bearer token");
    r.set(http::field::www_authenticate, "Bearer");
    return counted(std::move(r));
  }
  try {
    if (path == "/metrics") {
      if (!get) return counted(error_response(req, http::status::method_not_allowed, "method", "GET only"));
      CacheStats c = sh->catalog.cache_totals();
      sh->metrics.cache_hits = c.hits;
      sh->metrics.cache_misses = c.misses;
      sh->metrics.cache_bytes = c.bytes;
      return counted(make_response(req, http::status::ok, sh->metrics.prometheus(),
                                   "text/plain; version=0.0.4"));
    }
    const std::string ds = "/api/v1/datasets";
    if (path == ds || path == ds + "/") {
      if (!get) return counted(error_response(req, http::status::method_not_allowed, "method", "GET only"));
      nlohmann::json list = nlohmann::json::array();
      for (auto& id : sh->catalog.ids()) {
        try {
          list.push_back(sh->catalog.describe(id));
        } catch (const std::exception& e) {
          list.push_back({{"id", id}, {"error", e.what()}});
        }
      }
      return counted(json_response(req, http::status::ok, list));
    }
    if (path.rfind(ds + "/", 0) == 0) {
      if (!get) return counted(error_response(req, http::status::method_not_allowed, "method", "GET only"));
      std::string rest = path.substr(ds.size() + 1);
      bool hist = false;
      const std::string hs = "/histogram";
      if (rest.size() > hs.size() && rest.compare(rest.size() - hs.size(), hs.size(), hs) == 0) {
        hist = true;
        rest = rest.substr(0, rest.size() - hs.size());
      }
      if (!sh->catalog.contains(rest))
        return counted(error_response(req, http::status::not_found, "unknown_dataset",
                                      "dataset '" + rest + "' is not in the catalog"));
      if (!hist) return counted(json_response(req, http::status::ok, sh->catalog.describe(rest)));
      int bins = 256;
      if (query.rfind("bins=", 0) == 0) {
        std::string b = query.substr(5);
        if (b.empty() || b.size() > 5 || b.find_first_not_of("0123456789") != std::string::npos ||
            std::stoi(b) < 1 || std::stoi(b) > 4096)
          return counted(error_response(req, http::status::bad_request, "bad_request",
                                        "bins: expected an integer in [1, 4096]"));
        bins = std::stoi(b);
      }
      nlohmann::json h = bins == 256 ? sh->catalog.histogram(rest) : sh->catalog.histogram(rest, bins);
      return counted(json_response(req, http::status::ok, h));
    }
    if (path == "/api/v1/render") {
      if (req.method() != http::verb::post)
        return counted(error_response(req, http::status::method_not_allowed, "method", "POST only"));
      return handle_render(sh, req, counted);
    }
    if (api) return counted(error_response(req, http::status::not_found, "not_found", "no such endpoint: " + path));
  } catch (const UsageError& e) {
    return counted(error_response(req, http::status::bad_request, "bad_request", e.what()));
  } catch (const std::exception& e) {
    return counted(error_response(req, http::status::internal_server_error, "internal", e.what()));
  }
  // The web client.
  if (!get) return counted(error_response(req, http::status::method_not_allowed, "method", "GET only"));
  std::string p = path == "/" ? "/index.html" : path;
  if (!safe_static_path(p))
    return counted(error_response(req, http::status::not_found, "not_found", "no such file"));
  std::string root = sh->cfg.web_root.empty() ? GRIDLEAP_WEB_ROOT : sh->cfg.web_root;
  std::ifstream f(root + p, std::ios::binary);
  if (!f || std::filesystem::is_directory(root + p))
    return counted(error_response(req, http::status::not_found, "not_found", "no such file: " + path));
  std::ostringstream ss;
  ss << f.rdbuf();
  counted(make_response(req, http::status::ok, ss.str(), mime_type(p)));
}

// --- WebSocket stream session ---

class WebsocketSession : public std::enable_shared_from_this<WebsocketSession>, public StreamSink {
 public:
  WebsocketSession(tcp::socket&& socket, std::shared_ptr<Shared> sh, bool authed)
      : ws_(std::move(socket)), sh_(std::move(sh)), authed_(authed) {
    tokens_ = burst();
    last_refill_ = Clock::now();
  }
  ~WebsocketSession() override {
    if (job_) job_->close();
    sh_->metrics.send_queue_bytes -= queued_bytes_;
    if (accepted_) {
      sh_->metrics.sessions--;
      std::lock_guard lk(sh_->mu);
      sh_->sessions.erase(id_);
    }
    sh_->streams--;
  }

  void run(Request req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, kServerName); }));
    ws_.read_message_max(kMaxMessageBytes);
    ws_.auto_fragment(false);
    ws_.async_accept(req, beast::bind_front_handler(&WebsocketSession::on_accept, shared_from_this()));
  }

  // From Server::stop, on any thread.
  void shutdown() {
    asio::post(ws_.get_executor(), [self = shared_from_this()] {
      self->send_error("shutting_down", "server shutting down", false);
      self->close_after_ = websocket::close_code::going_away;
      self->pending_.reset();
      self->maybe_write();
    });
  }

  // StreamSink (render thread).
  void deliver_frame(std::shared_ptr<OutFrame> f) override {
    asio::post(ws_.get_executor(), [self = shared_from_this(), f = std::move(f)]() mutable {
      self->queue_frame(std::move(f));
    });
  }
  void deliver_error(const std::string& code, const std::string& msg) override {
    asio::post(ws_.get_executor(), [self = shared_from_this(), code, msg] { self->send_error(code, msg, false); });
  }
  bool congested() const override { return unacked_.load() >= kMaxUnackedFrames; }

 private:
  double burst() const { return 2 * sh_->cfg.max_messages_per_second; }

  void on_accept(beast::error_code ec) {
    if (ec) return;
    accepted_ = true;
    sh_->metrics.sessions++;
    sh_->metrics.sessions_total++;
    {
      std::lock_guard lk(sh_->mu);
      id_ = sh_->next_session++;
      sh_->sessions[id_] = weak_from_this();
    }
    std::weak_ptr<StreamSink> sink = std::static_pointer_cast<StreamSink>(shared_from_this());
    job_ = sh_->render.open_stream(sink);
    if (sh_->draining) shutdown();
    do_read();
  }

  void do_read() {
    ws_.async_read(buffer_, beast::bind_front_handler(&WebsocketSession::on_read, shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec) {
      // Closed, reset, or a message over the limit (Beast closes with 1009 "too big").
      if (job_) job_->close();
      return;
    }
    sh_->metrics.messages_received++;
    bool text = ws_.got_text();
    std::string msg = beast::buffers_to_string(buffer_.data());
    buffer_.consume(buffer_.size());
    if (allow_message()) {
      if (!text)
        send_error("bad_message", "binary messages are not accepted from clients", false);
      else
        handle_message(msg);
    }
    if (close_after_) {
      maybe_write();
      return;  // no more reads once a fatal error is on its way
    }
    do_read();
  }

  bool allow_message() {
    auto now = Clock::now();
    double dt = std::chrono::duration<double>(now - last_refill_).count();
    last_refill_ = now;
    tokens_ = std::min(burst(), tokens_ + dt * sh_->cfg.max_messages_per_second);
    if (tokens_ >= 1) {
      tokens_ -= 1;
      return true;
    }
    if (now - last_rate_error_ > std::chrono::seconds(1)) {
      last_rate_error_ = now;
      send_error("rate_limited",
                 "more than " + std::to_string(int(sh_->cfg.max_messages_per_second)) +
                     " messages per second; messages are dropped",
                 false);
    }
    return false;
  }

  void handle_message(const std::string& msg) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(msg);
    } catch (const std::exception& e) {
      return send_error("malformed_json", std::string("message: ") + e.what(), false);
    }
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
      return send_error("schema", "message: expected a JSON object with a string 'type'", false);
    std::string type = j["type"];
    if (std::find_if(std::begin(kClientTypes), std::end(kClientTypes),
                     [&](const char* t) { return type == t; }) == std::end(kClientTypes))
      return send_error("bad_message", "message: unknown type '" + type + "'", false);
    try {
      sh_->schemas.validate(type, j, type);
    } catch (const UsageError& e) {
      return send_error("schema", e.what(), false);
    }
    if (type == "hello") return on_hello(j);
    if (!helloed_) return send_error("hello_required", type + ": send hello first", false);
    uint32_t input = j.value("id", uint32_t(0));
    if (type == "ack") return on_ack(j["seq"].get<uint64_t>());
    if (type == "open") {
      std::string id = j["dataset"];
      if (!sh_->catalog.contains(id))
        return send_error("unknown_dataset", "open: dataset '" + id + "' is not in the catalog", false);
      nlohmann::json info;
      try {
        info = sh_->catalog.describe(id);
      } catch (const std::exception& e) {
        return send_error("unknown_dataset", "open: dataset '" + id + "' cannot be opened: " + e.what(), false);
      }
      job_->set_dataset(id, input);
      return send_text({{"type", "opened"}, {"dataset", info}}, false);
    }
    if (type == "camera") {
      Camera c;
      try {
        c = camera_from_json(j["camera"], "camera");
      } catch (const UsageError& e) {
        return send_error("bad_camera", e.what(), false);
      }
      return job_->set_camera(c, input, j.value("moving", true));
    }
    if (type == "tf") {
      TransferFunction tf;
      try {
        tf = tf_from_json(j["tf"], "tf");
      } catch (const UsageError& e) {
        return send_error("bad_tf", e.what(), false);
      }
      return job_->set_tf(tf, input, j.value("moving", false));
    }
    if (type == "viewport") {
      double dpr = j.value("dpr", 1.0);
      long w = std::lround(j["width"].get<int>() * dpr), h = std::lround(j["height"].get<int>() * dpr);
      if (w < 1 || h < 1 || w > kMaxViewport || h > kMaxViewport)
        return send_error("bad_viewport",
                          "viewport: " + std::to_string(w) + "x" + std::to_string(h) +
                              " device pixels, outside 1.." + std::to_string(kMaxViewport),
                          false);
      return job_->set_viewport(int(w), int(h), input);
    }
    if (type == "options") {
      StreamOptions o = job_->options();
      o.shading = j.value("shading", o.shading);
      if (j.contains("quality")) {
        o.quality_moving = j["quality"].value("moving", o.quality_moving);
        o.quality_still = j["quality"].value("still", o.quality_still);
      }
      if (j.contains("still_format")) o.still_png = j["still_format"] == "png";
      o.moving_scale = j.value("moving_scale", o.moving_scale);
      o.moving_passes = j.value("moving_passes", o.moving_passes);
      o.settle_ms = j.value("settle_ms", o.settle_ms);
      o.preview = j.value("preview", o.preview);
      return job_->set_options(o, input);
    }
  }

  void on_hello(const nlohmann::json& j) {
    if (j["protocol"].get<int>() != kProtocolVersion)
      return send_error("protocol_version",
                        "hello: protocol " + std::to_string(j["protocol"].get<int>()) +
                            " not supported; this server speaks " + std::to_string(kProtocolVersion),
                        true);
    if (!authed_) {
      if (!j.contains("token") || !sh_->token_ok(j["token"].get<std::string>())) {
        sh_->metrics.sessions_rejected++;
        return send_error("unauthorized", "hello: missing or wrong token", true);
      }
      authed_ = true;
    }
    helloed_ = true;
    nlohmann::json w = {
        {"type", "welcome"},
        {"protocol", kProtocolVersion},
        {"server", kServerName},
        {"session", id_},
        {"engine", sh_->cfg.renderer.engine == Engine::Vulkan ? "vulkan" : "reference"},
        {"limits",
         {{"max_message_bytes", kMaxMessageBytes},
          {"max_viewport", kMaxViewport},
          {"max_unacked_frames", kMaxUnackedFrames},
          {"max_messages_per_second", sh_->cfg.max_messages_per_second}}}};
    send_text(w, false);
  }

  void on_ack(uint64_t seq) {
    if (seq >= next_seq_)
      return send_error("bad_message", "ack: frame " + std::to_string(seq) + " was never sent", false);
    if (seq > acked_) acked_ = uint32_t(seq);
    unacked_ = int(next_seq_ - 1 - acked_);
    maybe_write();
  }

  void send_error(const std::string& code, const std::string& msg, bool fatal) {
    sh_->metrics.count_error(code);
    nlohmann::json e = {{"type", "error"}, {"code", code}, {"message", msg}};
    if (fatal) {
      e["fatal"] = true;
      close_after_ = websocket::close_code::policy_error;
    }
    send_text(e, false);
  }

  void send_text(const nlohmann::json& j, bool droppable) {
    // Bounded: a client that does not read loses old stats first, then old messages.
    constexpr size_t kMaxTexts = 64;
    if (texts_.size() >= kMaxTexts) {
      auto it = std::find_if(texts_.begin(), texts_.end(), [](auto& t) { return t.second; });
      if (it != texts_.end())
        texts_.erase(it);
      else
        texts_.pop_front();
    }
    texts_.emplace_back(j.dump(), droppable);
    maybe_write();
  }

  void queue_frame(std::shared_ptr<OutFrame> f) {
    if (pending_) {
      sh_->metrics.frames_skipped++;  // the newer picture replaces one never sent
      adjust_queued(-int64_t(pending_->bytes.size()));
    }
    adjust_queued(int64_t(f->bytes.size()));
    pending_ = std::move(f);
    maybe_write();
  }

  void adjust_queued(int64_t d) {
    queued_bytes_ += d;
    sh_->metrics.send_queue_bytes += d;
  }

  void maybe_write() {
    if (writing_ || closed_) return;
    if (!texts_.empty()) {
      writing_text_ = std::move(texts_.front().first);
      texts_.pop_front();
      writing_ = true;
      ws_.text(true);
      ws_.async_write(asio::buffer(writing_text_),
                      beast::bind_front_handler(&WebsocketSession::on_write, shared_from_this()));
      return;
    }
    if (close_after_) {
      closed_ = true;
      ws_.async_close(*close_after_, [self = shared_from_this()](beast::error_code) {});
      return;
    }
    if (pending_ && unacked_.load() < kMaxUnackedFrames) {
      writing_frame_ = std::move(pending_);
      adjust_queued(-int64_t(writing_frame_->bytes.size()));
      uint32_t seq = next_seq_++;
      patch_frame_seq(writing_frame_->bytes, seq);
      writing_frame_->stats["seq"] = seq;
      unacked_ = int(next_seq_ - 1 - acked_);
      observe_latency(*writing_frame_);
      writing_ = true;
      ws_.binary(true);
      ws_.async_write(asio::buffer(writing_frame_->bytes),
                      beast::bind_front_handler(&WebsocketSession::on_write, shared_from_this()));
    }
  }

  void observe_latency(const OutFrame& f) {
    double s = std::chrono::duration<double>(Clock::now() - f.change_time).count();
    if (f.gen != last_first_gen_) {
      last_first_gen_ = f.gen;
      sh_->metrics.first_frame_seconds.observe(s);
    }
    if (f.converged && f.gen != last_converged_gen_) {
      last_converged_gen_ = f.gen;
      sh_->metrics.converged_seconds.observe(s);
    }
  }

  void on_write(beast::error_code ec, std::size_t n) {
    writing_ = false;
    if (ec) {
      closed_ = true;
      if (job_) job_->close();
      return;
    }
    sh_->metrics.bytes_sent += n;
    if (writing_frame_) {
      sh_->metrics.frames_sent++;
      if (writing_frame_->converged) sh_->metrics.frames_converged++;
      texts_.emplace_front(writing_frame_->stats.dump(), true);
      writing_frame_.reset();
    }
    writing_text_.clear();
    maybe_write();
  }

  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  std::shared_ptr<Shared> sh_;
  std::shared_ptr<StreamJob> job_;
  uint64_t id_ = 0;
  bool accepted_ = false, authed_, helloed_ = false, writing_ = false, closed_ = false;
  std::optional<websocket::close_code> close_after_;
  std::deque<std::pair<std::string, bool>> texts_;  // message, droppable
  std::string writing_text_;
  std::shared_ptr<OutFrame> pending_, writing_frame_;
  uint32_t next_seq_ = 1, acked_ = 0;
  std::atomic<int> unacked_{0};
  int64_t queued_bytes_ = 0;
  uint64_t last_first_gen_ = 0, last_converged_gen_ = 0;
  double tokens_ = 0;
  Clock::time_point last_refill_, last_rate_error_{};
};

// --- HTTP session ---

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& socket, std::shared_ptr<Shared> sh) : stream_(std::move(socket)), sh_(std::move(sh)) {}

  void run() {
    asio::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::do_read, shared_from_this()));
  }

 private:
  void do_read() {
    parser_.emplace();
    parser_->body_limit(kMaxMessageBytes);
    parser_->header_limit(16 * 1024);
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::on_read, shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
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
      if (ec != beast::error::timeout && ec != asio::error::operation_aborted && parser_->is_header_done() == false &&
          buffer_.size() > 0) {
        Request req;
        req.version(11);
        req.keep_alive(false);
        return write(error_response(req, http::status::bad_request, "bad_request", "malformed HTTP: " + ec.message()));
      }
      return;
    }
    Request req = parser_->release();
    if (websocket::is_upgrade(req)) return upgrade(std::move(req));
    auto self = shared_from_this();
    handle_http(sh_, std::move(req), [self](Response res) {
      asio::post(self->stream_.get_executor(), [self, res = std::move(res)]() mutable { self->write(std::move(res)); });
    });
  }

  void upgrade(Request req) {
    auto reject = [&](http::status st, const std::string& code, const std::string& msg) {
      sh_->metrics.sessions_rejected++;
      sh_->metrics.count_http(int(st));
      write(error_response(req, st, code, msg));
    };
    std::string path(req.target().substr(0, req.target().find('?')));
    if (path != "/api/v1/stream") return reject(http::status::not_found, "not_found", "WebSocket only at /api/v1/stream");
    if (sh_->draining) return reject(http::status::service_unavailable, "shutting_down", "server shutting down");
    bool has_auth = req.find(http::field::authorization) != req.end();
    if (has_auth && !sh_->bearer_ok(req))
      return reject(http::status::unauthorized, "unauthorized", "wrong bearer token");
    if (++sh_->streams > sh_->cfg.max_sessions) {
      sh_->streams--;
      return reject(http::status::service_unavailable, "too_many_sessions",
                    "at most " + std::to_string(sh_->cfg.max_sessions) + " stream sessions");
    }
    bool authed = sh_->cfg.token.empty() || has_auth;
    stream_.expires_never();
    std::make_shared<WebsocketSession>(stream_.release_socket(), sh_, authed)->run(std::move(req));
  }

  void write(Response res) {
    res_ = std::make_shared<Response>(std::move(res));
    bool keep = res_->keep_alive();
    http::async_write(stream_, *res_, [self = shared_from_this(), keep](beast::error_code ec, std::size_t) {
      if (ec) return;
      if (!keep || self->sh_->draining) return self->do_close();
      self->do_read();
    });
  }

  void do_close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::shared_ptr<Shared> sh_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<Response> res_;
};

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  Listener(asio::io_context& ioc, tcp::endpoint ep, std::shared_ptr<Shared> sh)
      : ioc_(ioc), acceptor_(asio::make_strand(ioc)), sh_(std::move(sh)) {
    beast::error_code ec;
    acceptor_.open(ep.protocol(), ec);
    if (!ec) acceptor_.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor_.bind(ep, ec);
    if (!ec) acceptor_.listen(asio::socket_base::max_listen_connections, ec);
    if (ec)
      throw Error("--listen: cannot listen on " + ep.address().to_string() + ":" +
                  std::to_string(ep.port()) + ": " + ec.message());
  }
  uint16_t port() const { return acceptor_.local_endpoint().port(); }
  void run() { do_accept(); }
  void stop() {
    asio::post(acceptor_.get_executor(), [self = shared_from_this()] {
      beast::error_code ec;
      self->acceptor_.close(ec);
    });
  }

 private:
  void do_accept() {
    acceptor_.async_accept(asio::make_strand(ioc_),
                           beast::bind_front_handler(&Listener::on_accept, shared_from_this()));
  }
  void on_accept(beast::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || !acceptor_.is_open()) return;
    if (!ec) std::make_shared<HttpSession>(std::move(socket), sh_)->run();
    do_accept();
  }

  asio::io_context& ioc_;
  tcp::acceptor acceptor_;
  std::shared_ptr<Shared> sh_;
};

}  // namespace

struct Server::Impl {
  std::shared_ptr<Shared> sh;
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
  impl_->sh = std::make_shared<Shared>(std::move(cfg));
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
  std::vector<std::shared_ptr<WebsocketSession>> live;
  {
    std::lock_guard lk(sh.mu);
    for (auto& [id, w] : sh.sessions)
      if (auto s = w.lock()) live.push_back(s);
  }
  for (auto& s : live) s->shutdown();
  live.clear();
  // The render thread finishes its pass and answers waiting renders with 503.
  sh.render.stop();
  auto deadline = Clock::now() + std::chrono::milliseconds(1500);
  while (sh.streams.load() > 0 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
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
