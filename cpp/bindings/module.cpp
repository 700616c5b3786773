// Python bindings (nanobind): the C++ API with NumPy arrays. Results are returned as copies, so
// a Python caller never holds a view into memory the next update rewrites.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/map.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/pair.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <optional>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "wbosc/control/qp_controller.hpp"
#include "wbosc/control/wbosc_controller.hpp"
#include "wbosc/conventions.hpp"
#include "wbosc/estimation/state_estimator.hpp"
#include "wbosc/robot_io.hpp"
#include "wbosc/planning/phase_space_planner.hpp"
#include "wbosc/terrain/height_map.hpp"
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/complex.h>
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
  } else if (s == wbosc::Status::kNonFiniteInput) {
    msg = "RobotModel.update: the state is finite but so large that the results overflow (not finite); "
          "the model has no valid results until the next good update";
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


// Setters of fixed-size controller vectors: a wrong size would silently resize (and allocate on
// the next tick), so it is an error naming the field.
void assignSized(Eigen::VectorXd& dst, const Eigen::VectorXd& src, const char* what) {
  if (src.size() != dst.size())
    throw nb::value_error((std::string(what) + " must have " + std::to_string(dst.size()) + " entries, got " +
                           std::to_string(src.size())).c_str());
  dst = src;
}

wbosc::TaskType taskTypeFromString(const std::string& s) {
  if (s == "com") return wbosc::TaskType::kCom;
  if (s == "orientation") return wbosc::TaskType::kOrientation;
  if (s == "frame_position") return wbosc::TaskType::kFramePosition;
  if (s == "joint_position") return wbosc::TaskType::kJointPosition;
  throw nb::value_error(("unknown task type '" + s + "' (com, orientation, frame_position, joint_position)").c_str());
}

wbosc::InternalForceMode modeFromString(const std::string& s) {
  if (s == "off") return wbosc::InternalForceMode::kOff;
  if (s == "user") return wbosc::InternalForceMode::kUserReference;
  if (s == "statics") return wbosc::InternalForceMode::kStatics;
  if (s == "qp") return wbosc::InternalForceMode::kQp;
  throw nb::value_error(("unknown internal force mode '" + s + "' (off, user, statics, qp)").c_str());
}

const char* modeToString(wbosc::InternalForceMode m) {
  switch (m) {
    case wbosc::InternalForceMode::kOff: return "off";
    case wbosc::InternalForceMode::kUserReference: return "user";
    case wbosc::InternalForceMode::kStatics: return "statics";
    case wbosc::InternalForceMode::kQp: return "qp";
  }
  return "?";
}

std::map<std::string, std::vector<double>> benchTick(wbosc::RobotModel& m, wbosc::WholeBodyController& c,
                                                     const Eigen::VectorXd& q, const Eigen::VectorXd& v, int n) {
  if (m.update(q, v) != wbosc::Status::kOk || c.compute(m) != wbosc::Status::kOk)
    throw std::invalid_argument("bench_tick: the state or the controller is invalid");
  std::map<std::string, std::vector<double>> out;
  out["tick"] = timeSamples([&] { (void)m.update(q, v); (void)c.compute(m); }, n);
  out["controller"] = timeSamples([&] { (void)c.compute(m); }, n);
  out["floor"] = timeSamples([&] { m.computeDynamicsFloor(); }, n);
  (void)m.update(q, v);
  return out;
}

const char* methodToString(wbosc::SymmetricPseudoInverse::Method m) {
  using M = wbosc::SymmetricPseudoInverse::Method;
  switch (m) {
    case M::kNone: return "none";
    case M::kCholesky: return "cholesky";
    case M::kKnownNullSpace: return "known_null_space";
    case M::kEigen: return "eigen";
  }
  return "?";
}

// The WholeBodyController interface, bound on each controller class (both families share it).
template <class C, class... Base>
void bindWholeBodyController(nb::class_<C, Base...>& cls) {
  using wbosc::Task;
  cls.def_prop_ro("num_tasks", &C::numTasks)
      .def_prop_ro("num_actuated", &C::numActuated)
      .def_prop_ro("num_contacts", &C::numContacts)
      .def_prop_ro("num_internal_forces", &C::numInternalForces)
      .def(
          "task", [](C& c, const std::string& name) -> Task& { return c.task(c.taskIndex(name)); },
          nb::rv_policy::reference_internal, "name"_a)
      .def_prop_ro("task_names",
                   [](const C& c) {
                     std::vector<std::string> out;
                     for (int i = 0; i < c.numTasks(); ++i) out.push_back(c.task(i).name());
                     return out;
                   })
      .def("compute", &C::compute, "model"_a,
           "One tick on an updated model; returns a Status (the command is safe on failure).")
      .def("reset_integrals", &C::resetIntegrals)
      .def_prop_rw(
          "internal_force_mode", [](const C& c) { return std::string(modeToString(c.internal_force_mode)); },
          [](C& c, const std::string& m) {
            const auto mode = modeFromString(m);
            if (mode != wbosc::InternalForceMode::kOff && c.numInternalForces() == 0)
              throw nb::value_error("internal forces need at least two contacts");
            c.internal_force_mode = mode;
          })
      .def_prop_rw(
          "internal_force_reference", [](const C& c) { return Eigen::VectorXd(c.internal_force_reference); },
          [](C& c, const Eigen::VectorXd& v) { assignSized(c.internal_force_reference, v, "internal_force_reference"); })
      .def_prop_rw(
          "internal_force_gain", [](const C& c) { return c.internal_force_gain; },
          [](C& c, double g) { c.internal_force_gain = g; })
      .def_prop_rw(
          "internal_force_feedback", [](const C& c) { return c.internal_force_feedback; },
          [](C& c, bool b) { c.internal_force_feedback = b; })
      .def_prop_rw(
          "measured_joint_torque", [](const C& c) { return Eigen::VectorXd(c.measured_joint_torque); },
          [](C& c, const Eigen::VectorXd& v) { assignSized(c.measured_joint_torque, v, "measured_joint_torque"); })
      .def_prop_ro("torque", [](const C& c) { return Eigen::VectorXd(c.torque()); })
      .def_prop_ro("predicted_reaction_forces", [](const C& c) { return Eigen::VectorXd(c.predictedReactionForces()); })
      .def_prop_ro("predicted_internal_forces", [](const C& c) { return Eigen::VectorXd(c.predictedInternalForces()); })
      .def_prop_ro("measured_internal_forces", [](const C& c) { return Eigen::VectorXd(c.measuredInternalForces()); })
      .def_prop_ro("friction_margin", [](const C& c) { return Eigen::VectorXd(c.frictionMargin()); })
      .def_prop_ro("contact_violations", &C::contactViolations)
      .def_prop_ro("saturated_joints", &C::saturatedJoints)
      .def_prop_ro("rank_deficit", &C::rankDeficit)
      .def_prop_ro("last_status", &C::lastStatus)
      .def("transition_force", [](const C& c, int contact) {
        if (contact < 0 || contact >= c.numContacts()) throw nb::index_error("contact index out of range");
        return Eigen::Vector3d(c.transitionForce(contact));
      }, "contact"_a, "The contact's reaction force from this controller's last torque (f_dual->single of eq. 2).");
}

}  // namespace

