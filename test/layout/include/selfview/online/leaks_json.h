// A product header that includes nlohmann-json: check_product_headers.cmake
// must reject it (ctest product_headers_rejects_json).
#pragma once
#include <nlohmann/json.hpp>
