// Python bindings of the world side (Simulation) and of the robot software run inside it.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "wbosc/actuation/joint_torque_controller.hpp"
#include "wbosc/behavior/stand_behavior.hpp"
#include "wbosc/estimation/state_estimator.hpp"
#include "wbosc/locomotion/walking_behavior.hpp"
#include "wbosc/robot_io.hpp"
#include "wbosc/sim/simulation.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Benchmark robot software (wbosc bench, the walking.tick records): runs a WalkingBehavior and
// records, for each of its ticks, the wall time and this thread's CPU time of the tick (µs), the
// minor page faults and the involuntary context switches during it (getrusage of this thread),
// whether the stepping planned in it (1: a plan, 2: a re-plan in the landing) with that plan's
// Newton iterations, the phase the tick started in and the time. The clocks and counters are read
// outside the timed span; rows beyond `capacity` are not kept (no allocation in the loop).
class TickTimer : public wbosc::RobotSoftware {
 public:
  static constexpr int kCols = 9;
  explicit TickTimer(int capacity) { rows_.reserve(static_cast<std::size_t>(std::max(capacity, 0))); }
  void attach(wbosc::WalkingBehavior& robot) { robot_ = &robot; }
  void tick(double time, const wbosc::SensorReadings& in, wbosc::RobotCommand& out) noexcept override {
    using clock = std::chrono::steady_clock;
    const double phase = robot_->telemetry()[wbosc::walk_telemetry::kPhase];  // the phase the last tick left
    rusage u0{}, u1{};
    timespec c0{}, c1{};
    getrusage(RUSAGE_THREAD, &u0);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    const auto t0 = clock::now();
    robot_->tick(time, in, out);
    const auto t1 = clock::now();
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
    getrusage(RUSAGE_THREAD, &u1);
    if (rows_.size() == rows_.capacity()) return;
    const wbosc::StepPlanRecord& plan = robot_->strategy().lastPlan();
    const bool planned = time > 0.0 && plan.time == time;
    const bool replan = planned && phase == static_cast<double>(wbosc::WalkPhase::kLanding);
    Row r{};
    r[0] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    r[1] = 1e6 * static_cast<double>(c1.tv_sec - c0.tv_sec) + 1e-3 * static_cast<double>(c1.tv_nsec - c0.tv_nsec);
    r[2] = static_cast<double>(u1.ru_minflt - u0.ru_minflt);
    r[3] = static_cast<double>(u1.ru_nivcsw - u0.ru_nivcsw);
    r[4] = replan ? 2.0 : planned ? 1.0 : 0.0;
    r[5] = planned ? plan.iterations : 0.0;
    r[6] = phase;
    r[7] = time;
    r[8] = static_cast<double>(u1.ru_majflt - u0.ru_majflt);
    rows_.push_back(r);
  }
  void provideTruth(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept override { robot_->provideTruth(q, v); }
  const wbosc::FaultLog* faultLog() const noexcept override { return robot_ ? robot_->faultLog() : nullptr; }
  using Row = std::array<double, kCols>;
  std::vector<Row> rows_;

 private:
  wbosc::WalkingBehavior* robot_ = nullptr;
};

// A robot that commands a fixed torque and records what it receives (for sensor tests).
class RecordingRobot : public wbosc::RobotSoftware {
 public:
  explicit RecordingRobot(int joints, int capacity) : torque_(Eigen::VectorXd::Zero(joints)) { rows_.reserve(capacity); }
  void tick(double time, const wbosc::SensorReadings& in, wbosc::RobotCommand& out) noexcept override {
    out.torque = torque_;
    for (auto& s : out.swing_leg) s = swing_;
    if (rows_.size() == rows_.capacity()) return;
    Row r{};
    r[0] = time;
    r[1] = in.joint_stamp;
    r[2] = in.imu_stamp;
    r[3] = in.mocap_stamp;
    r[4] = in.mocap_fresh ? 1.0 : 0.0;
    int vis = 0, nan_hidden = 0;
    for (int i = 0; i < in.num_leds; ++i) {
      vis += in.led_visible[i];
      nan_hidden += (!in.led_visible[i] && !in.led[i].allFinite());
    }
    r[5] = vis;
    r[6] = nan_hidden;
    for (int k = 0; k < 3; ++k) r[7 + k] = in.gyro[k];
    for (int k = 0; k < 3; ++k) r[10 + k] = in.accel[k];
    for (int j = 0; j < std::min<int>(6, in.joint_position.size()); ++j) r[13 + j] = in.joint_position[j];
    for (int j = 0; j < std::min<int>(6, in.spring_torque.size()); ++j) r[19 + j] = in.spring_torque[j];
    for (int c = 0; c < std::min(2, in.num_contacts); ++c) r[25 + c] = in.contact[c];
    for (int k = 0; k < 3; ++k) r[27 + k] = in.num_leds > 0 ? in.led[0][k] : 0.0;
    rows_.push_back(r);
  }
  static constexpr int kCols = 30;
  using Row = std::array<double, kCols>;
  std::vector<Row> rows_;
  Eigen::VectorXd torque_;
  bool swing_ = false;
};
nb::list faultList(const wbosc::FaultLog& log) {
  nb::list out;
  for (int i = 0; i < log.size(); ++i) {
    nb::dict d;
    d["name"] = wbosc::faultName(log[i].fault);
    d["index"] = log[i].index;
    d["time"] = log[i].time;
    out.append(d);
  }
  return out;
}
}  // namespace

