// Terrain as the robot perceives it: a height map on a regular grid (what a perception system
// gives a legged robot), and what the stepping derives from it (robot side, Eigen only):
//   - ground(x, y): the map's height, bilinear between grid points; the nearest edge value
//     outside the grid (the ground goes on);
//   - the CoM height surface: a uniform bicubic B-spline whose control points are the map's
//     averages over `com_spacing` squares. It is C² (the PIP needs h and its first and second
//     derivatives, phase_space_planner.hpp) and smooths a step into an S over about
//     3 × com_spacing, like the paper's half-cosine blends (Fig. 5), without knowing the step;
//   - edges: grid points within `edge_keepout` of a height change larger than `edge_height`
//     (a riser, a stair's nosing); footsteps are moved to the nearest point off them;
//   - the highest ground over a box (the swing foot's clearance).
// Everything is computed at construction; the queries are bounded and allocation-free.
#pragma once

#include <Eigen/Core>

#include <vector>

#include "wbosc/planning/phase_space_planner.hpp"

namespace wbosc {

struct HeightMap {
  double x0 = 0.0, y0 = 0.0;   // m: the position of grid point (0, 0)
  double resolution = 0.02;    // m between grid points, along x and y
  int nx = 0, ny = 0;          // grid points along x (columns) and y (rows)
  Eigen::VectorXd heights;     // ny · nx, row-major: heights[iy · nx + ix] at (x0 + ix·res, y0 + iy·res)

  bool empty() const noexcept { return nx <= 0 || ny <= 0; }
  // throws std::invalid_argument naming the problem (sizes, a non-positive or non-finite
  // resolution or origin, a non-finite height)
  void validate() const;
  double at(int ix, int iy) const noexcept;           // clamped to the grid; 0 when empty
  double height(double x, double y) const noexcept;   // bilinear; 0 when empty
};

struct TerrainOptions {
  double com_spacing = 0.1;    // m: the CoM surface's control-point spacing (smoothing length)
  double edge_height = 0.025;  // m: a height change larger than this within edge_keepout is an edge
  double edge_keepout = 0.03;  // m: footsteps keep this far from an edge (0: anywhere)
  double edge_search = 0.15;   // m: how far a footstep may be moved off an edge (else it stays)
  // m: a step down keeps the foot's centre this far (plus its radius) from the ground it steps
  // down from, moving the footstep on along the step's direction (keepBeyondDrop). 0: off
  double drop_keepout = 0.0;
};

// z = offset + the smoothed ground (the CoM surface of the walking behaviour)
class TerrainSurface : public HeightSurface {
 public:
  void evaluate(double x, double y, double& h, double& hx, double& hy, double& hxx, double& hxy,
                double& hyy) const noexcept override;
  void setOffset(double offset) noexcept { offset_ = offset; }
  double offset() const noexcept { return offset_; }

 private:
  friend class Terrain;
  double offset_ = 0.0, cx0_ = 0.0, cy0_ = 0.0, spacing_ = 0.1;
  int ncx_ = 0, ncy_ = 0;
  std::vector<double> control_;  // ncy · ncx
};

class Terrain {
 public:
  Terrain() : Terrain(HeightMap{}, TerrainOptions{}) {}  // flat ground at height 0
  Terrain(HeightMap map, TerrainOptions options);        // throws std::invalid_argument on a bad map or option

  const HeightMap& map() const noexcept { return map_; }
  const TerrainOptions& options() const noexcept { return opt_; }
  double ground(double x, double y) const noexcept { return map_.height(x, y); }
  // the smoothed ground without offset (the CoM surface minus the CoM height)
  double smoothGround(double x, double y) const noexcept;
  // highest map height over the box [xa, xb] × [ya, yb] (grid points in it, and its corners)
  double maxGround(double xa, double xb, double ya, double yb) const noexcept;
  bool nearEdge(double x, double y) const noexcept;
  // the nearest grid point to (x, y) that is not near an edge, within edge_search; (x, y) itself
  // when it is not near an edge, or when nothing within edge_search is
  Eigen::Vector2d keepOffEdges(double x, double y) const noexcept;
  // a footstep (x, y) lower by more than edge_height than the lift-off point (fx, fy) (a step
  // down) with higher ground within foot_radius + drop_keepout of it: moved on, away from the
  // lift-off point, by up to foot_radius + drop_keepout + one grid cell in 5 mm steps, to the
  // first point clear of both that ground (within edge_height) and the edges; (x, y) itself when
  // none is, or when the step is not down. A foot landing short of such a step meets the corner
  // it steps from, and a point foot slides off a corner
  Eigen::Vector2d keepBeyondDrop(double x, double y, double fx, double fy, double foot_radius) const noexcept;
  TerrainSurface& comSurface() noexcept { return surface_; }
  const TerrainSurface& comSurface() const noexcept { return surface_; }

 private:
  HeightMap map_;
  TerrainOptions opt_;
  std::vector<unsigned char> edge_;  // per grid point: within edge_keepout of an edge
  TerrainSurface surface_;
};

}  // namespace wbosc
