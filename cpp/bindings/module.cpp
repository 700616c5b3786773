// Python bindings (nanobind): the C++ API with NumPy arrays. Results are returned as copies, so
// a Python caller never holds a view into memory the next update rewrites.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/map.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "wbosc/conventions.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/status.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

#ifndef WBOSC_BUILD_TYPE
#define WBOSC_BUILD_TYPE "unknown"
#endif

const wbosc::RobotModel& updatedModel(const wbosc::RobotModel& m) {
  if (!m.updated()) throw std::runtime_error("RobotModel: no successful update(q, v) yet");
  return m;
}

std::string describeFailure(const wbosc::RobotModel& m, wbosc::Status s, Eigen::Index q_size, Eigen::Index v_size) {
  std::string msg = std::string("RobotModel.update: ") + wbosc::statusMessage(s);
  if (s == wbosc::Status::kWrongSize) {
    msg += " (q has " + std::to_string(q_size) + " entries, expected " + std::to_string(m.nq()) + "; v has " +
           std::to_string(v_size) + ", expected " + std::to_string(m.nv()) + ")";
  } else if (m.lastErrorIndex() >= 0) {
    const int i = m.lastErrorIndex();
    msg += i < m.nq() ? " at q[" + std::to_string(i) + "]" : " at v[" + std::to_string(i - m.nq()) + "]";
  }
  return msg;
}

int frameIndex(const wbosc::RobotModel& m, const std::string& frame) { return m.trackedFrameIndex(frame); }

// Times f() n times, one call per sample; returns microseconds.
template <typename F>
std::vector<double> timeSamples(F&& f, int n) {
  using clock = std::chrono::steady_clock;
  std::vector<double> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < std::max(10, n / 10); ++i) f();  // warm-up
  for (int i = 0; i < n; ++i) {
    const auto t0 = clock::now();
    f();
    const auto t1 = clock::now();
    out.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  return out;
}

std::map<std::string, std::vector<double>> benchModel(wbosc::RobotModel& m, const Eigen::VectorXd& q,
                                                      const Eigen::VectorXd& v, int n) {
  if (m.update(q, v) != wbosc::Status::kOk) throw std::invalid_argument("bench_model: invalid state");
  std::map<std::string, std::vector<double>> out;
  out["model.update"] = timeSamples([&] { (void)m.update(q, v); }, n);
  out["model.update.kinematics"] = timeSamples([&] { m.computeKinematics(); }, n);
  out["model.update.mass_matrix"] = timeSamples([&] { m.computeMassMatrix(); }, n);
  out["model.update.nonlinear_effects"] = timeSamples([&] { m.computeNonlinearEffects(); }, n);
  out["model.update.inverse"] = timeSamples([&] { m.computeInverse(); }, n);
  return out;
}

}  // namespace

