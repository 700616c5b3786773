#include "wbosc/sim/simulation.hpp"

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <boost/random/normal_distribution.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <stdexcept>

namespace wbosc::sim {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

int idOf(const mjModel* m, mjtObj type, const std::string& name, const char* what) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0) fail(std::string("world model has no ") + what + " named '" + name + "'");
  return id;
}

// Boost's normal distribution is the ziggurat method: 2.4x cheaper here than libstdc++'s polar
// method (8.7 against 20.9 ns a draw) and keeps no state between draws (unlike the polar
// method's cached second value), so a fresh object per draw costs nothing. The world draws about
// 90 000 normals per simulated second (encoders, spring torques, IMU, LEDs).

void requireRate(double rate, const char* what) {
  if (!(rate > 0.0) || !std::isfinite(rate)) fail(std::string(what) + " must be a positive rate (Hz)");
}

void requireNonNegative(double x, const char* what) {
  if (!(x >= 0.0) || !std::isfinite(x)) fail(std::string(what) + " must be a finite value >= 0");
}

// MuJoCo's warning callback is process-global; the Simulation stepping on this thread receives
// it (several Simulations may step at once on other threads). Without one, the warning goes to
// the callback installed before ours, else to stderr (never to MUJOCO_LOG.TXT in the user's
// working directory).
thread_local Simulation* t_stepping = nullptr;
std::atomic<void (*)(const char*)> g_previous_warning{nullptr};

void onMujocoWarning(const char* msg) {
  if (t_stepping) {
    t_stepping->recordWarning(msg);
  } else if (auto prev = g_previous_warning.load()) {
    prev(msg);
  } else {
    std::fprintf(stderr, "MuJoCo warning: %s\n", msg);
  }
}

void installWarningHandler() {
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  if (mju_user_warning != &onMujocoWarning) {
    g_previous_warning.store(mju_user_warning);
    mju_user_warning = &onMujocoWarning;
  }
}

// Routes this thread's MuJoCo warnings to `sim` while in scope.
class SteppingScope {
 public:
  explicit SteppingScope(Simulation* sim) : previous_(t_stepping) {
    installWarningHandler();
    t_stepping = sim;
  }
  ~SteppingScope() { t_stepping = previous_; }
  SteppingScope(const SteppingScope&) = delete;
  SteppingScope& operator=(const SteppingScope&) = delete;

 private:
  Simulation* previous_;
};

bool window(bool on, double start, double duration, double t) {
  return on && t >= start - 1e-12 && (duration <= 0.0 || t < start + duration - 1e-12);
}

// MuJoCo's own bound for a bad state value (mjMAXVAL in engine_core_util)
constexpr double kHuge = 1e10;
bool bad(double x) { return !(std::abs(x) < kHuge); }

}  // namespace

