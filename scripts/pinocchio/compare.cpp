// The Pinocchio side of scripts/pinocchio/compare.sh: robopt's robust cost
// of one design of a DH arm (docs/model.md §7), computed with Pinocchio's
// rigid-body algorithms, header-only.
//
//   compare check ARM           the nominal run without disturbance (final
//                               tool point) and every corner's error without
//                               disturbance, to check that it is robopt's arm
//   compare bench ARM SECONDS [aba|crba]
//                               candidates costed back to back for about
//                               SECONDS: throughput in corner-steps/s
//
// ARM is the plain-text arm description written by arm.py from a robopt
// problem file and one design (see there for the format). compare.sh builds
// this file header-only (no Pinocchio library linked): with P the wheel's
// site-packages/cmeel.prefix/include,
//   g++ -std=c++17 -O3 -march=native -DNDEBUG -DBOOST_MPL_LIMIT_LIST_SIZE=30
//     -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
//     -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -isystem P -isystem P/eigen3
//     compare.cpp -o compare
//
// The arm. Joint i turns about z of frame i-1, and frame i follows from
// frame i-1 by A_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (standard
// DH). In Pinocchio joint i is a revolute-z joint whose frame is frame i-1
// turned by theta_i + q_i; frame i is that joint frame times the constant
// X_i = Tz(d_i) Tx(a_i) Rx(alpha_i). So joint i sits at X_{i-1} Rz(theta_i)
// in joint i-1 (X_0 = identity, the base), link body i (given in frame i) is
// attached to joint i through X_i, and the tool point (frame n) is X_n tool.
// Link body i: a solid cylinder of radius rho from r = (-a, -d sin alpha,
// -d cos alpha) to 0 in frame i, centre of mass r/2, L = sqrt(a^2 + d^2),
// u = r/L, inertia about the centre of mass
// m (3 rho^2 + L^2)/12 (I - u u^T) + m rho^2/2 u u^T; for L = 0 the disc
// m rho^2/4 (I + e_z e_z^T).
//
// One candidate (what robopt's CostModel::corner_errors does for one design):
//   1. the corner arms: the orthogonal array L_{2^p} (smallest p with
//      2^(p-1) >= k, k noise factors = parameters with a tolerance, taken
//      key-major: all a, then d, alpha, theta, m), factor f on the f-th
//      odd-popcount column, level 1 + parity(popcount(j & bitrev_p(r))),
//      level 1 = nominal - tolerance, level 2 = nominal + tolerance; each
//      corner's Pinocchio model is updated in place (placements, inertias);
//   2. the plan: q(t) = qs + (qf - qs) r(t/Tg) (cubic or quintic),
//      N = round(Tg/dt), commanded torque tau_c(k) = rnea(nominal; q, qd, qdd)
//      + B qd at t = k dt;
//   3. every corner: q_0 = qs, qd_0 = 0, for k = 0 ... N-1
//      tau = tau_c(k) + n_k, qdd = aba(corner; q_k, qd_k, tau - B qd_k),
//      q_{k+1} = q_k + dt qd_k, qd_{k+1} = qd_k + dt qdd (fused multiply-add,
//      as robopt), then the error |FK(corner; q_N) - FK(nominal; qf)|.
// The disturbance n_k is AR(1) per joint (phi, sigma of the problem file),
// drawn once before timing with std::mt19937_64, one realisation per corner
// reused by every candidate (robopt's default common random numbers draw
// theirs once too, from ChaCha8: same statistics, other numbers). `check`
// runs without it. `crba` replaces step 3's aba by Pinocchio's CRBA + sparse
// Cholesky (robopt's own kernel's algorithm) as a second Pinocchio figure.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::VectorXd;

