"""Cleaning motions as synergy primitives (Pham et al., cleaning tasks): PCA on z-scored joints, ProMPs on the PC
scores, via-point conditioning, time scaling and composition of a task library, executed in the wipe task."""

from pchands_warp.primitives.compose import best_single, blend, product_of_experts
from pchands_warp.primitives.data import FLEXION_JOINTS, LIBRARY, TASKS, CleaningData, DataError, load_cleaning_data
from pchands_warp.primitives.model import PrimitiveModel
from pchands_warp.primitives.pca import PCA
from pchands_warp.primitives.promp import ProMP

__all__ = ["FLEXION_JOINTS", "LIBRARY", "PCA", "TASKS", "CleaningData", "DataError", "PrimitiveModel", "ProMP",
           "best_single", "blend", "load_cleaning_data", "product_of_experts"]