Simulation::Simulation(const std::string& world_xml, SimConfig config) : cfg_(std::move(config)) {
  // ---- validate the configuration before anything runs
  nj_ = static_cast<int>(cfg_.joints.size());
  if (nj_ == 0 || nj_ > kMaxJoints) fail("world: between 1 and 16 joints are supported");
  if (static_cast<int>(cfg_.leds.size()) > kMaxLeds) fail("world: at most 12 motion-capture LEDs are supported");
  if (static_cast<int>(cfg_.feet.size()) > kMaxContacts) fail("world: at most 4 feet are supported");
  const std::size_t nju = static_cast<std::size_t>(nj_);
  if (!cfg_.direct_drives.empty() && !cfg_.seas.empty())
    fail("world: give the actuators either as SEA parameters (seas) or as direct drives (direct_drives), not both");
  const bool direct = !cfg_.direct_drives.empty();
  if (direct) {
    if (cfg_.direct_drives.size() != nju)
      fail("world: direct-drive parameters (direct_drives) must be given for every joint: " + std::to_string(nj_) +
           " joints, " + std::to_string(cfg_.direct_drives.size()) + " drives");
    for (std::size_t j = 0; j < nju; ++j) {
      const DirectDriveParameters& p = cfg_.direct_drives[j];
      if (!(p.torque_limit > 0.0) || !std::isfinite(p.torque_limit))
        fail("direct_drives: torque_limit of joint '" + cfg_.joints[j] + "' must be positive and finite (N m), got " +
             std::to_string(p.torque_limit));
      if (!(p.time_constant >= 0.0) || !std::isfinite(p.time_constant))
        fail("direct_drives: time_constant of joint '" + cfg_.joints[j] + "' must be a finite value >= 0 (s), got " +
             std::to_string(p.time_constant));
    }
    // the DSPs' gains are not used; accepted when absent or one per joint
    if ((!cfg_.stance_gains.empty() && cfg_.stance_gains.size() != nju) ||
        (!cfg_.swing_gains.empty() && cfg_.swing_gains.size() != nju))
      fail("world: torque controller gains must be given for every joint or not at all (direct drives do not use them)");
  } else {
    if (cfg_.stance_gains.size() != nju || cfg_.swing_gains.size() != nju)
      fail("world: torque controller gains must be given for every joint");
    if (cfg_.seas.size() != nju) fail("world: SEA parameters must be given for every joint");
  }
  for (const SeaParameters& p : cfg_.seas) {
    if (!(p.stiffness > 0.0) || !(p.rotor_inertia > 0.0) || !(p.torque_limit > 0.0) || !std::isfinite(p.stiffness) ||
        !std::isfinite(p.rotor_inertia) || !std::isfinite(p.torque_limit))
      fail("sea: spring_stiffness, rotor_inertia and motor_torque_limit must be positive and finite for every joint");
    if (!(p.rotor_damping >= 0.0) || !(p.rotor_friction >= 0.0) || !(p.spring_damping >= 0.0) ||
        !std::isfinite(p.rotor_damping + p.rotor_friction + p.spring_damping))
      fail("sea: rotor_damping, rotor_friction and spring_damping must be finite values >= 0 for every joint");
  }
  requireRate(1.0 / cfg_.servo_period, "latency.servo_period");
  requireNonNegative(cfg_.link_delay, "latency.link_delay");
  requireRate(cfg_.torque_rate, "torque_control.rate");
  requireRate(cfg_.log_rate, "log.rate");
  const SensorConfig& s = cfg_.sensors;
  for (auto [v, n] : {std::pair{s.joint_rate, "sensors.joint_encoder.rate"}, {s.motor_rate, "sensors.motor_encoder.rate"},
                      {s.imu_rate, "sensors.imu.rate"},
                      {s.mocap_rate, "sensors.mocap.rate"}, {s.contact_rate, "sensors.contact.rate"}})
    requireRate(v, n);
  for (auto [v, n] : {std::pair{s.joint_noise, "sensors.joint_encoder.noise"},
                      {s.joint_velocity_noise, "sensors.joint_encoder.velocity_noise"},
                      {s.motor_noise, "sensors.motor_encoder.noise"}, {s.torque_noise, "sensors.spring_torque.noise"},
                      {s.gyro_noise, "sensors.imu.gyro_noise"}, {s.gyro_bias, "sensors.imu.gyro_bias"},
                      {s.gyro_drift, "sensors.imu.gyro_drift"}, {s.accel_noise, "sensors.imu.accel_noise"},
                      {s.imu_delay, "sensors.imu.delay"}, {s.mocap_delay, "sensors.mocap.delay"},
                      {s.mocap_noise, "sensors.mocap.noise"}, {s.dropout_rate, "sensors.mocap.dropout_rate"},
                      {s.dropout_duration, "sensors.mocap.dropout_duration"},
                      {s.contact_threshold, "sensors.contact.threshold"}, {s.contact_debounce, "sensors.contact.debounce"},
                      {cfg_.support_time, "support_time"}, {cfg_.support_stiffness, "support_stiffness"},
                      {cfg_.support_damping, "support_damping"}, {cfg_.support_rot_stiffness, "support_rot_stiffness"},
                      {cfg_.support_rot_damping, "support_rot_damping"}})
    requireNonNegative(v, n);
  if (!std::isfinite(cfg_.fall_height)) fail("fall_height must be a finite height (m)");
  if (!(s.occlusion_probability >= 0.0 && s.occlusion_probability <= 1.0))
    fail("sensors.mocap.occlusion_probability must be in [0, 1]");
  for (const auto& p : cfg_.pushes)
    if (!(p.duration > 0.0) || !(p.start >= 0.0) || !p.force.allFinite()) fail("pushes: each push needs start >= 0, duration > 0 and a finite force");
  const FaultConfig& fc = cfg_.faults;
  for (auto [on, start, duration, n] : {std::tuple{fc.mocap_outage, fc.mocap_outage_start, fc.mocap_outage_duration, "faults.mocap_outage"},
                                        {fc.gyro, fc.gyro_start, fc.gyro_duration, "faults.gyro"},
                                        {fc.contact, fc.contact_start, fc.contact_duration, "faults.contact"},
                                        {fc.encoder, fc.encoder_start, fc.encoder_duration, "faults.encoder"},
                                        {fc.torque_limit, fc.torque_limit_start, fc.torque_limit_duration, "faults.torque_limit"}})
    if (on && (!(start >= 0.0) || !std::isfinite(start) || !std::isfinite(duration)))
      fail(std::string(n) + ": start must be a finite time >= 0 and duration finite");
  if (fc.gyro && (!std::isfinite(fc.gyro_value) || fc.gyro_axis < 0 || fc.gyro_axis > 2))
    fail("faults.gyro: value must be finite and axis 0, 1 or 2");
  if (fc.contact && (fc.contact_foot < 0 || fc.contact_foot >= static_cast<int>(cfg_.feet.size())))
    fail("faults.contact: no such foot");
  if (fc.encoder && (fc.encoder_joint < 0 || fc.encoder_joint >= nj_)) fail("faults.encoder: no such joint");
  if (fc.torque_limit && (fc.torque_limit_joint < 0 || fc.torque_limit_joint >= nj_ ||
                          !(fc.torque_limit_scale >= 0.0 && fc.torque_limit_scale <= 1.0)))
    fail("faults.torque_limit: no such joint, or scale outside [0, 1]");
  // the longest delay must fit the fixed-capacity queues
  const double longest = std::max({cfg_.link_delay + s.mocap_delay, cfg_.link_delay + s.imu_delay});
  if (longest * std::max({s.joint_rate, s.imu_rate, s.mocap_rate, s.contact_rate}) > 60.0)
    fail("latency: the delays are too long for the message queues (at most 60 messages in flight)");

  // ---- MuJoCo model from the XML text
  mjVFS vfs;
  mj_defaultVFS(&vfs);
  if (mj_addBufferVFS(&vfs, "world.xml", world_xml.data(), static_cast<int>(world_xml.size())) != 0) {
    mj_deleteVFS(&vfs);
    fail("world: cannot buffer the model text");
  }
  char err[1000] = "";
  m_ = mj_loadXML("world.xml", &vfs, err, sizeof(err));
  mj_deleteVFS(&vfs);
  if (!m_) fail(std::string("world model is malformed: ") + err);
  // a diverged state stops the run here (diverged()); MuJoCo's automatic reset to the reference
  // pose would hide it and continue from a state the log cannot explain
  m_->opt.disableflags |= mjDSBL_AUTORESET;
  d_ = mj_makeData(m_);
  const double dt = m_->opt.timestep;
  if (cfg_.servo_period < dt * 0.999) fail("latency.servo_period must be at least the physics timestep");

  torso_ = idOf(m_, mjOBJ_BODY, cfg_.torso, "body");
  for (const auto& j : cfg_.joints) {
    const int jid = idOf(m_, mjOBJ_JOINT, j, "joint");
    if (m_->jnt_type[jid] != mjJNT_HINGE) fail("world joint '" + j + "' must be a hinge");
    qadr_.push_back(m_->jnt_qposadr[jid]);
    dadr_.push_back(m_->jnt_dofadr[jid]);
  }
  for (const SeaParameters& p : cfg_.seas) sea_.emplace_back(p);
  for (const DirectDriveParameters& p : cfg_.direct_drives) dd_.emplace_back(p);
  for (const auto& l : cfg_.leds) led_site_.push_back(idOf(m_, mjOBJ_SITE, l, "site"));
  for (const auto& f : cfg_.feet) {
    foot_site_.push_back(idOf(m_, mjOBJ_SITE, f, "site"));
    touch_adr_.push_back(m_->sensor_adr[idOf(m_, mjOBJ_SENSOR, "touch_" + f, "sensor")]);
  }
  for (const auto& g : cfg_.foot_geoms) foot_geom_.push_back(idOf(m_, mjOBJ_GEOM, g, "geom"));
  imu_gyro_adr_ = m_->sensor_adr[idOf(m_, mjOBJ_SENSOR, "imu_gyro", "sensor")];
  imu_accel_adr_ = m_->sensor_adr[idOf(m_, mjOBJ_SENSOR, "imu_accel", "sensor")];

  if (dd_.empty()) {
    dsp_.resize(static_cast<std::size_t>(nj_));
    for (int j = 0; j < nj_; ++j) dsp_[static_cast<std::size_t>(j)].setGains(cfg_.stance_gains[static_cast<std::size_t>(j)], cfg_.swing_gains[static_cast<std::size_t>(j)]);
  }
  rng_.seed(cfg_.seed);
  // the IMU's bias: the configured magnitude in a random direction (per seed)
  Eigen::Vector3d dir(gauss(1.0), gauss(1.0), gauss(1.0));
  gyro_bias_ = cfg_.sensors.gyro_bias * dir.normalized();

  readings_.joint_position = readings_.joint_velocity = readings_.motor_position = readings_.motor_velocity =
      readings_.spring_torque = JointVector::Zero(nj_);
  readings_.num_leds = static_cast<int>(cfg_.leds.size());
  readings_.num_contacts = static_cast<int>(cfg_.feet.size());
  command_.torque = JointVector::Zero(nj_);
  dsp_command_.torque = JointVector::Zero(nj_);
  dsp_command_.swing = {};
  dsp_tau_sensor_ = dsp_motor_vel_ = dsp_link_vel_ = motor_cmd_ = JointVector::Zero(nj_);
  truth_q_ = Eigen::VectorXd::Zero(7 + nj_);
  truth_v_ = Eigen::VectorXd::Zero(6 + nj_);

  addChannel(kTime, "time", 1);
  addChannel(kBasePosition, "base_position", 3);
  addChannel(kBaseQuaternion, "base_quaternion_wxyz", 4);
  addChannel(kBaseVelocity, "base_velocity_world", 3);
  addChannel(kBaseAngularVelocity, "base_angular_velocity_world", 3);
  addChannel(kComPosition, "com_position", 3);
  addChannel(kComVelocity, "com_velocity", 3);
  addChannel(kFootPosition, "foot_position", 3 * static_cast<int>(cfg_.feet.size()));
  addChannel(kFootForce, "foot_force", 3 * static_cast<int>(cfg_.foot_geoms.size()));
  addChannel(kJointPosition, "joint_position", nj_);
  addChannel(kMotorPosition, "motor_position", nj_);
  addChannel(kSpringTorque, "spring_torque", nj_);
  addChannel(kTorqueCommand, "torque_command", nj_);
  addChannel(kTorqueReferenceAtJoint, "torque_reference_at_joint", nj_);
  addChannel(kMotorTorque, "motor_torque", nj_);
  addChannel(kPushForce, "push_force", 3);
  addChannel(kGyroMeasured, "gyro_measured", 3);
  addChannel(kGyroTrue, "gyro_true", 3);
  addChannel(kMocapVisibleLeds, "mocap_visible_leds", 1);
  addChannel(kContactSwitch, "contact_switch", static_cast<int>(cfg_.feet.size()));
  addChannel(kQpos, "qpos", m_->nq);  // the full MuJoCo state, for video rendered from the log
  addChannel(kFaultsActive, "faults_active", 1);  // bit k: world fault k (wbosc::Fault) applied at this row
}

