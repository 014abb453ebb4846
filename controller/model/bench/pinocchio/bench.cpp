// Pinocchio C++ counterpart of controller/model/benches/dynamics.rs.
//
// Times the same operations as the Rust bench, on the same URDF and the same states (read from
// the file the Rust bench writes), with the same method: each call timed on its own with
// std::chrono::steady_clock, the median clock overhead subtracted, warm-up of calls/10 calls,
// states cycled in order. Writes pinocchio.json (timings, read by the Rust bench for its ratio
// column) and pinocchio-check.json (state 0 results, to check that both sides compute the same
// model). Built and run by run.sh next to this file; not part of the tests or CI.
//
//   pinocchio-bench URDF STATES OUT_DIR [CALLS]
//
// Conventions. The states file is in OUR conventions (see controller/model/src/lib.rs):
//   q = (p_WB, quaternion w x y z, 18 joints in OUR order), v = (v_W, ω_B, 18 joint rates),
//   v̇ = d/dt v.
// Pinocchio's free flyer uses q = (p_WB, quaternion x y z w, joints in Pinocchio's order) and
// v = (R_WBᵀ v_W, ω_B, joint rates), so v_pin = T v with T = blockdiag(R_WBᵀ, I₃, P), P the joint
// permutation. Differentiating, a_pin = T v̇ + Ṫ v, where Ṫ v = (−ω_B × R_WBᵀ v_W, 0, 0).
// Generalized forces transform dually: τ_ours = Tᵀ τ_pin; M_ours = Tᵀ M_pin T; world-aligned
// Jacobians: J_ours = J_pin T.

#include <pinocchio/parsers/urdf.hpp>

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Clock = std::chrono::steady_clock;

#ifndef PIN_BENCH_CXXFLAGS
#define PIN_BENCH_CXXFLAGS "unknown"
#endif

// Our joint order (body order of the Rust model = the 18-entry LCM joint order).
static const std::array<const char *, 18> OUR_JOINTS = {
  "FR_hip_joint",    "FR_thigh_joint",  "FR_calf_joint",   "FL_hip_joint",    "FL_thigh_joint",
  "FL_calf_joint",   "RR_hip_joint",    "RR_thigh_joint",  "RR_calf_joint",   "RL_hip_joint",
  "RL_thigh_joint",  "RL_calf_joint",   "FR_arm_j1_joint", "FR_arm_j2_joint", "FR_arm_j3_joint",
  "FL_arm_j1_joint", "FL_arm_j2_joint", "FL_arm_j3_joint"};

// Task frames, as in the Rust bench.
static const std::array<const char *, 6> TASK_FRAMES = {"FR_foot", "FL_foot",    "RR_foot",
                                                        "RL_foot", "FR_gripper", "FL_gripper"};

constexpr int NQ = 25, NV = 24, NJ = 18;

// Keeps the compiler from dropping a result it can see is unused (like std::hint::black_box).
template<typename T>
inline void keep(const T & x)
{
  asm volatile("" : : "g"(&x) : "memory");
}

struct Stats
{
  double median, p99, mean;
};

// Same percentile rule as the Rust bench: ns[round((n - 1) p)] of the sorted samples.
static Stats stats(std::vector<double> ns)
{
  std::sort(ns.begin(), ns.end());
  auto at = [&](double p) { return ns[(size_t)std::llround((double)(ns.size() - 1) * p)]; };
  double sum = 0.0;
  for (double x : ns)
    sum += x;
  return {at(0.5), at(0.99), sum / (double)ns.size()};
}

static double clock_overhead()
{
  std::vector<double> ns;
  ns.reserve(100000);
  for (int k = 0; k < 100000; ++k)
  {
    const auto t = Clock::now();
    ns.push_back((double)std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t).count());
  }
  return stats(ns).median;
}

// Times f(i) call by call over `calls` calls (after calls/10 warm-up calls), minus the clock's cost.
template<typename F>
static Stats time_calls(size_t calls, double overhead, F && f)
{
  for (size_t i = 0; i < calls / 10; ++i)
    f(i);
  std::vector<double> ns;
  ns.reserve(calls);
  for (size_t i = 0; i < calls; ++i)
  {
    const auto t = Clock::now();
    f(i);
    const auto dt = Clock::now() - t;
    ns.push_back(std::max(
      0.0, (double)std::chrono::duration_cast<std::chrono::nanoseconds>(dt).count() - overhead));
  }
  return stats(ns);
}

