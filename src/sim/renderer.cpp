#include "selfview/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <opencv2/imgproc.hpp>

namespace selfview::sim {

std::shared_ptr<const Texture> make_table_texture(std::uint64_t seed, int size, double contrast) {
  if (size < 64 || (size & (size - 1)) != 0)
    throw std::invalid_argument("texture: size must be a power of two >= 64, got " + std::to_string(size));
  if (!(contrast >= 0.0 && contrast <= 3.0))
    throw std::invalid_argument("texture: contrast must be in [0, 3], got " + std::to_string(contrast));
  auto tex = std::make_shared<Texture>();
  tex->size = size;
  tex->values.assign(size_t(size) * size_t(size), 1.0f);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  // Value noise: octave k has a (4 * 2^k)^2 lattice of random values, smoothly
  // interpolated and periodic over the texture, amplitude halving per octave.
  float amplitude = 0.18f;
  for (int cells = 4; cells <= 64; cells *= 2, amplitude *= 0.5f) {
    std::vector<float> lattice(size_t(cells) * size_t(cells));
    for (auto& x : lattice) x = u(rng);
    const float step = float(cells) / float(size);
    for (int y = 0; y < size; ++y) {
      const float fy = y * step;
      const int y0 = int(fy) % cells, y1 = (y0 + 1) % cells;
      float ty = fy - std::floor(fy);
      ty = ty * ty * (3 - 2 * ty);
      for (int x = 0; x < size; ++x) {
        const float fx = x * step;
        const int x0 = int(fx) % cells, x1 = (x0 + 1) % cells;
        float tx = fx - std::floor(fx);
        tx = tx * tx * (3 - 2 * tx);
        const float v0 = lattice[size_t(y0) * cells + x0] * (1 - tx) + lattice[size_t(y0) * cells + x1] * tx;
        const float v1 = lattice[size_t(y1) * cells + x0] * (1 - tx) + lattice[size_t(y1) * cells + x1] * tx;
        tex->values[size_t(y) * size + x] += amplitude * (v0 * (1 - ty) + v1 * ty);
      }
    }
  }
  // A faint wood-like grain along the texture's x axis.
  const float phase = u(rng) * 3.14159f;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      tex->values[size_t(y) * size + x] +=
          0.025f * std::sin(2.0f * 3.14159265f * (24.0f * y / size) + 3.0f * tex->values[size_t(y) * size + x] + phase);
  if (contrast != 1.0)
    for (float& v : tex->values) v = float(1.0 + contrast * (v - 1.0));
  return tex;
}

std::vector<std::vector<PlaneMaterial::Stroke>> make_plate_marks(int cols, int rows, double pitch,
                                                                 double r, double clearance, double stroke,
                                                                 bool digits, bool lines) {
  using Stroke = PlaneMaterial::Stroke;
  const double hw = 0.5 * stroke;
  // The digits' box, in the gap to the disc's +x, clear of both rims.
  const double x0 = r + clearance + hw, x1 = pitch - r - clearance - hw;
  const double w = 0.5 * (x1 - x0 - 3.0 * hw), h = std::min(1.8 * w, 2.0 * r);
  if ((digits && !(w > 2.0 * stroke)) || (lines && !(r + clearance + stroke < 0.5 * pitch)))
    throw std::invalid_argument("plate marks: the gap between the discs is too small for marks of stroke " +
                                std::to_string(stroke) + " m at clearance " + std::to_string(clearance) + " m");
  // Seven segments a..g as bits 0..6: a top, b top right, c bottom right, d bottom, e bottom left, f top left, g middle.
  static const int kCode[10] = {0x3f, 0x06, 0x5b, 0x4f, 0x66, 0x6d, 0x7d, 0x07, 0x7f, 0x6f};
  std::vector<std::vector<Stroke>> marks(size_t(cols) * size_t(rows));
  for (int row = 0; row < rows; ++row)
    for (int col = 0; col < cols; ++col) {
      std::vector<Stroke>& m = marks[size_t(row * cols + col)];
      auto seg = [&](double ax, double ay, double bx, double by) {
        m.push_back({Eigen::Vector2f(float(ax), float(ay)), Eigen::Vector2f(float(bx), float(by))});
      };
      if (digits) {
        const std::string number = std::to_string(1 + row * cols + col);
        // Inside the box the strokes' centre lines are inset by the half width.
        const double gw = w - 2.0 * hw, gh = h - 2.0 * hw, top = -0.5 * gh, mid = 0.0, bot = 0.5 * gh;
        for (size_t k = 0; k < number.size() && k < 2; ++k) {
          const int code = kCode[number[number.size() == 1 ? 0 : k] - '0'];
          const double l = x0 + hw + (number.size() == 1 ? 0.0 : double(k) * (w + 3.0 * hw)), rt = l + gw;
          if (code & 0x01) seg(l, top, rt, top);
          if (code & 0x02) seg(rt, top, rt, mid);
          if (code & 0x04) seg(rt, mid, rt, bot);
          if (code & 0x08) seg(l, bot, rt, bot);
          if (code & 0x10) seg(l, mid, l, bot);
          if (code & 0x20) seg(l, top, l, mid);
          if (code & 0x40) seg(l, mid, rt, mid);
        }
      }
      if (lines) seg(-r, r + clearance + hw, r, r + clearance + hw);
    }
  return marks;
}

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

/// A scene's primitives prepared for tracing from the camera centre.
struct Prepared {
  struct P {
    Eigen::Vector3f n, o, ex, ey;
    float c = 0;  // n . o: the plane is n . p = c
    float x_min, x_max, y_min, y_max;
    float bend = 0, x_mid = 0, inv_half = 0;  // lift = bend (1 - ((x - x_mid) inv_half)^2)
    float shade = 1;  // Lambertian + ambient
    float texels_per_m = 0;
    const PlaneMaterial* m = nullptr;
  };
  struct B {
    Eigen::Matrix3f Rt;  // box_from_cam rotation
    Eigen::Vector3f ob;  // camera centre in the box frame
    Eigen::Vector3f lo, hi;
    float radiance[6];
    // Rounded edges and the highlight (Box::edge_radius_m, specular): the box-frame light direction,
    // the per-face albedo and the ambient share for shading a fillet by its normal.
    float r = 0, spec = 0, shin = 0, amb = 0;
    Eigen::Vector3f l_box = Eigen::Vector3f::Zero();
    float albedo[6];
  };
  std::vector<P> planes;
  std::vector<B> boxes;
  float background = 0;
  float inv_f = 0;
  int count() const { return int(planes.size() + boxes.size()); }
};

struct Hit {
  float t = kInf;      // along the (non-unit) ray (x_u, y_u, 1)
  int prim = -1;       // index: planes first, then boxes; -1 = nothing
  int id = 0;          // distinguishes regions whose boundary is an edge
  float radiance = 0;
  bool near_edge = false;
};

Prepared prepare(const Scene& scene, const CameraModel& cam) {
  Prepared pr;
  const Eigen::Vector3d l = scene.lighting.to_light_in_cam.normalized();
  const double amb = scene.lighting.ambient;
  auto shade = [&](const Eigen::Vector3d& normal_towards_camera) {
    return float(amb + (1.0 - amb) * std::max(0.0, normal_towards_camera.dot(l)));
  };
  for (const Plane& p : scene.planes) {
    Prepared::P q;
    const Eigen::Matrix3d R = p.cam_from_plane.linear();
    const Eigen::Vector3d o = p.cam_from_plane.translation();
    q.n = R.col(2).cast<float>();
    q.o = o.cast<float>();
    q.ex = R.col(0).cast<float>();
    q.ey = R.col(1).cast<float>();
    q.c = float(R.col(2).dot(o));
    q.x_min = float(p.x_min);
    q.x_max = float(p.x_max);
    q.y_min = float(p.y_min);
    q.y_max = float(p.y_max);
    if (p.bend_m != 0.0) {
      if (!(p.x_max - p.x_min < 1e8)) throw std::invalid_argument("renderer: a bent plane needs bounded x");
      q.bend = float(p.bend_m);
      q.x_mid = float(0.5 * (p.x_min + p.x_max));
      q.inv_half = float(2.0 / (p.x_max - p.x_min));
    }
    // The side facing the camera centre (origin) is lit.
    const Eigen::Vector3d towards_cam = R.col(2).dot(-o) > 0 ? R.col(2) : Eigen::Vector3d(-R.col(2));
    q.shade = shade(towards_cam);
    q.m = &p.material;
    if (p.material.kind == PlaneMaterial::Kind::kTexture) {
      if (!p.material.texture) throw std::invalid_argument("renderer: a textured plane has no texture");
      q.texels_per_m = float(p.material.texture->size / p.material.texture_period_m);
    }
    pr.planes.push_back(q);
  }
  for (const Box& b : scene.boxes) {
    Prepared::B q;
    const Eigen::Matrix3d R = b.cam_from_box.linear();
    q.Rt = R.transpose().cast<float>();
    q.ob = (-R.transpose() * b.cam_from_box.translation()).cast<float>();
    q.lo = b.lo.cast<float>();
    q.hi = b.hi.cast<float>();
    for (int f = 0; f < 6; ++f) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n(f / 2) = (f % 2) ? 1.0 : -1.0;
      q.radiance[f] = b.albedo[f] * shade(R * n);
      q.albedo[f] = b.albedo[f];
    }
    const double half = 0.5 * (b.hi - b.lo).minCoeff();
    if (!(b.edge_radius_m >= 0.0 && b.edge_radius_m < half))
      throw std::invalid_argument("renderer: a box's edge radius must be in [0, half its smallest extent), got " +
                                  std::to_string(b.edge_radius_m));
    if (!(b.specular >= 0.0 && std::isfinite(b.specular)) || !(b.shininess >= 1.0 && std::isfinite(b.shininess)))
      throw std::invalid_argument("renderer: a box's specular must be >= 0 and its shininess >= 1");
    q.r = float(b.edge_radius_m);
    q.spec = float(b.specular);
    q.shin = float(b.shininess);
    q.amb = float(amb);
    q.l_box = (R.transpose() * l).cast<float>();
    pr.boxes.push_back(q);
  }
  pr.background = scene.background;
  pr.inv_f = float(1.0 / std::min(cam.fx, cam.fy));
  return pr;
}

