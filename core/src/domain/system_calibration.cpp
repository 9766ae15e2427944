// System calibration from the finger's own motions (system_calibration.hpp; paper §9,
// domain/README.md §8.2): Levenberg–Marquardt (least_squares.hpp) on the fingertip's pixel
// error in both cameras, with the parameters' gauge fixed so that the problem has a unique answer.
#include "rhecs/domain/system_calibration.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include "../engine/text.hpp"
#include "least_squares.hpp"
#include "rhecs/domain/triangulation.hpp"

namespace rhecs {

const char* toString(SystemCalibrationErrorCode code) {
  switch (code) {
    case SystemCalibrationErrorCode::InvalidInput: return "invalid input";
    case SystemCalibrationErrorCode::TooFewPoses: return "too few poses";
    case SystemCalibrationErrorCode::Unseen: return "unseen";
    case SystemCalibrationErrorCode::Degenerate: return "degenerate";
    case SystemCalibrationErrorCode::NoConvergence: return "no convergence";
  }
  return "unknown";
}

SystemCalibrationError::SystemCalibrationError(SystemCalibrationErrorCode code, const std::string& message)
    : std::runtime_error(std::string("system calibration: ") + toString(code) + ": " + message), code_(code) {}

namespace {

using Code = SystemCalibrationErrorCode;
[[noreturn]] void fail(Code code, const std::string& message) { throw SystemCalibrationError(code, message); }

const char* const kCameraName[2] = {"camera 1 (left)", "camera 2 (right)"};

Eigen::Matrix3d expSo3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  return angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
}
Eigen::Vector3d logSo3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd a(R);
  return a.angle() * a.axis();
}

// ---- the parameters (domain/README.md §8.2) -----------------------------------------------------
//
// p = [base_m (3), base_rx, base_ry, δ (3), (l2, l3, l4), (right ω (3), right t (3))]. Two
// directions are not parameters because the fingertip cannot tell them from others (the gauge):
// a rotation of the base about its own θ1 axis is θ1's offset (base_rz_rad keeps its starting
// value, joint_offset_1_rad takes it all), and l1 moves the tip along that axis as the base
// position does (l1 keeps its value). The right camera is x_c2 = R_rel x_c1 + t_rel relative to
// the left, R_rel = exp(ω); the left camera fixes the world frame.

struct Layout {
  bool links = false, extrinsics = false, intrinsics = false;
  Eigen::Index size() const { return intrinsicsAt() + (intrinsics ? 6 : 0); }
  Eigen::Index extrinsicsAt() const { return 8 + (links ? 3 : 0); }
  Eigen::Index intrinsicsAt() const { return extrinsicsAt() + (extrinsics ? 6 : 0); }
};

std::vector<std::string> parameterNames(const Layout& L) {
  std::vector<std::string> n = {"base_x_m", "base_y_m", "base_z_m", "base_rx_rad", "base_ry_rad",
                                "joint_offset_1_rad", "joint_offset_2_rad", "joint_offset_3_rad"};
  if (L.links) n.insert(n.end(), {"l2_m", "l3_m", "l4_m"});
  if (L.extrinsics)
    n.insert(n.end(), {"right_rx_rad", "right_ry_rad", "right_rz_rad", "right_tx_m", "right_ty_m", "right_tz_m"});
  if (L.intrinsics)
    n.insert(n.end(), {"focal_1_m", "centre_x_1_px", "centre_y_1_px", "focal_2_m", "centre_x_2_px", "centre_y_2_px"});
  return n;
}

/// The right camera relative to the left: x_c2 = R_rel x_c1 + t_rel (from x_c = Rᵀ x_w + T).
void relativePose(const StereoRig& rig, Eigen::Matrix3d& R_rel, Eigen::Vector3d& t_rel) {
  const CameraPose &a = rig.camera[0].pose(), &b = rig.camera[1].pose();
  R_rel = b.R.transpose() * a.R;
  t_rel = b.T - R_rel * a.T;
}

