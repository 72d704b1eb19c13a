#include "cli_io.h"

#include <stdexcept>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "selfview/io.h"

namespace selfview::cli {

cv::Mat read_grey(const std::string& path) {
  const cv::Mat img = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (img.empty()) throw FileError(path + ": cannot read the image (missing, empty or not an image)");
  if (img.depth() != CV_8U) throw FileError(path + ": expected an 8-bit image");
  if (img.channels() == 1) return img;
  if (img.channels() != 3 && img.channels() != 4)
    throw FileError(path + ": expected a grey, BGR or BGRA image, not " + std::to_string(img.channels()) +
                    " channels");
  cv::Mat grey;
  cv::cvtColor(img, grey, img.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return grey;
}

std::string png_bytes(const cv::Mat& image) {
  std::vector<unsigned char> buf;
  if (!cv::imencode(".png", image, buf)) throw std::runtime_error("PNG encoding failed");
  return std::string(buf.begin(), buf.end());
}

nlohmann::json corners_json(const std::vector<detect::CornerObservation>& corners) {
  nlohmann::json j = nlohmann::json::object();
  for (const detect::CornerObservation& o : corners) {
    const detect::CornerQuality& q = o.quality;
    nlohmann::json c = {{"px", {o.px.x(), o.px.y()}},
                        {"visible", o.visible},
                        {"quality",
                         {{"residual_px", {q.residual_px[0], q.residual_px[1]}},
                          {"point_sigma_px", {q.point_sigma_px[0], q.point_sigma_px[1]}},
                          {"inliers", {q.inliers[0], q.inliers[1]}},
                          {"angle_deg", q.angle_deg},
                          {"gradient", q.gradient},
                          {"offset_px", q.offset_px},
                          {"search_radius_px", q.search_radius_px},
                          {"std_px", q.std_px}}}};
    if (!o.visible) c["reason"] = o.reason;
    j[o.name] = c;
  }
  return j;
}

}  // namespace selfview::cli
