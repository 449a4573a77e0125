#include "pipeline/plots.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

namespace semmap {
namespace {

const cv::Scalar kBlack(0, 0, 0), kWhite(255, 255, 255), kGrey(160, 160, 160);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

/// White → dark blue ramp for values in [0, 1].
cv::Scalar heat(double v) {
  v = std::clamp(std::isfinite(v) ? v : 0.0, 0.0, 1.0);
  return cv::Scalar(255.0 - 75.0 * v, 255.0 - 200.0 * v, 255.0 - 235.0 * v);
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.4, const cv::Scalar& colour = kBlack) {
  cv::putText(img, s, at, kFont, scale, colour, 1, cv::LINE_AA);
}

/// Text rotated by 90° (reading bottom-up), for column headers.
void verticalText(cv::Mat& img, const std::string& s, cv::Point bottom_left, double scale = 0.4) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, 1, &base);
  cv::Mat patch(sz.height + base + 2, sz.width + 2, CV_8UC3, kWhite);
  text(patch, s, cv::Point(1, sz.height + 1), scale);
  cv::Mat rotated;
  cv::rotate(patch, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect dst(bottom_left.x, bottom_left.y - rotated.rows, rotated.cols, rotated.rows);
  const cv::Rect clipped = dst & cv::Rect(0, 0, img.cols, img.rows);
  if (clipped.area() > 0) rotated(cv::Rect(clipped.x - dst.x, clipped.y - dst.y, clipped.width, clipped.height)).copyTo(img(clipped));
}

int longestText(const std::vector<std::string>& names, double scale) {
  int w = 0, base = 0;
  for (const auto& n : names) w = std::max(w, cv::getTextSize(n, kFont, scale, 1, &base).width);
  return w;
}

/// Tick labels 0.0, 0.2, … 1.0 along both axes of a unit square drawn through `px(x, y)`.
template <class ToPixel>
void unitSquareTicks(cv::Mat& img, const ToPixel& px) {
  for (int k = 0; k <= 10; k += 2) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "%.1f", k / 10.0);
    text(img, buf, px(k / 10.0, 0) + cv::Point(-10, 16), 0.35);
    text(img, buf, px(0, k / 10.0) + cv::Point(-30, 4), 0.35);
  }
}

}  // namespace

cv::Mat plotConfusionMatrix(const Eigen::MatrixXd& m, const std::vector<std::string>& rows, const std::vector<std::string>& cols,
                            const std::string& title) {
  const int cell = 44;
  const int left = longestText(rows, 0.4) + 16, top = longestText(cols, 0.4) + 40;
  const int w = left + cell * static_cast<int>(m.cols()) + 10, h = top + cell * static_cast<int>(m.rows()) + 30;
  cv::Mat img(h, w, CV_8UC3, kWhite);
  text(img, title, cv::Point(8, 18), 0.5);
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    text(img, r < static_cast<Eigen::Index>(rows.size()) ? rows[static_cast<std::size_t>(r)] : "?",
         cv::Point(6, top + static_cast<int>(r) * cell + cell / 2 + 4));
    for (Eigen::Index c = 0; c < m.cols(); ++c) {
      const cv::Rect box(left + static_cast<int>(c) * cell, top + static_cast<int>(r) * cell, cell, cell);
      const double v = m(r, c);
      cv::rectangle(img, box, heat(v), cv::FILLED);
      cv::rectangle(img, box, kGrey, 1);
      if (r == c) cv::rectangle(img, box, kBlack, 2);
      char buf[16];
      std::snprintf(buf, sizeof buf, "%.0f", 100.0 * (std::isfinite(v) ? v : 0.0));
      text(img, buf, cv::Point(box.x + 8, box.y + cell / 2 + 5), 0.42, v > 0.55 ? kWhite : kBlack);
    }
  }
  for (Eigen::Index c = 0; c < m.cols(); ++c)
    verticalText(img, c < static_cast<Eigen::Index>(cols.size()) ? cols[static_cast<std::size_t>(c)] : "?",
                 cv::Point(left + static_cast<int>(c) * cell + cell / 2 - 7, top - 4));
  text(img, "rows: predicted, columns: ground truth (%)", cv::Point(8, h - 10), 0.4);
  return img;
}