Eigen::VectorXd startVector(const Layout& L, const FingerKinematics& finger, const StereoRig& rig) {
  const FingerGeometry& g = finger.geometry();
  Eigen::VectorXd p(L.size());
  p << g.base_m, 0.0, 0.0, g.joint_offset_rad, Eigen::VectorXd::Zero(L.size() - 8);
  if (L.links) p.segment<3>(8) << g.l2_m, g.l3_m, g.l4_m;
  if (L.extrinsics) {
    Eigen::Matrix3d R_rel;
    Eigen::Vector3d t_rel;
    relativePose(rig, R_rel, t_rel);
    p.segment<3>(L.extrinsicsAt()) = logSo3(R_rel);
    p.segment<3>(L.extrinsicsAt() + 3) = t_rel;
  }
  for (int c = 0; c < 2 && L.intrinsics; ++c) {
    const TsaiIntrinsics& k = rig.camera[c].intrinsics();
    p.segment<3>(L.intrinsicsAt() + 3 * c) << k.focal_m, k.centre_x_px, k.centre_y_px;
  }
  return p;
}

/// Typical magnitudes of the corrections (1 cm, 10 mrad, 1 % of f, 1 px): the LM's scaling
/// (least_squares.hpp).
Eigen::VectorXd scales(const Layout& L, const StereoRig& rig) {
  Eigen::VectorXd s = Eigen::VectorXd::Constant(L.size(), 0.01);
  for (int c = 0; c < 2 && L.intrinsics; ++c)
    s.segment<3>(L.intrinsicsAt() + 3 * c) << 0.01 * rig.camera[c].intrinsics().focal_m, 1.0, 1.0;
  return s;
}

FingerKinematics fingerOf(const Eigen::VectorXd& p, const Layout& L, const FingerKinematics& start) {
  FingerGeometry g = start.geometry();
  g.base_m = p.head<3>();
  // The tilt (base_rx, base_ry) turns the base about its own x and y axes from the start's
  // orientation, never about its θ1 axis (the gauge). A level start takes the tilt as it is.
  const Eigen::Vector3d tilt(p[3], p[4], 0.0);
  g.base_rotation_rad = start.geometry().base_rotation_rad.isZero() ? tilt : logSo3(start.geometry().baseRotation() * expSo3(tilt));
  g.joint_offset_rad = p.segment<3>(5);
  if (L.links) g.l2_m = p[8], g.l3_m = p[9], g.l4_m = p[10];
  return FingerKinematics(g, start.limits());
}

StereoRig rigOf(const Eigen::VectorXd& p, const Layout& L, const StereoRig& start) {
  StereoRig rig = start;
  if (L.extrinsics) {
    const Eigen::Matrix3d R_rel = expSo3(p.segment<3>(L.extrinsicsAt()));
    const CameraPose& left = start.camera[0].pose();
    rig.camera[1].setPose(CameraPose{left.R * R_rel.transpose(), p.segment<3>(L.extrinsicsAt() + 3) + R_rel * left.T});
  }
  for (int c = 0; c < 2 && L.intrinsics; ++c) {
    TsaiIntrinsics k = rig.camera[c].intrinsics();
    k.focal_m = p[L.intrinsicsAt() + 3 * c], k.centre_x_px = p[L.intrinsicsAt() + 3 * c + 1], k.centre_y_px = p[L.intrinsicsAt() + 3 * c + 2];
    rig.camera[c] = CameraModel(k, rig.camera[c].pose());
  }
  return rig;
}

double rmsPx(const Eigen::VectorXd& r) { return std::sqrt(r.squaredNorm() / std::max<double>(1.0, r.size() / 2.0)); }

/// Projected − measured, (u1, v1, u2, v2) per pose; false where a fingertip does not project.
bool residuals(const std::vector<FingertipObservation>& poses, const FingerKinematics& finger, const StereoRig& rig,
               Eigen::VectorXd& out) {
  out.resize(4 * static_cast<Eigen::Index>(poses.size()));
  for (size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Vector3d tip = finger.forward(poses[i].joints_rad);
    for (int c = 0; c < 2; ++c) {
      const auto px = rig.camera[c].projectPoint(tip);
      if (!px) return false;
      out.segment<2>(4 * static_cast<Eigen::Index>(i) + 2 * c) = *px - *poses[i].pixel_px[c];
    }
  }
  return true;
}

// ---- refusals -----------------------------------------------------------------------------------

