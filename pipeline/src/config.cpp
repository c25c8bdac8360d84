// PipelineConfig <-> YAML. One function, visit_config(), lists every key once with its range and
// its one-line help; the YAML reader, the `--set` setter, the writer and the key list are visitors
// of it, so a key cannot be readable but not writable, or written under another name.

#include "multimesh/pipeline/config.h"

#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <type_traits>
#include <utility>

#include "multimesh/data/error.h"

namespace mm::pipeline {
namespace fs = std::filesystem;

PipelineConfig::PipelineConfig() {
  // 1 cm voxels: the synthetic default's 320x240 frames at 1-3 m sample the surface every 0.4-1.2
  // cm, and the done-when accuracy figures are a few millimetres, which 2 cm voxels would blur.
  fusion.tsdf.voxel_size = 0.01;
  fusion.tsdf.truncation = 0.04;
  fusion.tsdf.max_depth = 4.0;
  fusion.min_weight = 0.0;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Allowed interval of a number; NaN is never allowed.
struct Range {
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;
  bool hi_open = false;

  bool contains(double v) const {
    if (std::isnan(v)) return false;
    const bool above = lo_open ? v > lo : v >= lo;
    const bool below = hi_open ? v < hi : v <= hi;
    return above && below;
  }
  std::string describe() const {
    std::ostringstream s;
    if (lo != -kInf && hi != kInf) {
      s << "in " << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
    } else if (lo != -kInf) {
      s << (lo_open ? "> " : ">= ") << lo;
    } else if (hi != kInf) {
      s << (hi_open ? "< " : "<= ") << hi;
    } else {
      s << "a finite number";
    }
    return s.str();
  }
};

Range positive() { return {0, kInf, true, false}; }
Range non_negative() { return {0, kInf, false, false}; }
Range at_least(double lo) { return {lo, kInf, false, false}; }
Range above(double lo) { return {lo, kInf, true, false}; }
Range open_unit() { return {0, 1, true, true}; }
Range between(double lo, double hi) { return {lo, hi, false, false}; }

template <typename E>
using Choices = std::vector<std::pair<const char*, E>>;

const Choices<tsdf::Weighting> kWeightings = {
    {"constant", tsdf::Weighting::kConstant},
    {"inverse_square_depth", tsdf::Weighting::kInverseSquareDepth}};
const Choices<tsdf::Distance> kDistances = {{"point_to_plane", tsdf::Distance::kPointToPlane},
                                            {"projective", tsdf::Distance::kProjective}};
const Choices<pgo::Robust> kRobust = {{"gnc", pgo::Robust::kGnc}, {"none", pgo::Robust::kNone}};
const Choices<pgo::Init> kInit = {{"chordal", pgo::Init::kChordal},
                                  {"vertices", pgo::Init::kVertices},
                                  {"odometry", pgo::Init::kOdometry}};

const Choices<OdometrySource> kOdometrySources = {{"auto", OdometrySource::kAuto},
                                                  {"dataset", OdometrySource::kDataset},
                                                  {"rgbd", OdometrySource::kRgbd},
                                                  {"refine", OdometrySource::kRefine}};
const Choices<ClosureSource> kClosureSources = {{"auto", ClosureSource::kAuto},
                                                {"dataset", ClosureSource::kDataset},
                                                {"detect", ClosureSource::kDetect},
                                                {"both", ClosureSource::kBoth}};

// The one list of keys. `help` is written as a comment beside each value of OUT/config.yaml.
template <typename V>
void visit_config(PipelineConfig& c, V& v) {
  v.section("frontend", [&] {
    auto& f = c.frontend;
    v.choice("odometry", f.odometry, kOdometrySources, "auto | dataset | rgbd | refine");
    v.choice("loop_closures", f.loop_closures, kClosureSources, "auto | dataset | detect | both");
    v.value("tracking_max_width", f.tracking.max_width, at_least(16),
            "pixels; wider frames are averaged down for tracking");
    v.value("tracking_photometric", f.tracking.photometric, Range{},
            "add the intensity term to the point-to-plane one");
    v.value("tracking_photometric_all_directions", f.tracking.photometric_in_all_directions,
            Range{},
            "false for colour not registered to depth: colour only where geometry is "
            "degenerate");
    v.value("tracking_colour_test", f.tracking.test_colour_registration, Range{},
            "measure whether colour agrees with depth and, if not, use it only where geometry "
            "is degenerate");
    v.value("tracking_model", f.tracking_model, Range{},
            "track against a TSDF of the segment's frames (frame to model), not the keyframe "
            "alone");
    v.value("tracking_model_voxel", f.model.voxel_size, positive(), "metres; the model's voxel");
    v.value("keyframe_interval", f.keyframes.interval_s, positive(),
            "seconds between loop-detection keyframes");
    v.value("keyframe_features", f.keyframes.max_features, at_least(16),
            "ORB features detected per keyframe");
    v.value("loop_candidates", f.detection.candidates_per_keyframe, at_least(1),
            "place-recognition candidates verified per keyframe");
    v.value("loop_min_inliers", f.detection.min_inliers, at_least(3),
            "feature matches that must agree on a closure's motion");
    v.value("loop_min_time_gap", f.detection.min_time_gap_s, non_negative(),
            "seconds within which one robot's keyframes are not paired");
  });
  v.section("fusion", [&] {
    auto& t = c.fusion.tsdf;
    v.value("voxel_size", t.voxel_size, positive(), "metres");
    v.value("truncation", t.truncation, positive(), "metres; distances clamped to +-truncation");
    v.value("max_weight", t.max_weight, positive(), "cap of the accumulated weight");
    v.value("min_depth", t.min_depth, non_negative(),
            "metres; nearer measurements are ignored (depth 0 is always missing)");
    v.value("max_depth", t.max_depth, positive(), "metres; farther measurements are ignored");
    v.choice("weighting", t.weighting, kWeightings, "constant | inverse_square_depth");
    v.choice("distance", t.distance, kDistances, "point_to_plane | projective");
    v.value("grazing_weight", t.grazing_weight, Range{},
            "weigh a measurement by the cosine between its ray and the surface normal");
    v.value("carve_free_space", t.carve_free_space, Range{},
            "also update voxels farther than the truncation in front of the surface");
    v.value("integrate_color", t.integrate_color, Range{}, "fuse colour too");
    v.value("bound_behind_band", t.bound_behind_band, Range{},
            "a pixel updates voxels behind its surface only as deep as its surface visibly extends "
            "sideways");
    v.value("min_behind_band_voxels", t.min_behind_band_voxels, non_negative(),
            "voxels; the least depth behind the surface with bound_behind_band");
    v.value("block_search_stride", t.block_search_stride, between(1, 16),
            "side in pixels of the block-search tiles");
    v.value("pixel_step", t.pixel_step, between(0, 8),
            "fuse every k-th pixel of each row and column; 0: the largest k at which a voxel at "
            "max_depth spans two kept pixels");
    v.value("every", c.fusion.every, at_least(1), "fuse one depth frame in `every`");
    v.value("max_frames", c.fusion.max_frames, non_negative(), "per robot; 0 = all");
    v.value("min_weight", c.fusion.min_weight, non_negative(),
            "marching cubes skips voxels of lower weight");
    v.value("submap_length", c.fusion.submap_length, non_negative(),
            "metres of odometry path per sub-map of the odometry-frame maps; 0 = one map");
  });
  v.section("keyframes", [&] {
    v.value("stride", c.keyframes.stride, non_negative(),
            "if > 0, every stride-th frame (thresholds ignored)");
    v.value("min_translation", c.keyframes.min_translation, positive(),
            "metres moved since the last keyframe");
    v.value("min_rotation", c.keyframes.min_rotation, positive(),
            "radians turned since the last keyframe");
  });
  v.section("pose_graph", [&] {
    auto& n = c.pose_graph;
    v.value("odometry_translation_sigma", n.odometry_translation_sigma, positive(), "metres");
    v.value("odometry_translation_sigma_per_sqrt_m", n.odometry_translation_sigma_per_sqrt_m,
            non_negative(), "metres per sqrt(metre of path)");
    v.value("odometry_rotation_sigma", n.odometry_rotation_sigma, positive(), "radians");
    v.value("odometry_rotation_sigma_per_sqrt_m", n.odometry_rotation_sigma_per_sqrt_m,
            non_negative(), "radians per sqrt(metre of path)");
    v.value("loop_translation_sigma", n.loop_translation_sigma, positive(), "metres");
    v.value("loop_rotation_sigma", n.loop_rotation_sigma, positive(), "radians");
  });
  v.section("closure_refinement", [&] {
    auto& r = c.closure_refinement;
    v.value("enabled", r.enabled, Range{},
            "re-measure the kept loop closures by ICP between their depth frames");
    v.value("min_overlap", r.min_overlap, open_unit(), "share of the source frame paired");
    v.value("min_conditioning", r.min_conditioning, non_negative(),
            "least ICP conditioning (all six directions held)");
    v.value("max_translation_change", r.max_translation_change, positive(),
            "metres; a larger change keeps the closure as measured");
    v.value("max_rotation_change_deg", r.max_rotation_change_deg, positive(), "degrees");
    v.value("mean_change_confidence", r.mean_change_confidence, open_unit(),
            "use the refinements only if their mean change is within this quantile of the "
            "closures' noise");
    v.value("sample_size", r.sample_size, at_least(1),
            "closures registered first; the rest are skipped if these clearly disagree");
    v.value("icp_max_width", r.icp.max_width, at_least(16),
            "pixels; wider frames are halved first");
    v.value("icp_max_iterations", r.icp.max_iterations, at_least(1), "");
    v.value("icp_final_gate", r.icp.final_gate, positive(), "metres; pairing distance at the end");
  });
  v.section("submap_registration", [&] {
    auto& r = c.submap_registration;
    v.value("enabled", r.enabled, Range{},
            "register overlapping sub-maps' keyframes and solve the graph again");
    v.value("rounds", r.rounds, at_least(1), "register-and-solve rounds");
    v.value("cell", r.cell, non_negative(), "metres; surface thinning, 0 = twice the voxel size");
    v.value("min_view_overlap", r.min_view_overlap, open_unit(),
            "share of each keyframe's view the other sees");
    v.value("pairs_per_keyframe", r.pairs_per_keyframe, at_least(1),
            "registrations per keyframe at most");
    v.value("min_overlap", r.min_overlap, open_unit(), "share of the source frame paired");
    v.value("min_conditioning", r.min_conditioning, non_negative(),
            "least ICP conditioning (all six directions held)");
    v.value("max_translation_change", r.max_translation_change, positive(),
            "metres from the solved poses; a larger change is not used");
    v.value("max_rotation_change_deg", r.max_rotation_change_deg, positive(), "degrees");
    v.value("max_free_space_violation", r.max_free_space_violation, open_unit(),
            "share of the source seen through by the target; more is a false overlap");
    v.value("icp_initial_gate", r.icp.initial_gate, positive(), "metres; pairing distance first");
    v.value("icp_final_gate", r.icp.final_gate, positive(), "metres; pairing distance at the end");
    v.value("icp_max_iterations", r.icp.max_iterations, at_least(1), "");
  });
  v.section("robust_init", [&] {
    auto& r = c.robust_init;
    v.value("max_rotation_deg", r.max_rotation_deg, positive(),
            "TLS bound on a pair's candidate rotations (eq. 4-6)");
    v.value("max_translation_fraction", r.max_translation_fraction, positive(),
            "TLS bound on candidate translations, fraction of the largest trajectory's diameter");
    v.value("min_inliers", r.min_inliers, at_least(1), "closures a pair needs to be used");
  });
  v.section("pgo", [&] {
    auto& p = c.pgo;
    v.choice("robust", p.robust, kRobust, "gnc | none");
    v.choice("init", p.init, kInit, "chordal | vertices | odometry");
    v.value("inlier_probability", p.inlier_probability, open_unit(),
            "TLS threshold c^2 = chi2inv(p, 6)");
    v.value("gnc_mu_factor", p.gnc.mu_factor, above(1), "mu *= factor per GNC step");
    v.value("gnc_max_iterations", p.gnc.max_iterations, at_least(1), "GNC steps at most");
    v.value("gnc_relative_cost_tolerance", p.gnc.relative_cost_tolerance, positive(), "");
    v.value("gnc_weight_tolerance", p.gnc.weight_tolerance, positive(), "");
    v.value("max_iterations", p.max_iterations, at_least(1), "Levenberg-Marquardt, final solve");
    v.value("max_iterations_per_gnc_step", p.max_iterations_per_gnc_step, at_least(1), "");
  });
  v.section("deformation", [&] {
    auto& d = c.deformation;
    v.value("node_grid", d.node_grid, positive(), "metres; vertex-clustering grid of nodes");
    v.value("k", d.k, between(1, 32), "nodes per vertex (eq. 12-13)");
    v.value("node_rotations", d.node_rotations, Range{}, "give nodes a rotation too");
    v.value("anchor_weight", d.anchor_weight, positive(), "eq. 11 keyframe anchor");
    v.value("rigidity_weight", d.rigidity_weight, positive(), "eq. 11 node-node term");
    v.value("observation_weight", d.observation_weight, positive(), "eq. 11 keyframe-node term");
    v.value("min_depth", d.min_depth, positive(), "metres; keyframe visibility");
    v.value("max_depth", d.max_depth, positive(), "metres; keyframe visibility");
    v.value("visibility_downsample", d.visibility_downsample, at_least(1), "pixels per cell");
    v.value("max_iterations", d.max_iterations, at_least(1), "Levenberg-Marquardt");
  });
  v.section("merge", [&] {
    v.value("voxel_size", c.merge.voxel_size, non_negative(),
            "metres; the merged map's voxels, 0 = fusion.voxel_size");
    v.value("view_every", c.merge.view_every, at_least(1),
            "one virtual view of each corrected sub-map per this many frames");
    v.value("before_voxel_size", c.merge.before_voxel_size, non_negative(),
            "metres; the maps before correction, 0 = twice the merged map's");
  });
  v.section("render", [&] {
    auto& r = c.render;
    v.value("enabled", r.enabled, Range{}, "consistency images and overviews");
    v.value("stats_every", r.stats_every, at_least(1), "frames between residual samples");
    v.value("images_per_robot", r.images_per_robot, non_negative(),
            "consistency images (before above after) per robot");
    v.value("overview_width", r.overview_width, at_least(16), "pixels");
    v.value("overview_height", r.overview_height, at_least(16), "pixels");
    v.value("overview_views", r.overview_views, non_negative(), "orbit views (plus top-down)");
  });
  v.section("output", [&] {
    v.value("ply", c.output.ply, Range{}, "write meshes as PLY");
    v.value("obj", c.output.obj, Range{}, "also write merged.obj");
    v.value("robot_meshes", c.output.robot_meshes, Range{},
            "also write robots/<id>/mesh_odometry and mesh_corrected");
    v.value("keep_stages", c.output.keep_stages, Range{},
            "keep OUT/stages/ (what --resume reuses) after a run that succeeded");
  });
  v.section("evaluation", [&] {
    auto& e = c.evaluation;
    v.value("groundtruth_fusion", e.groundtruth_fusion, Range{},
            "fuse with true poses as the reference (needs ground truth)");
    v.value("completeness_threshold", e.completeness_threshold, positive(), "metres");
    v.value("sample_spacing", e.sample_spacing, positive(), "metres between surface samples");
    v.value("samples", e.samples, at_least(1), "at most this many surface samples per map");
  });
  v.value("reintegrate", c.reintegrate, Range{}, "re-fuse with optimised poses (reference)");
  v.value("threads", c.threads, non_negative(), "0 = every core");
}

// ---------------------------------------------------------------------------------------------
// Parsing one YAML scalar into a typed value, with the error naming where it came from.

std::string describe_kind(double) { return "a number"; }
std::string describe_kind(int) { return "an integer"; }
std::string describe_kind(std::size_t) { return "a non-negative integer"; }
std::string describe_kind(bool) { return "true or false"; }

template <typename T>
T convert_scalar(const YAML::Node& node, const std::string& where) {
  if (!node.IsScalar()) throw InputError(where + ": expected " + describe_kind(T{}));
  try {
    if constexpr (std::is_same_v<T, std::size_t>) {
      const long long v = node.as<long long>();
      if (v < 0) throw YAML::BadConversion(node.Mark());
      return static_cast<std::size_t>(v);
    } else {
      return node.as<T>();
    }
  } catch (const YAML::Exception&) {
    throw InputError(where + ": expected " + describe_kind(T{}) + ", got '" + node.Scalar() + "'");
  }
}

template <typename T>
T parse_value(const YAML::Node& node, const Range& range, const std::string& where) {
  const T value = convert_scalar<T>(node, where);
  if constexpr (!std::is_same_v<T, bool>) {
    if (!range.contains(static_cast<double>(value))) {
      throw InputError(where + ": must be " + range.describe() + ", got '" + node.Scalar() + "'");
    }
  }
  return value;
}

template <typename E>
E parse_choice(const YAML::Node& node, const Choices<E>& choices, const std::string& where) {
  std::string names;
  for (const auto& [name, value] : choices) {
    if (node.IsScalar() && node.Scalar() == name) return value;
    names += names.empty() ? name : std::string(" | ") + name;
  }
  throw InputError(where + ": must be one of " + names + ", got '" +
                   (node.IsScalar() ? node.Scalar() : std::string("(not a scalar)")) + "'");
}

std::string join(const std::vector<std::string>& path, const std::string& key) {
  std::string out;
  for (const std::string& p : path) out += p + ".";
  return out + key;
}

// ---------------------------------------------------------------------------------------------
// Visitors.

class YamlReader {
 public:
  YamlReader(fs::path file, const YAML::Node& root, std::map<std::string, std::string>& origins)
      : file_(std::move(file)), origins_(origins) {
    nodes_.push_back(root);
    known_.emplace_back();
  }

  template <typename F>
  void section(const char* name, F&& body) {
    known_.back().insert(name);
    const YAML::Node child = nodes_.back()[name];
    if (!child || child.IsNull()) return;
    if (!child.IsMap()) throw InputError(where(name, child) + ": expected a mapping of keys");
    path_.push_back(name);
    nodes_.push_back(child);
    known_.emplace_back();
    body();
    warn_unknown();
    known_.pop_back();
    nodes_.pop_back();
    path_.pop_back();
  }

  template <typename T>
  void value(const char* key, T& target, const Range& range, const char*) {
    known_.back().insert(key);
    const YAML::Node child = nodes_.back()[key];
    if (!child) return;
    target = parse_value<T>(child, range, where(key, child));
    record(key, child);
  }

  template <typename E>
  void choice(const char* key, E& target, const Choices<E>& choices, const char*) {
    known_.back().insert(key);
    const YAML::Node child = nodes_.back()[key];
    if (!child) return;
    target = parse_choice(child, choices, where(key, child));
    record(key, child);
  }

  /// Unknown keys of the mapping on top of the stack: a warning each (a typo must not pass
  /// silently, but a config written by a newer version should still run).
  void warn_unknown() const {
    for (const auto& entry : nodes_.back()) {
      const std::string key = entry.first.Scalar();
      if (known_.back().count(key)) continue;
      spdlog::warn("{}:{}: unknown config key '{}' ignored", file_.string(),
                   entry.first.Mark().line + 1, join(path_, key));
    }
  }

 private:
  std::string place(const YAML::Node& node) const {
    return file_.string() + ":" + std::to_string(node.Mark().line + 1);
  }
  std::string where(const char* key, const YAML::Node& node) const {
    return place(node) + ": key " + join(path_, key);
  }
  void record(const char* key, const YAML::Node& node) { origins_[join(path_, key)] = place(node); }

  fs::path file_;
  std::map<std::string, std::string>& origins_;
  std::vector<YAML::Node> nodes_;
  std::vector<std::set<std::string>> known_;
  std::vector<std::string> path_;
};

/// Base of the visitors that only need each value's dotted key ("fusion.voxel_size").
class KeyPathVisitor {
 public:
  template <typename F>
  void section(const char* name, F&& body) {
    path_.push_back(name);
    body();
    path_.pop_back();
  }

 protected:
  std::string full_key(const char* key) const { return join(path_, key); }

 private:
  std::vector<std::string> path_;
};

/// Sets the value whose dotted key matches.
class SingleSetter : public KeyPathVisitor {
 public:
  SingleSetter(std::string key, const std::string& text, std::string source)
      : key_(std::move(key)), source_(std::move(source)) {
    try {
      node_ = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      throw InputError(source_ + ": key " + key_ + ": cannot parse '" + text + "'");
    }
    if (!node_ || node_.IsNull()) throw InputError(source_ + ": key " + key_ + ": empty value");
  }

  template <typename T>
  void value(const char* key, T& target, const Range& range, const char*) {
    if (full_key(key) != key_) return;
    target = parse_value<T>(node_, range, source_ + ": key " + key_);
    found_ = true;
  }
  template <typename E>
  void choice(const char* key, E& target, const Choices<E>& choices, const char*) {
    if (full_key(key) != key_) return;
    target = parse_choice(node_, choices, source_ + ": key " + key_);
    found_ = true;
  }
  bool found() const { return found_; }

 private:
  std::string key_;
  std::string source_;
  YAML::Node node_;
  bool found_ = false;
};

/// Shortest text that reads back as the same double.
std::string format_number(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  std::string s(buffer, result.ptr);
  // YAML would read "1e-05" as a string in some parsers without a dot; yaml-cpp reads both, but
  // a dot keeps the file unambiguous for other tools.
  if (s.find_first_of(".en") == std::string::npos) s += ".0";
  return s;
}

class YamlWriter {
 public:
  template <typename F>
  void section(const char* name, F&& body) {
    out_ << indent() << name << ":\n";
    ++depth_;
    body();
    --depth_;
  }
  void value(const char* key, double v, const Range&, const char* help) {
    line(key, format_number(v), help);
  }
  void value(const char* key, int v, const Range&, const char* help) {
    line(key, std::to_string(v), help);
  }
  void value(const char* key, std::size_t v, const Range&, const char* help) {
    line(key, std::to_string(v), help);
  }
  void value(const char* key, bool v, const Range&, const char* help) {
    line(key, v ? "true" : "false", help);
  }
  template <typename E>
  void choice(const char* key, E v, const Choices<E>& choices, const char* help) {
    for (const auto& [name, value] : choices) {
      if (value == v) line(key, name, help);
    }
  }
  std::string text() const { return out_.str(); }

 private:
  std::string indent() const { return std::string(2 * depth_, ' '); }
  void line(const char* key, const std::string& value, const char* help) {
    out_ << indent() << key << ": " << value;
    if (help[0] != '\0') out_ << "  # " << help;
    out_ << "\n";
  }
  std::ostringstream out_;
  int depth_ = 0;
};

class KeyLister : public KeyPathVisitor {
 public:
  template <typename T>
  void value(const char* key, T&, const Range&, const char*) {
    keys.push_back(full_key(key));
  }
  template <typename E>
  void choice(const char* key, E&, const Choices<E>&, const char*) {
    keys.push_back(full_key(key));
  }
  std::vector<std::string> keys;
};

/// "key: value" lines of the keys that start with a prefix, in the one list's order.
class PrefixedValues : public KeyPathVisitor {
 public:
  explicit PrefixedValues(std::string prefix) : prefix_(std::move(prefix)) {}
  void value(const char* key, double v, const Range&, const char*) { add(key, format_number(v)); }
  void value(const char* key, int v, const Range&, const char*) { add(key, std::to_string(v)); }
  void value(const char* key, std::size_t v, const Range&, const char*) {
    add(key, std::to_string(v));
  }
  void value(const char* key, bool v, const Range&, const char*) { add(key, v ? "true" : "false"); }
  template <typename E>
  void choice(const char* key, E v, const Choices<E>& choices, const char*) {
    for (const auto& [name, value] : choices) {
      if (value == v) add(key, name);
    }
  }
  std::string text;

 private:
  void add(const char* key, const std::string& value) {
    const std::string name = full_key(key);
    if (name.compare(0, prefix_.size(), prefix_) == 0) text += name + ": " + value + "\n";
  }
  std::string prefix_;
};

/// Where a key's value came from, for messages.
std::string origin(const std::map<std::string, std::string>& origins, const std::string& key) {
  const auto it = origins.find(key);
  return it == origins.end() ? "built-in default" : "from " + it->second;
}

/// Checks every value against its range, wherever it came from (a file, --set, a flag, a default
/// of the pipeline or of a stage library), naming where it was set.
class RangeChecker : public KeyPathVisitor {
 public:
  RangeChecker(const PipelineConfig& config, std::string source)
      : origins_(config.origins), source_(std::move(source)) {}
  template <typename T>
  void value(const char* key, const T& v, const Range& range, const char*) {
    if constexpr (!std::is_same_v<T, bool>) {
      if (range.contains(static_cast<double>(v))) return;
      const std::string name = full_key(key);
      std::ostringstream text;
      text << v;
      throw InputError(source_ + ": key " + name + " (" + origin(origins_, name) + ") must be " +
                       range.describe() + ", got " + text.str());
    }
  }
  template <typename E>
  void choice(const char*, const E&, const Choices<E>&, const char*) {}

 private:
  const std::map<std::string, std::string>& origins_;
  std::string source_;
};

}  // namespace

PipelineConfig load_config(const fs::path& file, const PipelineConfig& base) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw InputError(file, "config file not found");
  YAML::Node root;
  try {
    root = YAML::LoadFile(file.string());
  } catch (const YAML::ParserException& e) {
    throw InputError(file, e.mark.line + 1, "not valid YAML: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw InputError(file, std::string("cannot read the config: ") + e.what());
  }
  PipelineConfig config = base;
  if (!root || root.IsNull()) return config;  // an empty file changes nothing
  if (!root.IsMap()) throw InputError(file, "expected a mapping of config keys at the top level");
  YamlReader reader(file, root, config.origins);
  visit_config(config, reader);
  reader.warn_unknown();
  check_config(config, file.string());
  return config;
}

void set_config_value(PipelineConfig& config, const std::string& key, const std::string& value,
                      const std::string& source) {
  SingleSetter setter(key, value, source);
  visit_config(config, setter);
  if (!setter.found()) {
    throw InputError(source + ": unknown config key '" + key +
                     "' (multimesh run --list-config shows every key)");
  }
  config.origins[key] = source;
}

std::string config_to_yaml(const PipelineConfig& config) {
  YamlWriter writer;
  PipelineConfig copy = config;  // visit_config takes a mutable config; the writer only reads it
  visit_config(copy, writer);
  return "# multimesh run: the effective configuration (load it back with --config)\n" +
         writer.text();
}

std::string config_values_under(const PipelineConfig& config, const std::string& prefix) {
  PrefixedValues values(prefix);
  PipelineConfig copy = config;  // visit_config takes a mutable config; this only reads it
  visit_config(copy, values);
  return values.text;
}

std::vector<std::string> config_keys() {
  KeyLister lister;
  PipelineConfig config;
  visit_config(config, lister);
  return lister.keys;
}

void check_config(const PipelineConfig& config, const std::string& source) {
  PipelineConfig copy = config;  // visit_config takes a mutable config; the checker only reads it
  RangeChecker checker(config, source);
  visit_config(copy, checker);
  // Keys that constrain each other: each named with its value and where it came from.
  const auto value_of = [&](const std::string& key, double v) {
    return key + " (" + format_number(v) + ", " + origin(config.origins, key) + ")";
  };
  const auto& t = config.fusion.tsdf;
  if (!(t.min_depth < t.max_depth)) {
    throw InputError(source + ": " + value_of("fusion.min_depth", t.min_depth) + " must be below " +
                     value_of("fusion.max_depth", t.max_depth));
  }
  if (!(t.truncation > t.voxel_size)) {
    throw InputError(source + ": " + value_of("fusion.truncation", t.truncation) +
                     " must be larger than " + value_of("fusion.voxel_size", t.voxel_size) +
                     ": the zero crossing needs a voxel on each side");
  }
  const auto& d = config.deformation;
  if (!(d.min_depth < d.max_depth)) {
    throw InputError(source + ": " + value_of("deformation.min_depth", d.min_depth) +
                     " must be below " + value_of("deformation.max_depth", d.max_depth));
  }
  if (!config.output.ply && !config.output.obj) {
    throw InputError(source +
                     ": output.ply and output.obj are both false: no mesh would be written");
  }
  // The front end's libraries check their own options (the ones without a key too).
  config.frontend.tracking.check();
  config.frontend.model.check();
  config.frontend.keyframes.check();
  config.frontend.detection.check();
}

}  // namespace mm::pipeline
