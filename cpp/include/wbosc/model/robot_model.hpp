// RobotModel: the floating-base rigid-body model of any robot described by a URDF.
//
// Built once from a URDF (the root link becomes a free-flyer base), it computes on every
// update(q, v), with all memory allocated at construction:
//   A   mass matrix (nv x nv, reflected rotor inertia added on the actuated diagonal as armature)
//   the sparse (tree-structured) Cholesky factorisation A = U D Uᵀ (Pinocchio's), for solves
//   against A (solveMassMatrix); A⁻¹ itself only on demand (massMatrixInverse())
//   b   Coriolis/centrifugal vector, g gravity vector (A q̈ + b + g = Uᵀτ + Jᵀf, paper eq. 28)
//   the CoM position, velocity, Jacobian and J̇q̇
//   for each tracked frame: position, rotation, 6 x nv Jacobian and 6-vector J̇q̇.
//
// Conventions (Pinocchio's): q = [base position (world), base quaternion (x, y, z, w), joints],
// v = [base linear velocity (base frame), base angular velocity (base frame), joint rates].
// Every actuated joint has one velocity; its configuration is one entry (a revolute joint's angle
// in rad, a prismatic joint's displacement in m) or, for a continuous joint (URDF "continuous",
// Pinocchio's unbounded revolute), two entries (cos θ, sin θ). So nq = 7 + na + (number of
// continuous joints), and q's joint part is not the joint angles in general: jointPositions()
// gives one angle per joint (atan2 of the pair for a continuous joint), setJointPositions() writes them.
// Frame Jacobians are expressed in the world-aligned frame at the frame origin: rows 0-2 give
// the origin's linear velocity in world coordinates, rows 3-5 the angular velocity in world
// coordinates. J̇q̇ is the matching classical acceleration at q̈ = 0 (so that a = J q̈ + J̇q̇).
//
// Nothing here knows Hume. Pinocchio is an implementation detail (pimpl): this header needs Eigen only.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "wbosc/status.hpp"

namespace wbosc {

using Matrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Matrix3Xd = Eigen::Matrix<double, 3, Eigen::Dynamic>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

struct RobotModelOptions {
  // Frames (URDF link names) whose placement, Jacobian and J̇q̇ every update computes.
  std::vector<std::string> tracked_frames;
  // Reflected rotor inertia of each actuated joint (kg·m²), in joint order; empty = none.
  Eigen::VectorXd armature;
  // Refuse links whose inertia no body can have (principal moments breaking the triangle
  // inequality, or mass 0 with a non-zero inertia). Default: load them, with one warning line.
  bool strict = false;
};

class RobotModel {
 public:
  // Throws std::invalid_argument with a one-line message naming the problem (missing file,
  // malformed URDF, a link or joint the load checks refuse, unknown frame, wrong armature size).
  // Construction is the only place that throws. Load checks (docs/model.md): masses finite and
  // not negative; inertias finite and positive semi-definite (zero-mass links and point masses
  // load); origins, axes and limits finite (axes of non-zero length, lower <= upper); link and
  // joint names present and unique; joints between existing links forming one tree, each moving
  // joint one-dof (revolute, continuous, prismatic); the joint-space mass matrix positive
  // definite at the neutral configuration (else the joint whose subtree has no mass or inertia
  // about its axis is named). Physically impossible inertias (see RobotModelOptions::strict) are
  // written as one line "wbosc: warning: ..." to stderr and kept in loadWarnings(), or refused
  // when strict. urdfdom's own errors are captured into the exception (not printed).
  explicit RobotModel(const std::string& urdf_path, const RobotModelOptions& options = {});
  ~RobotModel();
  RobotModel(RobotModel&&) noexcept;
  RobotModel& operator=(RobotModel&&) noexcept;
  RobotModel(const RobotModel&) = delete;
  RobotModel& operator=(const RobotModel&) = delete;

  // ---- structure
  const std::string& name() const;
  int nq() const;
  int nv() const;
  int numActuated() const;  // nv - 6
  double totalMass() const;
  const std::vector<std::string>& actuatedJointNames() const;
  Eigen::VectorXd jointLowerLimits() const;
  Eigen::VectorXd jointUpperLimits() const;
  Eigen::VectorXd jointEffortLimits() const;
  const Eigen::VectorXd& armature() const;
  std::vector<std::string> allFrameNames() const;
  const std::vector<std::string>& trackedFrames() const;
  // Index into the tracked frames; throws std::invalid_argument for an untracked name.
  int trackedFrameIndex(const std::string& frame) const;
  // A frame (URDF link or fixed joint) of the model, tracked or not.
  bool hasFrame(const std::string& frame) const;
  // Neutral configuration: base at the origin with identity orientation, joints at zero.
  Eigen::VectorXd neutralConfiguration() const;
  // The warning lines of the load (empty, or the one line about impossible inertias).
  const std::vector<std::string>& loadWarnings() const;

