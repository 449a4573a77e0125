#include "pipeline/model.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <istream>
#include <limits>
#include <numeric>
#include <ostream>
#include <sstream>

#include "pipeline/crc32.hpp"
#include "pipeline/error.hpp"

namespace semmap {

const char* toString(ExpertKind kind) {
  switch (kind) {
    case ExpertKind::kGeometry: return "geometry";
    case ExpertKind::kAppearance: return "appearance";
    case ExpertKind::kFull: return "full";
    case ExpertKind::kSplitter: return "splitter";
  }
  return "unknown";
}

const char* toString(Branch branch) {
  switch (branch) {
    case Branch::kGround: return "ground";
    case Branch::kNonGround: return "non_ground";
    case Branch::kAll: return "all";
  }
  return "unknown";
}


namespace {

constexpr std::uint32_t kMaxExperts = 64;
constexpr std::uint32_t kMaxClassifiers = 255;
constexpr std::uint32_t kMaxStringBytes = 1u << 20;

// ---- structure of an expert, derived once ----------------------------------------------------

/// How an expert's classifier outputs become leaf posteriors (see model.hpp).
struct ExpertPlan {
  std::vector<int> top;                 // classifier indices of top-level targets
  std::vector<int> leaf_top;            // per leaf: position in `top`, -1 if no target covers it
  std::vector<int> leaf_refiner;        // per leaf: classifier refining it, -1 if none
  std::vector<int> top_leaf_count;      // per top target: leaves of the branch it covers
  std::vector<int> top_refined_count;   // per top target: leaves with a refinement classifier
  std::vector<float> prior;             // per leaf: the training prior implied by the targets
};

bool inBranch(const ClassSet& classes, ClassId leaf, Branch branch) {
  if (branch == Branch::kAll) return true;
  return classes.info(leaf).is_ground == (branch == Branch::kGround);
}

ExpertPlan planExpert(const ClassSet& classes, const Expert& e) {
  const std::size_t n_leaves = classes.numLeaves();
  ExpertPlan plan;
  plan.leaf_top.assign(n_leaves, -1);
  plan.leaf_refiner.assign(n_leaves, -1);
  plan.prior.assign(n_leaves, 0.0f);
  for (std::size_t k = 0; k < e.classifiers.size(); ++k)
    if (!e.classifiers[k].refines) plan.top.push_back(static_cast<int>(k));
  plan.top_leaf_count.assign(plan.top.size(), 0);
  plan.top_refined_count.assign(plan.top.size(), 0);
  for (std::size_t t = 0; t < plan.top.size(); ++t) {
    const ClassId node = e.classifiers[static_cast<std::size_t>(plan.top[t])].target;
    for (std::size_t l = 0; l < n_leaves; ++l) {
      const ClassId leaf(static_cast<std::uint8_t>(l));
      if (inBranch(classes, leaf, e.branch) && classes.covers(node, leaf)) {
        plan.leaf_top[l] = static_cast<int>(t);
        ++plan.top_leaf_count[t];
      }
    }
  }
  for (std::size_t k = 0; k < e.classifiers.size(); ++k) {
    const auto& c = e.classifiers[k];
    if (!c.refines) continue;
    plan.leaf_refiner[c.target.value] = static_cast<int>(k);
    const int t = plan.leaf_top[c.target.value];
    if (t >= 0) ++plan.top_refined_count[static_cast<std::size_t>(t)];
  }
  for (std::size_t l = 0; l < n_leaves; ++l) {
    const int t = plan.leaf_top[l];
    if (t >= 0)
      plan.prior[l] = 1.0f / (static_cast<float>(plan.top.size()) * static_cast<float>(plan.top_leaf_count[static_cast<std::size_t>(t)]));
  }
  return plan;
}

// ---- validation (shared by fromContents and the reader) --------------------------------------

bool validateBank(const RbfBank& bank, const Expert& e, const char* which, std::string* why) {
  std::string inner;
  if (!bank.isValid(&inner)) return (*why = std::string(which) + " bank: " + inner, false);
  if (bank.functions.empty()) return true;
  if (bank.functions.size() != e.classifiers.size())
    return (*why = std::string(which) + " bank: one decision function per classifier expected", false);
  if (bank.basis.cols() != static_cast<Eigen::Index>(e.columns.size()))
    return (*why = std::string(which) + " bank: basis width differs from the expert's columns", false);
  return true;
}

bool validateExpert(const ClassSet& classes, const Expert& e, std::string* why) {
  const std::size_t d = e.columns.size();
  if (d == 0 || d > static_cast<std::size_t>(feature_col::kFullDims)) return (*why = "column count out of range", false);
  for (std::size_t j = 0; j < d; ++j) {
    if (e.columns[j] < 0 || e.columns[j] >= feature_col::kFullDims) return (*why = "column index out of range", false);
    if (j > 0 && e.columns[j] <= e.columns[j - 1]) return (*why = "columns must ascend", false);
  }
  if (static_cast<std::size_t>(e.scaling.dims()) != d || e.scaling.scale.size() != e.scaling.offset.size())
    return (*why = "scaling size differs from the column count", false);
  if (!e.scaling.isFinite()) return (*why = "scaling is not finite", false);
  if (e.classifiers.empty() || e.classifiers.size() > kMaxClassifiers) return (*why = "classifier count out of range", false);
  if (!(e.pooling_weight > 0 && e.pooling_weight <= 4)) return (*why = "pooling weight outside (0, 4]", false);  // also NaN
  if (e.exact.functions.empty()) return (*why = "exact bank has no decision functions", false);
  if (!validateBank(e.exact, e, "exact", why) || !validateBank(e.fast, e, "fast", why)) return false;
  if ((e.kind == ExpertKind::kSplitter) != (e.branch == Branch::kAll))
    return (*why = "the splitter (and only it) spans both branches", false);
  if (e.kind == ExpertKind::kSplitter && e.classifiers.size() != 1) return (*why = "the splitter has exactly one classifier", false);
  for (std::size_t k = 0; k < e.classifiers.size(); ++k) {
    const auto& c = e.classifiers[k];
    const std::string name = "classifier " + std::to_string(k);
    if (!classes.contains(c.target)) return (*why = name + ": unknown target class", false);
    if (!c.platt.isFinite()) return (*why = name + ": Platt parameters are not finite", false);
    if (!(std::isfinite(c.params.C) && std::isfinite(c.params.gamma) && std::isfinite(c.cv_accuracy) &&
          std::isfinite(c.calib_accuracy)))
      return (*why = name + ": non-finite training record", false);
    if (e.kind == ExpertKind::kSplitter) continue;
    bool any_leaf_in_branch = false;
    for (ClassId leaf : classes.leaves()) any_leaf_in_branch |= classes.covers(c.target, leaf) && inBranch(classes, leaf, e.branch);
    if (!any_leaf_in_branch) return (*why = name + ": target has no leaf in the expert's branch", false);
    if (c.refines) {
      if (!classes.contains(*c.refines)) return (*why = name + ": unknown refined class", false);
      if (!classes.info(c.target).is_leaf || !classes.covers(*c.refines, c.target) || *c.refines == c.target)
        return (*why = name + ": a refinement target must be a leaf under the refined node", false);
      bool found = false;
      for (const auto& o : e.classifiers) found |= !o.refines && o.target == *c.refines;
      if (!found) return (*why = name + ": refines a node that is not a top-level target", false);
      for (std::size_t m = 0; m < k; ++m)
        if (e.classifiers[m].refines && e.classifiers[m].target == c.target) return (*why = name + ": duplicate refinement", false);
    } else {
      for (std::size_t m = 0; m < e.classifiers.size(); ++m) {
        const auto& o = e.classifiers[m];
        if (m == k || o.refines) continue;
        if (classes.covers(o.target, c.target) || classes.covers(c.target, o.target))
          return (*why = name + ": top-level targets overlap", false);
      }
    }
  }
  return true;
}

bool validateContents(const ModelContents& m, std::string* why) {
  if (m.classes.numLeaves() == 0) return (*why = "class set has no leaves", false);
  const auto& g = m.ground;
  if (!(std::isfinite(g.max_height_m) && std::isfinite(g.min_normal_cos) && std::isfinite(g.training_error)))
    return (*why = "ground thresholds are not finite", false);
  if (g.training_error < 0 || g.training_error > 1) return (*why = "ground training error outside [0, 1]", false);
  if (!(g.low_height_m <= g.max_height_m))  // also NaN and +∞ (max_height_m is finite here)
    return (*why = "ground low band must be below the height threshold (or −∞)", false);
  const auto& sg = m.segmentation;
  if (!(sg.k > 0 && sg.k <= 1e6f)) return (*why = "segmentation k must be in (0, 1e6]", false);  // also NaN
  if (sg.min_size_px < 1 || sg.min_size_px > 1000000) return (*why = "segmentation min_size_px must be in [1, 1e6]", false);
  if (!std::isnan(sg.training_accuracy) && !(sg.training_accuracy >= 0 && sg.training_accuracy <= 1))
    return (*why = "segmentation training accuracy outside [0, 1]", false);
  const auto kind = static_cast<int>(m.features.kind);
  if (kind < 0 || kind > static_cast<int>(FeatureSetKind::kExtGeomHogRemission)) return (*why = "unknown feature set", false);
  if (m.experts.size() > kMaxExperts) return (*why = "too many experts", false);
  for (std::size_t i = 0; i < m.experts.size(); ++i) {
    std::string inner;
    if (!validateExpert(m.classes, m.experts[i], &inner)) {
      *why = std::string("expert ") + std::to_string(i) + " (" + toString(m.experts[i].kind) + "/" +
             toString(m.experts[i].branch) + "): " + inner;
      return false;
    }
    for (std::size_t j = 0; j < i; ++j)
      if (m.experts[j].kind == m.experts[i].kind && m.experts[j].branch == m.experts[i].branch)
        return (*why = "expert " + std::to_string(i) + ": duplicate kind and branch", false);
  }
  return true;
}

// ---- byte streams ----------------------------------------------------------------------------

class ByteWriter {
 public:
  void u8(std::uint8_t v) { buf_.push_back(static_cast<char>(v)); }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) u8(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) u8(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    buf_ += s;
  }
  void count(std::size_t n) { u32(static_cast<std::uint32_t>(n)); }
  const std::string& bytes() const { return buf_; }

