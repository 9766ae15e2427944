#pragma once
// A calibration board in the simulated room (issue 14): a chessboard or a symmetric circle grid
// on a flat plate with a light border, drawn over the scene as if held up in front of it, through
// a camera's true model (a ray per pixel through the Tsai lens, rayDirection), with the scene
// renderer's conventions: N×N rays on edge pixels, pixel centres at integer coordinates, the
// Gaussian noise added afterwards (CameraRenderer::addNoise).
//
// Board frame: origin at the plate's centre, x along a row of corners (circles), y along a
// column, z the plate's normal; the pattern lies in z = 0. The points are numbered as OpenCV's
// detectors and calib::Board::objectPoints number them: row by row, first along x.
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "rhecs/domain/stereo_rig.hpp"
#include "rhecs/domain/types.hpp"

namespace rhecs::sim {

enum class BoardPattern { Chessboard, Circles };
BoardPattern boardPatternNamed(const std::string& name);  ///< "chessboard" | "circles"; throws std::invalid_argument

struct BoardLayout {
  BoardPattern pattern = BoardPattern::Chessboard;
  int cols = 9, rows = 6;           ///< inner corners (chessboard) or circles: per row × rows
  double spacing_m = 0.028;         ///< the square's side, or the distance between neighbouring circle centres
  double circle_radius_m = 0.0084;  ///< circles only
  double border_m = 0.012;          ///< light plate around the pattern (the detectors' quiet zone)
  float dark_grey = 35, light_grey = 215;

  /// Half-size of the plate (x, y), border included.
  Eigen::Vector2d halfExtent_m() const;
  /// The pattern's points (inner corners or circle centres) in the board frame, in detector order.
  std::vector<Eigen::Vector3d> points_m() const;
  /// 0 light, 1 dark, -1 off the plate, at board coordinates (x, y).
  int shadeAt(double x_m, double y_m) const;
};

/// The plate's four outer corners in the world.
std::array<Eigen::Vector3d, 4> boardOutline(const BoardLayout& board, const Eigen::Isometry3d& board_to_world);
/// True if the whole plate is in front of the camera and inside its image by `margin_px`.
bool boardInImage(const CameraModel& camera, const BoardLayout& board, const Eigen::Isometry3d& board_to_world,
                  double margin_px);

/// Draws the board over `image` (grey, the camera's size): the plate's pixels replaced, its edge
/// pixels averaged over `antialias`² rays with the image's own value where a ray misses the plate.
/// Either face of the plate shows the pattern.
void drawBoard(const CameraModel& camera, const BoardLayout& board, const Eigen::Isometry3d& board_to_world, int antialias,
               Image& image);

/// A deterministic sequence of board poses for calibration, seen by both cameras of a rig.
struct BoardPoseSequence {
  int views = 15;
  Eigen::Vector3d target_m = DefaultRig::workspaceCentre();  ///< the plate's centre at zero offset
  double tilt_rad = 0.65;     ///< tilt of the plate from facing the cameras (golden-angle directions)
  double roll_rad = 0.15;     ///< in-plane turn, alternating sign
  double inner_reach = 0.4;   ///< every fourth view goes this fraction of the way out, the others all of it
  double margin_px = 8;       ///< the plate stays this far inside both images
};

/// The poses: view k tilted by tilt_rad (every third view by 0.6 tilt_rad) about a direction
/// turned by the golden angle from the last's, turned in its plane by ±roll_rad, and moved from
/// the target across the line of sight, in the direction of angle 2π × the k-th Halton number
/// (base 3), as far as the plate stays in both images margin_px from their edges (every fourth
/// view: inner_reach of that), so that the views spread over the images, out to their edges.
/// Throws std::invalid_argument when a view does not fit even at the target. Untilted, the plate
/// faces the cameras' midpoint, its normal away from them, x to the right and y down in the images.
std::vector<Eigen::Isometry3d> boardPoses(const BoardPoseSequence& sequence, const BoardLayout& board, const StereoRig& rig);

}  // namespace rhecs::sim
