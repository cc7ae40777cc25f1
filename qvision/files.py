"""Reading inputs and writing outputs without losing a file.

Every command that writes goes through :func:`check_outputs` before its work starts and
through :func:`write_atomic` when it writes:

- an output may not be (or resolve to) one of the command's inputs, nor another of its
  outputs; an empty path, a path ending in ``/`` for a file, a folder, a device node or a
  FIFO are refused; an existing file only with ``force``;
- the folder it goes to is probed for writability and free space first, so a read-only
  disk or a full one is one line before the work, not a traceback after it;
- a write goes to a temporary file beside the target and is renamed over it, so a kill
  mid-write leaves the old file (or none); a symlink is written through (the link stays,
  its target is replaced); the new file gets the mode an ordinary ``open`` would give it
  (the umask), or the mode of the file it replaces;
- an ``OSError`` while writing names the user's path, never the temporary one.

Inputs are read with :func:`read_text` / :func:`read_json`: a missing path, a folder, a
FIFO or device (which would block or never end), bytes that are not UTF-8, a byte-order
mark, invalid or absurdly nested JSON each give one :class:`~qvision.errors.ValidationError`.
"""

from __future__ import annotations

import errno
import glob
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from qvision.errors import OutputError, ValidationError

__all__ = ["Output", "check_outputs", "image_format", "save_figure", "IMAGE_FORMATS", "check_output_file", "check_output_folder",
           "write_atomic", "write_text_atomic", "read_text", "read_json", "parse_json", "describe_os_error",
           "numbered_backup", "staged_folder", "process_alive", "MIN_FREE_BYTES"]

MIN_FREE_BYTES = 16 * 2**20  # below this much free space a run is refused before it starts

_FIXES = {
    errno.ENOSPC: "the disk is full; free some space or write to another disk",
    errno.EDQUOT: "the disk quota is used up; free some space or write elsewhere",
    errno.EROFS: "the file system is read-only; choose a writable folder",
    errno.EACCES: "permission denied; choose a folder you can write to",
    errno.EPERM: "permission denied; choose a folder you can write to",
    errno.ENOENT: "a folder on the path does not exist; create it or choose another path",
    errno.ENOTDIR: "a part of the path is a file, not a folder; choose another path",
    errno.EISDIR: "it is a folder; give the path of a file",
    errno.ENAMETOOLONG: "the name is too long; choose a shorter path",
}


def describe_os_error(error: OSError, path: str | Path | None = None, verb: str = "write") -> str:
    """One line for an ``OSError``: the path, what happened, and what to do.

    >>> import errno
    >>> describe_os_error(OSError(errno.ENOSPC, "No space left on device"), "out.txt")
    'cannot write out.txt: No space left on device (errno 28); the disk is full; free some space or write to another disk'
    """
    where = path if path is not None else (error.filename or "a file")
    fix = _FIXES.get(error.errno, "check the path and try again")
    reason = error.strerror or str(error) or type(error).__name__
    return f"cannot {verb} {where}: {reason} (errno {error.errno}); {fix}"


@dataclass(frozen=True)
class Output:
    """One output of a command: the flag it came from, its path, whether it is a folder, and
    whether it is a picture (whose suffix then names its format: :func:`image_format`)."""

    flag: str
    path: str | Path | None
    folder: bool = False
    image: bool = False


# What a picture's suffix may be, and the format matplotlib writes for it.
IMAGE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg", ".jpg": "jpg", ".jpeg": "jpg"}


def image_format(path: str | Path, flag: str = "--plot") -> str:
    """The format a picture at ``path`` is written in, read off its suffix.

    >>> image_format("tracks.jpg")
    'jpg'
    >>> image_format("tracks.txt")
    Traceback (most recent call last):
    ...
    qvision.errors.ValidationError: --plot: tracks.txt has the suffix '.txt', not a picture's; name it .png, .pdf, .svg, .jpg or .jpeg
    """
    suffix = Path(path).suffix.lower()
    if suffix not in IMAGE_FORMATS:
        raise ValidationError(flag, f"{path} has the suffix {suffix or '(none)'!r}, not a picture's",
                              "name it .png, .pdf, .svg, .jpg or .jpeg")
    return IMAGE_FORMATS[suffix]