 private:
  std::string buf_;
};

class ByteReader {
 public:
  ByteReader(std::string_view bytes, std::string source) : bytes_(bytes), source_(std::move(source)) {}

  std::uint8_t u8(const char* field) {
    need(1, field);
    return static_cast<std::uint8_t>(bytes_[pos_++]);
  }
  std::uint32_t u32(const char* field) {
    need(4, field);
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(bytes_[pos_++])) << (8 * i);
    return v;
  }
  std::uint64_t u64(const char* field) {
    need(8, field);
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes_[pos_++])) << (8 * i);
    return v;
  }
  float f32(const char* field) { return finite(std::bit_cast<float>(u32(field)), field); }
  double f64(const char* field) { return finite(std::bit_cast<double>(u64(field)), field); }
  std::string str(const char* field) {
    const std::uint32_t n = u32(field);
    if (n > kMaxStringBytes) fail(std::string(field) + ": string length " + std::to_string(n) + " too large");
    need(n, field);
    std::string s(bytes_.substr(pos_, n));
    pos_ += n;
    return s;
  }
  /// A count of elements of `element_bytes` each that must fit in the remaining bytes and be
  /// at most `max_count`: a hostile count fails here, before anything is allocated.
  std::size_t count(const char* field, std::size_t element_bytes, std::size_t max_count) {
    const std::uint32_t n = u32(field);
    if (n > max_count) fail(std::string(field) + ": count " + std::to_string(n) + " exceeds " + std::to_string(max_count));
    if (element_bytes > 0 && static_cast<std::uint64_t>(n) * element_bytes > remaining())
      fail(std::string(field) + ": count " + std::to_string(n) + " exceeds the remaining " + std::to_string(remaining()) +
           " bytes");
    return n;
  }
  std::size_t remaining() const { return bytes_.size() - pos_; }
  [[noreturn]] void fail(const std::string& message) const {
    throw Error(ErrorKind::kCorrupt, source_, message + " (payload byte " + std::to_string(pos_) + ")");
  }

 private:
  std::string_view bytes_;
  std::string source_;
  std::size_t pos_ = 0;

  void need(std::size_t n, const char* field) {
    if (remaining() < n) fail(std::string("truncated reading ") + field);
  }
  template <typename T>
  T finite(T v, const char* field) {
    if (!std::isfinite(v)) fail(std::string(field) + " is not finite");
    return v;
  }
};

