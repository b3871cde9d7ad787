"""Output directories of the commands: checked and created before any work, never overwritten silently.

``prepare`` refuses a path that exists and is not a directory (a file, ``/dev/null``), one that cannot
be created or written (a missing mount, ``/proc``, a read-only file system), and one that already holds
a result of the same command (any of the files the command writes) unless ``force`` — then exactly
those files are removed first, nothing else. Directories it created are removed again by ``cleanup``
when the command fails before writing anything, so a refused or failed start leaves no empty folders.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path


class OutputDirError(ValueError):
    """An output directory that cannot be used (names the path and what is wrong)."""


@dataclass
class OutputDir:
    """A prepared output directory and the directories ``prepare`` created for it (outermost last)."""

    path: Path
    created: list[Path] = field(default_factory=list)

    def cleanup(self) -> None:
        """Remove the directories ``prepare`` created, if they are still empty."""
        for d in self.created:
            try:
                d.rmdir()
            except OSError:
                return


def prepare(path: str | os.PathLike[str], writes: tuple[str, ...], option: str = "--out",
            force: bool = False, resume: bool = False) -> OutputDir:
    """Check and create the output directory ``path`` of a command that writes the files ``writes``.

    ``resume``: the directory is an earlier run's, to be continued (its files are expected). Raises
    :class:`OutputDirError` with a one-line message naming ``option``, the path and the remedy.
    """
    path = Path(path)
    where = f"{option} {str(path)!r}"
    if path.exists() and not path.is_dir():
        raise OutputDirError(f"{where}: exists and is not a directory; give a directory (new or empty)")
    if path.is_dir() and not resume:
        existing = [name for name in writes if (path / name).exists()]
        if existing and not force:
            raise OutputDirError(f"{where}: already holds {', '.join(existing)} from an earlier run; "
                                 "give --force to overwrite them, or another directory")
    missing = [p for p in [path, *path.parents] if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputDirError(f"{where}: cannot create the directory ({err.strerror or err})") from None
    out = OutputDir(path, missing)
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-test-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        out.cleanup()
        raise OutputDirError(f"{where}: is not writable ({err.strerror or err})") from None
    if force and not resume:
        for name in writes:
            target = path / name
            if target.is_file() or target.is_symlink():
                target.unlink()
    return out
