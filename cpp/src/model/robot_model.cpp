// RobotModel on Pinocchio. This is the only translation unit of the library that includes
// Pinocchio headers (each such unit costs about a minute and 2.5 GB to compile).
#include "wbosc/model/robot_model.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <console_bridge/console.h>
#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>

#include "urdf_check.hpp"

namespace wbosc {

namespace pin = pinocchio;

namespace {

// w ← U⁻ᵀ D⁻¹ U⁻¹ w on the nv rows of a row-major workspace (leading dimension ld, n4 columns, a
// multiple of 4), for A = U D Uᵀ as Pinocchio's cholesky::decompose leaves it (column-major U
// with leading dimension ldu, D⁻¹) and each dof's parent dof (−1: the root).
inline __attribute__((always_inline)) void substituteRowsImpl(int nv, const int* parent, const double* U,
                                                              Eigen::Index ldu, const double* Dinv, double* w,
                                                              Eigen::Index ld, int n4) noexcept {
  auto axpy = [n4](double* __restrict dst, const double* __restrict src, double u) {
    for (int c = 0; c < n4; c += 4) {
      dst[c] -= u * src[c];
      dst[c + 1] -= u * src[c + 1];
      dst[c + 2] -= u * src[c + 2];
      dst[c + 3] -= u * src[c + 3];
    }
  };
  for (int j = nv - 1; j > 0; --j) {  // U⁻¹: row j is final once its descendants are done
    const double* wj = w + j * ld;
    for (int i = parent[j]; i >= 0; i = parent[i]) axpy(w + i * ld, wj, U[i + j * ldu]);
  }
  for (int i = 0; i < nv; ++i) {
    const double d = Dinv[i];
    double* wi = w + i * ld;
    for (int c = 0; c < n4; ++c) wi[c] *= d;
  }
  for (int j = 1; j < nv; ++j) {  // U⁻ᵀ: row j from its (final) ancestors
    double* wj = w + j * ld;
    for (int i = parent[j]; i >= 0; i = parent[i]) axpy(wj, w + i * ld, U[i + j * ldu]);
  }
}

using SubstituteRows = void (*)(int, const int*, const double*, Eigen::Index, const double*, double*, Eigen::Index,
                                int) noexcept;

void substituteRowsBaseline(int nv, const int* parent, const double* U, Eigen::Index ldu, const double* Dinv,
                            double* w, Eigen::Index ld, int n4) noexcept {
  substituteRowsImpl(nv, parent, U, ldu, Dinv, w, ld, n4);
}

// The same operations compiled for AVX2 (4 doubles a vector instead of SSE2's 2). Element-wise
// multiplications and subtractions only, and no fused multiply-add (not enabled by "avx2"): the
// same bits as the baseline build (tests/test_model_vs_pinocchio.py compares both).
#if defined(__GNUC__) && defined(__x86_64__)
#define WBOSC_HAVE_AVX2_PATH 1
__attribute__((target("avx2"))) void substituteRowsAvx2(int nv, const int* parent, const double* U,
                                                        Eigen::Index ldu, const double* Dinv, double* w,
                                                        Eigen::Index ld, int n4) noexcept {
  substituteRowsImpl(nv, parent, U, ldu, Dinv, w, ld, n4);
}
#endif

// Chosen when a model is built: AVX2 when the CPU has it, unless WBOSC_SIMD=baseline.
SubstituteRows chooseSubstituteRows() noexcept {
#ifdef WBOSC_HAVE_AVX2_PATH
  const char* env = std::getenv("WBOSC_SIMD");
  if (!(env && std::strcmp(env, "baseline") == 0) && __builtin_cpu_supports("avx2")) return &substituteRowsAvx2;
#endif
  return &substituteRowsBaseline;
}

}  // namespace

struct RobotModel::Impl {
  pin::Model model;
  pin::Data data;
  std::vector<std::string> actuated_names;
  std::vector<std::string> tracked_names;
  std::vector<pin::FrameIndex> tracked_ids;
  pin::FrameIndex base_frame = 0;
  double total_mass = 0.0;
  Eigen::VectorXd armature;
  std::vector<std::string> load_warnings;
  // per actuated joint: its first entry in q, and whether it is continuous ((cos, sin) in q)
  std::vector<int> joint_q_index;
  std::vector<bool> continuous;
  Eigen::VectorXd lower, upper;  // position limits per joint (−inf/+inf for a continuous joint)

