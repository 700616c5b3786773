// ContactSet: point contacts on named frames and the constraint projections they induce
// (paper Appendix A, eqs. 29-34), for any number k of contacts (3 rows each).
//
//   Js (3k x n)        support Jacobian (linear rows of the contact frames' Jacobians)
//   J̇s q̇ (3k)
//   Λs = (Js A⁻¹ Jsᵀ)⁺                                   (eq. 31)
//   J̄s = A⁻¹ Jsᵀ Λs                                     (eq. 31, 33)
//   Ns = I − J̄s Js                                      (eq. 34; on demand, for inspection)
//   Ψ  = Ns A⁻¹ = A⁻¹ − J̄s Js A⁻¹   constrained inverse inertia (symmetric; on demand: the
//                                    tick uses Ψ Uᵀ = A⁻¹Uᵀ − J̄s (U A⁻¹ Jsᵀ)ᵀ only)
//   All from solves against the model's Cholesky factor (A⁻¹Jsᵀ, A⁻¹Uᵀ, A⁻¹(b + g)), no A⁻¹.
//   Φ  = U Ns A⁻¹ (U Ns)ᵀ = U Ψ Uᵀ   (the actuated block of Ψ), and its pseudo-inverse Φ⁺
//   ŪNs = A⁻¹ (U Ns)ᵀ Φ⁺ = Ψ Uᵀ Φ⁺  dynamically consistent inverse of U Ns (eq. 33)
//   L* = I − U Ns ŪNs = I − Φ Φ⁺    torques that produce no acceleration (eq. 39)
//
// Reaction forces F_r are the forces the robot exerts on the environment (paper eq. 29:
// A q̈ + b + g + Jsᵀ F_r = Uᵀτ); the ground pushes on the robot with −F_r.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

#include "wbosc/control/pseudo_inverse.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/status.hpp"

namespace wbosc {

struct ContactSpec {
  std::string frame;                                   // a tracked frame of the RobotModel
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   // surface normal (world), pointing into the robot
  double friction = 0.8;                               // Coulomb coefficient μ
};

class ContactSet {
 public:
  // Thresholds of the pseudo-inverses (relative to the largest eigenvalue); see docs/equations.md.
  static constexpr double kSupportTolerance = 1e-10;
  static constexpr double kActuatedTolerance = 1e-8;

  ContactSet(const RobotModel& model, std::vector<ContactSpec> contacts);

  int numContacts() const { return static_cast<int>(specs_.size()); }
  int rows() const { return 3 * numContacts(); }
  int nv() const { return nv_; }
  int numActuated() const { return na_; }
  const std::vector<ContactSpec>& specs() const { return specs_; }
  std::vector<ContactSpec>& specs() { return specs_; }  // normals/friction may change per tick

  // Per tick, after model.update(): real-time safe.
  Status update(const RobotModel& model) noexcept;

