// A ray-casting renderer through the real camera model. Every output pixel
// is mapped back through the distortion (eq 4, closed form) to its exact
// ray, which is intersected with the scene's planes and boxes, so lens
// distortion, perspective and occlusion are exact. Pixels that straddle an
// edge are supersampled (adaptive; flat pixels are shaded once).
//
// Primitives are given in the camera frame. Radiance is in [0, 1] (albedo
// times Lambertian shading with ambient); imaging.h turns it into grey
// levels with blur, noise and quantisation.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "selfview/camera.h"

namespace selfview::sim {

/// A tileable grey texture with values around 1 (a multiplier of the albedo).
struct Texture {
  int size = 0;  ///< a power of two
  std::vector<float> values;  ///< size x size, row-major
  /// Bilinear, periodic; u and v in texels (|u|, |v| < 2^23).
  float sample(float u, float v) const {
    const int iu0 = int(u) - (u < float(int(u))), iv0 = int(v) - (v < float(int(v)));  // floor
    const float a = u - float(iu0), b = v - float(iv0);
    const int mask = size - 1;
    const int iu = iu0 & mask, iv = iv0 & mask, ju = (iu + 1) & mask, jv = (iv + 1) & mask;
    const float* r0 = &values[size_t(iv) * size_t(size)];
    const float* r1 = &values[size_t(jv) * size_t(size)];
    return (1 - b) * ((1 - a) * r0[iu] + a * r0[ju]) + b * ((1 - a) * r1[iu] + a * r1[ju]);
  }
};

/// A table-top texture: a few octaves of value noise with a faint grain,
/// values in about [0.7, 1.3] (1 +- contrast x 0.3; contrast 0: all 1).
/// Deterministic for a seed.
std::shared_ptr<const Texture> make_table_texture(std::uint64_t seed, int size = 512, double contrast = 1.0);

/// A material on a plane, in the plane's own x-y coordinates (metres).
struct PlaneMaterial {
  enum class Kind {
    kUniform,   ///< constant albedo
    kDiscGrid,  ///< board of albedo `albedo` with discs of `disc_albedo` at (i pitch, j pitch)
    kTexture,   ///< a procedural texture (table top), modulating `albedo`
  };
  Kind kind = Kind::kUniform;
  float albedo = 0.8f;
  float disc_albedo = 0.05f;
  int cols = 0, rows = 0;
  double pitch = 0.01, disc_radius = 0.0025;
  double texture_period_m = 0.16;  ///< the texture tile's size on the plane (largest features 1/4 of it)
  std::shared_ptr<const Texture> texture;
  /// kDiscGrid: ink strokes printed beside the discs, of `disc_albedo`. For
  /// each disc (row-major, rows x cols, or empty: none) its strokes as
  /// segments relative to the disc centre (metres), `mark_half_width_m`
  /// wide each side; a disc's strokes reach at most one pitch to its +x.
  struct Stroke {
    Eigen::Vector2f a, b;
  };
  std::vector<std::vector<Stroke>> marks;
  double mark_half_width_m = 0.0002;
};

/// Marks printed beside the discs of a cols x rows grid (PlaneMaterial::marks):
/// with `digits` each disc's number (1 + row * cols + col) in seven-segment
/// strokes in the gap to its +x, vertically centred; with `lines` a stroke
/// under it (+y) as long as its diameter. Every stroke keeps `clearance_m`
/// from every disc rim; `stroke_m` is the stroke width. Throws
/// std::invalid_argument when the gap between the discs cannot hold them.
std::vector<std::vector<PlaneMaterial::Stroke>> make_plate_marks(int cols, int rows, double pitch_m,
                                                                 double disc_radius_m, double clearance_m,
                                                                 double stroke_m, bool digits, bool lines);

/// The plane z = 0 of a frame, bounded to [x_min, x_max] x [y_min, y_max]
/// in that frame (infinite bounds allowed); with `bend_m` != 0 (bounded x
/// only) a sheet bent into a parabolic cylinder, z = bend_m (1 - s^2) with
/// s = (x - x_mid) / (half the x extent): 0 at the x ends, bend_m in the
/// middle. The material stays a function of (x, y): the print is what a
/// flat print looks like from straight above (its arc-length stretch,
/// under 0.02 mm for a 1 mm bend over 90 mm, is not modelled), and the
/// shading keeps the flat normal.
struct Plane {
  Eigen::Isometry3d cam_from_plane = Eigen::Isometry3d::Identity();
  double x_min = -1e9, x_max = 1e9, y_min = -1e9, y_max = 1e9;
  double bend_m = 0.0;
  PlaneMaterial material;
  /// The bend's lift along the plane's z at x.
  double lift(double x) const {
    if (bend_m == 0.0) return 0.0;
    const double s = (x - 0.5 * (x_min + x_max)) / (0.5 * (x_max - x_min));
    return bend_m * (1.0 - s * s);
  }
  /// The surface point of plane coordinates (x, y), in the camera frame.
  Eigen::Vector3d surface_point(double x, double y) const { return cam_from_plane * Eigen::Vector3d(x, y, lift(x)); }
};

/// An axis-aligned box [lo, hi] of a frame; faces ordered -x, +x, -y, +y, -z, +z.
/// With `edge_radius_m` > 0 its twelve edges are rounded: the solid is the box
/// shrunk by the radius on every side, grown by a ball of that radius (a
/// machined part's fillets), shaded with the surface's own normal. With
/// `specular` > 0 a Blinn-Phong highlight, specular * max(0, n.h)^shininess
/// (h halfway between the light and the camera), adds to the Lambertian
/// radiance (a dielectric's highlight: the light's colour, not the albedo's).
struct Box {
  Eigen::Isometry3d cam_from_box = Eigen::Isometry3d::Identity();
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  float albedo[6] = {0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f};
  double edge_radius_m = 0.0;  ///< in [0, half the smallest extent)
  double specular = 0.0;       ///< highlight radiance at its peak, >= 0
  double shininess = 40.0;     ///< Blinn-Phong exponent, >= 1
};

struct Lighting {
  Eigen::Vector3d to_light_in_cam = Eigen::Vector3d(0.0, -0.6, -0.8);  ///< towards the light
  double ambient = 0.35;  ///< fraction of the light that is ambient
};

struct Scene {
  std::vector<Plane> planes;
  std::vector<Box> boxes;
  Lighting lighting;
  float background = 0.1f;  ///< radiance of rays that hit nothing
};

/// The lattice of the evaluations' frames (RenderOptions::supersamples): an
/// edge along the pixel grid falls at the same phase in every row, so the
/// lattice's error in its coverage (up to 1/(2 N) px) stays in a line fitted
/// to it. At 233 it is about 0.002 px, well under a fingertip edge's bound
/// (0.008-0.01 px); at the default 34 it is 0.015 px (test_render).
constexpr int kEvaluationSupersamples = 233;

struct RenderOptions {
  /// Samples per supersampled pixel, on a Fibonacci lattice (N-rooks: an
  /// axis-aligned edge is resolved to 1/N of a pixel). Must be a Fibonacci number.
  /// The default is the node's simulated camera's, which renders in real
  /// time; the evaluations render with kEvaluationSupersamples.
  int supersamples = 34;
  /// Coarse-pass tile size in pixels: a primitive must cover at least one
  /// coarse sample within a tile's 3x3 neighbourhood to be tested there.
  int tile = 8;
  /// Optical blur (Gaussian PSF, standard deviation in pixels) applied in the
  /// render, before pixel integration as in a camera: each pixel is the scene
  /// integrated over (pixel box (x) PSF). Uniform pixels are spread by that
  /// kernel integrated over their own box; the supersamples of a pixel that
  /// straddles an edge are spread one by one, so an edge's blurred profile is
  /// the same wherever it falls within a pixel. (Blurring the box-integrated
  /// image with a sampled Gaussian instead makes the profile depend on that
  /// sub-pixel phase: ~0.02 px of edge-location bias along an edge aligned
  /// with the pixel grid.) 0: none, the box-integrated radiance.
  double psf_sigma_px = 0.0;
};

/// The evaluations' renderer: RenderOptions with `supersamples` per edge
/// pixel (kEvaluationSupersamples unless an evaluation is told otherwise).
inline RenderOptions evaluation_render_options(int supersamples = kEvaluationSupersamples) {
  RenderOptions o;
  o.supersamples = supersamples;
  return o;
}

struct RenderStats {
  int supersampled_pixels = 0;
};

/// Caches the camera's per-pixel rays; render() may be called for many scenes.
class Renderer {
 public:
  explicit Renderer(const CameraModel& camera, RenderOptions options = {});

