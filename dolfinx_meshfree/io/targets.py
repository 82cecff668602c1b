"""Output targets: checked before any computation, written all-or-nothing at the end.

A run's result set (the ``--out`` folder with its XDMF/PNG/CSV and checkpoints, and the
``--json`` file) is written into one hidden staging folder next to the targets and moved into
place by :meth:`ResultSet.commit` only after everything succeeded; on any failure or
interruption :meth:`ResultSet.discard` removes the staging folder and leaves the targets as
they were. A lock file next to each target refuses a second, concurrent run into it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from dolfinx_meshfree.errors import InputError

__all__ = [
    "ResultSet", "check_file_target", "check_folder_target", "check_study_folder",
    "existing_ancestor", "study_outputs",
]

_LOCK_SUFFIX = ".dolfinx-meshfree.lock"


def existing_ancestor(path: Path, flag: str) -> Path:
    """The nearest existing ancestor of ``path``; InputError unless it is a writable folder."""
    path = Path(os.path.abspath(path))
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(
            f"{flag} {path}: {parent} is not a folder (it is a "
            f"{_kind(parent)}); choose a path under a folder"
        )
    _probe_writable(parent, flag, path)
    return parent


def _kind(path: Path) -> str:
    mode = path.stat().st_mode
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "device"
    if stat.S_ISFIFO(mode):
        return "pipe"
    if stat.S_ISSOCK(mode):
        return "socket"
    return "file" if stat.S_ISREG(mode) else "special file"


def _probe_writable(folder: Path, flag: str, target: Path) -> None:
    """Create and delete a file in ``folder`` (permissions, read-only mounts, immutable)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".dolfinx-meshfree-probe-")
    except OSError as exc:
        raise InputError(
            f"{flag} {target}: cannot write into {folder} ({exc.strerror}); choose a writable "
            "folder"
        ) from None
    os.close(fd)
    os.unlink(probe)


def check_folder_target(path: Path, overwrite: bool, flag: str = "--out") -> Path:
    """Check an output folder before computing; returns its absolute path.

    Raises:
        InputError: the path is an existing file or device, lies under a file, is not
            writable, or is a non-empty folder without ``overwrite``.
    """
    path = Path(os.path.abspath(path))
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise InputError(f"{flag} {path} is an existing {_kind(path)}; give a folder path")
        if any(path.iterdir()) and not overwrite:
            raise InputError(
                f"{flag} {path} is not empty; add --overwrite to replace its contents, or "
                "choose a new folder"
            )
        _probe_writable(path.parent, flag, path)
    else:
        existing_ancestor(path, flag)
    return path


def check_study_folder(path: Path, flag: str = "--out") -> Path:
    """Check a study's output folder (its files are rewritten in place) before computing.

    Raises:
        InputError: an existing file or device, or a path under a file or unwritable folder.
    """
    path = Path(os.path.abspath(path))
    if path.exists() and not path.is_dir():
        raise InputError(f"{flag} {path} is an existing {_kind(path)}; give a folder path")
    existing_ancestor(path, flag)
    return path


