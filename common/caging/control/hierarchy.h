// The strict-priority task hierarchy of paper Section 5 as a hierarchical quadratic program (HQP), dynamically
// consistent. docs/mathematics.md, section 5, derives it; this header says what it guarantees.
//
// With the team's inertia M (diagonal, see robot_model.h) and the world-frame wrench F, a task row satisfies
// eddot = J M^{-1} F + drift. In the coordinates z = M^{-1/2} F a row is a^T z + drift with a = M^{-1/2} J^T, and
// |z|^2 = F^T M^{-1} F is the kinetic metric of the paper's weighted inverse (eq. 29).
//
// Levels are added from the highest priority down. Each one minimises its own violation over the solutions that
// keep every higher level exactly at the optimum it reached:
//   - an equality level (rows J, targets t):  min |A z - t|^2 (+ the damping terms below);
//   - an inequality level (eddot_j >= b_j):    min |w|^2 subject to A z + w >= b, i.e. the least squares of the
//                                              shortfalls max(0, b_j - eddot_j);
//   - an identity level (J = I on every coordinate): min |M^{1/2}(qddot - target)|^2, the closest acceleration in
//     the kinetic metric.
// What a level reached is then kept by every lower level: an equality level's rows keep their accelerations (they
// become equality constraints, an orthonormal basis of locked directions); an inequality level's rows keep at
// least what they got, eddot_j >= b_j - w_j* (inequality constraints; a row left short, w_j* > 0, can only be met
// with equality, and is locked). Each level is one convex QP over those constraints, solved exactly by a primal
// active-set method of least-squares type: the working set (the higher constraints held as equalities, and for an
// inequality level the rows that are short) is carried from iterate to iterate, and every iterate satisfies every
// higher constraint, so that even a solve cut off by its iteration bound never gives a higher level less than its
// optimum. The optimum of each level is unique in what it is measured by (the achieved accelerations of an equality
// level's rows, the shortfalls of an inequality level), whatever the rank of the level or of the stack.
//
// Damping only where needed: a row whose part left free by the higher levels (the locked directions and the higher
// constraints the level's solve holds at their bound) and by the earlier rows of its level, relative to its own
// norm, is s < damping, is damped along that free part with a Tikhonov weight mu = |a| sqrt(damping^2 - s^2).
// Alone, such a row gets the fraction s^2 / damping^2 of what it lacks, with a step of at most
// |residual| / (damping |a|); a row with s >= damping gets exactly its target. A row with
// s < rank_tolerance adds no direction (it depends on higher rows or on earlier rows of its level) and is met in
// the least-squares sense only. With damping = 0 each level is the exact lexicographic optimum.
//
// Real-time safe: no allocation after construction.
#pragma once

#include <Eigen/Core>

namespace caging {

struct HierarchyParams {
  double rank_tolerance = 1e-6;
  double damping = 0.1;
  double min_activation = 0.01;
};

// A row of a task Jacobian as stored in a column-major matrix (inner stride = rows).
using JacobianRow = Eigen::Ref<const Eigen::RowVectorXd, 0, Eigen::InnerStride<>>;

class HierarchicalQp {
 public:
  // max_level_rows: the most rows one equality or inequality level may have (identity levels excepted);
  // max_inequality_rows: the most inequality rows of all the levels of one solve together.
  HierarchicalQp(int dof, int max_level_rows, int max_inequality_rows, HierarchyParams params);
  // It points into its own workspace.
  HierarchicalQp(const HierarchicalQp&) = delete;
  HierarchicalQp& operator=(const HierarchicalQp&) = delete;

  int dof() const { return static_cast<int>(z_.size()); }
  const HierarchyParams& params() const { return params_; }

  // Begins a solve for the given inertia diagonal (length dof, positive). Clears the solution and the constraints.
  void Start(const Eigen::VectorXd& inertia);
  // A level below every level added since Start: rows J (m x dof) ask J qddot + drift = target.
  void AddEqualityLevel(const Eigen::Ref<const Eigen::MatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& drift,
                        const Eigen::Ref<const Eigen::VectorXd>& target);
  // A level of rows J (m x dof) asking J qddot + drift >= lower_bound. Returns the number of rows that end at or
  // below their bound.
  int AddInequalityLevel(const Eigen::Ref<const Eigen::MatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& drift,
                         const Eigen::Ref<const Eigen::VectorXd>& lower_bound);
  // A level with J = I on every coordinate, asking qddot + drift = target. It leaves no direction free.
  void AddIdentityLevel(const Eigen::Ref<const Eigen::VectorXd>& target,
                        const Eigen::Ref<const Eigen::VectorXd>& drift);

  // The task acceleration the current solution gives a row: J M^{-1} F + drift.
  double Predict(const JacobianRow& J_row, double drift) const;
  // Directions locked so far (dof once an identity level was added).
  int rank() const { return rank_; }
  // Changes of the working set in the last level, and how many levels since Start ended at the iteration bound
  // (their solution is feasible for every higher level, but not optimal for their own).
  int last_iterations() const { return last_iterations_; }
  int cut_off_levels() const { return cut_off_levels_; }
  // The world-frame wrench F = M^{1/2} z and the acceleration M^{-1} F it produces.
  void Wrench(Eigen::VectorXd* F) const;
  void Acceleration(Eigen::VectorXd* qddot) const;