  // state and results (sized at construction)
  Eigen::VectorXd q, v, a_zero, joint_pos;
  Eigen::MatrixXd A, Ainv;
  Eigen::VectorXd b, g;
  // A⁻¹ is not part of update(): massMatrixInverse() computes it from the factorisation on the
  // first call after an update (the tick's users solve against the factor instead)
  bool ainv_current = false;
  // solves against the factor (solveMassMatrix): each dof's parent dof (−1: the root), and a
  // row-major workspace so that the row operations of the sparse substitutions are contiguous
  std::vector<int> dof_parent;
  SubstituteRows substitute_rows = nullptr;  // the substitution's build for this CPU (solveMassMatrix)
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> solve_work;
  Eigen::Vector3d com, vcom, acom;
  Matrix3Xd Jcom;
  std::vector<Eigen::Vector3d> frame_pos;
  std::vector<Eigen::Matrix3d> frame_rot;
  std::vector<Matrix6Xd> frame_J;
  std::vector<Vector6d> frame_Jdqd;
  Eigen::Matrix3d base_rot = Eigen::Matrix3d::Identity();
  int last_error_index = -1;
  bool updated = false;
};

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

// urdfdom reports through console_bridge, which prints to stderr. While a model loads, its
// messages are captured instead, so that the caller gets them in the one exception message (and a
// file urdfdom complains about is refused even when it would load). The library does not link
// console_bridge itself (it comes with urdfdom, under Pinocchio's parser), so its two functions
// are looked up in this library's own dependencies; if they cannot be found, urdfdom prints as
// before and the checks below still decide.
class UrdfdomMessages : public console_bridge::OutputHandler {
 public:
  UrdfdomMessages() {
    static const Api api = lookup();
    api_ = &api;
    if (api_->use && api_->restore) api_->use(this);
  }
  ~UrdfdomMessages() override {
    if (api_->use && api_->restore) api_->restore();
  }
  UrdfdomMessages(const UrdfdomMessages&) = delete;
  UrdfdomMessages& operator=(const UrdfdomMessages&) = delete;
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR) {
      errors_ += (errors_.empty() ? "" : "; ") + text;
    } else if (level == console_bridge::CONSOLE_BRIDGE_LOG_WARN) {
      std::cerr << "urdfdom warning: " << text << std::endl;  // not ours to judge: passed on
    }
  }
  std::string errors() const {
    std::string e = errors_;
    std::replace(e.begin(), e.end(), '\n', ' ');
    return e;
  }

 private:
  struct Api {
    void (*use)(console_bridge::OutputHandler*) = nullptr;
    void (*restore)() = nullptr;
  };
  static Api lookup() {
    Api api;
    Dl_info self;
    if (!dladdr(reinterpret_cast<void*>(&fail), &self) || !self.dli_fname) return api;
    void* lib = dlopen(self.dli_fname, RTLD_LAZY | RTLD_NOLOAD);  // this library: its dependency tree
    if (!lib) return api;
    api.use = reinterpret_cast<void (*)(console_bridge::OutputHandler*)>(
        dlsym(lib, "_ZN14console_bridge16useOutputHandlerEPNS_13OutputHandlerE"));
    api.restore = reinterpret_cast<void (*)()>(dlsym(lib, "_ZN14console_bridge28restorePreviousOutputHandlerEv"));
    dlclose(lib);  // RTLD_NOLOAD: drops only the reference taken above
    return api;
  }
  const Api* api_ = nullptr;
  std::string errors_;
};

std::mutex& loadMutex() {  // console_bridge's handler is process-wide
  static std::mutex m;
  return m;
}

}  // namespace

