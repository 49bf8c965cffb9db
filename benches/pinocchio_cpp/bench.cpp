// Pinocchio (C++) counterpart of benches/dynamics.rs: the same algorithms on the same arms.
//
//   bench [--seconds S] LABEL=MODEL.txt ...
//
// MODEL.txt is written by export_model.py from one of our TOML model files. The model is built
// exactly as tests/oracle/pinocchio_dynamics.py builds it (RevoluteUnaligned / PrismaticUnaligned
// joints, one body per joint, an OP_FRAME per named point). A LABEL ending in ":aligned" instead
// uses Pinocchio's axis-specialised joints (RX, RY, RZ, PX, PY, PZ) where an axis is +x, +y or +z,
// as Pinocchio's URDF parser would.
//
// Each benchmark cycles through a pool of 64 random states (q in [-pi, pi], qd in [-2, 2],
// qdd in [-5, 5]), times batches of calls and reports the median, 10th and 90th percentile of
// the per-call time over the batches. Lines starting with "result" are for run.sh's table:
//
//   result ALGORITHM LABEL MEDIAN_NS P10_NS P90_NS
//
// Where the arm has a point named "elbow", "constrained_eval" is the evaluation a Pinocchio user
// writes by hand for the braced system with the elbow on the table z = 0 (one contact, no motors,
// no friction): crba (symmetrized) + nonLinearEffects + the elbow's Jacobian and drift, then the
// LU of the augmented matrix [[M, -J_nᵀ], [J_n, 0]] [q̈; f_n] = [τ - h; -J̇_n q̇] (J_n = e_zᵀ J).
//
// If MODEL.txt has "check" lines (a state and Pinocchio's results for it, taken from the
// fixtures of tests/fixtures), the built model is verified against them first.

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <Eigen/LU>
#include <pinocchio/math.hpp>       // rpy::rpyToMatrix (Pinocchio 4 layout)
#include <pinocchio/multibody.hpp>  // Model, Data, joints, frames

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

namespace {

constexpr std::size_t kPool = 64;

// Keeps the compiler from discarding a result or hoisting work out of the timing loop.
template <class T>
inline void escape(const T* p) {
  asm volatile("" : : "g"(p) : "memory");
}

struct Arm {
  std::string label;
  pin::Model model;
  pin::FrameIndex hand = 0;
  pin::FrameIndex elbow = 0;  // 0: no point named elbow
  std::map<std::string, std::vector<double>> check;
};

[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "bench: %s\n", msg.c_str());
  std::exit(2);
}

std::vector<double> numbers(std::istringstream& in) {
  std::vector<double> v;
  double x;
  while (in >> x) v.push_back(x);
  return v;
}

pin::JointModel make_joint(const std::string& type, const Vector3d& axis, bool native) {
  const bool revolute = type == "revolute";
  if (!revolute && type != "prismatic") die("unknown joint type " + type);
  if (native) {
    for (int k = 0; k < 3; ++k) {
      if (axis == Vector3d::Unit(k)) {
        if (revolute) {
          if (k == 0) return pin::JointModelRX();
          if (k == 1) return pin::JointModelRY();
          return pin::JointModelRZ();
        }
        if (k == 0) return pin::JointModelPX();
        if (k == 1) return pin::JointModelPY();
        return pin::JointModelPZ();
      }
    }
  }
  if (revolute) return pin::JointModelRevoluteUnaligned(axis);
  return pin::JointModelPrismaticUnaligned(axis);
}