Simulation::~Simulation() {
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

void Simulation::addChannel(LogChannel channel, const std::string& name, int width) {
  // the channels are added in their enum's order (a moved line would misfile every row after it)
  if (static_cast<std::size_t>(channel) != log_.size())
    throw std::logic_error("Simulation: log channel '" + name + "' added out of order");
  log_.push_back({name, width, {}});
}

void Simulation::recordWarning(const char* text) {
  ++message_count_;
  if (messages_.size() < 32) messages_.emplace_back(text ? text : "");
}

std::vector<int> Simulation::warningCounts() const {
  std::vector<int> out(mjNWARNING);
  for (int i = 0; i < mjNWARNING; ++i) out[static_cast<std::size_t>(i)] = d_->warning[i].number;
  return out;
}

std::string Simulation::warningName(int type) {
  static const char* names[] = {"inertia", "contactfull", "cnstrfull", "badqpos", "badqvel", "badqacc", "badctrl"};
  static_assert(mjWARN_INERTIA == 0 && mjWARN_CONTACTFULL == 1 && mjWARN_CNSTRFULL == 2 && mjWARN_BADQPOS == 3 &&
                mjWARN_BADQVEL == 4 && mjWARN_BADQACC == 5 && mjWARN_BADCTRL == 6 && mjNWARNING == 7);
  return type >= 0 && type < mjNWARNING ? names[type] : "unknown";
}

std::string Simulation::warningText(int type) const {
  if (type < 0 || type >= mjNWARNING || d_->warning[type].number == 0) return "";
  return mju_warningText(type, static_cast<size_t>(d_->warning[type].lastinfo));
}

void Simulation::checkDivergence(double t_step) {
  const char* reason = nullptr;
  for (int w : {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC})
    if (d_->warning[w].number > 0) { reason = w == mjWARN_BADQPOS ? "mujoco_badqpos" : w == mjWARN_BADQVEL ? "mujoco_badqvel" : "mujoco_badqacc"; break; }
  if (!reason) {
    for (int i = 0; i < m_->nq && !reason; ++i) if (bad(d_->qpos[i])) reason = "state_qpos";
    for (int i = 0; i < m_->nv && !reason; ++i) if (bad(d_->qvel[i]) || bad(d_->qacc[i])) reason = "state_qvel";
    for (std::size_t j = 0; j < sea_.size() && !reason; ++j)
      if (bad(sea_[j].angle()) || bad(sea_[j].velocity())) reason = "state_rotor";
  }
  if (!reason) return;
  diverged_ = true;
  diverged_time_ = t_step;
  divergence_reason_ = reason;
}

unsigned Simulation::activeFaults(double t) {
  const FaultConfig& f = cfg_.faults;
  unsigned on = 0;
  auto set = [&](Fault k, bool active, int index) {
    if (!active) return;
    const unsigned bit = 1u << static_cast<int>(k);
    on |= bit;
    if (!(faults_seen_ & bit)) {
      faults_seen_ |= bit;
      injected_.add(k, index, t);
    }
  };
  set(Fault::kMocapOutage, window(f.mocap_outage, f.mocap_outage_start, f.mocap_outage_duration, t), -1);
  set(f.gyro_saturate ? Fault::kGyroSaturation : Fault::kGyroSpike, window(f.gyro, f.gyro_start, f.gyro_duration, t), f.gyro_axis);
  set(f.contact_closed ? Fault::kContactStuckClosed : Fault::kContactStuckOpen,
      window(f.contact, f.contact_start, f.contact_duration, t), f.contact_foot);
  set(Fault::kEncoderFrozen, window(f.encoder, f.encoder_start, f.encoder_duration, t), f.encoder_joint);
  set(Fault::kTorqueLimit, window(f.torque_limit, f.torque_limit_start, f.torque_limit_duration, t), f.torque_limit_joint);
  return on;
}

double Simulation::time() const { return d_->time; }
double Simulation::gauss(double std) { return std * boost::random::normal_distribution<double>(0.0, 1.0)(rng_); }
Eigen::VectorXd Simulation::qpos() const { return Eigen::Map<const Eigen::VectorXd>(d_->qpos, m_->nq); }
Eigen::VectorXd Simulation::qvel() const { return Eigen::Map<const Eigen::VectorXd>(d_->qvel, m_->nv); }
Eigen::VectorXd Simulation::rotorAngles() const {
  Eigen::VectorXd out(nj_);
  for (int j = 0; j < nj_; ++j) out[j] = dd_.empty() ? sea_[static_cast<std::size_t>(j)].angle() : d_->qpos[qadr_[static_cast<std::size_t>(j)]];
  return out;
}

void Simulation::setState(const Eigen::VectorXd& qpos, const Eigen::VectorXd& qvel) {
  if (qpos.size() != m_->nq || qvel.size() != m_->nv)
    fail("setState: qpos needs " + std::to_string(m_->nq) + " and qvel " + std::to_string(m_->nv) + " entries");
  if (!qpos.allFinite() || !qvel.allFinite()) fail("setState: non-finite state");
  const SteppingScope scope(this);
  mj_resetData(m_, d_);  // also clears MuJoCo's warning counters
  diverged_ = false;
  diverged_time_ = std::nan("");
  divergence_reason_.clear();
  for (int i = 0; i < m_->nq; ++i) d_->qpos[i] = qpos[i];
  for (int i = 0; i < m_->nv; ++i) d_->qvel[i] = qvel[i];
  for (std::size_t j = 0; j < sea_.size(); ++j) sea_[j].setState(d_->qpos[qadr_[j]], d_->qvel[dadr_[j]]);  // unloaded springs
  mj_forward(m_, d_);
  support_p_ = Eigen::Map<const Eigen::Vector3d>(d_->xpos + 3 * torso_);
  support_R_ = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d_->xmat + 9 * torso_);
  next_joint_ = next_imu_ = next_mocap_ = next_contact_ = next_servo_ = next_log_ = next_dsp_ = d_->time;
  sampleSensors(d_->time);
}

