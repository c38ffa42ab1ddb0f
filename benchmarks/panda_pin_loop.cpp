// RFTSC (17) of Zhao et al. on the Franka Panda, as a C++ loop over Pinocchio's own algorithms:
// the same law, RK4, dt and scenario as benchmarks/panda_nj.py's Python loop (pin.crba and
// pin.nonLinearEffects on the nominal model for the law, pin.aba four times per RK4 step on the
// plant, with and without the payload). Built by benchmarks/panda_nj.py against the pin wheel's
// headers and libraries; reads its parameters from a text file (argv[1]):
//   urdf arm mass_scale payload_mass payload_com[3] k1 k2 alpha delta b[3] start[7] goal[7]
//   duration amp[7] omega t_on t_off t_switch dt n_ticks x0[14] n_runs
// n_runs = 1: one run, prints the final state and the seconds of the loop;
// n_runs > 1: n_runs runs (x0 shifted by 1e-4 rad per run on joint 1) spread over OpenMP
// threads, prints the wall seconds.
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>
#ifdef _OPENMP
#include <omp.h>
#endif

using namespace pinocchio;
using Vec = Eigen::VectorXd;

struct Params {
  std::string urdf;
  double arm, mass_scale, payload_mass, com[3], k1, k2, alpha, delta, b[3], start[7], goal[7], duration, amp[7], omega, t_on, t_off, t_switch, dt;
  long n_ticks, n_runs;
  double x0[14];
};

static Model panda_model(const Params &p, double scale, bool payload) {
  Model full;
  pinocchio::urdf::buildModel(p.urdf, full);
  std::vector<JointIndex> lock = {full.getJointId("panda_finger_joint1"), full.getJointId("panda_finger_joint2")};
  Model model = buildReducedModel(full, lock, neutral(full));
  model.armature = Vec::Constant(model.nv, p.arm);
  for (JointIndex i = 1; i < (JointIndex)model.njoints; ++i) {
    const Inertia &I = model.inertias[i];
    Symmetric3 rot = I.inertia();
    rot.data() *= scale;
    model.inertias[i] = Inertia(scale * I.mass(), I.lever(), rot);
  }
  if (payload) {
    const Frame &fr = model.frames[model.getFrameId("panda_link8")];
    Eigen::Vector3d c(p.com[0], p.com[1], p.com[2]);
    model.inertias[fr.parentJoint] = model.inertias[fr.parentJoint] + fr.placement.act(Inertia(p.payload_mass, c, Symmetric3::Zero()));
  }
  return model;
}

struct Loop {
  const Params &p;
  const Model &before, &after, &nominal;
  Data db, da, dn;
  Loop(const Params &p_, const Model &b, const Model &a, const Model &n) : p(p_), before(b), after(a), nominal(n), db(b), da(a), dn(n) {}

  static double sig(double v, double a) { return std::pow(std::fabs(v), a) * ((v > 0) - (v < 0)); }

  Vec control(double t, const Vec &q, const Vec &qd) {
    const int n = 7;
    double s = std::min(std::max(t / p.duration, 0.0), 1.0);
    double blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    Vec z(n), v(n);
    for (int i = 0; i < n; i++) {
      double qr = p.start[i] + (p.goal[i] - p.start[i]) * blend;
      double x1 = q[i] - qr;
      z[i] = qd[i] + p.k1 * sig(x1, p.alpha);
      double ax = std::fabs(x1), base = ax > 0 ? ax : p.delta;
      double phi_dot = -p.k1 * (qd[i] == 0 ? 0.0 : p.alpha * std::pow(base, p.alpha - 1.0) * qd[i]);
      v[i] = phi_dot - x1 - p.k2 * sig(z[i], p.alpha);
    }
    crba(nominal, dn, q);
    dn.M.triangularView<Eigen::StrictlyLower>() = dn.M.transpose().triangularView<Eigen::StrictlyLower>();
    Vec tau = dn.M * v + nonLinearEffects(nominal, dn, q, qd);
    Vec w = dn.M.llt().solve(z);
    double nw = w.norm();
    double rho = p.b[0] + p.b[1] * q.norm() + p.b[2] * qd.squaredNorm();
    if (nw > 0) tau -= rho * w / nw;
    return tau;
  }

  Vec field(double t, const Vec &x, const Vec &u) {
    const int n = 7;
    Vec tau = u;
    if (p.t_on <= t && t < p.t_off)
      for (int i = 0; i < n; i++) tau[i] += p.amp[i] * std::sin(p.omega * t);
    Vec q = x.head(n), qd = x.tail(n);
    Vec out(2 * n);
    out.head(n) = qd;
    out.tail(n) = t >= p.t_switch ? aba(after, da, q, qd, tau) : aba(before, db, q, qd, tau);
    return out;
  }

  Vec run(Vec x) {
    const double h = p.dt;
    for (long j = 0; j < p.n_ticks; j++) {
      double t = j * h;
      Vec u = control(t, x.head(7), x.tail(7));
      Vec k1 = field(t, x, u);
      Vec k2 = field(t + h / 2, x + h / 2 * k1, u);
      Vec k3 = field(t + h / 2, x + h / 2 * k2, u);
      Vec k4 = field(t + h, x + h * k3, u);
      x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    return x;
  }
};

int main(int argc, char **argv) {
  if (argc < 2) { std::fprintf(stderr, "usage: %s params.txt\n", argv[0]); return 2; }
  std::ifstream in(argv[1]);
  Params p;
  in >> p.urdf >> p.arm >> p.mass_scale >> p.payload_mass;
  for (double &c : p.com) in >> c;
  in >> p.k1 >> p.k2 >> p.alpha >> p.delta;
  for (double &c : p.b) in >> c;
  for (double &c : p.start) in >> c;
  for (double &c : p.goal) in >> c;
  in >> p.duration;
  for (double &c : p.amp) in >> c;
  in >> p.omega >> p.t_on >> p.t_off >> p.t_switch >> p.dt >> p.n_ticks;
  for (double &c : p.x0) in >> c;
  in >> p.n_runs;
  if (!in) { std::fprintf(stderr, "could not read %s\n", argv[1]); return 2; }
  const Model before = panda_model(p, 1.0, false), after = panda_model(p, 1.0, true), nominal = panda_model(p, p.mass_scale, false);
  Vec x0 = Eigen::Map<Vec>(p.x0, 14);
  auto t0 = std::chrono::steady_clock::now();
  if (p.n_runs <= 1) {
    Loop loop(p, before, after, nominal);
    Vec x = loop.run(x0);
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("seconds %.9g\nstate", secs);
    for (int i = 0; i < 14; i++) std::printf(" %.17g", x[i]);
    std::printf("\n");
    return 0;
  }
  double check = 0.0;
#pragma omp parallel reduction(+ : check)
  {
    Loop loop(p, before, after, nominal);
#pragma omp for schedule(dynamic, 1)
    for (long r = 0; r < p.n_runs; r++) {
      Vec x = x0;
      x[0] += 1e-4 * r;
      check += loop.run(x)[0];
    }
  }
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int threads = 1;
#ifdef _OPENMP
  threads = omp_get_max_threads();
#endif
  std::printf("seconds %.9g\nthreads %d\ncheck %.17g\n", secs, threads, check);
  return 0;
}
