// A simple, documented state estimator for the robot side (until the Appendix C estimator of the
// estimation issue replaces it). It never reads simulator truth, only SensorReadings.
//
//   orientation: each fresh motion-capture frame with ≥ 3 visible torso LEDs gives the torso
//     rotation at the frame's capture time (least-squares rigid fit, Kabsch/SVD); the gyro samples
//     recorded since that time are replayed on top of it (delay compensation); between frames the
//     estimate is propagated with each new gyro sample.
//   base position: from the same fit, carried forward to now with the estimated base velocity.
//   base linear velocity: from the stance-leg kinematics (Jacobians one servo period old), feet
//     in contact are at rest:
//     J_foot,v v_base = −(J_foot,ω ω + J_foot,q q̇) averaged over the feet whose switch is closed,
//     low-pass filtered (first order, time constant `velocity_filter`).
//   joints: encoders as delivered.
// Output: q, v in Pinocchio's convention for RobotModel::update.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <vector>

#include "wbosc/model/robot_model.hpp"
#include "wbosc/robot_io.hpp"

namespace wbosc {

struct SimpleEstimatorOptions {
  std::vector<Eigen::Vector3d> led_pattern;  // torso-frame LED positions, in the mocap's LED order
  std::vector<int> foot_frames;              // tracked frame indices of the feet, in contact-switch order
  Eigen::Vector3d imu_position = Eigen::Vector3d::Zero();  // in the torso frame (rotation: identity)
  double velocity_filter = 0.01;             // s
  double position_gain = 0.2;                // blend toward each (delay-corrected) mocap position
};

class SimpleEstimator {
 public:
  static constexpr int kGyroHistory = 128;

  SimpleEstimator(const RobotModel& model, SimpleEstimatorOptions options);

  // Consume the readings of this servo tick; the foot Jacobians of `model`'s last update (the
  // previous tick) give the leg kinematics. The caller then runs model.update(q(), v()).
  void update(double time, const SensorReadings& in, RobotModel& model) noexcept;

  bool initialized() const { return initialized_; }
  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& v() const { return v_; }
  const Eigen::Matrix3d& rotation() const { return R_; }
  int mocapFramesUsed() const { return frames_used_; }

 private:
  bool fitMocap(const SensorReadings& in, Eigen::Matrix3d& R, Eigen::Vector3d& p) const noexcept;

  SimpleEstimatorOptions opt_;
  int na_ = 0;
  Eigen::VectorXd q_, v_;
  Eigen::Matrix3d R_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_ = Eigen::Vector3d::Zero(), v_base_world_ = Eigen::Vector3d::Zero();
  std::array<double, kGyroHistory> gyro_t_{};
  std::array<Eigen::Vector3d, kGyroHistory> gyro_w_{};
  int gyro_head_ = 0, gyro_count_ = 0;
  double last_imu_stamp_ = -1.0, last_time_ = -1.0;
  bool initialized_ = false;
  int frames_used_ = 0;
};

}  // namespace wbosc
