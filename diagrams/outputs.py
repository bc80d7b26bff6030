"""A run's output folder: checked before the run, locked during it, its files replaced
only by a complete new set, and signals that end the run like Ctrl-C.

    with RunOutputs(output, record, debug_frames) as outputs, interrupts():
        result = run(..., debug_frames=outputs.staged_frames)
        outputs.commit(result)       # result.json and ase.png (and the frames) swapped in

The previous run's files stay until the new ones are complete: they are written beside
them (temporary names in the same folder) and renamed over them, with SIGINT, SIGTERM and
SIGHUP held until both are in place. A second run on the same folder refuses at once
(an advisory lock on the folder itself, which the operating system releases with the
process: no lock file is left behind).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import signal
from pathlib import Path

from diagrams.cli import writable_directory, writable_file
from diagrams.results import plot_ase, write_json_atomically

OUTPUTS = ("result.json", "ase.png")
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (a KeyboardInterrupt, as Ctrl-C is); the exit code the
    shell expects is ``128 + signum``."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def reason(self) -> str:
        return "Ctrl-C" if self.signum == signal.SIGINT else signal.Signals(self.signum).name


def interrupt_reason(error: BaseException) -> str:
    """What stopped a run: the signal's name, or Ctrl-C."""
    return error.reason if isinstance(error, Interrupted) else "Ctrl-C"


@contextlib.contextmanager
def interrupts():
    """SIGINT, SIGTERM and SIGHUP raise ``Interrupted`` in this block (the run writes the
    result so far, as for Ctrl-C), the first of them only: a second signal while the run
    winds up and writes that result is taken as the same request, not a new interruption
    that would lose it."""
    arrived = []

    def handler(signum, frame):
        del frame
        arrived.append(signum)
        if len(arrived) == 1:
            raise Interrupted(signum)

    previous = {signum: signal.signal(signum, handler) for signum in SIGNALS}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


@contextlib.contextmanager
def held_signals(raise_after: bool = True):
    """SIGINT, SIGTERM and SIGHUP held in this block (a write finishes); the first that
    arrived is raised as ``Interrupted`` after it (``raise_after``; else they are
    dropped: the run is already ending on an interrupt)."""
    arrived = []
    previous = {signum: signal.signal(signum, lambda signum, frame: arrived.append(signum))
                for signum in SIGNALS}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)
    if arrived and raise_after:
        raise Interrupted(arrived[0])


class RunOutputs:
    """The files of one run: ``output``/result.json and ase.png, the replay ``record``, the
    ``debug_frames`` folder's frame_*.png. Checked at construction (a ValueError naming
    the flag), locked while entered."""

    def __init__(self, output: Path, record: Path | None = None,
                 debug_frames: Path | None = None, create: bool = True):
        """``create``: make the folders now (else only check that they could be made:
        ``--check`` leaves no trace)."""
        self.output, self.record, self.debug_frames = Path(output), record, debug_frames
        self.committed = False  # whether this run's results are written
        writable_directory(self.output, "--output", create)
        for name in OUTPUTS:
            if (self.output / name).is_dir():
                raise ValueError(f"--output {self.output}: {name} there is a directory")
        if record is not None:
            writable_file(record, "--record", create)
            if Path(record).resolve() in {(self.output / name).resolve() for name in OUTPUTS}:
                raise ValueError(f"--record {record} is one of the results --output writes "
                                 f"({', '.join(OUTPUTS)}): give the replay another name")
        if debug_frames is not None:
            writable_directory(debug_frames, "--debug-frames", create)
        self._lock = None
        self.staged_frames = None

    def __enter__(self) -> RunOutputs:
        self._lock = os.open(self.output, os.O_RDONLY | os.O_DIRECTORY)  # held for the run
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._lock)
            self._lock = None
            raise ValueError(f"--output {self.output}: another run is writing there; wait "
                             "for it or choose another folder") from None
        if self.debug_frames is not None:
            self.staged_frames = Path(self.debug_frames) / f".staging-{os.getpid()}"
            self.staged_frames.mkdir(exist_ok=True)
        return self

    def __exit__(self, *exc) -> None:
        if self.staged_frames is not None:
            shutil.rmtree(self.staged_frames, ignore_errors=True)
        if self._lock is not None:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            os.close(self._lock)
            self._lock = None

    def commit(self, result: dict) -> None:
        """The new result.json and ase.png (and the staged frames) in place of the old
        ones, signals held until they are (and then raised, unless the result is of an
        interrupted run: a second signal asks for what is under way); an OSError (the
        folder gone, the disk full) as a ValueError naming the path."""
        with held_signals(raise_after=result.get("status") != "interrupted"):
            staging = self.output / f".staging-{os.getpid()}"
            try:
                staging.mkdir(exist_ok=True)
                write_json_atomically(staging / "result.json", result)
                plot_ase(result, staging / "ase.png")
                for name in OUTPUTS:  # the new set is complete: swap it in
                    os.replace(staging / name, self.output / name)
                self.committed = True
                if self.staged_frames is not None:
                    for old in Path(self.debug_frames).glob("frame_*.png"):
                        old.unlink()
                    for new in sorted(self.staged_frames.glob("frame_*.png")):
                        os.replace(new, Path(self.debug_frames) / new.name)
            except OSError as error:
                where = error.filename or self.output
                raise ValueError(f"cannot write the results to {where}: "
                                 f"{error.strerror or error}") from None
            finally:
                shutil.rmtree(staging, ignore_errors=True)
