"""Template registration to scans (seed 000 §6): skinned and rigid templates, the composed energy,
outputs, sequences and batches."""

# Imported eagerly: the function ``register`` shares its module's name, which a lazy export would lose to it.
from pchands_warp.registration.batch import register_frames
from pchands_warp.registration.outputs import save_registration
from pchands_warp.registration.register import Registration, register
from pchands_warp.registration.synthetic import SyntheticScan, synthetic_scan
from pchands_warp.registration.template import Template, load_template

__all__ = ["Registration", "SyntheticScan", "Template", "load_template", "register", "register_frames",
           "save_registration", "synthetic_scan"]
