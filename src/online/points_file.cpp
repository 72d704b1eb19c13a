#include "selfview/online/points_file.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "selfview/io.h"

namespace selfview::online {

void read_points_csv(const std::string& path, std::vector<Eigen::Vector3d>* model, std::vector<Eigen::Vector2d>* px) {
  std::ifstream in(path);
  if (!in) throw selfview::FileError(path + ": cannot open the points file");
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r,") == std::string::npos) continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ss(line);
    double v[5];
    int n = 0;
    while (n < 5 && ss >> v[n]) ++n;
    std::string rest;
    const bool extra = bool(ss >> rest);
    if (n == 0 && model->empty() && lineno == 1) continue;  // a header
    if (n != 5 || extra)
      throw selfview::FileError(path + ": line " + std::to_string(lineno) + ": expected 5 numbers X,Y,Z,u,v");
    for (double x : v)
      if (!std::isfinite(x)) throw selfview::FileError(path + ": line " + std::to_string(lineno) + ": not finite");
    model->emplace_back(v[0], v[1], v[2]);
    px->emplace_back(v[3], v[4]);
  }
  if (model->empty()) throw selfview::FileError(path + ": no points");
}

}  // namespace selfview::online
