#include "wbosc/terrain/height_map.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace wbosc {

// ---------------------------------------------------------------- the map
void HeightMap::validate() const {
  if (nx < 0 || ny < 0) throw std::invalid_argument("height map: nx and ny must not be negative");
  if (empty()) {
    if (heights.size() != 0) throw std::invalid_argument("height map: heights given for an empty grid (nx or ny is 0)");
    return;
  }
  if (!(std::isfinite(resolution) && resolution > 0.0))
    throw std::invalid_argument("height map: resolution must be a positive number of metres, got " + std::to_string(resolution));
  if (!std::isfinite(x0) || !std::isfinite(y0)) throw std::invalid_argument("height map: the origin (x0, y0) is not finite");
  if (static_cast<double>(nx) * ny > 5e7) throw std::invalid_argument("height map: more than 5e7 grid points");
  if (heights.size() != static_cast<Eigen::Index>(nx) * ny)
    throw std::invalid_argument("height map: " + std::to_string(heights.size()) + " heights for a " + std::to_string(ny) +
                                " x " + std::to_string(nx) + " grid");
  for (Eigen::Index i = 0; i < heights.size(); ++i)
    if (!std::isfinite(heights[i]) || std::abs(heights[i]) > 1e3)
      throw std::invalid_argument("height map: height " + std::to_string(i) + " (row " + std::to_string(i / nx) + ", column " +
                                  std::to_string(i % nx) + ") is not a finite height within 1 km");
}

double HeightMap::at(int ix, int iy) const noexcept {
  if (empty()) return 0.0;
  ix = std::clamp(ix, 0, nx - 1);
  iy = std::clamp(iy, 0, ny - 1);
  return heights[static_cast<Eigen::Index>(iy) * nx + ix];
}

double HeightMap::height(double x, double y) const noexcept {
  if (empty()) return 0.0;
  const double fx = std::clamp((x - x0) / resolution, 0.0, static_cast<double>(nx - 1));
  const double fy = std::clamp((y - y0) / resolution, 0.0, static_cast<double>(ny - 1));
  if (!std::isfinite(fx) || !std::isfinite(fy)) return at(0, 0);
  const int ix = std::min(static_cast<int>(fx), std::max(nx - 2, 0));
  const int iy = std::min(static_cast<int>(fy), std::max(ny - 2, 0));
  const double u = fx - ix, v = fy - iy;
  return (1 - v) * ((1 - u) * at(ix, iy) + u * at(ix + 1, iy)) + v * ((1 - u) * at(ix, iy + 1) + u * at(ix + 1, iy + 1));
}

// ---------------------------------------------------------------- the CoM surface
namespace {

// uniform cubic B-spline basis on [0, 1] and its first and second derivatives
void basis(double u, double b[4], double d[4], double dd[4]) {
  const double w = 1.0 - u;
  b[0] = w * w * w / 6.0;
  b[1] = (3 * u * u * u - 6 * u * u + 4) / 6.0;
  b[2] = (-3 * u * u * u + 3 * u * u + 3 * u + 1) / 6.0;
  b[3] = u * u * u / 6.0;
  d[0] = -0.5 * w * w;
  d[1] = 0.5 * (3 * u * u - 4 * u);
  d[2] = 0.5 * (-3 * u * u + 2 * u + 1);
  d[3] = 0.5 * u * u;
  dd[0] = w;
  dd[1] = 3 * u - 2;
  dd[2] = -3 * u + 1;
  dd[3] = u;
}

}  // namespace

