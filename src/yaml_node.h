// Private header of the file readers (the scenario reader in selfview_core,
// the calibration files in selfview_calib): a YAML node together with its
// file and dotted key path, so that every error names both.
//
// `Keys` says how a reader reports and what it counts as missing:
//   using Error = ...;                      the exception thrown (constructed from the message)
//   static constexpr const char* kTopLevel; how fail() names the empty path
//   static constexpr bool kNullIsMissing;   whether `key: ~` counts as missing
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <yaml-cpp/yaml.h>

namespace selfview::yaml {

template <typename Keys>
class Node {
 public:
  using Error = typename Keys::Error;

  Node(YAML::Node n, std::string file, std::string path)
      : n_(std::move(n)), file_(std::move(file)), path_(std::move(path)) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw Error(file_ + ": key '" + (path_.empty() ? std::string(Keys::kTopLevel) : path_) + "': " + what);
  }
  bool has(const std::string& key) const {
    return n_.IsMap() && n_[key] && !(Keys::kNullIsMissing && n_[key].IsNull());
  }
  Node operator[](const std::string& key) const {
    if (!n_.IsMap()) fail("expected a mapping");
    const YAML::Node c = n_[key];
    const std::string p = path_.empty() ? key : path_ + "." + key;
    if (!c || (Keys::kNullIsMissing && c.IsNull())) throw Error(file_ + ": key '" + p + "' is missing");
    return Node(c, file_, p);
  }
  Node at(size_t i) const { return Node(n_[i], file_, path_ + "[" + std::to_string(i) + "]"); }
  std::vector<std::string> keys() const {
    if (!n_.IsMap()) fail("expected a mapping");
    std::vector<std::string> out;
    for (const auto& kv : n_) out.push_back(kv.first.Scalar());
    return out;
  }
  bool is_sequence() const { return n_.IsSequence(); }
  size_t size() const {
    if (!n_.IsSequence()) fail("expected a list");
    return n_.size();
  }
  std::string str() const {
    if (!n_.IsScalar()) fail("expected a scalar");
    return n_.Scalar();
  }
  double number() const {
    const std::string s = str();
    double v = 0.0;
    try {
      v = n_.as<double>();  // yaml-cpp reads .nan / .inf as YAML 1.2 floats
    } catch (const YAML::Exception&) {
      fail("expected a number, got '" + s + "'");
    }
    if (!std::isfinite(v)) fail("expected a finite number, got '" + s + "'");
    return v;
  }
  double positive() const {
    const double v = number();
    if (!(v > 0.0)) fail("expected a positive number, got " + str());
    return v;
  }
  double non_negative() const {
    const double v = number();
    if (v < 0.0) fail("expected a number >= 0, got " + str());
    return v;
  }
  int integer(int min_value) const {
    const double v = number();
    if (v != std::floor(v) || v < min_value || v > 1e9)
      fail("expected a whole number >= " + std::to_string(min_value) + ", got " + str());
    return int(v);
  }
  bool boolean() const {
    try {
      return n_.as<bool>();
    } catch (const YAML::Exception&) {
      fail("expected true or false, got '" + str() + "'");
    }
  }
  double number_or(const std::string& key, double fallback) const {
    return has(key) ? (*this)[key].number() : fallback;
  }
  Eigen::VectorXd numbers(int n) const {
    if (!n_.IsSequence() || int(n_.size()) != n) fail("expected a list of " + std::to_string(n) + " numbers");
    Eigen::VectorXd v(n);
    for (int i = 0; i < n; ++i) v(i) = at(size_t(i)).number();
    return v;
  }
  Eigen::Vector3d vec3() const { return numbers(3); }
  /// n x n matrix as n*n numbers row-major.
  Eigen::MatrixXd matrix(int n) const {
    const Eigen::VectorXd v = numbers(n * n);
    Eigen::MatrixXd m(n, n);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) m(r, c) = v(r * n + c);
    return m;
  }
  /// A rigid transform: 16 numbers row-major, rotation orthonormal with det +1.
  Eigen::Isometry3d transform() const {
    const Eigen::Matrix4d T = matrix(4);
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0.0 ||
        (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12)
      fail("not a rigid transform (rotation not orthonormal with det +1, or last row not 0 0 0 1)");
    Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
    // Re-orthonormalise the printed rotation to machine precision.
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    out.linear() = svd.matrixU() * svd.matrixV().transpose();
    out.translation() = T.topRightCorner<3, 1>();
    return out;
  }
  /// Symmetric positive semi-definite n x n (row-major), within round-off.
  Eigen::MatrixXd covariance(int n) const {
    const Eigen::MatrixXd m = matrix(n);
    const double scale = m.cwiseAbs().maxCoeff();
    if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) fail("a covariance must be symmetric");
    for (int i = 0; i < n; ++i)
      if (m(i, i) < 0.0) fail("a covariance has no negative diagonal entry");
    return 0.5 * (m + m.transpose());
  }
  /// The file's `version` key must be `supported`.
  void check_version(int supported) const {
    const int v = (*this)["version"].integer(1);
    if (v != supported)
      (*this)["version"].fail("this selfview reads version " + std::to_string(supported) + ", got " +
                              std::to_string(v));
  }
  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }

 private:
  YAML::Node n_;
  std::string file_, path_;
};

}  // namespace selfview::yaml