cv::Mat plotRocCurves(const std::vector<std::pair<std::string, RocCurve>>& curves, const ClassSet& classes,
                      const std::string& title) {
  const int size = 420, left = 50, top = 34, legend = 270;
  cv::Mat img(top + size + 50, left + size + legend, CV_8UC3, kWhite);
  text(img, title, cv::Point(8, 20), 0.5);
  auto px = [&](double fpr, double tpr) {
    return cv::Point(left + static_cast<int>(std::lround(fpr * size)), top + size - static_cast<int>(std::lround(tpr * size)));
  };
  cv::rectangle(img, px(0, 1), px(1, 0), kBlack, 1);
  cv::line(img, px(0, 0), px(1, 1), kGrey, 1, cv::LINE_AA);
  unitSquareTicks(img, px);
  text(img, "false positive rate", cv::Point(left + size / 2 - 60, top + size + 36), 0.4);
  verticalText(img, "true positive rate", cv::Point(2, top + size / 2 + 60), 0.4);
  int row = 0;
  for (const auto& [name, roc] : curves) {
    cv::Scalar colour = kGrey;
    if (auto id = classes.find(name)) {
      const Rgb c = classes.info(*id).color;
      colour = cv::Scalar(c.b, c.g, c.r);
    }
    for (std::size_t i = 1; i < roc.fpr.size(); ++i)
      cv::line(img, px(roc.fpr[i - 1], roc.tpr[i - 1]), px(roc.fpr[i], roc.tpr[i]), colour, 2, cv::LINE_AA);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s  AUC %.4f +- %.4f", name.c_str(), roc.auc_mean, roc.auc_stderr);
    const cv::Point at(left + size + 16, top + 14 + 20 * row++);
    cv::line(img, at + cv::Point(0, -4), at + cv::Point(18, -4), colour, 3);
    text(img, buf, at + cv::Point(24, 0), 0.38);
  }
  return img;
}

cv::Mat plotPlaceScores(const std::vector<PlaceScores>& rows, const ClassSet& classes, const std::string& title) {
  const int column = 64, panel = 200, left = 56, top = 52, gap = 46;
  const int n = std::max<int>(1, static_cast<int>(rows.size()));
  cv::Mat img(top + 2 * panel + gap + 90, left + n * column + 20, CV_8UC3, kWhite);
  text(img, title, cv::Point(8, 20), 0.5);
  for (int pane = 0; pane < 2; ++pane) {
    const int y0 = top + pane * (panel + gap);  // top of the panel: value 1
    auto y = [&](double v) { return y0 + panel - static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * panel)); };
    text(img, pane == 0 ? "precision" : "recall", cv::Point(left, y0 - 8), 0.42);
    for (int k = 0; k <= 10; k += 2) {
      const double v = k / 10.0;
      cv::line(img, cv::Point(left, y(v)), cv::Point(left + n * column, y(v)), k == 0 || k == 10 ? kBlack : cv::Scalar(225, 225, 225), 1);
      char buf[8];
      std::snprintf(buf, sizeof buf, "%.1f", v);
      text(img, buf, cv::Point(left - 30, y(v) + 4), 0.35);
    }
    for (std::size_t c = 0; c < rows.size(); ++c) {
      const PlaceScores& r = rows[c];
      cv::Scalar colour = kGrey;
      if (auto id = classes.find(r.name)) {
        const Rgb rgb = classes.info(*id).color;
        colour = cv::Scalar(rgb.b, rgb.g, rgb.r);
      }
      const int x0 = left + static_cast<int>(c) * column;
      const double pooled = pane == 0 ? r.pooled_precision : r.pooled_recall;
      if (std::isfinite(pooled)) {
        cv::rectangle(img, cv::Point(x0 + 12, y(pooled)), cv::Point(x0 + column - 12, y(0.0)), colour, cv::FILLED);
        cv::rectangle(img, cv::Point(x0 + 12, y(pooled)), cv::Point(x0 + column - 12, y(0.0)), kBlack, 1);
      }
      const std::vector<double>& places = pane == 0 ? r.precision : r.recall;
      for (std::size_t k = 0; k < places.size(); ++k) {
        if (!std::isfinite(places[k])) continue;
        // Spread the dots across the bar so that equal values of several places stay visible.
        const int dx = places.size() > 1 ? static_cast<int>(k * (column - 28) / (places.size() - 1)) : (column - 28) / 2;
        cv::circle(img, cv::Point(x0 + 14 + dx, y(places[k])), 3, kBlack, cv::FILLED, cv::LINE_AA);
      }
    }
  }
  const int labels_y = top + 2 * panel + gap + 8;
  for (std::size_t c = 0; c < rows.size(); ++c) {
    const std::string& name = rows[c].name;
    const int x0 = left + static_cast<int>(c) * column;
    text(img, name.substr(0, 10), cv::Point(x0 + 2, labels_y + 6), 0.35);
    if (name.size() > 10) text(img, name.substr(10, 10), cv::Point(x0 + 2, labels_y + 20), 0.35);
  }
  text(img, "bars: pooled over the places left out; dots: each place scored by the model trained without it",
       cv::Point(8, img.rows - 12), 0.38);
  return img;
}