// ---- (de)serialisation of the parts ----------------------------------------------------------

void writeBank(ByteWriter& w, const RbfBank& bank) {
  w.count(static_cast<std::size_t>(bank.basis.rows()));
  w.count(static_cast<std::size_t>(bank.basis.cols()));
  for (Eigen::Index i = 0; i < bank.basis.rows(); ++i)
    for (Eigen::Index j = 0; j < bank.basis.cols(); ++j) w.f32(bank.basis(i, j));
  w.count(bank.functions.size());
  for (const auto& f : bank.functions) {
    w.f64(f.gamma);
    w.f64(f.bias);
    w.count(f.basis_index.size());
    for (auto idx : f.basis_index) w.u32(idx);
    w.count(static_cast<std::size_t>(f.weight.size()));
    for (Eigen::Index j = 0; j < f.weight.size(); ++j) w.f64(f.weight[j]);
  }
}

RbfBank readBank(ByteReader& r) {
  RbfBank bank;
  const std::size_t rows = r.count("bank.rows", 0, 1u << 24);
  const std::size_t cols = r.count("bank.cols", 0, static_cast<std::size_t>(feature_col::kFullDims));
  if (rows > 0 && cols > 0 && static_cast<std::uint64_t>(rows) * cols * 4 > r.remaining())
    r.fail("bank.basis: " + std::to_string(rows) + " x " + std::to_string(cols) + " floats exceed the remaining bytes");
  bank.basis.resize(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  for (std::size_t i = 0; i < rows; ++i)
    for (std::size_t j = 0; j < cols; ++j) bank.basis(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = r.f32("bank.basis");
  const std::size_t n_functions = r.count("bank.functions", 8 + 8 + 4 + 4, kMaxClassifiers);
  for (std::size_t k = 0; k < n_functions; ++k) {
    RbfFunction f;
    f.gamma = r.f64("function.gamma");
    f.bias = r.f64("function.bias");
    const std::size_t n_index = r.count("function.basis_index", 4, rows);
    f.basis_index.resize(n_index);
    for (auto& idx : f.basis_index) idx = r.u32("function.basis_index");
    const std::size_t n_weight = r.count("function.weights", 8, rows);
    f.weight.resize(static_cast<Eigen::Index>(n_weight));
    for (std::size_t j = 0; j < n_weight; ++j) f.weight[static_cast<Eigen::Index>(j)] = r.f64("function.weight");
    bank.functions.push_back(std::move(f));
  }
  return bank;
}

void writeExpert(ByteWriter& w, const Expert& e) {
  w.u8(static_cast<std::uint8_t>(e.kind));
  w.u8(static_cast<std::uint8_t>(e.branch));
  w.count(e.columns.size());
  for (int c : e.columns) w.u32(static_cast<std::uint32_t>(c));
  for (Eigen::Index j = 0; j < e.scaling.offset.size(); ++j) w.f32(e.scaling.offset[j]);
  for (Eigen::Index j = 0; j < e.scaling.scale.size(); ++j) w.f32(e.scaling.scale[j]);
  w.count(e.classifiers.size());
  for (const auto& c : e.classifiers) {
    w.u8(c.target.value);
    w.u8(c.refines ? 1 : 0);
    w.u8(c.refines ? c.refines->value : 0);
    w.f64(c.platt.A);
    w.f64(c.platt.B);
    w.f64(c.params.C);
    w.f64(c.params.gamma);
    w.f64(c.cv_accuracy);
    w.f64(c.calib_accuracy);
    w.u32(c.train_positives);
    w.u32(c.train_negatives);
    w.u32(c.calib_positives);
    w.u32(c.calib_negatives);
  }
  writeBank(w, e.exact);
  writeBank(w, e.fast);
}

Expert readExpert(ByteReader& r) {
  Expert e;
  const std::uint8_t kind = r.u8("expert.kind");
  const std::uint8_t branch = r.u8("expert.branch");
  if (kind > static_cast<std::uint8_t>(ExpertKind::kSplitter)) r.fail("expert.kind " + std::to_string(kind) + " unknown");
  if (branch > static_cast<std::uint8_t>(Branch::kAll)) r.fail("expert.branch " + std::to_string(branch) + " unknown");
  e.kind = static_cast<ExpertKind>(kind);
  e.branch = static_cast<Branch>(branch);
  const std::size_t d = r.count("expert.columns", 4 + 4 + 4, static_cast<std::size_t>(feature_col::kFullDims));
  for (std::size_t j = 0; j < d; ++j) {
    const std::uint32_t c = r.u32("expert.column");
    if (c >= static_cast<std::uint32_t>(feature_col::kFullDims)) r.fail("expert.column " + std::to_string(c) + " out of range");
    e.columns.push_back(static_cast<int>(c));
  }
  e.scaling.offset.resize(static_cast<Eigen::Index>(d));
  e.scaling.scale.resize(static_cast<Eigen::Index>(d));
  for (std::size_t j = 0; j < d; ++j) e.scaling.offset[static_cast<Eigen::Index>(j)] = r.f32("scaling.offset");
  for (std::size_t j = 0; j < d; ++j) e.scaling.scale[static_cast<Eigen::Index>(j)] = r.f32("scaling.scale");
  constexpr std::size_t kClassifierBytes = 3 + 6 * 8 + 4 * 4;
  const std::size_t n = r.count("expert.classifiers", kClassifierBytes, kMaxClassifiers);
  for (std::size_t k = 0; k < n; ++k) {
    TargetClassifier c;
    c.target = ClassId(r.u8("classifier.target"));
    const std::uint8_t has_refines = r.u8("classifier.has_refines");
    const std::uint8_t refines = r.u8("classifier.refines");
    if (has_refines > 1) r.fail("classifier.has_refines must be 0 or 1");
    if (has_refines) c.refines = ClassId(refines);
    c.platt.A = r.f64("classifier.platt_A");
    c.platt.B = r.f64("classifier.platt_B");
    c.params.C = r.f64("classifier.C");
    c.params.gamma = r.f64("classifier.gamma");
    c.cv_accuracy = r.f64("classifier.cv_accuracy");
    c.calib_accuracy = r.f64("classifier.calib_accuracy");
    c.train_positives = r.u32("classifier.train_positives");
    c.train_negatives = r.u32("classifier.train_negatives");
    c.calib_positives = r.u32("classifier.calib_positives");
    c.calib_negatives = r.u32("classifier.calib_negatives");
    e.classifiers.push_back(c);
  }
  e.exact = readBank(r);
  e.fast = readBank(r);
  return e;
}

std::string encodePayload(const ModelContents& m) {
  ByteWriter w;
  std::ostringstream classes;
  m.classes.write(classes);
  w.str(classes.str());
  w.u8(static_cast<std::uint8_t>(m.features.kind));
  w.f32(m.ground.max_height_m);
  w.f32(m.ground.min_normal_cos);
  w.f32(m.ground.training_error);
  w.f32(m.ground.low_height_m);  // version 2
  w.f32(m.segmentation.k);        // version 3
  w.u32(m.segmentation.min_size_px);
  w.f32(m.segmentation.training_accuracy);  // NaN = not tuned
  w.str(m.provenance.created_utc);
  w.str(m.provenance.command);
  w.str(m.provenance.data_summary);
  w.str(m.provenance.semmap_version);
  w.count(m.experts.size());
  for (const auto& e : m.experts) writeExpert(w, e);
  for (const auto& e : m.experts) w.f32(e.pooling_weight);  // version 4
  return w.bytes();
}

ModelContents decodePayload(std::string_view payload, const std::string& source, std::uint32_t version) {
  ByteReader r(payload, source);
  ModelContents m;
  {
    std::istringstream classes(r.str("class_set"));
    m.classes = ClassSet::parse(classes, source + " (class set)");
  }
  const std::uint8_t kind = r.u8("feature_set");
  if (kind > static_cast<std::uint8_t>(FeatureSetKind::kExtGeomHogRemission)) r.fail("feature_set " + std::to_string(kind) + " unknown");
  m.features.kind = static_cast<FeatureSetKind>(kind);
  m.ground.max_height_m = r.f32("ground.max_height_m");
  m.ground.min_normal_cos = r.f32("ground.min_normal_cos");
  m.ground.training_error = r.f32("ground.training_error");
  // Version 1: the paper's rule. −∞ (no band) is a valid value here, so not r.f32 (finite
  // only); validateContents() refuses NaN, +∞ and a band above the height threshold.
  if (version >= 2) m.ground.low_height_m = std::bit_cast<float>(r.u32("ground.low_height_m"));
  if (version >= 3) {
    m.segmentation.k = r.f32("segmentation.k");
    m.segmentation.min_size_px = r.u32("segmentation.min_size_px");
    m.segmentation.training_accuracy = std::bit_cast<float>(r.u32("segmentation.training_accuracy"));
  }
  m.provenance.created_utc = r.str("provenance.created_utc");
  m.provenance.command = r.str("provenance.command");
  m.provenance.data_summary = r.str("provenance.data_summary");
  m.provenance.semmap_version = r.str("provenance.semmap_version");
  const std::size_t n = r.count("experts", 2, kMaxExperts);
  for (std::size_t i = 0; i < n; ++i) m.experts.push_back(readExpert(r));
  if (version >= 4)
    for (auto& e : m.experts) e.pooling_weight = r.f32("expert.pooling_weight");
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " unexpected bytes after the last expert");
  return m;
}

// ---- posteriors ------------------------------------------------------------------------------

/// Columns of `full` for the rows in `rows`, scaled for the expert.
SampleMatrix expertSamples(const Expert& e, const FeatureMatrix& full, const std::vector<Eigen::Index>& rows) {
  SampleMatrix s(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(e.columns.size()));
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t j = 0; j < e.columns.size(); ++j)
      s(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = full(rows[i], e.columns[j]);
  e.scaling.apply(s);
  return s;
}

/// Calibrated one-vs-all probabilities, rows × classifiers.
Eigen::MatrixXd classifierProbabilities(const Expert& e, const SampleMatrix& samples, const ClassifyOptions& options) {
  const bool fast = options.kernel == ClassifyOptions::Kernel::kFast && !e.fast.functions.empty();
  Eigen::MatrixXd f = fast ? e.fast.evaluateFast(samples).cast<double>() : e.exact.evaluateExact(samples);
  for (Eigen::Index k = 0; k < f.cols(); ++k) {
    const PlattSigmoid& platt = e.classifiers[static_cast<std::size_t>(k)].platt;
    for (Eigen::Index i = 0; i < f.rows(); ++i) f(i, k) = platt.probability(f(i, k));
  }
  return f;
}

/// The expert's own leaf posterior q (rows × leaves; leaves it does not cover are 0).
Eigen::MatrixXf expertLeafPosterior(const ExpertPlan& plan, const Eigen::MatrixXd& prob, std::size_t n_leaves) {
  const Eigen::Index rows = prob.rows();
  Eigen::MatrixXf q = Eigen::MatrixXf::Zero(rows, static_cast<Eigen::Index>(n_leaves));
  const std::size_t n_top = plan.top.size();
  std::vector<double> top_p(n_top), refined_sum(n_top);
  for (Eigen::Index i = 0; i < rows; ++i) {
    double total = 0.0;
    for (std::size_t t = 0; t < n_top; ++t) total += top_p[t] = prob(i, plan.top[t]);
    for (std::size_t t = 0; t < n_top; ++t) top_p[t] = total > 0 ? top_p[t] / total : 1.0 / static_cast<double>(n_top);
    std::fill(refined_sum.begin(), refined_sum.end(), 0.0);
    for (std::size_t l = 0; l < n_leaves; ++l)
      if (plan.leaf_refiner[l] >= 0 && plan.leaf_top[l] >= 0)
        refined_sum[static_cast<std::size_t>(plan.leaf_top[l])] += prob(i, plan.leaf_refiner[l]);
    for (std::size_t l = 0; l < n_leaves; ++l) {
      const int t = plan.leaf_top[l];
      if (t < 0) continue;
      const auto ts = static_cast<std::size_t>(t);
      const double leaves = plan.top_leaf_count[ts];
      double share = 1.0 / leaves;  // leaves without a refinement share uniformly
      if (plan.leaf_refiner[l] >= 0) {
        const double rho = refined_sum[ts] > 0 ? prob(i, plan.leaf_refiner[l]) / refined_sum[ts]
                                               : 1.0 / plan.top_refined_count[ts];
        share = plan.top_refined_count[ts] / leaves * rho;
      }
      q(i, static_cast<Eigen::Index>(l)) = static_cast<float>(top_p[ts] * share);
    }
  }
  return q;
}

/// Within each group of leaves (a coarse target such as `wall`), scales the row so that the
/// group's most probable leaf carries the whole group mass: the arg-max over leaves is then the
/// most probable target first and its most probable leaf second, instead of penalising a coarse
/// target for having several leaves to share its mass among. Leaves with group -1 are left alone.
void decisionNormalise(Eigen::MatrixXf& p, const std::vector<int>& group) {
  std::vector<int> ids;
  for (int g : group)
    if (g >= 0 && std::find(ids.begin(), ids.end(), g) == ids.end()) ids.push_back(g);
  for (int g : ids) {
    std::vector<Eigen::Index> members;
    for (std::size_t l = 0; l < group.size(); ++l)
      if (group[l] == g) members.push_back(static_cast<Eigen::Index>(l));
    if (members.size() < 2) continue;
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      float sum = 0, best = 0;
      for (auto l : members) {
        sum += p(i, l);
        best = std::max(best, p(i, l));
      }
      if (best <= 0) continue;
      for (auto l : members) p(i, l) *= sum / best;
    }
  }
}

