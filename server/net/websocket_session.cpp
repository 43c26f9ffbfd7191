#include "net/websocket_session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iterator>

#include "core/error.h"
#include "net/protocol.h"
#include "net/scene_slot.h"
#include "net/shared_state.h"
#include "render/render_params.h"

namespace gridleap::net {

namespace websocket = beast::websocket;

namespace {
constexpr const char* kClientTypes[] = {"hello", "open", "camera", "tf", "viewport", "options", "ack"};
constexpr size_t kMaxTexts = 64;  // queued text messages per session
}  // namespace

WebsocketSession::WebsocketSession(tcp::socket&& socket, std::shared_ptr<SharedState> sh, bool authed)
    : ws_(std::move(socket)), sh_(std::move(sh)), authed_(authed) {
  tokens_ = 2 * sh_->cfg.max_messages_per_second;
  last_refill_ = Clock::now();
}

WebsocketSession::~WebsocketSession() {
  if (slot_) slot_->close();
  sh_->metrics.send_queue_bytes -= queued_bytes_;
  if (accepted_) {
    sh_->metrics.sessions--;
    sh_->leave(id_);
  }
  sh_->streams--;
}

void WebsocketSession::run(Request req) {
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws_.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, kServerName); }));
  ws_.read_message_max(kMaxMessageBytes);
  ws_.auto_fragment(false);
  ws_.async_accept(req, beast::bind_front_handler(&WebsocketSession::on_accept, shared_from_this()));
}

void WebsocketSession::shutdown() {
  asio::post(ws_.get_executor(), [self = shared_from_this()] {
    self->send_error("shutting_down", "server shutting down", false);
    self->close_after_ = websocket::close_code::going_away;
    self->pending_.reset();
    self->maybe_write();
  });
}

void WebsocketSession::deliver_frame(std::shared_ptr<OutFrame> f) {
  asio::post(ws_.get_executor(),
             [self = shared_from_this(), f = std::move(f)]() mutable { self->queue_frame(std::move(f)); });
}

void WebsocketSession::deliver_error(const std::string& code, const std::string& msg) {
  asio::post(ws_.get_executor(), [self = shared_from_this(), code, msg] { self->send_error(code, msg, false); });
}

void WebsocketSession::on_accept(beast::error_code ec) {
  if (ec) return;
  accepted_ = true;
  sh_->metrics.sessions++;
  sh_->metrics.sessions_total++;
  id_ = sh_->join(weak_from_this());
  std::weak_ptr<StreamSink> sink = std::static_pointer_cast<StreamSink>(shared_from_this());
  slot_ = sh_->render.open_stream(sink);
  if (sh_->draining) shutdown();
  do_read();
}

void WebsocketSession::do_read() {
  ws_.async_read(buffer_, beast::bind_front_handler(&WebsocketSession::on_read, shared_from_this()));
}

void WebsocketSession::on_read(beast::error_code ec, std::size_t) {
  if (ec) {
    // Closed, reset, or a message over the limit (Beast closes with 1009 "too big").
    if (slot_) slot_->close();
    return;
  }
  sh_->metrics.messages_received++;
  bool text = ws_.got_text();
  std::string msg = beast::buffers_to_string(buffer_.data());
  buffer_.consume(buffer_.size());
  if (!text) {
    if (allow_message()) send_error("bad_message", "binary messages are not accepted from clients", false);
  } else {
    handle_message(msg);
  }
  if (close_after_) {
    maybe_write();
    return;  // no more reads once a fatal error is on its way
  }
  do_read();
}

bool WebsocketSession::allow_message() {
  const double rate = sh_->cfg.max_messages_per_second, burst = 2 * rate;
  auto now = Clock::now();
  double dt = std::chrono::duration<double>(now - last_refill_).count();
  last_refill_ = now;
  tokens_ = std::min(burst, tokens_ + dt * rate);
  if (tokens_ >= 1) {
    tokens_ -= 1;
    return true;
  }
  if (now - last_rate_error_ > std::chrono::seconds(1)) {
    last_rate_error_ = now;
    send_error("rate_limited",
               "more than " + std::to_string(int(rate)) + " messages per second; messages are dropped", false);
  }
  return false;
}

// --- client messages ---

void WebsocketSession::handle_message(const std::string& msg) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(msg);
  } catch (const std::exception& e) {
    if (allow_message()) send_error("malformed_json", std::string("message: ") + e.what(), false);
    return;
  }
  // An ack of a frame sent is never dropped: there is at most one per frame, and a dropped one
  // would leave two frames unacknowledged for good, so the stream would stall (every other
  // message, an ack of no frame sent included, counts towards the rate).
  auto t = j.find("type"), seq = j.find("seq");
  bool frame_ack = j.is_object() && t != j.end() && *t == "ack" && seq != j.end() && seq->is_number_unsigned() &&
                   seq->get<uint64_t>() < next_seq_;
  if (!frame_ack && !allow_message()) return;
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    return send_error("schema", "message: expected a JSON object with a string 'type'", false);
  std::string type = j["type"];
  if (std::find_if(std::begin(kClientTypes), std::end(kClientTypes), [&](const char* t) { return type == t; }) ==
      std::end(kClientTypes))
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
  if (type == "open") return on_open(j, input);
  if (type == "camera") return on_camera(j, input);
  if (type == "tf") return on_tf(j, input);
  if (type == "viewport") return on_viewport(j, input);
  if (type == "options") return on_options(j, input);
}

