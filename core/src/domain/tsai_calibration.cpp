// Tsai's two-stage calibration, coplanar target (tsai_calibration.hpp; domain/README.md §8.1).
//
// The optimiser is the domain's Levenberg–Marquardt (least_squares.hpp: why hand-written, and the
// parameter scaling). Rotations are refined as R0 · exp(ω) about each view's starting rotation,
// which keeps ω small and away from any Euler-angle singularity.
#include "rhecs/domain/tsai_calibration.hpp"

#include "least_squares.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

namespace rhecs {

const char* toString(TsaiErrorCode code) {
  switch (code) {
    case TsaiErrorCode::InvalidInput: return "invalid input";
    case TsaiErrorCode::TooFewPoints: return "too few points";
    case TsaiErrorCode::Degenerate: return "degenerate";
    case TsaiErrorCode::NoConvergence: return "no convergence";
  }
  return "unknown";
}

TsaiCalibrationError::TsaiCalibrationError(TsaiErrorCode code, const std::string& message)
    : std::runtime_error(std::string("Tsai calibration: ") + toString(code) + ": " + message), code_(code) {}

double reprojectionRms(const CameraModel& camera, const TsaiView& view) {
  double sum_px2 = 0.0;
  for (size_t i = 0; i < view.target_m.size(); ++i) {
    const auto p = camera.projectPoint(view.target_m[i]);
    if (!p) return std::numeric_limits<double>::infinity();
    sum_px2 += (*p - view.pixels_px[i]).squaredNorm();
  }
  return std::sqrt(sum_px2 / static_cast<double>(std::max<size_t>(view.target_m.size(), 1)));
}

namespace {

using lsq::LmOutcome;
using lsq::Residuals;

[[noreturn]] void fail(TsaiErrorCode code, const std::string& message) { throw TsaiCalibrationError(code, message); }

// ---- stage 1 ----------------------------------------------------------------------------------

/// Pixel → distorted sensor coordinates with the known pitch and the centre guess (inverse of
/// domain/README.md §2.3): Xd = dx (u − cx)/sx, Yd = dy (v − cy).
std::vector<Eigen::Vector2d> toSensor(const TsaiView& view, const TsaiIntrinsics& k) {
  const CameraModel camera(k, CameraPose{});
  std::vector<Eigen::Vector2d> d;
  d.reserve(view.pixels_px.size());
  for (const auto& px : view.pixels_px) d.push_back(camera.pixelToSensor(px));
  return d;
}

/// Largest singular value over smallest of A with its columns scaled to unit norm (so that the
/// mixed units of the columns do not count as ill-conditioning).
double scaledCondition(Eigen::MatrixXd A) {
  for (Eigen::Index j = 0; j < A.cols(); ++j)
    if (A.col(j).norm() > 0) A.col(j).normalize();
  const Eigen::VectorXd s = Eigen::JacobiSVD<Eigen::MatrixXd>(A).singularValues();
  return s[s.size() - 1] > 0 ? s[0] / s[s.size() - 1] : std::numeric_limits<double>::infinity();
}

struct Stage1 {
  Eigen::Matrix3d M;  // Tsai's [r1 r2 r3; r4 r5 r6; r7 r8 r9] = Rᵀ
  double tx = 0, ty = 0;
};

/// Tsai's stage 1 for zw = 0. The radial alignment constraint Xd yc = Yd xc with xc = r1 xw +
/// r2 yw + Tx, yc = r4 xw + r5 yw + Ty gives, divided by Ty, one linear equation per point in
/// a = (r1, r2, Tx, r4, r5)/Ty:  Yd xw a1 + Yd yw a2 + Yd a3 − Xd xw a4 − Xd yw a5 = Xd.
Stage1 tsaiStage1(const TsaiView& view, const std::vector<Eigen::Vector2d>& d) {
  const Eigen::Index n = static_cast<Eigen::Index>(d.size());
  Eigen::MatrixXd A(n, 5);
  Eigen::VectorXd b(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double xw = view.target_m[i].x(), yw = view.target_m[i].y(), X = d[i].x(), Y = d[i].y();
    A.row(i) << Y * xw, Y * yw, Y, -X * xw, -X * yw;
    b[i] = X;
  }
  if (scaledCondition(A) > 1e10)
    fail(TsaiErrorCode::Degenerate, "stage 1 is singular: the target points are collinear, or Ty = 0");
  const Eigen::VectorXd a = A.colPivHouseholderQr().solve(b);
  // |Ty| (Tsai's coplanar step): C = [a1 a2; a4 a5] is the top-left 2×2 of M divided by Ty; its
  // singular values are 1/|Ty| and |r9|/|Ty|, so Ty² = 1/σ1² = (Sr − sqrt(Sr² − 4 det²))/(2 det²),
  // written as 2/(Sr + sqrt(·)) which also covers Tsai's case of a zero row or column (det = 0).
  const double Sr = a[0] * a[0] + a[1] * a[1] + a[3] * a[3] + a[4] * a[4], det = a[0] * a[4] - a[3] * a[1];
  double ty = std::sqrt(2.0 / (Sr + std::sqrt(std::max(0.0, Sr * Sr - 4 * det * det))));
  // The sign of Ty: take the point farthest from the centre; with Ty > 0, xc and yc must have
  // the signs of Xd and Yd (the image point is on the same side as the object point).
  Eigen::Index far = 0;
  for (Eigen::Index i = 1; i < n; ++i)
    if (d[i].squaredNorm() > d[far].squaredNorm()) far = i;
  const Eigen::Vector3d& w = view.target_m[far];
  const double xc = (a[0] * w.x() + a[1] * w.y() + a[2]) * ty, yc = (a[3] * w.x() + a[4] * w.y() + 1) * ty;
  if (xc * d[far].x() < 0 || yc * d[far].y() < 0) ty = -ty;
  Stage1 s;
  const double r1 = a[0] * ty, r2 = a[1] * ty, r4 = a[3] * ty, r5 = a[4] * ty;
  s.tx = a[2] * ty, s.ty = ty;
  // Completion: r3, r6 from the unit rows, r6's sign from the rows' orthogonality
  // (r1 r4 + r2 r5 + r3 r6 = 0, r3 ≥ 0 for now; stage 2 flips both if f < 0); third row = cross.
  const double r3 = std::sqrt(std::max(0.0, 1 - r1 * r1 - r2 * r2));
  const double r6 = (r1 * r4 + r2 * r5 > 0 ? -1.0 : 1.0) * std::sqrt(std::max(0.0, 1 - r4 * r4 - r5 * r5));
  s.M.row(0) << r1, r2, r3;
  s.M.row(1) << r4, r5, r6;
  s.M.row(2) = s.M.row(0).cross(s.M.row(1));
  // Orthonormalise: the nearest rotation (noise leaves the completed rows slightly off).
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(s.M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  s.M = svd.matrixU() * svd.matrixV().transpose();
  return s;
}

// ---- stage 2 ----------------------------------------------------------------------------------

struct Stage2Linear {
  double f = 0, tz = 0, condition = 0;
};

/// f and Tz ignoring distortion, from Xu = f xc/zc (eq. 4 and the projection), zc = w + Tz with
/// w = r7 xw + r8 yw:  yc f − Yd Tz = Yd w, and, since sx is known here, xc f − Xd Tz = Xd w too
/// (Tsai uses the y rows alone because his sx may be unknown; the x rows add the other half of
/// the data).
Stage2Linear stage2Linear(const TsaiView& view, const std::vector<Eigen::Vector2d>& d, const Stage1& s) {
  const Eigen::Index n = static_cast<Eigen::Index>(d.size());
  Eigen::MatrixXd A(2 * n, 2);
  Eigen::VectorXd b(2 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d c = s.M * view.target_m[i] + Eigen::Vector3d(s.tx, s.ty, 0);  // (xc, yc, w)
    A.row(2 * i) << c.x(), -d[i].x();
    A.row(2 * i + 1) << c.y(), -d[i].y();
    b[2 * i] = d[i].x() * c.z();
    b[2 * i + 1] = d[i].y() * c.z();
  }
  const Eigen::Vector2d x = A.colPivHouseholderQr().solve(b);
  return {x[0], x[1], scaledCondition(A)};
}

Eigen::Matrix3d expSo3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  return angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

/// Squared-sensor-radius unit for q: the half-diagonal of the sensor, so that k = q ρ_ref² is
/// the relative radial shift at the image corner (order 0.01–0.3), a well-scaled parameter.
double rhoRef2(const TsaiIntrinsics& k) {
  const double hx = 0.5 * k.width_px * k.pitch_x_m / k.scale_x, hy = 0.5 * k.height_px * k.pitch_y_m;
  return hx * hx + hy * hy;
}

/// Pixel residuals of one view into out.segment(offset, 2n); false if a point does not project.
bool viewResiduals(const CameraModel& camera, const TsaiView& view, Eigen::VectorXd& out, Eigen::Index offset) {
  for (size_t i = 0; i < view.target_m.size(); ++i) {
    const auto p = camera.projectPoint(view.target_m[i]);
    if (!p) return false;
    out.segment<2>(offset + 2 * static_cast<Eigen::Index>(i)) = *p - view.pixels_px[i];
  }
  return true;
}

void checkView(const TsaiView& view, size_t index) {
  const std::string which = "view " + std::to_string(index) + ": ";
  if (view.target_m.size() != view.pixels_px.size())
    fail(TsaiErrorCode::InvalidInput, which + "target points and pixels differ in number");
  if (view.target_m.size() < 5)
    fail(TsaiErrorCode::TooFewPoints, which + std::to_string(view.target_m.size()) +
                                          " points; the coplanar stage 1 has 5 unknowns");
  for (size_t i = 0; i < view.target_m.size(); ++i) {
    if (!view.target_m[i].allFinite() || !view.pixels_px[i].allFinite())
      fail(TsaiErrorCode::InvalidInput, which + "a point is not finite");
    if (view.target_m[i].z() != 0.0)
      fail(TsaiErrorCode::InvalidInput, which + "a target point has zw != 0 (only the coplanar method is implemented)");
  }
}

void checkKnown(const TsaiIntrinsics& k) {
  if (!(k.pitch_x_m > 0) || !(k.pitch_y_m > 0) || !(k.scale_x > 0) || k.width_px <= 0 || k.height_px <= 0 ||
      !std::isfinite(k.centre_x_px) || !std::isfinite(k.centre_y_px))
    fail(TsaiErrorCode::InvalidInput, "the known intrinsics need positive pitch, sx and image size and a finite centre");
  // The method estimates Tsai's q, and projects with it: a camera described by OpenCV's lens
  // would be fitted with coefficients the method never touches.
  if (k.lens != LensModel::Tsai) fail(TsaiErrorCode::InvalidInput, "Tsai's method fits Tsai's lens (q): the known intrinsics' lens must be LensModel::Tsai");
}

}  // namespace

TsaiViewEstimate tsaiSingleView(const TsaiView& view_in, const TsaiCalibrationOptions& options) {
  checkKnown(options.known);
  checkView(view_in, 0);
  const auto d = toSensor(view_in, options.known);
  // Stage 1 divides by Ty, which is ill-conditioned when the target origin images near the
  // image's x axis (Tsai places the origin away from it): move the origin to the point with the
  // largest |Yd|, and move T back at the end (x_c = M (x_w' + o) + T' − M o).
  size_t o_index = 0;
  for (size_t i = 1; i < d.size(); ++i)
    if (std::abs(d[i].y()) > std::abs(d[o_index].y())) o_index = i;
  const Eigen::Vector3d o = view_in.target_m[o_index];
  TsaiView view = view_in;
  for (auto& p : view.target_m) p -= o;

  Stage1 s = tsaiStage1(view, d);
  Stage2Linear lin = stage2Linear(view, d, s);
  if (lin.f < 0) {  // Tsai: the wrong sign of r3, r6 gives f < 0; flip r3, r6, r7, r8 and solve again
    s.M(0, 2) = -s.M(0, 2), s.M(1, 2) = -s.M(1, 2), s.M(2, 0) = -s.M(2, 0), s.M(2, 1) = -s.M(2, 1);
    lin = stage2Linear(view, d, s);
  }
  TsaiViewEstimate e;
  e.tilt_rad = std::acos(std::min(1.0, std::abs(s.M(2, 2))));
  e.focal_separable = e.tilt_rad >= options.min_tilt_rad && lin.condition < 1e8 && lin.f > 0 && lin.tz > 0;
  e.pose.R = s.M.transpose();
  e.pose.T = Eigen::Vector3d(s.tx, s.ty, lin.tz);
  if (e.focal_separable) {
    // Stage 2's LM on (f, Tz, q), R, Tx, Ty and the centre fixed, q as k = q ρ_ref².
    const double rho2 = rhoRef2(options.known);
    const auto model = [&](const Eigen::VectorXd& p) {
      TsaiIntrinsics k = options.known;
      k.focal_m = p[0] * k.pitch_y_m, k.kappa_per_m2 = p[2] / rho2;
      return CameraModel(k, CameraPose{e.pose.R, Eigen::Vector3d(s.tx, s.ty, p[1])});
    };
    const Residuals r = [&](const Eigen::VectorXd& p, Eigen::VectorXd& out) {
      out.resize(2 * static_cast<Eigen::Index>(view.target_m.size()));
      return p[0] > 0 && viewResiduals(model(p), view, out, 0);
    };
    const double f_px = lin.f / options.known.pitch_y_m;
    const LmOutcome lm = lsq::levenbergMarquardt(r, Eigen::Vector3d(f_px, lin.tz, 0.0), Eigen::Vector3d(f_px, lin.tz, 0.1), 100);
    e.focal_m = lm.p[0] * options.known.pitch_y_m, e.pose.T.z() = lm.p[1], e.kappa_per_m2 = lm.p[2] / rho2;
    e.iterations = lm.iterations;
  }
  e.pose.T -= s.M * o;
  return e;
}

namespace {

/// The outer LM's parameter vector: [f_px, k, (cx, cy), then per view ω (3), T (3)].
struct Layout {
  int n_intrinsics;
  Eigen::Index size(size_t views) const { return n_intrinsics + 6 * static_cast<Eigen::Index>(views); }
  Eigen::Index view(size_t v) const { return n_intrinsics + 6 * static_cast<Eigen::Index>(v); }
};

TsaiIntrinsics intrinsicsOf(const Eigen::VectorXd& p, const Layout& L, const TsaiIntrinsics& known, double rho2) {
  TsaiIntrinsics k = known;
  k.focal_m = p[0] * k.pitch_y_m;
  k.kappa_per_m2 = p[1] / rho2;
  if (L.n_intrinsics == 4) k.centre_x_px = p[2], k.centre_y_px = p[3];
  return k;
}

CameraPose poseOf(const Eigen::VectorXd& p, const Layout& L, size_t v, const std::vector<CameraPose>& start) {
  const Eigen::Index i = L.view(v);
  return {start[v].R * expSo3(p.segment<3>(i)), p.segment<3>(i + 3)};
}

/// Initial shared intrinsics: medians over the views whose stage 2 was separable (the median
/// resists one poor view); the other views get Tz for that f by least squares on
/// Xd Tz = xc f − Xd w (the stage-2 equations with f known).
void initialise(const std::vector<TsaiView>& views, const TsaiCalibrationOptions& options,
                std::vector<TsaiViewEstimate>& est, double& f_m, double& q) {
  std::vector<double> fs, qs;
  for (const auto& e : est)
    if (e.focal_separable) fs.push_back(e.focal_m), qs.push_back(e.kappa_per_m2);
  if (fs.empty())
    fail(TsaiErrorCode::Degenerate, "in every view the target plane is (nearly) parallel to the image plane (tilt < " +
                                        std::to_string(options.min_tilt_rad) + " rad): stage 2 cannot separate f and Tz");
  const auto median = [](std::vector<double> x) {
    std::nth_element(x.begin(), x.begin() + static_cast<long>(x.size() / 2), x.end());
    return x[x.size() / 2];
  };
  f_m = median(fs), q = median(qs);
  for (size_t v = 0; v < views.size(); ++v) {
    if (est[v].focal_separable) continue;
    const auto d = toSensor(views[v], options.known);
    double num = 0, den = 0;
    for (size_t i = 0; i < d.size(); ++i) {
      Eigen::Vector3d c = est[v].pose.R.transpose() * views[v].target_m[i] + est[v].pose.T;
      c.z() -= est[v].pose.T.z();  // (xc, yc, w)
      for (int a = 0; a < 2; ++a) num += d[i][a] * (c[a] * f_m - d[i][a] * c.z()), den += d[i][a] * d[i][a];
    }
    est[v].pose.T.z() = num / den;
  }
}

/// The intrinsics' 1σ from σ̂² (JᵀJ)⁻¹ at the optimum (J in the scaled parameters z, p = scale ⊙ z).
void setStandardDeviations(const Residuals& r, const Eigen::VectorXd& p, const Eigen::VectorXd& scale, Eigen::Index m,
                           const Layout& L, double pitch_y_m, double rho2, TsaiCalibration& out) {
  Eigen::MatrixXd J;
  Eigen::VectorXd res;
  if (m <= p.size() || !r(p, res) || !lsq::jacobian(r, p, scale, m, J)) return;
  const Eigen::MatrixXd cov = *lsq::covariance(J, res);
  const auto sd = [&](Eigen::Index i) { return scale[i] * std::sqrt(std::max(0.0, cov(i, i))); };
  out.focal_std_m = sd(0) * pitch_y_m, out.kappa_std_per_m2 = sd(1) / rho2;
  if (L.n_intrinsics == 4) out.centre_x_std_px = sd(2), out.centre_y_std_px = sd(3);
}

}  // namespace

TsaiCalibration calibrateTsai(const std::vector<TsaiView>& views, const TsaiCalibrationOptions& options) {
  if (views.empty()) fail(TsaiErrorCode::InvalidInput, "no view");
  checkKnown(options.known);
  for (size_t v = 0; v < views.size(); ++v) checkView(views[v], v);
  std::vector<TsaiViewEstimate> est;
  for (const auto& view : views) est.push_back(tsaiSingleView(view, options));
  double f_m = 0, q = 0;
  initialise(views, options, est, f_m, q);

  const Layout L{options.refine_centre ? 4 : 2};
  const double rho2 = rhoRef2(options.known);
  std::vector<CameraPose> start;
  Eigen::VectorXd p = Eigen::VectorXd::Zero(L.size(views.size())), scale(p.size());
  p[0] = f_m / options.known.pitch_y_m, p[1] = q * rho2;
  scale[0] = p[0], scale[1] = 0.1;
  if (L.n_intrinsics == 4) {
    p[2] = options.known.centre_x_px, p[3] = options.known.centre_y_px;
    scale[2] = scale[3] = 10.0;  // px
  }
  Eigen::Index m = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    start.push_back(est[v].pose);
    p.segment<3>(L.view(v) + 3) = est[v].pose.T;
    scale.segment<3>(L.view(v)).setOnes();  // rad
    scale.segment<3>(L.view(v) + 3).setConstant(std::max(est[v].pose.T.norm(), 1e-9));
    m += 2 * static_cast<Eigen::Index>(views[v].target_m.size());
  }
  if (m < p.size()) fail(TsaiErrorCode::TooFewPoints, "fewer residuals than parameters in the outer LM");

