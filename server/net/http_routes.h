#pragma once
// The HTTP side of the server, one request at a time: health and proto/ documents, the REST API
// (/api/v1/datasets, /api/v1/render, /api/v1/jobs, /metrics, behind the bearer token) and the
// web client's files. The session that read the request owns the connection; these only build answers.
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "net/beast.h"

namespace gridleap::net {

class SharedState;

// Answers req through send, at once or (a render) later from the render thread.
void handle_request(const std::shared_ptr<SharedState>& sh, Request&& req, Send send);

Response make_response(const Request& req, http::status st, std::string body, const std::string& type);
Response json_response(const Request& req, http::status st, const nlohmann::json& j);
// {"error": {"code": code, "message": msg}}, the API's one error shape.
Response error_response(const Request& req, http::status st, const std::string& code, const std::string& msg);

}  // namespace gridleap::net