RobotModel::RobotModel(const std::string& urdf_path, const RobotModelOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  std::vector<urdf_check::ImpossibleInertia> impossible;
  {
    std::ifstream f(urdf_path);
    if (!f.good()) fail("URDF file '" + urdf_path + "' cannot be opened (missing or unreadable)");
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string text = ss.str();
    if (text.find("<robot") == std::string::npos)
      fail("URDF file '" + urdf_path + "' is malformed: it has no <robot> element");
    // Our own reading first (urdf_check.hpp): what urdfdom would drop or accept silently.
    urdf_check::XmlElement root;
    try {
      root = urdf_check::parseXml(text);
    } catch (const std::invalid_argument& e) {
      fail("URDF file '" + urdf_path + "' is malformed XML: " + e.what());
    }
    if (const std::string problem = urdf_check::checkUrdf(root, impossible); !problem.empty())
      fail("URDF file '" + urdf_path + "': " + problem);
    if (!impossible.empty()) {
      // one line for the whole model: the first few links, then how many more
      std::string list;
      const std::size_t shown = std::min<std::size_t>(impossible.size(), 3);
      for (std::size_t k = 0; k < shown; ++k) list += (k ? "; " : "") + impossible[k].text;
      if (impossible.size() > shown) list += "; and " + std::to_string(impossible.size() - shown) + " more";
      const std::string what = "URDF file '" + urdf_path + "': " + std::to_string(impossible.size()) +
                               (impossible.size() == 1 ? " link has" : " links have") +
                               " a physically impossible inertia: " + list;
      if (options.strict) fail(what + " (refused: strict)");
      m.load_warnings.push_back(what + " (loaded; strict refuses it)");
    }
    std::lock_guard<std::mutex> lock(loadMutex());
    UrdfdomMessages messages;
    try {
      pin::urdf::buildModelFromXML(text, pin::JointModelFreeFlyer(), m.model);
    } catch (const std::exception& e) {
      std::string what = messages.errors().empty() ? std::string(e.what()) : messages.errors();
      std::replace(what.begin(), what.end(), '\n', ' ');
      fail("URDF file '" + urdf_path + "' is malformed: " + what);
    }
    if (!messages.errors().empty()) fail("URDF file '" + urdf_path + "' is malformed: " + messages.errors());
  }
  if (m.model.nv < 6 || m.model.njoints < 2) fail("URDF file '" + urdf_path + "' has no links");
  // Every joint after the free-flyer must have one velocity (revolute, prismatic, or continuous
  // with its (cos, sin) pair in q): the actuation matrix U selects the last nv - 6 velocities.
  const int na = m.model.nv - 6;
  m.lower.resize(na);
  m.upper.resize(na);
  for (pin::JointIndex j = 2; j < static_cast<pin::JointIndex>(m.model.njoints); ++j) {
    const auto& joint = m.model.joints[j];
    if (joint.nv() != 1 || joint.nq() > 2)
      fail("URDF file '" + urdf_path + "': joint '" + m.model.names[j] + "' has " + std::to_string(joint.nv()) +
           " degrees of freedom (" + joint.shortname() +
           "); only one-dof joints are supported (revolute, continuous, prismatic)");
    const int k = static_cast<int>(m.actuated_names.size());
    m.actuated_names.push_back(m.model.names[j]);
    m.joint_q_index.push_back(joint.idx_q());
    m.continuous.push_back(joint.nq() == 2);
    const double inf = std::numeric_limits<double>::infinity();
    m.lower[k] = joint.nq() == 2 ? -inf : m.model.lowerPositionLimit[joint.idx_q()];
    m.upper[k] = joint.nq() == 2 ? inf : m.model.upperPositionLimit[joint.idx_q()];
  }
  if (options.armature.size() != 0) {
    if (options.armature.size() != na)
      fail("armature has " + std::to_string(options.armature.size()) + " entries but the model has " +
           std::to_string(na) + " actuated joints");
    if (!options.armature.allFinite() || (options.armature.array() < 0.0).any())
      fail("armature must be finite and non-negative");
    m.model.armature.tail(na) = options.armature;
  }
  m.armature = m.model.armature.tail(na);
  m.data = pin::Data(m.model);
  // A link's inertia may be impossible (a negative principal moment) where the rigid body it is
  // part of (the links fixed to one another, one Pinocchio body per joint) is not: the body's is
  // what the dynamics use. A body with a negative moment is refused: it can make the mass
  // matrix indefinite in some configuration, so no single-configuration check below could clear it.
  for (pin::JointIndex j = 1; j < static_cast<pin::JointIndex>(m.model.njoints); ++j) {
    const Eigen::Vector3d p = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(
                                  m.model.inertias[j].inertia().matrix(), Eigen::EigenvaluesOnly).eigenvalues();
    if (!(p[0] < -(1e-9 * std::abs(p[2]) + urdf_check::kInertiaFloor))) continue;
    std::string links;
    for (const auto& bad : impossible) {
      if (!bad.negative_moment || !m.model.existFrame(bad.link)) continue;
      if (m.model.frames[m.model.getFrameId(bad.link)].parentJoint == j) links += (links.empty() ? "'" : ", '") + bad.link + "'";
    }
    fail("URDF file '" + urdf_path + "': " + (j == 1 ? std::string("the floating base") : "joint '" + m.model.names[j] + "'") +
         " moves a rigid body whose inertia has a negative principal moment (" + urdf_check::detail::fmt(p[0]) + ", " +
         urdf_check::detail::fmt(p[1]) + ", " + urdf_check::detail::fmt(p[2]) + " kg m^2" +
         (links.empty() ? std::string() : "; from link " + links) + "): the mass matrix can be indefinite");
  }
  // A joint that moves nothing with mass or inertia (a moving link without <inertial> whose
  // subtree is massless too, and no armature) makes the mass matrix singular: every update
  // would divide by zero. Refused here, naming the joint.
  {
    const Eigen::VectorXd q0 = pin::neutral(m.model);
    pin::crba(m.model, m.data, q0);
    m.data.M.triangularView<Eigen::StrictlyLower>() = m.data.M.transpose().triangularView<Eigen::StrictlyLower>();
    const double scale = m.data.M.diagonal().maxCoeff();
    pin::cholesky::decompose(m.model, m.data);
    // the factorisation runs from the last dof to the first and a zero pivot spoils only the
    // ancestors' pivots (NaN): the last joint with a bad pivot is the culprit
    for (auto j = static_cast<pin::JointIndex>(m.model.njoints - 1); j >= 1; --j) {
      const auto& joint = m.model.joints[j];
      for (int c = joint.idx_v(); c < joint.idx_v() + joint.nv(); ++c) {
        if (m.data.D[c] > 1e-12 * scale) continue;
        if (j == 1)
          fail("URDF file '" + urdf_path + "': the floating base moves nothing with mass or inertia along " +
               "or about one of its axes (the mass matrix is singular): the robot's links have no mass, or " +
               "only point masses on one line");
        fail("URDF file '" + urdf_path + "': joint '" + m.model.names[j] +
             "' moves nothing with mass or inertia about its axis (the mass matrix is singular): its subtree "
             "has no mass off the axis; give a link of it an <inertial>, or the joint an armature");
      }
    }
  }
  for (const auto& inertia : m.model.inertias) m.total_mass += inertia.mass();

  // The base frame is the root link's body frame.
  for (pin::FrameIndex i = 0; i < m.model.frames.size(); ++i) {
    if (m.model.frames[i].parentJoint == 1 && m.model.frames[i].type == pin::BODY) {
      m.base_frame = i;
      break;
    }
  }
  for (const auto& name : options.tracked_frames) {
    if (!m.model.existFrame(name)) {
      std::string known;
      for (const auto& f : m.model.frames)
        if (f.type == pin::BODY || f.type == pin::FIXED_JOINT) known += (known.empty() ? "" : ", ") + f.name;
      fail("unknown frame '" + name + "' in model '" + m.model.name + "' (known frames: " + known + ")");
    }
    m.tracked_names.push_back(name);
    m.tracked_ids.push_back(m.model.getFrameId(name));
  }

  const int nq = m.model.nq, nv = m.model.nv;
  const std::size_t nf = m.tracked_ids.size();
  m.q = pin::neutral(m.model);
  m.v = Eigen::VectorXd::Zero(nv);
  m.joint_pos = Eigen::VectorXd::Zero(na);
  m.a_zero = Eigen::VectorXd::Zero(nv);
  m.A = Eigen::MatrixXd::Zero(nv, nv);
  m.Ainv = Eigen::MatrixXd::Zero(nv, nv);
  m.dof_parent.assign(m.data.parents_fromRow.begin(), m.data.parents_fromRow.end());
  m.substitute_rows = chooseSubstituteRows();
  m.solve_work = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>::Zero(nv, 4 * nv + 8);
  m.b = Eigen::VectorXd::Zero(nv);
  m.g = Eigen::VectorXd::Zero(nv);
  m.com.setZero();
  m.vcom.setZero();
  m.acom.setZero();
  m.Jcom = Matrix3Xd::Zero(3, nv);
  m.frame_pos.assign(nf, Eigen::Vector3d::Zero());
  m.frame_rot.assign(nf, Eigen::Matrix3d::Identity());
  m.frame_J.assign(nf, Matrix6Xd::Zero(6, nv));
  m.frame_Jdqd.assign(nf, Vector6d::Zero());
  (void)nq;
  // once per process and text: a campaign or a controller build loads the same model many times
  static std::mutex warned_mutex;
  static std::set<std::string> warned;
  const std::lock_guard<std::mutex> lock(warned_mutex);
  for (const auto& w : m.load_warnings)
    if (warned.insert(w).second) std::cerr << "wbosc: warning: " << w << std::endl;
}