inline void hit_plane(const Prepared& pr, int i, const Eigen::Vector3f& d, Hit* best) {
  const Prepared::P& q = pr.planes[size_t(i)];
  const float nd = q.n.dot(d);
  if (std::abs(nd) < 1e-12f) return;
  float t = q.c / nd;
  if (q.bend != 0.0f) {
    // The bent sheet n.(p - o) = lift(x): a fixed-point iteration from the
    // flat plane; it contracts by the sheet's slope (<= 4 bend / length) per step.
    for (int it = 0; it < 6; ++it) {
      const float s = (q.ex.dot(t * d - q.o) - q.x_mid) * q.inv_half;
      t = (q.c + q.bend * (1.0f - s * s)) / nd;
    }
  }
  if (!(t > 0.0f) || t >= best->t) return;
  const Eigen::Vector3f rel = t * d - q.o;
  const float x = q.ex.dot(rel), y = q.ey.dot(rel);
  if (x < q.x_min || x > q.x_max || y < q.y_min || y > q.y_max) return;
  const PlaneMaterial& m = *q.m;
  float albedo = m.albedo;
  int sub = 0;
  bool near = false;
  if (m.kind == PlaneMaterial::Kind::kDiscGrid) {
    const float p = float(m.pitch);
    const int ci = int(std::lround(x / p)), rj = int(std::lround(y / p));
    if (ci >= 0 && ci < m.cols && rj >= 0 && rj < m.rows) {
      const float dx = x - ci * p, dy = y - rj * p;
      const float rr = float(m.disc_radius), d2 = dx * dx + dy * dy;
      if (d2 < rr * rr) {
        albedo = m.disc_albedo;
        sub = 1 + rj * m.cols + ci;
      }
      // A pixel's footprint on the plane is about t / f along the image
      // (t is the depth: d_z = 1), stretched by 1/cos of the incidence; the
      // rim crosses the pixel if it is within the half diagonal (0.71) of it.
      // 0.85 leaves room for the lens distortion's stretch.
      const float fp = 0.85f * t * pr.inv_f * std::sqrt(d.squaredNorm()) / std::abs(nd);
      near = d2 > (rr - fp) * (rr - fp) && d2 < (rr + fp) * (rr + fp);
    }
    // Marks of the nearest disc and of its -x neighbour (a disc's reach +x by up to a pitch).
    if (!m.marks.empty() && rj >= 0 && rj < m.rows) {
      const float dy = y - rj * p, hw = float(m.mark_half_width_m);
      const float fp = 0.85f * t * pr.inv_f * std::sqrt(d.squaredNorm()) / std::abs(nd);
      for (int cc = std::min(ci, m.cols - 1); cc >= std::max(0, ci - 1); --cc) {
        const Eigen::Vector2f at(x - cc * p, dy);
        for (const PlaneMaterial::Stroke& st : m.marks[size_t(rj * m.cols + cc)]) {
          const Eigen::Vector2f ab = st.b - st.a, ap = at - st.a;
          const float h = std::clamp(ap.dot(ab) / std::max(ab.squaredNorm(), 1e-20f), 0.0f, 1.0f);
          const float dist = (ap - h * ab).norm();
          if (dist < hw) {
            albedo = m.disc_albedo;
            sub = 1 + m.cols * m.rows;  // the marks' ink: one region, its outline an edge
          }
          near = near || std::abs(dist - hw) < fp;
        }
      }
    }
  } else if (m.kind == PlaneMaterial::Kind::kTexture) {
    albedo *= m.texture->sample(x * q.texels_per_m, y * q.texels_per_m);
  }
  best->t = t;
  best->prim = i;
  best->id = ((i + 1) << 16) + sub;
  best->radiance = albedo * q.shade;
  best->near_edge = near;
}