NB_MODULE(_core, mod) {
  mod.doc() = "wbosc C++ core";
  mod.attr("build_type") = WBOSC_BUILD_TYPE;

  nb::enum_<wbosc::Status>(mod, "Status")
      .value("OK", wbosc::Status::kOk)
      .value("WRONG_SIZE", wbosc::Status::kWrongSize)
      .value("NON_FINITE_INPUT", wbosc::Status::kNonFiniteInput)
      .value("BAD_QUATERNION", wbosc::Status::kBadQuaternion)
      .value("NOT_UPDATED", wbosc::Status::kNotUpdated)
      .value("FACTORIZATION_FAILED", wbosc::Status::kFactorizationFailed)
      .value("INFEASIBLE", wbosc::Status::kInfeasible);
  mod.def("status_message", &wbosc::statusMessage);

  using wbosc::RobotModel;
  nb::class_<RobotModel>(mod, "RobotModel",
                         "Floating-base rigid-body model built from a URDF (Pinocchio). See robot_model.hpp.")
      .def(
          "__init__",
          [](RobotModel* self, const std::string& urdf, const std::vector<std::string>& frames,
             std::optional<Eigen::VectorXd> armature) {
            wbosc::RobotModelOptions opt;
            opt.tracked_frames = frames;
            if (armature) opt.armature = *armature;
            new (self) RobotModel(urdf, opt);
          },
          "urdf_path"_a, "tracked_frames"_a = std::vector<std::string>{}, "armature"_a = nb::none())
      .def_prop_ro("name", &RobotModel::name)
      .def_prop_ro("nq", &RobotModel::nq)
      .def_prop_ro("nv", &RobotModel::nv)
      .def_prop_ro("num_actuated", &RobotModel::numActuated)
      .def_prop_ro("total_mass", &RobotModel::totalMass)
      .def_prop_ro("actuated_joint_names", &RobotModel::actuatedJointNames)
      .def_prop_ro("joint_lower_limits", &RobotModel::jointLowerLimits)
      .def_prop_ro("joint_upper_limits", &RobotModel::jointUpperLimits)
      .def_prop_ro("joint_effort_limits", &RobotModel::jointEffortLimits)
      .def_prop_ro("armature", [](const RobotModel& m) { return Eigen::VectorXd(m.armature()); })
      .def_prop_ro("tracked_frames", &RobotModel::trackedFrames)
      .def("all_frame_names", &RobotModel::allFrameNames)
      .def("neutral_configuration", &RobotModel::neutralConfiguration)
      .def(
          "update",
          [](RobotModel& m, const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v) {
            const wbosc::Status s = m.update(q, v);
            if (s != wbosc::Status::kOk) throw nb::value_error(describeFailure(m, s, q.size(), v.size()).c_str());
          },
          "q"_a, "v"_a, "Compute all quantities at (q, v). Raises ValueError naming a bad entry.")
      .def(
          "try_update",
          [](RobotModel& m, const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v) {
            return m.update(q, v);
          },
          "q"_a, "v"_a, "As update, but returns a Status instead of raising.")
      .def_prop_ro("last_error_index", &RobotModel::lastErrorIndex)
      .def_prop_ro("q", [](const RobotModel& m) { return Eigen::VectorXd(updatedModel(m).q()); })
      .def_prop_ro("v", [](const RobotModel& m) { return Eigen::VectorXd(updatedModel(m).v()); })
      .def("mass_matrix", [](const RobotModel& m) { return Eigen::MatrixXd(updatedModel(m).massMatrix()); })
      .def("mass_matrix_inverse",
           [](const RobotModel& m) { return Eigen::MatrixXd(updatedModel(m).massMatrixInverse()); })
      .def("coriolis", [](const RobotModel& m) { return Eigen::VectorXd(updatedModel(m).coriolis()); })
      .def("gravity", [](const RobotModel& m) { return Eigen::VectorXd(updatedModel(m).gravity()); })
      .def("com_position", [](const RobotModel& m) { return Eigen::Vector3d(updatedModel(m).comPosition()); })
      .def("com_velocity", [](const RobotModel& m) { return Eigen::Vector3d(updatedModel(m).comVelocity()); })
      .def("com_jacobian", [](const RobotModel& m) { return Eigen::MatrixXd(updatedModel(m).comJacobian()); })
      .def("com_jdot_qdot", [](const RobotModel& m) { return Eigen::Vector3d(updatedModel(m).comJdotQdot()); })
      .def("base_rotation", [](const RobotModel& m) { return Eigen::Matrix3d(updatedModel(m).baseRotation()); })
      .def("frame_position",
           [](const RobotModel& m, const std::string& f) {
             return Eigen::Vector3d(updatedModel(m).framePosition(frameIndex(m, f)));
           })
      .def("frame_rotation",
           [](const RobotModel& m, const std::string& f) {
             return Eigen::Matrix3d(updatedModel(m).frameRotation(frameIndex(m, f)));
           })
      .def("frame_jacobian",
           [](const RobotModel& m, const std::string& f) {
             return Eigen::MatrixXd(updatedModel(m).frameJacobian(frameIndex(m, f)));
           })
      .def("frame_jdot_qdot", [](const RobotModel& m, const std::string& f) {
        return Eigen::VectorXd(updatedModel(m).frameJdotQdot(frameIndex(m, f)));
      });

  nb::module_ conv = mod.def_submodule("conventions", "MuJoCo <-> Pinocchio floating-base conventions");
  namespace c = wbosc::conventions;
  conv.def("mujoco_to_pinocchio_configuration", &c::mujocoToPinocchioConfiguration, "qpos"_a);
  conv.def("pinocchio_to_mujoco_configuration", &c::pinocchioToMujocoConfiguration, "q"_a);
  conv.def("mujoco_to_pinocchio_velocity", &c::mujocoToPinocchioVelocity, "qpos"_a, "qvel"_a);
  conv.def("pinocchio_to_mujoco_velocity", &c::pinocchioToMujocoVelocity, "q"_a, "v"_a);
  conv.def("velocity_map", &c::velocityMap, "qpos"_a, "nv"_a);
  conv.def("mujoco_to_pinocchio_mass_matrix", &c::mujocoToPinocchioMassMatrix, "qpos"_a, "mass_matrix"_a);
  conv.def("mujoco_to_pinocchio_jacobian", &c::mujocoToPinocchioJacobian, "qpos"_a, "jacobian"_a);
  conv.def("mujoco_to_pinocchio_force", &c::mujocoToPinocchioForce, "qpos"_a, "force"_a);
  conv.def("mujoco_to_pinocchio_bias", &c::mujocoToPinocchioBias, "qpos"_a, "qvel"_a, "mass_matrix"_a, "bias"_a);

  mod.def("bench_model", &benchModel, "model"_a, "q"_a, "v"_a, "samples"_a = 5000,
          "Time RobotModel.update and its parts in a C++ loop; returns {name: [microseconds]}.");
}
