"""Template registration to scans (Shen et al. 2026, PCHands capture): skinned and rigid templates, the composed energy,
outputs, sequences and batches."""

# Imported eagerly: the function ``register`` shares its module's name, which a lazy export would lose to it.
from pchands_warp.registration.batch import register_frames
from pchands_warp.registration.outputs import save_registration
from pchands_warp.registration.register import Registration, register
from pchands_warp.registration.stage import load_template
from pchands_warp.registration.synthetic import SyntheticScan, synthetic_scan
from pchands_warp.registration.template import Template

__all__ = ["Registration", "SyntheticScan", "Template", "load_template", "register", "register_frames",
           "save_registration", "synthetic_scan"]