/// Per row and top-level target t of an expert with pooling weight w ≠ 1: (q(t) / π_t)^(w−1),
/// with q(t) the summed leaf posterior of t and π_t = 1/|top| its training prior. Multiplying a
/// leaf's likelihood q(ℓ)/prior(ℓ) = (q(t)/π_t) · (share of ℓ within t) by it raises the target's
/// factor to w and leaves the refinement's share alone: the pool tempers what the expert says
/// about foliage against vehicle, not how it tells brick from stone. Empty when w = 1.
Eigen::MatrixXf targetTempering(const ExpertPlan& plan, const Eigen::MatrixXf& q, float weight) {
  if (weight == 1.0f || plan.top.empty()) return {};
  Eigen::MatrixXf t = Eigen::MatrixXf::Zero(q.rows(), static_cast<Eigen::Index>(plan.top.size()));
  for (std::size_t l = 0; l < plan.leaf_top.size(); ++l)
    if (plan.leaf_top[l] >= 0) t.col(plan.leaf_top[l]) += q.col(static_cast<Eigen::Index>(l));
  const float prior = 1.0f / static_cast<float>(plan.top.size());
  // A target with no mass gives its leaves likelihood 0 whatever the factor: keep it finite.
  return (t.array() / prior).max(1e-30f).pow(weight - 1.0f).matrix();
}

