#include "pipeline/features.hpp"

#include <array>

namespace semmap {
namespace {

struct NamedSet {
  FeatureSetKind kind;
  const char* name;
};

// Table 3's names as the CLI and the model file spell them.
constexpr std::array<NamedSet, 7> kSets{{
    {FeatureSetKind::kMinimal, "minimal"},
    {FeatureSetKind::kIcra07, "icra07"},
    {FeatureSetKind::kExtGeom, "extgeom"},
    {FeatureSetKind::kExtGeomTexture, "extgeom-texture"},
    {FeatureSetKind::kExtGeomRemission, "extgeom-remission"},
    {FeatureSetKind::kExtGeomHog, "extgeom-hog"},
    {FeatureSetKind::kExtGeomHogRemission, "extgeom-hog-remission"},
}};

void appendRange(std::vector<int>& cols, int first, int count) {
  for (int c = first; c < first + count; ++c) cols.push_back(c);
}

}  // namespace

std::optional<FeatureSpec> FeatureSpec::fromName(const std::string& name) {
  for (const auto& set : kSets)
    if (name == set.name) return FeatureSpec{set.kind};
  return std::nullopt;
}

std::string FeatureSpec::name() const {
  for (const auto& set : kSets)
    if (set.kind == kind) return set.name;
  return "unknown";
}

TextureDescriptor FeatureSpec::descriptor() const {
  switch (kind) {
    case FeatureSetKind::kExtGeomTexture: return TextureDescriptor::kSift;
    case FeatureSetKind::kExtGeomHog:
    case FeatureSetKind::kExtGeomHogRemission: return TextureDescriptor::kGradientHistogram;
    default: return TextureDescriptor::kNone;
  }
}

std::vector<int> FeatureSpec::columns() const {
  using namespace feature_col;
  const bool ext_geometry = kind != FeatureSetKind::kMinimal && kind != FeatureSetKind::kIcra07;
  const bool remission = kind == FeatureSetKind::kExtGeomRemission || kind == FeatureSetKind::kExtGeomHogRemission;
  // Ascending column order, so every set is a sub-sequence of the full record.
  std::vector<int> cols{kNormalCos};
  if (ext_geometry) cols.insert(cols.end(), {kPlaneFit, kPatchSize, kHeight});
  appendRange(cols, kImageX, 2);
  appendRange(cols, kHueHist, kBins);
  appendRange(cols, kSatHist, kBins);
  if (kind == FeatureSetKind::kIcra07) cols.insert(cols.end(), {kHueStd, kSatStd});
  if (descriptor() != TextureDescriptor::kNone) appendRange(cols, kDescriptor, kDescriptorDims);
  if (remission) cols.push_back(kRemission);
  return cols;
}

}  // namespace semmap