def check_file_target(path: Path, flag: str, suffix: str | None = None) -> Path:
    """Check an output file path before computing; returns its absolute path.

    Raises:
        InputError: a folder, a device or other non-regular file, a path under a file, a
            wrong suffix, or a folder that is not writable.
    """
    path = Path(os.path.abspath(path))
    if suffix is not None and path.suffix != suffix:
        raise InputError(f"{flag} {path}: the file name must end in {suffix}")
    if path.is_dir():
        raise InputError(f"{flag} {path} is a folder; give a file path (e.g. {path}/result"
                         f"{suffix or '.json'})")
    if path.exists() and not path.is_file():
        raise InputError(f"{flag} {path} is a {_kind(path)}, not a regular file; give a file path")
    existing_ancestor(path, flag)
    return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class ResultSet:
    """Staged outputs of one command: a folder and/or files, committed together.

    Args:
        folder: The ``--out`` folder target (checked), or None.
        files: Named file targets (checked), e.g. ``{"json": Path(...)}``.
        overwrite: Replace an existing non-empty folder at commit.
        merge: Commit the folder entry by entry: each staged file or sub-folder replaces its
            namesake in ``folder`` and everything else there stays (a study's folder, whose
            files are rewritten in place). Implies ``overwrite``.
    """

    def __init__(self, folder: Path | None, files: dict[str, Path], overwrite: bool = False,
                 merge: bool = False):
        self.folder = folder
        self.files = dict(files)
        self.overwrite = overwrite or merge
        self.merge = merge
        self.staging: Path | None = None
        self._staged_files: dict[str, Path] = {}
        self._locks: list[Path] = []
        targets = [t for t in [folder, *files.values()] if t is not None]
        try:
            for t in targets:
                self._lock(t)
            if folder is not None:  # same file system as the target: os.replace is atomic
                base = existing_ancestor(folder, "--out")
                self.staging = Path(
                    tempfile.mkdtemp(dir=base, prefix=".dolfinx-meshfree-staging-")
                )
            for name, target in self.files.items():
                fd, tmp = tempfile.mkstemp(
                    dir=existing_ancestor(target, name), prefix=f".{target.name}.",
                    suffix=f".partial{target.suffix}",  # writers pick the format by suffix
                )
                os.close(fd)
                self._staged_files[name] = Path(tmp)
        except BaseException:
            self.discard()
            raise

    def _lock(self, target: Path) -> None:
        lock = target.parent / f".{target.name}{_LOCK_SUFFIX}"
        base = existing_ancestor(target, "output")
        if not target.parent.exists():  # lock beside the nearest existing folder
            lock = base / f".{target.relative_to(base).as_posix().replace('/', '_')}{_LOCK_SUFFIX}"
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(lock.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and pid != os.getpid() and _pid_alive(pid):
                    raise InputError(
                        f"{target} is being written by another run (pid {pid}); wait for it to "
                        "finish or choose another output path"
                    ) from None
                lock.unlink(missing_ok=True)  # stale lock of a dead run
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            self._locks.append(lock)
            return
        raise InputError(f"cannot lock {target} ({lock}); remove the stale lock file")

    @property
    def out(self) -> Path | None:
        """The staging folder the command writes its ``--out`` files into (None: no --out)."""
        if self.folder is None or self.staging is None:
            return None
        d = self.staging / "out"
        d.mkdir(exist_ok=True)
        return d

    def file(self, name: str) -> Path:
        """The staging path of the file target ``name`` (write it; commit moves it)."""
        return self._staged_files[name]

    def commit(self) -> None:
        """Move every staged output into place (the folder first, rolled back on failure)."""
        moved: list[tuple[Path, Path]] = []
        old: Path | None = None
        try:
            if self.folder is not None and self.merge:
                self._merge_folder()  # complete or undone: later failures leave it
            elif self.folder is not None:
                src = self.out
                assert src is not None
                self.folder.parent.mkdir(parents=True, exist_ok=True)
                if self.folder.exists():
                    if any(self.folder.iterdir()) and not self.overwrite:
                        raise InputError(f"--out {self.folder} was filled by something else "
                                         "during the run; nothing written (use --overwrite)")
                    old = self.staging / "previous"
                    os.replace(self.folder, old)
                os.replace(src, self.folder)
                moved.append((self.folder, src))
            for name, target in self.files.items():
                staged = self.file(name)
                if not staged.exists() or staged.stat().st_size == 0:
                    raise RuntimeError(f"output {name} was not produced")
                target.parent.mkdir(parents=True, exist_ok=True)
                os.chmod(staged, 0o644)  # mkstemp makes 0600; results are ordinary files
                os.replace(staged, target)
        except BaseException:
            for dst, src in reversed(moved):  # all or nothing
                with contextlib.suppress(OSError):
                    os.replace(dst, src)
                    if old is not None:
                        os.replace(old, dst)
            raise
        finally:
            self.discard()

    def _merge_folder(self) -> None:
        """Move each staged entry into ``folder``, its namesake aside first; undone on failure."""
        src = self.out
        assert src is not None and self.folder is not None and self.staging is not None
        self.folder.mkdir(parents=True, exist_ok=True)
        aside = self.staging / "previous"
        aside.mkdir(exist_ok=True)
        moved: list[tuple[Path, Path]] = []
        try:
            for entry in sorted(src.iterdir()):
                target = self.folder / entry.name
                if target.exists() or target.is_symlink():
                    os.replace(target, aside / entry.name)
                os.replace(entry, target)
                moved.append((target, entry))
        except BaseException:
            for target, entry in reversed(moved):
                with contextlib.suppress(OSError):
                    os.replace(target, entry)
                    if (aside / entry.name).exists():
                        os.replace(aside / entry.name, target)
            raise

    def staged_paths(self) -> list[str]:
        """The staging folder, staged files and locks: what :meth:`discard` removes.

        Under MPI rank 0 alone owns the result set; the other ranks get these paths so that a
        rank failing on its own (then aborting the job, rank 0 included) can clean up.
        """
        paths = [self.staging] if self.staging is not None else []
        return [str(p) for p in [*paths, *self._staged_files.values(), *self._locks]]

    def discard(self) -> None:
        """Remove the staging folder and the locks (targets stay as they were)."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        for tmp in self._staged_files.values():
            with contextlib.suppress(OSError):
                tmp.unlink()
        for lock in self._locks:
            with contextlib.suppress(OSError):
                lock.unlink()
        self._locks = []


def discard_paths(paths: list[str]) -> None:
    """Remove what :meth:`ResultSet.staged_paths` listed (another rank's result set)."""
    for p in map(Path, paths):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                p.unlink()


@contextlib.contextmanager
def study_outputs(folder: Path, flag: str = "--out") -> Iterator[Path]:
    """A study's output folder, written all-or-nothing.

    Yields the staging folder the study writes into. When the ``with`` body ends normally each
    staged file or sub-folder replaces its namesake in ``folder`` (other files there stay, as a
    study rewrites its files in place); on an error or an interruption (Ctrl-C, SIGTERM)
    ``folder`` is left exactly as it was.

    Raises:
        InputError: the checks of :func:`check_study_folder`, or another run writing there.
    """
    result = ResultSet(check_study_folder(folder, flag), {}, merge=True)
    try:
        out = result.out
        assert out is not None
        yield out
        result.commit()
    except BaseException:
        result.discard()
        raise
