"""L4: the Gaussian map and its optimisation from keyframes (paper §III-B)."""

from mgslam.mapping.gaussian_map import GaussianMap, LearningRates
from mgslam.mapping.mapper import Mapper
from mgslam.mapping.semantics import SEMANTIC_CODES, decode_semantics, encode_semantics

__all__ = ["SEMANTIC_CODES", "GaussianMap", "LearningRates", "Mapper", "decode_semantics", "encode_semantics"]