namespace {

enum Key { A = 0, D, ALPHA, THETA, MASS, KEYS };

struct Link {
  double value[KEYS];      // a, d, alpha, theta, m (design applied)
  double tolerance[KEYS];  // the +-3 sigma half-widths, 0 = exact
  double radius = 0.0;
  double friction = 0.0;
};

struct Arm {
  int n = 0;
  Vector3d gravity, tool;
  double dt = 0.0, duration = 0.0, phi = 0.0;
  bool quintic = false;
  VectorXd start_q, destination_q, sigma, friction;
  std::vector<Link> links;
};

[[noreturn]] void fail(const std::string &message) {
  std::fprintf(stderr, "compare: %s\n", message.c_str());
  std::exit(2);
}

Arm read_arm(const char *path) {
  std::ifstream in(path);
  if (!in) fail(std::string("cannot read ") + path);
  Arm arm;
  auto numbers = [&](const char *label, int count) {
    std::string word;
    if (!(in >> word) || word != label) fail(std::string("expected ") + label + " in " + path);
    VectorXd v(count);
    for (int i = 0; i < count; ++i)
      if (!(in >> v[i])) fail(std::string("bad numbers after ") + label);
    return v;
  };
  arm.n = static_cast<int>(numbers("joints", 1)[0]);
  if (arm.n < 1 || arm.n > 7) fail("1 to 7 joints");
  arm.gravity = numbers("gravity", 3);
  arm.tool = numbers("tool", 3);
  arm.dt = numbers("dt", 1)[0];
  std::string word, law;
  in >> word >> law;
  if (word != "trajectory" || (law != "cubic" && law != "quintic")) fail("trajectory cubic|quintic");
  arm.quintic = law == "quintic";
  arm.duration = numbers("duration", 1)[0];
  arm.start_q = numbers("start_q", arm.n);
  arm.destination_q = numbers("destination_q", arm.n);
  arm.phi = numbers("phi", 1)[0];
  arm.sigma = numbers("torque_sigma", arm.n);
  arm.friction.resize(arm.n);
  for (int i = 0; i < arm.n; ++i) {
    VectorXd v = numbers("link", 2 * KEYS + 2);
    Link link;
    for (int k = 0; k < KEYS; ++k) {
      link.value[k] = v[k];
      link.tolerance[k] = v[KEYS + k];
    }
    link.radius = v[2 * KEYS];
    link.friction = v[2 * KEYS + 1];
    arm.friction[i] = link.friction;
    arm.links.push_back(link);
  }
  return arm;
}

Matrix3d rot_x(double angle) { return Eigen::AngleAxisd(angle, Vector3d::UnitX()).toRotationMatrix(); }
Matrix3d rot_z(double angle) { return Eigen::AngleAxisd(angle, Vector3d::UnitZ()).toRotationMatrix(); }

// X_i = Tz(d) Tx(a) Rx(alpha): frame i in the frame of joint i.
pin::SE3 link_offset(const double *p) { return pin::SE3(rot_x(p[ALPHA]), Vector3d(p[A], 0.0, p[D])); }

// The link body in frame i (docs/model.md §7 "Link bodies").
pin::Inertia link_body(const double *p, double rho) {
  const double a = p[A], d = p[D], m = p[MASS];
  const Vector3d r(-a, -d * std::sin(p[ALPHA]), -d * std::cos(p[ALPHA]));
  const double length = std::sqrt(a * a + d * d);
  Matrix3d inertia;
  if (length == 0.0) {
    inertia = m * rho * rho / 4.0 * (Matrix3d::Identity() + Vector3d::UnitZ() * Vector3d::UnitZ().transpose());
  } else {
    const Vector3d u = r / length;
    const Matrix3d uu = u * u.transpose();
    inertia = m * (3.0 * rho * rho + length * length) / 12.0 * (Matrix3d::Identity() - uu) + m * rho * rho / 2.0 * uu;
  }
  return pin::Inertia(m, r / 2.0, inertia);
}

// One arm's parameters: params[i][key] of link i.
using Params = std::vector<std::array<double, KEYS>>;

Params nominal_params(const Arm &arm) {
  Params p(arm.n);
  for (int i = 0; i < arm.n; ++i)
    for (int k = 0; k < KEYS; ++k) p[i][k] = arm.links[i].value[k];
  return p;
}

// Writes the parameters into a model built by new_model (in place, as a
// corner arm is set up for each candidate).
void set_params(pin::Model &model, const Arm &arm, const Params &p) {
  for (int i = 0; i < arm.n; ++i) {
    const pin::SE3 parent = i == 0 ? pin::SE3::Identity() : link_offset(p[i - 1].data());
    model.jointPlacements[i + 1] = parent * pin::SE3(rot_z(p[i][THETA]), Vector3d::Zero());
    model.inertias[i + 1] = link_offset(p[i].data()).act(link_body(p[i].data(), arm.links[i].radius));
  }
}

pin::Model new_model(const Arm &arm, const Params &p) {
  pin::Model model;
  model.gravity.linear(arm.gravity);
  for (int i = 0; i < arm.n; ++i)
    model.addJoint(i, pin::JointModelRZ(), pin::SE3::Identity(), "joint" + std::to_string(i + 1));
  set_params(model, arm, p);
  return model;
}

// The tool point in frame 0 at q.
Vector3d tool_point(const pin::Model &model, pin::Data &data, const Arm &arm, const Params &p, const VectorXd &q) {
  pin::forwardKinematics(model, data, q);
  return data.oMi[arm.n].act(link_offset(p[arm.n - 1].data()).act(arm.tool));
}

// The orthogonal array's corners (docs/model.md §7).
struct Corners {
  std::vector<std::pair<int, int>> factors;  // (link, key), key-major
  std::vector<Params> params;                // one per run
  int p = 0;
};

int popcount(unsigned x) { return __builtin_popcount(x); }

Corners corners_of(const Arm &arm) {
  Corners c;
  for (int k = 0; k < KEYS; ++k)
    for (int i = 0; i < arm.n; ++i)
      if (arm.links[i].tolerance[k] != 0.0) c.factors.emplace_back(i, k);
  const int factors = static_cast<int>(c.factors.size());
  const Params nominal = nominal_params(arm);
  if (factors == 0) {
    c.params.push_back(nominal);
    return c;
  }
  int p = 1;
  while ((1 << (p - 1)) < factors) ++p;
  c.p = p;
  std::vector<unsigned> columns;
  for (unsigned j = 1; j < (1u << p) && static_cast<int>(columns.size()) < factors; ++j)
    if (popcount(j) % 2 == 1) columns.push_back(j);
  for (unsigned r = 0; r < (1u << p); ++r) {
    unsigned reversed = 0;
    for (int b = 0; b < p; ++b)
      if (r & (1u << b)) reversed |= 1u << (p - 1 - b);
    Params run = nominal;
    for (int f = 0; f < factors; ++f) {
      const auto [i, k] = c.factors[f];
      const int level = 1 + popcount(columns[f] & reversed) % 2;
      run[i][k] = nominal[i][k] + (level == 1 ? -1.0 : 1.0) * arm.links[i].tolerance[k];
      if (k == MASS && !(run[i][k] > 0.0)) fail("a corner pushes a mass to 0 or below");
    }
    c.params.push_back(run);
  }
  return c;
}

// The time law r(s) and its derivatives (the expressions robopt uses).
void time_law(bool quintic, double s, double &r, double &dr, double &ddr) {
  if (quintic) {
    const double s2 = s * s;
    r = s2 * s * (10.0 + s * (-15.0 + 6.0 * s));
    dr = 30.0 * s2 * (1.0 - s) * (1.0 - s);
    ddr = 60.0 * s * (1.0 + s * (-3.0 + 2.0 * s));
  } else {
    r = s * s * (3.0 - 2.0 * s);
    dr = 6.0 * s * (1.0 - s);
    ddr = 6.0 - 12.0 * s;
  }
}

int steps_of(const Arm &arm) { return static_cast<int>(std::round(arm.duration / arm.dt)); }

// tau_c(k) at out[k n + j]: rnea of the nominal arm along the trajectory,
// plus the viscous friction B qd.
void plan(const Arm &arm, const pin::Model &nominal, pin::Data &data, std::vector<double> &out) {
  const int n = arm.n, steps = steps_of(arm);
  const double inv_t = 1.0 / arm.duration;
  VectorXd q(n), qd(n), qdd(n);
  out.resize(static_cast<size_t>(steps) * n);
  for (int k = 0; k < steps; ++k) {
    double r, dr, ddr;
    time_law(arm.quintic, static_cast<double>(k) * arm.dt / arm.duration, r, dr, ddr);
    for (int j = 0; j < n; ++j) {
      const double delta = arm.destination_q[j] - arm.start_q[j];
      q[j] = arm.start_q[j] + delta * r;
      qd[j] = delta * (dr * inv_t);
      qdd[j] = delta * (ddr * inv_t * inv_t);
    }
    const VectorXd &tau = pin::rnea(nominal, data, q, qd, qdd);
    for (int j = 0; j < n; ++j) out[static_cast<size_t>(k) * n + j] = tau[j] + arm.friction[j] * qd[j];
  }
}

enum class Fd { Aba, Crba };

// One corner's run; returns q_N. noise: n_k at [k n + j], or nullptr.
template <Fd fd>
void simulate(const Arm &arm, const pin::Model &model, pin::Data &data, const std::vector<double> &commanded,
              const double *noise, VectorXd &q, VectorXd &qd, VectorXd &tau) {
  const int n = arm.n, steps = steps_of(arm);
  const double dt = arm.dt;
  q = arm.start_q;
  qd.setZero(n);
  for (int k = 0; k < steps; ++k) {
    const double *tc = &commanded[static_cast<size_t>(k) * n];
    for (int j = 0; j < n; ++j) {
      const double applied = noise ? tc[j] + noise[static_cast<size_t>(k) * n + j] : tc[j];
      tau[j] = applied - arm.friction[j] * qd[j];
    }
    if constexpr (fd == Fd::Aba) {
      const VectorXd &qdd = pin::aba(model, data, q, qd, tau);
      for (int j = 0; j < n; ++j) {
        q[j] = std::fma(dt, qd[j], q[j]);
        qd[j] = std::fma(dt, qdd[j], qd[j]);
      }
    } else {
      pin::crba(model, data, q);  // upper triangle of M, all cholesky::decompose reads
      tau -= pin::nonLinearEffects(model, data, q, qd);
      pin::cholesky::decompose(model, data);
      pin::cholesky::solve(model, data, tau);  // tau := M^-1 (tau - c)
      for (int j = 0; j < n; ++j) {
        q[j] = std::fma(dt, qd[j], q[j]);
        qd[j] = std::fma(dt, tau[j], qd[j]);
      }
    }
  }
}

std::vector<double> ar1(const Arm &arm, std::mt19937_64 &rng) {
  const int n = arm.n, steps = steps_of(arm);
  std::vector<double> out(static_cast<size_t>(steps) * n);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int j = 0; j < n; ++j) {
    double x = arm.sigma[j] * normal(rng);
    const double innovation = arm.sigma[j] * std::sqrt(1.0 - arm.phi * arm.phi);
    for (int k = 0; k < steps; ++k) {
      if (k > 0) x = arm.phi * x + innovation * normal(rng);
      out[static_cast<size_t>(k) * n + j] = x;
    }
  }
  return out;
}