cv::Mat plotReliability(const std::vector<ReliabilityBin>& bins, const std::string& title) {
  const int size = 400, left = 56, top = 40;
  cv::Mat img(top + size + 60, left + size + 30, CV_8UC3, kWhite);
  text(img, title, cv::Point(8, 22), 0.5);
  auto px = [&](double x, double y) {
    return cv::Point(left + static_cast<int>(std::lround(std::clamp(x, 0.0, 1.0) * size)),
                     top + size - static_cast<int>(std::lround(std::clamp(y, 0.0, 1.0) * size)));
  };
  for (const ReliabilityBin& b : bins) {
    if (b.count == 0 || !std::isfinite(b.right)) continue;
    cv::rectangle(img, px(b.lo, b.right), px(b.hi, 0.0), cv::Scalar(235, 190, 150), cv::FILLED);
    cv::rectangle(img, px(b.lo, b.right), px(b.hi, 0.0), cv::Scalar(150, 90, 40), 1);
  }
  cv::rectangle(img, px(0, 1), px(1, 0), kBlack, 1);
  cv::line(img, px(0, 0), px(1, 1), kGrey, 1, cv::LINE_AA);
  cv::Point last(-1, -1);
  for (const ReliabilityBin& b : bins) {
    if (!std::isfinite(b.right_at_or_above)) continue;
    const cv::Point at = px(b.lo, b.right_at_or_above);
    if (last.x >= 0) cv::line(img, last, at, cv::Scalar(40, 40, 200), 2, cv::LINE_AA);
    cv::circle(img, at, 3, cv::Scalar(40, 40, 200), cv::FILLED, cv::LINE_AA);
    last = at;
  }
  unitSquareTicks(img, px);
  text(img, "reported confidence", cv::Point(left + size / 2 - 70, top + size + 34), 0.4);
  verticalText(img, "share right", cv::Point(4, top + size / 2 + 40), 0.4);
  text(img, "bars: share right in the bin; red: share right at confidence >= the bin's edge", cv::Point(8, img.rows - 8), 0.35);
  return img;
}

