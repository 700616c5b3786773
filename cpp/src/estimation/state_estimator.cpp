#include "wbosc/estimation/state_estimator.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace wbosc {

namespace es = estimator_status;

namespace {

// A gyro sample is a measurement if it is finite with a finite norm (|ω| < 1e154 rad/s: past that,
// ω·dt and the rotation angle overflow to NaN).
bool usableRate(const Eigen::Vector3d& w) { return w.allFinite() && std::isfinite(w.norm()); }

Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  // no rotation for an angle that is not finite: a usable rate over a gap so long (a clock jump
  // of 1e300 s) that ω·dt overflows; the estimate is held, and the next mocap frame corrects it
  if (!(a > 1e-15) || !std::isfinite(a)) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Matrix3d orthonormal(const Eigen::Matrix3d& R) { return Eigen::Quaterniond(R).normalized().toRotationMatrix(); }

}  // namespace

StateEstimator::StateEstimator(const RobotModel& model, StateEstimatorOptions options) : opt_(std::move(options)) {
  na_ = model.numActuated();
  n_leds_ = static_cast<int>(opt_.led_pattern.size());
  if (n_leds_ < 3) throw std::invalid_argument("StateEstimator: the LED pattern needs at least 3 LEDs");
  if (n_leds_ > kMaxLeds) throw std::invalid_argument("StateEstimator: at most 12 LEDs are supported");
  if (!(opt_.lambda >= 0.0)) throw std::invalid_argument("StateEstimator: lambda must be >= 0");
  for (const auto& p : opt_.led_pattern) centre_ += p;
  centre_ /= n_leds_;
  for (int i = 0; i < n_leds_; ++i) z_[static_cast<std::size_t>(i)] = opt_.led_pattern[static_cast<std::size_t>(i)] - centre_;
  q_ = model.neutralConfiguration();
  v_ = Eigen::VectorXd::Zero(model.nv());
}

void StateEstimator::addGyro(double stamp, const Eigen::Vector3d& w) noexcept {
  if (!usableRate(w) || !std::isfinite(stamp) || stamp <= gyro_last_) return;
  const double dt = gyro_last_ < 0 ? 0.0 : stamp - gyro_last_;
  gyro_last_ = stamp;
  gyro_t_[static_cast<std::size_t>(gyro_head_)] = stamp;
  gyro_w_[static_cast<std::size_t>(gyro_head_)] = w;
  gyro_head_ = (gyro_head_ + 1) % kHistory;
  gyro_count_ = std::min(gyro_count_ + 1, kHistory);
  const Eigen::Matrix3d step = expSO3(w * dt);
  R_now_ = orthonormal(R_now_ * step);
  R_gyro_ = orthonormal(R_gyro_ * step);
}

// R propagated with the gyro samples from time `from` to time `to` (each sample ω_j at t_j covers
// (t_{j−1}, t_j]); exact rotation composition.
Eigen::Matrix3d StateEstimator::propagate(Eigen::Matrix3d R, double from, double to) const noexcept {
  double t_prev = from;
  // the first sample after `from`: scan back from the newest (the window is a few samples; the
  // history holds up to a second of them)
  int first = 0;
  while (first < gyro_count_ &&
         gyro_t_[static_cast<std::size_t>((gyro_head_ - 1 - first + kHistory) % kHistory)] > from)
    ++first;
  for (int k = first; k >= 1; --k) {
    const int idx = (gyro_head_ - k + kHistory) % kHistory;
    const double t = gyro_t_[static_cast<std::size_t>(idx)];
    if (t <= from) continue;
    const double t_end = std::min(t, to);
    if (t_end > t_prev) R = R * expSO3(gyro_w_[static_cast<std::size_t>(idx)] * (t_end - t_prev));
    t_prev = t_end;
    if (t >= to) break;
  }
  return orthonormal(R);
}

