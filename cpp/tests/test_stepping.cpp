// The stepping rules on hand-built situations: the swing trajectory's shapes, the foothold
// filter, the phase-space stepper's decisions (plan, re-plan, wide step, re-step, abort) and the
// DCM stepper's (its periodic gait, timing adaptation, re-plan, re-step, swapped feet),
// each from a StepContext written here, no simulation. Every decision, and every swing and
// foothold computation, on the rules robots/hume.toml switches on runs with the heap
// allocation counter on: the stepping decisions are real-time safe (allocate nothing).
#include <Eigen/Core>

#include <cmath>
#include <cstdio>

#include "alloc_counter.hpp"
#include "check.hpp"
#include "wbosc/locomotion/dcm_stepper.hpp"
#include "wbosc/locomotion/foothold_filter.hpp"
#include "wbosc/locomotion/phase_space_stepper.hpp"
#include "wbosc/locomotion/swing_trajectory.hpp"
#include "wbosc/locomotion/walking_behavior.hpp"
#include "wbosc/terrain/height_map.hpp"

using namespace wbosc;
using A = StepDecision::Action;

namespace {

// a map 2 m × 1 m at 1 cm, height h(x, y)
template <class F>
Terrain makeTerrain(F h, TerrainOptions o = {}) {
  HeightMap m;
  m.x0 = -1.0;
  m.y0 = -0.5;
  m.resolution = 0.01;
  m.nx = 201;
  m.ny = 101;
  m.heights.resize(m.nx * m.ny);
  for (int iy = 0; iy < m.ny; ++iy)
    for (int ix = 0; ix < m.nx; ++ix) m.heights[iy * m.nx + ix] = h(m.x0 + ix * m.resolution, m.y0 + iy * m.resolution);
  return Terrain(m, o);
}

// the smallest height of the foot's lowest point above ground higher than z_obstacle, along a landing
double landingClearance(const SwingTrajectory& s, const Terrain& t, double r, double b, double z_obstacle) {
  double worst = 1e9;
  for (int i = 0; i <= 200; ++i) {
    const double ts = s.segmentStart() + (s.landingEnd() - s.segmentStart()) * i / 200.0;
    const Eigen::Vector3d p = s.landing(ts).position;
    const double g = t.maxGround(p[0] - b, p[0] + b, p[1] - b, p[1] + b);
    if (g > z_obstacle) worst = std::min(worst, p[2] - r - g);
  }
  return worst;
}

void swingTrajectory(long& allocations) {
  alloc_counter::Scope scope;
  SwingTrajectory::Shape shape;
  shape.lifting = 0.145;
  shape.landing = 0.15;
  shape.touchdown_speed = 0.3;
  for (bool quintic : {false, true}) {
    shape.quintic = quintic;
    SwingTrajectory s(shape);
    const Eigen::Vector3d start(0.1, -0.1, 0.01);
    s.lift(start, 0.06);
    // the rise: from the lift-off point, at rest, to the apex, at rest
    CHECK((s.rising(0.0).position - start).norm() < 1e-12);
    const SwingPoint top = s.rising(shape.lifting);
    CHECK_NEAR(top.position[2], start[2] + 0.06, 1e-12);
    CHECK_NEAR(top.velocity[2], 0.0, 1e-12);
    CHECK((top.position.head<2>() - start.head<2>()).norm() < 1e-12);
    // a riser shift is complete at half the lifting; a lead at the end of lifting + landing
    s.setLiftShift(Eigen::Vector2d(-0.02, 0.0));
    CHECK_NEAR(s.rising(0.5 * shape.lifting).position[0], start[0] - 0.02, 1e-12);
    s.lead(Eigen::Vector2d(0.0, 0.3));
    CHECK(s.leading());
    const double lead_y = s.rising(shape.lifting).position[1] - start[1];
    CHECK(lead_y > 0.0 && lead_y < 0.3);  // part of the way at the lifting's end
    // the landing: from a moving reference to the target, arriving with the touchdown speed
    SwingPoint from = s.rising(shape.lifting);
    from.velocity = Eigen::Vector3d(0.4, 0.2, -0.1);
    const Eigen::Vector3d target(0.3, -0.05, 0.01);
    s.land(from, 0.0, 0.15, target);
    CHECK((s.landing(0.0).position - from.position).norm() < 1e-12);
    CHECK((s.landing(0.0).velocity - from.velocity).norm() < 1e-12);
    const SwingPoint end = s.landing(0.15);
    CHECK((end.position - target).norm() < 1e-12);
    CHECK_NEAR(end.velocity[2], -0.3, 1e-12);
    CHECK(end.velocity.head<2>().norm() < 1e-12);
    // after the nominal end (a late touchdown) the foot keeps descending at the touchdown speed
    CHECK_NEAR(s.landing(0.25).position[2], target[2] - 0.3 * 0.1, 1e-12);
    // x, y over 70 % of the segment: at the target by then, z not yet
    s.setXyFraction(0.7);
    CHECK((s.landing(0.7 * 0.15).position.head<2>() - target.head<2>()).norm() < 1e-12);
    CHECK(s.landing(0.7 * 0.15).position[2] > target[2] + 1e-3);
    // a re-plan's segment starts where the reference is (no jump)
    const SwingPoint mid = s.landing(0.05);
    s.land(mid, 0.05, 0.15, target + Eigen::Vector3d(0.05, 0.0, 0.0));
    CHECK((s.landing(0.05).position - mid.position).norm() < 1e-12);
    // a segment planned to end sooner than min_landing after it starts lasts min_landing (0.05 s
    // by default): a re-target 10 ms before the end reaches its target 50 ms after the re-target
    s.land(mid, 0.14, 0.15, target);
    CHECK((s.landing(0.15).position - target).norm() > 1e-4);
    CHECK((s.landing(0.19).position - target).norm() < 1e-12);
    SwingTrajectory::Shape short_floor = shape;
    short_floor.min_landing = 0.01;
    SwingTrajectory f(short_floor);
    f.land(mid, 0.14, 0.15, target);
    CHECK((f.landing(0.15).position - target).norm() < 1e-12);
  }
  allocations += scope.allocations();
}

void landingClearsEdges(long& allocations) {
  const double r = 0.01, d = 0.02;
  // stepping down off a 5 cm platform that ends at x = 0.1; a riser 1.5 cm in front of a foot; a
  // pit between two walls; flat ground
  const Terrain step = makeTerrain([](double x, double) { return x < 0.1 ? 0.05 : 0.0; });
  const Terrain flat = makeTerrain([](double, double) { return 0.0; });
  const Terrain riser = makeTerrain([](double x, double) { return x > 0.115 ? 0.05 : 0.0; });
  const Terrain pit = makeTerrain([](double x, double) { return std::abs(x - 0.1) > 0.015 ? 0.05 : 0.0; });
  double straight, shaped, f;
  {
    alloc_counter::Scope scope;
    SwingTrajectory::Shape shape;
    SwingTrajectory s(shape);
    SwingPoint from;
    from.position = Eigen::Vector3d(0.0, 0.0, 0.05 + r + 0.03);
    s.land(from, 0.0, 0.15, Eigen::Vector3d(0.2, 0.0, r));
    straight = landingClearance(s, step, r, r + d, d);
    CHECK(straight < d);  // moving x, y, z together the foot passes the corner too close
    f = s.clearingFraction(step, d, r);
    CHECK(f < 1.0);
    s.setXyFraction(f);
    shaped = landingClearance(s, step, r, r + d, d);
    CHECK(shaped > straight);
    CHECK(s.clearingFraction(flat, d, r) == 1.0);     // nothing to clear
    CHECK(s.clearingFraction(step, -1.0, r) == 1.0);  // off
    // the lift beside a riser moves the foot back, d clear of it (to the 2 mm search step)
    const Eigen::Vector2d shift = SwingTrajectory::riserShift(riser, Eigen::Vector3d(0.1, 0.0, r), d, r);
    CHECK(shift[0] < 0.0 && std::abs(shift[1]) < 1e-12);
    CHECK_NEAR(0.1 + shift[0] + r + d, 0.115, 0.0025);
    CHECK(SwingTrajectory::riserShift(pit, Eigen::Vector3d(0.1, 0.0, r), d, r).norm() < 1e-12);  // walls both sides
    CHECK(SwingTrajectory::riserShift(flat, Eigen::Vector3d(0.1, 0.0, r), d, r).norm() < 1e-12);
    allocations += scope.allocations();
  }
  std::printf("landing past a 5 cm edge: clearance %.4f m straight, %.4f m with x, y over %.2f\n", straight, shaped, f);
}

void footholds(long& allocations) {
  TerrainOptions o;
  o.edge_keepout = 0.02;
  o.drop_keepout = 0.04;
  const double r = 0.01;
  const Terrain step = makeTerrain([](double x, double) { return x < 0.1 ? 0.05 : 0.0; }, o);
  FootholdFilter f(step, r, true);
  alloc_counter::Scope scope;
  const Eigen::Vector2d at_edge(0.105, 0.0);
  const Eigen::Vector2d off = f.offEdges(at_edge);
  CHECK(!step.nearEdge(off[0], off[1]));
  CHECK((off - at_edge).norm() < 0.05);
  // a step down toward the goal (+x) lands clear of the corner; a step back is left alone
  const Eigen::Vector2d down = f.clearOfDrop(Eigen::Vector2d(0.13, 0.0), Eigen::Vector2d(0.0, 0.0), 1.0, 0.0);
  CHECK(down[0] > 0.13);                                        // moved on, away from the lift-off point
  CHECK(down[0] >= 0.1 + r + o.drop_keepout - 0.01 - 1e-9);      // the foot clear of the corner, to a grid cell
  const Eigen::Vector2d back = f.clearOfDrop(Eigen::Vector2d(0.13, 0.0), Eigen::Vector2d(0.0, 0.0), -1.0, 0.0);
  CHECK((back - Eigen::Vector2d(0.13, 0.0)).norm() < 1e-12);
  CHECK_NEAR(f.landingPoint(Eigen::Vector2d(0.0, 0.0))[2], 0.05 + r, 1e-12);
  CHECK(f.replanPivot(Eigen::Vector2d(0.3, 0.0), 0.05));   // the footstep's ground is 5 cm lower
  CHECK(!f.replanPivot(Eigen::Vector2d(0.3, 0.0), 0.003));
  CHECK(!FootholdFilter(step, r, false).replanPivot(Eigen::Vector2d(0.3, 0.0), 0.05));
  allocations += scope.allocations();
}

// stepping in place: CoM 0.9 m up between feet 0.2 m apart, swaying toward the stance (right)
// foot while the left one swings; the step began (lift transition) at 1 s
StepContext standing(StepEvent e, WalkPhase phase, double t) {
  const WalkingTiming T;
  StepContext c;
  c.event = e;
  c.phase = phase;
  c.phase_time = t;
  c.time = 1.0 + t + (phase == WalkPhase::kLanding ? T.lifting : 0.0);
  c.com_velocity = Eigen::Vector3d(0.0, -0.15, 0.0);
  c.swing_left = true;
  c.com = Eigen::Vector3d(0.0, 0.0, 0.9);
  c.stance_foot = Eigen::Vector3d(0.0, -0.1, 0.01);
  c.swing_foot = Eigen::Vector3d(0.0, 0.1, 0.01);
  c.lift_start = c.swing_foot;
  return c;
}

// robots/hume.toml's foot-choice rules, and its re-plan's cut-off and consistency check
FootChoiceOptions humeFootChoice() {
  FootChoiceOptions choice;
  choice.restep_margin = 0.01;
  choice.restep_consistency = 0.04;
  choice.abort_margin = 0.01;
  return choice;
}
ReplanOptions humeReplan() {
  ReplanOptions replan;
  replan.replan_until = 0.0;
  replan.replan_consistency = 0.04;
  return replan;
}

void stepperRules(long& allocations) {
  WalkingTiming timing;
  const FootChoiceOptions choice = humeFootChoice();
  ReplanOptions replan = humeReplan();
  replan.replan_velocity_error = 0.1;
  replan.early_landing_travel = 0.2;
  replan.plan_at_liftoff = true;
  StepPlanningOptions planning;
  planning.params.dual_time = 0.064;
  // the CoM surface: 0.89 m above the ground (the CoM's height above the pivot)
  Terrain terrain = makeTerrain([](double, double) { return 0.0; });
  terrain.comSurface().setOffset(0.89);
  alloc_counter::Scope scope;

  // ---- plan at plan_fraction of the lifting, the same target at the landing's start
  {
    PhaseSpaceStepper s(timing, replan, choice, planning, 0.01, terrain);
    CHECK(s.decide(standing(StepEvent::kLiftoff, WalkPhase::kLifting, 0.0)).action == A::kPlan);  // not wide: no lead
    CHECK(s.decide(standing(StepEvent::kLifting, WalkPhase::kLifting, 0.05)).action == A::kNone);
    const StepDecision d = s.decide(standing(StepEvent::kLifting, WalkPhase::kLifting, replan.plan_fraction * timing.lifting));
    CHECK(d.action == A::kPlan);
    CHECK(d.target[1] > -0.1 + planning.params.min_foot_separation - 1e-9);  // on the left of the stance foot
    CHECK_NEAR(d.target[2], 0.01, 1e-12);
    CHECK(s.decide(standing(StepEvent::kLifting, WalkPhase::kLifting, 0.12)).action == A::kNone);  // once
    const StepDecision l = s.decide(standing(StepEvent::kLandingStart, WalkPhase::kLanding, 0.0));
    CHECK(l.action == A::kPlan && (l.target - d.target).norm() < 1e-12);
    CHECK_NEAR(l.landing_end, timing.landing, 1e-12);
    // the landing: on the plan's prediction no re-plan; 0.3 m/s off it, a re-plan toward the push
    PrismaticInvertedPendulum pip(terrain.comSurface());
    auto predicted = [&](const StepContext& c) {
      const PipState p = pip.integrate({0.0, 0.0, 0.0, -0.15}, 0.0, -0.1, 0.0, c.time - (1.0 + replan.plan_fraction * timing.lifting));
      return Eigen::Vector3d(p.dx, p.dy, 0.0);
    };
    StepContext c = standing(StepEvent::kLanding, WalkPhase::kLanding, 0.02);
    c.com_velocity = predicted(c);
    CHECK(s.decide(c).action == A::kNone);
    c = standing(StepEvent::kLanding, WalkPhase::kLanding, 0.04);
    c.com_velocity = predicted(c) + Eigen::Vector3d(0.3, 0.0, 0.0);
    c.velocity_faulted = true;  // ... but not from a faulted velocity estimate
    CHECK(s.decide(c).action == A::kNone);
    c = standing(StepEvent::kLanding, WalkPhase::kLanding, 0.06);
    c.com_velocity = predicted(c) + Eigen::Vector3d(0.3, 0.0, 0.0);
    c.odometry_disagreement = 0.1;  // ... nor while the odometry and the motion capture disagree
    CHECK(s.decide(c).action == A::kNone);
    c.odometry_disagreement = 0.0;
    c.time += 0.01;
    c.phase_time += 0.01;
    const StepDecision r = s.decide(c);
    CHECK(r.action == A::kRetarget);
    CHECK(r.target[0] > d.target[0] + 0.05);  // further forward
    CHECK(r.landing_end == timing.landing);
  }
  // ---- a wide step: known at lift-off, the foot leads; planned, its landing starts at once
  {
    PhaseSpaceStepper s(timing, replan, choice, planning, 0.01, terrain);
    StepContext c = standing(StepEvent::kLiftoff, WalkPhase::kLifting, 0.0);
    c.com_velocity = Eigen::Vector3d(0.0, 0.8, 0.0);  // a push to the left, the left foot swinging
    const StepDecision lead = s.decide(c);
    CHECK(lead.action == A::kLead);
    CHECK(lead.target[1] - c.lift_start[1] > replan.early_landing_travel);
    c.event = StepEvent::kLifting;
    c.phase_time = replan.plan_fraction * timing.lifting;
    c.time += c.phase_time;
    const StepDecision now = s.decide(c);
    CHECK(now.action == A::kLandNow);
    CHECK_NEAR(now.landing_end, timing.landing + timing.lifting - c.phase_time, 1e-9);
  }
  // ---- re-step: the capture point outside the foot that has just landed (left)
  {
    PhaseSpaceStepper s(timing, replan, choice, planning, 0.01, terrain);
    StepContext c = standing(StepEvent::kTouchdown, WalkPhase::kLandTransition, timing.transition);
    CHECK(!s.decide(c).step_again);  // centred: the feet alternate
    c.com = Eigen::Vector3d(0.0, 0.08, 0.9);
    c.com_velocity = Eigen::Vector3d(0.0, 0.3, 0.0);  // capture point 0.08 + 0.3/3.3 ≈ 0.17 > 0.1 + 0.01
    double omega;
    const double out = s.captureOutward(c, c.swing_foot, 1.0, omega);
    CHECK_NEAR(omega, std::sqrt(9.81 / 0.9), 1e-12);
    CHECK_NEAR(out, 0.08 + 0.3 / omega - 0.1, 1e-12);
    CHECK(s.decide(c).step_again);
    c.odometry_disagreement = 0.05;  // not on a corrupted velocity
    CHECK(!s.decide(c).step_again);
    FootChoiceOptions off = choice;
    off.restep_margin = -1.0;
    CHECK(!PhaseSpaceStepper(timing, replan, off, planning, 0.01, terrain).decide(standing(StepEvent::kTouchdown,
                                                                                  WalkPhase::kLandTransition, 0.02)).step_again);
  }
  // ---- abort: pushed toward the stance (right) foot while the left lifts
  {
    StepContext c = standing(StepEvent::kLifting, WalkPhase::kLifting, 0.02);
    c.com = Eigen::Vector3d(0.0, -0.06, 0.9);
    c.com_velocity = Eigen::Vector3d(0.0, -0.5, 0.0);
    PhaseSpaceStepper s(timing, replan, choice, planning, 0.01, terrain);
    CHECK(s.abortStep(c));  // narrow stance: the right foot's own step comes sooner
    const StepDecision d = s.decide(c);
    CHECK(d.action == A::kLandNow);
    CHECK((d.target - Eigen::Vector3d(0.0, 0.1, 0.01)).norm() < 1e-12);  // back at its lift-off point
    CHECK_NEAR(d.landing_end, choice.abort_landing, 1e-12);
    CHECK(s.aborts() == 1);
    CHECK(s.decide(c).action == A::kNone);  // at most once per step
    CHECK(!s.decide(standing(StepEvent::kTouchdown, WalkPhase::kLandTransition, 0.02)).step_again);  // no re-step
    (void)s.decide(standing(StepEvent::kDualSupport, WalkPhase::kDual, 0.0));
    CHECK(s.decide(c).action == A::kLandNow);  // a new step may abort again
    // in the lift transition the other foot lifts instead
    StepContext lt = c;
    lt.event = StepEvent::kLiftTransition;
    lt.phase = WalkPhase::kLiftTransition;
    (void)s.decide(standing(StepEvent::kDualSupport, WalkPhase::kDual, 0.0));
    CHECK(s.decide(lt).action == A::kSwapFeet);
    // a wide stance: the lifted foot far out makes the aborted way pivot far from the CoM
    StepContext wide = c;
    wide.lift_start = wide.swing_foot = Eigen::Vector3d(0.0, 0.7, 0.01);
    CHECK(!s.abortStep(wide));
    // the capture point within the margin of the stance foot: no abort
    StepContext inside = c;
    inside.com_velocity = Eigen::Vector3d(0.0, -0.1, 0.0);
    CHECK(!s.abortStep(inside));
    FootChoiceOptions off = choice;
    off.abort_margin = -1.0;
    CHECK(!PhaseSpaceStepper(timing, replan, off, planning, 0.01, terrain).abortStep(c));
  }
  allocations += scope.allocations();
}


// The DCM stepper on the linear pendulum it assumes: each step solved at lift-off for a fixed
// swing, the CoM flowed about the stance foot for the swing and coasting through the double
// support, the footstep then the pivot. From a standstill, steps converge to the nominal gait (step
// L along x, feet W apart); on that gait a plan mid-lifting keeps the nominal switch and footstep.
void dcmRules(long& allocations) {
  WalkingTiming timing;
  const FootChoiceOptions choice = humeFootChoice();
  const ReplanOptions replan = humeReplan();
  StepPlanningOptions planning;
  planning.params.dual_time = 0.064;
  planning.params.max_step_x = 0.5;
  planning.params.max_foot_separation = 0.8;
  const double L = 0.1, v_goal = L / (timing.lifting + timing.landing + planning.params.dual_time);
  planning.goal_speed = v_goal;
  planning.goal_x_end = 1e3;
  DcmOptions dcm;
  dcm.step_width = 0.2;
  dcm.goal_gain = 0.0;  // steps of exactly the goal's speed times the period
  Terrain terrain = makeTerrain([](double, double) { return 0.0; });
  const double g = 9.81, h = 0.9, w = std::sqrt(g / h), Ts = timing.lifting + timing.landing;
  alloc_counter::Scope scope;
  {
    // the offset in closed form without the coast: L/(e^{ωT} − 1) and −side W/(1 + e^{ωT})
    StepPlanningOptions no_coast = planning;
    no_coast.params.dual_time = 0.0;
    const DcmStepper s(timing, replan, choice, no_coast, dcm, 0.01, terrain);
    const Eigen::Vector2d b = s.nominalOffset(w, L, 0.0, 1);
    CHECK_NEAR(b[0], L / (std::exp(w * Ts) - 1.0), 1e-12);
    CHECK_NEAR(b[1], -dcm.step_width / (1.0 + std::exp(w * Ts)), 1e-12);
  }
  DcmStepper s(timing, replan, choice, planning, dcm, 0.01, terrain);
  StepContext c;
  c.com = Eigen::Vector3d(0.0, 0.0, h);  // h above the ground: the feet's centres at z = 0.01, radius 0.01
  Eigen::Vector2d p(0.0, 0.0), v(0.0, 0.0), pivot(0.0, -0.1);
  int side = 1;  // the left foot swings first; the right is the pivot
  c.time = timing.release_time;
  Eigen::Vector2d last_step = Eigen::Vector2d::Zero();
  for (int k = 0; k < 30; ++k) {
    c.com.head<2>() = p;
    c.com_velocity.head<2>() = v;
    c.stance_foot = Eigen::Vector3d(pivot[0], pivot[1], 0.01);
    const DcmStepper::Solution sol = s.solve(c, c.stance_foot, side, Ts, Ts, Ts);
    last_step = sol.footstep - pivot;
    linearPendulumFlow(p, v, pivot, w, Ts);
    p += v * planning.params.dual_time;
    c.time += Ts + planning.params.dual_time;
    pivot = sol.footstep;
    side = -side;
  }
  CHECK_NEAR(last_step[0], L, 1e-9);
  CHECK_NEAR(std::abs(last_step[1]), dcm.step_width, 1e-9);
  // on that gait, 70 % into the lifting, with the timing free: the nominal switch and footstep
  {
    Eigen::Vector2d pa = p, va = v;
    const double ta = 0.7 * timing.lifting;
    linearPendulumFlow(pa, va, pivot, w, ta);
    c.com.head<2>() = pa;
    c.com_velocity.head<2>() = va;
    c.stance_foot = Eigen::Vector3d(pivot[0], pivot[1], 0.01);
    c.time += ta;
    const DcmStepper::Solution sol = s.solve(c, c.stance_foot, side, timing.lifting - ta + dcm.min_landing, Ts - ta,
                                             timing.lifting - ta + dcm.max_landing);
    CHECK_NEAR(sol.time_to_switch, Ts - ta, 1e-12);
    CHECK((sol.footstep - (pivot + Eigen::Vector2d(L, side * dcm.step_width))).norm() < 1e-9);
    CHECK(sol.offset_error < 1e-9 && !sol.clamped);
    CHECK(sol.evaluations == 1 + dcm.timing_samples + 2 + dcm.timing_refinements);
    // pushed along the swing side beyond the reach box: the foot lands sooner, the DCM has
    // diverged less, the cost is lower than with the nominal switch
    StepContext pushed = c;
    pushed.com_velocity[1] += side * 1.2;
    const DcmStepper::Solution adapted = s.solve(pushed, pushed.stance_foot, side, timing.lifting - ta + dcm.min_landing,
                                                 Ts - ta, timing.lifting - ta + dcm.max_landing);
    const DcmStepper::Solution fixed = s.solve(pushed, pushed.stance_foot, side, Ts - ta, Ts - ta, Ts - ta);
    CHECK(fixed.clamped);
    CHECK(adapted.time_to_switch < fixed.time_to_switch - 0.02);
    CHECK(adapted.cost < fixed.cost && adapted.offset_error < fixed.offset_error);
    CHECK_NEAR(adapted.time_to_switch, timing.lifting - ta + dcm.min_landing, 1e-9);  // as soon as it may
  }
  // ---- the decisions in a step: pushed forward, the foot lands ahead of the stance foot
  {
    DcmStepper d(timing, replan, choice, StepPlanningOptions{}, dcm, 0.01, terrain);
    StepContext st = standing(StepEvent::kLiftoff, WalkPhase::kLifting, 0.0);
    CHECK(d.decide(st).action == A::kNone);  // plan_at_liftoff is off
    st = standing(StepEvent::kLifting, WalkPhase::kLifting, replan.plan_fraction * timing.lifting);
    const StepDecision plan = d.decide(st);
    CHECK(plan.action == A::kPlan);
    CHECK(plan.landing_end >= dcm.min_landing - 1e-12 && plan.landing_end <= dcm.max_landing + 1e-12);
    CHECK(plan.target[1] >= -0.1 + StepPlanningOptions{}.params.min_foot_separation - 1e-12);  // no crossing
    CHECK(d.decide(st).action == A::kNone);  // once
    const StepDecision start = d.decide(standing(StepEvent::kLandingStart, WalkPhase::kLanding, 0.0));
    CHECK(start.action == A::kPlan && (start.target - plan.target).norm() < 1e-12);
    // in the landing, solved again every replan_period: the same state, no new segment; a push
    // forward, a new one further forward; not from a faulted estimate, nor before replan_period
    StepContext l = standing(StepEvent::kLanding, WalkPhase::kLanding, 0.02);
    Eigen::Vector2d pl = st.com.head<2>(), vl = st.com_velocity.head<2>();  // as the pendulum predicted
    linearPendulumFlow(pl, vl, st.stance_foot.head<2>(), std::sqrt(g / 0.9), l.time - st.time);
    l.com.head<2>() = pl;
    l.com_velocity.head<2>() = vl;
    CHECK(d.decide(l).action == A::kNone);
    l.time += replan.replan_period;
    l.phase_time += replan.replan_period;
    l.com_velocity[0] += 0.4;
    l.velocity_faulted = true;
    CHECK(d.decide(l).action == A::kNone);
    l.velocity_faulted = false;
    const StepDecision r = d.decide(l);
    CHECK(r.action == A::kRetarget);
    CHECK(r.target[0] > plan.target[0] + 0.05);
    CHECK(d.decide(l).action == A::kNone);  // not again before replan_period
    CHECK(d.lastPlan().footstep[0] == r.target[0]);
  }
  // ---- re-step and swapped feet: the rules of the phase-space stepper's foot choice, on the DCM
  {
    DcmStepper d(timing, replan, choice, StepPlanningOptions{}, dcm, 0.01, terrain);
    StepContext t = standing(StepEvent::kTouchdown, WalkPhase::kLandTransition, timing.transition);
    CHECK(!d.decide(t).step_again);
    t.com = Eigen::Vector3d(0.0, 0.08, 0.9);
    t.com_velocity = Eigen::Vector3d(0.0, 0.3, 0.0);  // the DCM outside the landed (left) foot
    CHECK(d.decide(t).step_again);
    t.odometry_disagreement = 0.05;
    CHECK(!d.decide(t).step_again);
    // the lift transition: the DCM outward of the stance (right) foot, falling toward it
    StepContext lt = standing(StepEvent::kLiftTransition, WalkPhase::kLiftTransition, 0.01);
    CHECK(d.decide(lt).action == A::kNone);  // swaying toward it but inside: the left foot lifts
    lt.com = Eigen::Vector3d(0.0, -0.06, 0.9);
    lt.com_velocity = Eigen::Vector3d(0.0, -0.5, 0.0);
    CHECK(d.swapFeet(lt));
    CHECK(d.decide(lt).action == A::kSwapFeet && d.aborts() == 1);
    CHECK(d.decide(lt).action == A::kNone);  // once per double support
    (void)d.decide(standing(StepEvent::kDualSupport, WalkPhase::kDual, 0.0));
    CHECK(d.decide(lt).action == A::kSwapFeet);
    FootChoiceOptions off = choice;
    off.abort_margin = -1.0;
    CHECK(!DcmStepper(timing, replan, off, StepPlanningOptions{}, dcm, 0.01, terrain).swapFeet(lt));
  }
  // ---- abort in the lifting: pushed toward the stance (right) foot while the left lifts from
  // close beside it (8 cm): put back down at once, it is the next pivot sooner than landing beside
  {
    StepContext c = standing(StepEvent::kLifting, WalkPhase::kLifting, 0.02);
    c.lift_start = c.swing_foot = Eigen::Vector3d(0.0, -0.02, 0.01);
    c.com = Eigen::Vector3d(0.0, -0.06, 0.9);
    c.com_velocity = Eigen::Vector3d(0.0, -0.5, 0.0);
    DcmStepper d(timing, replan, choice, StepPlanningOptions{}, dcm, 0.01, terrain);
    CHECK(d.abortStep(c));
    const StepDecision a = d.decide(c);
    CHECK(a.action == A::kLandNow);
    CHECK((a.target - Eigen::Vector3d(0.0, -0.02, 0.01)).norm() < 1e-12);  // back at its lift-off point
    CHECK_NEAR(a.landing_end, choice.abort_landing, 1e-12);
    CHECK(d.aborts() == 1 && d.decide(c).action == A::kNone);  // once per step
    StepContext l = standing(StepEvent::kLanding, WalkPhase::kLanding, 0.03);
    l.com_velocity[0] += 0.5;
    CHECK(d.decide(l).action == A::kNone);  // the aborted landing is not re-planned ...
    StepContext t = standing(StepEvent::kTouchdown, WalkPhase::kLandTransition, timing.transition);
    t.com = Eigen::Vector3d(0.0, 0.08, 0.9);
    t.com_velocity = Eigen::Vector3d(0.0, 0.3, 0.0);
    CHECK(!d.decide(t).step_again);  // ... nor stepped again: the stance foot steps next
    (void)d.decide(standing(StepEvent::kDualSupport, WalkPhase::kDual, 0.0));
    CHECK(d.decide(c).action == A::kLandNow);  // a new step may abort again
    // the DCM within the margin of the stance foot, or the rule off: no abort
    StepContext inside = c;
    inside.com_velocity = Eigen::Vector3d(0.0, -0.1, 0.0);
    CHECK(!d.abortStep(inside));
    FootChoiceOptions off = choice;
    off.abort_margin = -1.0;
    CHECK(!DcmStepper(timing, replan, off, StepPlanningOptions{}, dcm, 0.01, terrain).abortStep(c));
    // a wide stance: the lifted foot far out makes the aborted way's pivot far from the CoM
    StepContext wide = c;
    wide.lift_start = wide.swing_foot = Eigen::Vector3d(0.0, 0.7, 0.01);
    CHECK(!d.abortStep(wide));
  }
  allocations += scope.allocations();
}

}  // namespace