struct Setup {
  Arm arm;
  Corners corners;
  Params nominal;
  pin::Model nominal_model;
  std::vector<pin::Model> models;
  Vector3d desired;
};

Setup setup(const char *path) {
  Setup s;
  s.arm = read_arm(path);
  s.corners = corners_of(s.arm);
  s.nominal = nominal_params(s.arm);
  s.nominal_model = new_model(s.arm, s.nominal);
  for (const Params &p : s.corners.params) s.models.push_back(new_model(s.arm, p));
  pin::Data data(s.nominal_model);
  s.desired = tool_point(s.nominal_model, data, s.arm, s.nominal, s.arm.destination_q);
  return s;
}

int check(const char *path) {
  Setup s = setup(path);
  const Arm &arm = s.arm;
  pin::Data data(s.nominal_model);
  std::vector<double> commanded;
  plan(arm, s.nominal_model, data, commanded);
  VectorXd q(arm.n), qd(arm.n), tau(arm.n);
  simulate<Fd::Aba>(arm, s.nominal_model, data, commanded, nullptr, q, qd, tau);
  const Vector3d end = tool_point(s.nominal_model, data, arm, s.nominal, q);
  std::printf("steps %d\n", steps_of(arm));
  std::printf("final_position %.17g %.17g %.17g\n", end[0], end[1], end[2]);
  std::printf("desired_point %.17g %.17g %.17g\n", s.desired[0], s.desired[1], s.desired[2]);
  std::printf("final_q");
  for (int j = 0; j < arm.n; ++j) std::printf(" %.17g", q[j]);
  std::printf("\ncorner_errors");
  double sum = 0.0;
  for (size_t r = 0; r < s.models.size(); ++r) {
    pin::Data d(s.models[r]);
    simulate<Fd::Aba>(arm, s.models[r], d, commanded, nullptr, q, qd, tau);
    const double error = (tool_point(s.models[r], d, arm, s.corners.params[r], q) - s.desired).norm();
    sum += error;
    std::printf(" %.17g", error);
  }
  std::printf("\nmean_error %.17g\n", sum / static_cast<double>(s.models.size()));
  return 0;
}