struct State
{
  // Ours, as read.
  Eigen::VectorXd q, v, a;
  // Pinocchio's.
  Eigen::VectorXd q_pin, v_pin, a_pin;
  // v_pin = T v (24 × 24) and Ṫ v (the a_pin of v̇_ours = 0).
  Eigen::MatrixXd T;
  Eigen::VectorXd Tdot_v;
};

static std::vector<std::vector<double>> read_states(const std::string & path)
{
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error(
      "cannot read " + path
      + " (run `cargo bench -p locoman-model --bench dynamics` first: it writes the states)");
  std::vector<std::vector<double>> rows;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line))
  {
    ++lineno;
    std::istringstream ss(line);
    std::vector<double> row;
    std::string tok;
    while (ss >> tok)
    {
      try
      {
        size_t used = 0;
        row.push_back(std::stod(tok, &used));
        if (used != tok.size())
          throw std::invalid_argument(tok);
      }
      catch (const std::exception &)
      {
        throw std::runtime_error(
          path + ":" + std::to_string(lineno) + ": `" + tok + "` is not a number");
      }
    }
    if (row.empty())
      continue;
    if (row.size() != (size_t)(NQ + NV + NV))
      throw std::runtime_error(
        path + ":" + std::to_string(lineno) + ": expected " + std::to_string(NQ + NV + NV)
        + " numbers (25 q, 24 v, 24 v̇), got " + std::to_string(row.size()));
    rows.push_back(std::move(row));
  }
  if (rows.empty())
    throw std::runtime_error(path + " has no states");
  return rows;
}

// Our state → Pinocchio's. jq[k], jv[k]: Pinocchio's q and v index of our joint k.
static State convert(
  const std::vector<double> & row, const std::array<int, NJ> & jq, const std::array<int, NJ> & jv)
{
  State s;
  s.q = Eigen::Map<const Eigen::VectorXd>(row.data(), NQ);
  s.v = Eigen::Map<const Eigen::VectorXd>(row.data() + NQ, NV);
  s.a = Eigen::Map<const Eigen::VectorXd>(row.data() + NQ + NV, NV);

  const Eigen::Quaterniond quat(s.q[3], s.q[4], s.q[5], s.q[6]); // (w, x, y, z)
  if (std::abs(quat.norm() - 1.0) > 1e-9)
    throw std::runtime_error("a state's base quaternion is not a unit quaternion");
  const Eigen::Matrix3d R = quat.toRotationMatrix(); // R_WB

  s.T = Eigen::MatrixXd::Zero(NV, NV);
  s.T.block<3, 3>(0, 0) = R.transpose();
  s.T.block<3, 3>(3, 3).setIdentity();
  for (int k = 0; k < NJ; ++k)
    s.T(jv[k], 6 + k) = 1.0;

  s.q_pin.resize(NQ);
  s.q_pin.head<3>() = s.q.head<3>();
  s.q_pin[3] = quat.x();
  s.q_pin[4] = quat.y();
  s.q_pin[5] = quat.z();
  s.q_pin[6] = quat.w();
  for (int k = 0; k < NJ; ++k)
    s.q_pin[jq[k]] = s.q[7 + k];

  s.v_pin = s.T * s.v;
  const Eigen::Vector3d v_B = s.v_pin.head<3>(), w_B = s.v_pin.segment<3>(3);
  s.Tdot_v = Eigen::VectorXd::Zero(NV);
  s.Tdot_v.head<3>() = -w_B.cross(v_B);
  s.a_pin = s.T * s.a + s.Tdot_v;
  return s;
}

static void symmetrize(Eigen::MatrixXd & M)
{
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
}

// ---- JSON output -------------------------------------------------------------------------------

