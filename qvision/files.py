"""Writing outputs without losing files: refuse to overwrite, write atomically."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import ValidationError

__all__ = ["check_output_file", "check_output_folder", "write_atomic", "write_text_atomic"]


def check_output_file(path: Path, *, force: bool = False, flag: str = "--out") -> None:
    """Refuse a folder, and an existing file unless ``force``; call before the work starts."""
    path = Path(path)
    if path.is_dir():
        raise ValidationError(flag, f"{path} is a folder", "give the path of a file to write")
    if path.exists() and not force:
        raise ValidationError(flag, f"{path} exists", "choose a new path, or pass --force to replace it")


def check_output_folder(path: Path, *, force: bool = False, flag: str = "--out") -> None:
    """Refuse a file, and a non-empty folder unless ``force``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValidationError(flag, f"{path} is a file", "give the path of a folder to create")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise ValidationError(flag, f"{path} exists and is not empty",
                              "choose a new folder, or pass --force to write into it")


def write_atomic(path: Path, write, *, suffix: str = ".tmp") -> None:
    """Call ``write(temporary_path)``, then rename the file into ``path``: a kill mid-write
    leaves the old file (or none), never half of the new one."""
    path = Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(handle)
    try:
        write(temporary)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (:func:`write_atomic`), synced to disk first."""
    def write(temporary: str) -> None:
        with open(temporary, "w") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())

    write_atomic(path, write)