void normaliseRows(Eigen::MatrixXf& p, const std::vector<std::uint8_t>& allowed) {
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const float s = p.row(i).sum();
    if (s > 0 && std::isfinite(s)) {
      p.row(i) /= s;
    } else {
      float n = 0;
      for (auto a : allowed) n += a;
      for (Eigen::Index l = 0; l < p.cols(); ++l) p(i, l) = allowed[static_cast<std::size_t>(l)] ? 1.0f / n : 0.0f;
    }
  }
}

}  // namespace

// ---- Model -----------------------------------------------------------------------------------

struct Model::Impl {
  ModelContents c;
  std::vector<ExpertPlan> plans;  // one per expert

  void derive() {
    plans.clear();
    for (const auto& e : c.experts) plans.push_back(planExpert(c.classes, e));
  }
  const Expert* find(ExpertKind kind, Branch branch, std::size_t* index) const {
    for (std::size_t i = 0; i < c.experts.size(); ++i)
      if (c.experts[i].kind == kind && c.experts[i].branch == branch) {
        *index = i;
        return &c.experts[i];
      }
    return nullptr;
  }
  std::vector<std::uint8_t> branchMask(Branch b) const {
    std::vector<std::uint8_t> m(c.classes.numLeaves());
    for (std::size_t l = 0; l < m.size(); ++l) m[l] = inBranch(c.classes, ClassId(static_cast<std::uint8_t>(l)), b);
    return m;
  }
  Eigen::MatrixXf branchPosterior(const FeatureMatrix& full, const std::vector<Eigen::Index>& rows, Branch b,
                                  const std::vector<ExpertKind>& kinds, const ClassifyOptions& options) const;
  std::vector<int> decisionGroups(const std::vector<std::size_t>& used) const;
};

