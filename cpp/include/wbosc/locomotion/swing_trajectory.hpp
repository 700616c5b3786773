// SwingTrajectory: the swing foot's reference as a value (robot side; world frame, m, m/s, m/s²,
// s since the phase began). Two segments:
//   rising  (the lifting phase): z from the lift-off point up to the apex (a cubic, or a quintic
//           with zero acceleration at both ends); x, y fixed, plus two optional quintic moves: a
//           sideways shift away from a riser over the first half of the lifting (liftShift), and
//           a lead toward a wide step's target over the whole swing (lead);
//   landing (the landing phase): per axis a cubic (or quintic) from the state the segment starts
//           in to the target, arriving with −touchdown_speed in z and at rest in x, y; x, y may
//           end earlier (xy_fraction < 1, where the path must clear an edge: shapeLanding); after
//           its end the reference keeps moving at the end velocity (a late touchdown).
// A re-plan starts a new landing segment from the reference's position, velocity and
// acceleration, so the reference has no jump. Pure functions of the stored values (no clock, no
// model), so each shape is testable on hand-built inputs; nothing allocates.
#pragma once

#include <Eigen/Core>

namespace wbosc {

class Terrain;

struct SwingPoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero(), velocity = Eigen::Vector3d::Zero(),
                  acceleration = Eigen::Vector3d::Zero();
};

// Third-order polynomial with p(0) = p0, p'(0) = v0, p(T) = p1, p'(T) = v1; held (moving at v1)
// after T. Returns the position; vel and acc the derivatives.
double cubicSegment(double p0, double v0, double p1, double v1, double T, double t, double& vel, double& acc) noexcept;
// Fifth-order polynomial with p(0) = p0, p'(0) = v0, p''(0) = a0, p(T) = p1, p'(T) = v1, p''(T) = 0.
double quinticSegment(double p0, double v0, double a0, double p1, double v1, double T, double t, double& vel,
                      double& acc) noexcept;

class SwingTrajectory {
 public:
  struct Shape {
    bool quintic = false;          // quintic rise and landing (else cubic)
    double touchdown_speed = 0.3;  // m/s downward at the end of the landing, and after it
    double lifting = 0.145;        // s: the lifting phase (the rise)
    double landing = 0.15;         // s: the nominal landing phase (the lead spans lifting + landing)
    double min_landing = 0.05;     // s: a landing segment's shortest duration (SwingOptions::min_landing_duration)
  };

  SwingTrajectory() = default;
  explicit SwingTrajectory(const Shape& shape) : shape_(shape) {}

  // ---- the rise
  // A new step: the foot lifts from `start` to `apex` m above it; no shift, no lead.
  void lift(const Eigen::Vector3d& start, double apex) noexcept;
  void setLiftShift(const Eigen::Vector2d& shift) noexcept { lift_shift_ = shift; }
  // x, y move by `offset` (m) over the whole swing (lifting + landing), on top of the shift
  void lead(const Eigen::Vector2d& offset) noexcept { lift_lead_ = offset; leading_ = true; }
  bool leading() const noexcept { return leading_; }
  const Eigen::Vector3d& liftStart() const noexcept { return lift_start_; }
  const Eigen::Vector2d& liftShift() const noexcept { return lift_shift_; }
  double apex() const noexcept { return apex_; }
  SwingPoint rising(double t) const noexcept;

  // ---- the landing
  // A landing segment from `from` (reference position, velocity, acceleration) starting at
  // segment_start s into the landing phase, to `target`, the landing ending at landing_end s into
  // the phase (the segment lasts at least 0.05 s). xy_fraction is reset to 1.
  void land(const SwingPoint& from, double segment_start, double landing_end, const Eigen::Vector3d& target) noexcept;
  void setXyFraction(double f) noexcept { xy_fraction_ = f; }
  double xyFraction() const noexcept { return xy_fraction_; }
  const Eigen::Vector3d& target() const noexcept { return target_; }
  double landingEnd() const noexcept { return landing_end_; }
  double segmentStart() const noexcept { return segment_start_; }
  SwingPoint landing(double t) const noexcept;  // t: s into the landing phase

  // ---- shaping against the perceived ground (path_clearance d, foot radius r; m)
  // The largest x, y fraction (1, 0.85, 0.7, 0.55) at which the landing path's lowest point passes
  // d above every ground higher than the landing point's own by more than d (16 samples; the foot's
  // box widened by r + d); where none does, the one that clears most. d < 0: 1.
  double clearingFraction(const Terrain& terrain, double d, double r) const noexcept;
  // The sideways move that takes a foot lifting at `start` d clear of ground higher than its own by
  // more than d within r + d of its centre (a riser beside it), on the one side that has such
  // ground (none, or both sides: no move). d < 0: zero.
  static Eigen::Vector2d riserShift(const Terrain& terrain, const Eigen::Vector3d& start, double d, double r) noexcept;

 private:
  // the landing segment's axis k, ts s into a segment of T s, x and y over `fraction` of it
  double landingAxis(int k, double T, double ts, double fraction, double& vel, double& acc) const noexcept;

  Shape shape_;
  Eigen::Vector3d lift_start_ = Eigen::Vector3d::Zero();
  double apex_ = 0.0;
  Eigen::Vector2d lift_shift_ = Eigen::Vector2d::Zero(), lift_lead_ = Eigen::Vector2d::Zero();
  bool leading_ = false;
  SwingPoint from_;
  double segment_start_ = 0.0, landing_end_ = 0.0, xy_fraction_ = 1.0;
  Eigen::Vector3d target_ = Eigen::Vector3d::Zero();
};

}  // namespace wbosc