RobotModel::~RobotModel() = default;
RobotModel::RobotModel(RobotModel&&) noexcept = default;
RobotModel& RobotModel::operator=(RobotModel&&) noexcept = default;

const std::string& RobotModel::name() const { return impl_->model.name; }
int RobotModel::nq() const { return impl_->model.nq; }
int RobotModel::nv() const { return impl_->model.nv; }
int RobotModel::numActuated() const { return impl_->model.nv - 6; }
double RobotModel::totalMass() const { return impl_->total_mass; }
const std::vector<std::string>& RobotModel::actuatedJointNames() const { return impl_->actuated_names; }
Eigen::VectorXd RobotModel::jointLowerLimits() const { return impl_->lower; }
Eigen::VectorXd RobotModel::jointUpperLimits() const { return impl_->upper; }
Eigen::VectorXd RobotModel::jointEffortLimits() const { return impl_->model.effortLimit.tail(numActuated()); }
const Eigen::VectorXd& RobotModel::armature() const { return impl_->armature; }
const std::vector<std::string>& RobotModel::trackedFrames() const { return impl_->tracked_names; }

std::vector<std::string> RobotModel::allFrameNames() const {
  std::vector<std::string> out;
  for (const auto& f : impl_->model.frames)
    if (f.type == pin::BODY || f.type == pin::FIXED_JOINT) out.push_back(f.name);
  return out;
}