inline void hit_box(const Prepared& pr, int i, const Eigen::Vector3f& d, Hit* best) {
  const Prepared::B& b = pr.boxes[size_t(i)];
  const Eigen::Vector3f db = b.Rt * d;
  float tn = 0.0f, tf = best->t;
  int face = -1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(db(k)) < 1e-20f) {
      if (b.ob(k) < b.lo(k) || b.ob(k) > b.hi(k)) return;
      continue;
    }
    const float inv = 1.0f / db(k);
    float t0 = (b.lo(k) - b.ob(k)) * inv, t1 = (b.hi(k) - b.ob(k)) * inv;
    int f0 = 2 * k;  // entering through the -k face when db(k) > 0
    if (inv < 0) {
      std::swap(t0, t1);
      f0 = 2 * k + 1;
    }
    if (t0 > tn) {
      tn = t0;
      face = f0;
    }
    tf = std::min(tf, t1);
    if (tn > tf) return;
  }
  if (face < 0 || !(tn < best->t)) return;  // camera inside the box, or farther than the best
  const int prim = int(pr.planes.size()) + i;
  if (b.r == 0.0f && b.spec == 0.0f) {
    best->t = tn;
    best->prim = prim;
    best->id = ((prim + 1) << 16) + 1 + face;
    best->radiance = b.radiance[face];
    best->near_edge = false;
    return;
  }
  // Rounded edges: the surface at distance r from the inner box [lo + r, hi - r], found by sphere
  // tracing its signed distance from the sharp box's entry (the rounded solid lies inside the sharp
  // box, so the hit is between its entry and exit), in double: the fillets are a fraction of a
  // millimetre at a few decimetres.
  const Eigen::Vector3d o = b.ob.cast<double>(), dd = db.cast<double>();
  const Eigen::Vector3d c = 0.5 * (b.lo + b.hi).cast<double>();
  const Eigen::Vector3d e = (0.5 * (b.hi - b.lo)).cast<double>() - Eigen::Vector3d::Constant(b.r);
  const double dn = dd.norm(), r = b.r;
  // q: how far outside the inner box along each axis; the surface is |max(q, 0)| + min(max q, 0) = r.
  const auto outside = [&](double t) { return Eigen::Vector3d((o + t * dd - c).cwiseAbs() - e); };
  const auto sdf = [&](const Eigen::Vector3d& q) { return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0) - r; };
  double t = tn;
  Eigen::Vector3d q = outside(t);
  int nout = (q.array() > 0.0).count();
  if (nout >= 2) {  // not on a face's flat part: onto the fillet, or past it
    bool hit = false;
    for (int it = 0; it < 100 && t <= double(tf); ++it) {
      const double dist = sdf(q);
      if (dist < 1e-10) {
        hit = true;
        break;
      }
      t += dist / dn;
      q = outside(t);
    }
    if (!hit && !(t <= double(tf) && sdf(q) < 1e-8)) return;  // the ray passes the rounded edge
    if (!(float(t) < best->t)) return;
    nout = (q.array() > 0.0).count();
  }
  // The normal, in the box frame: along max(q, 0) with the signs of the point's side (one axis on a
  // face's flat part, two or three on a fillet); the face for the region id is its largest component.
  Eigen::Vector3f n = Eigen::Vector3f::Zero();
  if (b.r > 0.0f) {
    const Eigen::Vector3d rel = o + t * dd - c;
    for (int k = 0; k < 3; ++k) n(k) = float(std::max(q(k), 0.0) * (rel(k) < 0.0 ? -1.0 : 1.0));
    n.normalize();
    int k = 0;
    n.cwiseAbs().maxCoeff(&k);
    face = 2 * k + (n(k) > 0.0f ? 1 : 0);
  } else {
    n(face / 2) = (face % 2) ? 1.0f : -1.0f;
  }
  float rad = b.r > 0.0f ? b.albedo[face] * (b.amb + (1.0f - b.amb) * std::max(0.0f, n.dot(b.l_box)))
                         : b.radiance[face];
  if (b.spec > 0.0f) {
    const Eigen::Vector3f h = (b.l_box - db.normalized()).normalized();
    rad += b.spec * std::pow(std::max(0.0f, n.dot(h)), b.shin);
  }
  best->t = float(t);
  best->prim = prim;
  best->id = ((prim + 1) << 16) + 1 + face;
  best->radiance = std::min(rad, 1.0f);
  best->near_edge = false;
  if (b.r > 0.0f) {
    // A pixel on a fillet, or whose footprint (as the plates') reaches one, is supersampled: its
    // shading varies within it.
    Eigen::Vector3d others = q;
    others(face / 2) = -std::numeric_limits<double>::infinity();
    best->near_edge = nout >= 2 || others.maxCoeff() > -0.85 * t * double(pr.inv_f) * dn;
  }
}

