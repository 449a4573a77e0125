# semmap::drivers — datasets and logs into Frames; GPS/INS → poses; synthetic scenes.
add_library(semmap_drivers STATIC)
add_library(semmap::drivers ALIAS semmap_drivers)
target_include_directories(semmap_drivers PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(semmap_drivers
  PUBLIC semmap::pipeline
  PRIVATE opencv_imgcodecs Threads::Threads semmap_warnings)

# real datasets, point clouds, logs, format detection
target_sources(semmap_drivers PRIVATE
  dataset_files.cpp
  extrinsic.cpp
  kitti_calib.cpp
  kitti_object.cpp
  kitti_odometry.cpp
  kitti_raw.cpp
  kitti_scan.cpp
  label_images.cpp
  label_maps.cpp
  log_format.cpp
  overlay.cpp
  oxts.cpp
  pointcloud_io.cpp
  pointcloud_source.cpp
  source.cpp
)
# PCL only for pointcloud_io.cpp's loaders (PRIVATE: nothing above drivers sees PCL). We link the
# two library files rather than ${PCL_LIBRARIES}: that list drags in VTK's imported targets, whose
# VTK::mpi needs MPI::MPI_C, which cannot exist in this C++-only project (generate step fails).
target_link_libraries(semmap_drivers PRIVATE $<TARGET_FILE:pcl_io> $<TARGET_FILE:pcl_common>)
target_include_directories(semmap_drivers SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})

# synthetic street scenes (sim:street)
target_sources(semmap_drivers PRIVATE
  sim/centreline.cpp
  sim/gps_ins.cpp
  sim/lidar.cpp
  sim/materials.cpp
  sim/primitives.cpp
  sim/render.cpp
  sim/scene.cpp
  sim/street.cpp
  sim/street_scene.cpp
  sim/uri.cpp
)

# synthetic calibration-target scenes (sim:target)
target_sources(semmap_drivers PRIVATE
  sim/target.cpp
)