bool RobotModel::hasFrame(const std::string& frame) const {
  const auto& m = impl_->model;
  return m.existFrame(frame) && (m.frames[m.getFrameId(frame)].type == pin::BODY ||
                                 m.frames[m.getFrameId(frame)].type == pin::FIXED_JOINT);
}

int RobotModel::trackedFrameIndex(const std::string& frame) const {
  const auto& names = impl_->tracked_names;
  const auto it = std::find(names.begin(), names.end(), frame);
  if (it == names.end()) {
    std::string known;
    for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
    fail("frame '" + frame + "' is not tracked by this model (tracked: " + (known.empty() ? "none" : known) + ")" +
         (hasFrame(frame) ? "" : "; it is not a frame of model '" + name() + "' either"));
  }
  return static_cast<int>(it - names.begin());
}

Eigen::VectorXd RobotModel::neutralConfiguration() const { return pin::neutral(impl_->model); }
const std::vector<std::string>& RobotModel::loadWarnings() const { return impl_->load_warnings; }
const std::vector<bool>& RobotModel::continuousJoints() const { return impl_->continuous; }
int RobotModel::jointConfigurationIndex(int j) const { return impl_->joint_q_index.at(static_cast<std::size_t>(j)); }

void RobotModel::jointPositions(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Ref<Eigen::VectorXd> out) const noexcept {
  const Impl& m = *impl_;
  for (std::size_t j = 0; j < m.joint_q_index.size(); ++j) {
    const int i = m.joint_q_index[j];
    out[static_cast<Eigen::Index>(j)] = m.continuous[j] ? std::atan2(q[i + 1], q[i]) : q[i];
  }
}

void RobotModel::setJointPositions(const Eigen::Ref<const Eigen::VectorXd>& positions,
                                   Eigen::Ref<Eigen::VectorXd> q) const noexcept {
  const Impl& m = *impl_;
  for (std::size_t j = 0; j < m.joint_q_index.size(); ++j) {
    const int i = m.joint_q_index[j];
    const double x = positions[static_cast<Eigen::Index>(j)];
    if (m.continuous[j]) {
      q[i] = std::cos(x);
      q[i + 1] = std::sin(x);
    } else {
      q[i] = x;
    }
  }
}

Status RobotModel::setState(const Eigen::Ref<const Eigen::VectorXd>& q,
                            const Eigen::Ref<const Eigen::VectorXd>& v) noexcept {
  Impl& m = *impl_;
  m.last_error_index = -1;
  if (q.size() != m.model.nq) return Status::kWrongSize;
  if (v.size() != m.model.nv) return Status::kWrongSize;
  for (Eigen::Index i = 0; i < q.size(); ++i)
    if (!std::isfinite(q[i])) { m.last_error_index = static_cast<int>(i); return Status::kNonFiniteInput; }
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) { m.last_error_index = static_cast<int>(m.model.nq + i); return Status::kNonFiniteInput; }
  const double qn = q.segment<4>(3).stableNorm();  // norm() overflows beyond 1e154 (to a zero quaternion)
  if (qn < 1e-6) { m.last_error_index = 3; return Status::kBadQuaternion; }
  for (std::size_t j = 0; j < m.joint_q_index.size(); ++j) {
    const int i = m.joint_q_index[j];
    if (m.continuous[j] && !(q.segment<2>(i).stableNorm() >= 1e-6)) { m.last_error_index = i; return Status::kBadJointAngle; }
  }
  m.q = q;
  m.q.segment<4>(3) /= qn;
  for (std::size_t j = 0; j < m.joint_q_index.size(); ++j)
    if (m.continuous[j]) m.q.segment<2>(m.joint_q_index[j]) /= m.q.segment<2>(m.joint_q_index[j]).stableNorm();
  m.v = v;
  jointPositions(m.q, m.joint_pos);
  return Status::kOk;
}

