// Python bindings of the world side (Simulation) and of the robot software run inside it.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <string>
#include <vector>

#include "wbosc/actuation/joint_torque_controller.hpp"
#include "wbosc/behavior/stand_behavior.hpp"
#include "wbosc/robot_io.hpp"
#include "wbosc/sim/simulation.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
}

void bindSim(nb::module_& mod) {
  using wbosc::JointTorqueGains;
  nb::class_<JointTorqueGains>(mod, "JointTorqueGains")
      .def(nb::init<>())
      .def("__init__",
           [](JointTorqueGains* g, double kp, double ki, double kd, double lim) { new (g) JointTorqueGains{kp, ki, kd, lim}; },
           "kp"_a, "ki"_a, "kd_motor"_a, "integral_limit"_a = 20.0)
      .def_rw("kp", &JointTorqueGains::kp)
      .def_rw("ki", &JointTorqueGains::ki)
      .def_rw("kd_motor", &JointTorqueGains::kd_motor)
      .def_rw("integral_limit", &JointTorqueGains::integral_limit);

  using wbosc::JointTorqueController;
  nb::class_<JointTorqueController>(mod, "JointTorqueController")
      .def(nb::init<>())
      .def("set_gains", &JointTorqueController::setGains, "stance"_a, "swing"_a)
      .def("update", &JointTorqueController::update, "tau_ref"_a, "tau_sensor"_a, "motor_velocity"_a, "swing"_a, "dt"_a)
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

  nb::class_<s::SensorConfig> sc(mod, "SensorConfig");
  sc.def(nb::init<>());
#define F(name) sc.def_rw(#name, &s::SensorConfig::name);
  F(joint_rate) F(joint_noise) F(joint_velocity_noise) F(motor_rate) F(motor_noise) F(torque_rate) F(torque_noise)
  F(torque_bias) F(imu_rate) F(gyro_noise) F(gyro_bias) F(gyro_drift) F(accel_noise) F(imu_delay) F(mocap_rate)
  F(mocap_delay) F(mocap_noise) F(occlusion_probability) F(dropout_rate) F(dropout_duration) F(contact_rate)
  F(contact_threshold) F(contact_debounce)
#undef F

  nb::class_<s::SimConfig> cfg(mod, "SimConfig");
  cfg.def(nb::init<>());
#define F(name) cfg.def_rw(#name, &s::SimConfig::name);
  F(joints) F(leds) F(feet) F(foot_geoms) F(torso) F(servo_period) F(link_delay) F(torque_rate) F(stance_gains)
  F(swing_gains) F(sensors) F(pushes) F(support_time) F(log_rate) F(seed) F(ideal_torque)
#undef F

  using wbosc::StandOptions;
  nb::class_<StandOptions> so(mod, "StandOptions");
  so.def(nb::init<>());
#define F(name) so.def_rw(#name, &StandOptions::name);
  F(urdf) F(armature) F(left_foot) F(right_foot) F(led_pattern) F(imu_position) F(kp) F(ki) F(kd) F(com_height)
  F(internal_force) F(internal_force_gain) F(internal_force_feedback) F(internal_force_statics) F(torque_limit)
  F(release_time) F(dt)
#undef F

  using wbosc::StandBehavior;
  nb::class_<StandBehavior>(mod, "StandBehavior", "Robot software of the stand experiment (estimator + dual-support WBOSC).")
      .def(nb::init<StandOptions>(), "options"_a)
      .def_prop_ro_static("telemetry_names", [](nb::handle) {
        std::vector<std::string> out;
        for (int i = 0; i < StandBehavior::kTelemetry; ++i) out.emplace_back(StandBehavior::telemetryName(i));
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
      .def("run", &s::Simulation::run, "duration"_a, nb::call_guard<nb::gil_scoped_release>())
      .def_prop_ro("time", &s::Simulation::time)
      .def_prop_ro("fell", &s::Simulation::fell)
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
