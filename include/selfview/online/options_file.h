// The on-line calibrator's settings as a YAML file (config/online.yaml):
// every OnlineOptions field under its own name, SI units and degrees /
// millimetres only where the field's name says so. Keys left out keep their
// defaults; an unknown key, a wrong type or an invalid value is an error
// naming the file and the key.
#pragma once

#include <string>

#include "selfview/online/calibrator.h"

namespace selfview::online {

/// Throws selfview::FileError naming the file and key.
OnlineOptions load_online_options(const std::string& path);
/// The YAML text of a set of options (with `comment` as a header comment).
std::string online_options_yaml(const OnlineOptions& o, const std::string& comment = "");

}  // namespace selfview::online