  const Eigen::MatrixXd& supportJacobian() const { return Js_; }
  const Eigen::VectorXd& supportJdotQdot() const { return Jsdqd_; }
  const Eigen::MatrixXd& supportInertia() const { return lambda_s_.pinv(); }
  const Eigen::MatrixXd& supportJacobianBar() const { return Jbar_; }
  // Ψ (nv x nv). Not part of update(): computed on the first call after it, from the model's
  // A⁻¹ (RobotModel::massMatrixInverse(), itself on demand), so call it before the model's next
  // update (and while that model object is alive where it was). No allocation. The tick needs
  // only Ψ Uᵀ (below).
  const Eigen::MatrixXd& constrainedInverseInertia() const;
  // Ψ Uᵀ (nv x na): the actuated columns of Ψ, of the last update().
  const Eigen::MatrixXd& constrainedInverseInertiaActuated() const { return psiUt_; }
  const Eigen::MatrixXd& actuatedInverseInertia() const { return phi_; }
  const Eigen::MatrixXd& actuatedInverseInertiaPinv() const { return phi_pinv_.pinv(); }
  const Eigen::MatrixXd& actuationNullProjector() const { return Lstar_; }  // L*
  int supportRank() const { return lambda_s_.rank(); }
  int actuatedRank() const { return phi_pinv_.rank(); }
  SymmetricPseudoInverse::Method actuatedPinvMethod() const { return phi_pinv_.method(); }
  // c = J̄s J̇s q̇ + Ψ (b + g): with it, q̈ = Ψ Uᵀ τ − c (constrained forward dynamics).
  const Eigen::VectorXd& driftAcceleration() const { return drift_; }
  const Eigen::VectorXd& biasForces() const { return bg_; }  // b + g of the last update
  // F_r at τ = 0: Λs J̇s q̇ − J̄sᵀ (b + g) (3k), and (U J̄s)ᵀ (3k x na): F_r(τ) = (U J̄s)ᵀ τ + F_r(0)
  const Eigen::VectorXd& reactionForceBias() const { return reaction_bias_; }
  const Eigen::MatrixXd& actuatedJacobianBarT() const { return JbarAT_; }
  const Eigen::Vector3d& contactPosition(int i) const { return positions_[static_cast<std::size_t>(i)]; }

  // F_r = J̄sᵀ (Uᵀ τ − b − g) + Λs J̇s q̇  (eqs. 2, 6, 31), into out (size 3k), at the state of
  // the last update(). Real-time safe.
  void reactionForces(const RobotModel& model, const Eigen::Ref<const Eigen::VectorXd>& tau,
                      Eigen::Ref<Eigen::VectorXd> out) const noexcept;

  // Internal-force matrix W_int at the current contact positions (eqs. 7-10 generalised): one row
  // per pair (i < j), the tension/compression x̂_ijᵀ (f_i − f_j), x̂_ij = (p_i − p_j)/|p_i − p_j|;
  // k(k−1)/2 rows, positive values push the contacts apart. For two contacts this is S_t R_t Δ_t
  // exactly. Writes into w (k(k−1)/2 x 3k). Real-time safe.
  void internalForceMatrix(Eigen::Ref<Eigen::MatrixXd> w) const noexcept;
  // W_int of the last update() (k(k−1)/2 x 3k; empty for fewer than two contacts).
  const Eigen::MatrixXd& internalForces() const { return W_; }

  // Inspection (allocates): Ns (eq. 34) and ŪNs (eq. 33).
  Eigen::MatrixXd nullSpaceProjector() const;
  Eigen::MatrixXd dynamicallyConsistentInverseUNs() const;

 private:
  std::vector<ContactSpec> specs_;
  std::vector<int> frame_index_;
  int nv_ = 0, na_ = 0;
  Eigen::MatrixXd Js_, AinvJsT_, JsAinvJsT_, Jbar_, psiUt_, phi_, Lstar_, W_, null_hint_;
  Eigen::MatrixXd solves_;             // [A⁻¹Jsᵀ | A⁻¹Uᵀ | A⁻¹(b + g)] of the last update
  mutable Eigen::MatrixXd psi_;        // full Ψ, on demand (constrainedInverseInertia())
  mutable bool psi_current_ = false;
  const RobotModel* model_ = nullptr;  // the model of the last update (for Ψ on demand)
  Eigen::VectorXd Jsdqd_, drift_, bg_, tmp_rows_, tmp_nv_;
  Eigen::MatrixXd JbarAT_;          // (U J̄s)ᵀ (3k x na), contiguous for F_r(τ)
  Eigen::VectorXd reaction_bias_;   // e = Λs J̇s q̇ − J̄sᵀ (b + g): F_r(0)
  SymmetricPseudoInverse lambda_s_, phi_pinv_;
  std::vector<Eigen::Vector3d> positions_;
};

inline int numInternalForces(int contacts) { return contacts * (contacts - 1) / 2; }

}  // namespace wbosc
