#include "wbosc/estimation/simple_estimator.hpp"

#include <Eigen/SVD>

#include <cmath>
#include <stdexcept>

namespace wbosc {

namespace {
Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}
}  // namespace

SimpleEstimator::SimpleEstimator(const RobotModel& model, SimpleEstimatorOptions options) : opt_(std::move(options)) {
  na_ = model.numActuated();
  if (opt_.led_pattern.size() < 3) throw std::invalid_argument("SimpleEstimator: needs at least 3 LEDs in the pattern");
  if (static_cast<int>(opt_.led_pattern.size()) > kMaxLeds) throw std::invalid_argument("SimpleEstimator: too many LEDs");
  q_ = model.neutralConfiguration();
  v_ = Eigen::VectorXd::Zero(model.nv());
}

bool SimpleEstimator::fitMocap(const SensorReadings& in, Eigen::Matrix3d& R, Eigen::Vector3d& p) const noexcept {
  int n = 0;
  Eigen::Vector3d cw = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
  const int leds = std::min<int>(in.num_leds, static_cast<int>(opt_.led_pattern.size()));
  for (int i = 0; i < leds; ++i)
    if (in.led_visible[i] && in.led[i].allFinite()) { cw += in.led[i]; cb += opt_.led_pattern[i]; ++n; }
  if (n < 3) return false;
  cw /= n;
  cb /= n;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (int i = 0; i < leds; ++i)
    if (in.led_visible[i] && in.led[i].allFinite()) H += (opt_.led_pattern[i] - cb) * (in.led[i] - cw).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  R = svd.matrixV() * D * svd.matrixU().transpose();
  p = cw - R * cb;
  return R.allFinite() && p.allFinite();
}

void SimpleEstimator::update(double time, const SensorReadings& in, RobotModel& model) noexcept {
  const double dt = last_time_ < 0 ? 0.0 : time - last_time_;
  last_time_ = time;
  // gyro: record and propagate with each new sample
  if (in.imu_stamp > last_imu_stamp_ && in.gyro.allFinite()) {
    const double dti = last_imu_stamp_ < 0 ? 0.0 : in.imu_stamp - last_imu_stamp_;
    last_imu_stamp_ = in.imu_stamp;
    gyro_t_[gyro_head_] = in.imu_stamp;
    gyro_w_[gyro_head_] = in.gyro;
    gyro_head_ = (gyro_head_ + 1) % kGyroHistory;
    gyro_count_ = std::min(gyro_count_ + 1, kGyroHistory);
    R_ = R_ * expSO3(in.gyro * dti);
  }
  // motion capture: fit at the capture time, then replay the gyro samples taken since
  if (in.mocap_fresh) {
    Eigen::Matrix3d Rm;
    Eigen::Vector3d pm;
    if (fitMocap(in, Rm, pm)) {
      double t_prev = in.mocap_stamp;
      for (int k = gyro_count_; k >= 1; --k) {
        const int idx = (gyro_head_ - k + kGyroHistory) % kGyroHistory;
        if (gyro_t_[idx] <= in.mocap_stamp) continue;
        Rm = Rm * expSO3(gyro_w_[idx] * (gyro_t_[idx] - t_prev));
        t_prev = gyro_t_[idx];
      }
      R_ = Rm;
      const Eigen::Vector3d p_now = pm + v_base_world_ * std::max(0.0, time - in.mocap_stamp);
      p_ = initialized_ ? Eigen::Vector3d(p_ + opt_.position_gain * (p_now - p_)) : p_now;
      initialized_ = true;
      ++frames_used_;
    }
  }
  // re-orthonormalise
  const Eigen::Quaterniond quat(R_);
  R_ = quat.normalized().toRotationMatrix();
  if (in.joint_position.size() == na_) {
    q_.tail(na_) = in.joint_position;
    v_.tail(na_) = in.joint_velocity;
  }
  q_.head<3>() = p_;
  q_.segment<4>(3) = quat.normalized().coeffs();  // (x, y, z, w)
  const Eigen::Vector3d omega_body = in.gyro.allFinite() ? in.gyro : Eigen::Vector3d::Zero();  // IMU axes = torso axes
  v_.segment<3>(3) = omega_body;
  // base linear velocity from the feet in contact
  Eigen::VectorXd& v = v_;
  v.head<3>().setZero();
  // Leg kinematics: the foot Jacobians depend on q only; those of the previous tick's model
  // update (one servo period old) are used, which saves a kinematics pass per tick. The first
  // tick computes them.
  if (!model.updated()) {
    if (model.setState(q_, v) != Status::kOk) return;
    model.computeKinematics();
  }
  Eigen::Vector3d vb = Eigen::Vector3d::Zero();
  int feet = 0;
  for (std::size_t c = 0; c < opt_.foot_frames.size() && static_cast<int>(c) < in.num_contacts; ++c) {
    if (!in.contact[c]) continue;
    const Matrix6Xd& J = model.frameJacobian(opt_.foot_frames[c]);
    // foot velocity with zero base linear velocity, then solve J_v v_b = −that (J_v = R here)
    const Eigen::Vector3d rest = J.topRows<3>() * v;
    vb += -(J.topLeftCorner<3, 3>().transpose() * rest);  // J_v is a rotation: inverse = transpose
    ++feet;
  }
  if (feet > 0) {
    vb /= feet;
    const double alpha = dt > 0 ? dt / (opt_.velocity_filter + dt) : 1.0;
    const Eigen::Vector3d vw = R_ * vb;
    v_base_world_ += alpha * (vw - v_base_world_);
  }
  v_.head<3>() = R_.transpose() * v_base_world_;
  p_ += v_base_world_ * dt;
  q_.head<3>() = p_;
}

}  // namespace wbosc
