// Depth residual statistics and the side-by-side consistency picture (OpenCV only in here).

#include "multimesh/render/consistency.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace mm::render {

DepthResidual depth_residual(const DepthImage& recorded, const DepthImage& rendered) {
  if (recorded.width != rendered.width || recorded.height != rendered.height) {
    throw std::invalid_argument("depth_residual: images of different sizes");
  }
  DepthResidual r;
  r.residual = Image<float>(recorded.width, recorded.height, 0.0f);
  r.valid = Image<std::uint8_t>(recorded.width, recorded.height, 0);
  for (std::size_t i = 0; i < recorded.data.size(); ++i) {
    const float a = recorded.data[i], b = rendered.data[i];
    if (a > 0 && b > 0 && std::isfinite(a) && std::isfinite(b)) {
      r.residual.data[i] = a - b;
      r.valid.data[i] = 1;
    }
  }
  return r;
}

std::vector<float> abs_depth_residuals(const DepthImage& recorded, const DepthImage& rendered) {
  if (recorded.width != rendered.width || recorded.height != rendered.height) {
    throw std::invalid_argument("abs_depth_residuals: images of different sizes");
  }
  std::vector<float> out;
  out.reserve(recorded.data.size());  // pages only as far as written: no copies as it grows
  for (std::size_t i = 0; i < recorded.data.size(); ++i) {
    const float a = recorded.data[i], b = rendered.data[i];
    if (a > 0 && b > 0 && std::isfinite(a) && std::isfinite(b)) out.push_back(std::abs(a - b));
  }
  return out;
}

std::vector<float> abs_residuals(const DepthResidual& residual) {
  std::vector<float> out;
  for (std::size_t i = 0; i < residual.residual.data.size(); ++i) {
    if (residual.valid.data[i]) out.push_back(std::abs(residual.residual.data[i]));
  }
  return out;
}

DepthResidualStats residual_stats(std::vector<float> abs_residuals, double inlier_threshold_m) {
  DepthResidualStats s;
  s.inlier_threshold_m = inlier_threshold_m;
  s.both_valid = abs_residuals.size();
  if (abs_residuals.empty()) return s;
  const std::size_t mid = abs_residuals.size() / 2;
  std::nth_element(abs_residuals.begin(), abs_residuals.begin() + mid, abs_residuals.end());
  double median = abs_residuals[mid];
  if (abs_residuals.size() % 2 == 0) {
    median = 0.5 * (median + *std::max_element(abs_residuals.begin(), abs_residuals.begin() + mid));
  }
  s.median_abs_residual_m = median;
  const auto inliers = std::count_if(abs_residuals.begin(), abs_residuals.end(),
                                     [&](float r) { return r <= inlier_threshold_m; });
  s.inlier_ratio = double(inliers) / double(abs_residuals.size());
  return s;
}

ResidualHistogram::ResidualHistogram(double inlier_threshold_m)
    : inlier_threshold_m_(inlier_threshold_m),
      bins_(static_cast<std::size_t>(std::lround(kMaxM / kBinWidthM)) + 1, 0) {}

void ResidualHistogram::add(float abs_residual) {
  const double r = std::abs(double(abs_residual));
  const auto bin = static_cast<std::size_t>(std::min(r / kBinWidthM, double(bins_.size() - 1)));
  ++bins_[bin];
  ++count_;
  if (r <= inlier_threshold_m_) ++inliers_;
}

void ResidualHistogram::add(const ResidualHistogram& other) {
  assert(other.inlier_threshold_m_ == inlier_threshold_m_);
  for (std::size_t b = 0; b < bins_.size(); ++b) bins_[b] += other.bins_[b];
  count_ += other.count_;
  inliers_ += other.inliers_;
}

DepthResidualStats ResidualHistogram::stats() const {
  DepthResidualStats s;
  s.inlier_threshold_m = inlier_threshold_m_;
  s.both_valid = count_;
  if (count_ == 0) return s;
  // The bin of the residual of rank count_ / 2 (0-based), as residual_stats' middle element.
  const std::size_t rank = count_ / 2;
  std::size_t below = 0, bin = 0;
  while (below + bins_[bin] <= rank) below += bins_[bin++];
  s.median_abs_residual_m = bin + 1 == bins_.size() ? kMaxM : (double(bin) + 0.5) * kBinWidthM;
  s.inlier_ratio = double(inliers_) / double(count_);
  return s;
}