Eigen::MatrixXf Model::Impl::branchPosterior(const FeatureMatrix& full, const std::vector<Eigen::Index>& rows, Branch b,
                                             const std::vector<ExpertKind>& kinds, const ClassifyOptions& options) const {
  const std::size_t n_leaves = c.classes.numLeaves();
  const auto mask = branchMask(b);
  std::vector<std::size_t> used;
  for (ExpertKind k : kinds) {
    std::size_t idx;
    if (find(k, b, &idx)) used.push_back(idx);
  }
  Eigen::MatrixXf p = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(n_leaves));
  if (rows.empty()) return p;
  if (used.size() == 1) {
    // One expert: its own posterior (leaves it never saw get nothing).
    const Expert& e = c.experts[used[0]];
    p = expertLeafPosterior(plans[used[0]], classifierProbabilities(e, expertSamples(e, full, rows), options), n_leaves);
  } else if (used.size() > 1) {
    // Product of likelihoods q_E / prior_E (1 = no evidence for leaves an expert does not
    // cover), the expert's top-level decision raised to its pooling weight (targetTempering),
    // times the mean of the experts' priors.
    Eigen::VectorXf prior_sum = Eigen::VectorXf::Zero(static_cast<Eigen::Index>(n_leaves));
    Eigen::VectorXf prior_n = Eigen::VectorXf::Zero(static_cast<Eigen::Index>(n_leaves));
    p.setOnes();
    for (std::size_t idx : used) {
      const Expert& e = c.experts[idx];
      const ExpertPlan& plan = plans[idx];
      const Eigen::MatrixXf q =
          expertLeafPosterior(plan, classifierProbabilities(e, expertSamples(e, full, rows), options), n_leaves);
      const Eigen::MatrixXf tempering = targetTempering(plan, q, e.pooling_weight);
      for (std::size_t l = 0; l < n_leaves; ++l) {
        if (plan.prior[l] <= 0) continue;
        const auto li = static_cast<Eigen::Index>(l);
        p.col(li).array() *= q.col(li).array() / plan.prior[l];
        if (tempering.size() > 0) p.col(li).array() *= tempering.col(plan.leaf_top[l]).array();
        prior_sum[static_cast<Eigen::Index>(l)] += plan.prior[l];
        prior_n[static_cast<Eigen::Index>(l)] += 1;
      }
    }
    for (std::size_t l = 0; l < n_leaves; ++l) {
      const auto li = static_cast<Eigen::Index>(l);
      p.col(li) *= prior_n[li] > 0 ? prior_sum[li] / prior_n[li] : 0.0f;
    }
  }
  for (std::size_t l = 0; l < n_leaves; ++l)
    if (!mask[l]) p.col(static_cast<Eigen::Index>(l)).setZero();
  decisionNormalise(p, decisionGroups(used));
  normaliseRows(p, mask);  // no expert, or all zero: uniform over the branch
  return p;
}

