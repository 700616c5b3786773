#include "wbosc/locomotion/swing_trajectory.hpp"

#include <algorithm>
#include <array>
#include <limits>

#include "wbosc/terrain/height_map.hpp"

namespace wbosc {

double cubicSegment(double p0, double v0, double p1, double v1, double T, double t, double& vel, double& acc) noexcept {
  if (t <= 0.0) { vel = v0; acc = 0.0; return p0; }
  if (t >= T) { vel = v1; acc = 0.0; return p1 + v1 * (t - T); }
  const double D = p1 - p0;
  const double c = (3.0 * D - (2.0 * v0 + v1) * T) / (T * T);
  const double d = (-2.0 * D + (v0 + v1) * T) / (T * T * T);
  vel = v0 + 2 * c * t + 3 * d * t * t;
  acc = 2 * c + 6 * d * t;
  return p0 + v0 * t + c * t * t + d * t * t * t;
}

// p(T) = p1, p'(T) = v1, p''(T) = 0: the commanded acceleration, and so the joint torque
// reference, has no step at either end (nor at a re-plan, which starts a new one from the old
// one's state).
double quinticSegment(double p0, double v0, double a0, double p1, double v1, double T, double t, double& vel,
                      double& acc) noexcept {
  if (t <= 0.0) { vel = v0; acc = a0; return p0; }
  if (t >= T) { vel = v1; acc = 0.0; return p1 + v1 * (t - T); }
  const double V0 = v0 * T, A0 = 0.5 * a0 * T * T, s = t / T;
  // the remaining position, velocity and acceleration conditions at s = 1, solved for b3..b5
  const double P = p1 - p0 - V0 - A0, Q = v1 * T - V0 - 2 * A0, R = -2 * A0;
  const double b3 = 10 * P - 4 * Q + 0.5 * R, b4 = -15 * P + 7 * Q - R, b5 = 6 * P - 3 * Q + 0.5 * R;
  vel = (V0 + 2 * A0 * s + 3 * b3 * s * s + 4 * b4 * s * s * s + 5 * b5 * s * s * s * s) / T;
  acc = (2 * A0 + 6 * b3 * s + 12 * b4 * s * s + 20 * b5 * s * s * s) / (T * T);
  return p0 + V0 * s + A0 * s * s + b3 * s * s * s + b4 * s * s * s * s + b5 * s * s * s * s * s;
}

void SwingTrajectory::lift(const Eigen::Vector3d& start, double apex) noexcept {
  lift_start_ = start;
  apex_ = apex;
  lift_shift_.setZero();
  lift_lead_.setZero();
  leading_ = false;
}

SwingPoint SwingTrajectory::rising(double t) const noexcept {
  SwingPoint p;
  const double T = shape_.lifting, s = std::clamp(t / T, 0.0, 1.0);
  p.position = lift_start_;
  if (lift_shift_.squaredNorm() > 0.0) {  // away from a riser, over the first half of the lifting
    double v, a;
    const double q = quinticSegment(0.0, 0.0, 0.0, 1.0, 0.0, 0.5 * T, t, v, a);
    p.position.head<2>() += q * lift_shift_;
    p.velocity.head<2>() += v * lift_shift_;
    p.acceleration.head<2>() += a * lift_shift_;
  }
  if (leading_) {  // toward a wide step's target, over the whole swing
    double v, a;
    const double q = quinticSegment(0.0, 0.0, 0.0, 1.0, 0.0, T + shape_.landing, t, v, a);
    p.position.head<2>() += q * lift_lead_;
    p.velocity.head<2>() += v * lift_lead_;
    p.acceleration.head<2>() += a * lift_lead_;
  }
  if (shape_.quintic) {
    double v, a;
    p.position[2] = quinticSegment(lift_start_[2], 0.0, 0.0, lift_start_[2] + apex_, 0.0, T, t, v, a);
    p.velocity[2] = v;
    p.acceleration[2] = a;
  } else {
    p.position[2] += apex_ * (3 * s * s - 2 * s * s * s);
    p.velocity[2] = apex_ * (6 * s - 6 * s * s) / T;
  }
  return p;
}

void SwingTrajectory::land(const SwingPoint& from, double segment_start, double landing_end,
                           const Eigen::Vector3d& target) noexcept {
  from_ = from;
  segment_start_ = segment_start;
  landing_end_ = landing_end;
  target_ = target;
  xy_fraction_ = 1.0;
}

double SwingTrajectory::landingAxis(int k, double T, double ts, double fraction, double& vel, double& acc) const noexcept {
  // z over the whole segment, arriving with the touchdown speed; x, y over `fraction` of it
  const double v1 = k == 2 ? -shape_.touchdown_speed : 0.0;
  const double Tk = k == 2 ? T : fraction * T;
  const double p0 = from_.position[k], v0 = from_.velocity[k], a0 = from_.acceleration[k];
  return shape_.quintic ? quinticSegment(p0, v0, a0, target_[k], v1, Tk, ts, vel, acc)
                        : cubicSegment(p0, v0, target_[k], v1, Tk, ts, vel, acc);
}

SwingPoint SwingTrajectory::landing(double t) const noexcept {
  SwingPoint p;
  const double T = std::max(landing_end_ - segment_start_, shape_.min_landing), ts = t - segment_start_;
  for (int k = 0; k < 3; ++k) {
    double v, a;
    p.position[k] = landingAxis(k, T, ts, xy_fraction_, v, a);
    p.velocity[k] = v;
    p.acceleration[k] = a;
  }
  return p;
}

double SwingTrajectory::clearingFraction(const Terrain& terrain, double d, double r) const noexcept {
  if (d < 0.0) return 1.0;
  constexpr std::array<double, 4> kFractions{1.0, 0.85, 0.7, 0.55};
  constexpr int kSamples = 16;
  const double T = std::max(landing_end_ - segment_start_, shape_.min_landing), b = r + d;
  const double z_land = terrain.ground(target_[0], target_[1]);
  double best = -std::numeric_limits<double>::infinity(), best_fraction = 1.0;
  for (const double f : kFractions) {
    double worst = std::numeric_limits<double>::infinity();
    for (int i = 1; i < kSamples; ++i) {
      const double ts = T * i / kSamples;
      double v, a;
      const double x = landingAxis(0, T, ts, f, v, a), y = landingAxis(1, T, ts, f, v, a),
                   z = landingAxis(2, T, ts, f, v, a);
      const double g = terrain.maxGround(x - b, x + b, y - b, y + b);
      if (g > z_land + d) worst = std::min(worst, z - r - g);
    }
    if (worst >= d) return f;  // clears (or meets no obstacle) with this fraction
    if (worst > best) { best = worst; best_fraction = f; }
  }
  return best_fraction;
}

Eigen::Vector2d SwingTrajectory::riserShift(const Terrain& terrain, const Eigen::Vector3d& start, double d,
                                            double r) noexcept {
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  if (d < 0.0) return shift;
  const double reach = r + d, x = start[0], y = start[1];
  const double z0 = terrain.ground(x, y) + d;
  constexpr int kSteps = 16;  // 2 mm steps for r = 1 cm, d = 2 cm
  auto nearest = [&](int axis, double sign) {  // distance to the nearest wall on that side (reach: none)
    for (int i = 0; i <= kSteps; ++i) {
      const double a = sign * reach * i / kSteps;
      const double g = axis == 0 ? terrain.maxGround(x + a, x + a, y - r, y + r) : terrain.maxGround(x - r, x + r, y + a, y + a);
      if (g > z0) return reach * i / kSteps;
    }
    return reach;
  };
  for (int axis = 0; axis < 2; ++axis) {
    const double back = nearest(axis, -1.0), front = nearest(axis, 1.0);
    if (back < reach && front >= reach) shift[axis] = reach - back;  // only one side: away from it
    if (front < reach && back >= reach) shift[axis] = -(reach - front);
  }
  return shift;
}

}  // namespace wbosc
