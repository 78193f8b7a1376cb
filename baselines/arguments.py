"""Argument types and output checks shared by the ``uav-land`` subcommands.

A subcommand checks its inputs before any work: a bad number is refused by argparse
(exit 2, ``uav-land <cmd>: error: ...``), and every output path is checked with
:func:`check_output_folder` / :func:`check_output_file` before the first episode, so that
hours of episodes are never lost to a folder that cannot be written at the end.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

#: Most episodes one ``evaluate`` (per scenario) or ``smoke`` run may ask for: far beyond
#: any useful run, and ``1e100`` fails here rather than as an OverflowError in range().
MAX_EPISODES = 1_000_000


def int_at_least(
    minimum: int, what: str, maximum: int | None = None
) -> Callable[[str], int]:
    """An argparse type: an integer in ``[minimum, maximum]``; ``2e5`` is accepted as RL Zoo
    writes it."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            try:
                number = float(text)
            except (ValueError, OverflowError):
                number = float("nan")
            if not number.is_integer():
                raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
            value = int(number)
        if value < minimum or (maximum is not None and value > maximum):
            # The text, not the value: int("1" + 400 * "0") has no short form.
            raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
        return value

    return parse


positive_int = int_at_least(1, "a positive integer")
non_negative_int = int_at_least(0, "an integer >= 0")
episode_count = int_at_least(1, f"a number of episodes in [1, {MAX_EPISODES:,}]",
                             maximum=MAX_EPISODES)


def check_file_stem(name: str, what: str = "name") -> str:
    """``name`` if it is a plain file name stem, which stays inside its output folder: no
    path separator, not ``.`` or ``..``, no NUL; else a ValueError."""
    separators = {"/", "\\", os.sep, os.altsep or "/"}
    if (not isinstance(name, str) or not name or name in (".", "..") or "\0" in name
            or any(sep in name for sep in separators)):
        raise ValueError(f"{what} must be a file name without a folder (no '/', '\\', "
                         f"'..'): the outputs go inside the output folder; got {name!r}")
    return name


def file_stem(text: str) -> str:
    """An argparse type: :func:`check_file_stem` (``--name``)."""
    try:
        return check_file_stem(text, "the name")
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def check_output_folder(folder: str | Path, what: str = "--out") -> Path:
    """``folder`` as a Path if it is, or can be made, a writable folder; else a ValueError
    that says why (a file in the way, no write permission). Creates nothing."""
    path = Path(folder)
    try:
        if path.exists():
            if not path.is_dir():
                raise ValueError(f"{what} {str(path)!r} exists and is not a folder")
            if not os.access(path, os.W_OK | os.X_OK):
                raise ValueError(f"{what} {str(path)!r} is not writable")
            return path
        ancestor = path.absolute().parent
        while not ancestor.exists():
            ancestor = ancestor.parent
    except OSError as error:  # e.g. a folder on the way that cannot be searched
        raise ValueError(f"{what} {str(path)!r} cannot be checked: {error}") from None
    if not ancestor.is_dir():
        raise ValueError(f"{what} {str(path)!r} cannot be created: {str(ancestor)!r} is a "
                         "file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {str(path)!r} cannot be created: {str(ancestor)!r} is not "
                         "writable")
    return path


def check_output_file(file: str | Path, what: str) -> Path:
    """``file`` as a Path if it can be written (created or replaced); else a ValueError."""
    path = Path(file)
    check_output_folder(path.parent, f"the folder of {what} {str(path)!r}:")
    if path.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{what} {str(path)!r} is not writable")
    return path


#: What ``--policy ppo:PATH`` loads runs code: say so wherever it is offered.
PPO_TRUST_NOTE = ("a model folder is code: model.zip holds Python pickles (so does the "
                  "vecnormalize.pkl of a model saved without vecnormalize.npz), and loading "
                  "them can run any command; load only models you trust")