void Simulation::sampleSensors(double t) {
  const SensorConfig& s = cfg_.sensors;
  const FaultConfig& fc = cfg_.faults;
  const unsigned was_active = faults_active_;
  faults_active_ = activeFaults(t);
  auto active = [&](Fault k) { return (faults_active_ >> static_cast<int>(k)) & 1u; };
  // joint-level sensors (the DSPs use their own joint's values at once; the central PC later)
  const bool direct = !dd_.empty();
  for (int j = 0; j < nj_; ++j) {
    // the torque sensor measures the spring's deflection; an ideal torque source's measures the
    // torque it applies (its rotor follows the link: no deflection to measure), as does a direct
    // drive's (its current, times the torque constant)
    const double applied = cfg_.ideal_torque || direct ? motor_cmd_[j]
                                                       : sea_[j].parameters().stiffness * sea_[j].deflection(d_->qpos[qadr_[j]]);
    dsp_tau_sensor_[j] = applied + s.torque_bias + gauss(s.torque_noise);
    if (direct) continue;  // no DSP to feed
    dsp_motor_vel_[j] = sea_[j].velocity();
    // the link encoder's differentiated velocity, for a DSP that damps the deflection rate (drawn
    // only then: the noise stream of motor-velocity damping stays as it was); a frozen encoder's is 0
    if (!cfg_.ideal_torque && (cfg_.stance_gains[j].deflection_damping != 0.0 || cfg_.swing_gains[j].deflection_damping != 0.0)) {
      const bool frozen = active(Fault::kEncoderFrozen) && j == fc.encoder_joint;
      dsp_link_vel_[j] = frozen ? 0.0 : d_->qvel[dadr_[j]] + gauss(s.joint_velocity_noise);
    }
  }
  if (t >= next_joint_ - 1e-12) {
    next_joint_ += 1.0 / s.joint_rate;
    JointMsg msg;
    msg.stamp = t;
    msg.q.resize(nj_);
    msg.dq.resize(nj_);
    msg.qm.resize(nj_);
    msg.dqm.resize(nj_);
    msg.tau = dsp_tau_sensor_;
    for (int j = 0; j < nj_; ++j) {
      msg.q[j] = d_->qpos[qadr_[j]] + gauss(s.joint_noise);
      msg.dq[j] = d_->qvel[dadr_[j]] + gauss(s.joint_velocity_noise);
      // a direct drive's motor encoder reads the link through the rigid transmission
      msg.qm[j] = (direct ? d_->qpos[qadr_[j]] : sea_[j].angle()) + gauss(s.motor_noise);
      msg.dqm[j] = direct ? d_->qvel[dadr_[j]] : sea_[j].velocity();
    }
    if (active(Fault::kEncoderFrozen)) {
      // a frozen link encoder repeats one reading (its DSP differentiates it to zero)
      const int j = fc.encoder_joint;
      if (!((was_active >> static_cast<int>(Fault::kEncoderFrozen)) & 1u) || !encoder_held_) {
        frozen_q_ = msg.q[j];
        encoder_held_ = true;
      }
      msg.q[j] = frozen_q_;
      msg.dq[j] = 0.0;
    } else {
      encoder_held_ = false;
    }
    joint_q_.push(t + cfg_.link_delay, msg);
  }
  if (t >= next_imu_ - 1e-12) {
    const double dti = 1.0 / s.imu_rate;
    next_imu_ += dti;
    for (int k = 0; k < 3; ++k) gyro_bias_[k] += gauss(s.gyro_drift * std::sqrt(dti));
    ImuMsg msg;
    msg.stamp = t;
    for (int k = 0; k < 3; ++k) {
      msg.gyro[k] = d_->sensordata[imu_gyro_adr_ + k] + gyro_bias_[k] + gauss(s.gyro_noise);
      msg.accel[k] = d_->sensordata[imu_accel_adr_ + k] + gauss(s.accel_noise);
    }
    if (active(Fault::kGyroSpike)) msg.gyro[fc.gyro_axis] += fc.gyro_value;
    if (active(Fault::kGyroSaturation)) msg.gyro[fc.gyro_axis] = fc.gyro_value;
    imu_q_.push(t + s.imu_delay + cfg_.link_delay, msg);
  }
  if (t >= next_mocap_ - 1e-12 && !led_site_.empty()) {
    next_mocap_ += 1.0 / s.mocap_rate;
    if (s.dropout_rate > 0 && uniform_(rng_) < s.dropout_rate / s.mocap_rate) dropout_until_ = t + s.dropout_duration;
    if (t >= dropout_until_) {
      MocapMsg msg;
      msg.stamp = t;
      msg.n = static_cast<int>(led_site_.size());
      for (int i = 0; i < msg.n; ++i) {
        msg.visible[i] = uniform_(rng_) >= s.occlusion_probability;
        for (int k = 0; k < 3; ++k) msg.led[i][k] = d_->site_xpos[3 * led_site_[i] + k] + gauss(s.mocap_noise);
        if (active(Fault::kMocapOutage)) msg.visible[i] = false;  // the outage: no LED seen
        if (!msg.visible[i]) msg.led[i].setConstant(std::nan(""));  // an occluded LED is absent
      }
      mocap_q_.push(t + s.mocap_delay, msg);  // PhaseSpace reaches the PC over UDP, not EtherCAT
    }
  }
  if (t >= next_contact_ - 1e-12 && !foot_site_.empty()) {
    next_contact_ += 1.0 / s.contact_rate;
    ContactMsg msg;
    for (std::size_t c = 0; c < foot_site_.size(); ++c) {
      const bool raw = d_->sensordata[touch_adr_[c]] > s.contact_threshold;
      if (raw == contact_state_[c]) {
        contact_pending_since_[c] = -1.0;
      } else if (contact_pending_since_[c] < 0.0) {
        contact_pending_since_[c] = t;
      }
      if (contact_pending_since_[c] >= 0.0 && t - contact_pending_since_[c] >= s.contact_debounce - 1e-12) {
        contact_state_[c] = raw;
        contact_pending_since_[c] = -1.0;
      }
      msg.contact[c] = contact_state_[c];
    }
    if (active(Fault::kContactStuckOpen)) msg.contact[static_cast<std::size_t>(fc.contact_foot)] = false;
    if (active(Fault::kContactStuckClosed)) msg.contact[static_cast<std::size_t>(fc.contact_foot)] = true;
    contact_q_.push(t + cfg_.link_delay, msg);
  }
}