void TerrainSurface::evaluate(double x, double y, double& h, double& hx, double& hy, double& hxx, double& hxy,
                              double& hyy) const noexcept {
  h = offset_;
  hx = hy = hxx = hxy = hyy = 0.0;
  if (ncx_ < 4 || ncy_ < 4) return;
  // span i covers [c_i, c_{i+1}] with the control points i-1 .. i+2; outside the valid spans the
  // surface is held at its edge (zero derivatives)
  const double fx = (x - cx0_) / spacing_, fy = (y - cy0_) / spacing_;
  if (!std::isfinite(fx) || !std::isfinite(fy)) return;
  const double lox = 1.0, hix = ncx_ - 2.0, loy = 1.0, hiy = ncy_ - 2.0;
  const bool inx = fx > lox && fx < hix, iny = fy > loy && fy < hiy;
  const double cx = std::clamp(fx, lox, hix - 1e-9), cy = std::clamp(fy, loy, hiy - 1e-9);
  const int i = static_cast<int>(cx), j = static_cast<int>(cy);
  double bx[4], dx[4], ddx[4], by[4], dy[4], ddy[4];
  basis(cx - i, bx, dx, ddx);
  basis(cy - j, by, dy, ddy);
  double s = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
  for (int b = 0; b < 4; ++b) {
    const double* row = &control_[static_cast<std::size_t>(j - 1 + b) * static_cast<std::size_t>(ncx_)];
    double r = 0, rx = 0, rxx = 0;
    for (int a = 0; a < 4; ++a) {
      const double p = row[i - 1 + a];
      r += p * bx[a];
      rx += p * dx[a];
      rxx += p * ddx[a];
    }
    s += r * by[b];
    sx += rx * by[b];
    sy += r * dy[b];
    sxx += rxx * by[b];
    sxy += rx * dy[b];
    syy += r * ddy[b];
  }
  const double k = 1.0 / spacing_;
  h += s;
  hx = inx ? sx * k : 0.0;
  hy = iny ? sy * k : 0.0;
  hxx = inx ? sxx * k * k : 0.0;
  hyy = iny ? syy * k * k : 0.0;
  hxy = inx && iny ? sxy * k * k : 0.0;
}

// ---------------------------------------------------------------- the terrain
Terrain::Terrain(HeightMap map, TerrainOptions options) : map_(std::move(map)), opt_(options) {
  map_.validate();
  auto positive = [](double v, const char* name, bool zero_ok) {
    if (!std::isfinite(v) || v < 0.0 || (!zero_ok && v == 0.0) || v > 10.0)
      throw std::invalid_argument(std::string("terrain: ") + name + " must be " + (zero_ok ? "in [0, 10]" : "in (0, 10]") +
                                  " m, got " + std::to_string(v));
  };
  positive(opt_.com_spacing, "com_spacing", false);
  positive(opt_.edge_height, "edge_height", false);
  positive(opt_.edge_keepout, "edge_keepout", true);
  positive(opt_.edge_search, "edge_search", true);
  positive(opt_.drop_keepout, "drop_keepout", true);
  if (map_.empty()) return;
  const int nx = map_.nx, ny = map_.ny;
  const double res = map_.resolution;
  // ---- edges: max - min of the map over a (2w+1)² window, by separable running max/min
  const int w = static_cast<int>(std::ceil(opt_.edge_keepout / res - 1e-9));
  std::vector<double> hi(static_cast<std::size_t>(nx) * ny), lo(hi.size()), hi2(hi.size()), lo2(hi.size());
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      double a = map_.at(ix, iy), b = a;
      for (int k = -w; k <= w; ++k) {
        const double h = map_.at(ix + k, iy);
        a = std::max(a, h);
        b = std::min(b, h);
      }
      hi[static_cast<std::size_t>(iy) * nx + ix] = a;
      lo[static_cast<std::size_t>(iy) * nx + ix] = b;
    }
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) {
      double a = -1e300, b = 1e300;
      for (int k = -w; k <= w; ++k) {
        const std::size_t c = static_cast<std::size_t>(std::clamp(iy + k, 0, ny - 1)) * nx + ix;
        a = std::max(a, hi[c]);
        b = std::min(b, lo[c]);
      }
      hi2[static_cast<std::size_t>(iy) * nx + ix] = a;
      lo2[static_cast<std::size_t>(iy) * nx + ix] = b;
    }
  edge_.assign(hi.size(), 0);
  if (opt_.edge_keepout > 0.0)
    for (std::size_t c = 0; c < edge_.size(); ++c) edge_[c] = hi2[c] - lo2[c] > opt_.edge_height ? 1 : 0;
  // ---- the CoM surface: control points at spacing s, one beyond the map on every side (so the
  // spline reproduces the map's edge values there), each the map's mean over its s × s square
  const double s = opt_.com_spacing;
  surface_.spacing_ = s;
  surface_.cx0_ = map_.x0 - 2.0 * s;
  surface_.cy0_ = map_.y0 - 2.0 * s;
  surface_.ncx_ = static_cast<int>(std::ceil((nx - 1) * res / s)) + 5;
  surface_.ncy_ = static_cast<int>(std::ceil((ny - 1) * res / s)) + 5;
  surface_.control_.assign(static_cast<std::size_t>(surface_.ncx_) * surface_.ncy_, 0.0);
  const int m = std::max(1, static_cast<int>(std::lround(s / res)));  // samples per side of a square
  for (int j = 0; j < surface_.ncy_; ++j)
    for (int i = 0; i < surface_.ncx_; ++i) {
      const double cx = surface_.cx0_ + i * s, cy = surface_.cy0_ + j * s;
      double sum = 0.0;
      for (int b = 0; b < m; ++b)
        for (int a = 0; a < m; ++a) sum += map_.height(cx - 0.5 * s + (a + 0.5) * s / m, cy - 0.5 * s + (b + 0.5) * s / m);
      surface_.control_[static_cast<std::size_t>(j) * surface_.ncx_ + i] = sum / (m * m);
    }
}