Arm load(const std::string& label, const std::string& path) {
  std::ifstream file(path);
  if (!file) die("cannot read " + path);
  const std::string suffix = ":aligned";
  const bool native = label.size() > suffix.size() &&
                      label.compare(label.size() - suffix.size(), suffix.size(), suffix) == 0;
  Arm arm;
  arm.label = label;
  pin::Model& model = arm.model;
  std::vector<pin::JointIndex> joint_of;  // link index -> joint id
  std::string line;
  while (std::getline(file, line)) {
    std::istringstream in(line);
    std::string kind, name;
    in >> kind;
    if (kind == "gravity") {
      const auto g = numbers(in);
      model.gravity = pin::Motion(Vector3d(g.at(0), g.at(1), g.at(2)), Vector3d::Zero());
    } else if (kind == "link") {
      int parent;
      std::string type;
      in >> name >> parent >> type;
      const auto v = numbers(in);
      if (v.size() != 19) die("bad link line: " + line);
      Vector3d axis(v[0], v[1], v[2]);
      axis.normalize();
      const pin::SE3 placement(pin::rpy::rpyToMatrix(v[6], v[7], v[8]),
                               Vector3d(v[3], v[4], v[5]));
      const pin::JointIndex parent_joint = parent < 0 ? 0 : joint_of.at(parent);
      const pin::JointIndex jid =
          model.addJoint(parent_joint, make_joint(type, axis, native), placement, name);
      Eigen::Matrix3d inertia;
      // v: axis 0-2, xyz 3-5, rpy 6-8, mass 9, com 10-12, ixx ixy ixz iyy iyz izz 13-18.
      inertia << v[13], v[14], v[15], v[14], v[16], v[17], v[15], v[17], v[18];
      model.appendBodyToJoint(jid, pin::Inertia(v[9], Vector3d(v[10], v[11], v[12]), inertia),
                              pin::SE3::Identity());
      joint_of.push_back(jid);
    } else if (kind == "point") {
      int link;
      in >> name >> link;
      const auto p = numbers(in);
      const pin::SE3 placement(Eigen::Matrix3d::Identity(), Vector3d(p.at(0), p.at(1), p.at(2)));
      const pin::FrameIndex fid =
          model.addFrame(pin::Frame(name, joint_of.at(link), placement, pin::OP_FRAME));
      if (name == "hand") arm.hand = fid;
      if (name == "elbow") arm.elbow = fid;
    } else if (kind == "check") {
      in >> name;
      arm.check[name] = numbers(in);
    } else if (!kind.empty()) {
      die("unknown line: " + line);
    }
  }
  if (arm.hand == 0) die(path + ": no point named hand");
  return arm;
}

// The cheapest Pinocchio path to the hand's Jacobian (LOCAL_WORLD_ALIGNED, linear rows) and
// its drift J̇q̇ (classical acceleration at q̈ = 0): one kinematics pass with v and a = 0, then
// the joint Jacobians from the poses it left in data.
void jacobian_and_drift(const pin::Model& model, pin::Data& data, const VectorXd& q,
                        const VectorXd& v, const VectorXd& zero, pin::FrameIndex frame,
                        pin::Data::Matrix6x& J, Vector3d& drift) {
  pin::forwardKinematics(model, data, q, v, zero);
  pin::computeJointJacobians(model, data);
  pin::getFrameJacobian(model, data, frame, pin::LOCAL_WORLD_ALIGNED, J);
  drift = pin::getFrameClassicalAcceleration(model, data, frame, pin::LOCAL_WORLD_ALIGNED).linear();
}

double max_error(const double* got, const std::vector<double>& want) {
  double e = 0;
  for (std::size_t i = 0; i < want.size(); ++i) e = std::max(e, std::abs(got[i] - want[i]));
  return e;
}