void Simulation::deliver(double t) {
  JointMsg jm;
  if (joint_q_.pop(t, jm)) {
    readings_.joint_stamp = jm.stamp;
    readings_.joint_position = jm.q;
    readings_.joint_velocity = jm.dq;
    readings_.motor_position = jm.qm;
    readings_.motor_velocity = jm.dqm;
    readings_.spring_torque = jm.tau;
  }
  ImuMsg im;
  if (imu_q_.pop(t, im)) {
    readings_.imu_stamp = im.stamp;
    readings_.gyro = im.gyro;
    readings_.accel = im.accel;
  }
  MocapMsg mm;
  if (mocap_q_.pop(t, mm)) {
    readings_.mocap_stamp = mm.stamp;
    readings_.mocap_fresh = true;
    for (int i = 0; i < mm.n; ++i) {
      readings_.led[i] = mm.led[i];
      readings_.led_visible[i] = mm.visible[i];
    }
  }
  ContactMsg cm;
  if (contact_q_.pop(t, cm)) readings_.contact = cm.contact;
  CommandMsg cmd;
  if (command_q_.pop(t, cmd)) dsp_command_ = cmd;
}

void Simulation::stepOnce() {
  using clock = std::chrono::steady_clock;
  const double t = d_->time;
  deliver(t);
  if (robot_ && t >= next_servo_ - 1e-12) {
    next_servo_ += cfg_.servo_period;
    if (cfg_.truth_to_robot) {
      const Eigen::Map<const Eigen::Vector3d> p(d_->xpos + 3 * torso_);
      const double* wq = d_->xquat + 4 * torso_;
      double vel[6];
      // mjOBJ_XBODY: at the body frame's origin (mjOBJ_BODY would give its centre of mass's velocity)
      mj_objectVelocity(m_, d_, mjOBJ_XBODY, torso_, vel, 1);  // local frame: [ω; v]
      truth_q_.head<3>() = p;
      truth_q_.segment<4>(3) << wq[1], wq[2], wq[3], wq[0];
      truth_v_.head<3>() << vel[3], vel[4], vel[5];
      truth_v_.segment<3>(3) << vel[0], vel[1], vel[2];
      for (int j = 0; j < nj_; ++j) {
        truth_q_[7 + j] = d_->qpos[qadr_[j]];
        truth_v_[6 + j] = d_->qvel[dadr_[j]];
      }
      robot_->provideTruth(truth_q_, truth_v_);
    }
    const auto t0 = clock::now();
    robot_->tick(t, readings_, command_);
    timing_.robot += std::chrono::duration<double>(clock::now() - t0).count();
    readings_.mocap_fresh = false;
    CommandMsg msg;
    msg.torque = command_.torque;
    msg.swing = command_.swing_leg;
    if (!msg.torque.allFinite()) msg.torque.setZero();  // the wire never carries NaN
    command_q_.push(t + cfg_.link_delay, msg);
  }
  // joint torque controllers, at their own rate (3 kHz: every physics step by default); between
  // DSP periods the motor command is held
  const bool dsp_tick = t >= next_dsp_ - 1e-12;
  if (dsp_tick) next_dsp_ += 1.0 / cfg_.torque_rate;
  const double dt = 1.0 / cfg_.torque_rate;
  if (!dd_.empty()) {
    // direct drives: the current loop every physics step, towards the reference delivered last
    const double step = m_->opt.timestep;
    const bool limited = (faults_active_ >> static_cast<int>(Fault::kTorqueLimit)) & 1u;
    for (int j = 0; j < nj_; ++j) {
      const double ref = dsp_command_.torque.size() == nj_ ? dsp_command_.torque[j] : 0.0;
      DirectDriveActuator& a = dd_[static_cast<std::size_t>(j)];
      const bool fault = limited && j == cfg_.faults.torque_limit_joint;
      if (cfg_.ideal_torque) {
        motor_cmd_[j] = ref;
        if (fault) {
          const double lim = cfg_.faults.torque_limit_scale * a.parameters().torque_limit;
          motor_cmd_[j] = std::clamp(motor_cmd_[j], -lim, lim);
        }
        a.setTorque(motor_cmd_[j]);
      } else {
        const double lim = (fault ? cfg_.faults.torque_limit_scale : 1.0) * a.parameters().torque_limit;
        motor_cmd_[j] = a.step(ref, lim, a.lagWeight(step));
      }
    }
  }
  for (int j = 0; j < nj_ && dsp_tick && dd_.empty(); ++j) {
    const double ref = dsp_command_.torque.size() == nj_ ? dsp_command_.torque[j] : 0.0;
    double tau_m;
    if (cfg_.ideal_torque) {
      // ideal torque source: the spring passes the reference exactly (rotor follows the link)
      tau_m = ref;
    } else {
      tau_m = dsp_[j].update(ref, dsp_tau_sensor_[j], dsp_motor_vel_[j], dsp_command_.swing[j], dt, dsp_link_vel_[j]);
    }
    motor_cmd_[j] = cfg_.ideal_torque ? tau_m : sea_[j].clampTorque(tau_m);
    if (((faults_active_ >> static_cast<int>(Fault::kTorqueLimit)) & 1u) && j == cfg_.faults.torque_limit_joint) {
      const double lim = cfg_.faults.torque_limit_scale * sea_[j].parameters().torque_limit;
      motor_cmd_[j] = std::clamp(motor_cmd_[j], -lim, lim);
    }
  }
  applyExternalWrenches(t);
  if (record_torques_) torque_record_.insert(torque_record_.end(), motor_cmd_.data(), motor_cmd_.data() + nj_);
  const auto t0 = clock::now();
  stepPhysics();
  const auto t1 = clock::now();
  timing_.physics += std::chrono::duration<double>(t1 - t0).count();
  checkDivergence(t);
  if (diverged_) return;  // nothing after this step is physics: no sensor sample, no fall test
  sampleSensors(d_->time);
  const Eigen::Map<const Eigen::Vector3d> p(d_->xpos + 3 * torso_);
  if (p[2] < cfg_.fall_height || !std::isfinite(p[2])) fell_ = true;
}

