"""Output files: checked before any work starts, written aside and renamed atomically.

Two halves, used by every command that writes a file:

* :func:`check_output_file` and :func:`check_output_folder` run while the command line is
  checked: a path whose folder is missing or not writable, a folder where a file is wanted (or
  the reverse), a device, a pipe or a virtual file system (``/proc``, ``/sys``, ``/dev``) is an
  :class:`OutputError` naming the option, before a sample is simulated;
* :class:`AtomicFile` (and the :func:`atomic_open` / :func:`atomic_path` context managers on it)
  is the one way a file is written: a temporary file is created exclusively (``O_EXCL``, by
  :func:`tempfile.mkstemp`) in the target folder under a fresh name, ``NAME.RANDOM.part``, so
  a planted symlink is never followed, and renamed over ``NAME`` (``os.replace``, atomic on
  POSIX) once complete. On an error the temporary file is removed: a failed command leaves
  either the previous file or nothing. A process killed outright (SIGKILL) leaves its
  ``.part`` file, which ``etpc recover`` salvages for MCAP recordings.

Each committed file is remembered (:func:`written`), so that the console script can say what
a command wrote; :func:`output_folder` creates a command's ``--out`` folder and removes it
again if the command fails before anything was written into it.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["OutputError", "check_output_file", "check_output_folder", "AtomicFile",
           "atomic_open", "atomic_path", "write_text", "output_folder", "open_append", "written",
           "reset_written"]

_VIRTUAL = ("/proc", "/sys", "/dev")
_WRITTEN: list[Path] = []


class OutputError(ValueError):
    """An output path that cannot be written; the message names the option."""


def _virtual(path: Path) -> bool:
    text = str(path)
    return any(text == root or text.startswith(root + "/") for root in _VIRTUAL)


def _writable_folder(folder: Path, option: str) -> None:
    if not folder.is_dir():
        raise OutputError(f"{option}: folder {str(folder)!r} does not exist")
    if _virtual(folder.resolve()):
        raise OutputError(f"{option}: {str(folder)!r} is a virtual file system, not a folder "
                          "for files")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: folder {str(folder)!r} is not writable")


def check_output_file(path, option: str, suffixes=None) -> Path:
    """Check that ``path`` can be written as a regular file; return it as a Path.

    Parameters
    ----------
    path : str or Path
    option : str
        The option or key to name in the error (``"--mcap"``).
    suffixes : sequence of str, optional
        Accepted extensions, lower case with the dot (``(".mcap",)``).

    Returns
    -------
    Path

    Raises
    ------
    OutputError

    Examples
    --------
    >>> check_output_file("/proc/x.mcap", "--mcap")
    Traceback (most recent call last):
    ...
    etpc.io.outputs.OutputError: --mcap: '/proc' is a virtual file system, not a folder for files
    """
    if path is None or str(path) == "":
        raise OutputError(f"{option}: expected a file name, got an empty string")
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option}: {str(path)!r} is a folder; expected a file name")
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"{option}: expected a {' or '.join(suffixes)} file, got {str(path)!r}")
    if path.name in ("", ".", ".."):
        raise OutputError(f"{option}: expected a file name, got {str(path)!r}")
    if _virtual(path.resolve()) or _virtual(path.absolute()):
        raise OutputError(f"{option}: {str(path.parent)!r} is a virtual file system, not a "
                          "folder for files")
    if path.exists() and not stat.S_ISREG(path.stat().st_mode):
        raise OutputError(f"{option}: {str(path)!r} exists and is not a regular file")
    _writable_folder(path.parent if str(path.parent) else Path("."), option)
    return path


def check_output_folder(path, option: str) -> Path:
    """Check that ``path`` is a writable folder, or can be created as one; return it.

    Raises
    ------
    OutputError
        An existing file (or device) there, or a missing or read-only parent folder.

    Examples
    --------
    >>> check_output_folder("/nonexistent/run", "--out")
    Traceback (most recent call last):
    ...
    etpc.io.outputs.OutputError: --out: folder '/nonexistent' does not exist
    """
    if path is None or str(path) == "":
        raise OutputError(f"{option}: expected a folder name, got an empty string")
    path = Path(path)
    if _virtual(path.resolve()) or _virtual(path.absolute()):
        raise OutputError(f"{option}: {str(path)!r} is on a virtual file system")
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option}: {str(path)!r} exists and is not a folder")
    _writable_folder(path if path.is_dir() else path.parent, option)
    return path


@contextlib.contextmanager
def output_folder(path) -> Iterator[Path]:
    """Create folder ``path`` (and its missing parents) for the duration of a command; remove
    what it created if the command fails and left it empty."""
    path = Path(path)
    created = []
    for folder in reversed([path, *path.parents]):
        if not folder.exists():
            created.append(folder)
    path.mkdir(parents=True, exist_ok=True)
    try:
        yield path
    except BaseException:
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                folder.rmdir()      # only if empty: a partial result stays
        raise


def _mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


class AtomicFile:
    """A file written under a temporary name in its folder and renamed when committed.

    Parameters
    ----------
    path : str or Path
        The final file.
    keep_suffix : bool
        Name the temporary file ``NAME.RANDOM.part.EXT`` (for writers that choose a format
        from the extension: matplotlib, ffmpeg) instead of ``NAME.RANDOM.part``.

    Attributes
    ----------
    tmp : Path
        The temporary file, created empty and exclusively (mode 0600 until committed).

    Examples
    --------
    >>> import tempfile, os
    >>> folder = tempfile.mkdtemp()
    >>> f = AtomicFile(os.path.join(folder, "a.txt"))
    >>> with open(f.tmp, "w") as fh:
    ...     _ = fh.write("hello")
    >>> f.commit().name, os.listdir(folder)
    ('a.txt', ['a.txt'])
    """

    def __init__(self, path, keep_suffix: bool = False):
        self.path = Path(path)
        folder = self.path.parent if str(self.path.parent) else Path(".")
        suffix = ".part" + (self.path.suffix if keep_suffix else "")
        fd, tmp = tempfile.mkstemp(prefix=f"{self.path.name}.", suffix=suffix, dir=folder)
        os.close(fd)
        self.tmp = Path(tmp)
        self.done = False

    def commit(self) -> Path:
        """Rename the temporary file over the final one; return the final path."""
        os.chmod(self.tmp, _mode())
        os.replace(self.tmp, self.path)
        self.done = True
        _WRITTEN.append(self.path)
        return self.path

    def discard(self) -> None:
        """Remove the temporary file (nothing is left behind)."""
        if not self.done:
            with contextlib.suppress(OSError):
                os.unlink(self.tmp)
            self.done = True


@contextlib.contextmanager
def atomic_path(path, keep_suffix: bool = False) -> Iterator[Path]:
    """Yield a temporary path to write ``path`` through; committed when the block ends,
    removed if it raises."""
    f = AtomicFile(path, keep_suffix)
    try:
        yield f.tmp
    except BaseException:
        f.discard()
        raise
    f.commit()


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", **kwargs):
    """``open`` for writing through an :class:`AtomicFile` (``mode`` "w" or "wb"; other
    keywords go to :func:`open`)."""
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh


def write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; return the path."""
    with atomic_open(path, "w", encoding=encoding) as fh:
        fh.write(text)
    return Path(path)


def open_append(path, fresh: bool):
    """A text file to append rows to as they come (``newline=""`` for csv): created
    exclusively when ``fresh`` (an existing file or planted symlink is an error), else opened
    for appending without following a symlink. Committed files are renamed in place later."""
    flags = os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW | (
        os.O_CREAT | os.O_EXCL | os.O_TRUNC if fresh else 0)
    fh = os.fdopen(os.open(path, flags, 0o666), "a", newline="")
    return fh


def written() -> list[Path]:
    """The files committed since :func:`reset_written`, in order, each once."""
    return list(dict.fromkeys(_WRITTEN))


def reset_written() -> None:
    """Forget the files committed so far (the console script calls it per command)."""
    _WRITTEN.clear()