  const Residuals r = [&](const Eigen::VectorXd& x, Eigen::VectorXd& out) {
    out.resize(m);
    if (!(x[0] > 0)) return false;
    const TsaiIntrinsics k = intrinsicsOf(x, L, options.known, rho2);
    Eigen::Index offset = 0;
    for (size_t v = 0; v < views.size(); ++v) {
      if (!viewResiduals(CameraModel(k, poseOf(x, L, v, start)), views[v], out, offset)) return false;
      offset += 2 * static_cast<Eigen::Index>(views[v].target_m.size());
    }
    return true;
  };
  const LmOutcome lm = lsq::levenbergMarquardt(r, p, scale, options.max_iterations);
  if (!lm.converged)
    fail(TsaiErrorCode::NoConvergence, lm.iterations == 0 ? "a point does not project with the stage-2 estimate"
                                                          : "the outer LM did not converge in " +
                                                                std::to_string(lm.iterations) + " iterations");
  TsaiCalibration out;
  out.intrinsics = intrinsicsOf(lm.p, L, options.known, rho2);
  out.iterations = lm.iterations;
  setStandardDeviations(r, lm.p, scale, m, L, options.known.pitch_y_m, rho2, out);
  double sum_px2 = 0;
  size_t n = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    out.poses.push_back(poseOf(lm.p, L, v, start));
    const double rms = reprojectionRms(CameraModel(out.intrinsics, out.poses.back()), views[v]);
    out.view_rms_px.push_back(rms);
    sum_px2 += rms * rms * static_cast<double>(views[v].target_m.size()), n += views[v].target_m.size();
  }
  out.rms_px = std::sqrt(sum_px2 / static_cast<double>(n));
  return out;
}

}  // namespace rhecs