// Regularised affine fit (eqs. 52-57): θ = (x, vec(A)) minimising Σ |y_i − x − A z_i|² over the
// LEDs in `use` plus λ |vec(A) − vec(prior)|². The problem separates by rows of A: row r of the
// LEDs, y_i[r] = x[r] + A_r z_i, with the same regressor w_i = (1, z_i) for every row, and the
// regulariser is a sum over rows as well. So eq. 57's 12×12 normal equations are the Kronecker
// product of one 4×4 system N = Σ w_i w_iᵀ + λ diag(0, 1, 1, 1) with I₃: one 4×4 LDLT solves
// the three rows at once (same solution, a tenth of the work).
bool StateEstimator::fit(const Eigen::Vector3d* leds, const std::array<bool, kMaxLeds>& use, int n,
                         const Eigen::Matrix3d* prior, Eigen::Vector3d& x, Eigen::Matrix3d& A) const noexcept {
  Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 4, 3> rhs = Eigen::Matrix<double, 4, 3>::Zero();  // column r: row r of the LEDs
  int count = 0;
  for (int i = 0; i < n; ++i) {
    if (!use[static_cast<std::size_t>(i)]) continue;
    ++count;
    Eigen::Vector4d w;
    w << 1.0, z_[static_cast<std::size_t>(i)];
    N.noalias() += w * w.transpose();
    rhs.noalias() += w * leds[i].transpose();
  }
  if (count < 3) return false;
  if (prior && opt_.lambda > 0.0) {
    N.bottomRightCorner<3, 3>().diagonal().array() += opt_.lambda;
    rhs.bottomRows<3>().noalias() += opt_.lambda * prior->transpose();
  }
  Eigen::LDLT<Eigen::Matrix4d> ldlt(N);
  if (ldlt.info() != Eigen::Success) return false;
  // singular (λ = 0 with coplanar or too few LEDs): the smallest pivot vanishes
  const auto d = ldlt.vectorD();
  if (!(d.minCoeff() > 1e-12 * std::max(d.maxCoeff(), 1e-12))) return false;
  const Eigen::Matrix<double, 4, 3> theta = ldlt.solve(rhs);
  if (!theta.allFinite()) return false;
  x = theta.row(0).transpose();
  A = theta.bottomRows<3>().transpose();
  return true;
}

