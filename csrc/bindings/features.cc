// Bindings of csrc/features: LBD line descriptors, line segment fusion, vocabulary lookup.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include "features/fusion.h"
#include "features/lbd.h"
#include "features/vocabulary.h"

namespace nb = nanobind;

namespace {

using Image = nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Segments = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Floats = nb::ndarray<float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Bytes = nb::ndarray<uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Flags = nb::ndarray<bool, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using SegmentsOut = nb::ndarray<float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using CInt1 = nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Int1 = nb::ndarray<int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using CBytes = nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

}  // namespace

void bind_features(nb::module_& m) {
  m.def(
      "lbd_describe",
      [](Image image, Segments segments, int band_width, float min_inside, int n_threads,
         Floats floats, Bytes bits, Flags valid) {
        const int64_t k = segments.shape(0);
        if (segments.shape(1) != 4) throw nb::value_error("lbd_describe: segments must be K x 4");
        if (floats.shape(0) != k || floats.shape(1) != mgslam::lbd::kFloats || bits.shape(0) != k ||
            bits.shape(1) != mgslam::lbd::kBytes || valid.shape(0) != k)
          throw nb::value_error("lbd_describe: outputs must be K x 72 float32, K x 32 uint8, K bool");
        if (band_width < 1) throw nb::value_error("lbd_describe: band_width must be >= 1");
        if (image.shape(0) * image.shape(1) >= (int64_t{1} << 31))
          throw nb::value_error("lbd_describe: the image must have fewer than 2^31 pixels");
        nb::gil_scoped_release release;
        return mgslam::lbd::describe(image.data(), image.shape(0), image.shape(1), segments.data(), k,
                                     band_width, min_inside, n_threads, floats.data(), bits.data(),
                                     reinterpret_cast<uint8_t*>(valid.data()));
      },
      nb::arg("image"), nb::arg("segments_px"), nb::arg("band_width"), nb::arg("min_inside"),
      nb::arg("n_threads"), nb::arg("floats"), nb::arg("bits"), nb::arg("valid"),
      "LBD of K segments (x0 y0 x1 y1, image px) on an H x W uint8 image into caller-allocated "
      "K x 72 float32, K x 32 uint8 and K bool arrays; returns the valid count.");
  m.def(
      "fuse_segments",
      [](Segments segments, double cos_max_angle, double max_gap_px, double max_perp_px,
         double max_overlap_px, int max_rounds, SegmentsOut out) {
        const int64_t n = segments.shape(0);
        if (segments.shape(1) != 4 || out.shape(0) != n || out.shape(1) != 4)
          throw nb::value_error("fuse_segments: segments and out must be N x 4");
        const mgslam::fusion::Params params{cos_max_angle, max_gap_px, max_perp_px, max_overlap_px, max_rounds};
        nb::gil_scoped_release release;
        return mgslam::fusion::fuse_segments(segments.data(), n, params, out.data());
      },
      nb::arg("segments_px"), nb::arg("cos_max_angle"), nb::arg("max_gap_px"), nb::arg("max_perp_px"),
      nb::arg("max_overlap_px"), nb::arg("max_rounds"), nb::arg("out"),
      "Fuses N x 4 float32 segments into the first rows of a caller-allocated N x 4 float32 array; "
      "returns how many rows it wrote.");
  m.def(
      "vocabulary_lookup",
      [](CBytes node_desc, CInt1 first_child, CInt1 n_children, CInt1 node_word, CBytes desc, int level,
         int n_threads, Int1 words, Int1 node_at_level) {
        const int64_t m_nodes = node_desc.shape(0), n = desc.shape(0);
        if (node_desc.shape(1) != 32 || desc.shape(1) != 32)
          throw nb::value_error("vocabulary_lookup: descriptors must be N x 32 uint8");
        if (m_nodes < 1 || first_child.shape(0) != m_nodes || n_children.shape(0) != m_nodes ||
            node_word.shape(0) != m_nodes)
          throw nb::value_error("vocabulary_lookup: the tree arrays must all have one row per node");
        if (words.shape(0) != n || node_at_level.shape(0) != n)
          throw nb::value_error("vocabulary_lookup: outputs must have one entry per descriptor");
        // The descent trusts the tree: every child range must lie after its parent, inside the tree.
        for (int64_t i = 0; i < m_nodes; ++i) {
          const int32_t f = first_child(i), c = n_children(i);
          if (f >= 0 && !(f > i && c >= 1 && f + static_cast<int64_t>(c) <= m_nodes))
            throw nb::value_error("vocabulary_lookup: a node's children lie outside the tree");
          if (f < 0 && node_word(i) < 0) throw nb::value_error("vocabulary_lookup: a leaf has no word");
        }
        const mgslam::vocabulary::Tree tree{node_desc.data(), first_child.data(), n_children.data(),
                                            node_word.data(), m_nodes};
        nb::gil_scoped_release release;
        mgslam::vocabulary::lookup(tree, desc.data(), n, level, n_threads, words.data(), node_at_level.data());
      },
      nb::arg("node_desc"), nb::arg("first_child"), nb::arg("n_children"), nb::arg("node_word"),
      nb::arg("descriptors"), nb::arg("level"), nb::arg("n_threads"), nb::arg("words"), nb::arg("node_at_level"),
      "Words (and the node at tree level `level`) of N x 32 uint8 descriptors in a breadth-first "
      "vocabulary tree, written into caller-allocated int32 arrays.");
  m.def(
      "bow_index_scores",
      [](nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> start, CInt1 post_slot,
         nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> post_weight, CInt1 words,
         nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> weights,
         nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu> scores, Int1 common) {
        const int64_t n_words = static_cast<int64_t>(start.shape(0)) - 1, n_post = post_slot.shape(0);
        if (n_words < 0 || post_weight.shape(0) != post_slot.shape(0) || weights.shape(0) != words.shape(0) ||
            common.shape(0) != scores.shape(0))
          throw nb::value_error("bow_index_scores: start W+1, postings P and P, query K and K, outputs S and S");
        for (int64_t w = 0; w < n_words; ++w)
          if (start(w) < 0 || start(w) > start(w + 1) || start(w + 1) > n_post)
            throw nb::value_error("bow_index_scores: start must rise from 0 to at most the posting count");
        nb::gil_scoped_release release;
        mgslam::vocabulary::accumulate_scores(start.data(), n_words, post_slot.data(), post_weight.data(), words.data(),
                                              weights.data(), words.shape(0), scores.shape(0), scores.data(),
                                              common.data());
      },
      nb::arg("start"), nb::arg("post_slot"), nb::arg("post_weight"), nb::arg("words"), nb::arg("weights"),
      nb::arg("scores"), nb::arg("common"),
      "Adds each query word's min(query weight, posting weight) to scores[slot] and 1 to common[slot] "
      "over the word-sorted postings (inverted index of the keyframe database).");
}