void checkInput(const std::vector<FingertipObservation>& poses, const SystemCalibrationOptions& options) {
  if (options.min_poses < 1 || options.max_iterations < 1 || !(options.min_relative_eigenvalue >= 0))
    fail(Code::InvalidInput, "options: min_poses and max_iterations must be ≥ 1, min_relative_eigenvalue ≥ 0");
  std::map<std::string, size_t> seen;
  for (size_t i = 0; i < poses.size(); ++i) {
    const FingertipObservation& o = poses[i];
    const std::string which = "pose '" + o.pose + "' (#" + std::to_string(i + 1) + ")";
    if (o.pose.empty()) fail(Code::InvalidInput, "pose #" + std::to_string(i + 1) + " has no name");
    if (!seen.emplace(o.pose, i).second)
      fail(Code::InvalidInput, which + ": the name is also pose #" + std::to_string(seen[o.pose] + 1) + "'s");
    if (!o.joints_rad.allFinite()) fail(Code::InvalidInput, which + ": a joint reading is not finite");
    for (int c = 0; c < 2; ++c)
      if (o.pixel_px[c] && !o.pixel_px[c]->allFinite()) fail(Code::InvalidInput, which + ": a pixel in " + kCameraName[c] + " is not finite");
  }
  for (const FingertipObservation& o : poses)
    for (int c = 0; c < 2; ++c)
      if (!o.pixel_px[c]) fail(Code::Unseen, "pose '" + o.pose + "': the fingertip was not seen by " + kCameraName[c]);
}

void checkCount(size_t n, Eigen::Index parameters, const SystemCalibrationOptions& options) {
  const std::string have = std::to_string(n) + " pose" + (n == 1 ? "" : "s");
  if (static_cast<long>(n) < options.min_poses)
    fail(Code::TooFewPoses, have + "; at least " + std::to_string(options.min_poses) + " (options.min_poses)");
  if (4 * static_cast<Eigen::Index>(n) <= parameters)
    fail(Code::TooFewPoses, have + " give " + std::to_string(4 * n) + " pixel coordinates for " + std::to_string(parameters) +
                                " parameters: at least " + std::to_string(parameters / 4 + 1) + " poses");
}

/// Why the poses may not constrain the weak direction: a joint that never moves.
std::string constantJointHint(const std::vector<FingertipObservation>& poses) {
  std::string hint;
  for (int j = 0; j < 3; ++j) {
    double lo = poses[0].joints_rad[j], hi = lo;
    for (const auto& o : poses) lo = std::min(lo, o.joints_rad[j]), hi = std::max(hi, o.joints_rad[j]);
    if (hi - lo <= 1e-12) hint += "; every pose has the same q" + std::to_string(j + 1) + " (" + text::formatNumber(lo) + " rad)";
  }
  return hint;
}

/// The parameters the weak eigenvector loads most (|v_k| ≥ half the largest, at most 4), largest first.
std::string loads(const Eigen::VectorXd& v, const std::vector<std::string>& names, bool& links_and_baseline) {
  std::vector<Eigen::Index> order(static_cast<size_t>(v.size()));
  for (Eigen::Index k = 0; k < v.size(); ++k) order[static_cast<size_t>(k)] = k;
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return std::abs(v[a]) > std::abs(v[b]); });
  std::vector<std::string> top;
  bool link = false, baseline = false;
  for (Eigen::Index k : order) {
    const std::string& n = names[static_cast<size_t>(k)];
    if (std::abs(v[k]) < 0.1 * std::abs(v[order[0]])) break;
    link |= n[0] == 'l', baseline |= n.rfind("right_t", 0) == 0;  // the scale: links against the baseline
    if (std::abs(v[k]) >= 0.5 * std::abs(v[order[0]]) && top.size() < 4) top.push_back(n);
  }
  links_and_baseline = link && baseline;
  return top.size() == 1 ? top[0] : text::join({top.begin(), top.end() - 1}) + " and " + top.back() + " together";
}

