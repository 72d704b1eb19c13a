#include "selfview/online/options_file.h"

#include <cmath>
#include <functional>
#include <map>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "selfview/io.h"

namespace selfview::online {

namespace {

struct Field {
  std::function<void(const YAML::Node&, OnlineOptions&)> read;
  std::function<void(YAML::Emitter&, const OnlineOptions&)> write;
};

template <typename T>
Field field(T OnlineOptions::*member) {
  return {[member](const YAML::Node& n, OnlineOptions& o) { o.*member = n.as<T>(); },
          [member](YAML::Emitter& e, const OnlineOptions& o) { e << o.*member; }};
}

const std::map<std::string, Field>& fields() {
  static const std::map<std::string, Field> f = {
      {"update_limit_deg", field(&OnlineOptions::update_limit_deg)},
      {"update_limit_mm", field(&OnlineOptions::update_limit_mm)},
      {"recalibrate_limit_deg", field(&OnlineOptions::recalibrate_limit_deg)},
      {"recalibrate_limit_mm", field(&OnlineOptions::recalibrate_limit_mm)},
      {"update_method",
       {[](const YAML::Node& n, OnlineOptions& o) { o.update_method = parse_update_method(n.as<std::string>()); },
        [](YAML::Emitter& e, const OnlineOptions& o) { e << to_string(o.update_method); }}},
      {"recalibration_method",
       {[](const YAML::Node& n, OnlineOptions& o) {
          o.recalibration_method = parse_recalibration_method(n.as<std::string>());
        },
        [](YAML::Emitter& e, const OnlineOptions& o) { e << to_string(o.recalibration_method); }}},
      {"min_recalibration_corners", field(&OnlineOptions::min_recalibration_corners)},
      {"max_prediction_offset_px", field(&OnlineOptions::max_prediction_offset_px)},
      {"max_reprojection_px", field(&OnlineOptions::max_reprojection_px)},
      {"max_residual_px", field(&OnlineOptions::max_residual_px)},
      {"min_corners", field(&OnlineOptions::min_corners)},
      {"filter", field(&OnlineOptions::filter)},
      {"filter_time_constant_s", field(&OnlineOptions::filter_time_constant_s)},
      {"jump_threshold", field(&OnlineOptions::jump_threshold)},
      {"stale_after_s", field(&OnlineOptions::stale_after_s)},
      {"lost_after_s", field(&OnlineOptions::lost_after_s)},
      {"sigma_px", field(&OnlineOptions::sigma_px)},
      {"max_corner_std_sigmas", field(&OnlineOptions::max_corner_std_sigmas)},
      {"weigh_corners_by_covariance", field(&OnlineOptions::weigh_corners_by_covariance)},
      {"estimate_jaw_opening", field(&OnlineOptions::estimate_jaw_opening)},
      {"use_side_lines", field(&OnlineOptions::use_side_lines)},
      {"side_line_floor_px", field(&OnlineOptions::side_line_floor_px)},
      {"max_side_line_residual_px", field(&OnlineOptions::max_side_line_residual_px)},
      {"corner_gamma",
       {[](const YAML::Node& n, OnlineOptions& o) { o.corners.gamma = n.as<double>(); },
        [](YAML::Emitter& e, const OnlineOptions& o) { e << o.corners.gamma; }}},
      {"corner_pixel_fit",
       {[](const YAML::Node& n, OnlineOptions& o) { o.corners.pixel_line_fit = n.as<bool>(); },
        [](YAML::Emitter& e, const OnlineOptions& o) { e << o.corners.pixel_line_fit; }}},
  };
  return f;
}

}  // namespace

OnlineOptions load_online_options(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw FileError(path + ": cannot open the on-line options file");
  } catch (const YAML::Exception& e) {
    throw FileError(path + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap()) throw FileError(path + ": expected a map of on-line options");
  OnlineOptions o;
  for (const auto& kv : root) {
    // A key that is not a scalar ("? : " is a null key; "[a]: 1" a list) would
    // throw yaml-cpp's conversion error, not the documented FileError.
    if (!kv.first.IsScalar()) throw FileError(path + ": a key that is not a name (a null, list or map)");
    const std::string key = kv.first.as<std::string>();
    if (key == "version") {
      if (kv.second.as<int>(0) != 1) throw FileError(path + ": key 'version': expected 1");
      continue;
    }
    const auto it = fields().find(key);
    if (it == fields().end()) throw FileError(path + ": unknown key '" + key + "'");
    try {
      it->second.read(kv.second, o);
    } catch (const std::exception& e) {
      throw FileError(path + ": key '" + key + "': " + e.what());
    }
  }
  try {
    o.validate();
  } catch (const std::invalid_argument& e) {
    throw FileError(path + ": " + e.what());
  }
  return o;
}

std::string online_options_yaml(const OnlineOptions& o, const std::string& comment) {
  YAML::Emitter e;
  e.SetDoublePrecision(6);
  e << YAML::BeginMap << YAML::Key << "version" << YAML::Value << 1;
  for (const auto& [key, f] : fields()) {
    e << YAML::Key << key << YAML::Value;
    f.write(e, o);
  }
  e << YAML::EndMap;
  std::ostringstream out;
  if (!comment.empty()) {
    std::istringstream in(comment);
    std::string line;
    while (std::getline(in, line)) out << "# " << line << "\n";
  }
  out << e.c_str() << "\n";
  return out.str();
}

}  // namespace selfview::online
