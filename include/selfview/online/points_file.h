// 2D-3D correspondences as CSV (the input of `selfview pose`).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace selfview::online {

/// CSV rows X,Y,Z,u,v (metres, distorted pixels); '#' comments, blank lines
/// and one header line of non-numbers are skipped. Appends to *model and *px.
/// Throws selfview::FileError naming the file and line.
void read_points_csv(const std::string& path, std::vector<Eigen::Vector3d>* model, std::vector<Eigen::Vector2d>* px);

}  // namespace selfview::online