def save_figure(figure, path: str | Path, *, dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically, in the format its suffix names."""
    path = Path(path)
    kind = image_format(path)
    write_atomic(path, lambda temporary: figure.savefig(temporary, dpi=dpi, format=kind),
                 suffix=path.suffix)
    return path


def _resolved(path: Path) -> Path:
    return Path(os.path.realpath(path))


def _same(a: Path, b: Path) -> bool:
    if _resolved(a) == _resolved(b):
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _inside(path: Path, folder: Path) -> bool:
    try:
        _resolved(path).relative_to(_resolved(folder))
        return True
    except ValueError:
        return False


def _nearest_folder(path: Path) -> Path:
    """The nearest existing ancestor of ``path`` (where a probe file can be made)."""
    current = _resolved(path.parent if not path.is_dir() else path)
    while not current.exists() and current != current.parent:
        current = current.parent
    return current


def _probe(folder: Path, flag: str, shown: Path, need_bytes: int) -> None:
    """Make and remove a file in ``folder``, and check its free space, before any work."""
    if not folder.is_dir():
        raise ValidationError(flag, f"{shown}: {folder} is not a folder",
                              "choose a path whose folders exist or can be created")
    try:
        handle, probe = tempfile.mkstemp(dir=folder, prefix=".qvision-probe-")
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        raise OutputError(describe_os_error(error, shown)) from None
    free = shutil.disk_usage(folder).free
    if free < need_bytes:
        raise OutputError(f"cannot write {shown}: only {free / 2**20:.1f} MiB free on its disk, "
                          f"{need_bytes / 2**20:.0f} MiB needed; free some space or write to another disk")


def _check_one(output: Output, force: bool) -> None:
    flag, text = output.flag, output.path
    if text is None:
        return
    if str(text).strip() == "":
        raise ValidationError(flag, "is empty", f"give {flag} a path, or leave the option out")
    path = Path(text)
    if output.image:
        image_format(path, flag)
    if not output.folder and str(text).endswith(("/", os.sep)):
        raise ValidationError(flag, f"{text} ends in '/', so it names a folder",
                              f"give the path of a file, e.g. {str(text).rstrip('/')}/out")
    if output.folder:
        if path.exists() and not path.is_dir():
            raise ValidationError(flag, f"{path} is a file", "give the path of a folder to create")
        if path.is_dir() and any(path.iterdir()) and not force:
            raise ValidationError(flag, f"{path} exists and is not empty",
                                  "choose a new folder, or pass --force to write into it")
        return
    if path.is_dir():
        raise ValidationError(flag, f"{path} is a folder", "give the path of a file to write")
    if path.exists() or path.is_symlink():
        try:
            mode = os.stat(path).st_mode
        except OSError:  # a dangling link: its target will be created
            mode = stat.S_IFREG
        if not stat.S_ISREG(mode):
            raise ValidationError(flag, f"{path} is a device, FIFO or socket, not a regular file",
                                  "qvision writes only regular files; give the path of a file")
        if not force:
            raise ValidationError(flag, f"{path} exists", "choose a new path, or pass --force to replace it")


def check_outputs(outputs: Sequence[Output], *, inputs: Iterable[str | Path] = (),
                  force: bool = False, need_bytes: int = MIN_FREE_BYTES) -> None:
    """Check every output of a command before its work starts (see the module docstring).

    Raises
    ------
    ValidationError
        A path that may not be written: empty, a folder where a file is meant, an existing
        file without ``force``, a device, one of ``inputs``, or another of ``outputs``.
    OutputError
        Its folder cannot be written, or its disk has less than ``need_bytes`` free.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> (folder / "det.txt").write_text("1,-1,1,1,2,2,1\\n")
    15
    >>> check_outputs([Output("--out", folder / "det.txt")], inputs=[folder / "det.txt"],
    ...               force=True)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    qvision.errors.ValidationError: --out: ... is an input of this command (...); ...
    """
    given = [o for o in outputs if o.path is not None]
    for output in given:
        _check_one(output, force)
    inputs = [Path(p) for p in inputs if p is not None]
    for output in given:
        path = Path(output.path)
        for source in inputs:
            if _same(path, source) or (output.folder and source.exists() and _inside(source, path)):
                what = "holds" if output.folder and not _same(path, source) else "is"
                raise ValidationError(output.flag, f"{path} {what} an input of this command ({source})",
                                      "write the output to another path; qvision never "
                                      "overwrites what it reads")
    for i, first in enumerate(given):
        for second in given[i + 1:]:
            a, b = Path(first.path), Path(second.path)
            if _same(a, b) or (first.folder and _inside(b, a)) or (second.folder and _inside(a, b)):
                raise ValidationError(second.flag, f"{b} is also the path of {first.flag}",
                                      "give each output its own path")
    for output in given:
        path = Path(output.path)
        _probe(_nearest_folder(path), output.flag, path, need_bytes)


def check_output_file(path: Path, *, force: bool = False, flag: str = "--out") -> None:
    """:func:`check_outputs` for one file."""
    check_outputs([Output(flag, path)], force=force)


def check_output_folder(path: Path, *, force: bool = False, flag: str = "--out") -> None:
    """:func:`check_outputs` for one folder (an existing file there is refused; a non-empty
    folder unless ``force``)."""
    check_outputs([Output(flag, path, folder=True)], force=force)


def _umask() -> int:
    current = os.umask(0o022)
    os.umask(current)
    return current


def write_atomic(path: Path, write: Callable[[str], None], *, suffix: str = ".tmp") -> None:
    """Call ``write(temporary_path)``, then rename the file into ``path``: a kill mid-write
    leaves the old file (or none), never half of the new one.

    A symlink at ``path`` is written through (its target is replaced, the link stays). The
    file gets the mode of the file it replaces, or ``0o666`` less the umask. An ``OSError``
    is raised as :class:`~qvision.errors.OutputError` naming ``path``.
    """
    shown = Path(path)
    target = _resolved(shown) if shown.is_symlink() else shown
    try:
        existing = os.stat(target).st_mode if target.exists() else None
        if existing is not None and not stat.S_ISREG(existing):
            raise ValidationError("output", f"{shown} is a device, FIFO or socket, not a regular file",
                                  "give the path of a file")
        mode = stat.S_IMODE(existing) if existing is not None else 0o666 & ~_umask()
        handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=suffix)
        os.close(handle)
    except OSError as error:
        raise OutputError(describe_os_error(error, shown)) from None
    try:
        write(temporary)
        os.chmod(temporary, mode)
        os.replace(temporary, target)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise OutputError(describe_os_error(error, shown)) from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (:func:`write_atomic`), synced to disk first."""
    def write(temporary: str) -> None:
        with open(temporary, "w", encoding="utf-8") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())

    write_atomic(path, write)


