#include "board.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "scene.hpp"

namespace rhecs::sim {

BoardPattern boardPatternNamed(const std::string& name) {
  if (name == "chessboard") return BoardPattern::Chessboard;
  if (name == "circles") return BoardPattern::Circles;
  throw std::invalid_argument("board pattern '" + name + "': expected chessboard or circles");
}

Eigen::Vector2d BoardLayout::halfExtent_m() const {
  if (pattern == BoardPattern::Chessboard)  // (cols + 1) × (rows + 1) squares
    return {0.5 * (cols + 1) * spacing_m + border_m, 0.5 * (rows + 1) * spacing_m + border_m};
  return {0.5 * (cols - 1) * spacing_m + circle_radius_m + border_m, 0.5 * (rows - 1) * spacing_m + circle_radius_m + border_m};
}

std::vector<Eigen::Vector3d> BoardLayout::points_m() const {
  std::vector<Eigen::Vector3d> p;
  p.reserve(static_cast<std::size_t>(cols) * rows);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) p.emplace_back((j - 0.5 * (cols - 1)) * spacing_m, (i - 0.5 * (rows - 1)) * spacing_m, 0.0);
  return p;
}

int BoardLayout::shadeAt(double x_m, double y_m) const {
  const Eigen::Vector2d half = halfExtent_m();
  if (std::abs(x_m) > half.x() || std::abs(y_m) > half.y()) return -1;
  if (pattern == BoardPattern::Chessboard) {
    const double u = x_m / spacing_m + 0.5 * (cols + 1), v = y_m / spacing_m + 0.5 * (rows + 1);
    if (u < 0 || v < 0 || u >= cols + 1 || v >= rows + 1) return 0;  // the border
    return (static_cast<int>(u) + static_cast<int>(v)) % 2 == 0 ? 1 : 0;
  }
  const double j = std::clamp(std::round(x_m / spacing_m + 0.5 * (cols - 1)), 0.0, cols - 1.0);
  const double i = std::clamp(std::round(y_m / spacing_m + 0.5 * (rows - 1)), 0.0, rows - 1.0);
  const double dx = x_m - (j - 0.5 * (cols - 1)) * spacing_m, dy = y_m - (i - 0.5 * (rows - 1)) * spacing_m;
  return dx * dx + dy * dy <= circle_radius_m * circle_radius_m ? 1 : 0;
}

std::array<Eigen::Vector3d, 4> boardOutline(const BoardLayout& board, const Eigen::Isometry3d& board_to_world) {
  const Eigen::Vector2d h = board.halfExtent_m();
  return {board_to_world * Eigen::Vector3d(-h.x(), -h.y(), 0), board_to_world * Eigen::Vector3d(h.x(), -h.y(), 0),
          board_to_world * Eigen::Vector3d(h.x(), h.y(), 0), board_to_world * Eigen::Vector3d(-h.x(), h.y(), 0)};
}

bool boardInImage(const CameraModel& camera, const BoardLayout& board, const Eigen::Isometry3d& board_to_world,
                  double margin_px) {
  const auto outline = boardOutline(board, board_to_world);
  const TsaiIntrinsics& k = camera.intrinsics();
  // Along every edge, not only at the corners: the lens bends the edges' images.
  constexpr int kSteps = 8;
  for (int e = 0; e < 4; ++e)
    for (int s = 0; s < kSteps; ++s) {
      const Eigen::Vector3d p = outline[e] + (outline[(e + 1) % 4] - outline[e]) * (static_cast<double>(s) / kSteps);
      if (camera.toCamera(p).z() <= 0) return false;
      const auto px = camera.projectPoint(p);
      if (!px || px->x() < margin_px || px->y() < margin_px || px->x() > k.width_px - 1 - margin_px ||
          px->y() > k.height_px - 1 - margin_px)
        return false;
    }
  return true;
}

