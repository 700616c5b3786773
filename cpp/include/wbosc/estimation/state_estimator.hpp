// StateEstimator: the motion-capture + IMU orientation estimator of the paper's Appendix C, and
// the base/CoM state built on it (robot side; reads SensorReadings only).
//
// Orientation (Appendix C):
//   * a fixed-size history of gyro samples (body-frame angular velocity, time-stamped; a sample
//     that is not finite or whose norm overflows, |ω| > 1e154 rad/s, is dropped);
//   * on a (delayed) motion-capture frame captured at time k with n visible torso LEDs, fit the
//     affine transform y_i = x + A z_i of the default LED pattern z_i (centred on its geometric
//     centre) by regularised least squares over the visible LEDs (knockout, eqs. 52-57),
//     regularised toward the gyro prediction Ã(k|k−p) of the last update with weight λ (eq. 58);
//   * convert A to the closest rotation through the closest-fit quaternion (Bar-Itzhack's method:
//     the eigenvector of the largest eigenvalue of a symmetric 4x4 matrix built from A);
//   * replay the gyro history from k to now: the current estimate;
//   * between frames, propagate with each new gyro sample.
// Correction of eq. 58: adding vec([ω]×)Δt to vec(A) is the first-order propagation Ȧ = [ω]× A
// evaluated at A = I only; the prediction here is the exact rotation propagation
// Ã = Â ∏ exp([ω_t]× Δt) with body-frame gyro rates (docs/estimation.md).
//
// Degraded input: fewer than 3 visible LEDs (or a singular fit) -> no update, gyro propagation,
// status kUnobservable; a frame older than the last one used or older than the gyro history ->
// ignored (kRejectedOld); an LED whose residual exceeds `outlier_threshold` is knocked out and
// the fit repeated (kOutlierRemoved). The estimate stays finite in every case (tested).
//
// Base and CoM state: base position from the fitted pattern centre, carried forward by the base
// velocity and blended with gain `position_gain` per frame; base linear velocity from the legs in
// contact (feet at rest: J_v v_b = −(J_ω ω + J_q q̇)), or from differentiated mocap positions when
// no foot is in contact, low-pass filtered with `velocity_filter`; joints from the encoders.
// Gyro-only and mocap-only orientations are kept beside it, from the same messages, as baselines.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <vector>

#include "wbosc/model/robot_model.hpp"
#include "wbosc/robot_io.hpp"

namespace wbosc {

struct StateEstimatorOptions {
  std::vector<Eigen::Vector3d> led_pattern;  // torso-frame LED positions, in the mocap's LED order
  std::vector<int> foot_frames;              // tracked frame indices of the feet, contact-switch order
  double lambda = 1.0;                       // regularisation weight of eq. 55 (m², docs/estimation.md)
  double outlier_threshold = 0.02;           // LED residual that knocks the LED out (m)
  double velocity_filter = 0.004;            // s
  double position_gain = 0.2;
  // s: low-pass of the position innovation (the fitted pattern centre against the position the
  // leg kinematics carried forward; positionInnovation())
  double innovation_filter = 0.02;
  // s: low-pass of the velocity innovation (velocityInnovation()): the motion capture's base
  // velocity (differentiated frame to frame) and the leg odometry's, each through this filter
  double velocity_innovation_filter = 0.02;
};

namespace estimator_status {
constexpr unsigned kMocapUsed = 1u << 0;
constexpr unsigned kUnobservable = 1u << 1;  // < 3 LEDs visible (or singular fit): gyro only
constexpr unsigned kRejectedOld = 1u << 2;   // frame out of order or older than the gyro history
constexpr unsigned kOutlierRemoved = 1u << 3;
constexpr unsigned kNoMocapYet = 1u << 4;
}  // namespace estimator_status

class StateEstimator {
 public:
  static constexpr int kHistory = 1024;  // gyro samples (1.02 s at 1 kHz: covers a 0.5 s dropout)

  StateEstimator(const RobotModel& model, StateEstimatorOptions options);

  // ---- the full robot-side update (once per servo tick). Uses the foot Jacobians of `model`'s
  // last update (one tick old); the caller then runs model.update(q(), v()).
  // `stance` (optional): feet the behaviour knows to be stance feet; a foot counts as at rest only
  // if its switch is closed and it is listed (a swing foot touching early is not trusted yet).
  void update(double time, const SensorReadings& in, RobotModel& model,
              const std::array<bool, kMaxContacts>* stance = nullptr) noexcept;

