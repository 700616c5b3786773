// ContactForceQp: the contact-force solver of the paper's method 2 (Sec. III, eq. 11/41): a small
// QP over the reaction forces with friction pyramids and normal-force bounds, whose solution
// F_r,ref is projected into the internal-force reference F_int,ref = W_int F_r,ref.
//
// Formulation (docs/equations.md, "Method 2"). The tasks' commanded accelerations fix the net
// wrench the contacts must apply (the floating-base / centroidal rows of A q̈ + b + g + Jsᵀ F_r =
// Uᵀτ with q̈ the accelerations the task torques command). For point contacts the reaction forces
// with that net wrench are exactly F_r = F_⊥ + W⁺ x: F_⊥ the reaction forces of the task torques
// without their internal component (the same F_⊥ method 1 uses) and W⁺ = Wᵀ(W Wᵀ)⁺ the
// internal-force directions (pairs of equal and opposite forces along the lines between contacts,
// no net force or moment). The QP eliminates that equality constraint by this parametrisation
// (null-space method) and solves over x ∈ R^{n_int} (N):
//   min_x  Σ_c ‖f_t,c‖² / μ_c² + ε ‖x‖²          f_c = −(F_⊥ + W⁺x)_c: ground force on the robot
//   s.t.   d_jᵀ f_t,c ≤ μ_c cos(π/m) n_cᵀ f_c      j = 1..m facets (pyramid inscribed in the cone)
//          f_min ≤ n_cᵀ f_c ≤ f_max                 normal-force bounds (N)
// f_t,c = (I − n nᵀ) f_c. The cost is the friction use of each contact per unit normal load,
// squared: the quadratic counterpart of method 1's max-min cone margin. F_int,ref = W F_r,ref = x.
// Why this rather than [16]'s QP over F_r with the full dynamics as equality: inside WBOSC the
// task accelerations are already decided by the prioritized projections, and the internal forces
// are the only freedom left in F_r; a QP over all 3k force components would carry the same
// answer with 6 (rank-deficient for two point contacts) equalities more.
//
// Solver: eiquadprog's EiquadprogFast (Goldfarb-Idnani dual active set, from the eiquadprog wheel
// of PyPI), sized at construction. solve() allocates nothing, throws nothing; a failed, infeasible
// or non-finite solve returns a Status other than kOptimal and leaves x unspecified (the
// controller then falls back to method 1, see WboscController).
#pragma once

#include <Eigen/Core>

#include <memory>
#include <vector>

#include "wbosc/control/contact_set.hpp"

namespace eiquadprog {
namespace solvers {
class EiquadprogFast;
}
}  // namespace eiquadprog

namespace wbosc {

struct ContactForceQpOptions {
  int friction_facets = 4;           // m ≥ 3: facets of each friction pyramid (inscribed)
  double min_normal_force = 1.0;     // f_min (N), per contact
  double max_normal_force = 1000.0;  // f_max (N), per contact
  double regularization = 1e-6;      // ε (dimensionless, relative to the friction-use cost)
  int max_iterations = 100;          // active-set iterations (the problem has (m + 2) k constraints)
};

class ContactForceQp {
 public:
  enum class Status { kOptimal = 0, kInfeasible, kMaxIterations, kFailed, kNonFinite, kNotRun };

  // k contacts, n_int = k(k−1)/2 internal forces. Throws std::invalid_argument on bad options.
  ContactForceQp(int contacts, ContactForceQpOptions options = {});
  ~ContactForceQp();
  ContactForceQp(ContactForceQp&&) noexcept;
  ContactForceQp& operator=(ContactForceQp&&) noexcept;

  // f_perp: F_⊥ (3k, robot on environment), w_pinv_t: W⁺ (3k x n_int). Real-time safe.
  Status solve(const std::vector<ContactSpec>& contacts, const Eigen::VectorXd& f_perp,
               const Eigen::MatrixXd& w_pinv_t) noexcept;

  const Eigen::VectorXd& internalForces() const { return x_; }        // x = F_int,ref (N)
  const Eigen::VectorXd& reactionForces() const { return f_ref_; }    // F_r,ref = F_⊥ + W⁺x (N)
  int iterations() const { return iterations_; }
  Status status() const { return status_; }
  const ContactForceQpOptions& options() const { return opt_; }
  int numConstraints() const { return static_cast<int>(ci0_.size()); }

 private:
  ContactForceQpOptions opt_;
  int k_ = 0, n_ = 0;
  std::unique_ptr<eiquadprog::solvers::EiquadprogFast> solver_;
  Eigen::MatrixXd H_, CE_, CI_, Bc_;
  Eigen::VectorXd g_, ce0_, ci0_, x_, f_ref_;
  int iterations_ = 0;
  Status status_ = Status::kNotRun;
};

const char* toString(ContactForceQp::Status s);

// Facet j (0..facets−1) of the friction pyramid inscribed in the cone of Coulomb coefficient mu
// about the unit surface normal n: a_j = μ cos(π/m) n − (cos(2πj/m) t₁ + sin(2πj/m) t₂), with t₁ ⟂ n
// from the world axis least aligned with n and t₂ = n × t₁. A force f is inside the pyramid iff
// a_jᵀ f ≥ 0 for every j. Real-time safe.
Eigen::Vector3d frictionPyramidFacet(const Eigen::Vector3d& n, double mu, int facets, int j) noexcept;

// Method 1 (Sec. IV-B, statics): the internal forces x (n_int, N; in: the start of the search) that
// maximise the smallest friction-cone margin min_c (μ_c f_n,c − |f_t,c|) of the ground forces
// −(F_⊥ + W⁺x); golden-section search per coordinate, bounded work. Real-time safe.
void staticsInternalForces(const std::vector<ContactSpec>& contacts, const Eigen::VectorXd& f_perp,
                           const Eigen::MatrixXd& w_pinv_t, Eigen::VectorXd& x) noexcept;

}  // namespace wbosc