static std::string num(double x)
{
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

static std::string vec_json(const Eigen::VectorXd & x)
{
  std::string s = "[";
  for (Eigen::Index i = 0; i < x.size(); ++i)
    s += (i ? ", " : "") + num(x[i]);
  return s + "]";
}

static std::string mat_json(const Eigen::MatrixXd & M, const std::string & indent)
{
  std::string s = "[\n";
  for (Eigen::Index r = 0; r < M.rows(); ++r)
    s += indent + "  " + vec_json(M.row(r).transpose()) + (r + 1 < M.rows() ? ",\n" : "\n");
  return s + indent + "]";
}

static void write_file(const std::string & path, const std::string & text)
{
  std::ofstream out(path);
  out << text;
  if (!out)
    throw std::runtime_error("cannot write " + path);
}

int main(int argc, char ** argv)
try
{
  if (argc < 4 || argc > 5)
  {
    std::cerr << "usage: " << argv[0] << " URDF STATES OUT_DIR [CALLS]\n";
    return 2;
  }
  const std::string urdf = argv[1], states_path = argv[2], out_dir = argv[3];
  const size_t calls = argc == 5 ? std::stoul(argv[4]) : 50000;

  pin::Model model;
  pin::urdf::buildModel(urdf, pin::JointModelFreeFlyer(), model);
  if (model.nq != NQ || model.nv != NV)
    throw std::runtime_error(
      "model has nq = " + std::to_string(model.nq) + ", nv = " + std::to_string(model.nv)
      + "; expected 25 and 24");
  pin::Data data(model);

  // Our joint k → Pinocchio's q and v indices, by name.
  std::array<int, NJ> jq, jv;
  for (int k = 0; k < NJ; ++k)
  {
    if (!model.existJointName(OUR_JOINTS[k]))
      throw std::runtime_error(std::string("no joint named ") + OUR_JOINTS[k] + " in " + urdf);
    const auto id = model.getJointId(OUR_JOINTS[k]);
    jq[k] = model.joints[id].idx_q();
    jv[k] = model.joints[id].idx_v();
  }
  std::array<pin::FrameIndex, 6> frames;
  for (int k = 0; k < 6; ++k)
  {
    if (!model.existFrame(TASK_FRAMES[k]))
      throw std::runtime_error(std::string("no frame named ") + TASK_FRAMES[k] + " in " + urdf);
    frames[k] = model.getFrameId(TASK_FRAMES[k]);
  }

  std::vector<State> states;
  for (const auto & row : read_states(states_path))
    states.push_back(convert(row, jq, jv));
  const size_t S = states.size();
  auto st = [&](size_t i) -> const State & { return states[i % S]; };

  const Eigen::VectorXd zero_a = Eigen::VectorXd::Zero(NV);
  // One Jacobian per task frame, zeroed once: Pinocchio writes only the columns of the frame's
  // support, which never change, so the others stay zero (a single shared J would keep stale
  // columns of the previous frame).
  std::array<pin::Data::Matrix6x, 6> J;
  for (auto & j : J)
    j = pin::Data::Matrix6x::Zero(6, NV);
  std::array<pin::Motion, 6> acc;

  // ---- The operations (the same work as the Rust bench's rows) ----
  auto op_fk = [&](size_t i) { pin::forwardKinematics(model, data, st(i).q_pin); };
  auto op_crba = [&](size_t i) { pin::crba(model, data, st(i).q_pin); };
  auto op_crba_sym = [&](size_t i) {
    pin::crba(model, data, st(i).q_pin);
    symmetrize(data.M);
  };
  auto op_crba_world_sym = [&](size_t i) {
    pin::crba(model, data, st(i).q_pin, pin::Convention::WORLD);
    symmetrize(data.M);
  };
  auto op_rnea = [&](size_t i) {
    const State & s = st(i);
    keep(pin::rnea(model, data, s.q_pin, s.v_pin, s.a_pin));
  };
  // Kinematics + joint Jacobians, then the six frame Jacobians. getFrameJacobian computes the
  // frame placement it needs itself (oMi * placement), as the Rust frame_jacobian does.
  auto op_jac = [&](size_t i) {
    pin::computeJointJacobians(model, data, st(i).q_pin);
    for (int k = 0; k < 6; ++k)
    {
      pin::getFrameJacobian(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED, J[k]);
      keep(J[k]);
    }
  };
  // The same with updateFramePlacements (all 55 frames), which the above does not need.
  auto op_jac_ufp = [&](size_t i) {
    pin::computeJointJacobians(model, data, st(i).q_pin);
    pin::updateFramePlacements(model, data);
    for (int k = 0; k < 6; ++k)
    {
      pin::getFrameJacobian(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED, J[k]);
      keep(J[k]);
    }
  };
  // Second-order kinematics with zero acceleration, then the classical acceleration of the six
  // frames (it reads data.oMi, data.v, data.a and the frame's placement: no frame update needed).
  auto op_jdot = [&](size_t i) {
    const State & s = st(i);
    pin::forwardKinematics(model, data, s.q_pin, s.v_pin, zero_a);
    for (int k = 0; k < 6; ++k)
    {
      acc[k] = pin::getFrameClassicalAcceleration(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED);
      keep(acc[k]);
    }
  };
  // Everything a control tick needs: M (symmetric), b + g, g, six Jacobians and J̇v. The
  // dynamics first (each runs its own forward pass), then kinematics (q, v, 0) and joint
  // Jacobians from those placements, so that data.oMi / data.v / data.a are the kinematic
  // ones when the frames are read. Checked against the separate calls below.
  auto op_full = [&](size_t i) {
    const State & s = st(i);
    pin::crba(model, data, s.q_pin);
    symmetrize(data.M);
    pin::nonLinearEffects(model, data, s.q_pin, s.v_pin);
    pin::computeGeneralizedGravity(model, data, s.q_pin);
    pin::forwardKinematics(model, data, s.q_pin, s.v_pin, zero_a);
    pin::computeJointJacobians(model, data);
    for (int k = 0; k < 6; ++k)
    {
      pin::getFrameJacobian(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED, J[k]);
      acc[k] = pin::getFrameClassicalAcceleration(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED);
    }
    keep(data.M);
    keep(data.nle);
    keep(data.g);
    keep(J);
    keep(acc);
  };

  // The same results from Pinocchio's one-pass computeAllTerms (which also computes the centre of
  // mass, its Jacobian, the centroidal momentum matrix and the energies): it leaves data.oMi,
  // data.v, data.J and data.a (at a = 0, without gravity) as the frame functions need them.
  auto op_full_cat = [&](size_t i) {
    const State & s = st(i);
    pin::computeAllTerms(model, data, s.q_pin, s.v_pin);
    symmetrize(data.M);
    for (int k = 0; k < 6; ++k)
    {
      pin::getFrameJacobian(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED, J[k]);
      acc[k] = pin::getFrameClassicalAcceleration(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED);
    }
    keep(data.M);
    keep(data.nle);
    keep(data.g);
    keep(J);
    keep(acc);
  };

  // ---- Sanity check on state 0 ----
  const State & s0 = states[0];
  const double total_mass = pin::computeTotalMass(model);
  pin::crba(model, data, s0.q_pin);
  symmetrize(data.M);
  const Eigen::MatrixXd M0 = data.M;
  const Eigen::VectorXd nle0 = pin::nonLinearEffects(model, data, s0.q_pin, s0.v_pin);
  const Eigen::VectorXd g0 = pin::computeGeneralizedGravity(model, data, s0.q_pin);
  const Eigen::VectorXd tau0 = pin::rnea(model, data, s0.q_pin, s0.v_pin, s0.a_pin);
  // b + g in our velocity convention: τ_ours at v̇_ours = 0, i.e. a_pin = Ṫ v.
  const Eigen::VectorXd bias0_pin = pin::rnea(model, data, s0.q_pin, s0.v_pin, s0.Tdot_v);
  pin::computeJointJacobians(model, data, s0.q_pin);
  pin::updateFramePlacements(model, data);
  std::array<Eigen::Vector3d, 6> pos0;
  std::array<Eigen::MatrixXd, 6> J0;
  for (int k = 0; k < 6; ++k)
  {
    pos0[k] = data.oMf[frames[k]].translation();
    pin::Data::Matrix6x Jk = pin::Data::Matrix6x::Zero(6, NV);
    pin::getFrameJacobian(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED, Jk);
    J0[k] = Jk;
  }
  std::array<Eigen::VectorXd, 6> jdot0_pin, jdot0_ours;
  pin::forwardKinematics(model, data, s0.q_pin, s0.v_pin, zero_a);
  for (int k = 0; k < 6; ++k)
    jdot0_pin[k] =
      pin::getFrameClassicalAcceleration(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED).toVector();
  pin::forwardKinematics(model, data, s0.q_pin, s0.v_pin, s0.Tdot_v);
  for (int k = 0; k < 6; ++k)
    jdot0_ours[k] =
      pin::getFrameClassicalAcceleration(model, data, frames[k], pin::LOCAL_WORLD_ALIGNED).toVector();

  // full_update must give the same as the separate calls.
  {
    double err = 0.0;
    auto check_full = [&](auto && op) {
      data = pin::Data(model); // nothing left over from the calls above
      op(0);
      err = std::max(err, (data.M - M0).cwiseAbs().maxCoeff());
      err = std::max(err, (data.nle - nle0).cwiseAbs().maxCoeff());
      err = std::max(err, (data.g - g0).cwiseAbs().maxCoeff());
      for (int k = 0; k < 6; ++k)
      {
        err = std::max(err, (J[k] - J0[k]).cwiseAbs().maxCoeff());
        err = std::max(err, (acc[k].toVector() - jdot0_pin[k]).cwiseAbs().maxCoeff());
      }
    };
    check_full(op_full);
    check_full(op_full_cat);
    // And the separate frame_jacobians_x6 / jdot_v_x6 sequences too.
    op_jac(0);
    for (int k = 0; k < 6; ++k)
      err = std::max(err, (J[k] - J0[k]).cwiseAbs().maxCoeff());
    op_jdot(0);
    for (int k = 0; k < 6; ++k)
      err = std::max(err, (acc[k].toVector() - jdot0_pin[k]).cwiseAbs().maxCoeff());
    if (!(err < 1e-9))
      throw std::runtime_error(
        "self-check failed: the timed sequences differ from the reference calls by " + num(err));
    std::printf("self-check: timed sequences match the reference calls (max |diff| %.1e)\n", err);
  }

  std::printf(
    "Pinocchio %s, %s: nq = %d, nv = %d, %d joints, %d frames, %zu states\n", PINOCCHIO_VERSION,
    urdf.c_str(), model.nq, model.nv, model.njoints, model.nframes, S);
  std::printf("state 0: total mass %.6f kg; diag(M)[0..10] (Pinocchio convention):", total_mass);
  for (int k = 0; k < 10; ++k)
    std::printf(" %.6f", M0(k, k));
  std::printf("\n");

  // Check file.
  {
    const Eigen::MatrixXd & T = s0.T;
    const std::string in = "  ";
    std::string j = "{\n";
    j += in + "\"pinocchio_version\": \"" PINOCCHIO_VERSION "\",\n";
    j += in + "\"state\": 0,\n";
    j += in + "\"total_mass\": " + num(total_mass) + ",\n";
    j += in + "\"joint_order_pinocchio\": [";
    for (int k = 1; k < model.njoints; ++k)
      j += std::string(k > 1 ? ", " : "") + "\"" + model.names[k] + "\"";
    j += "],\n";
    j += in + "\"pinocchio_v_index_of_our_joint\": [";
    for (int k = 0; k < NJ; ++k)
      j += std::string(k ? ", " : "") + std::to_string(jv[k]);
    j += "],\n";
    j += in + "\"q_pinocchio\": " + vec_json(s0.q_pin) + ",\n";
    j += in + "\"v_pinocchio\": " + vec_json(s0.v_pin) + ",\n";
    j += in + "\"a_pinocchio\": " + vec_json(s0.a_pin) + ",\n";
    j += in + "\"mass_matrix\": " + mat_json(M0, in) + ",\n";
    j += in + "\"frame_positions\": {\n";
    for (int k = 0; k < 6; ++k)
      j += in + in + "\"" + TASK_FRAMES[k] + "\": " + vec_json(pos0[k]) + (k < 5 ? ",\n" : "\n");
    j += in + "},\n";
    j += in + "\"jdot_v_pinocchio\": {\n";
    for (int k = 0; k < 6; ++k)
      j += in + in + "\"" + TASK_FRAMES[k] + "\": " + vec_json(jdot0_pin[k]) + (k < 5 ? ",\n" : "\n");
    j += in + "},\n";
    j += in + "\"ours\": {\n";
    const std::string in2 = in + in;
    j += in2 + "\"mass_matrix\": " + mat_json(T.transpose() * M0 * T, in2) + ",\n";
    j += in2 + "\"bias\": " + vec_json(T.transpose() * bias0_pin) + ",\n";
    j += in2 + "\"gravity\": " + vec_json(T.transpose() * g0) + ",\n";
    j += in2 + "\"rnea_tau\": " + vec_json(T.transpose() * tau0) + ",\n";
    j += in2 + "\"jacobians\": {\n";
    for (int k = 0; k < 6; ++k)
      j += in2 + in + "\"" + TASK_FRAMES[k] + "\": " + mat_json(J0[k] * T, in2 + in)
           + (k < 5 ? ",\n" : "\n");
    j += in2 + "},\n";
    j += in2 + "\"jdot_v\": {\n";
    for (int k = 0; k < 6; ++k)
      j += in2 + in + "\"" + TASK_FRAMES[k] + "\": " + vec_json(jdot0_ours[k])
           + (k < 5 ? ",\n" : "\n");
    j += in2 + "}\n";
    j += in + "}\n}\n";
    write_file(out_dir + "/pinocchio-check.json", j);
  }

  // ---- Timing ----
  const double overhead = clock_overhead();
  std::vector<std::pair<std::string, Stats>> results;
  results.emplace_back("forward_kinematics", time_calls(calls, overhead, op_fk));
  results.emplace_back("crba", time_calls(calls, overhead, op_crba));
  results.emplace_back("crba_symmetric", time_calls(calls, overhead, op_crba_sym));
  results.emplace_back("crba_world_symmetric", time_calls(calls, overhead, op_crba_world_sym));
  results.emplace_back("rnea", time_calls(calls, overhead, op_rnea));
  results.emplace_back("frame_jacobians_x6", time_calls(calls, overhead, op_jac));
  results.emplace_back(
    "frame_jacobians_x6_update_frame_placements", time_calls(calls, overhead, op_jac_ufp));
  results.emplace_back("jdot_v_x6", time_calls(calls, overhead, op_jdot));
  results.emplace_back("full_update", time_calls(calls, overhead, op_full));
  results.emplace_back("full_update_compute_all_terms", time_calls(calls, overhead, op_full_cat));

  std::printf(
    "\nPinocchio %s dynamics, %zu calls per row, ns per call (clock overhead %.0f ns subtracted)\n",
    PINOCCHIO_VERSION, calls, overhead);
  std::printf("%-44s %9s %9s %9s\n", "operation", "median", "p99", "mean");
  for (const auto & [name, s] : results)
    std::printf("%-44s %9.0f %9.0f %9.0f\n", name.c_str(), s.median, s.p99, s.mean);
  std::printf(
    "(crba: upper triangle only, as Pinocchio returns it; crba_symmetric also fills the lower\n"
    " triangle, as ours does: the fair comparison. Extra rows: crba_world_symmetric = Convention::WORLD;\n"
    " frame_jacobians_x6_update_frame_placements adds the (unneeded) updateFramePlacements.)\n");

  std::string j = "{\n";
  for (const auto & [name, s] : results)
    j += "  \"" + name + "\": {\"median_ns\": " + num(s.median) + ", \"p99_ns\": " + num(s.p99)
         + ", \"mean_ns\": " + num(s.mean) + "},\n";
  j += "  \"pinocchio_version\": \"" PINOCCHIO_VERSION "\",\n";
  j += "  \"calls\": " + std::to_string(calls) + ",\n";
  j += "  \"states\": " + std::to_string(S) + ",\n";
  j += "  \"clock_overhead_ns\": " + num(overhead) + ",\n";
  j += "  \"compiler_flags\": \"" PIN_BENCH_CXXFLAGS "\",\n";
  j += "  \"note\": \"crba is upper-triangle only (Pinocchio's output); crba_symmetric also fills "
       "the lower triangle and is the fair comparison with locoman-model's crba\"\n";
  j += "}\n";
  write_file(out_dir + "/pinocchio.json", j);
  std::printf("wrote %s/pinocchio.json and %s/pinocchio-check.json\n", out_dir.c_str(), out_dir.c_str());
  return 0;
}
catch (const std::exception & e)
{
  std::cerr << "pinocchio-bench: " << e.what() << "\n";
  return 1;
}