def process_alive(pid: int) -> bool:
    """Whether a process of this PID runs (one of another user's counts as running)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _sweep_stale_stages(path: Path) -> None:
    """Remove the stages (``.<name>.<pid>.<random>.partial``) that runs killed with SIGKILL
    left beside ``path``: their PID is gone; a stage of a live run is left alone."""
    for stage in path.parent.glob(f".{glob.escape(path.name)}.*.partial"):
        pid = stage.name[len(f".{path.name}."):].split(".", 1)[0]
        if stage.is_dir() and pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(stage, ignore_errors=True)


@contextmanager
def staged_folder(path: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Yield a hidden sibling folder to write a folder's files into; when the block ends they
    are put in place (one rename where ``path`` is new or empty, else file by file), so a
    kill or a full disk halfway leaves the old folder as it was, never half of a new one.

    Without ``force``, a ``path`` that another run filled meanwhile is not written into: the
    error names the stage, which keeps this run's files. Stages left by killed runs are
    removed first.

    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "game"
    >>> with staged_folder(target) as stage:
    ...     _ = (stage / "a.txt").write_text("a")
    >>> sorted(p.name for p in target.iterdir())
    ['a.txt']
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _sweep_stale_stages(path)
        stage = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.",
                                      suffix=".partial"))
    except OSError as error:
        raise OutputError(describe_os_error(error, path)) from None
    try:
        yield stage
        if path.is_dir() and not any(path.iterdir()):
            path.rmdir()
        if not path.exists():
            os.chmod(stage, 0o777 & ~_umask())  # mkdtemp made it private
            os.replace(stage, path)
            return
        if not force:
            raise _Filled(f"{path} was filled by something else while this run wrote it; its files "
                          f"are kept, and this run's are in {stage}: move them, or run again with --force")
        for item in sorted(stage.rglob("*")):
            if item.is_file():
                destination = path / item.relative_to(stage)
                destination.parent.mkdir(parents=True, exist_ok=True)
                os.replace(item, destination)
        shutil.rmtree(stage, ignore_errors=True)
    except _Filled as filled:  # the stage is this run's work: kept, and named
        raise OutputError(str(filled)) from None
    except OSError as error:
        shutil.rmtree(stage, ignore_errors=True)
        raise OutputError(describe_os_error(error, path)) from None
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


class _Filled(Exception):
    """The target of a staged folder was filled by another writer meanwhile."""


def numbered_backup(path: Path) -> Path:
    """The first free ``<path>.previous``, ``<path>.previous.2``, ... (never an existing one)."""
    candidate = path.with_name(path.name + ".previous")
    number = 1
    while candidate.exists():
        number += 1
        candidate = path.with_name(f"{path.name}.previous.{number}")
    return candidate


def read_text(path: str | Path, field: str, fix: str) -> str:
    """The text of an input file, or one :class:`ValidationError` naming ``field`` and ``fix``.

    A byte-order mark is dropped; a FIFO or device is refused (reading one could block).
    """
    path = Path(path)
    if str(path).strip() == "":
        raise ValidationError(field, "is an empty path", fix)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise ValidationError(field, f"{path} does not exist", fix) from None
    except OSError as error:
        raise ValidationError(field, f"{path} cannot be read ({error.strerror})", fix) from None
    if stat.S_ISDIR(mode):
        raise ValidationError(field, f"{path} is a folder", fix)
    if not stat.S_ISREG(mode):
        raise ValidationError(field, f"{path} is a device, FIFO or socket, not a regular file", fix)
    try:
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise ValidationError(field, f"{path} is not UTF-8 text (byte {error.start}: "
                              f"{error.object[error.start:error.start + 1]!r})", fix) from None
    except OSError as error:
        raise ValidationError(field, f"{path} cannot be read ({error.strerror})", fix) from None


def parse_json(text: str, field: str, where: str | Path, fix: str):
    """``json.loads`` with invalid and absurdly nested documents as one ValidationError."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ValidationError(field, f"{where} is not valid JSON ({error})", fix) from None
    except RecursionError:
        raise ValidationError(field, f"{where} is nested too deeply to read", fix) from None


def read_json(path: str | Path, field: str, fix: str):
    """:func:`read_text` then :func:`parse_json`."""
    return parse_json(read_text(path, field, fix), field, path, fix)