void Simulation::applyExternalWrenches(double t) {
  double* xfrc = d_->xfrc_applied + 6 * torso_;
  for (int k = 0; k < 6; ++k) xfrc[k] = 0.0;
  for (const auto& p : cfg_.pushes)
    if (t >= p.start && t < p.start + p.duration)
      for (int k = 0; k < 3; ++k) xfrc[k] += p.force[k];
  if (t < cfg_.support_time) {
    const Eigen::Map<const Eigen::Vector3d> p(d_->xpos + 3 * torso_);
    const Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(d_->xmat + 9 * torso_);
    double vel[6];
    mj_objectVelocity(m_, d_, mjOBJ_XBODY, torso_, vel, 0);  // the held point is the frame origin
    const Eigen::AngleAxisd err(support_R_ * R.transpose());
    const Eigen::Vector3d f =
        cfg_.support_stiffness * (support_p_ - p) - cfg_.support_damping * Eigen::Vector3d(vel[3], vel[4], vel[5]);
    const Eigen::Vector3d tq = cfg_.support_rot_stiffness * err.angle() * err.axis() -
                               cfg_.support_rot_damping * Eigen::Vector3d(vel[0], vel[1], vel[2]);
    for (int k = 0; k < 3; ++k) { xfrc[k] += f[k]; xfrc[3 + k] += tq[k]; }
  }
}