void RobotModel::computeKinematics() noexcept {
  Impl& m = *impl_;
  // One pass over the tree for everything geometric: the CRBA in the world convention. Its
  // forward pass gives the placements and the joint Jacobians data.J (world frame, as
  // computeJointJacobians would), its backward pass the mass matrix, the composite inertias
  // (whose root gives the CoM) and the centroidal momentum matrix Ag, whose linear rows are the
  // linear momentum M_total v_com: Jcom = Ag_lin / M_total. (Before: forwardKinematics,
  // centerOfMass, jacobianCenterOfMass and the CRBA, four passes.)
  pin::crba(m.model, m.data, m.q, pin::Convention::WORLD);
  // Body velocities and bias accelerations (q̈ = 0) from the joint Jacobians, in the world frame
  // (spatial vectors at the world origin): ov_i = ov_λ + J_i q̇_i, oa_i = oa_λ + ov_i × J_i q̇_i
  // (the joint's motion subspace moves with body i). Stored in the local frames as
  // forwardKinematics(q, v, 0) would (v_i = ⁱX_o ov_i; the same for a spatial acceleration):
  // RNEA's forward pass, for computeNonlinearEffects, and the frames' J̇q̇ below.
  const int nj = static_cast<int>(m.model.njoints);
  for (int i = 1; i < nj; ++i) {
    const auto& joint = m.model.joints[static_cast<std::size_t>(i)];
    pin::Motion vJ = pin::Motion::Zero();
    for (int c = joint.idx_v(); c < joint.idx_v() + joint.nv(); ++c) vJ.toVector() += m.data.J.col(c) * m.v[c];
    const pin::JointIndex parent = m.model.parents[static_cast<std::size_t>(i)];
    pin::Motion& ov = m.data.ov[static_cast<std::size_t>(i)];
    pin::Motion& oa = m.data.oa[static_cast<std::size_t>(i)];
    if (parent > 0) {
      ov = m.data.ov[parent] + vJ;
      oa = m.data.oa[parent] + ov.cross(vJ);
    } else {
      ov = vJ;
      oa = ov.cross(vJ);
    }
    const pin::SE3& oMi = m.data.oMi[static_cast<std::size_t>(i)];
    m.data.v[static_cast<std::size_t>(i)] = oMi.actInv(ov);
    m.data.a[static_cast<std::size_t>(i)] = oMi.actInv(oa);
  }
  for (std::size_t k = 0; k < m.tracked_ids.size(); ++k) {
    const pin::SE3& oMf = pin::updateFramePlacement(m.model, m.data, m.tracked_ids[k]);
    m.frame_pos[k] = oMf.translation();
    m.frame_rot[k] = oMf.rotation();
    const pin::Motion acc = pin::getFrameClassicalAcceleration(m.model, m.data, m.tracked_ids[k], pin::LOCAL_WORLD_ALIGNED);
    m.frame_Jdqd[k].head<3>() = acc.linear();
    m.frame_Jdqd[k].tail<3>() = acc.angular();
    m.frame_J[k].setZero();
    pin::getFrameJacobian(m.model, m.data, m.tracked_ids[k], pin::LOCAL_WORLD_ALIGNED, m.frame_J[k]);
  }
  m.base_rot = pin::updateFramePlacement(m.model, m.data, m.base_frame).rotation();
  m.com = m.data.com[0];
  m.Jcom.noalias() = (1.0 / m.total_mass) * m.data.Ag.topRows<3>();
  m.vcom.noalias() = m.Jcom * m.v;
}

void RobotModel::computeMassMatrix() noexcept {
  Impl& m = *impl_;
  // (the CRBA ran with the kinematics: its upper triangle, armature included, is data.M)
  m.A.triangularView<Eigen::Upper>() = m.data.M.triangularView<Eigen::Upper>();
  m.A.triangularView<Eigen::StrictlyLower>() = m.data.M.transpose().triangularView<Eigen::StrictlyLower>();
}

