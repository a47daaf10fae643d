"""What URDF and MJCF readers share: parsing the XML with errors that name the file, and keeping the files a
model refers to inside its folder."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from pchands_warp.core.errors import ManipulatorFileError, OutsideFolderError


def read_xml(path: Path) -> ET.Element:
    """The root element of an XML model file."""
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ManipulatorFileError(path, "XML", str(err)) from err
    except OSError as err:
        raise ManipulatorFileError(path, "file", err.strerror or str(err)) from err


def inside_model_folder(path: Path, where: str, reference: str, resolved: Path, allow_outside: bool) -> Path:
    """``resolved``, the file ``reference`` of model ``path`` names, unless it leaves the model's folder (refused
    unless ``allow_outside``)."""
    folder = path.parent.resolve()
    if not allow_outside and not resolved.is_relative_to(folder):
        raise OutsideFolderError(path, where, reference, folder)
    return resolved