 private:
  enum class LevelKind { kEquality, kInequality, kIdentity };
  // Loads rows J (in z coordinates) and their targets t = b - drift into rows_ and target_.
  void LoadRows(const Eigen::Ref<const Eigen::MatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& drift,
                const Eigen::Ref<const Eigen::VectorXd>& target);
  void SolveLevel(LevelKind kind, int m);
  // Puts a level row into the objective, measuring how close to dependent it is.
  void EnterObjective(int row);
  void MaybeDamp(int row, double s, const Eigen::Ref<const Eigen::VectorXd>& free_part);
  void MeasureDependenceOnFace(int m);
  // The objective's least squares, kept across the iterations of a level: a row (source j >= 0) or damping term
  // (source -(g + 1)) appended (returns the norm of its part left off the rows before), rebuilt, or updated when
  // the face took direction q.
  double LsAppend(int source);
  void LsRebuild(int m);
  void LsFaceGrew(const Eigen::Ref<const Eigen::VectorXd>& q);
  // The entered rows and the damping terms projected off the face, kept as the face changes.
  void ProjectCachedOff(const Eigen::Ref<const Eigen::VectorXd>& q, int m);
  void ProjectCachedAfresh(int m);
  // The step y (into step_) from z_ to the minimiser of the level's objective on the current face.
  void SolveFace(LevelKind kind, int m);
  // Multipliers at the face's minimiser; returns the working constraint or row to release, or -1 (optimal).
  // A return >= constraint capacity names a level row (index + capacity).
  int FindRelease(LevelKind kind, int m);
  void RebuildFace();               // the orthonormal basis of the working constraints, after one left
  bool AppendFace(int constraint);  // Gram-Schmidt of one constraint into the face; false if it depends on it
  // x -= Q Q^T x for Q = the locked basis (and the face's basis), twice against round-off.
  void ProjectOffLocked(Eigen::Ref<Eigen::VectorXd> x);
  void ProjectOffFace(Eigen::Ref<Eigen::VectorXd> x);
  void Lock(const Eigen::Ref<const Eigen::VectorXd>& a);  // appends a's part off the locked basis, if any
  void AddConstraint(const Eigen::Ref<const Eigen::VectorXd>& a, double bound);

  HierarchyParams params_;
  Eigen::VectorXd sqrt_inertia_, inv_sqrt_inertia_;
  Eigen::VectorXd z_;
  Eigen::MatrixXd locked_;  // dof x dof, first rank_ columns: orthonormal, the directions higher levels fixed
  int rank_ = 0;
  bool exhausted_ = false;  // an identity level fixed every direction
  int last_iterations_ = 0;
  int cut_off_levels_ = 0;

  // The higher inequality constraints c_k^T z >= h_k.
  Eigen::MatrixXd constraint_;  // dof x capacity
  Eigen::VectorXd constraint_bound_, constraint_norm_;
  Eigen::VectorXd constraint_value_, constraint_step_;  // c_k^T z and c_k^T y during a level
  int constraints_ = 0;
  // The face: working constraints held as equalities, an orthonormal basis of their part off locked_, and
  // the triangle R with P_locked c_{working(k)} = sum_{l <= k} face_(:, l) R(l, k), for their multipliers.
  Eigen::VectorXi working_, in_working_, skip_;
  int working_count_ = 0;
  Eigen::MatrixXd face_, face_r_;

  // The level: rows a_j (columns, z coordinates), targets t_j, norms, which are in the objective.
  Eigen::MatrixXd rows_;
  Eigen::VectorXd target_, row_norm_;
  Eigen::VectorXd row_value_, row_step_;  // a_j^T z and a_j^T y during a level
  Eigen::VectorXd identity_target_;       // an identity level's z* = M^{1/2} (target - drift)
  Eigen::VectorXi in_objective_, entered_, damped_;
  Eigen::VectorXd level_start_;  // z at the level's start, the damping terms' reference
  // Damping terms mu_g u_g^T (z - level_start) of the rows close to dependent, and the orthonormal directions
  // the level's entered rows span (to measure how close to dependent a row is).
  Eigen::MatrixXd damping_dir_, level_dir_;
  Eigen::MatrixXd projected_, projected_damping_;  // P a_j of the entered rows, P mu_g u_g of the damping terms
  Eigen::VectorXd damping_weight_;
  int damping_count_ = 0, level_dir_count_ = 0;

  // The face's least squares: the objective rows off the face as X = U L^T (ls_dir_ U, ls_coef_ L, row i from
  // ls_source_(i)), L's QR (ls_q_, ls_t_) when L is not lower triangular.
  Eigen::MatrixXd ls_dir_, ls_coef_, ls_q_, ls_t_;
  Eigen::VectorXd ls_rhs_, ls_v_, ls_lc_, ls_last_left_;
  Eigen::VectorXi ls_source_;
  int ls_rows_ = 0, ls_dirs_ = 0;
  bool ls_valid_ = false, ls_triangular_ = true;
  Eigen::VectorXd x_, coef_, row_coef_, step_, gradient_, lambda_;
};

}  // namespace caging
