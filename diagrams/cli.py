"""What the command-line scripts share."""

import argparse
import math
import tempfile
from pathlib import Path


class OneLineErrorParser(argparse.ArgumentParser):
    """argparse that reports bad input as one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def count(minimum: int = 0):
    """argparse type: a whole number >= ``minimum`` (the message names the bound)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    return parse


def finite(text: str) -> float:
    """argparse type: a finite number (not nan, not inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def path_text(text: str) -> Path:
    """argparse type: a non-empty path (an empty one would silently mean '.')."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return Path(text)


def writable_directory(path: Path, flag: str) -> Path:
    """Create ``path`` (and parents) if needed and prove it writable, before a run: a
    ValueError naming ``flag`` otherwise."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as error:
        raise ValueError(f"{flag} {path}: cannot write there "
                         f"({error.strerror or error})") from None
    return path


def writable_file(path: Path, flag: str) -> Path:
    """The file ``path`` can be written (its folder is writable, it is not a folder)."""
    if path.is_dir():
        raise ValueError(f"{flag} {path} must name a file, not a directory")
    writable_directory(path.parent if str(path.parent) else Path("."), flag)
    return path