// Compares the model's results at the fixture's first state with the fixture's.
void verify(const Arm& arm) {
  if (arm.check.empty()) {
    std::printf("%s: no fixture state to verify the model against\n", arm.label.c_str());
    return;
  }
  const pin::Model& model = arm.model;
  pin::Data data(model);
  const auto vec = [&](const char* key) {
    const auto& x = arm.check.at(key);
    return VectorXd(Eigen::Map<const VectorXd>(x.data(), x.size()));
  };
  const VectorXd q = vec("q"), qd = vec("qd"), qdd = vec("qdd");
  const int n = model.nv;
  std::map<std::string, double> err;
  err["rnea"] = max_error(pin::rnea(model, data, q, qd, qdd).data(), arm.check.at("rnea"));
  err["bias"] = max_error(pin::nonLinearEffects(model, data, q, qd).data(), arm.check.at("bias"));
  err["gravity"] =
      max_error(pin::computeGeneralizedGravity(model, data, q).data(), arm.check.at("gravity"));
  MatrixXd M = pin::crba(model, data, q);
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Mr = M;
  err["mass_matrix"] = max_error(Mr.data(), arm.check.at("mass_matrix"));
  pin::Data::Matrix6x J = pin::Data::Matrix6x::Zero(6, n);
  Vector3d drift;
  jacobian_and_drift(model, data, q, qd, VectorXd::Zero(n), arm.hand, J, drift);
  const Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor> Jr = J.topRows<3>();
  err["hand_jacobian"] = max_error(Jr.data(), arm.check.at("hand_jacobian"));
  err["hand_drift"] = max_error(drift.data(), arm.check.at("hand_drift"));
  double worst = 0;
  std::printf("%s: model verified against the fixture, max |error|:", arm.label.c_str());
  for (const auto& [k, e] : err) {
    std::printf(" %s %.1e", k.c_str(), e);
    worst = std::max(worst, e);
  }
  std::printf("\n");
  if (!(worst < 1e-9)) die(arm.label + ": the C++ model does not reproduce the fixture");
}

struct States {
  std::vector<VectorXd> q, qd, qdd;
};

States random_states(int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  const auto draw = [&](double r) {
    std::uniform_real_distribution<double> u(-r, r);
    VectorXd x(n);
    for (int i = 0; i < n; ++i) x[i] = u(rng);
    return x;
  };
  States s;
  for (std::size_t k = 0; k < kPool; ++k) {
    s.q.push_back(draw(M_PI));
    s.qd.push_back(draw(2.0));
    s.qdd.push_back(draw(5.0));
  }
  return s;
}

struct Stat {
  double median, p10, p90;
};

// Times `f(k)` for k cycling over the pool: batches of `calls` calls, each batch at least
// ~50 µs, for `seconds` after a warm-up of a quarter of that.
Stat measure(const std::function<void(std::size_t)>& body, double seconds) {
  using clock = std::chrono::steady_clock;
  // std::function costs an indirect call per call (~1-2 ns); criterion's b.iter has a
  // closure call too. Both are negligible next to the algorithms.
  const auto batch = [&](std::size_t calls) {
    std::size_t k = 0;
    const auto t0 = clock::now();
    for (std::size_t i = 0; i < calls; ++i) {
      body(k);
      if (++k == kPool) k = 0;
    }
    return std::chrono::duration<double, std::nano>(clock::now() - t0).count();
  };
  std::size_t calls = kPool;
  while (batch(calls) < 50e3) calls *= 2;
  const auto warm_end = clock::now() + std::chrono::duration<double>(seconds / 4);
  while (clock::now() < warm_end) batch(calls);
  std::vector<double> per_call;
  const auto end = clock::now() + std::chrono::duration<double>(seconds);
  while (clock::now() < end) per_call.push_back(batch(calls) / double(calls));
  std::sort(per_call.begin(), per_call.end());
  const auto at = [&](double f) { return per_call[std::size_t(f * (per_call.size() - 1))]; };
  return {at(0.5), at(0.1), at(0.9)};
}

void report(const std::string& algorithm, const std::string& label, const Stat& s) {
  std::printf("%-28s %-20s %9.1f ns   (p10 %.1f, p90 %.1f)\n", algorithm.c_str(), label.c_str(),
              s.median, s.p10, s.p90);
  std::printf("result %s %s %.2f %.2f %.2f\n", algorithm.c_str(), label.c_str(), s.median, s.p10,
              s.p90);
  std::fflush(stdout);
}