  // ---- orientation estimator on its own (for tests and other robots)
  void addGyro(double stamp, const Eigen::Vector3d& omega_body) noexcept;
  // Returns status bits (estimator_status). leds/visible have `n` entries in pattern order.
  unsigned addMocap(double stamp, const Eigen::Vector3d* leds, const bool* visible, int n) noexcept;
  // Closest rotation to a 3x3 matrix through the closest-fit quaternion (Bar-Itzhack): the top
  // eigenvector of a symmetric 4x4 matrix K(a). With a guess (the previous frame's orientation),
  // shifted power iteration finds it in a few matrix-vector products and certifies it (small
  // residual, and an eigenvalue above |K|/√2, which only the top one can have); otherwise, or
  // without a guess, the eigen-solver decides (10x the cost). Bounded: at most kPowerIterations
  // products, then the eigen-solver (Eigen's own cap on its QR sweeps); if that fails or gives no
  // unit vector, the identity. *method (if given) tells which one answered.
  static constexpr int kPowerIterations = 12;
  enum class QuaternionMethod { kPowerIteration, kEigenSolver, kIdentity };
  static Eigen::Quaterniond closestQuaternion(const Eigen::Matrix3d& a, const Eigen::Quaterniond* guess = nullptr,
                                              QuaternionMethod* method = nullptr) noexcept;

  bool initialized() const { return initialized_; }
  const Eigen::Matrix3d& rotation() const { return R_now_; }
  const Eigen::Matrix3d& gyroOnlyRotation() const { return R_gyro_; }
  const Eigen::Matrix3d& mocapOnlyRotation() const { return R_mocap_; }
  const Eigen::Vector3d& patternCentreAtFrame() const { return x_frame_; }
  double lastFrameStamp() const { return frame_stamp_; }
  unsigned status() const { return status_; }
  // The motion capture's disagreement with the leg odometry: at each frame, the pattern centre's
  // base position carried to now minus the position the base velocity (from the stance legs'
  // encoders) carried forward since the last frame, low-passed over `innovation_filter` (m,
  // world frame). Zero-mean noise (~0.1 mm) while the encoders and the model are right; a bias
  // grows when the odometry is wrong (a frozen encoder, a slipping foot). A push shows in it only
  // through the slip it may cause: the legs measure the velocity it gives the torso.
  const Eigen::Vector3d& positionInnovation() const { return innovation_; }
  // The leg odometry's base velocity against the motion capture's (the fitted base position
  // differentiated frame to frame), both low-passed over `velocity_innovation_filter` at the
  // frames (m/s, world frame). It tells a corrupted odometry (a frozen encoder: the stance leg's
  // kinematics carry the error, 0.06-0.5 m/s before the fault monitor flags it) from a real
  // change of motion (a push: both see it; unfaulted stepping keeps it below 0.03 m/s in 99 % of
  // the ticks, 0.05 at most).
  const Eigen::Vector3d& velocityInnovation() const { return velocity_innovation_; }
  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& v() const { return v_; }
  double lambda() const { return opt_.lambda; }
  void setLambda(double lambda) { opt_.lambda = lambda; }

 private:
  bool fit(const Eigen::Vector3d* leds, const std::array<bool, kMaxLeds>& use, int n, const Eigen::Matrix3d* prior,
           Eigen::Vector3d& x, Eigen::Matrix3d& A) const noexcept;
  Eigen::Matrix3d propagate(Eigen::Matrix3d R, double from, double to) const noexcept;

  StateEstimatorOptions opt_;
  int na_ = 0, n_leds_ = 0;
  std::array<Eigen::Vector3d, kMaxLeds> z_{};  // centred pattern
  Eigen::Vector3d centre_ = Eigen::Vector3d::Zero();  // pattern centre in the torso frame
  // gyro history (ring buffer)
  std::array<double, kHistory> gyro_t_{};
  std::array<Eigen::Vector3d, kHistory> gyro_w_{};
  int gyro_head_ = 0, gyro_count_ = 0;
  double gyro_last_ = -1.0;
  // orientation state
  Eigen::Matrix3d R_now_ = Eigen::Matrix3d::Identity(), R_frame_ = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R_gyro_ = Eigen::Matrix3d::Identity(), R_mocap_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d x_frame_ = Eigen::Vector3d::Zero(), x_prev_frame_ = Eigen::Vector3d::Zero();
  double frame_stamp_ = -1.0, prev_frame_stamp_ = -1.0;
  bool initialized_ = false;
  unsigned status_ = estimator_status::kNoMocapYet;
  // base state
  Eigen::VectorXd q_, v_;
  Eigen::Vector3d p_ = Eigen::Vector3d::Zero(), v_world_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d innovation_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d base_frame_ = Eigen::Vector3d::Zero();  // the last frame's base position
  Eigen::Vector3d mocap_velocity_ = Eigen::Vector3d::Zero(), odometry_velocity_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_innovation_ = Eigen::Vector3d::Zero();
  bool have_mocap_velocity_ = false;
  double last_time_ = -1.0, last_mocap_seen_ = -1.0;
  bool have_position_ = false;
};

}  // namespace wbosc