Eigen::Quaterniond StateEstimator::closestQuaternion(const Eigen::Matrix3d& a, const Eigen::Quaterniond* guess,
                                                     QuaternionMethod* method) noexcept {
  // Maximise tr(Aᵀ R(q)) over unit q = (w, x, y, z): the quadratic form qᵀ K q below
  // (Bar-Itzhack 2000); its top eigenvector is the closest-fit quaternion, and R(q) the rotation
  // closest to A in the Frobenius norm.
  Eigen::Matrix4d K;
  K << a(0, 0) + a(1, 1) + a(2, 2), a(2, 1) - a(1, 2), a(0, 2) - a(2, 0), a(1, 0) - a(0, 1),
      a(2, 1) - a(1, 2), a(0, 0) - a(1, 1) - a(2, 2), a(0, 1) + a(1, 0), a(0, 2) + a(2, 0),
      a(0, 2) - a(2, 0), a(0, 1) + a(1, 0), -a(0, 0) + a(1, 1) - a(2, 2), a(1, 2) + a(2, 1),
      a(1, 0) - a(0, 1), a(0, 2) + a(2, 0), a(1, 2) + a(2, 1), -a(0, 0) - a(1, 1) + a(2, 2);
  const double k_norm = K.norm();
  if (guess && k_norm > 0.0 && std::isfinite(k_norm) && guess->coeffs().allFinite() && guess->norm() > 0.5) {
    // For A = s R the eigenvalues of K are 3s, −s, −s, −s (trace 0); shifted by σ = |A|/√3 (= s)
    // the others nearly vanish against the top one, so each product gains orders of magnitude.
    const double sigma = a.norm() / std::sqrt(3.0);
    Eigen::Vector4d q(guess->w(), guess->x(), guess->y(), guess->z());
    q.normalize();
    for (int it = 0; it < kPowerIterations; ++it) {
      Eigen::Vector4d next = K * q + sigma * q;
      const double n = next.norm();
      if (!(n > 0.0)) break;
      next /= n;
      const double change = (next - q).norm();
      q = next;
      if (change < 1e-15) break;
    }
    const Eigen::Vector4d Kq = K * q;
    const double lambda = q.dot(Kq);
    // an eigenvalue above |K|_F/√2 is the largest (any other μ has μ² ≤ |K|² − λ² < λ²)
    if ((Kq - lambda * q).norm() <= 1e-12 * k_norm && lambda > k_norm / std::sqrt(2.0)) {
      if (method) *method = QuaternionMethod::kPowerIteration;
      return Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    }
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(K);
  const Eigen::Vector4d q = eig.eigenvectors().col(3);
  Eigen::Quaterniond out(q[0], q[1], q[2], q[3]);
  if (eig.info() != Eigen::Success || !out.coeffs().allFinite() || out.norm() < 0.5) {
    if (method) *method = QuaternionMethod::kIdentity;
    return Eigen::Quaterniond::Identity();
  }
  if (method) *method = QuaternionMethod::kEigenSolver;
  return out.normalized();
}

unsigned StateEstimator::addMocap(double stamp, const Eigen::Vector3d* leds, const bool* visible, int n) noexcept {
  unsigned st = 0;
  n = std::min(n, n_leds_);
  if (!std::isfinite(stamp) || stamp <= frame_stamp_) return es::kRejectedOld;
  // the replay needs the gyro history back to the frame (and to the previous frame, for the prior)
  const double oldest = gyro_count_ > 0 ? gyro_t_[static_cast<std::size_t>((gyro_head_ - gyro_count_ + kHistory) % kHistory)] : stamp;
  if (initialized_ && stamp < oldest) return es::kRejectedOld;  // cannot be replayed to now
  std::array<bool, kMaxLeds> use{};
  int count = 0;
  for (int i = 0; i < n; ++i) {
    use[static_cast<std::size_t>(i)] = visible[i] && leds[i].allFinite();
    count += use[static_cast<std::size_t>(i)];
  }
  if (count < 3) return es::kUnobservable;
  Eigen::Matrix3d prior = R_frame_;
  const bool have_prior = initialized_ && frame_stamp_ >= oldest - 1e-9;
  if (have_prior) prior = propagate(R_frame_, frame_stamp_, stamp);  // Ã(k|k−p), eq. 58 (exact form)
  Eigen::Vector3d x;
  Eigen::Matrix3d A;
  if (!fit(leds, use, n, have_prior ? &prior : nullptr, x, A)) return es::kUnobservable;
  // knock out outliers (largest residual first), refit, at most twice
  for (int pass = 0; pass < 2; ++pass) {
    int worst = -1;
    double worst_r = opt_.outlier_threshold;
    for (int i = 0; i < n; ++i) {
      if (!use[static_cast<std::size_t>(i)]) continue;
      const double r = (leds[i] - x - A * z_[static_cast<std::size_t>(i)]).norm();
      if (r > worst_r) { worst_r = r; worst = i; }
    }
    if (worst < 0 || count - 1 < 3) break;
    use[static_cast<std::size_t>(worst)] = false;
    --count;
    st |= es::kOutlierRemoved;
    if (!fit(leds, use, n, have_prior ? &prior : nullptr, x, A)) return st | es::kUnobservable;
  }
  const Eigen::Quaterniond q_prior(initialized_ ? prior : R_frame_);
  const Eigen::Quaterniond q_fit = closestQuaternion(A, initialized_ ? &q_prior : nullptr);
  const Eigen::Matrix3d R = q_fit.toRotationMatrix();
  if (!R.allFinite() || !x.allFinite()) return st | es::kUnobservable;
  // the mocap-only baseline: an unregularised fit when it is well posed, held until the next frame
  Eigen::Vector3d x0;
  Eigen::Matrix3d A0;
  R_mocap_ = fit(leds, use, n, nullptr, x0, A0) ? closestQuaternion(A0, &q_fit).toRotationMatrix() : R;
  if (!initialized_) R_gyro_ = propagate(R, stamp, gyro_last_ > stamp ? gyro_last_ : stamp);
  prev_frame_stamp_ = frame_stamp_;
  x_prev_frame_ = x_frame_;
  R_frame_ = R;
  x_frame_ = x;
  frame_stamp_ = stamp;
  R_now_ = gyro_last_ > stamp ? propagate(R, stamp, gyro_last_) : R;  // replay to now
  initialized_ = true;
  return st | es::kMocapUsed;
}

void StateEstimator::update(double time, const SensorReadings& in, RobotModel& model,
                            const std::array<bool, kMaxContacts>* stance) noexcept {
  const double dt = last_time_ < 0 ? 0.0 : time - last_time_;
  last_time_ = time;
  if (in.imu_stamp >= 0) addGyro(in.imu_stamp, in.gyro);
  status_ = initialized_ ? 0u : es::kNoMocapYet;
  bool new_frame = false;
  if (in.mocap_fresh && in.mocap_stamp > last_mocap_seen_) {
    last_mocap_seen_ = in.mocap_stamp;
    bool vis[kMaxLeds];
    for (int i = 0; i < kMaxLeds; ++i) vis[i] = in.led_visible[static_cast<std::size_t>(i)];
    const unsigned st = addMocap(in.mocap_stamp, in.led.data(), vis, in.num_leds);
    status_ |= st;
    if (st & es::kMocapUsed) { status_ &= ~es::kNoMocapYet; new_frame = true; }
  }
  if (!initialized_) return;
  if (in.joint_position.size() == na_ && in.joint_position.allFinite() && in.joint_velocity.allFinite()) {
    model.setJointPositions(in.joint_position, q_);  // (cos, sin) for a continuous joint
    v_.tail(na_) = in.joint_velocity;
  }
  const Eigen::Quaterniond quat(R_now_);
  q_.segment<4>(3) = quat.coeffs();
  v_.segment<3>(3) = usableRate(in.gyro) ? in.gyro : Eigen::Vector3d::Zero();
  // base linear velocity: legs in contact (Jacobians of the previous model update), else mocap
  Eigen::Vector3d vb = Eigen::Vector3d::Zero();
  int feet = 0;
  if (model.updated()) {
    v_.head<3>().setZero();
    for (std::size_t c = 0; c < opt_.foot_frames.size() && static_cast<int>(c) < in.num_contacts; ++c) {
      if (!in.contact[c] || (stance && !(*stance)[c])) continue;
      const Matrix6Xd& J = model.frameJacobian(opt_.foot_frames[c]);
      const Eigen::Vector3d rest = J.topRows<3>() * v_;
      vb += -(J.topLeftCorner<3, 3>().transpose() * rest);  // J_v is the base rotation
      ++feet;
    }
  }
  const double alpha = dt > 0 ? dt / (opt_.velocity_filter + dt) : 1.0;
  if (feet > 0) {
    v_world_ += alpha * (R_now_ * (vb / feet) - v_world_);
  } else if (new_frame && prev_frame_stamp_ >= 0 && frame_stamp_ > prev_frame_stamp_) {
    const Eigen::Vector3d vm = (x_frame_ - x_prev_frame_) / (frame_stamp_ - prev_frame_stamp_);
    const double a = (frame_stamp_ - prev_frame_stamp_) / (opt_.velocity_filter + frame_stamp_ - prev_frame_stamp_);
    v_world_ += a * (vm - v_world_);
  }
  // base position: the pattern centre of the frame, carried to now, blended in
  p_ += v_world_ * dt;
  if (new_frame) {
    const Eigen::Vector3d p_frame = x_frame_ - R_frame_ * centre_;
    const Eigen::Vector3d p_now = p_frame + v_world_ * std::max(0.0, time - frame_stamp_);
    if (have_position_ && prev_frame_stamp_ >= 0 && frame_stamp_ > prev_frame_stamp_) {
      // (the frame interval in the filter weights capped at 5 ms: after a dropout one frame does
      // not carry the weight of the whole gap)
      const double gap = frame_stamp_ - prev_frame_stamp_, df = std::min(gap, 0.005);
      innovation_ += df / (opt_.innovation_filter + df) * ((p_now - p_) - innovation_);
      // the velocity innovation: the base velocity between this frame and the last one, against
      // the odometry's now (the one the legs gave, or the mocap's own without a foot at rest),
      // both low-passed over velocity_innovation_filter. Not time-aligned: the frame was captured
      // `delay` (5 ms) before; comparing the odometry over the frame's own interval instead flags
      // a frozen encoder later, and the encoder-fault campaign lost 10 runs to it and gained 1
      // (docs/experiments.md).
      const Eigen::Vector3d vm = (p_frame - base_frame_) / gap;
      const double a = df / (opt_.velocity_innovation_filter + df);
      if (have_mocap_velocity_) {
        mocap_velocity_ += a * (vm - mocap_velocity_);
        odometry_velocity_ += a * (v_world_ - odometry_velocity_);
      } else {
        mocap_velocity_ = vm;
        odometry_velocity_ = v_world_;
        have_mocap_velocity_ = true;
      }
      velocity_innovation_ = odometry_velocity_ - mocap_velocity_;
    }
    p_ = have_position_ ? Eigen::Vector3d(p_ + opt_.position_gain * (p_now - p_)) : p_now;
    base_frame_ = p_frame;
    have_position_ = true;
  }
  if (!p_.allFinite()) p_ = x_frame_ - R_frame_ * centre_;
  if (!v_world_.allFinite()) v_world_.setZero();
  if (!innovation_.allFinite()) innovation_.setZero();
  if (!velocity_innovation_.allFinite() || !mocap_velocity_.allFinite() || !odometry_velocity_.allFinite()) {
    velocity_innovation_.setZero();
    have_mocap_velocity_ = false;
  }
  q_.head<3>() = p_;
  v_.head<3>() = R_now_.transpose() * v_world_;
}

}  // namespace wbosc