void bindSim(nb::module_& mod);  // sim_bindings.cpp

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
      .value("INFEASIBLE", wbosc::Status::kInfeasible)
      .value("BAD_JOINT_ANGLE", wbosc::Status::kBadJointAngle);
  mod.def("status_message", &wbosc::statusMessage);
  mod.def(
      "symmetric_pseudo_inverse",
      [](const Eigen::MatrixXd& m, std::optional<Eigen::MatrixXd> null_basis, double tol) {
        if (m.rows() != m.cols()) throw nb::value_error("symmetric_pseudo_inverse: the matrix must be square");
        wbosc::SymmetricPseudoInverse p(m.rows());
        const int rank = null_basis ? p.compute(m, *null_basis, tol) : p.compute(m, tol);
        return nb::make_tuple(Eigen::MatrixXd(p.pinv()), rank, methodToString(p.method()));
      },
      "matrix"_a, "null_basis"_a = nb::none(), "tolerance"_a = 1e-8,
      "The controller's thresholded pseudo-inverse of a symmetric PSD matrix: (pinv, rank, method).");

  using wbosc::RobotModel;
  nb::class_<RobotModel>(mod, "RobotModel",
                         "Floating-base rigid-body model built from a URDF (Pinocchio). See robot_model.hpp.")
      .def(
          "__init__",
          [](RobotModel* self, const std::string& urdf, const std::vector<std::string>& frames,
             std::optional<Eigen::VectorXd> armature, bool strict) {
            wbosc::RobotModelOptions opt;
            opt.tracked_frames = frames;
            if (armature) opt.armature = *armature;
            opt.strict = strict;
            new (self) RobotModel(urdf, opt);
          },
          "urdf_path"_a, "tracked_frames"_a = std::vector<std::string>{}, "armature"_a = nb::none(),
          "strict"_a = false,
          "strict: refuse physically impossible inertias (default: load them with one warning line on stderr).")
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
      .def_prop_ro("load_warnings", &RobotModel::loadWarnings)
      .def_prop_ro("continuous_joints", &RobotModel::continuousJoints,
                   "Per actuated joint: continuous ((cos, sin) in q, no position limits)?")
      .def_prop_ro(
          "joint_configuration_index",
          [](const RobotModel& m) {
            std::vector<int> idx;
            for (int j = 0; j < m.numActuated(); ++j) idx.push_back(m.jointConfigurationIndex(j));
            return idx;
          },
          "Per actuated joint: the index of its (first) entry in q.")
      .def(
          "joint_positions",
          [](const RobotModel& m, std::optional<Eigen::VectorXd> q) {
            if (!q) return Eigen::VectorXd(updatedModel(m).jointPositions());
            if (q->size() != m.nq())
              throw nb::value_error(("joint_positions: q has " + std::to_string(q->size()) + " entries, expected " +
                                     std::to_string(m.nq())).c_str());
            Eigen::VectorXd out(m.numActuated());
            m.jointPositions(*q, out);
            return out;
          },
          "q"_a = nb::none(),
          "One position per actuated joint (rad or m; atan2(sin, cos) for a continuous joint) of q, "
          "or of the last update.")
      .def(
          "with_joint_positions",
          [](const RobotModel& m, Eigen::VectorXd q, const Eigen::VectorXd& positions) {
            if (q.size() != m.nq() || positions.size() != m.numActuated())
              throw nb::value_error(("with_joint_positions: q needs " + std::to_string(m.nq()) + " entries and " +
                                     "positions " + std::to_string(m.numActuated()))
                                        .c_str());
            m.setJointPositions(positions, q);
            return q;
          },
          "q"_a, "positions"_a, "A copy of q with its joint part set from one position per actuated joint.")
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
      .def(
          "solve_mass_matrix",
          [](const RobotModel& m, const Eigen::MatrixXd& x) {
            if (x.rows() != m.nv())
              throw nb::value_error(("solve_mass_matrix: x must have nv = " + std::to_string(m.nv()) + " rows, got " +
                                     std::to_string(x.rows())).c_str());
            Eigen::MatrixXd out = x;
            updatedModel(m).solveMassMatrix(out);
            return out;
          },
          "x"_a, "A⁻¹ x (x: nv rows, a matrix) from the mass matrix's Cholesky factor of the last update.")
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


  // ------------------------------------------------------------------ control
  using wbosc::ContactSpec;
  nb::class_<ContactSpec>(mod, "ContactSpec", "A point contact on a tracked frame.")
      .def(
          "__init__",
          [](ContactSpec* self, const std::string& frame, const Eigen::Vector3d& normal, double friction) {
            new (self) ContactSpec{frame, normal, friction};
          },
          "frame"_a, "normal"_a = Eigen::Vector3d(0, 0, 1), "friction"_a = 0.8)
      .def_rw("frame", &ContactSpec::frame)
      .def_rw("normal", &ContactSpec::normal)
      .def_rw("friction", &ContactSpec::friction);

  using wbosc::TaskSpec;
  nb::class_<TaskSpec>(mod, "TaskSpec", "An operational task: type com | orientation | frame_position | joint_position.")
      .def(
          "__init__",
          [](TaskSpec* self, const std::string& name, const std::string& type, const std::vector<int>& axes,
             const std::string& frame, int priority) {
            new (self) TaskSpec{name, taskTypeFromString(type), frame, axes, priority};
          },
          "name"_a, "type"_a, "axes"_a, "frame"_a = "", "priority"_a = 0)
      .def_rw("name", &TaskSpec::name)
      .def_rw("frame", &TaskSpec::frame)
      .def_rw("axes", &TaskSpec::axes)
      .def_rw("priority", &TaskSpec::priority);

  using wbosc::Task;
