#pragma once
// JSON inputs: parse as the server and the CLI do (a text that does not parse, or holds a
// number beyond double, is a user's error like gridleap::Error), then the body. A nlohmann type_error or out_of_range escaping the body is a
// finding: it means a schema admitted a document that the code behind it reads as another type.
#include <nlohmann/json.hpp>

#include "fuzz_util.h"

namespace gridleap::fuzz {

template <class F>
int fuzz_json(const uint8_t* data, size_t n, F&& body) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(data, data + n);
  } catch (const nlohmann::json::exception&) {  // parse_error, or out_of_range for 1e999
    return 0;
  }
  expect_errors_only([&] { body(j); });
  return 0;
}

}  // namespace gridleap::fuzz
