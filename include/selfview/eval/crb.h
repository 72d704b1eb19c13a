// Cramér-Rao bounds of the front-end's two measurements, from what the image
// gives them: an edge-intersection corner (a fingertip corner) and a disc
// centre (the plate). docs/crb.md derives them; test/test_crb.cpp checks them
// against the scatter of the maximum-likelihood estimator on synthetic edges.
//
// The image model. Across a straight edge the expected grey level is a step
// of height c blurred by the line-spread function s(n) (unit integral, n the
// distance from the edge along its normal, px): the Gaussian PSF, the pixel's
// box and a motion box, convolved. Each pixel adds Gaussian noise of variance
// v, independent between pixels. A shift of the edge by dn then carries, per
// pixel of edge length, the Fisher information
//   k = c^2 J / v,   J = integral of s(n)^2 dn   (1/px),
// with the photometry (c, the background, the blur) taken as known: any
// estimator that must also find them does no better. The steps after the
// noise (gamma, quantisation, clipping, JPEG) only lose information, so a
// bound computed on the linear signal before them bounds those images too.
//
// Invariants: every bound is a covariance (symmetric, positive definite) or
// reported as not finite (`finite == false`, rms_px = +inf) when the evidence
// cannot fix the point (parallel edges, no contrast, no length).
#pragma once

#include <limits>
#include <vector>

#include <Eigen/Core>

namespace selfview::eval {

/// The blur across an edge of unit normal `normal` (px): a Gaussian PSF, the
/// pixel's square box (its projection on the normal: boxes of widths |n_x|
/// and |n_y|, convolved) and a linear motion of `motion_px` along
/// `motion_dir` (a box of width motion_px |motion_dir . normal|).
struct EdgeBlur {
  double psf_sigma_px = 0.0;
  Eigen::Vector2d normal = Eigen::Vector2d::UnitX();
  double motion_px = 0.0;
  Eigen::Vector2d motion_dir = Eigen::Vector2d::UnitX();
  bool pixel_box = true;  ///< false: point samples of the blurred image (no box)
};

/// J = integral of s(n)^2 dn (1/px) for the line-spread function s of the
/// blur across the edge, by numerical convolution on a 1/200 px grid. A
/// Gaussian alone gives 1 / (2 sqrt(pi) sigma).
double line_spread_energy(const EdgeBlur& blur);

/// The share of k that an estimator keeps when it must find the two grey
/// levels of every pixel run across the edge (its background and step
/// height) from that run's own pixels, those within +-half_px of the edge:
/// the information about the edge's offset left after projecting its column,
/// the line-spread s, off span{1, S} (S the step, the running integral of s)
/// over [-half_px, half_px]. It tends to 1 as the band widens; for a Gaussian
/// of sigma much narrower than the band it is about 1 - sqrt(pi) sigma /
/// half_px (about 0.6 for sigma 0.8 px in +-3.5 px).
double level_nuisance_efficiency(const EdgeBlur& blur, double half_px);

/// The evidence of one straight edge that leaves a corner: its pixels from
/// t0_px to t1_px along it (px from the corner) inform it, each pixel of
/// length with k = contrast^2 * spread_energy / noise_var (see above).
struct EdgeEvidence {
  Eigen::Vector2d dir = Eigen::Vector2d::UnitX();  ///< unit, away from the corner
  double t0_px = 0.0, t1_px = 0.0;
  double contrast_grey = 0.0;    ///< the step's height, linear grey levels
  double noise_var_grey2 = 1.0;  ///< per pixel, at the edge
  double spread_energy = 0.0;    ///< J, 1/px (line_spread_energy)

  double information_per_px() const;
};

struct PointBound {
  Eigen::Matrix2d cov_px2 = Eigen::Matrix2d::Constant(std::numeric_limits<double>::infinity());
  double rms_px = std::numeric_limits<double>::infinity();  ///< sqrt(trace cov): the bound on the rms error
  bool finite = false;
};

/// The information (1/px^2) an edge's pixels give about its offset at the
/// corner (t = 0) once its turn about the corner is eliminated: k w with
/// w = m0 - m1^2 / m2 over [max(0, t0), t1] (see corner_bound). 0 for an
/// empty stretch or no step. 1 / this is the bound on the offset's variance.
double edge_offset_information(const EdgeEvidence& e);

/// The bound on a corner found as the intersection of two straight lines,
/// each fitted (offset and direction) to its edge's pixels. A shift dp of the
/// corner and a turn dtheta of edge e about it move that edge, at distance t
/// from the corner, by n_e . dp + t dtheta along its normal n_e; the turns
/// are nuisances. Eliminating them leaves each edge the information
/// k_e w_e n_e n_e^T about dp, w_e = m0 - m1^2 / m2 with m_i the moments
/// int t^i dt over [t0, t1] (w = L / 4 for an edge [0, L]), and
/// cov = (sum_e k_e w_e n_e n_e^T)^-1.
PointBound corner_bound(const EdgeEvidence& a, const EdgeEvidence& b);

/// A point of a disc's rim (its image, an ellipse or a curve near one): the
/// unit normal there, the length of rim it stands for (px) and k there.
struct RimSample {
  Eigen::Vector2d normal = Eigen::Vector2d::UnitX();
  double length_px = 0.0;
  double information_per_px = 0.0;  ///< contrast^2 * J / noise_var at that point
};

/// The bound on the centre of a disc's image from its rim: a shift dp moves
/// the rim at each point by n . dp, so F = sum k n n^T ds and cov = F^-1.
/// The rim's size and shape are nuisances that do not couple with the centre
/// for a centrally symmetric rim of uniform k (they change it by even
/// functions of the angle round it, the centre by odd ones); under uneven
/// light the small coupling is left out.
PointBound disc_centre_bound(const std::vector<RimSample>& rim);

/// A circle of radius radius_px with uniform k: cov = I / (k pi R).
PointBound circle_centre_bound(double radius_px, double information_per_px);

}  // namespace selfview::eval