std::vector<int> Model::Impl::decisionGroups(const std::vector<std::size_t>& used) const {
  // Group of a leaf: the finest top-level target covering it among the experts used.
  const std::size_t n_leaves = c.classes.numLeaves();
  std::vector<int> group(n_leaves, -1), group_size(n_leaves, std::numeric_limits<int>::max());
  for (std::size_t idx : used) {
    const ExpertPlan& plan = plans[idx];
    for (std::size_t l = 0; l < n_leaves; ++l) {
      const int t = plan.leaf_top[l];
      if (t < 0) continue;
      const int size = plan.top_leaf_count[static_cast<std::size_t>(t)];
      if (size < group_size[l]) {
        group_size[l] = size;
        group[l] = c.experts[idx].classifiers[static_cast<std::size_t>(plan.top[static_cast<std::size_t>(t)])].target.value;
      }
    }
  }
  return group;
}

Model::Model() : impl_(std::make_unique<Impl>()) { impl_->derive(); }
Model::~Model() = default;
Model::Model(Model&&) noexcept = default;
Model& Model::operator=(Model&&) noexcept = default;
Model::Model(const Model& other) : impl_(std::make_unique<Impl>(*other.impl_)) {}
Model& Model::operator=(const Model& other) {
  if (this != &other) impl_ = std::make_unique<Impl>(*other.impl_);
  return *this;
}

Model Model::fromContents(ModelContents contents) {
  std::string why;
  if (!validateContents(contents, &why)) throw Error(ErrorKind::kInvalidArgument, "model", why);
  Model m;
  m.impl_->c = std::move(contents);
  m.impl_->derive();
  return m;
}

const ModelContents& Model::contents() const { return impl_->c; }
const ClassSet& Model::classes() const { return impl_->c.classes; }
const FeatureSpec& Model::features() const { return impl_->c.features; }
const GroundSplit& Model::ground() const { return impl_->c.ground; }
const VoteSegmentation& Model::segmentation() const { return impl_->c.segmentation; }
const ModelProvenance& Model::provenance() const { return impl_->c.provenance; }

std::size_t Model::numSupportVectors() const {
  std::size_t n = 0;
  for (const auto& e : impl_->c.experts) n += static_cast<std::size_t>(e.exact.basis.rows());
  return n;
}

std::size_t Model::numFastCentres() const {
  std::size_t n = 0;
  for (const auto& e : impl_->c.experts) n += static_cast<std::size_t>(e.fast.basis.rows());
  return n;
}

Eigen::MatrixXf Model::posteriors(const FeatureMatrix& full, bool has_appearance, const std::vector<std::uint8_t>& is_ground,
                                  const ClassifyOptions& options) const {
  return posteriors(full, has_appearance ? Evidence::kGeometryAndAppearance : Evidence::kGeometryOnly, is_ground, options);
}

