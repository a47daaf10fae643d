"""Argument helpers shared by the commands: one spelling per option, one parser per value kind."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import typing

from pchands_warp.core.errors import InputError

DEVICE_HELP = "cpu, cuda or cuda:N (default: $PCHANDS_DEVICE, else CUDA when present)"


def add_device(p: argparse.ArgumentParser, repeat: bool = False) -> None:
    if repeat:
        p.add_argument("--device", action="append", help=DEVICE_HELP + "; repeatable")
    else:
        p.add_argument("--device", help=DEVICE_HELP)


def add_overwrite(p: argparse.ArgumentParser) -> None:
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs (never an input of the run)")


def floats(text: str, n: int, what: str) -> tuple[float, ...]:
    """``n`` comma-separated finite numbers."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{what}: expected {n} comma-separated numbers, got '{text}'") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise InputError(f"{what}: expected {n} comma-separated finite numbers, got '{text}'")
    return values


def int_at_least(least: int):
    """An argparse type: an integer of at least ``least``."""
    what = "a positive integer" if least == 1 else f"an integer >= {least}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got '{text}'") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value

    parse.__name__ = f"int_at_least_{least}"
    return parse


positive_int = int_at_least(1)
non_negative_int = int_at_least(0)


def shape(text: str) -> tuple[int, int]:
    """RAYSxSAMPLES, e.g. 4096x128."""
    try:
        rays, samples = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected RAYSxSAMPLES such as 4096x128, got '{text}'") from None
    if rays < 1 or samples < 1:
        raise argparse.ArgumentTypeError(f"expected positive RAYSxSAMPLES, got '{text}'")
    return rays, samples


# --- options from the library's options dataclasses ------------------------------------------------------------------
# Each setting's default and help text are owned by a field of a frozen dataclass in the library (grasp.options,
# sim.options, capture.options, ...); ``add_fields`` turns fields into options and ``from_args`` the parsed values
# back into the dataclass, so the command restates neither.


class _AppendOverDefault(argparse.Action):
    """A repeatable option whose default (a tuple) is replaced by the values given, not extended."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = getattr(namespace, self.dest, None)
        items = [] if items is None or items is self.default else list(items)
        setattr(namespace, self.dest, [*items, values])


def _field_type(cls, f: dataclasses.Field):
    """The field's annotation as a type (the options modules use string annotations; names imported only for type
    checking are never evaluated: such fields are not options)."""
    if not isinstance(f.type, str):
        return f.type
    return eval(f.type, vars(sys.modules[cls.__module__]))


def _item_parser(tp, metadata, what: str):
    if tp is int:
        return int_at_least(metadata["min"]) if "min" in metadata else int
    if tp in (float, str):
        return tp
    if typing.get_origin(tp) is tuple and typing.get_args(tp) == (int, int):
        return shape
    raise TypeError(f"{what}: no command-line form for a field of type {tp}")


def spelled(value) -> str:
    """A default as the command line spells it: sequences space-separated, pairs in a sequence as AxB."""
    if isinstance(value, tuple | list):
        return " ".join("x".join(map(str, v)) if isinstance(v, tuple) else spelled(v) for v in value)
    return str(value)


def _with_default(text: str, default) -> str:
    return f"{text} (default {spelled(default)})" if text else f"default {spelled(default)}"


def add_fields(parser, cls, names=None, flags: dict[str, str] | None = None) -> list[argparse.Action]:
    """One option per field ``names`` (default: every field) of the dataclass ``cls``, on ``parser`` (a parser or an
    argument group): flag ``--field-name`` (or ``flags[name]``), destination the field's name, default the field's,
    type from its annotation (int, float, str, bool, tuples of them: several values, or with
    ``metadata["repeat"]`` a repeatable option; int fields with ``metadata["min"]`` 1 or 0 parse with
    ``positive_int`` / ``non_negative_int``), choices from ``metadata["choices"]``, help ``metadata["help"]`` and
    the default. Each action's ``owner`` is ``(cls, name)``: a test checks every default against its field."""
    flags = flags or {}
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    actions = []
    for name in names or list(by_name):
        f = by_name[name]
        if f.default is dataclasses.MISSING:
            raise TypeError(f"{cls.__name__}.{name}: an option needs a field with a default")
        tp, meta = _field_type(cls, f), f.metadata
        flag = flags.get(name, "--" + name.replace("_", "-"))
        text = meta.get("help", "")
        kwargs = {"dest": name, "default": f.default}
        if tp is bool:
            kwargs["action"] = argparse.BooleanOptionalAction if f.default else "store_true"
        else:
            args = typing.get_args(tp)
            if typing.get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis:
                kwargs["type"] = _item_parser(args[0], meta, f"{cls.__name__}.{name}")
                if meta.get("repeat"):
                    kwargs["action"] = _AppendOverDefault
                    text = f"{text}; repeatable" if text else "repeatable"
                else:
                    kwargs["nargs"] = "+"
            else:
                kwargs["type"] = _item_parser(tp, meta, f"{cls.__name__}.{name}")
            if "choices" in meta:
                kwargs["choices"] = meta["choices"]
            else:
                kwargs["metavar"] = flag.lstrip("-").replace("-", "_").upper()
            text = _with_default(text, f.default)
        action = parser.add_argument(flag, help=text.replace("%", "%%"), **kwargs)
        action.owner = (cls, name)
        actions.append(action)
    return actions


def from_args(cls, args: argparse.Namespace, names=None, **values):
    """``cls`` made from the parsed options of ``add_fields`` (``names``: default every field of ``cls`` that
    ``args`` holds and ``values`` does not give) and ``values``; its ``__post_init__`` checks them."""
    if names is None:
        names = [f.name for f in dataclasses.fields(cls) if f.name not in values and hasattr(args, f.name)]
    for name in names:
        value = getattr(args, name)
        values[name] = tuple(value) if isinstance(value, list) else value
    return cls(**values)