#define WBOSC_TASK_VEC(field)                                                                  \
  .def_prop_rw(                                                                                \
      #field, [](const Task& t) { return Eigen::VectorXd(t.field); },                          \
      [](Task& t, const Eigen::VectorXd& v) { assignSized(t.field, v, "task." #field); })
  nb::class_<Task>(mod, "Task", "A task of a WboscController: references, gains, and computed quantities.")
      .def_prop_ro("name", &Task::name)
      .def_prop_ro("dim", &Task::dim)
      WBOSC_TASK_VEC(desired_position) WBOSC_TASK_VEC(desired_velocity) WBOSC_TASK_VEC(desired_acceleration)
      WBOSC_TASK_VEC(kp) WBOSC_TASK_VEC(ki) WBOSC_TASK_VEC(kd) WBOSC_TASK_VEC(feedforward_force)
      WBOSC_TASK_VEC(integral_limit) WBOSC_TASK_VEC(integral)
      .def_prop_rw(
          "desired_rotation", [](const Task& t) { return Eigen::Matrix3d(t.desired_rotation); },
          [](Task& t, const Eigen::Matrix3d& R) { t.desired_rotation = R; })
      .def_prop_ro("jacobian", [](const Task& t) { return Eigen::MatrixXd(t.jacobian); })
      .def_prop_ro("jdot_qdot", [](const Task& t) { return Eigen::VectorXd(t.jdot_qdot); })
      .def_prop_ro("position", [](const Task& t) { return Eigen::VectorXd(t.position); })
      .def_prop_ro("velocity", [](const Task& t) { return Eigen::VectorXd(t.velocity); })
      .def_prop_ro("error", [](const Task& t) { return Eigen::VectorXd(t.error); })
      .def_prop_ro("command", [](const Task& t) { return Eigen::VectorXd(t.command); })
      .def("reset_integral", &Task::resetIntegral);
#undef WBOSC_TASK_VEC

  using wbosc::ContactForceQpOptions;
  nb::class_<ContactForceQpOptions>(mod, "ContactForceQpOptions", "Method 2's contact-force QP (contact_force_qp.hpp).")
      .def(nb::init<>())
      .def_rw("friction_facets", &ContactForceQpOptions::friction_facets)
      .def_rw("min_normal_force", &ContactForceQpOptions::min_normal_force)
      .def_rw("max_normal_force", &ContactForceQpOptions::max_normal_force)
      .def_rw("regularization", &ContactForceQpOptions::regularization)
      .def_rw("max_iterations", &ContactForceQpOptions::max_iterations);

  using wbosc::WboscOptions;
  nb::class_<WboscOptions>(mod, "WboscOptions")
      .def(nb::init<>())
      .def_rw("dt", &WboscOptions::dt)
      .def_rw("task_tolerance", &WboscOptions::task_tolerance)
      .def_rw("torque_limit", &WboscOptions::torque_limit)
      .def_rw("hold_ticks", &WboscOptions::hold_ticks)
      .def_rw("contact_qp", &WboscOptions::contact_qp);

  // the interface both controller families share (whole_body_controller.hpp): functions that take
  // any controller (bench_tick) take it
  nb::class_<wbosc::WholeBodyController>(mod, "WholeBodyController",
                                         "What a behaviour needs of a whole-body controller (WBOSC or the QP controller).");
  using wbosc::WboscController;
  nb::class_<WboscController, wbosc::WholeBodyController> wbc(mod, "WboscController",
                                                              "Prioritized contact-consistent WBOSC with internal forces.");
  wbc.def(nb::init<const RobotModel&, std::vector<ContactSpec>, std::vector<TaskSpec>, WboscOptions>(), "model"_a,
          "contacts"_a, "tasks"_a, "options"_a = WboscOptions());
  bindWholeBodyController(wbc);
  wbc.def_prop_ro("num_levels", &WboscController::numLevels)
      .def_prop_rw(
          "torque_limit", [](WboscController& c) { return Eigen::VectorXd(c.options().torque_limit); },
          [](WboscController& c, const Eigen::VectorXd& v) {
            if (v.size() != 0 && v.size() != c.numActuated()) throw nb::value_error("torque_limit: wrong size");
            if (v.size() != 0 && (v.array() <= 0).any()) throw nb::value_error("torque_limit must be positive");
            c.options().torque_limit = v;
          })
      .def_prop_ro("task_torque", [](const WboscController& c) { return Eigen::VectorXd(c.taskTorque()); })
      .def_prop_ro("internal_torque", [](const WboscController& c) { return Eigen::VectorXd(c.internalTorque()); })
      .def_prop_ro("level_ranks",
                   [](const WboscController& c) {
                     std::vector<std::pair<int, int>> out;
                     for (const auto& l : c.levels()) out.emplace_back(l.dim, l.rank);
                     return out;
                   })
      .def_prop_ro("contact_qp_status",
                   [](const WboscController& c) { return std::string(wbosc::toString(c.contactForceQpStatus())); },
                   "qp mode: the last solve's status (optimal, infeasible, max_iterations, failed, non_finite, not_run)")
      .def_prop_ro("internal_force_fallback", &WboscController::internalForceFallback,
                   "qp mode: True if the last tick used method 1's reference (the QP failed)")
      .def_prop_ro("contact_qp_reaction_forces",
                   [](const WboscController& c) {
                     if (c.numInternalForces() == 0) throw nb::value_error("no internal forces: fewer than two contacts");
                     return Eigen::VectorXd(c.contactForceQp().reactionForces());
                   }, "qp mode: F_r,ref of the last optimal solve (3k, robot on environment, N)")
      .def_prop_ro("contact_qp_iterations",
                   [](const WboscController& c) { return c.numInternalForces() ? c.contactForceQp().iterations() : 0; })
      .def(
          "inspect",
          [](const WboscController& c, const RobotModel& model) {
            const auto& cs = c.contacts();
            nb::dict d;
            d["Js"] = Eigen::MatrixXd(cs.supportJacobian());
            d["Js_dot_qdot"] = Eigen::VectorXd(cs.supportJdotQdot());
            d["Lambda_s"] = Eigen::MatrixXd(cs.supportInertia());
            d["Jbar_s"] = Eigen::MatrixXd(cs.supportJacobianBar());
            d["Ns"] = cs.nullSpaceProjector();
            d["UNs_bar"] = cs.dynamicallyConsistentInverseUNs();
            d["Phi"] = Eigen::MatrixXd(cs.actuatedInverseInertia());
            d["Phi_pinv"] = Eigen::MatrixXd(cs.actuatedInverseInertiaPinv());
            d["Phi_rank"] = cs.actuatedRank();
            d["Phi_pinv_method"] = methodToString(cs.actuatedPinvMethod());
            d["L_star"] = Eigen::MatrixXd(cs.actuationNullProjector());
            d["W_int"] = Eigen::MatrixXd(c.internalForceMatrix());
            d["Jbar_int"] = Eigen::MatrixXd(c.internalForceJacobianBar());
            d["J_int"] = Eigen::MatrixXd(c.internalForceJacobianT().transpose());
            d["reaction_forces"] = Eigen::VectorXd(c.predictedReactionForces());
            nb::dict tasks;
            for (int i = 0; i < c.numTasks(); ++i) {
              const auto tq = c.taskQuantities(model, i);
              nb::dict t;
              t["J_star"] = tq.contact_consistent_jacobian;
              t["Lambda_star"] = tq.inertia;
              t["mu_star"] = tq.coriolis_force;
              t["p_star"] = tq.gravity_force;
              tasks[c.task(i).name().c_str()] = t;
            }
            d["tasks"] = tasks;
            return d;
          },
          "model"_a, "All quantities of the last tick as NumPy arrays (allocates; not for the hot path).");

  using wbosc::QpControllerOptions;
  nb::class_<QpControllerOptions> qpo(mod, "QpControllerOptions", "The QP whole-body controller's options (qp_controller.hpp).");
  qpo.def(nb::init<>());
#define F(name) qpo.def_rw(#name, &QpControllerOptions::name);
  F(dt) F(torque_limit) F(hold_ticks) F(solver) F(max_iterations) F(solver_tolerance) F(friction_facets)
  F(min_normal_force) F(max_normal_force) F(level_weight_ratio) F(acceleration_regularization) F(friction_weight)
  F(internal_force_weight) F(force_regularization)
#undef F

  using wbosc::QpController;
  nb::class_<QpController, wbosc::WholeBodyController> qpc(mod, "QpController",
                               "Whole-body control by one weighted QP over accelerations and contact forces, with friction "
                               "cones, torque limits and contact switching by normal-force bounds (qp_controller.hpp).");
  qpc.def(nb::init<const RobotModel&, std::vector<ContactSpec>, std::vector<TaskSpec>, QpControllerOptions>(), "model"_a,
          "contacts"_a, "tasks"_a, "options"_a = QpControllerOptions());
  bindWholeBodyController(qpc);
  qpc.def("set_normal_force_bound",
          [](QpController& c, int contact, double newtons) {
            if (contact < 0 || contact >= c.numContacts()) throw nb::index_error("contact index out of range");
            if (!(newtons >= 0.0)) throw nb::value_error("the normal force bound must be >= 0 N (inf: none)");
            c.setNormalForceBound(contact, newtons);
          }, "contact"_a, "newtons"_a, "Bound the contact's normal force (N; inf: max_normal_force), for contact switching.")
      .def("normal_force_bound", &QpController::normalForceBound, "contact"_a)
      .def_prop_ro("accelerations", [](const QpController& c) { return Eigen::VectorXd(c.accelerations()); })
      .def_prop_ro("qp_status", [](const QpController& c) { return std::string(wbosc::toString(c.qpStatus())); },
                   "the full QP's status this tick (optimal, infeasible, max_iterations, failed, non_finite, not_run)")
      .def_prop_ro("fallback", &QpController::fallback, "True if the tick used the equality-only QP")
      .def_prop_ro("iterations", &QpController::iterations)
      .def_prop_ro("solver", [](const QpController& c) { return std::string(c.solverName()); })
      .def_prop_ro("num_variables", &QpController::numVariables)
      .def_prop_ro("num_equalities", &QpController::numEqualities)
      .def_prop_ro("num_inequalities", &QpController::numInequalities)
      .def(
          "problem",
          [](const QpController& c) {
            nb::dict d;
            d["H"] = Eigen::MatrixXd(c.hessian());
            d["g"] = Eigen::VectorXd(c.gradient());
            d["E"] = Eigen::MatrixXd(c.equalityMatrix());
            d["e"] = Eigen::VectorXd(c.equalityVector());
            d["C"] = Eigen::MatrixXd(c.inequalityMatrix());
            d["c"] = Eigen::VectorXd(c.inequalityVector());
            return d;
          },
          "The last tick's QP: min ½xᵀHx + gᵀx s.t. E x + e = 0, C x + c >= 0 (allocates).");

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

  bindSim(mod);

  // The estimator's full robot-side update (sim_bindings.cpp binds the class and its orientation
  // part): one servo tick's readings in, the base + joint state estimate out. For tests.
  mod.def(
      "estimator_update",
      [](wbosc::StateEstimator& est, wbosc::RobotModel& model, double time, double imu_stamp,
         const Eigen::Vector3d& gyro, double mocap_stamp, bool mocap_fresh,
         const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& leds,
         const std::vector<bool>& visible, const Eigen::VectorXd& joint_position, const Eigen::VectorXd& joint_velocity,
         const std::vector<bool>& contact, std::optional<std::vector<bool>> stance) {
        if (leds.cols() != 3 || static_cast<std::size_t>(leds.rows()) != visible.size() || leds.rows() > wbosc::kMaxLeds)
          throw nb::value_error("estimator_update: leds must be n x 3 (n <= 12) with n visibility flags");
        if (joint_position.size() > wbosc::kMaxJoints || joint_velocity.size() != joint_position.size())
          throw nb::value_error("estimator_update: joint_position and joint_velocity need the same size (<= 16)");
        if (contact.size() > static_cast<std::size_t>(wbosc::kMaxContacts) ||
            (stance && stance->size() != contact.size()))
          throw nb::value_error("estimator_update: at most 4 contact flags, and as many stance flags");
        wbosc::SensorReadings in;
        in.joint_stamp = time;
        in.joint_position = joint_position;
        in.joint_velocity = joint_velocity;
        in.imu_stamp = imu_stamp;
        in.gyro = gyro;
        in.mocap_stamp = mocap_stamp;
        in.mocap_fresh = mocap_fresh;
        in.num_leds = static_cast<int>(leds.rows());
        for (int i = 0; i < in.num_leds; ++i) {
          in.led[static_cast<std::size_t>(i)] = leds.row(i).transpose();
          in.led_visible[static_cast<std::size_t>(i)] = visible[static_cast<std::size_t>(i)];
        }
        in.num_contacts = static_cast<int>(contact.size());
        std::array<bool, wbosc::kMaxContacts> st{};
        for (std::size_t c = 0; c < contact.size(); ++c) {
          in.contact[c] = contact[c];
          if (stance) st[c] = (*stance)[c];
        }
        est.update(time, in, model, stance ? &st : nullptr);
        return nb::make_tuple(Eigen::VectorXd(est.q()), Eigen::VectorXd(est.v()), est.status());
      },
      "estimator"_a, "model"_a, "time"_a, "imu_stamp"_a, "gyro"_a, "mocap_stamp"_a, "mocap_fresh"_a, "leds"_a,
      "visible"_a, "joint_position"_a, "joint_velocity"_a, "contact"_a, "stance"_a = nb::none(),
      "StateEstimator.update on one tick's readings; returns (q, v, status bits).");

  // ------------------------------------------------------------------ planning
  nb::class_<wbosc::HeightSurface>(mod, "HeightSurface")
      .def("evaluate",
           [](const wbosc::HeightSurface& s, double x, double y) {
             double h, hx, hy, hxx, hxy, hyy;
             s.evaluate(x, y, h, hx, hy, hxx, hxy, hyy);
             return std::vector<double>{h, hx, hy, hxx, hxy, hyy};
           },
           "x"_a, "y"_a, "[h, h_x, h_y, h_xx, h_xy, h_yy]")
      .def("height", &wbosc::HeightSurface::height, "x"_a, "y"_a);
  nb::class_<wbosc::FlatSurface, wbosc::HeightSurface>(mod, "FlatSurface").def(nb::init<double>(), "height"_a);
  nb::class_<wbosc::SlopedSurface, wbosc::HeightSurface>(mod, "SlopedSurface")
      .def(nb::init<double, double, double>(), "h0"_a, "slope_x"_a, "slope_y"_a);
  nb::class_<wbosc::PiecewiseSurface, wbosc::HeightSurface>(mod, "PiecewiseSurface")
      .def(nb::init<double, double, double, double, double, double>(), "h_low"_a, "rise"_a, "x0"_a, "x1"_a, "x2"_a, "x3"_a);
  // the CoM surface of a Terrain (Terrain.com_surface): offset + the B-spline of the height map
  nb::class_<wbosc::TerrainSurface, wbosc::HeightSurface>(mod, "TerrainSurface")
      .def_prop_rw("offset", &wbosc::TerrainSurface::offset, &wbosc::TerrainSurface::setOffset);

  nb::class_<wbosc::PipState>(mod, "PipState")
      .def(nb::init<>())
      .def("__init__", [](wbosc::PipState* s, double x, double dx, double y, double dy) { new (s) wbosc::PipState{x, dx, y, dy}; },
           "x"_a, "dx"_a, "y"_a, "dy"_a)
      .def_rw("x", &wbosc::PipState::x)
      .def_rw("dx", &wbosc::PipState::dx)
      .def_rw("y", &wbosc::PipState::y)
      .def_rw("dy", &wbosc::PipState::dy);
  nb::class_<wbosc::PrismaticInvertedPendulum>(mod, "PrismaticInvertedPendulum")
      .def(nb::init<const wbosc::HeightSurface&, double, double>(), "surface"_a, "step"_a = 4e-3, "gravity"_a = 9.81,
           nb::keep_alive<1, 2>())
      .def("acceleration",
           [](const wbosc::PrismaticInvertedPendulum& p, const wbosc::PipState& s, const Eigen::Vector3d& foot) {
             double ax, ay;
             p.acceleration(s, foot[0], foot[1], foot[2], ax, ay);
             return Eigen::Vector2d(ax, ay);
           })
      .def("integrate",
           [](const wbosc::PrismaticInvertedPendulum& p, const wbosc::PipState& s, const Eigen::Vector3d& foot,
              double duration) { return p.integrate(s, foot[0], foot[1], foot[2], duration); },
           "state"_a, "foot"_a, "duration"_a)
      .def("integrate_checked",
           [](const wbosc::PrismaticInvertedPendulum& p, const wbosc::PipState& s, const Eigen::Vector3d& foot,
              double duration) {
             bool capped = false;
             const wbosc::PipState out = p.integrate(s, foot[0], foot[1], foot[2], duration, &capped);
             return std::make_pair(out, capped);
           },
           "state"_a, "foot"_a, "duration"_a,
           "integrate, and whether its step cap (max_integration_steps) or a non-finite duration applied")
      .def_ro_static("max_integration_steps", &wbosc::PrismaticInvertedPendulum::kMaxIntegrationSteps);
  nb::class_<wbosc::PlannerParams> pp(mod, "PlannerParams");
  pp.def(nb::init<>());
#define F(name) pp.def_rw(#name, &wbosc::PlannerParams::name);
  F(t_prime_x) F(t_prime_y) F(kappa_x) F(kappa_y) F(goal_x) F(goal_y) F(step_period) F(max_step_x) F(min_step_y)
  F(max_step_y) F(min_switch_velocity) F(max_extension) F(extension_step) F(max_iterations) F(tolerance)
  F(want_path) F(min_foot_separation) F(max_foot_separation) F(max_goal_bias) F(dual_time)
  F(adapt_timing) F(min_time_to_switch) F(max_timing_delay) F(timing_samples) F(timing_iterations)
#undef F
  nb::class_<wbosc::SwitchPrediction>(mod, "SwitchPrediction")
      .def(nb::init<>())
      .def_rw("valid", &wbosc::SwitchPrediction::valid)
      .def_rw("now", &wbosc::SwitchPrediction::now)
      .def_rw("stance", &wbosc::SwitchPrediction::stance)
      .def_rw("time_to_switch", &wbosc::SwitchPrediction::time_to_switch)
      .def_rw("state", &wbosc::SwitchPrediction::state)
      .def_rw("capped", &wbosc::SwitchPrediction::capped);
  nb::class_<wbosc::PlanResult>(mod, "PlanResult")
      .def_ro("converged", &wbosc::PlanResult::converged)
      .def_ro("iterations", &wbosc::PlanResult::iterations)
      .def_ro("limits", &wbosc::PlanResult::limits, "bits: the iteration caps the plan reached (limit_names)")
      .def_prop_ro("limit_names", [](const wbosc::PlanResult& r) {
        using R = wbosc::PlanResult;
        std::vector<std::string> out;
        for (auto [bit, name] : {std::pair<unsigned, const char*>{R::kNewtonLimit, "newton"}, {R::kIntegrationLimit, "integration"},
                                 {R::kTimingLimit, "timing"}, {R::kExtensionLimit, "extension"}})
          if (r.limits & bit) out.emplace_back(name);
        return out;
      })
      .def_ro_static("max_newton_iterations", &wbosc::PlanResult::kMaxNewtonIterations)
      .def_ro_static("max_timing_iterations", &wbosc::PlanResult::kMaxTimingIterations)
      .def_ro_static("max_extension_steps", &wbosc::PlanResult::kMaxExtensionSteps)
      .def_ro("clamped", &wbosc::PlanResult::clamped)
      .def_ro("extension", &wbosc::PlanResult::extension)
      .def_ro("timing_shift", &wbosc::PlanResult::timing_shift)
      .def_ro("reach_violation", &wbosc::PlanResult::reach_violation)
      .def_ro("switch_state", &wbosc::PlanResult::switch_state)
      .def_ro("nominal_switch", &wbosc::PlanResult::nominal_switch)
      .def_ro("footstep", &wbosc::PlanResult::footstep)
      .def_ro("velocity_reversal", &wbosc::PlanResult::velocity_reversal)
      .def_ro("next_switch_velocity", &wbosc::PlanResult::next_switch_velocity)
      .def_prop_ro("path", [](const wbosc::PlanResult& r) {
        Eigen::MatrixXd m(r.path_size, 4);
        for (int i = 0; i < r.path_size; ++i) m.row(i) = r.path[static_cast<std::size_t>(i)].transpose();
        return m;
      });
  nb::class_<wbosc::PhaseSpacePlanner>(mod, "PhaseSpacePlanner")
      .def(nb::init<const wbosc::PrismaticInvertedPendulum&>(), "pip"_a, nb::keep_alive<1, 2>())
      .def(
          "plan",
          [](const wbosc::PhaseSpacePlanner& planner, const wbosc::PipState& now, const Eigen::Vector3d& stance,
             double time_to_switch, int swing_side, double z_next, const wbosc::PlannerParams& p,
             std::optional<wbosc::SwitchPrediction> known) {
            return planner.plan(now, stance, time_to_switch, swing_side, z_next, p, known ? &*known : nullptr);
          },
          "now"_a, "stance"_a, "time_to_switch"_a, "swing_side"_a, "z_next"_a, "params"_a, "known_switch"_a = nb::none(),
          "known_switch: a previous plan's nominal_switch for the same now, stance and time (reused, bit for bit)");
  mod.def(
      "step_to_step",
      [](double h, double T, double tp, double kappa, double g, double dual_time) {
        const auto r = wbosc::stepToStepMatrix(h, T, tp, kappa, g, dual_time);
        return std::make_pair(Eigen::Matrix2d(r.A_prime), Eigen::Vector2cd(r.eigenvalues));
      },
      "height"_a, "period"_a, "t_prime"_a, "kappa"_a, "gravity"_a = 9.81, "dual_time"_a = 0.0,
      "Step-to-step matrix A' and its eigenvalues (eqs. 20-26, sign of κ as in docs/equations.md; "
      "dual_time: the planner's double-support coast).");
  mod.def(
      "bench_planner",
      [](const wbosc::PhaseSpacePlanner& planner, const wbosc::PipState& s, const Eigen::Vector3d& stance, double tsw,
         const wbosc::PlannerParams& p, int n) {
        std::vector<double> out;
        out.reserve(static_cast<std::size_t>(n));
        using clock = std::chrono::steady_clock;
        for (int i = 0; i < n; ++i) {
          const auto t0 = clock::now();
          const auto r = planner.plan(s, stance, tsw, -1, 0.0, p);
          const auto t1 = clock::now();
          (void)r;
          out.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
        }
        return out;
      },
      "planner"_a, "state"_a, "stance"_a, "time_to_switch"_a, "params"_a, "samples"_a = 2000);

  mod.def("bench_tick", &benchTick, "model"_a, "controller"_a, "q"_a, "v"_a, "samples"_a = 5000,
          "Time one full tick (model update + controller), the controller alone and the Pinocchio dynamics floor.");
  mod.def("bench_model", &benchModel, "model"_a, "q"_a, "v"_a, "samples"_a = 5000,
          "Time RobotModel.update and its parts in a C++ loop; returns {name: [microseconds]}.");
}
