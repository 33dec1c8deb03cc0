"""Output files that are whole or absent: written under a temporary name, renamed when done.

A full disk or an unwritable place is one WaisError naming the file, and nothing partial is
left behind to pass for a result (a JSON cut in half, a truncated PNG, a run's summary).
"""

import os
import shutil
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import Any

import yaml

from wais_ros.core.errors import WaisError


def output_dir(path: str | Path, what: str) -> Path:
    """``path`` as a directory for outputs (made if needed); WaisError if it cannot be."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WaisError(f"cannot write {what} into {path}: {exc.strerror or exc}") from None
    return path


def write_output(path: str | Path, write: Callable[[Path], object], what: str) -> None:
    """Call ``write(tmp)`` (what it returns is not used) and rename ``tmp`` to ``path``;
    WaisError (and no file) on failure.

    A device or pipe (``/dev/stdout``, ``/dev/full``) is written in place, not replaced.
    """
    path = Path(path)
    in_place = path.exists() and not path.is_file()
    target = path if in_place else path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        write(target)
        if not in_place:
            os.replace(target, path)
    except OSError as exc:
        if not in_place:  # (one inside a file was never made: nothing to remove)
            with suppress(FileNotFoundError, NotADirectoryError):
                target.unlink()
        raise WaisError(f"cannot write {what} {path}: {exc.strerror or exc}") from None


def write_text_output(path: str | Path, text: str, what: str) -> None:
    """:func:`write_output` of a text."""
    write_output(path, lambda target: target.write_text(text), what)


class _NoAliases(yaml.SafeDumper):
    """Values written out where they repeat (``anchors`` of two nodes): rcl's YAML parser
    refuses aliases, and the nodes would not start."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def write_params_output(recording: Path, path: Path, head: str, params: dict[str, Any]) -> None:
    """Write the params file a recording needs (``head`` comments, then the YAML) whole or not
    at all; when it cannot be, the recording goes too (without its anchors or radio it would
    pass for complete) and a WaisError says why."""
    text = head + yaml.dump(params, Dumper=_NoAliases, sort_keys=False, default_flow_style=None)
    try:
        write_text_output(path, text, "params file")
    except WaisError:
        if recording.is_dir():
            shutil.rmtree(recording, ignore_errors=True)
        else:
            recording.unlink(missing_ok=True)
        raise