/// The rank test (domain/README.md §8.2): the smallest eigenvalue of JᵀJ normalised to a unit
/// diagonal, relative to the largest; below options.min_relative_eigenvalue the poses leave a
/// direction unconstrained, and the refusal names the parameters it loads most.
double checkConstrained(const Eigen::MatrixXd& J, const std::vector<std::string>& names,
                        const std::vector<FingertipObservation>& poses, const SystemCalibrationOptions& options,
                        const char* when) {
  const Eigen::MatrixXd H = J.transpose() * J;
  const Eigen::VectorXd d = H.diagonal().unaryExpr([](double h) { return h > 0 ? 1 / std::sqrt(h) : 0.0; });
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(d.asDiagonal() * H * d.asDiagonal());
  const Eigen::VectorXd& lambda = es.eigenvalues();
  const double relative = std::max(lambda[0], 0.0) / lambda[lambda.size() - 1];
  if (relative >= options.min_relative_eigenvalue) return relative;
  bool links_and_baseline = false;
  std::ostringstream o;
  o << "the poses do not constrain " << loads(es.eigenvectors().col(0), names, links_and_baseline)
    << " (the normalised JᵀJ's smallest eigenvalue is " << relative << " of its largest " << when << ", below "
    << options.min_relative_eigenvalue << ")" << constantJointHint(poses);
  if (links_and_baseline) o << "; with the links and the right camera's position both free, nothing fixes the scale";
  fail(Code::Degenerate, o.str());
}

}  // namespace

namespace {

/// The pose that does not project with the starting model, for NoConvergence's message.
std::string unprojectable(const std::vector<FingertipObservation>& poses, const FingerKinematics& finger,
                          const StereoRig& rig) {
  for (const FingertipObservation& o : poses)
    for (int c = 0; c < 2; ++c)
      if (!rig.camera[c].projectPoint(finger.forward(o.joints_rad)))
        return "pose '" + o.pose + "': the starting finger's tip does not project into " + kCameraName[c] +
               " (behind it, or beyond its lens model)";
  return "the starting model cannot be evaluated";
}


/// Everything reported at the solution: the model, σ per parameter, the residual per pose.
SystemCalibration report(const std::vector<FingertipObservation>& poses, const Layout& L, const Eigen::VectorXd& p,
                         const Eigen::VectorXd& scale, const Eigen::MatrixXd& J, const Eigen::VectorXd& r,
                         const FingerKinematics& finger, const StereoRig& rig) {
  SystemCalibration out;
  out.finger = fingerOf(p, L, finger);
  out.rig = rigOf(p, L, rig);
  const Eigen::MatrixXd cov = *lsq::covariance(J, r);  // 4N > P: checkCount
  const std::vector<std::string> names = parameterNames(L);
  for (Eigen::Index k = 0; k < p.size(); ++k)
    out.parameters.push_back({names[static_cast<size_t>(k)], p[k], scale[k] * std::sqrt(std::max(0.0, cov(k, k)))});
  // The tilt is solved about the start's own axes; reported is the finger file's base_rotation_rad.
  out.parameters[3].value = out.finger.geometry().base_rotation_rad.x();
  out.parameters[4].value = out.finger.geometry().base_rotation_rad.y();
  for (size_t i = 0; i < poses.size(); ++i) {
    const Eigen::Index at = 4 * static_cast<Eigen::Index>(i);
    out.residuals.push_back({poses[i].pose, {r.segment<2>(at), r.segment<2>(at + 2)}});
  }
  out.rms_px = rmsPx(r);
  return out;
}

}  // namespace

/// The starting finger moved to the base pose that maps its fingertips (its own base frame) best
/// onto the fingertips triangulated through the rig: Umeyama's rigid alignment (no scale). None
/// where a pose does not triangulate.
std::optional<FingerKinematics> alignedToTheCameras(const std::vector<FingertipObservation>& poses, const StereoRig& rig,
                                                    const FingerKinematics& finger) {
  FingerGeometry local = finger.geometry();
  local.base_m.setZero(), local.base_rotation_rad.setZero();
  const FingerKinematics in_base(local, finger.limits());
  Eigen::Matrix3Xd from(3, static_cast<Eigen::Index>(poses.size())), to(3, from.cols());
  for (size_t i = 0; i < poses.size(); ++i) {
    const Triangulated t = triangulateMidpoint(rig.camera[0].backProject(*poses[i].pixel_px[0]),
                                               rig.camera[1].backProject(*poses[i].pixel_px[1]));
    if (!t.ok()) return std::nullopt;
    from.col(static_cast<Eigen::Index>(i)) = in_base.forward(poses[i].joints_rad);
    to.col(static_cast<Eigen::Index>(i)) = *t.point_m;
  }
  const Eigen::Matrix4d T = Eigen::umeyama(from, to, false);
  local.base_m = T.block<3, 1>(0, 3);
  local.base_rotation_rad = logSo3(T.block<3, 3>(0, 0));
  return FingerKinematics(local, finger.limits());
}