void RobotModel::computeNonlinearEffects() noexcept {
  Impl& m = *impl_;
  // Generalized gravity is the gradient of the potential M_total g z_com: g = Jcomᵀ (−M_total g⃗).
  // Exact for any tree, and free given the CoM Jacobian from computeKinematics() (one RNEA saved).
  m.g.noalias() = m.Jcom.transpose() * (-m.total_mass * m.model.gravity.linear());
  // Coriolis/centrifugal b = RNEA(q, v, q̈ = 0) without gravity. computeKinematics() already ran
  // RNEA's forward pass (forwardKinematics to second order with q̈ = 0 gives each body's velocity
  // v_i and bias acceleration a_i) and filled the joint Jacobians, so only the backward pass is
  // left: body forces f_i = I_i a_i + v_i ×* I_i v_i in the world frame, summed over subtrees,
  // projected on each joint's world-frame motion subspace (b_k = J_kᵀ Σ f). Same b as
  // pin::nonLinearEffects − g, without repeating the forward pass (test_model_crosscheck).
  const int nj = static_cast<int>(m.model.njoints);
  for (int i = 1; i < nj; ++i) {
    const pin::Inertia& I = m.model.inertias[static_cast<std::size_t>(i)];
    const pin::Motion& vi = m.data.v[static_cast<std::size_t>(i)];
    const pin::Force f = I * m.data.a[static_cast<std::size_t>(i)] + vi.cross(I * vi);
    m.data.of[static_cast<std::size_t>(i)] = m.data.oMi[static_cast<std::size_t>(i)].act(f);
  }
  for (int i = nj - 1; i >= 1; --i) {
    const auto& joint = m.model.joints[static_cast<std::size_t>(i)];
    const pin::Force& fi = m.data.of[static_cast<std::size_t>(i)];
    for (int c = joint.idx_v(); c < joint.idx_v() + joint.nv(); ++c)
      m.b[c] = m.data.J.col(c).dot(fi.toVector());
    const pin::JointIndex parent = m.model.parents[static_cast<std::size_t>(i)];
    if (parent > 0) m.data.of[parent] += fi;
  }
  // The root's summed force is the rate of change of the whole robot's momentum at q̈ = 0
  // (no gravity in it): its linear part is M_total times the CoM's acceleration, J̇com q̇.
  m.acom = m.data.of[1].linear() / m.total_mass;
}

void RobotModel::computeInverse() noexcept {
  Impl& m = *impl_;
  pin::cholesky::decompose(m.model, m.data);
  m.ainv_current = false;
}

void RobotModel::solveMassMatrix(Eigen::Ref<Eigen::MatrixXd> x) const noexcept {
  Impl& m = *impl_;
  const int nv = m.model.nv;
  const Eigen::Index cols = x.cols();
  if (x.rows() != nv || cols == 0) return;
  if (cols > m.solve_work.cols()) {  // beyond the workspace: Pinocchio's own solve, column by column
    pin::cholesky::solve(m.model, m.data, x);
    return;
  }
  // A = U D Uᵀ with U unit upper triangular and U(i, j) ≠ 0 only for i an ancestor of j (dofs
  // in depth-first order: a descendant has the higher index). x ← U⁻ᵀ D⁻¹ U⁻¹ x by sparse
  // substitution along each dof's ancestor chain, all right-hand sides at once: the same
  // operations as pinocchio::cholesky::solve per column, without its per-segment overhead.
  const Eigen::MatrixXd& U = m.data.U;
  const int n = static_cast<int>(cols);
  // the row operations run over a multiple of 4 columns (the workspace's width is one; the
  // padding columns hold finite leftovers, are independent of the others and never read back):
  // fixed-length inner loops the compiler unrolls and vectorises
  const int n4 = (n + 3) & ~3;
  double* w = m.solve_work.data();
  const Eigen::Index ld = m.solve_work.cols();
  double* xd = x.data();
  const Eigen::Index ldx = x.outerStride();
  for (int c = 0; c < n; ++c)
    for (int i = 0; i < nv; ++i) w[i * ld + c] = xd[i + c * ldx];
  m.substitute_rows(nv, m.dof_parent.data(), U.data(), U.outerStride(), m.data.Dinv.data(), w, ld, n4);
  for (int c = 0; c < n; ++c)
    for (int i = 0; i < nv; ++i) xd[i + c * ldx] = w[i * ld + c];
}

void RobotModel::massMatrixInverseActuatedColumns(Eigen::Ref<Eigen::MatrixXd> out) const noexcept {
  const Impl& m = *impl_;
  const int na = m.model.nv - 6;
  out.setZero();
  out.bottomRows(na).setIdentity();
  solveMassMatrix(out);
}

void RobotModel::computeDynamicsFloor() noexcept {
  Impl& m = *impl_;
  pin::crba(m.model, m.data, m.q);
  pin::nonLinearEffects(m.model, m.data, m.q, m.v);
  pin::computeJointJacobians(m.model, m.data, m.q);
  pin::cholesky::decompose(m.model, m.data);
  m.ainv_current = false;  // (the factor is of the same state; a later A⁻¹ comes from it)
}