Eigen::MatrixXf Model::posteriors(const FeatureMatrix& full, Evidence evidence, const std::vector<std::uint8_t>& is_ground,
                                  const ClassifyOptions& options) const {
  if (full.cols() != feature_col::kFullDims)
    throw Error(ErrorKind::kInvalidArgument, "full", "expected " + std::to_string(feature_col::kFullDims) + " feature columns, got " +
                                                         std::to_string(full.cols()));
  const Eigen::Index n = full.rows();
  const std::size_t n_leaves = impl_->c.classes.numLeaves();
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(n, static_cast<Eigen::Index>(n_leaves));
  std::vector<Eigen::Index> all(static_cast<std::size_t>(n));
  std::iota(all.begin(), all.end(), Eigen::Index{0});

  if (evidence == Evidence::kAppearanceOnly) {
    // p(leaf) = p(branch | appearance) · p(leaf | branch, appearance).
    Eigen::VectorXd p_ground = Eigen::VectorXd::Constant(n, 0.5);
    std::size_t idx;
    if (const Expert* s = impl_->find(ExpertKind::kSplitter, Branch::kAll, &idx))
      p_ground = classifierProbabilities(*s, expertSamples(*s, full, all), options).col(0);
    const Eigen::MatrixXf g = impl_->branchPosterior(full, all, Branch::kGround, {ExpertKind::kAppearance}, options);
    const Eigen::MatrixXf o = impl_->branchPosterior(full, all, Branch::kNonGround, {ExpertKind::kAppearance}, options);
    for (Eigen::Index i = 0; i < n; ++i)
      out.row(i) = static_cast<float>(p_ground[i]) * g.row(i) + static_cast<float>(1.0 - p_ground[i]) * o.row(i);
    return out;
  }

  if (static_cast<Eigen::Index>(is_ground.size()) != n)
    throw Error(ErrorKind::kInvalidArgument, "is_ground", "expected one ground decision per feature row");
  std::vector<Eigen::Index> rows[2];
  for (Eigen::Index i = 0; i < n; ++i) rows[is_ground[static_cast<std::size_t>(i)] ? 0 : 1].push_back(i);
  for (int b = 0; b < 2; ++b) {
    const Branch branch = b == 0 ? Branch::kGround : Branch::kNonGround;
    std::vector<ExpertKind> kinds{ExpertKind::kGeometry};
    if (evidence == Evidence::kGeometryAndAppearance) {
      std::size_t idx;
      kinds = impl_->find(ExpertKind::kFull, branch, &idx) ? std::vector<ExpertKind>{ExpertKind::kFull}
                                                            : std::vector<ExpertKind>{ExpertKind::kGeometry, ExpertKind::kAppearance};
    }
    const Eigen::MatrixXf p = impl_->branchPosterior(full, rows[b], branch, kinds, options);
    for (std::size_t i = 0; i < rows[b].size(); ++i) out.row(rows[b][i]) = p.row(static_cast<Eigen::Index>(i));
  }
  return out;
}

void Model::write(std::ostream& out) const {
  const std::string payload = encodePayload(impl_->c);
  ByteWriter header;
  for (char ch : model_file::kMagic) header.u8(static_cast<std::uint8_t>(ch));
  header.u32(kFormatVersion);
  header.u64(payload.size());
  header.u32(crc32(payload));
  out.write(header.bytes().data(), static_cast<std::streamsize>(header.bytes().size()));
  out.write(payload.data(), static_cast<std::streamsize>(payload.size()));
  if (!out) throw Error(ErrorKind::kIo, "model", "writing the model stream failed");
}

Model Model::read(std::istream& in, const std::string& source_name) {
  std::string header(model_file::kHeaderSize, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header.size()));
  if (in.gcount() != static_cast<std::streamsize>(header.size()))
    throw Error(ErrorKind::kCorrupt, source_name, "truncated header (" + std::to_string(in.gcount()) + " of " +
                                                      std::to_string(header.size()) + " bytes)");
  if (std::memcmp(header.data(), model_file::kMagic, sizeof(model_file::kMagic)) != 0)
    throw Error(ErrorKind::kCorrupt, source_name, "not a semmap model file (bad magic)");
  ByteReader h(std::string_view(header).substr(sizeof(model_file::kMagic)), source_name);
  const std::uint32_t version = h.u32("version");
  const std::uint64_t size = h.u64("payload_size");
  const std::uint32_t crc = h.u32("checksum");
  if (version < 1 || version > kFormatVersion)
    throw Error(ErrorKind::kUnsupported, source_name, "model format version " + std::to_string(version) +
                                                          " (this build reads versions 1.." + std::to_string(kFormatVersion) + ")");
  if (size > model_file::kMaxPayloadBytes)
    throw Error(ErrorKind::kCorrupt, source_name, "payload size " + std::to_string(size) + " exceeds the limit of " +
                                                      std::to_string(model_file::kMaxPayloadBytes) + " bytes");
  // Read in bounded chunks: a size field larger than the file fails on the short read instead
  // of allocating it up front.
  std::string payload;
  constexpr std::size_t kChunk = 1u << 20;
  while (payload.size() < size) {
    const std::size_t want = std::min<std::uint64_t>(kChunk, size - payload.size());
    const std::size_t at = payload.size();
    payload.resize(at + want);
    in.read(payload.data() + at, static_cast<std::streamsize>(want));
    if (in.gcount() != static_cast<std::streamsize>(want))
      throw Error(ErrorKind::kCorrupt, source_name, "truncated payload (" + std::to_string(at + static_cast<std::size_t>(in.gcount())) +
                                                        " of " + std::to_string(size) + " bytes)");
  }
  if (crc32(payload) != crc) throw Error(ErrorKind::kCorrupt, source_name, "checksum mismatch");

  ModelContents contents = decodePayload(payload, source_name, version);
  std::string why;
  if (!validateContents(contents, &why)) throw Error(ErrorKind::kCorrupt, source_name, why);
  Model m;
  m.impl_->c = std::move(contents);
  m.impl_->derive();
  return m;
}

}  // namespace semmap