void Simulation::stepPhysics() {
  const double dt = m_->opt.timestep;
  if (cfg_.ideal_torque || !dd_.empty()) {
    // an ideal torque source applies the reference at the joint; the rotor follows the link, so
    // the spring stays unloaded. A direct drive applies its torque at the joint (no spring)
    for (int j = 0; j < nj_; ++j) d_->qfrc_applied[dadr_[j]] = motor_cmd_[j];
    mj_step(m_, d_);
    for (std::size_t j = 0; j < sea_.size(); ++j) sea_[j].setState(d_->qpos[qadr_[j]], d_->qvel[dadr_[j]]);
    return;
  }
  // the springs at the start of the step act on both sides over it (MuJoCo's own treatment of a
  // tendon spring): +τ_s on the link, −τ_s on the rotor
  std::array<double, kMaxJoints> tau_s{};
  for (int j = 0; j < nj_; ++j) {
    tau_s[j] = sea_[j].springTorque(d_->qpos[qadr_[j]], d_->qvel[dadr_[j]]);
    d_->qfrc_applied[dadr_[j]] = tau_s[j];
  }
  mj_step(m_, d_);
  for (int j = 0; j < nj_; ++j) sea_[j].step(motor_cmd_[j], tau_s[j], dt);
}

void Simulation::logRow(double t) {
  mj_subtreeVel(m_, d_);
  auto put = [&](int ch, const double* v, int n) {
    auto& data = log_[static_cast<std::size_t>(ch)].data;
    data.insert(data.end(), v, v + n);
  };
  put(kTime, &t, 1);
  put(kBasePosition, d_->xpos + 3 * torso_, 3);
  put(kBaseQuaternion, d_->xquat + 4 * torso_, 4);
  double vel[6];
  mj_objectVelocity(m_, d_, mjOBJ_XBODY, torso_, vel, 0);  // the torso frame origin's velocity
  put(kBaseVelocity, vel + 3, 3);
  put(kBaseAngularVelocity, vel, 3);
  put(kComPosition, d_->subtree_com + 3 * torso_, 3);
  put(kComVelocity, d_->subtree_linvel + 3 * torso_, 3);
  for (int s : foot_site_) put(kFootPosition, d_->site_xpos + 3 * s, 3);
  // truth contact forces on each foot geom (world frame, on the robot)
  std::vector<double>& ff = log_[kFootForce].data;
  const std::size_t base = ff.size();
  ff.resize(base + 3 * foot_geom_.size(), 0.0);
  for (int i = 0; i < d_->ncon; ++i) {
    const mjContact& con = d_->contact[i];
    for (std::size_t g = 0; g < foot_geom_.size(); ++g) {
      const int side = con.geom[1] == foot_geom_[g] ? 1 : (con.geom[0] == foot_geom_[g] ? 0 : -1);
      if (side < 0) continue;
      double f6[6];
      mj_contactForce(m_, d_, i, f6);
      // contact frame rows: normal, tangent 1, tangent 2; the force acts on geom[1] along +normal
      Eigen::Vector3d fw = Eigen::Vector3d::Zero();
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) fw[k] += con.frame[3 * r + k] * f6[r];
      if (side == 0) fw = -fw;
      for (int k = 0; k < 3; ++k) ff[base + 3 * g + k] += fw[k];
    }
  }
  std::array<double, kMaxJoints> tmp{};
  for (int j = 0; j < nj_; ++j) tmp[j] = d_->qpos[qadr_[j]];
  put(kJointPosition, tmp.data(), nj_);
  // (direct drives: the motor is the link's angle, the "spring" torque the applied torque)
  const bool direct = !dd_.empty();
  for (int j = 0; j < nj_; ++j) tmp[j] = direct ? d_->qpos[qadr_[j]] : sea_[j].angle();
  put(kMotorPosition, tmp.data(), nj_);
  for (int j = 0; j < nj_; ++j)
    tmp[j] = cfg_.ideal_torque || direct ? motor_cmd_[j] : sea_[j].parameters().stiffness * sea_[j].deflection(d_->qpos[qadr_[j]]);
  put(kSpringTorque, tmp.data(), nj_);
  for (int j = 0; j < nj_; ++j) tmp[j] = command_.torque.size() == nj_ ? command_.torque[j] : 0.0;
  put(kTorqueCommand, tmp.data(), nj_);
  for (int j = 0; j < nj_; ++j) tmp[j] = dsp_command_.torque.size() == nj_ ? dsp_command_.torque[j] : 0.0;
  put(kTorqueReferenceAtJoint, tmp.data(), nj_);
  for (int j = 0; j < nj_; ++j) tmp[j] = motor_cmd_[j];
  put(kMotorTorque, tmp.data(), nj_);
  put(kPushForce, d_->xfrc_applied + 6 * torso_, 3);
  put(kGyroMeasured, readings_.gyro.data(), 3);
  put(kGyroTrue, d_->sensordata + imu_gyro_adr_, 3);
  int vis = 0;
  for (int i = 0; i < readings_.num_leds; ++i) vis += readings_.led_visible[i] ? 1 : 0;
  const double visd = vis;
  put(kMocapVisibleLeds, &visd, 1);
  for (std::size_t c = 0; c < foot_site_.size(); ++c) tmp[c] = readings_.contact[c] ? 1.0 : 0.0;
  put(kContactSwitch, tmp.data(), static_cast<int>(foot_site_.size()));
  put(kQpos, d_->qpos, m_->nq);
  const double active = faults_active_;
  put(kFaultsActive, &active, 1);
  if (telemetry_size_ > 0) put(kTelemetry, telemetry_, telemetry_size_);
}

