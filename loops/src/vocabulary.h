#pragma once
// Private to loops/: a vocabulary tree of binary words (Nister and Stewenius, 2006), each level
// clustered by k-majority (k-means with Hamming distance and bitwise majority centres, as DBoW2
// trains ORB vocabularies), trained on the keyframes' own descriptors: Debian has no pre-trained
// vocabulary, and one trained on the data fits the data's textures.

#include <cstdint>
#include <map>
#include <vector>

#include "multimesh/loops/keyframes.h"

namespace mm::loops {

class Vocabulary {
 public:
  /// Clusters `sample` into up to branching^levels words. Deterministic for a given sample.
  Vocabulary(const std::vector<BinaryDescriptor>& sample, int branching, int levels);

  /// The word of a descriptor: the leaf reached by descending to the nearest centre at each level.
  std::uint32_t word(const BinaryDescriptor& d) const;
  std::size_t words() const { return words_; }

 private:
  struct Node {
    BinaryDescriptor centre{};
    std::uint32_t first_child = 0;
    std::uint32_t children = 0;  ///< 0 for a leaf
    std::uint32_t word = 0;      ///< a leaf's word
  };
  void build(const std::vector<BinaryDescriptor>& sample, std::uint32_t node,
             const std::vector<std::uint32_t>& members, int level);

  int branching_;
  int levels_;
  std::vector<Node> nodes_;
  std::uint32_t words_ = 0;
};

/// Bag-of-words vectors with tf-idf weights, L1-normalised, and DBoW2's L1 similarity
/// s(v, w) = 1 - |v - w|_1 / 2 in [0, 1].
struct WordVector {
  std::vector<std::pair<std::uint32_t, double>> entries;  ///< sorted by word
};

/// A keyframe's term frequencies: how many of its descriptors fall in each word. Its compact
/// descriptor for place recognition (what Kimera-Multi's robots exchange instead of images).
using WordCounts = std::map<std::uint32_t, double>;
WordCounts word_counts(const Vocabulary& vocabulary, const Keyframe& keyframe);

/// One vector per keyframe of `counts` (a vocabulary of `words` words); idf over these keyframes.
std::vector<WordVector> tf_idf_vectors(const std::vector<WordCounts>& counts, std::size_t words);

double similarity(const WordVector& a, const WordVector& b);

}  // namespace mm::loops
