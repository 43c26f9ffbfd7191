#pragma once
// One stream session (Beast's websocket_session): parses, validates and applies the client's
// messages to its scene slot, and sends what the render thread delivers under flow control: at
// most kMaxUnackedFrames frames unacknowledged, one frame waiting (the newest wins), a bounded
// queue of text messages (old stats go first). Errors travel as error codes on the async path.
#include <atomic>
#include <boost/beast/websocket.hpp>
#include <cstdint>
#include <deque>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>

#include "net/beast.h"
#include "net/protocol.h"
#include "net/render_service.h"

namespace gridleap::net {

class SharedState;
class SceneSlot;

class WebsocketSession : public std::enable_shared_from_this<WebsocketSession>, public StreamSink {
 public:
  // authed: the upgrade carried the right bearer token, or none is needed; else hello must.
  WebsocketSession(tcp::socket&& socket, std::shared_ptr<SharedState> sh, bool authed);
  ~WebsocketSession() override;

  // Accepts the handshake of req, the upgrade request.
  void run(Request req);
  // From Server::stop, on any thread: a last error, then a going-away close.
  void shutdown();

  // StreamSink (render thread).
  void deliver_frame(std::shared_ptr<OutFrame> f) override;
  void deliver_error(const std::string& code, const std::string& msg) override;
  bool congested() const override { return unacked_.load() >= kMaxUnackedFrames; }

 private:
  void on_accept(beast::error_code ec);
  void do_read();
  void on_read(beast::error_code ec, std::size_t);
  bool allow_message();  // the per-session rate limit (a token bucket)

  void handle_message(const std::string& msg);
  void on_hello(const nlohmann::json& j);
  void on_ack(uint64_t seq);
  void on_open(const nlohmann::json& j, uint32_t input);
  void on_camera(const nlohmann::json& j, uint32_t input);
  void on_tf(const nlohmann::json& j, uint32_t input);
  void on_viewport(const nlohmann::json& j, uint32_t input);
  void on_options(const nlohmann::json& j, uint32_t input);

  void send_error(const std::string& code, const std::string& msg, bool fatal);
  void send_text(const nlohmann::json& j, bool droppable);
  void queue_frame(std::shared_ptr<OutFrame> f);
  void adjust_queued(int64_t d);
  void maybe_write();
  void write_frame();
  void observe_latency(const OutFrame& f);
  void on_write(beast::error_code ec, std::size_t n);

  beast::websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  std::shared_ptr<SharedState> sh_;
  std::shared_ptr<SceneSlot> slot_;
  uint64_t id_ = 0;
  bool accepted_ = false, authed_, helloed_ = false, writing_ = false, closed_ = false;
  std::optional<beast::websocket::close_code> close_after_;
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

}  // namespace gridleap::net
