#pragma once
// The calibration target in the laser data (Sec. 5.1, laser branch).
//
// Several stationary scans are accumulated into one cloud. Planes are extracted by iterative
// MLESAC (Torr & Zisserman 2000): the best plane of the remaining points is found, its largest
// spatially connected inlier cluster becomes a segment and is removed, and so on. The target is
// the pair of parallel segments at the target's stand-off whose extents match its two
// rectangles. Final plane fits follow the paper: the foreground plane is refitted only from the
// points in a circle around its centroid (its margins carry mixed returns and edge effects);
// the background plane, whose centre the foreground hides, from all its inliers.
//
// The rectangles' edges are never taken from the edge points' ranges — exactly the returns that
// problem (B), mixed measurements at depth discontinuities, corrupts. Instead, wherever a scan
// line leaves a plane (the next return along the ring, or on the next laser up or down, is
// farther away or missing) the edge lies between two laser rays; both rays are intersected with
// the fitted plane (plane–line intersections) and the midpoint of that bracket is an edge
// sample whose uncertainty is the bracket's width (problem (A), sparse sampling, made explicit).
// A rectangle of the known size is fitted to each plane's edge samples (the edge lines and their
// intersections, the corners), and the eight corners are then refined jointly under the
// target's geometry (corner_refine.hpp): edge samples to their edge lines, corners onto their
// planes. Accumulating scans with slightly different firing azimuths narrows the brackets.
//
// Preconditions: the target stands roughly upright (|roll| < 45° about the lidar's up axis z),
// faces the lidar, and lies within [min_range_m, max_range_m]. Roll it by 10–30°: a spinning
// lidar's lasers sit at fixed elevations, so an upright target's top and bottom edges fall between
// two lasers and are located only to half the beam spacing; rolled, they cross many scan lines.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/calib/corner_refine.hpp"
#include "pipeline/calib/scan_rings.hpp"
#include "pipeline/calib/target.hpp"
#include "pipeline/frame.hpp"

namespace semmap::calib {

struct LaserTargetOptions {
  /// Points outside this range band are ignored [m].
  double min_range_m = 0.5;
  double max_range_m = 20.0;
  /// MLESAC inlier noise, 1σ of point-to-plane residuals [m]; inliers lie within 3σ.
  /// HDL-64E-class range noise is ~1–2 cm.
  double plane_sigma_m = 0.015;
  /// Hypotheses per extracted plane.
  int mlesac_iterations = 400;
  /// Hypotheses are scored on at most this many random points (the final inlier set uses all).
  int mlesac_max_score_points = 3000;
  /// EM steps estimating a hypothesis' inlier fraction.
  int mlesac_em_iterations = 4;
  /// Planes extracted at most, and the smallest segment kept [points].
  int max_planes = 12;
  int min_plane_points = 30;
  /// Cell of the in-plane grid whose 8-connectivity defines a connected segment [m]: larger
  /// than the ring spacing at max range on the target (HDL-64E: 0.4° ≈ 7 cm at 10 m).
  double cluster_cell_m = 0.12;
  /// Target identification: largest angle between the two planes' normals [deg] ...
  double parallel_tolerance_deg = 6.0;
  /// ... largest deviation of their distance from the stand-off [m] ...
  double standoff_tolerance_m = 0.06;
  /// ... and a segment must cover its rectangle: at most this fraction of its points outside the
  /// best-placed rectangle of the known size, and at most this relative shortfall of extent.
  double size_tolerance = 0.35;
  /// The target must face the lidar: the angle between its normal and the line of sight to it
  /// at most this [deg]. Beyond, returns graze the boards and edges smear along the line of sight.
  double max_incidence_deg = 70.0;
  /// Final foreground fit: circle radius as a fraction of half the foreground's smaller side.
  double centre_circle_fraction = 0.8;
  /// A neighbour farther than `gap_factor` azimuth steps marks missing returns in between.
  double gap_factor = 1.6;
  /// A neighbour return nearer than the plane by more than this is an occluder, not an edge [m].
  double occlusion_margin_m = 0.05;
  /// Refinement: corners stay on their fitted plane within the plane's own uncertainty at the
  /// corner (from its fit residuals and extent) plus this 1σ [m].
  double plane_tolerance_m = 0.001;
  /// Full divergence angle of a laser beam [mrad] (HDL-64E: ~2). A beam's footprint blurs where
  /// an edge appears by up to its radius in every direction, also across the bracket.
  double beam_divergence_mrad = 3.0;
  /// Smallest 1σ of an edge sample across its edge [m] (mechanical edge quality).
  double edge_sigma_floor_m = 0.002;
  /// Huber threshold of edge residuals, in σ.
  double huber_k = 2.5;
  /// Edge samples farther than this (plus half their bracket) from the placed rectangle's
  /// outline are dropped: they outline something attached to the board [m].
  double edge_gate_m = 0.03;
  /// Brackets crossing their edge at less than this angle are dropped [deg].
  double min_crossing_angle_deg = 20.0;
  /// A plane's returns beyond its placed outline by more than this are not the board's [m].
  double membership_margin_m = 0.02;
  /// The known-size rectangle fit alternates side assignment and LM this many times.
  int rectangle_fit_rounds = 4;
  CornerRefineOptions refine;
  ScanRingOptions rings;
  std::uint32_t seed = 7;  // MLESAC sampler; results are deterministic for seed and input

  bool isValid(std::string* why = nullptr) const;
};

/// A fitted plane n·x = n·centroid, normal towards the sensor.
struct LaserPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  int fit_points = 0;   // points of the final fit
  double rms_m = 0.0;   // RMS point-to-plane residual of the final fit
  double spread_m = 0.0; // RMS extent of the fit points along the plane's narrower in-plane axis
  double signedDistance(const Eigen::Vector3d& p) const { return normal.dot(p - centroid); }
};

/// A sample of a rectangle edge: midpoint of a bracket between two rays on the plane.
struct LaserEdgePoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d bracket = Eigen::Vector3d::Zero();  // from the on-plane ray to the off-plane ray [m]
  int rect = 0;            // 0 background, 1 foreground
  int side = 0;            // 0 top, 1 right, 2 bottom, 3 left (assigned by the rectangle fit)
  bool across_rings = false;  // bracketed by two lasers (vertical) rather than within a ring
  double sigma_m = 0.0;    // 1σ across the edge used in the refinement
};

struct LaserTargetResult {
  bool ok = false;
  std::string failure;  // why not ok, for the user
  TargetCorners corners{};          // refined, lidar frame [m]
  TargetCorners initial_corners{};  // from the known-size rectangle fits
  LaserPlane planes[2];             // background, foreground
  std::vector<LaserEdgePoint> edges;
  int planes_extracted = 0;
  double edge_rms_m = 0.0;  // RMS distance of the edge samples to the refined edges
  CornerRefineResult refine;
};

/// Finds the target in an accumulated stationary cloud (lidar frame).
LaserTargetResult detectLaserTarget(const PointMatrix& points, const TargetSpec& spec,
                                    const LaserTargetOptions& options = {});

}  // namespace semmap::calib