void bindSim(nb::module_& mod) {
  using wbosc::JointTorqueGains;
  nb::class_<JointTorqueGains>(mod, "JointTorqueGains")
      .def(nb::init<>())
      .def("__init__",
           [](JointTorqueGains* g, double kp, double ki, double kd, double lim, double ff, double deflection) {
             new (g) JointTorqueGains{kp, ff, ki, kd, lim, deflection};
           },
           "kp"_a, "ki"_a, "kd_motor"_a, "integral_limit"_a = 20.0, "feedforward"_a = 1.0,
           "deflection_damping"_a = 0.0)
      .def_rw("kp", &JointTorqueGains::kp)
      .def_rw("feedforward", &JointTorqueGains::feedforward)
      .def_rw("ki", &JointTorqueGains::ki)
      .def_rw("kd_motor", &JointTorqueGains::kd_motor)
      .def_rw("integral_limit", &JointTorqueGains::integral_limit)
      .def_rw("deflection_damping", &JointTorqueGains::deflection_damping);

  using wbosc::JointTorqueController;
  nb::class_<JointTorqueController>(mod, "JointTorqueController")
      .def(nb::init<>())
      .def("set_gains", &JointTorqueController::setGains, "stance"_a, "swing"_a)
      .def("update", &JointTorqueController::update, "tau_ref"_a, "tau_sensor"_a, "motor_velocity"_a, "swing"_a, "dt"_a,
           "link_velocity"_a = 0.0)
      .def("reset", &JointTorqueController::reset)
      .def_static("natural_frequency", &JointTorqueController::naturalFrequency)
      .def_static("damping_ratio", &JointTorqueController::dampingRatio);

  using wbosc::SensorReadings;
  nb::class_<SensorReadings>(mod, "SensorReadings", "What the robot software receives; no truth fields.");
  mod.def("sensor_reading_fields", [] {
    return std::vector<std::string>{"joint_stamp", "joint_position", "joint_velocity", "motor_position", "motor_velocity",
                                    "spring_torque", "imu_stamp", "gyro", "accel", "mocap_stamp", "mocap_fresh",
                                    "num_leds", "led", "led_visible", "num_contacts", "contact"};
  });

  namespace s = wbosc::sim;
  nb::class_<s::Push>(mod, "Push")
      .def("__init__", [](s::Push* p, double start, double duration, const Eigen::Vector3d& f) { new (p) s::Push{start, duration, f}; },
           "start"_a, "duration"_a, "force"_a)
      .def_rw("start", &s::Push::start)
      .def_rw("duration", &s::Push::duration)
      .def_rw("force", &s::Push::force);

  nb::class_<s::SeaParameters>(mod, "SeaParameters")
      .def("__init__",
           [](s::SeaParameters* p, double k, double J, double b, double F, double bs, double lim) {
             new (p) s::SeaParameters{k, J, b, F, bs, lim};
           },
           "stiffness"_a, "rotor_inertia"_a, "rotor_damping"_a, "rotor_friction"_a, "spring_damping"_a, "torque_limit"_a)
      .def_ro("stiffness", &s::SeaParameters::stiffness)
      .def_ro("rotor_inertia", &s::SeaParameters::rotor_inertia)
      .def_ro("rotor_damping", &s::SeaParameters::rotor_damping)
      .def_ro("rotor_friction", &s::SeaParameters::rotor_friction)
      .def_ro("spring_damping", &s::SeaParameters::spring_damping)
      .def_ro("torque_limit", &s::SeaParameters::torque_limit);
  nb::class_<s::DirectDriveParameters>(mod, "DirectDriveParameters",
                                       "A direct drive's current loop: torque limit (N m at the joint) and first-order lag (s).")
      .def("__init__",
           [](s::DirectDriveParameters* p, double lim, double tc) { new (p) s::DirectDriveParameters{lim, tc}; },
           "torque_limit"_a, "time_constant"_a = 0.0)
      .def_rw("torque_limit", &s::DirectDriveParameters::torque_limit)
      .def_rw("time_constant", &s::DirectDriveParameters::time_constant);
  nb::class_<s::SeriesElasticActuator>(mod, "SeriesElasticActuator",
                                       "One SEA's mechanics (rotor behind the spring); see series_elastic_actuator.hpp.")
      .def(nb::init<const s::SeaParameters&>(), "parameters"_a)
      .def("set_state", &s::SeriesElasticActuator::setState, "angle"_a, "velocity"_a)
      .def_prop_ro("angle", &s::SeriesElasticActuator::angle)
      .def_prop_ro("velocity", &s::SeriesElasticActuator::velocity)
      .def("spring_torque", &s::SeriesElasticActuator::springTorque, "q_link"_a, "dq_link"_a)
      .def("step", &s::SeriesElasticActuator::step, "tau_motor"_a, "tau_spring"_a, "dt"_a)
      .def("energy", &s::SeriesElasticActuator::energy, "q_link"_a);

  nb::class_<s::SensorConfig> sc(mod, "SensorConfig");
  sc.def(nb::init<>());
#define F(name) sc.def_rw(#name, &s::SensorConfig::name);
  F(joint_rate) F(joint_noise) F(joint_velocity_noise) F(motor_rate) F(motor_noise) F(torque_noise)
  F(torque_bias) F(imu_rate) F(gyro_noise) F(gyro_bias) F(gyro_drift) F(accel_noise) F(imu_delay) F(mocap_rate)
  F(mocap_delay) F(mocap_noise) F(occlusion_probability) F(dropout_rate) F(dropout_duration) F(contact_rate)
  F(contact_threshold) F(contact_debounce)
#undef F

  nb::class_<s::FaultConfig> fcfg(mod, "FaultConfig", "Faults the world injects (see simulation.hpp, docs/world.md).");
  fcfg.def(nb::init<>());
#define F(name) fcfg.def_rw(#name, &s::FaultConfig::name);
  F(mocap_outage) F(mocap_outage_start) F(mocap_outage_duration) F(gyro) F(gyro_start) F(gyro_duration) F(gyro_value)
  F(gyro_saturate) F(gyro_axis) F(contact) F(contact_start) F(contact_duration) F(contact_foot) F(contact_closed)
  F(encoder) F(encoder_start) F(encoder_duration) F(encoder_joint) F(torque_limit) F(torque_limit_start)
  F(torque_limit_duration) F(torque_limit_scale) F(torque_limit_joint)
#undef F
  mod.def("fault_names", [] {
    std::vector<std::string> out;
    for (int i = 0; i < static_cast<int>(wbosc::Fault::kCount); ++i) out.emplace_back(wbosc::faultName(static_cast<wbosc::Fault>(i)));
    return out;
  }, "Fault names by code (bit k of the faults_active channel and of the robots' fault_flags telemetry).");

  nb::class_<s::SimConfig> cfg(mod, "SimConfig");
  cfg.def(nb::init<>());
#define F(name) cfg.def_rw(#name, &s::SimConfig::name);
  F(joints) F(leds) F(feet) F(foot_geoms) F(seas) F(direct_drives) F(torso) F(servo_period) F(link_delay) F(torque_rate)
  F(stance_gains) F(swing_gains) F(sensors) F(faults) F(pushes) F(support_time) F(support_stiffness) F(support_damping)
  F(support_rot_stiffness) F(support_rot_damping) F(fall_height) F(log_rate) F(seed) F(ideal_torque) F(truth_to_robot)
#undef F

  using wbosc::StateEstimator;
  nb::class_<StateEstimator>(mod, "StateEstimator", "Appendix C mocap + IMU orientation estimator and base state.")
      .def(
          "__init__",
          [](StateEstimator* self, const wbosc::RobotModel& model, const std::vector<Eigen::Vector3d>& pattern,
             const std::vector<int>& feet, double lambda, double outlier) {
            wbosc::StateEstimatorOptions o;
            o.led_pattern = pattern;
            o.foot_frames = feet;
            o.lambda = lambda;
            o.outlier_threshold = outlier;
            new (self) StateEstimator(model, o);
          },
          "model"_a, "led_pattern"_a, "foot_frames"_a = std::vector<int>{}, "lambda_"_a = 1.0, "outlier_threshold"_a = 0.02)
      .def("add_gyro", &StateEstimator::addGyro, "stamp"_a, "omega_body"_a)
      .def(
          "add_mocap",
          [](StateEstimator& e, double stamp, const RowMatrix& leds, const std::vector<bool>& visible) {
            if (leds.cols() != 3 || static_cast<std::size_t>(leds.rows()) != visible.size())
              throw nb::value_error("add_mocap: leds must be n x 3 with n visibility flags");
            std::array<Eigen::Vector3d, wbosc::kMaxLeds> p{};
            bool vis[wbosc::kMaxLeds] = {};
            const int n = std::min<int>(static_cast<int>(leds.rows()), wbosc::kMaxLeds);
            for (int i = 0; i < n; ++i) { p[i] = leds.row(i).transpose(); vis[i] = visible[i]; }
            return e.addMocap(stamp, p.data(), vis, n);
          },
          "stamp"_a, "leds"_a, "visible"_a)
      .def_static("closest_quaternion",
                  [](const Eigen::Matrix3d& a, std::optional<Eigen::Vector4d> guess) {
                    if (!guess) return Eigen::Vector4d(StateEstimator::closestQuaternion(a).coeffs());
                    const Eigen::Quaterniond g((*guess)[3], (*guess)[0], (*guess)[1], (*guess)[2]);
                    return Eigen::Vector4d(StateEstimator::closestQuaternion(a, &g).coeffs());
                  },
                  "a"_a, "guess"_a = nb::none(),
                  "Closest-fit quaternion (x, y, z, w) of a 3x3 matrix (Bar-Itzhack); guess (x, y, z, w): power-iteration path.")
      .def_static("closest_quaternion_with_method",
                  [](const Eigen::Matrix3d& a, std::optional<Eigen::Vector4d> guess) {
                    using M = StateEstimator::QuaternionMethod;
                    M m = M::kIdentity;
                    Eigen::Quaterniond q;
                    if (guess) {
                      const Eigen::Quaterniond g((*guess)[3], (*guess)[0], (*guess)[1], (*guess)[2]);
                      q = StateEstimator::closestQuaternion(a, &g, &m);
                    } else {
                      q = StateEstimator::closestQuaternion(a, nullptr, &m);
                    }
                    const char* name = m == M::kPowerIteration ? "power_iteration" : m == M::kEigenSolver ? "eigen_solver" : "identity";
                    return std::make_pair(Eigen::Vector4d(q.coeffs()), std::string(name));
                  },
                  "a"_a, "guess"_a = nb::none(),
                  "closest_quaternion and which method answered: power_iteration (certified within "
                  "kPowerIterations), eigen_solver (the fallback) or identity (no answer).")
      .def_prop_ro("rotation", [](const StateEstimator& e) { return Eigen::Matrix3d(e.rotation()); })
      .def_prop_ro("gyro_only_rotation", [](const StateEstimator& e) { return Eigen::Matrix3d(e.gyroOnlyRotation()); })
      .def_prop_ro("mocap_only_rotation", [](const StateEstimator& e) { return Eigen::Matrix3d(e.mocapOnlyRotation()); })
      .def_prop_ro("pattern_centre", [](const StateEstimator& e) { return Eigen::Vector3d(e.patternCentreAtFrame()); })
      .def_prop_ro("initialized", &StateEstimator::initialized)
      .def_prop_rw("lambda_", &StateEstimator::lambda, &StateEstimator::setLambda);
  mod.attr("ESTIMATOR_MOCAP_USED") = wbosc::estimator_status::kMocapUsed;
  mod.attr("ESTIMATOR_UNOBSERVABLE") = wbosc::estimator_status::kUnobservable;
  mod.attr("ESTIMATOR_REJECTED_OLD") = wbosc::estimator_status::kRejectedOld;
  mod.attr("ESTIMATOR_OUTLIER_REMOVED") = wbosc::estimator_status::kOutlierRemoved;

  mod.def(
      "bench_estimator",
      [](const wbosc::RobotModel& model, const std::vector<Eigen::Vector3d>& pattern, int n) {
        wbosc::StateEstimatorOptions o;
        o.led_pattern = pattern;
        StateEstimator est(model, o);
        using clock = std::chrono::steady_clock;
        std::vector<double> tick, mocap;
        tick.reserve(n);
        mocap.reserve(n);
        std::array<Eigen::Vector3d, wbosc::kMaxLeds> leds{};
        bool vis[wbosc::kMaxLeds];
        const int nl = static_cast<int>(pattern.size());
        for (int i = 0; i < nl; ++i) { leds[i] = pattern[i] + Eigen::Vector3d(0, 0, 1); vis[i] = i != 2; }
        const Eigen::Vector3d w(0.1, -0.2, 0.05);
        for (int k = 0; k < n; ++k) {
          const double t = 1e-3 * k;
          auto t0 = clock::now();
          est.addGyro(t, w);
          auto t1 = clock::now();
          tick.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
          if (k % 2 == 0) {
            t0 = clock::now();
            est.addMocap(t - 0.005, leds.data(), vis, nl);
            t1 = clock::now();
            mocap.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
          }
        }
        nb::dict d;
        d["estimator.tick"] = tick;
        d["estimator.mocap_update"] = mocap;
        return d;
      },
      "model"_a, "led_pattern"_a, "samples"_a = 5000);

  using wbosc::FaultMonitorOptions;
  nb::class_<FaultMonitorOptions> fmo(mod, "FaultMonitorOptions", "The robot's fault checks (fault_monitor.hpp).");
  fmo.def(nb::init<>());
#define F(name) fmo.def_rw(#name, &FaultMonitorOptions::name);
  F(enabled) F(mocap_stale_time) F(mocap_timeout) F(gyro_range) F(gyro_jump) F(gyro_reject_max) F(contact_time)
  F(contact_height) F(touch_height) F(encoder_slip) F(encoder_velocity_filter) F(series_elastic) F(spring_stiffness) F(stiffness_margin) F(torque_error)
  F(torque_error_time) F(safe_damping) F(tilt_limit)
#undef F

  using wbosc::StandOptions;
  nb::class_<StandOptions> so(mod, "StandOptions");
  so.def(nb::init<>());
#define F(name) so.def_rw(#name, &StandOptions::name);
  F(urdf) F(armature) F(left_foot) F(right_foot) F(led_pattern) F(kp) F(ki) F(kd) F(com_height)
  F(internal_force) F(internal_force_gain) F(internal_force_feedback) F(internal_force_method) F(internal_force_at_release) F(torque_limit)
  F(release_time) F(dt) F(estimator_lambda) F(use_truth_state) F(ellipse_ax) F(ellipse_az) F(ellipse_period)
  F(ellipse_start) F(left_normal) F(right_normal) F(friction) F(faults) F(controller) F(qp)
#undef F

  using wbosc::StandBehavior;
  nb::class_<StandBehavior>(mod, "StandBehavior", "Robot software of the stand experiment (estimator + dual-support WBOSC).")
      .def(nb::init<StandOptions>(), "options"_a)
      .def_prop_ro("faults_detected", [](const StandBehavior& r) { return faultList(*r.faultLog()); })
      .def_prop_ro("safe_state", &StandBehavior::safeState)
      .def_prop_ro_static("telemetry_names", [](nb::handle) {
        std::vector<std::string> out;
        for (int i = 0; i < StandBehavior::kTelemetry; ++i) out.emplace_back(StandBehavior::telemetryName(i));
        return out;
      });

  nb::class_<RecordingRobot>(mod, "RecordingRobot",
                             "Test robot software: commands `torque`, records what it receives each tick.")
      .def(nb::init<int, int>(), "joints"_a, "capacity"_a = 100000)
      .def_rw("torque", &RecordingRobot::torque_)
      .def_rw("swing", &RecordingRobot::swing_)
      .def_prop_ro_static("columns", [](nb::handle) {
        return std::vector<std::string>{"time", "joint_stamp", "imu_stamp", "mocap_stamp", "mocap_fresh", "visible_leds",
                                        "hidden_leds_absent", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y",
                                        "accel_z", "q0", "q1", "q2", "q3", "q4", "q5", "tau0", "tau1", "tau2", "tau3",
                                        "tau4", "tau5", "contact0", "contact1", "led0_x", "led0_y", "led0_z"};
      })
      .def("rows", [](const RecordingRobot& r) {
        RowMatrix m(static_cast<Eigen::Index>(r.rows_.size()), RecordingRobot::kCols);
        for (std::size_t i = 0; i < r.rows_.size(); ++i)
          for (int k = 0; k < RecordingRobot::kCols; ++k) m(static_cast<Eigen::Index>(i), k) = r.rows_[i][k];
        return m;
      });

  nb::class_<TickTimer>(mod, "TickTimer", "Benchmark: times each tick of a WalkingBehavior (Simulation.set_timed_walking_robot).")
      .def(nb::init<int>(), "capacity"_a)
      .def_prop_ro_static("columns", [](nb::handle) {
        return std::vector<std::string>{"wall_us", "cpu_us", "minor_faults", "involuntary_switches", "plan",
                                        "plan_iterations", "phase", "time", "major_faults"};
      })
      .def("rows", [](const TickTimer& t) {
        RowMatrix m(static_cast<Eigen::Index>(t.rows_.size()), TickTimer::kCols);
        for (std::size_t i = 0; i < t.rows_.size(); ++i)
          for (int k = 0; k < TickTimer::kCols; ++k) m(static_cast<Eigen::Index>(i), k) = t.rows_[i][k];
        return m;
      });

  nb::class_<wbosc::TaskGains>(mod, "TaskGains")
      .def(nb::init<>())
      .def("__init__", [](wbosc::TaskGains* g, const Eigen::VectorXd& kp, const Eigen::VectorXd& ki, const Eigen::VectorXd& kd) {
        new (g) wbosc::TaskGains{kp, ki, kd};
      }, "kp"_a, "ki"_a, "kd"_a)
      .def_rw("kp", &wbosc::TaskGains::kp)
      .def_rw("ki", &wbosc::TaskGains::ki)
      .def_rw("kd", &wbosc::TaskGains::kd);
  nb::class_<wbosc::HeightMap>(mod, "HeightMap",
                              "Terrain heights on a regular grid, row-major (ny rows along y, nx columns along x).")
      .def(nb::init<>())
      .def("__init__", [](wbosc::HeightMap* m, double x0, double y0, double resolution, const RowMatrix& heights) {
        new (m) wbosc::HeightMap{};
        m->x0 = x0;
        m->y0 = y0;
        m->resolution = resolution;
        m->ny = static_cast<int>(heights.rows());
        m->nx = static_cast<int>(heights.cols());
        m->heights = Eigen::Map<const Eigen::VectorXd>(heights.data(), heights.size());
        m->validate();
      }, "x0"_a, "y0"_a, "resolution"_a, "heights"_a)
      .def_ro("x0", &wbosc::HeightMap::x0)
      .def_ro("y0", &wbosc::HeightMap::y0)
      .def_ro("resolution", &wbosc::HeightMap::resolution)
      .def_ro("nx", &wbosc::HeightMap::nx)
      .def_ro("ny", &wbosc::HeightMap::ny)
      .def_prop_ro("grid", [](const wbosc::HeightMap& m) {
        return RowMatrix(Eigen::Map<const RowMatrix>(m.heights.data(), m.ny, m.nx));
      })
      .def("height", &wbosc::HeightMap::height, "x"_a, "y"_a);
  nb::class_<wbosc::TerrainOptions> to(mod, "TerrainOptions");
  to.def(nb::init<>());
#define F(name) to.def_rw(#name, &wbosc::TerrainOptions::name);
  F(com_spacing) F(edge_height) F(edge_keepout) F(edge_search) F(drop_keepout)
#undef F
  nb::class_<wbosc::Terrain>(mod, "Terrain", "What the stepping derives from a height map (height_map.hpp).")
      .def(nb::init<wbosc::HeightMap, wbosc::TerrainOptions>(), "map"_a, "options"_a = wbosc::TerrainOptions{})
      .def("ground", &wbosc::Terrain::ground, "x"_a, "y"_a)
      .def("smooth_ground", &wbosc::Terrain::smoothGround, "x"_a, "y"_a)
      .def("smooth_ground_derivatives", [](const wbosc::Terrain& t, double x, double y) {
        double h, hx, hy, hxx, hxy, hyy;
        t.comSurface().evaluate(x, y, h, hx, hy, hxx, hxy, hyy);
        return std::array<double, 6>{h - t.comSurface().offset(), hx, hy, hxx, hxy, hyy};
      }, "x"_a, "y"_a, "(h, h_x, h_y, h_xx, h_xy, h_yy) of the smoothed ground")
      .def("max_ground", &wbosc::Terrain::maxGround, "xa"_a, "xb"_a, "ya"_a, "yb"_a)
      .def_prop_ro("com_surface", [](wbosc::Terrain& t) -> wbosc::TerrainSurface& { return t.comSurface(); },
                   nb::rv_policy::reference_internal, "the CoM surface (a HeightSurface; set its offset)")
      .def("near_edge", &wbosc::Terrain::nearEdge, "x"_a, "y"_a)
      .def("keep_off_edges", [](const wbosc::Terrain& t, double x, double y) {
        const Eigen::Vector2d p = t.keepOffEdges(x, y);
        return std::array<double, 2>{p[0], p[1]};
      }, "x"_a, "y"_a)
      .def("keep_beyond_drop", [](const wbosc::Terrain& t, double x, double y, double fx, double fy, double r) {
        const Eigen::Vector2d p = t.keepBeyondDrop(x, y, fx, fy, r);
        return std::array<double, 2>{p[0], p[1]};
      }, "x"_a, "y"_a, "from_x"_a, "from_y"_a, "foot_radius"_a);
  using wbosc::WalkingOptions;
  nb::class_<wbosc::WalkingTiming> wt(mod, "WalkingTiming");
  wt.def(nb::init<>());
#define F(name) wt.def_rw(#name, &wbosc::WalkingTiming::name);
  F(transition) F(lifting) F(landing) F(dual_support) F(max_late) F(release_time)
#undef F
  nb::class_<wbosc::ReplanOptions> rp(mod, "ReplanOptions");
  rp.def(nb::init<>());
#define F(name) rp.def_rw(#name, &wbosc::ReplanOptions::name);
  F(plan_fraction) F(replan_velocity_error) F(replan_period) F(replan_until) F(replan_consistency) F(early_landing_travel) F(plan_at_liftoff)
#undef F
  nb::class_<wbosc::FootChoiceOptions> fc(mod, "FootChoiceOptions");
  fc.def(nb::init<>());
#define F(name) fc.def_rw(#name, &wbosc::FootChoiceOptions::name);
  F(restep_margin) F(restep_consistency) F(abort_margin) F(abort_landing) F(min_pendulum_height)
#undef F
  nb::class_<wbosc::DcmOptions> dc(mod, "DcmOptions");
  dc.def(nb::init<>());
#define F(name) dc.def_rw(#name, &wbosc::DcmOptions::name);
  F(step_width) F(goal_gain) F(max_goal_step) F(offset_weight) F(step_weight) F(timing_weight) F(min_landing)
  F(max_landing) F(timing_samples) F(timing_refinements) F(retarget_step) F(retarget_time)
#undef F
  nb::class_<wbosc::SwingOptions> sw(mod, "SwingOptions");
  sw.def(nb::init<>());
#define F(name) sw.def_rw(#name, &wbosc::SwingOptions::name);
  F(lift_height) F(clearance) F(reach) F(lateral_reach) F(min_landing_duration) F(touchdown_speed) F(quintic) F(path_clearance)
#undef F
  nb::class_<wbosc::StepPlanningOptions> sp(mod, "StepPlanningOptions");
  sp.def(nb::init<>());
#define F(name) sp.def_rw(#name, &wbosc::StepPlanningOptions::name);
  F(params) F(com_height) F(pivot_at_footstep) F(goal_speed) F(goal_x_end)
#undef F
  nb::class_<wbosc::WalkingEstimatorOptions> we(mod, "WalkingEstimatorOptions");
  we.def(nb::init<>());
#define F(name) we.def_rw(#name, &wbosc::WalkingEstimatorOptions::name);
  F(led_pattern) F(lambda) F(use_truth_state) F(settle_time)
#undef F
  nb::class_<WalkingOptions> wo(mod, "WalkingOptions");
  wo.def(nb::init<>());
#define F(name) wo.def_rw(#name, &WalkingOptions::name);
  F(urdf) F(left_foot) F(right_foot) F(step_strategy) F(internal_force_method) F(armature) F(timing) F(replanning) F(foot_choice) F(dcm) F(swing) F(planner) F(estimator) F(terrain) F(terrain_options) F(dual_gains)
  F(single_gains) F(torque_limit_stance) F(dt) F(foot_radius) F(first_swing_left) F(faults) F(controller) F(qp) F(friction)
#undef F
  nb::class_<wbosc::WalkingBehavior>(mod, "WalkingBehavior", "Robot software of the stepping experiments.")
      .def(nb::init<WalkingOptions>(), "options"_a)
      .def_prop_ro("steps", &wbosc::WalkingBehavior::steps)
      .def_prop_ro("faults_detected", [](const wbosc::WalkingBehavior& r) { return faultList(*r.faultLog()); })
      .def_prop_ro("safe_state", &wbosc::WalkingBehavior::safeState)
      .def_prop_ro_static("telemetry_names", [](nb::handle) {
        std::vector<std::string> out;
        for (int i = 0; i < wbosc::WalkingBehavior::kTelemetry; ++i) out.emplace_back(wbosc::WalkingBehavior::telemetryName(i));
        return out;
      });

  nb::class_<s::Simulation>(mod, "Simulation", "The simulated world and the closed loop (see simulation.hpp).")
      .def(nb::init<const std::string&, s::SimConfig>(), "world_xml"_a, "config"_a)
      .def("set_state", &s::Simulation::setState, "qpos"_a, "qvel"_a)
      .def(
          "set_stand_robot",
          [](s::Simulation& sim, StandBehavior& robot) {
            sim.setRobot(&robot);
            sim.setTelemetrySource(robot.telemetry().data(), StandBehavior::kTelemetry);
          },
          "robot"_a, nb::keep_alive<1, 2>())
      .def(
          "set_walking_robot",
          [](s::Simulation& sim, wbosc::WalkingBehavior& robot) {
            sim.setRobot(&robot);
            sim.setTelemetrySource(robot.telemetry().data(), wbosc::WalkingBehavior::kTelemetry);
          },
          "robot"_a, nb::keep_alive<1, 2>())
      .def("set_recording_robot", [](s::Simulation& sim, RecordingRobot& robot) { sim.setRobot(&robot); }, "robot"_a,
           nb::keep_alive<1, 2>())
      .def(
          "set_timed_walking_robot",
          [](s::Simulation& sim, wbosc::WalkingBehavior& robot, TickTimer& timer) {
            timer.attach(robot);
            sim.setRobot(&timer);
            sim.setTelemetrySource(robot.telemetry().data(), wbosc::WalkingBehavior::kTelemetry);
          },
          "robot"_a, "timer"_a, nb::keep_alive<1, 2>(), nb::keep_alive<1, 3>(),
          "set_walking_robot, with every tick timed by `timer` (TickTimer)")
      .def("run", &s::Simulation::run, "duration"_a, nb::call_guard<nb::gil_scoped_release>())
      .def("record_motor_torques", &s::Simulation::recordMotorTorques, "on"_a)
      .def("motor_torque_record",
           [](const s::Simulation& sim) {
             const auto& r = sim.motorTorqueRecord();
             const Eigen::Index n = sim.numJoints(), rows = static_cast<Eigen::Index>(r.size()) / n;
             return RowMatrix(Eigen::Map<const RowMatrix>(r.data(), rows, n));
           })
      .def(
          "run_physics_replay",
          [](s::Simulation& sim, const RowMatrix& torques) {
            if (torques.cols() != sim.numJoints())
              throw std::invalid_argument("physics replay: the record needs one column per joint");
            std::vector<double> flat(torques.data(), torques.data() + torques.size());
            nb::gil_scoped_release release;
            return sim.runPhysicsReplay(flat);
          },
          "motor_torques"_a)
      .def_prop_ro("time", &s::Simulation::time)
      .def_prop_ro("qpos", &s::Simulation::qpos)
      .def_prop_ro("qvel", &s::Simulation::qvel)
      .def_prop_ro("rotor_angles", &s::Simulation::rotorAngles)
      .def_prop_ro("direct_drive", &s::Simulation::directDrive)
      .def_prop_ro("fell", &s::Simulation::fell)
      .def_prop_ro("diverged", &s::Simulation::diverged)
      .def_prop_ro("diverged_time",
                   [](const s::Simulation& sim) -> std::optional<double> {
                     if (!sim.diverged()) return std::nullopt;
                     return sim.divergedTime();
                   })
      .def_prop_ro("divergence_reason", &s::Simulation::divergenceReason)
      .def_prop_ro("physics_warnings",
                   [](const s::Simulation& sim) {
                     // MuJoCo's warning counters: one entry per warning type seen
                     nb::list out;
                     const std::vector<int> counts = sim.warningCounts();
                     for (int i = 0; i < static_cast<int>(counts.size()); ++i) {
                       if (counts[static_cast<std::size_t>(i)] == 0) continue;
                       nb::dict d;
                       d["warning"] = s::Simulation::warningName(i);
                       d["count"] = counts[static_cast<std::size_t>(i)];
                       d["text"] = sim.warningText(i);
                       out.append(d);
                     }
                     return out;
                   })
      .def_prop_ro("physics_messages", &s::Simulation::physicsMessages)
      .def_prop_ro("physics_message_count", &s::Simulation::physicsMessageCount)
      .def_prop_ro("faults_injected", [](const s::Simulation& sim) { return faultList(sim.faultsInjected()); })
      .def_prop_ro("robot_faults",
                   [](const s::Simulation& sim) -> std::optional<nb::list> {
                     const wbosc::FaultLog* log = sim.robotFaults();
                     if (!log) return std::nullopt;
                     return faultList(*log);
                   })
      .def_prop_ro("timing",
                   [](const s::Simulation& sim) {
                     const auto& t = sim.timing();
                     nb::dict d;
                     d["wall"] = t.wall;
                     d["physics"] = t.physics;
                     d["robot"] = t.robot;
                     d["logging"] = t.logging;
                     d["sim_time"] = t.sim_time;
                     return d;
                   })
      .def("log", [](const s::Simulation& sim) {
        nb::dict d;
        for (const auto& ch : sim.log()) {
          const Eigen::Index rows = ch.width > 0 ? static_cast<Eigen::Index>(ch.data.size()) / ch.width : 0;
          RowMatrix mat = Eigen::Map<const RowMatrix>(ch.data.data(), rows, ch.width);
          d[ch.name.c_str()] = mat;
        }
        return d;
      });
}
