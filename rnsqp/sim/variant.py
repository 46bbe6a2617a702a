"""A model variant: the robot's MJCF file with named elements replaced by other XML, written once per content.

A scenario that needs another scene (the wall of ``robots/endlink-planar.xml`` as a cylinder, another hand
on ``robots/cleaning.xml``) edits the text of the file, not the compiled model: Pinocchio and MuJoCo then
both read the same file, element order (and so MuJoCo's geom ids and contact order) is kept, and the
rest of the file is untouched byte for byte. The copy lives in the temporary folder, named by its content
(``rnsqp-variants/<stem>-<sha1[:12]>.xml``), so concurrent runs share one file and a rerun reuses it. It
holds no path relative to the source file: a model with ``<include>`` or relative asset paths needs them
absolute first.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path
from typing import Mapping

from ..system import ModelError

__all__ = ["model_variant"]


def model_variant(path: str | Path, replace: Mapping[str, str], tag: str = "geom") -> Path:
    """The file ``path`` with each self-closing ``<tag name="NAME" .../>`` replaced by ``replace[NAME]``.

    Each name must occur exactly once (else :class:`~rnsqp.system.ModelError` naming the file, the element
    and the count). The replacement is inserted as given (one or more XML elements). Returns the copy's path.
    """
    path = Path(path)
    text = path.read_text()
    for name, xml in replace.items():
        pattern = re.compile(rf'<{re.escape(tag)} name="{re.escape(name)}"[^>]*/>')
        text, count = pattern.subn(lambda _m, xml=xml: xml, text)
        if count != 1:
            raise ModelError(f"{path}: expected one <{tag} name=\"{name}\" .../> to replace, found {count}")
    folder = Path(tempfile.gettempdir()) / "rnsqp-variants"
    folder.mkdir(exist_ok=True)
    out = folder / f"{path.stem}-{hashlib.sha1(text.encode()).hexdigest()[:12]}.xml"
    if not out.is_file():
        tmp = folder / f"{out.name}.{os.getpid()}.tmp"
        tmp.write_text(text)
        os.replace(tmp, out)  # atomic: a concurrent reader sees the whole file or none
    return out