inline Hit trace(const Prepared& pr, const Eigen::Vector3f& d, std::uint64_t mask) {
  Hit h;
  const int np = int(pr.planes.size());
  while (mask) {
    const int i = __builtin_ctzll(mask);
    mask &= mask - 1;
    if (i < np) hit_plane(pr, i, d, &h);
    else hit_box(pr, i - np, d, &h);
  }
  if (h.prim < 0) h.radiance = pr.background;
  return h;
}

}  // namespace

Renderer::Renderer(const CameraModel& camera, RenderOptions options) : camera_(camera), options_(options) {
  camera_.validate();
  // Fibonacci numbers F_k with F_{k-1}: the rank-1 lattice (i/N, frac(i F_{k-1}/N)).
  int prev = 1, fib = 1;
  while (fib < options_.supersamples) {
    const int next = fib + prev;
    prev = fib;
    fib = next;
  }
  if (fib != options_.supersamples || fib < 2)
    throw std::invalid_argument("renderer: supersamples must be a Fibonacci number >= 2, got " +
                                std::to_string(options_.supersamples));
  if (options_.tile < 1) throw std::invalid_argument("renderer: tile must be >= 1");
  for (int i = 0; i < fib; ++i)
    lattice_.emplace_back(float((i + 0.5) / fib - 0.5), float(std::fmod((i * double(prev) + 0.5) / fib, 1.0) - 0.5));
  if (options_.tile > 64) throw std::invalid_argument("renderer: tile must be <= 64");
  if (!(options_.psf_sigma_px >= 0.0) || options_.psf_sigma_px > 5.0)
    throw std::invalid_argument("renderer: psf_sigma_px must be in [0, 5], got " +
                                std::to_string(options_.psf_sigma_px));
  if (options_.psf_sigma_px > 0.0) {
    const double sg = options_.psf_sigma_px;
    psf_radius_ = int(std::ceil(3.0 * sg + 1.0));
    const int R = psf_radius_;
    auto Phi = [&](double x) { return 0.5 * std::erfc(-x / (sg * std::sqrt(2.0))); };
    // (box (x) G)(x) = Phi(x + 1/2) - Phi(x - 1/2), at each lattice sample's offsets.
    const int K = 2 * R + 1;
    psf_splat_.assign(lattice_.size() * size_t(K * K), 0.0f);
    for (size_t i = 0; i < lattice_.size(); ++i)
      for (int b = 0; b < K; ++b)
        for (int a = 0; a < K; ++a) {
          const double x = a - R - lattice_[i].x(), y = b - R - lattice_[i].y();
          psf_splat_[i * size_t(K * K) + size_t(b * K + a)] =
              float((Phi(x + 0.5) - Phi(x - 0.5)) * (Phi(y + 0.5) - Phi(y - 0.5)));
        }
    // k2(d) = integral over the source pixel's box of (box (x) G)(d - x).
    psf_uniform_.assign(size_t(2 * R + 1), 0.0f);
    const int q = 400;
    double total = 0.0;
    for (int d = -R; d <= R; ++d) {
      double acc = 0.0;
      for (int j = 0; j < q; ++j) {
        const double x = (j + 0.5) / q - 0.5;
        acc += Phi(d - x + 0.5) - Phi(d - x - 0.5);
      }
      psf_uniform_[size_t(d + R)] = float(acc / q);
      total += acc / q;
    }
    for (float& k : psf_uniform_) k = float(k / total);
  }
  ray_x_.resize(size_t(camera_.width) * size_t(camera_.height));
  ray_y_.resize(ray_x_.size());
  for (int v = 0; v < camera_.height; ++v)
    for (int u = 0; u < camera_.width; ++u) {
      const size_t k = size_t(v) * camera_.width + u;
      const Eigen::Vector3d ray = back_project_ray(camera_, Eigen::Vector2d(u, v));
      ray_x_[k] = float(ray.x());
      ray_y_[k] = float(ray.y());
    }
}

