#pragma once
// Image-only frames with per-pixel ground truth (Frame::pixel_labels, CV_8UC1 ClassId values,
// 255 = ignored):
//
//  * CamVid, SegNet layout: `CamVid/{train,val,test}/*.png` with label-id PNGs of the same name
//    in `CamVid/{train,val,test}annot/` (whichever splits are present, in that order). Ids:
//    1 Building → wall, 3 Road → tarmac, 4 Pavement → pavement, 5 Tree → foliage, 8 Car → vehicle;
//    0 Sky, 2 Pole, 6 SignSymbol, 7 Fence, 9 Pedestrian, 10 Bicyclist, 11 Unlabelled → ignored;
//    any other value is an error (the file is not a CamVid label image).
//    CamVid publishes no intrinsics: the frames carry a nominal pinhole (f = image width px,
//    principal point at the centre) only so that Frame's camera contract holds; they have no
//    scans, so it never projects anything.
//
//  * Colour-coded CamVid-palette label images, KITTI seq-15 layout: `gt_label/<name>/NNNNNN.png`
//    labelling `sequences/<NN>/image_2/NNNNNN.png`, where <NN> is the trailing number of <name>
//    ("kitti_15" → 15). Colours: (128,64,128) road → tarmac, (0,0,192) sidewalk → pavement,
//    (128,0,0) building → wall, (128,128,0) vegetation → foliage, (64,0,128) car → vehicle;
//    (0,0,0) void, (64,64,128) fence, (192,192,128) pole, (192,128,128) sign, (128,128,128) sky,
//    (64,64,0) pedestrian, (0,128,192) bicyclist → ignored; any other colour is an error.
//    Only labelled images become frames (open sequences/NN itself for all images). The camera is
//    P2 of sequences/NN/calib.txt when present. Seq 15's frame-0 label is ~8 px left of its image
//    (see its SOURCE.md); it is passed through unshifted.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>

#include "drivers/label_maps.hpp"
#include "drivers/source.hpp"

namespace semmap {

/// Converts a label-id image (CV_8UC1) / a colour label image (CV_8UC3, BGR) to ClassId values.
/// kCorrupt naming `where` and the first offending pixel for values / colours not in the tables.
cv::Mat classImageFromCamvidIds(const cv::Mat& ids, const std::string& where);
cv::Mat classImageFromPalette(const cv::Mat& color_bgr, const std::string& where);

/// The CamVid root (holding train/ + trainannot/ ...) that `path` names, or empty.
std::filesystem::path findCamvidRoot(const std::filesystem::path& path);
/// True for the seq-15 layout (gt_label/ and sequences/).
bool isLabelImageLayout(const std::filesystem::path& path);

std::unique_ptr<FrameSource> openCamvid(const std::filesystem::path& path, const OpenOptions& options);
std::unique_ptr<FrameSource> openLabelImages(const std::filesystem::path& path, const OpenOptions& options);

}  // namespace semmap