std::vector<std::uint64_t> ResidualHistogram::coarse_counts(std::size_t fine_per_bin,
                                                            std::size_t bins) const {
  assert(fine_per_bin > 0);
  std::vector<std::uint64_t> coarse(bins + 1, 0);
  for (std::size_t b = 0; b < bins_.size(); ++b)
    coarse[std::min(b / fine_per_bin, bins)] += bins_[b];
  return coarse;
}

std::array<std::uint8_t, 3> diverging_color(double value, double scale) {
  // Blue (recorded nearer than the map) through white to red (recorded farther).
  const double t = std::clamp(value / scale, -1.0, 1.0);
  const double a = std::abs(t);
  const auto mix = [a](double from, double to) {
    return std::uint8_t(std::lround(from + a * (to - from)));
  };
  if (t < 0) return {mix(255, 33), mix(255, 102), mix(255, 172)};
  return {mix(255, 178), mix(255, 24), mix(255, 43)};
}

namespace {

cv::Mat to_mat(const ColorImage& image) {
  cv::Mat m(image.height, image.width, CV_8UC3);
  std::copy(image.data.begin(), image.data.end(), m.data);
  return m;  // RGB order, kept RGB throughout: we only hand RGB back
}

void put_label(cv::Mat& canvas, const std::string& text, cv::Point at, double scale = 0.45) {
  cv::putText(canvas, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(235, 235, 235), 1,
              cv::LINE_AA);
}

std::string centimetres(double metres) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%+.0f cm", metres * 100.0);
  return buffer;
}

}  // namespace

ColorImage compose_consistency_image(const ConsistencyPanels& panels) {
  const int w = panels.residual.residual.width;
  const int h = panels.residual.residual.height;
  if (w <= 0 || h <= 0) throw std::invalid_argument("compose_consistency_image: empty residual");
  const int caption_h = 26;
  const int footer_h = 46;
  cv::Mat canvas(caption_h + h + footer_h, 3 * w, CV_8UC3, cv::Scalar(30, 30, 30));

  const auto place = [&](const cv::Mat& panel, int column) {
    cv::Mat resized;
    cv::resize(panel, resized, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    resized.copyTo(canvas(cv::Rect(column * w, caption_h, w, h)));
  };
  if (panels.recorded_color && !panels.recorded_color->empty()) {
    place(to_mat(*panels.recorded_color), 0);
  } else {
    cv::Mat grey(h, w, CV_8UC3, cv::Scalar(90, 90, 90));
    put_label(grey, "no colour recorded", cv::Point(10, h / 2));
    place(grey, 0);
  }
  place(to_mat(panels.rendered_color), 1);

  cv::Mat residual(h, w, CV_8UC3);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      auto* px = residual.ptr<std::uint8_t>(v, u);
      if (!panels.residual.valid.at(u, v)) {
        px[0] = px[1] = px[2] = 55;
        continue;
      }
      const auto c = diverging_color(panels.residual.residual.at(u, v), panels.residual_scale_m);
      std::copy(c.begin(), c.end(), px);
    }
  }
  place(residual, 2);

  put_label(canvas, panels.caption, cv::Point(6, 18), 0.5);
  const int label_y = caption_h + h + 16;
  put_label(canvas, "recorded colour", cv::Point(6, label_y));
  put_label(canvas, "map rendered from the pose", cv::Point(w + 6, label_y));
  put_label(canvas, "depth recorded - rendered (grey: no data)", cv::Point(2 * w + 6, label_y));

  // Scale bar under the residual panel: -scale .. +scale.
  const int bar_x0 = 2 * w + 50, bar_x1 = 3 * w - 50;
  const int bar_y = caption_h + h + 24;
  for (int x = bar_x0; x <= bar_x1; ++x) {
    const double value =
        panels.residual_scale_m * (2.0 * (x - bar_x0) / double(bar_x1 - bar_x0) - 1.0);
    const auto c = diverging_color(value, panels.residual_scale_m);
    cv::line(canvas, cv::Point(x, bar_y), cv::Point(x, bar_y + 8), cv::Scalar(c[0], c[1], c[2]));
  }
  put_label(canvas, centimetres(-panels.residual_scale_m), cv::Point(bar_x0 - 46, bar_y + 9), 0.4);
  put_label(canvas, centimetres(panels.residual_scale_m), cv::Point(bar_x1 + 4, bar_y + 9), 0.4);
  put_label(canvas, "0", cv::Point((bar_x0 + bar_x1) / 2 - 4, bar_y + 20), 0.4);

  ColorImage out(canvas.cols, canvas.rows);
  std::copy(canvas.data, canvas.data + out.data.size(), out.data.begin());
  return out;
}

}  // namespace mm::render