template <Fd fd>
int bench(const char *path, double seconds) {
  Setup s = setup(path);
  const Arm &arm = s.arm;
  const size_t runs = s.models.size();
  std::mt19937_64 rng(2024);
  std::vector<std::vector<double>> noise;
  for (size_t r = 0; r < runs; ++r) noise.push_back(ar1(arm, rng));
  std::vector<pin::Data> datas;
  for (const pin::Model &m : s.models) datas.emplace_back(m);
  pin::Data nominal_data(s.nominal_model);
  std::vector<double> commanded;
  VectorXd q(arm.n), qd(arm.n), tau(arm.n);
  using clock = std::chrono::steady_clock;
  double t_setup = 0.0, t_plan = 0.0, t_sim = 0.0, checksum = 0.0;
  long candidates = 0;
  const auto started = clock::now();
  do {
    const auto t0 = clock::now();
    set_params(s.nominal_model, arm, s.nominal);
    for (size_t r = 0; r < runs; ++r) set_params(s.models[r], arm, s.corners.params[r]);
    const auto t1 = clock::now();
    plan(arm, s.nominal_model, nominal_data, commanded);
    const Vector3d desired = tool_point(s.nominal_model, nominal_data, arm, s.nominal, arm.destination_q);
    const auto t2 = clock::now();
    for (size_t r = 0; r < runs; ++r) {
      simulate<fd>(arm, s.models[r], datas[r], commanded, noise[r].data(), q, qd, tau);
      checksum += (tool_point(s.models[r], datas[r], arm, s.corners.params[r], q) - desired).norm();
    }
    const auto t3 = clock::now();
    t_setup += std::chrono::duration<double>(t1 - t0).count();
    t_plan += std::chrono::duration<double>(t2 - t1).count();
    t_sim += std::chrono::duration<double>(t3 - t2).count();
    ++candidates;
  } while (std::chrono::duration<double>(clock::now() - started).count() < seconds);
  const double corner_steps = static_cast<double>(candidates) * static_cast<double>(runs) * steps_of(arm);
  std::printf(
      "corner_steps_per_s %.6g sim_corner_steps_per_s %.6g plan_s %.6g setup_s %.6g candidate_s %.6g "
      "candidates %ld runs %zu steps %d mean_error %.6g\n",
      corner_steps / (t_setup + t_plan + t_sim), corner_steps / t_sim, t_plan / candidates, t_setup / candidates,
      (t_setup + t_plan + t_sim) / candidates, candidates, runs, steps_of(arm),
      checksum / static_cast<double>(candidates * runs));
  return 0;
}

}  // namespace

int main(int argc, char **argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "check" && argc == 3) return check(argv[2]);
  if (mode == "bench" && (argc == 4 || argc == 5)) {
    const double seconds = std::atof(argv[3]);
    const std::string fd = argc == 5 ? argv[4] : "aba";
    if (fd == "aba") return bench<Fd::Aba>(argv[2], seconds);
    if (fd == "crba") return bench<Fd::Crba>(argv[2], seconds);
  }
  std::fprintf(stderr, "usage: compare check ARM | compare bench ARM SECONDS [aba|crba]\n");
  return 2;
}