double Simulation::runPhysicsReplay(const std::vector<double>& motor_torques) {
  if (motor_torques.size() % static_cast<std::size_t>(nj_) != 0)
    fail("physics replay: the record needs " + std::to_string(nj_) + " motor torques per physics step");
  for (double x : motor_torques)
    if (!std::isfinite(x)) fail("physics replay: the record holds a non-finite torque");
  using clock = std::chrono::steady_clock;
  const SteppingScope scope(this);
  const auto w0 = clock::now();
  const std::size_t steps = motor_torques.size() / static_cast<std::size_t>(nj_);
  for (std::size_t k = 0; k < steps && !diverged_; ++k) {
    for (int j = 0; j < nj_; ++j) motor_cmd_[j] = motor_torques[k * static_cast<std::size_t>(nj_) + static_cast<std::size_t>(j)];
    const double t = d_->time;
    applyExternalWrenches(t);
    stepPhysics();
    checkDivergence(t);
  }
  return std::chrono::duration<double>(clock::now() - w0).count();
}

void Simulation::run(double duration) {
  if (!(duration >= 0.0) || !std::isfinite(duration)) fail("run: duration must be a finite value >= 0");
  using clock = std::chrono::steady_clock;
  const SteppingScope scope(this);
  const auto w0 = clock::now();
  const double t_start = d_->time;
  const bool was_diverged = diverged_;
  const double t_end = d_->time + duration;
  const int rows = static_cast<int>(std::ceil(duration * cfg_.log_rate)) + 2;
  for (auto& ch : log_) ch.data.reserve(ch.data.size() + static_cast<std::size_t>(rows * ch.width));
  const double dt = m_->opt.timestep;
  if (record_torques_)
    torque_record_.reserve(torque_record_.size() + static_cast<std::size_t>((std::ceil(duration / dt) + 2) * nj_));
  while (d_->time < t_end - 0.5 * dt && !fell_ && !diverged_) {
    if (d_->time >= next_log_ - 1e-12) {
      next_log_ += 1.0 / cfg_.log_rate;
      const auto l0 = clock::now();
      logRow(d_->time);
      timing_.logging += std::chrono::duration<double>(clock::now() - l0).count();
    }
    stepOnce();
  }
  timing_.wall += std::chrono::duration<double>(clock::now() - w0).count();
  // a diverged step's time is not simulated time (its state is garbage)
  if (!was_diverged) timing_.sim_time += (diverged_ ? diverged_time_ : d_->time) - t_start;
}

}  // namespace wbosc::sim