void run(const Arm& arm, double seconds, unsigned seed) {
  const pin::Model& model = arm.model;
  pin::Data data(model);
  const int n = model.nv;
  const States s = random_states(n, seed);
  const VectorXd zero = VectorXd::Zero(n);
  pin::Data::Matrix6x J = pin::Data::Matrix6x::Zero(6, n);
  Vector3d drift;
  const std::string& l = arm.label;

  report("rnea", l, measure([&](std::size_t k) {
           escape(pin::rnea(model, data, s.q[k], s.qd[k], s.qdd[k]).data());
         }, seconds));
  // Default (LOCAL convention); fills only the upper triangle of M.
  report("crba", l, measure([&](std::size_t k) {
           escape(pin::crba(model, data, s.q[k]).data());
         }, seconds));
  report("bias_forces", l, measure([&](std::size_t k) {
           escape(pin::nonLinearEffects(model, data, s.q[k], s.qd[k]).data());
         }, seconds));
  report("gravity_torques", l, measure([&](std::size_t k) {
           escape(pin::computeGeneralizedGravity(model, data, s.q[k]).data());
         }, seconds));
  report("point_jacobian_drift", l, measure([&](std::size_t k) {
           jacobian_and_drift(model, data, s.q[k], s.qd[k], zero, arm.hand, J, drift);
           escape(J.data());
           escape(drift.data());
         }, seconds));
  if (arm.elbow != 0) {
    // Preallocated like bracing's Data: no allocation in the timed loop.
    MatrixXd K = MatrixXd::Zero(n + 1, n + 1);
    VectorXd rhs(n + 1), x(n + 1);
    Eigen::PartialPivLU<MatrixXd> lu(n + 1);
    pin::Data::Matrix6x Je = pin::Data::Matrix6x::Zero(6, n);
    Vector3d drift_e;
    report("constrained_eval", l, measure([&](std::size_t k) {
             pin::crba(model, data, s.q[k]);
             data.M.triangularView<Eigen::StrictlyLower>() =
                 data.M.transpose().triangularView<Eigen::StrictlyLower>();
             pin::nonLinearEffects(model, data, s.q[k], s.qd[k]);
             jacobian_and_drift(model, data, s.q[k], s.qd[k], zero, arm.elbow, Je, drift_e);
             K.topLeftCorner(n, n) = data.M;
             K.block(0, n, n, 1) = -Je.row(2).transpose();
             K.block(n, 0, 1, n) = Je.row(2);
             rhs.head(n) = s.qdd[k] - data.nle;  // a random input torque
             rhs[n] = -drift_e[2];
             lu.compute(K);
             x = lu.solve(rhs);
             escape(x.data());
           }, seconds));
  }
  // Building blocks: Pinocchio's kinematics passes (poses only / poses and velocities; unlike
  // bracing's they do not compute world-frame inertias or motion subspaces).
  report("forward_kinematics", l, measure([&](std::size_t k) {
           pin::forwardKinematics(model, data, s.q[k]);
           escape(data.oMi.data());
         }, seconds));
  report("forward_velocity", l, measure([&](std::size_t k) {
           pin::forwardKinematics(model, data, s.q[k], s.qd[k]);
           escape(data.v.data());
         }, seconds));
  // Variants, for reference: CRBA in the WORLD convention, and CRBA with the lower triangle
  // filled in (bracing's crba returns the full symmetric matrix).
  report("crba[world]", l, measure([&](std::size_t k) {
           escape(pin::crba(model, data, s.q[k], pin::Convention::WORLD).data());
         }, seconds));
  report("crba[+symmetrize]", l, measure([&](std::size_t k) {
           pin::crba(model, data, s.q[k]);
           data.M.triangularView<Eigen::StrictlyLower>() =
               data.M.transpose().triangularView<Eigen::StrictlyLower>();
           escape(data.M.data());
         }, seconds));
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 1.0;
  std::vector<Arm> arms;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seconds" && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else if (a.find('=') != std::string::npos) {
      arms.push_back(load(a.substr(0, a.find('=')), a.substr(a.find('=') + 1)));
    } else {
      die("usage: bench [--seconds S] LABEL=MODEL.txt ...");
    }
  }
  if (arms.empty()) die("usage: bench [--seconds S] LABEL=MODEL.txt ...");
  std::printf("Pinocchio %s, Eigen %d.%d.%d, %.1f s per benchmark, pool of %zu states\n",
              PINOCCHIO_VERSION, EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION,
              seconds, kPool);
  for (const Arm& arm : arms) verify(arm);
  unsigned seed = 1;
  for (const Arm& arm : arms) run(arm, seconds, seed++);
  return 0;
}
