"""A small finite-element kit for aircraft stick models and store models."""

from .boundary import SYMMETRY_COMPONENTS, centreline_grids, half_model_conditions
from .elements import BeamSection, beam_matrices, concentrated_mass_matrix, skew
from .model import FEModel, StructureBuilder, dof_labels

__all__ = [
    "SYMMETRY_COMPONENTS",
    "BeamSection",
    "FEModel",
    "StructureBuilder",
    "beam_matrices",
    "centreline_grids",
    "concentrated_mass_matrix",
    "dof_labels",
    "half_model_conditions",
    "skew",
]