namespace {

/// The plate's shade along a ray (-1: the ray misses it).
struct PlateCaster {
  const BoardLayout& board;
  Eigen::Matrix3d R;
  Eigen::Vector3d centre, normal, origin;
  int cast(const Eigen::Vector3d& d) const {
    const double along = normal.dot(d);
    if (std::abs(along) < 1e-12) return -1;
    const double t = normal.dot(centre - origin) / along;
    if (t <= 0) return -1;
    const Eigen::Vector3d local = R.transpose() * (origin + t * d - centre);
    return board.shadeAt(local.x(), local.y());
  }
};

struct PixelBox {
  int x0, y0, x1, y1;  // inclusive
};

PixelBox plateBox(const CameraModel& camera, const BoardLayout& board, const Eigen::Isometry3d& board_to_world) {
  const int w = camera.intrinsics().width_px, h = camera.intrinsics().height_px;
  double u0 = w, v0 = h, u1 = 0, v1 = 0;
  const auto outline = boardOutline(board, board_to_world);
  constexpr int kSteps = 16;  // the edges' images bend: sample them
  for (int e = 0; e < 4; ++e)
    for (int s = 0; s < kSteps; ++s) {
      const auto px = camera.projectPoint(outline[e] + (outline[(e + 1) % 4] - outline[e]) * (static_cast<double>(s) / kSteps));
      if (!px) return {0, 0, w - 1, h - 1};  // the plate straddles the camera: every pixel
      u0 = std::min(u0, px->x()), u1 = std::max(u1, px->x()), v0 = std::min(v0, px->y()), v1 = std::max(v1, px->y());
    }
  return {std::max(0, static_cast<int>(std::floor(u0)) - 2), std::max(0, static_cast<int>(std::floor(v0)) - 2),
          std::min(w - 1, static_cast<int>(std::ceil(u1)) + 2), std::min(h - 1, static_cast<int>(std::ceil(v1)) + 2)};
}

inline std::uint8_t toByte(double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

void drawBoard(const CameraModel& camera, const BoardLayout& board, const Eigen::Isometry3d& board_to_world, int antialias,
               Image& image) {
  if (image.channels != 1 || image.width != camera.intrinsics().width_px || image.height != camera.intrinsics().height_px)
    throw std::invalid_argument("drawBoard: the image must be grey and the camera's size");
  const PlateCaster plate{board, board_to_world.linear(), board_to_world.translation(), board_to_world.linear().col(2),
                          camera.pose().centre()};
  const PixelBox b = plateBox(camera, board, board_to_world);
  if (b.x1 < b.x0 || b.y1 < b.y0) return;
  const int bw = b.x1 - b.x0 + 1, bh = b.y1 - b.y0 + 1;
  std::vector<signed char> ids(static_cast<std::size_t>(bw) * bh);
  for (int y = b.y0; y <= b.y1; ++y)
    for (int x = b.x0; x <= b.x1; ++x)
      ids[static_cast<std::size_t>(y - b.y0) * bw + (x - b.x0)] = static_cast<signed char>(plate.cast(rayDirection(camera, x, y)));
  const float grey[2] = {board.light_grey, board.dark_grey};
  const int n = std::max(1, antialias);
  for (int ly = 0; ly < bh; ++ly)
    for (int lx = 0; lx < bw; ++lx) {
      const std::size_t i = static_cast<std::size_t>(ly) * bw + lx;
      const int id = ids[i], x = b.x0 + lx, y = b.y0 + ly;
      const bool edge = (lx > 0 && ids[i - 1] != id) || (lx + 1 < bw && ids[i + 1] != id) || (ly > 0 && ids[i - bw] != id) ||
                        (ly + 1 < bh && ids[i + bw] != id);
      if (!edge) {
        if (id >= 0) image.at(x, y) = toByte(grey[id]);
        continue;
      }
      double acc = 0;
      for (int sy = 0; sy < n; ++sy)
        for (int sx = 0; sx < n; ++sx) {
          const int s = plate.cast(rayDirection(camera, x - 0.5 + (sx + 0.5) / n, y - 0.5 + (sy + 0.5) / n));
          acc += s < 0 ? image.at(x, y) : grey[s];
        }
      image.at(x, y) = toByte(acc / (n * n));
    }
}

namespace {

/// The radical inverse of k in `base`: the k-th Halton coordinate, in [0, 1).
double halton(int k, int base) {
  double f = 1, r = 0;
  for (int i = k; i > 0; i /= base) {
    f /= base;
    r += f * (i % base);
  }
  return r;
}

}  // namespace

std::vector<Eigen::Isometry3d> boardPoses(const BoardPoseSequence& q, const BoardLayout& board, const StereoRig& rig) {
  const Eigen::Vector3d mid = 0.5 * (rig.camera[0].pose().centre() + rig.camera[1].pose().centre());
  const Eigen::Vector3d ahead = (q.target_m - mid).normalized();
  const Eigen::Vector3d right = ahead.cross(Eigen::Vector3d::UnitZ()).normalized(), down = ahead.cross(right);
  Eigen::Matrix3d facing;  // the plate square to the line of sight: x right, y down in the images
  facing << right, down, ahead;
  constexpr double kGoldenAngle_rad = 2.399963229728653, kPi = 3.141592653589793;
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < q.views; ++k) {
    const double phi_rad = k * kGoldenAngle_rad, tilt_rad = (k % 3 == 2 ? 0.6 : 1.0) * q.tilt_rad;
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = facing * Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d(std::cos(phi_rad), std::sin(phi_rad), 0)).toRotationMatrix() *
                    Eigen::AngleAxisd(k % 2 == 0 ? q.roll_rad : -q.roll_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const auto fits = [&](double offset_m, const Eigen::Vector3d& towards) {
      pose.translation() = q.target_m + offset_m * towards;
      return boardInImage(rig.camera[0], board, pose, q.margin_px) && boardInImage(rig.camera[1], board, pose, q.margin_px);
    };
    const double theta_rad = 2 * kPi * halton(k + 1, 3);
    const Eigen::Vector3d towards = std::cos(theta_rad) * right + std::sin(theta_rad) * down;
    if (!fits(0, towards)) {
      std::ostringstream why;
      why << "board view " << k << " (tilted " << tilt_rad << " rad) does not fit in both images " << q.margin_px
          << " px from their edges even at the target: a smaller board, a smaller tilt, or a target further away";
      throw std::invalid_argument(why.str());
    }
    double lo_m = 0, hi_m = 1.0;  // the largest offset that fits, by bisection to 0.1 mm
    while (hi_m - lo_m > 1e-4) {
      const double mid_m = 0.5 * (lo_m + hi_m);
      if (fits(mid_m, towards)) lo_m = mid_m;
      else hi_m = mid_m;
    }
    fits((k % 4 == 3 ? q.inner_reach : 1.0) * lo_m, towards);
    poses.push_back(pose);
  }
  return poses;
}

}  // namespace rhecs::sim
