#include "net/http_routes.h"

#include <cctype>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "core/error.h"
#include "net/shared_state.h"
#include "render/render_params.h"
#include "store/chunk_cache.h"

namespace gridleap::net {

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

Response error_response(const Request& req, http::status st, const std::string& code, const std::string& msg) {
  return json_response(req, st, {{"error", {{"code", code}, {"message", msg}}}});
}

namespace {

using Shared = std::shared_ptr<SharedState>;

bool is_get(const Request& req) { return req.method() == http::verb::get || req.method() == http::verb::head; }

Response get_only(const Request& req) {
  return error_response(req, http::status::method_not_allowed, "method", "GET only");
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

// /livez, /readyz, /openapi.json and /proto/...: open to all, no token. Nothing for other paths.
std::optional<Response> public_document(const SharedState& sh, const Request& req, const std::string& path) {
  if (path == "/livez") return make_response(req, http::status::ok, "ok\n", "text/plain");
  if (path == "/readyz") {
    bool ready = sh.render.running() && !sh.draining;
    return make_response(req, ready ? http::status::ok : http::status::service_unavailable,
                         ready ? "ready\n" : "not ready\n", "text/plain");
  }
  if (path == "/openapi.json") {
    const std::string_view* doc = proto_file("openapi.json");
    if (!doc) return error_response(req, http::status::not_found, "not_found", "no OpenAPI document");
    return make_response(req, http::status::ok, std::string(*doc), "application/json");
  }
  if (path.rfind("/proto/", 0) == 0) {
    const std::string_view* doc = proto_file(path.substr(7));
    if (!doc) return error_response(req, http::status::not_found, "not_found", "no such file: " + path);
    bool md = path.size() > 3 && path.substr(path.size() - 3) == ".md";
    return make_response(req, http::status::ok, std::string(*doc),
                         md ? "text/markdown; charset=utf-8" : "application/json");
  }
  return std::nullopt;
}

Response metrics(SharedState& sh, const Request& req) {
  if (!is_get(req)) return get_only(req);
  CacheStats c = sh.catalog.cache_totals();
  sh.metrics.cache_hits = c.hits;
  sh.metrics.cache_misses = c.misses;
  sh.metrics.cache_bytes = c.bytes;
  sh.metrics.fetch_requests = c.fetch_requests;
  sh.metrics.fetch_bytes = c.fetch_bytes;
  sh.metrics.fetch_retries = c.fetch_retries;
  sh.metrics.fetch_seconds = c.fetch_ms / 1000.0;
  if (auto d = DiskChunkCache::from_env()) {
    auto ds = d->stats();
    sh.metrics.disk_cache_hits = ds.hits;
    sh.metrics.disk_cache_misses = ds.misses;
    sh.metrics.disk_cache_bytes = ds.bytes;
  }
  return make_response(req, http::status::ok, sh.metrics.prometheus(), "text/plain; version=0.0.4");
}

Response dataset_list(SharedState& sh, const Request& req) {
  if (!is_get(req)) return get_only(req);
  nlohmann::json list = nlohmann::json::array();
  for (auto& id : sh.catalog.ids()) {
    try {
      list.push_back(sh.catalog.describe(id));
    } catch (const std::exception& e) {
      list.push_back({{"id", id}, {"error", e.what()}});
    }
  }
  return json_response(req, http::status::ok, list);
}

// /api/v1/datasets/ID and /api/v1/datasets/ID/histogram[?bins=N]; rest is what follows the slash.
Response dataset(SharedState& sh, const Request& req, std::string rest, const std::string& query) {
  if (!is_get(req)) return get_only(req);
  bool hist = false;
  const std::string hs = "/histogram";
  if (rest.size() > hs.size() && rest.compare(rest.size() - hs.size(), hs.size(), hs) == 0) {
    hist = true;
    rest = rest.substr(0, rest.size() - hs.size());
  }
  if (!sh.catalog.contains(rest))
    return error_response(req, http::status::not_found, "unknown_dataset",
                          "dataset '" + rest + "' is not in the catalog");
  if (!hist) return json_response(req, http::status::ok, sh.catalog.describe(rest));
  int bins = 256;
  if (query.rfind("bins=", 0) == 0) {
    std::string b = query.substr(5);
    if (b.empty() || b.size() > 5 || b.find_first_not_of("0123456789") != std::string::npos || std::stoi(b) < 1 ||
        std::stoi(b) > 4096)
      return error_response(req, http::status::bad_request, "bad_request", "bins: expected an integer in [1, 4096]");
    bins = std::stoi(b);
  }
  nlohmann::json h = bins == 256 ? sh.catalog.histogram(rest) : sh.catalog.histogram(rest, bins);
  return json_response(req, http::status::ok, h);
}

// The body of POST /api/v1/render, once it passed render-request.schema.json. Throws UsageError
// naming the field.
RenderRequest parse_render_request(const nlohmann::json& body) {
  RenderRequest rr;
  rr.dataset = body["dataset"];
  RenderSpec spec;
  spec.camera = rr.camera;
  spec.tf = rr.tf;
  spec.frame = rr.params;
  apply_render_json(body, spec);
  rr.camera = *spec.camera;
  rr.tf = *spec.tf;
  rr.params = spec.frame;
  if (spec.background) std::copy(spec.background->begin(), spec.background->end(), rr.background);
  rr.format = parse_image_format(body.value("format", std::string("png")));
  rr.quality = body.value("quality", 90);
  return rr;
}

// A finished render as its HTTP answer; headers is the request without its body.
Response render_response(const Request& headers, RenderResult r) {
  if (r.status != 200) {
    const char* code = r.status == 400 ? "bad_request" : r.status == 503 ? "unavailable" : "render_failed";
    return error_response(headers, http::status(r.status), code, r.error);
  }
  Response res{http::status::ok, headers.version()};
  res.set(http::field::server, kServerName);
  res.set(http::field::content_type, r.content_type);
  res.set(http::field::cache_control, "no-store");
  nlohmann::json stats = r.stats.to_json();
  stats.erase("per_pass");  // a header stays short; the total holds the sums
  res.set("X-Gridleap-Stats", stats.dump());
  res.keep_alive(headers.keep_alive());
  res.body().assign(reinterpret_cast<const char*>(r.bytes.data()), r.bytes.size());
  res.prepare_payload();
  return res;
}

void render(const Shared& sh, const Request& req, const Send& send) {
  if (req.method() != http::verb::post)
    return send(error_response(req, http::status::method_not_allowed, "method", "POST only"));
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
    // An unknown dataset is a 404 whatever else is wrong with the body.
    std::string id = body["dataset"];
    if (!sh->catalog.contains(id))
      return send(error_response(req, http::status::not_found, "unknown_dataset",
                                 "dataset '" + id + "' is not in the catalog"));
    rr = parse_render_request(body);
    if (!body.contains("tf"))
      if (auto tf = sh->catalog.default_tf(id)) rr.tf = *tf;
  } catch (const UsageError& e) {
    return send(error_response(req, http::status::bad_request, "bad_request", e.what()));
  }
  auto headers = std::make_shared<Request>(req);  // for the answer
  headers->body().clear();
  bool ok = sh->render.submit(std::move(rr), [send, headers](RenderResult r) {
    send(render_response(*headers, std::move(r)));
  });
  if (!ok)
    send(error_response(req, http::status::service_unavailable, "busy",
                        sh->draining ? "server shutting down" : "render queue full"));
}

// POST /api/v1/jobs: a movie job queued (202, its status and where to poll).
Response job_submit(SharedState& sh, const Request& req) {
  if (req.method() != http::verb::post)
    return error_response(req, http::status::method_not_allowed, "method", "POST only");
  nlohmann::json body;
  try {
    body = nlohmann::json::parse(req.body());
  } catch (const std::exception& e) {
    return error_response(req, http::status::bad_request, "malformed_json", std::string("request body: ") + e.what());
  }
  try {
    nlohmann::json st = sh.jobs.submit(body);
    auto res = json_response(req, http::status::accepted, st);
    res.set(http::field::location, "/api/v1/jobs/" + st["id"].get<std::string>());
    return res;
  } catch (const JobService::NotFound& e) {
    return error_response(req, http::status::not_found, "unknown_dataset", e.what());
  } catch (const JobService::Busy& e) {
    return error_response(req, http::status::service_unavailable, "busy", e.what());
  }
}

// GET /api/v1/jobs/ID (progress) and /api/v1/jobs/ID/frames.zip|frames.mp4 (the output).
Response job(SharedState& sh, const Request& req, const std::string& rest) {
  if (!is_get(req)) return get_only(req);
  auto slash = rest.find('/');
  std::string id = rest.substr(0, slash);
  if (slash == std::string::npos) {
    auto st = sh.jobs.status(id);
    if (!st) return error_response(req, http::status::not_found, "unknown_job", "no job '" + id + "'");
    return json_response(req, http::status::ok, *st);
  }
  std::string file = rest.substr(slash + 1);
  if (file != "frames.zip" && file != "frames.mp4")
    return error_response(req, http::status::not_found, "not_found", "no such endpoint: " + file);
  bool known = false;
  std::string path = sh.jobs.output(id, file, &known);
  if (!known) return error_response(req, http::status::not_found, "unknown_job", "no job '" + id + "'");
  if (path.empty()) {
    auto st = sh.jobs.status(id);
    std::string state = st ? (*st)["state"].get<std::string>() : "gone";
    if (state == "done")  // only an mp4 can be missing from a finished job
      return error_response(req, http::status::not_found, "no_mp4",
                            "job '" + id + "' has no MP4 (no ffmpeg on the server, frames not PNG, or ffmpeg failed)");
    return error_response(req, http::status::conflict, "not_ready",
                          "job '" + id + "' is " + state);
  }
  std::ifstream f(path, std::ios::binary);
  if (!f)
    return error_response(req, http::status::not_found, "unknown_job", "job '" + id + "' output is gone");
  std::ostringstream ss;
  ss << f.rdbuf();
  auto res = make_response(req, http::status::ok, ss.str(), file == "frames.zip" ? "application/zip" : "video/mp4");
  res.set(http::field::content_disposition, "attachment; filename=\"" + id + "-" + file + "\"");
  return res;
}

// The API behind the token; false when path is none of its endpoints.
bool api(const Shared& sh, const Request& req, const std::string& path, const std::string& query,
         const Send& send) {
  const std::string ds = "/api/v1/datasets";
  if (path == "/metrics")
    send(metrics(*sh, req));
  else if (path == ds || path == ds + "/")
    send(dataset_list(*sh, req));
  else if (path.rfind(ds + "/", 0) == 0)
    send(dataset(*sh, req, path.substr(ds.size() + 1), query));
  else if (path == "/api/v1/render")
    render(sh, req, send);
  else if (path == "/api/v1/jobs" || path == "/api/v1/jobs/")
    send(job_submit(*sh, req));
  else if (path.rfind("/api/v1/jobs/", 0) == 0)
    send(job(*sh, req, path.substr(13)));
  else
    return false;
  return true;
}

// The web client: cfg.web_root, or the source tree's client/web.
Response static_file(const SharedState& sh, const Request& req, const std::string& path) {
  if (!is_get(req)) return get_only(req);
  std::string p = path == "/" ? "/index.html" : path;
  if (!safe_static_path(p)) return error_response(req, http::status::not_found, "not_found", "no such file");
  std::string root = sh.cfg.web_root.empty() ? GRIDLEAP_WEB_ROOT : sh.cfg.web_root;
  std::ifstream f(root + p, std::ios::binary);
  if (!f || std::filesystem::is_directory(root + p))
    return error_response(req, http::status::not_found, "not_found", "no such file: " + path);
  std::ostringstream ss;
  ss << f.rdbuf();
  return make_response(req, http::status::ok, ss.str(), mime_type(p));
}

}  // namespace

void handle_request(const Shared& sh, Request&& req, Send send) {
  std::string target(req.target());
  auto q = target.find('?');
  std::string path = target.substr(0, q);
  std::string query = q == std::string::npos ? "" : target.substr(q + 1);
  Send counted = [sh, send = std::move(send)](Response r) {
    sh->metrics.count_http(int(r.result_int()));
    send(std::move(r));
  };
  if (auto doc = public_document(*sh, req, path)) return counted(std::move(*doc));
  bool is_api = path == "/metrics" || path.rfind("/api/", 0) == 0;
  if (is_api && !sh->bearer_ok(req)) {
    auto r = error_response(req, http::status::unauthorized, "unauthorized", "missing or wrong bearer token");
    r.set(http::field::www_authenticate, "Bearer");
    return counted(std::move(r));
  }
  try {
    if (api(sh, req, path, query, counted)) return;
    if (is_api) return counted(error_response(req, http::status::not_found, "not_found", "no such endpoint: " + path));
  } catch (const UsageError& e) {
    return counted(error_response(req, http::status::bad_request, "bad_request", e.what()));
  } catch (const std::exception& e) {
    return counted(error_response(req, http::status::internal_server_error, "internal", e.what()));
  }
  counted(static_file(*sh, req, path));
}

}  // namespace gridleap::net