void WebsocketSession::on_hello(const nlohmann::json& j) {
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
  nlohmann::json w = {{"type", "welcome"},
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

void WebsocketSession::on_ack(uint64_t seq) {
  if (seq >= next_seq_) return send_error("bad_message", "ack: frame " + std::to_string(seq) + " was never sent", false);
  if (seq > acked_) acked_ = uint32_t(seq);
  unacked_ = int(next_seq_ - 1 - acked_);
  maybe_write();
}

void WebsocketSession::on_open(const nlohmann::json& j, uint32_t input) {
  std::string id = j["dataset"];
  if (!sh_->catalog.contains(id))
    return send_error("unknown_dataset", "open: dataset '" + id + "' is not in the catalog", false);
  nlohmann::json info;
  try {
    info = sh_->catalog.describe(id);
  } catch (const std::exception& e) {
    return send_error("unknown_dataset", "open: dataset '" + id + "' cannot be opened: " + e.what(), false);
  }
  slot_->set_dataset(id, input);
  if (auto tf = sh_->catalog.default_tf(id)) slot_->set_tf(*tf, input, false);  // the catalog's default
  send_text({{"type", "opened"}, {"dataset", info}}, false);
}

void WebsocketSession::on_camera(const nlohmann::json& j, uint32_t input) {
  Camera c;
  try {
    c = camera_from_json(j["camera"], "camera");
  } catch (const UsageError& e) {
    return send_error("bad_camera", e.what(), false);
  }
  slot_->set_camera(c, input, j.value("moving", true));
}

void WebsocketSession::on_tf(const nlohmann::json& j, uint32_t input) {
  TransferFunction tf;
  try {
    tf = tf_from_json(j["tf"], "tf");
  } catch (const UsageError& e) {
    return send_error("bad_tf", e.what(), false);
  }
  slot_->set_tf(tf, input, j.value("moving", false));
}

void WebsocketSession::on_viewport(const nlohmann::json& j, uint32_t input) {
  double dpr = j.value("dpr", 1.0);
  long w = std::lround(j["width"].get<int>() * dpr), h = std::lround(j["height"].get<int>() * dpr);
  if (w < 1 || h < 1 || w > kMaxViewport || h > kMaxViewport)
    return send_error("bad_viewport",
                      "viewport: " + std::to_string(w) + "x" + std::to_string(h) + " device pixels, outside 1.." +
                          std::to_string(kMaxViewport),
                      false);
  slot_->set_viewport(int(w), int(h), input);
}

void WebsocketSession::on_options(const nlohmann::json& j, uint32_t input) {
  StreamOptions o = slot_->options();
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
  try {
    apply_mode_json(j, o.modes, "options");
  } catch (const UsageError& e) {
    return send_error("bad_options", e.what(), false);
  }
  slot_->set_options(o, input);
}

// --- sending ---

void WebsocketSession::send_error(const std::string& code, const std::string& msg, bool fatal) {
  sh_->metrics.count_error(code);
  nlohmann::json e = {{"type", "error"}, {"code", code}, {"message", msg}};
  if (fatal) {
    e["fatal"] = true;
    close_after_ = websocket::close_code::policy_error;
  }
  send_text(e, false);
}

void WebsocketSession::send_text(const nlohmann::json& j, bool droppable) {
  // Bounded: a client that does not read loses old stats first, then old messages.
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

void WebsocketSession::queue_frame(std::shared_ptr<OutFrame> f) {
  if (pending_) {
    sh_->metrics.frames_skipped++;  // the newer picture replaces one never sent
    adjust_queued(-int64_t(pending_->bytes.size()));
  }
  adjust_queued(int64_t(f->bytes.size()));
  pending_ = std::move(f);
  maybe_write();
}

void WebsocketSession::adjust_queued(int64_t d) {
  queued_bytes_ += d;
  sh_->metrics.send_queue_bytes += d;
}

// One write at a time: texts first (errors, stats), then the close if one is due, then the
// waiting frame if the client has acknowledged enough.
void WebsocketSession::maybe_write() {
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
  if (pending_ && unacked_.load() < kMaxUnackedFrames) write_frame();
}

void WebsocketSession::write_frame() {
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

void WebsocketSession::observe_latency(const OutFrame& f) {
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

void WebsocketSession::on_write(beast::error_code ec, std::size_t n) {
  writing_ = false;
  if (ec) {
    closed_ = true;
    if (slot_) slot_->close();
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

}  // namespace gridleap::net
