"""View-efficient hand capture (Shen et al. 2026, PCHands capture): synthetic rigs, density-field reconstruction, mesh
extraction."""

# Imported eagerly: the function ``reconstruct`` shares its module's name, which a lazy export would lose to it.
from pchands_warp.capture.options import FitConfig, Stage, SynthOptions
from pchands_warp.capture.reconstruct import Reconstruction, reconstruct, registration_input, write_reconstruction
from pchands_warp.capture.rig import Rig, load_rig
from pchands_warp.capture.synth import manipulator_source, relaxed_pose, synthesize, template_source

__all__ = ["FitConfig", "Reconstruction", "Rig", "Stage", "SynthOptions", "load_rig", "manipulator_source",
           "reconstruct", "registration_input", "relaxed_pose", "synthesize", "template_source", "write_reconstruction"]