  // ---- joint coordinates (one per actuated joint, in actuatedJointNames() order)
  // True for a continuous joint (two configuration entries, cos θ and sin θ; no position limits:
  // jointLowerLimits/jointUpperLimits are −inf/+inf for it).
  const std::vector<bool>& continuousJoints() const;
  // Index of joint j's (first) entry in q.
  int jointConfigurationIndex(int j) const;
  // The joint angles (rad) or displacements (m) of configuration q into `out` (size na): the q
  // entry, or atan2(sin, cos) in (−π, π] for a continuous joint. No allocation, never throws;
  // sizes must be nq and na (unchecked beyond an assert).
  void jointPositions(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Ref<Eigen::VectorXd> out) const noexcept;
  // Writes joint positions (size na) into q's joint part (size nq): (cos θ, sin θ) for a continuous joint.
  void setJointPositions(const Eigen::Ref<const Eigen::VectorXd>& positions, Eigen::Ref<Eigen::VectorXd> q) const noexcept;

  // ---- per tick: real-time safe (no allocation, no exceptions, bounded work)
  // On a non-finite entry, a wrong size, a zero quaternion or a zero (cos, sin) pair of a
  // continuous joint, returns an error status and leaves the previous results untouched. A
  // non-unit quaternion and a non-unit (cos, sin) pair are normalised. A finite state whose
  // results are not finite (overflow: e.g. a position of 1e308) returns kNonFiniteInput with
  // lastErrorIndex() −1, and the model counts as not updated until the next good update.
  Status update(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v) noexcept;
  // Index of the offending entry of the last failed update (-1 if none).
  int lastErrorIndex() const;
  bool updated() const;
  // All results of the last update finite (update() checks it).
  bool resultsFinite() const noexcept;

  // The parts of update(), in the order update() runs them; public for benchmarks and for
  // callers that need only some of them (each assumes the previous ones ran on this state).
  Status setState(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& v) noexcept;
  void computeKinematics() noexcept;       // CRBA (world convention; placements, joint Jacobians, CoM,
                                           // mass matrix) + body velocities and bias accelerations (q̈ = 0),
                                           // frame placements, Jacobians and J̇q̇, CoM velocity and Jacobian
  void computeMassMatrix() noexcept;       // A: the CRBA's upper triangle (armature included), symmetrised
  void computeNonlinearEffects() noexcept; // b (RNEA's backward pass), g (from the CoM Jacobian), CoM J̇q̇
  void computeInverse() noexcept;          // sparse Cholesky factorisation of A (A⁻¹ only on demand)
  // Benchmark reference ("dynamics floor"): Pinocchio's CRBA + nonlinear effects + joint
  // Jacobians + the Cholesky factorisation of A at the current state, nothing else.
  void computeDynamicsFloor() noexcept;

  // ---- results of the last successful update
  const Eigen::VectorXd& q() const;
  const Eigen::VectorXd& v() const;
  // The joint positions of q() (see jointPositions(q, out)).
  const Eigen::VectorXd& jointPositions() const;
  const Eigen::MatrixXd& massMatrix() const;
  // A⁻¹ (nv x nv), computed from the factorisation on the first call after an update (then kept
  // until the next update): not part of update(), which the tick's own users do not need (they
  // solve against the factor). No allocation; not safe to call from two threads at once.
  const Eigen::MatrixXd& massMatrixInverse() const;
  // x ← A⁻¹ x in place (x: nv rows, any number of columns), with the factorisation of the last
  // successful update: O(nv · depth) per column on the tree's sparsity. No allocation; x must
  // have nv rows (else it is left unchanged).
  void solveMassMatrix(Eigen::Ref<Eigen::MatrixXd> x) const noexcept;
  // The actuated columns of A⁻¹, A⁻¹ Uᵀ (nv x na, U = [0 I] selects the actuated velocities),
  // into out. No allocation.
  void massMatrixInverseActuatedColumns(Eigen::Ref<Eigen::MatrixXd> out) const noexcept;
  const Eigen::VectorXd& coriolis() const;
  const Eigen::VectorXd& gravity() const;
  const Eigen::Vector3d& comPosition() const;
  const Eigen::Vector3d& comVelocity() const;
  const Matrix3Xd& comJacobian() const;
  const Eigen::Vector3d& comJdotQdot() const;
  const Eigen::Vector3d& framePosition(int tracked_index) const;
  const Eigen::Matrix3d& frameRotation(int tracked_index) const;
  const Matrix6Xd& frameJacobian(int tracked_index) const;
  const Vector6d& frameJdotQdot(int tracked_index) const;
  // Base (root link) orientation as a rotation matrix, world from base.
  const Eigen::Matrix3d& baseRotation() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// RobotModel(urdf_path, options), with a tracked frame the model does not have refused naming
// the option that gave it: `sources[i]` (e.g. "WalkingOptions.left_foot") for
// options.tracked_frames[i] prefixes the message. Other load errors pass unchanged.
std::unique_ptr<RobotModel> loadRobotModel(const std::string& urdf_path, const RobotModelOptions& options,
                                           const std::vector<std::string>& sources);

}  // namespace wbosc