std::vector<double> Renderer::cast(const Scene& scene, const std::vector<Eigen::Vector3d>& directions) const {
  const Prepared pr = prepare(scene, camera_);
  if (pr.count() > 64) throw std::invalid_argument("renderer: at most 64 primitives");
  const std::uint64_t all = pr.count() == 64 ? ~0ull : ((1ull << pr.count()) - 1);
  std::vector<double> out;
  out.reserve(directions.size());
  for (const Eigen::Vector3d& d : directions) {
    const Hit h = trace(pr, d.cast<float>(), all);
    out.push_back(h.prim < 0 ? std::numeric_limits<double>::infinity() : double(h.t) * d.norm());
  }
  return out;
}

void Renderer::render(const Scene& scene, std::vector<float>* radiance, RenderStats* stats) const {
  const Prepared pr = prepare(scene, camera_);
  if (pr.count() > 64) throw std::invalid_argument("renderer: at most 64 primitives");
  const std::uint64_t all = pr.count() == 64 ? ~0ull : ((1ull << pr.count()) - 1);
  const int W = camera_.width, H = camera_.height, T = options_.tile;

  // Coarse pass: the nearest primitive at every T-th pixel.
  const int cw = (W - 1) / T + 2, ch = (H - 1) / T + 2;
  std::vector<int> coarse(size_t(cw) * size_t(ch));
  for (int j = 0; j < ch; ++j)
    for (int i = 0; i < cw; ++i) {
      const int u = std::min(i * T, W - 1), v = std::min(j * T, H - 1);
      coarse[size_t(j) * cw + i] = trace(pr, ray(size_t(v) * W + u), all).prim;
    }
  // Candidates of tile (i, j): every primitive nearest at a coarse sample of
  // the tile's 3x3 neighbourhood of tiles.
  const int tw = (W + T - 1) / T, th = (H + T - 1) / T;
  std::vector<std::uint64_t> mask(size_t(tw) * size_t(th), 0);
  for (int j = 0; j < th; ++j)
    for (int i = 0; i < tw; ++i) {
      std::uint64_t m = 0;
      for (int b = std::max(0, j - 1); b <= std::min(ch - 1, j + 2); ++b)
        for (int a = std::max(0, i - 1); a <= std::min(cw - 1, i + 2); ++a) {
          const int p = coarse[size_t(b) * cw + a];
          if (p >= 0) m |= 1ull << p;
        }
      mask[size_t(j) * tw + i] = m;
    }

  // Fine pass: one sample per pixel, tile by tile. A tile whose only
  // candidate is an unbounded textured or uniform plane (most of an on-line
  // frame) takes a straight loop without the per-pixel candidate walk.
  radiance->resize(size_t(W) * size_t(H));
  std::vector<int> ids(size_t(W) * size_t(H));
  std::vector<std::uint8_t> near(size_t(W) * size_t(H));
  const int np = int(pr.planes.size());
  for (int tj = 0; tj < th; ++tj) {
    for (int ti = 0; ti < tw; ++ti) {
      const std::uint64_t m = mask[size_t(tj) * tw + ti];
      const int u0 = ti * T, u1 = std::min(W, u0 + T), v0 = tj * T, v1 = std::min(H, v0 + T);
      const int only = (m && !(m & (m - 1))) ? __builtin_ctzll(m) : -1;
      if (only >= 0 && only < np && pr.planes[size_t(only)].m->kind != PlaneMaterial::Kind::kDiscGrid &&
          pr.planes[size_t(only)].x_min < -1e8f && pr.planes[size_t(only)].x_max > 1e8f &&
          pr.planes[size_t(only)].y_min < -1e8f && pr.planes[size_t(only)].y_max > 1e8f) {
        const Prepared::P& q = pr.planes[size_t(only)];
        const bool tex = q.m->kind == PlaneMaterial::Kind::kTexture;
        const int id = (only + 1) << 16;
        const float lit = q.m->albedo * q.shade, bg = pr.background;
        // Plane coordinates (in texels) of each ray d = (x_u, y_u, 1), as
        // straight-line float arithmetic that the compiler vectorises.
        const float n0 = q.n.x(), n1 = q.n.y(), n2 = q.n.z(), c = q.c, kt = q.texels_per_m;
        const float e00 = q.ex.x() * kt, e01 = q.ex.y() * kt, e02 = q.ex.z() * kt;
        const float e10 = q.ey.x() * kt, e11 = q.ey.y() * kt, e12 = q.ey.z() * kt;
        const float a0 = q.ex.dot(q.o) * kt, a1 = q.ey.dot(q.o) * kt;
        float tx[64], ty[64], tt[64];
        const int n = u1 - u0;
        for (int v = v0; v < v1; ++v) {
          const size_t k0 = size_t(v) * W + u0;
          const float* xu = &ray_x_[k0];
          const float* yu = &ray_y_[k0];
          for (int i = 0; i < n; ++i) {
            const float t = c / (n0 * xu[i] + n1 * yu[i] + n2);
            tt[i] = t;
            tx[i] = t * (e00 * xu[i] + e01 * yu[i] + e02) - a0;
            ty[i] = t * (e10 * xu[i] + e11 * yu[i] + e12) - a1;
          }
          float* out = &(*radiance)[k0];
          for (int i = 0; i < n; ++i) {
            const bool hit = tt[i] > 0.0f && std::isfinite(tt[i]);
            out[i] = hit ? (tex ? lit * q.m->texture->sample(tx[i], ty[i]) : lit) : bg;
            ids[k0 + size_t(i)] = hit ? id : 0;
            near[k0 + size_t(i)] = 0;
          }
        }
        continue;
      }
      for (int v = v0; v < v1; ++v) {
        for (int u = u0; u < u1; ++u) {
          const size_t k = size_t(v) * W + u;
          const Hit h = trace(pr, ray(k), m);
          (*radiance)[k] = h.radiance;
          ids[k] = h.id;
          near[k] = h.near_edge;
        }
      }
    }
  }

  // Supersample the pixels that straddle an edge. With a PSF, each
  // supersample's difference from its pixel's mean is spread through the
  // PSF from where it lies (`spread`); the means go through the uniform
  // pixel's kernel below.
  const bool psf = options_.psf_sigma_px > 0.0;
  const int R = psf_radius_, K = 2 * R + 1;
  std::vector<float> spread(psf ? size_t(W) * size_t(H) : 0, 0.0f);
  std::vector<float> samples(lattice_.size()), patch(size_t(K) * size_t(K));
  int count = 0;
  const float fx = float(camera_.fx), fy = float(camera_.fy), cx = float(camera_.cx), cy = float(camera_.cy);
  const float kdu = float(camera_.kdu);
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const size_t k = size_t(v) * W + u;
      const int id = ids[k];
      const bool edge = near[k] || (u + 1 < W && ids[k + 1] != id) || (u > 0 && ids[k - 1] != id) ||
                        (v + 1 < H && ids[k + W] != id) || (v > 0 && ids[k - W] != id);
      if (!edge) continue;
      ++count;
      const std::uint64_t m = mask[size_t(v / T) * tw + size_t(u / T)];
      float sum = 0.0f;
      for (size_t i = 0; i < lattice_.size(); ++i) {
        const Eigen::Vector2f& o = lattice_[i];
        const float xd = (u + o.x() - cx) / fx, yd = (v + o.y() - cy) / fy;
        const float s = 1.0f + kdu * (xd * xd + yd * yd);
        samples[i] = trace(pr, Eigen::Vector3f(xd * s, yd * s, 1.0f), m).radiance;
        sum += samples[i];
      }
      const float mean = sum / float(lattice_.size());
      (*radiance)[k] = mean;
      if (!psf) continue;
      // spread(u + a - R, v + b - R) += sum_i (r_i - mean) / N * splat_i(a, b).
      const float inv_n = 1.0f / float(lattice_.size());
      std::fill(patch.begin(), patch.end(), 0.0f);
      const size_t KK = size_t(K) * size_t(K);
      for (size_t i = 0; i < lattice_.size(); ++i) {
        const float dr = (samples[i] - mean) * inv_n;
        if (dr == 0.0f) continue;
        const float* w = &psf_splat_[i * KK];
        for (size_t j = 0; j < KK; ++j) patch[j] += dr * w[j];
      }
      for (int b = 0; b < K; ++b) {
        const int y = v + b - R;
        if (y < 0 || y >= H) continue;
        float* out = &spread[size_t(y) * W];
        for (int a = 0; a < K; ++a) {
          const int x = u + a - R;
          if (x >= 0 && x < W) out[x] += patch[size_t(b * K + a)];
        }
      }
    }
  }
  if (psf) {
    cv::Mat mean_img(H, W, CV_32F, radiance->data());
    const cv::Mat kernel(K, 1, CV_32F, const_cast<float*>(psf_uniform_.data()));
    cv::Mat blurred;
    cv::sepFilter2D(mean_img, blurred, CV_32F, kernel, kernel, cv::Point(-1, -1), 0.0, cv::BORDER_REPLICATE);
    const float* sp = spread.data();
    for (int v = 0; v < H; ++v) {
      const float* bl = blurred.ptr<float>(v);
      float* out = &(*radiance)[size_t(v) * W];
      for (int u = 0; u < W; ++u) out[u] = bl[u] + sp[size_t(v) * W + u];
    }
  }
  if (stats) stats->supersampled_pixels = count;
}

}  // namespace selfview::sim
