"""Checks shared by the options dataclasses (``grasp.options``, ``sim.options``, ``capture.options``, ...): each
setting is a field with its default and its help (``metadata["help"]``), and counts that must be at least some
number say so (``metadata["min"]``), names from a fixed set list it (``metadata["choices"]``).

Import-light: the command line reads the options classes for ``--help``.
"""

from __future__ import annotations

import numbers
from dataclasses import fields

from pchands_warp.core.errors import InputError


def check_choice(value, choices, parameter: str) -> None:
    if value not in choices:
        raise InputError(f"expected one of {', '.join(map(str, choices))}, got '{value}'", parameter=parameter)


def check_count(value, parameter: str, least: int = 1) -> None:
    """``value`` is an integer of at least ``least``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise InputError(f"expected >= {least}, got {value!r}", parameter=parameter)


def check_fields(options) -> None:
    """Every field of the dataclass instance ``options`` with ``metadata["min"]`` is an integer (or each item of a
    tuple is) of at least that; every field with ``metadata["choices"]`` is one of them (or each item is)."""
    for f in fields(options):
        value = getattr(options, f.name)
        items = value if isinstance(value, tuple) else (value,)
        for item in items:
            if "min" in f.metadata and not isinstance(item, tuple):
                check_count(item, f.name, f.metadata["min"])
            if "choices" in f.metadata:
                check_choice(item, f.metadata["choices"], f.name)