/// The start: the finger as given, unless its tips do not project or land over
/// options.align_above_px (RMS) from where they were seen, i.e. a finger file that knows nothing
/// of the rig's world (a stereo calibration's world is the left camera's). Then the finger
/// aligned to the cameras, where that does better. The given start keeps its gauge (base_rz).
FingerKinematics startingFinger(const std::vector<FingertipObservation>& poses, const StereoRig& rig,
                                const FingerKinematics& finger, const SystemCalibrationOptions& options) {
  Eigen::VectorXd given, moved;
  const bool projects = residuals(poses, finger, rig, given);
  if (projects && rmsPx(given) <= options.align_above_px) return finger;
  const auto aligned = alignedToTheCameras(poses, rig, finger);
  if (!aligned || !residuals(poses, *aligned, rig, moved)) return finger;
  return !projects || moved.norm() < given.norm() ? *aligned : finger;
}

SystemCalibration calibrateSystem(const std::vector<FingertipObservation>& poses, const StereoRig& rig,
                                  const FingerKinematics& given_finger, const SystemCalibrationOptions& options) {
  checkInput(poses, options);
  const FingerKinematics finger = startingFinger(poses, rig, given_finger, options);
  const Layout L{options.refine_links, options.refine_extrinsics, options.refine_intrinsics};
  checkCount(poses.size(), L.size(), options);
  const std::vector<std::string> names = parameterNames(L);
  const Eigen::VectorXd p0 = startVector(L, finger, rig), scale = scales(L, rig);
  const lsq::Residuals r = [&](const Eigen::VectorXd& p, Eigen::VectorXd& out) {
    return residuals(poses, fingerOf(p, L, finger), rigOf(p, L, rig), out);
  };
  const Eigen::Index m = 4 * static_cast<Eigen::Index>(poses.size());
  Eigen::VectorXd r0;
  Eigen::MatrixXd J;
  if (!r(p0, r0) || !lsq::jacobian(r, p0, scale, m, J)) fail(Code::NoConvergence, unprojectable(poses, finger, rig));
  checkConstrained(J, names, poses, options, "at the start");

  const lsq::LmOutcome lm = lsq::levenbergMarquardt(r, p0, scale, options.max_iterations);
  Eigen::VectorXd r1;
  if (!lm.converged || !r(lm.p, r1) || !lsq::jacobian(r, lm.p, scale, m, J))
    fail(Code::NoConvergence, "Levenberg–Marquardt did not converge in " + std::to_string(lm.iterations) +
                                  " iterations (options.max_iterations " + std::to_string(options.max_iterations) + ")");
  const double relative = checkConstrained(J, names, poses, options, "at the solution");
  SystemCalibration out = report(poses, L, lm.p, scale, J, r1, finger, rig);
  Eigen::VectorXd r_given;
  out.initial_rms_px = residuals(poses, given_finger, rig, r_given) ? rmsPx(r_given) : std::numeric_limits<double>::infinity();
  out.iterations = lm.iterations;
  out.relative_eigenvalue = relative;
  return out;
}

// ---- the pose set -------------------------------------------------------------------------------

std::vector<Eigen::Vector3d> calibrationPoses(const FingerKinematics& finger, const StereoRig& rig, int per_joint,
                                              double margin_rad) {
  const JointLimits& l = finger.limits();
  if (per_joint < 1 || !(margin_rad >= 0) || !((l.max_rad - l.min_rad).array() > 2 * margin_rad).all())
    throw std::invalid_argument("calibrationPoses: per_joint must be ≥ 1 and margin_rad ≥ 0, less than half of every joint's range");
  const Eigen::Vector3d lo = l.min_rad.array() + margin_rad, hi = l.max_rad.array() - margin_rad;
  const auto at = [&](int j, int k) { return per_joint == 1 ? (lo[j] + hi[j]) / 2 : lo[j] + (hi[j] - lo[j]) * k / (per_joint - 1); };
  std::vector<Eigen::Vector3d> out;
  for (int a = 0; a < per_joint; ++a)
    for (int b = 0; b < per_joint; ++b)
      for (int c = 0; c < per_joint; ++c) {
        const Eigen::Vector3d q(at(0, a), at(1, b), at(2, c));
        const auto g = rig.observe(finger.forward(q));  // in front of both cameras, then inside both images
        if (g && rig.camera[0].inImage(g->head<2>()) && rig.camera[1].inImage(g->tail<2>())) out.push_back(q);
      }
  return out;
}