double Terrain::smoothGround(double x, double y) const noexcept { return surface_.height(x, y) - surface_.offset(); }

double Terrain::maxGround(double xa, double xb, double ya, double yb) const noexcept {
  double best = std::max({ground(xa, ya), ground(xb, ya), ground(xa, yb), ground(xb, yb)});
  if (map_.empty()) return best;
  const double res = map_.resolution;
  const int ia = std::max(0, static_cast<int>(std::ceil((std::min(xa, xb) - map_.x0) / res)));
  const int ib = std::min(map_.nx - 1, static_cast<int>(std::floor((std::max(xa, xb) - map_.x0) / res)));
  const int ja = std::max(0, static_cast<int>(std::ceil((std::min(ya, yb) - map_.y0) / res)));
  const int jb = std::min(map_.ny - 1, static_cast<int>(std::floor((std::max(ya, yb) - map_.y0) / res)));
  for (int iy = ja; iy <= jb; ++iy)
    for (int ix = ia; ix <= ib; ++ix) best = std::max(best, map_.at(ix, iy));
  return best;
}

bool Terrain::nearEdge(double x, double y) const noexcept {
  if (edge_.empty()) return false;
  // near an edge if any of the four grid points around (x, y) is
  const double fx = (x - map_.x0) / map_.resolution, fy = (y - map_.y0) / map_.resolution;
  if (!std::isfinite(fx) || !std::isfinite(fy)) return false;
  const int ix = static_cast<int>(std::floor(fx)), iy = static_cast<int>(std::floor(fy));
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 2; ++a) {
      const int cx = std::clamp(ix + a, 0, map_.nx - 1), cy = std::clamp(iy + b, 0, map_.ny - 1);
      if (edge_[static_cast<std::size_t>(cy) * map_.nx + cx]) return true;
    }
  return false;
}

Eigen::Vector2d Terrain::keepOffEdges(double x, double y) const noexcept {
  if (!nearEdge(x, y)) return {x, y};
  const double res = map_.resolution;
  const int r = static_cast<int>(std::floor(opt_.edge_search / res));
  const int ix = static_cast<int>(std::lround((x - map_.x0) / res)), iy = static_cast<int>(std::lround((y - map_.y0) / res));
  double best = 1e300;
  Eigen::Vector2d out(x, y);
  for (int b = -r; b <= r; ++b)
    for (int a = -r; a <= r; ++a) {
      const int cx = ix + a, cy = iy + b;
      const double px = map_.x0 + cx * res, py = map_.y0 + cy * res;
      const double d2 = (px - x) * (px - x) + (py - y) * (py - y);
      if (d2 >= best || d2 > opt_.edge_search * opt_.edge_search) continue;
      // off the grid the ground continues as the grid's edge: an edge there only if at the border
      if (edge_[static_cast<std::size_t>(std::clamp(cy, 0, map_.ny - 1)) * map_.nx + std::clamp(cx, 0, map_.nx - 1)]) continue;
      best = d2;
      out = {px, py};
    }
  return out;
}

Eigen::Vector2d Terrain::keepBeyondDrop(double x, double y, double fx, double fy, double foot_radius) const noexcept {
  const double z = ground(x, y);
  if (!(opt_.drop_keepout > 0.0) || !(ground(fx, fy) - z > opt_.edge_height)) return {x, y};
  Eigen::Vector2d dir(x - fx, y - fy);
  const double n = dir.norm();
  if (!(n > 1e-6)) return {x, y};
  dir /= n;
  // up to b and a grid cell: a footstep anywhere in the band can leave it
  const double b = foot_radius + opt_.drop_keepout, reach = b + map_.resolution;
  for (int i = 0; i * 0.005 <= reach + 1e-9; ++i) {
    const Eigen::Vector2d q = Eigen::Vector2d(x, y) + (i * 0.005) * dir;
    if (maxGround(q[0] - b, q[0] + b, q[1] - b, q[1] + b) <= ground(q[0], q[1]) + opt_.edge_height && !nearEdge(q[0], q[1]))
      return q;
  }
  return {x, y};
}

}  // namespace wbosc
