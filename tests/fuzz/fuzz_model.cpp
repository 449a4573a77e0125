// Fuzz target: model files (pipeline/model.hpp Model::read from an istream).
//
// The header holds the payload's size and CRC-32, so each input is read twice: as it is, and
// with size and CRC rewritten to match the bytes that follow the header, so that mutated
// payloads reach the decoder. A model the reader accepts must also be usable (posteriors for
// every kind of evidence) and survive a write / read round trip: read() promises to validate
// everything the labeller relies on.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "pipeline/crc32.hpp"
#include "pipeline/error.hpp"
#include "pipeline/model.hpp"
#include "tests/fuzz/fuzz_input.hpp"

namespace {

using semmap::Model;

/// Size and CRC of the payload after the header, as the writer would have stored them.
bool repairHeader(std::string& file) {
  namespace mf = semmap::model_file;
  if (file.size() < mf::kHeaderSize) return false;
  const std::uint64_t size = file.size() - mf::kHeaderSize;
  const std::uint32_t crc = semmap::crc32(std::string_view(file).substr(mf::kHeaderSize));
  const std::string before = file.substr(12, 12);
  std::memcpy(file.data() + 12, &size, 8);
  std::memcpy(file.data() + 20, &crc, 4);
  return file.compare(12, 12, before) != 0;
}

void exercise(const Model& model) {
  const semmap::FeatureMatrix features = semmap::FeatureMatrix::Zero(2, semmap::feature_col::kFullDims);
  const std::vector<std::uint8_t> is_ground = {1, 0};
  const auto leaves = static_cast<Eigen::Index>(model.classes().numLeaves());
  for (const auto evidence : {semmap::Evidence::kGeometryAndAppearance, semmap::Evidence::kGeometryOnly,
                              semmap::Evidence::kAppearanceOnly}) {
    for (const auto kernel : {semmap::ClassifyOptions::Kernel::kExact, semmap::ClassifyOptions::Kernel::kFast}) {
      const Eigen::MatrixXf p = model.posteriors(features, evidence, is_ground, {kernel});
      FUZZ_CHECK(p.rows() == 2 && p.cols() == leaves);
    }
  }
  std::stringstream out;
  model.write(out);
  (void)Model::read(out, "fuzz round trip");  // must not throw: it is a model we accepted
}

void readModel(const std::string& bytes) {
  std::optional<Model> model;
  try {
    std::istringstream in(bytes);
    model = Model::read(in, "fuzz.smm");
  } catch (const semmap::Error&) {
    return;
  }
  exercise(*model);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string file(semmap::fuzz::asText(data, size));
  readModel(file);
  if (repairHeader(file)) readModel(file);
  return 0;
}