// ---- poses.csv ----------------------------------------------------------------------------------

std::string observationCsvRow(const FingertipObservation& o) {
  if (o.pose.empty() || o.pose.find_first_of(",\r\n") != std::string::npos)
    throw std::invalid_argument("observationCsvRow: pose name '" + o.pose + "' must be non-empty, without commas or line breaks");
  const auto number = [&](double v) {
    if (!std::isfinite(v)) throw std::invalid_argument("observationCsvRow: pose '" + o.pose + "' has a non-finite number");
    return text::formatNumber(v);
  };
  std::string row = o.pose;
  const auto cell = [&](const std::string& text) { row.append(1, ',').append(text); };
  for (int j = 0; j < 3; ++j) cell(number(o.joints_rad[j]));
  for (int c = 0; c < 2; ++c) {
    cell(o.pixel_px[c] ? number(o.pixel_px[c]->x()) : "");  // empty cells: that camera did not see it
    cell(o.pixel_px[c] ? number(o.pixel_px[c]->y()) : "");
  }
  return row;
}

namespace {

std::vector<std::string_view> splitFields(std::string_view line) {
  std::vector<std::string_view> fields;
  for (size_t start = 0;;) {
    const size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

/// One data row (8 fields, kObservationCsvHeader's); `where` is "file:line: ".
FingertipObservation parseRow(std::string_view line, const std::string& where) {
  static const char* const kColumns[8] = {"pose", "q1_rad", "q2_rad", "q3_rad", "u1_px", "v1_px", "u2_px", "v2_px"};
  const std::vector<std::string_view> f = splitFields(line);
  if (f.size() != 8)
    throw std::runtime_error(where + std::to_string(f.size()) + " fields; a row has 8: " + kObservationCsvHeader);
  FingertipObservation o;
  o.pose = std::string(f[0]);
  if (o.pose.empty()) throw std::runtime_error(where + "the pose has no name (column 'pose')");
  const auto number = [&](size_t k) {
    const std::optional<double> v = text::parseNumber(f[k]);
    if (!v) throw std::runtime_error(where + kColumns[k] + " is '" + std::string(f[k]) + "', not a finite number");
    return *v;
  };
  for (int j = 0; j < 3; ++j) o.joints_rad[j] = number(1 + static_cast<size_t>(j));
  for (int c = 0; c < 2; ++c) {
    const size_t u = 4 + 2 * static_cast<size_t>(c);
    if (f[u].empty() && f[u + 1].empty()) continue;  // that camera did not see the fingertip
    if (f[u].empty() || f[u + 1].empty())
      throw std::runtime_error(where + kColumns[u] + " and " + kColumns[u + 1] +
                               ": both numbers, or both empty for a camera that did not see the fingertip");
    o.pixel_px[c] = Eigen::Vector2d(number(u), number(u + 1));
  }
  return o;
}

}  // namespace

std::vector<FingertipObservation> observationsFromCsv(const std::string& text, const std::string& display_name) {
  std::vector<FingertipObservation> out;
  std::map<std::string, size_t> line_of;
  std::string_view rest = text;
  for (size_t line_no = 1; !rest.empty() || line_no == 1; ++line_no) {
    const size_t nl = rest.find('\n');
    std::string_view line = rest.substr(0, nl);
    rest = nl == std::string_view::npos ? std::string_view() : rest.substr(nl + 1);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string where = display_name + ":" + std::to_string(line_no) + ": ";
    if (line_no == 1) {
      if (line != kObservationCsvHeader)
        throw std::runtime_error(where + "the header is '" + std::string(line) + "'; a pose log starts with " + kObservationCsvHeader);
      continue;
    }
    if (line.empty()) throw std::runtime_error(where + "an empty line; every line after the header is a pose: " + kObservationCsvHeader);
    out.push_back(parseRow(line, where));
    if (const auto [it, fresh] = line_of.emplace(out.back().pose, line_no); !fresh)
      throw std::runtime_error(where + "pose '" + out.back().pose + "' again (first at line " + std::to_string(it->second) +
                               "); pose names are unique");
  }
  return out;
}

}  // namespace rhecs