cv::Mat plotBars(const std::vector<std::pair<std::string, double>>& bars, const std::vector<double>& targets, const ClassSet& classes,
                 const std::string& title, const std::string& axis) {
  const int column = 72, panel = 260, left = 56, top = 44;
  const int n = std::max<int>(1, static_cast<int>(bars.size()));
  cv::Mat img(top + panel + 60, left + n * column + 20, CV_8UC3, kWhite);
  text(img, title, cv::Point(8, 22), 0.5);
  auto y = [&](double v) { return top + panel - static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * panel)); };
  for (int k = 0; k <= 10; k += 2) {
    cv::line(img, cv::Point(left, y(k / 10.0)), cv::Point(left + n * column, y(k / 10.0)), k == 0 || k == 10 ? kBlack : cv::Scalar(225, 225, 225), 1);
    char buf[8];
    std::snprintf(buf, sizeof buf, "%.1f", k / 10.0);
    text(img, buf, cv::Point(left - 30, y(k / 10.0) + 4), 0.35);
  }
  verticalText(img, axis, cv::Point(2, top + panel / 2 + 50), 0.38);
  for (std::size_t i = 0; i < bars.size(); ++i) {
    const auto& [name, value] = bars[i];
    cv::Scalar colour = kGrey;
    if (auto id = classes.find(name)) {
      const Rgb rgb = classes.info(*id).color;
      colour = cv::Scalar(rgb.b, rgb.g, rgb.r);
    }
    const int x0 = left + static_cast<int>(i) * column;
    if (std::isfinite(value)) {
      cv::rectangle(img, cv::Point(x0 + 14, y(value)), cv::Point(x0 + column - 14, y(0.0)), colour, cv::FILLED);
      cv::rectangle(img, cv::Point(x0 + 14, y(value)), cv::Point(x0 + column - 14, y(0.0)), kBlack, 1);
      char buf[16];
      std::snprintf(buf, sizeof buf, "%.0f%%", 100.0 * value);
      text(img, buf, cv::Point(x0 + 18, y(value) - 5), 0.38);
    }
    if (i < targets.size() && std::isfinite(targets[i]))
      cv::line(img, cv::Point(x0 + 6, y(targets[i])), cv::Point(x0 + column - 6, y(targets[i])), cv::Scalar(0, 0, 220), 2);
    text(img, name.substr(0, 11), cv::Point(x0 + 4, top + panel + 18), 0.38);
  }
  text(img, "red: target", cv::Point(8, img.rows - 10), 0.38);
  return img;
}

cv::Mat plotGroundSplitError(const GroundSplitFit& fit) {
  const int cell = 4, left = 60, top = 30;
  const int n_h = static_cast<int>(fit.error.rows()), n_c = static_cast<int>(fit.error.cols());
  cv::Mat img(top + n_c * cell + 50, left + n_h * cell + 20, CV_8UC3, kWhite);
  text(img, "p(error) over thresholds: x = height [m], y = normal cos", cv::Point(8, 18), 0.42);
  const double max_err = fit.error.size() ? fit.error.maxCoeff() : 1.0;
  for (int k = 0; k < n_h; ++k)
    for (int j = 0; j < n_c; ++j)
      cv::rectangle(img, cv::Rect(left + k * cell, top + (n_c - 1 - j) * cell, cell, cell),
                    heat(max_err > 0 ? fit.error(k, j) / max_err : 0.0), cv::FILLED);
  if (n_h > 0 && n_c > 0) {
    int bk = 0, bj = 0;
    for (int k = 0; k < n_h; ++k)
      if (fit.height_grid[static_cast<std::size_t>(k)] == fit.split.max_height_m) bk = k;
    for (int j = 0; j < n_c; ++j)
      if (fit.cos_grid[static_cast<std::size_t>(j)] == fit.split.min_normal_cos) bj = j;
    cv::circle(img, cv::Point(left + bk * cell + cell / 2, top + (n_c - 1 - bj) * cell + cell / 2), 5, cv::Scalar(0, 0, 255), 2);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.2f", fit.height_grid.front());
    text(img, buf, cv::Point(left - 10, top + n_c * cell + 16), 0.35);
    std::snprintf(buf, sizeof buf, "%.2f", fit.height_grid.back());
    text(img, buf, cv::Point(left + n_h * cell - 20, top + n_c * cell + 16), 0.35);
    std::snprintf(buf, sizeof buf, "%.2f", fit.cos_grid.front());
    text(img, buf, cv::Point(8, top + n_c * cell), 0.35);
    std::snprintf(buf, sizeof buf, "%.2f", fit.cos_grid.back());
    text(img, buf, cv::Point(8, top + 8), 0.35);
    std::snprintf(buf, sizeof buf, "min %.2f %% at h < %.2f m, cos > %.2f", 100.0 * fit.split.training_error, fit.split.max_height_m,
                  fit.split.min_normal_cos);
    text(img, buf, cv::Point(left, top + n_c * cell + 36), 0.4);
  }
  return img;
}

}  // namespace semmap