  const CameraModel& camera() const { return camera_; }

  /// Radiance image, row-major, width x height floats in [0, 1].
  void render(const Scene& scene, std::vector<float>* radiance, RenderStats* stats = nullptr) const;

  /// The distance to the nearest hit along each ray from the camera centre
  /// (+inf where nothing is hit); the scene is prepared once for all of them.
  /// Used for ground-truth visibility.
  std::vector<double> cast(const Scene& scene, const std::vector<Eigen::Vector3d>& directions_in_cam) const;

 private:
  CameraModel camera_;
  RenderOptions options_;
  /// The ray of pixel k (row-major): (x_u, y_u, 1), exact through the distortion.
  Eigen::Vector3f ray(size_t k) const { return {ray_x_[k], ray_y_[k], 1.0f}; }
  std::vector<float> ray_x_, ray_y_;  // per pixel, as separate arrays for the vectorised loops
  std::vector<Eigen::Vector2f> lattice_;
  // The PSF (psf_sigma_px > 0): radius in pixels; the 1D kernel of a uniform
  // pixel, k2(d) = (box (x) box (x) G)(d), d = -R..R; and (box (x) G)(x)
  // tabulated every 1/kPsfTableRes px over [-R - 0.5, R + 0.5] for the supersamples.
  int psf_radius_ = 0;
  std::vector<float> psf_uniform_;
  /// Per lattice sample i, its (2R+1)^2 weights (row-major, rows b, columns
  /// a): (box (x) G)(a - R - o_i.x) (box (x) G)(b - R - o_i.y). The lattice is
  /// the same in every pixel, so these are constants.
  std::vector<float> psf_splat_;
};

}  // namespace selfview::sim