Status RobotModel::update(const Eigen::Ref<const Eigen::VectorXd>& q,
                          const Eigen::Ref<const Eigen::VectorXd>& v) noexcept {
  const Status s = setState(q, v);
  if (s != Status::kOk) return s;
  computeKinematics();
  computeMassMatrix();
  computeNonlinearEffects();
  computeInverse();
  // A finite but huge state (a position of 1e308, a velocity whose square overflows) gives
  // non-finite results: an error, and no results until the next good update.
  if (!resultsFinite()) {
    impl_->updated = false;
    impl_->last_error_index = -1;
    return Status::kNonFiniteInput;
  }
  impl_->updated = true;
  return Status::kOk;
}

namespace {
// Σ 0·x over the entries: exactly 0 when every entry is finite, NaN otherwise (0·inf and 0·NaN
// are NaN). One vectorised pass without branches, instead of one early-exit scan per matrix.
template <typename Derived>
double zeroIfFinite(const Eigen::DenseBase<Derived>& x) {
  return (x.derived().array() * 0.0).sum();
}
}  // namespace

bool RobotModel::resultsFinite() const noexcept {
  const Impl& m = *impl_;
  // (the factor instead of A⁻¹: A, U and D⁻¹ finite make every solve finite)
  double z = zeroIfFinite(m.A) + zeroIfFinite(m.data.Dinv) + zeroIfFinite(m.data.U) + zeroIfFinite(m.b) + zeroIfFinite(m.g) +
             zeroIfFinite(m.com) + zeroIfFinite(m.vcom) + zeroIfFinite(m.acom) + zeroIfFinite(m.Jcom) +
             zeroIfFinite(m.base_rot);
  for (std::size_t k = 0; k < m.tracked_ids.size(); ++k)
    z += zeroIfFinite(m.frame_pos[k]) + zeroIfFinite(m.frame_rot[k]) + zeroIfFinite(m.frame_J[k]) +
         zeroIfFinite(m.frame_Jdqd[k]);
  return z == 0.0;
}

int RobotModel::lastErrorIndex() const { return impl_->last_error_index; }
bool RobotModel::updated() const { return impl_->updated; }
const Eigen::VectorXd& RobotModel::q() const { return impl_->q; }
const Eigen::VectorXd& RobotModel::v() const { return impl_->v; }
const Eigen::VectorXd& RobotModel::jointPositions() const { return impl_->joint_pos; }
const Eigen::MatrixXd& RobotModel::massMatrix() const { return impl_->A; }
const Eigen::MatrixXd& RobotModel::massMatrixInverse() const {
  Impl& m = *impl_;
  if (!m.ainv_current && m.updated) {
    pin::cholesky::computeMinv(m.model, m.data, m.Ainv);
    m.ainv_current = true;
  }
  return m.Ainv;
}
const Eigen::VectorXd& RobotModel::coriolis() const { return impl_->b; }
const Eigen::VectorXd& RobotModel::gravity() const { return impl_->g; }
const Eigen::Vector3d& RobotModel::comPosition() const { return impl_->com; }
const Eigen::Vector3d& RobotModel::comVelocity() const { return impl_->vcom; }
const Matrix3Xd& RobotModel::comJacobian() const { return impl_->Jcom; }
const Eigen::Vector3d& RobotModel::comJdotQdot() const { return impl_->acom; }
const Eigen::Vector3d& RobotModel::framePosition(int k) const { return impl_->frame_pos[static_cast<std::size_t>(k)]; }
const Eigen::Matrix3d& RobotModel::frameRotation(int k) const { return impl_->frame_rot[static_cast<std::size_t>(k)]; }
const Matrix6Xd& RobotModel::frameJacobian(int k) const { return impl_->frame_J[static_cast<std::size_t>(k)]; }
const Vector6d& RobotModel::frameJdotQdot(int k) const { return impl_->frame_Jdqd[static_cast<std::size_t>(k)]; }
const Eigen::Matrix3d& RobotModel::baseRotation() const { return impl_->base_rot; }

std::unique_ptr<RobotModel> loadRobotModel(const std::string& urdf_path, const RobotModelOptions& options,
                                           const std::vector<std::string>& sources) {
  try {
    return std::make_unique<RobotModel>(urdf_path, options);
  } catch (const std::invalid_argument& e) {
    // the constructor's message for a tracked frame the model lacks starts "unknown frame '<name>'"
    const std::string what = e.what();
    for (std::size_t i = 0; i < std::min(sources.size(), options.tracked_frames.size()); ++i)
      if (what.rfind("unknown frame '" + options.tracked_frames[i] + "'", 0) == 0) fail(sources[i] + ": " + what);
    throw;
  }
}

}  // namespace wbosc