// The pendulum of the capture rules and the DCM law: ω = √(g/h), h the CoM above the ground under
// the foot sphere, at least the robot's min_pendulum_height; the capture point's outward offset.
void pendulumRule() {
  StepContext c;
  c.com = Eigen::Vector3d(0.0, 0.02, 0.21);
  c.com_velocity = Eigen::Vector3d(0.0, 0.1, 0.0);
  const Eigen::Vector3d foot(0.0, -0.05, 0.01);  // a 1 cm sphere on the ground: h = 0.21 m
  CHECK_NEAR(pendulumOmega(c, foot, 0.01, 9.81, 0.1), std::sqrt(9.81 / 0.21), 1e-14);
  CHECK_NEAR(pendulumOmega(c, foot, 0.01, 9.81, 0.3), std::sqrt(9.81 / 0.3), 1e-14);  // the floor binds
  double omega = 0.0;
  const double out = lateralCaptureOutward(c, foot, 1.0, 0.01, 9.81, 0.1, omega);
  CHECK_NEAR(out, 0.02 + 0.1 / std::sqrt(9.81 / 0.21) + 0.05, 1e-14);
  CHECK_NEAR(omega, std::sqrt(9.81 / 0.21), 1e-14);
}

// The contact transitions' rule, on hand-built phases and forces: the weight ramps linearly from 1
// to 0 over the lift transition and from 0 to 1 over the landing, is 0 elsewhere and clamps past
// the phase's end; the force-bound switching bounds the foot by that weight of its load.
void transitionRule() {
  const double T = 0.024;
  CHECK(transitionWeight(WalkPhase::kLiftTransition, 0.0, T) == 1.0);
  CHECK(std::abs(transitionWeight(WalkPhase::kLiftTransition, 0.25 * T, T) - 0.75) < 1e-15);
  CHECK(transitionWeight(WalkPhase::kLiftTransition, 2.0 * T, T) == 0.0);
  CHECK(transitionWeight(WalkPhase::kLandTransition, 0.0, T) == 0.0);
  CHECK(std::abs(transitionWeight(WalkPhase::kLandTransition, 0.25 * T, T) - 0.25) < 1e-15);
  CHECK(transitionWeight(WalkPhase::kLandTransition, 2.0 * T, T) == 1.0);
  for (WalkPhase p : {WalkPhase::kStartup, WalkPhase::kDual, WalkPhase::kLifting, WalkPhase::kLanding})
    CHECK(transitionWeight(p, 0.5 * T, T) == 0.0);
  // F_r = (3, -2, -120) N: the foot pushes 120 N into the ground
  const Eigen::Vector3d pushing(3.0, -2.0, -120.0), pulling(0.0, 0.0, 15.0);
  CHECK(std::abs(transitionNormalForceBound(0.5, pushing) - 60.0) < 1e-12);
  CHECK(transitionNormalForceBound(1.0, pushing) == 120.0 && transitionNormalForceBound(0.0, pushing) == 0.0);
  CHECK(transitionNormalForceBound(0.7, pulling) == 0.0);
}

int main() {
  {  // the counter must see allocations, or the zero below would prove nothing
    alloc_counter::Scope scope;
    Eigen::MatrixXd* m = new Eigen::MatrixXd(7, 7);
    delete m;
    CHECK(scope.allocations() >= 2);
  }
  // terrains are built outside the counted scopes (construction allocates; queries must not)
  long allocations = 0;
  swingTrajectory(allocations);
  landingClearsEdges(allocations);
  footholds(allocations);
  stepperRules(allocations);
  dcmRules(allocations);
  transitionRule();
  pendulumRule();
  std::printf("allocations in the stepping decisions, swing and foothold computations: %ld\n", allocations);
  CHECK(allocations == 0);
  TEST_MAIN_END();
}
