"""The configuration reference, generated from the config dataclasses, and ``uav-land config``.

Every key a scenario YAML or a dotted override may set is a leaf of
:class:`~uav_land_env.config.EnvConfig`: a field whose type is not itself a dataclass
(a dataclass-typed field is a section, walked recursively). For each key
:func:`config_keys` gives its type (from the annotation), its default (from ``EnvConfig()``,
the values a scenario file starts from) and its meaning, read from the owning class's
Google-style ``Attributes:`` docstring section or, failing that, from an inline ``#`` comment
after the field in the class source. Nothing is written by hand, so the reference cannot
drift from the code; ``tests/test_config_reference.py`` checks that ``configs/REFERENCE.md``
is the text generated here.

Command line::

    uav-land config                          # the reference (Markdown) on stdout
    uav-land config circle                   # the circle scenario's resolved values (YAML)
    uav-land config --write configs/REFERENCE.md

Example::

    from baselines.config_reference import config_keys, resolved_config_yaml
    next(k for k in config_keys() if k.key == "rover.speed_mps").type  # 'float'
    print(resolved_config_yaml("circle", {"rover.speed_mps": 2.0}))
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import io
import json
import re
import sys
import tokenize
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from baselines.arguments import check_output_file
from uav_land_env.config import EnvConfig, load_config

#: Where the committed reference lives, relative to the repository root.
REFERENCE_PATH = Path("configs") / "REFERENCE.md"

_ENTRY = re.compile(r"(\w+)(?:\s*\([^)]*\))?:\s*(.*)")


class ConfigKey(NamedTuple):
    """One leaf key of :class:`EnvConfig`.

    Attributes:
        key: dotted key, as an override takes it (``rover.speed_mps``).
        section: dotted name of the section that holds it (``""`` at the top level).
        type: the field's annotation, readable (``tuple[float, float] | None``).
        default: the value in ``EnvConfig()``, as plain data (tuples become lists).
        meaning: the field's documentation, one line (empty if the field has none).
    """

    key: str
    section: str
    type: str
    default: Any
    meaning: str


def config_keys(
    cls: type = EnvConfig, default: Any = None, prefix: str = ""
) -> Iterator[ConfigKey]:
    """Every leaf key of dataclass ``cls`` (default :class:`EnvConfig`), in field order.

    ``default`` is the instance whose values are reported (``cls()`` when omitted, so the
    tag model's fitted default factory is honoured); ``prefix`` is the dotted name of
    ``cls``'s section. Only constructor fields count (derived ones are not inputs).
    """
    instance = cls() if default is None else default
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        hint = hints[f.name]
        key = f"{prefix}{f.name}"
        value = getattr(instance, f.name)
        if dataclasses.is_dataclass(hint):
            yield from config_keys(hint, value, f"{key}.")
        else:
            yield ConfigKey(key, prefix.rstrip("."), type_name(hint), _plain(value),
                            field_meaning(cls, f.name))


def type_name(hint: Any) -> str:
    """A type annotation as it would be written: ``float``, ``tuple[float, ...] | None``."""
    if hint is type(None):
        return "None"
    if hint is Ellipsis:
        return "..."
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(type_name(arg) for arg in typing.get_args(hint))
    if origin is not None:
        args = ", ".join(type_name(arg) for arg in typing.get_args(hint))
        return f"{getattr(origin, '__name__', str(origin))}[{args}]"
    return getattr(hint, "__name__", str(hint))


def field_meaning(cls: type, name: str) -> str:
    """The documentation of field ``name`` of dataclass ``cls``, on one line.

    The first ``Attributes:`` entry for ``name`` along ``cls``'s method resolution order
    (a subclass may document inherited fields, or leave them to its base); failing that,
    the inline ``# comment`` on the field's line in the class that declares it; ``""``
    if there is neither.
    """
    bases = [klass for klass in cls.__mro__ if dataclasses.is_dataclass(klass)]
    for klass in bases:
        meaning = docstring_attributes(klass).get(name)
        if meaning:
            return meaning
    for klass in bases:
        if name in vars(klass).get("__annotations__", {}):
            return inline_comments(klass).get(name, "")
    return ""


@cache
def docstring_attributes(cls: type) -> dict[str, str]:
    """``{name: meaning}`` from the ``Attributes:`` section of ``cls``'s own docstring.

    Entries are ``name: text`` (or ``name (type): text``) at one indentation; deeper
    indented lines continue the entry before them and are joined with single spaces. The
    section ends at the first line indented no deeper than the ``Attributes:`` header.
    """
    doc = cls.__dict__.get("__doc__")
    if not doc:
        return {}
    lines = inspect.cleandoc(doc).splitlines()
    starts = [i for i, line in enumerate(lines) if line.strip() == "Attributes:"]
    if not starts:
        return {}
    header_indent = _indent(lines[starts[0]])
    entries: dict[str, list[str]] = {}
    entry_indent: int | None = None
    current: list[str] | None = None
    for line in lines[starts[0] + 1:]:
        if not line.strip():
            continue
        indent = _indent(line)
        if indent <= header_indent:
            break
        if entry_indent is None:
            entry_indent = indent
        match = _ENTRY.fullmatch(line.strip()) if indent == entry_indent else None
        if match:
            current = entries.setdefault(match.group(1), [])
            current.append(match.group(2))
        elif current is not None and indent > entry_indent:
            current.append(line.strip())
    return {name: " ".join(" ".join(parts).split()) for name, parts in entries.items()}


@cache
def inline_comments(cls: type) -> dict[str, str]:
    """``{name: comment}`` for fields of ``cls`` with a ``# comment`` on their line.

    Only lines of the class body that declare a field (``name: type ...``) count; the
    comment is found by tokenizing the source, so a ``#`` inside a string is no comment.
    """
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    fields = set(vars(cls).get("__annotations__", {}))
    declared: dict[int, str] = {}
    for number, line in enumerate(source.splitlines(), start=1):
        match = re.match(r"\s+(\w+)\s*:", line)
        if match and match.group(1) in fields:
            declared.setdefault(number, match.group(1))
    comments: dict[str, str] = {}
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(source).readline))
    except (tokenize.TokenError, SyntaxError):
        return {}
    for token in tokens:
        name = declared.get(token.start[0])
        if token.type == tokenize.COMMENT and name and name not in comments:
            comments[name] = token.string.lstrip("#").strip()
    return comments


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _plain(value: Any) -> Any:
    """``value`` as YAML-ready data: dataclasses as mappings, tuples as lists."""
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name))
                for f in dataclasses.fields(value) if f.init}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _default_text(value: Any) -> str:
    """A default as it would be written in YAML flow style: ``[2.0, 6.0]``, ``null``."""
    return json.dumps(value)


def _section_summary(section: str) -> str:
    """The first paragraph of the docstring of the dataclass that is ``section``."""
    if not section:
        return ""
    cls: Any = EnvConfig
    for part in section.split("."):
        cls = typing.get_type_hints(cls)[part]
    doc = inspect.cleandoc(cls.__dict__.get("__doc__") or "")
    return " ".join(doc.split("\n\n", 1)[0].split())


def config_reference_markdown() -> str:
    """The configuration reference: every key of :class:`EnvConfig` as Markdown.

    A short introduction (how to set keys, that every value is validated), then one
    ``### section`` per section, nested ones included (``sensors.gps``), each with a table
    ``| key | type | default | meaning |``. The defaults are those of ``EnvConfig()``.
    """
    out = [
        "# Configuration reference",
        "",
        "<!-- Generated from the config dataclasses by `uav-land config --write "
        "configs/REFERENCE.md`; do not edit by hand. -->",
        "",
        "Every key an environment takes, with its type, its default (the value a scenario "
        "file starts from) and its meaning. A scenario YAML (`configs/scenarios/*.yaml`) "
        "sets keys in nested sections:",
        "",
        "```yaml",
        "rover:",
        "  trajectory: circle",
        "  speed_mps: 2.0",
        "```",
        "",
        "and overrides set them by their dotted key on top of a scenario, "
        '`load_config("circle", {"rover.speed_mps": 2.0})` (or '
        '`gym.make("MovingPadLanding-v0", scenario="circle", overrides={...})`). Every '
        "value is validated when the configuration is loaded: an out-of-range value fails "
        "with an error naming the key, an unknown key with the closest valid names. Tuples "
        "are written as YAML lists; `null` is `None`. `uav-land config SCENARIO` prints a "
        "scenario's fully resolved values.",
    ]
    section: str | None = None
    for item in config_keys():
        if item.section != section:
            section = item.section
            title = f"`{section}`" if section else "Top level"
            out += ["", f"### {title}", ""]
            summary = _section_summary(section)
            if summary:
                out += [summary, ""]
            out += ["| key | type | default | meaning |", "| --- | --- | --- | --- |"]
        default = _cell(_default_text(item.default))
        out.append(f"| `{item.key}` | `{_cell(item.type)}` | `{default}` "
                   f"| {_cell(item.meaning)} |")
    return "\n".join(out) + "\n"


def resolved_config_yaml(scenario: str, overrides: Mapping[str, Any] | None = None) -> str:
    """The fully resolved values of ``scenario`` (with ``overrides``) as YAML.

    Headed by a comment line naming the scenario; raises ValueError for an unknown
    scenario or key, as :func:`~uav_land_env.config.load_config` does.
    """
    data = load_config(scenario, overrides).to_dict()
    header = f"# resolved configuration of scenario {scenario!s}"
    if overrides:
        header += " with overrides " + ", ".join(f"{k}={v!r}" for k, v in overrides.items())
    return header + "\n" + yaml.safe_dump(data, sort_keys=False)


def add_config_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-land config``."""
    parser.add_argument("scenario", nargs="?", metavar="SCENARIO",
                        help="print this scenario's resolved values as YAML (a name from "
                        "`uav-land scenarios` or a YAML path); without it, the reference")
    parser.add_argument("--write", metavar="PATH",
                        help="write the reference Markdown to PATH instead of printing it "
                        f"(the committed one is {REFERENCE_PATH.as_posix()})")
    return parser


def run_config(args: argparse.Namespace) -> int:
    """``uav-land config``: print the reference or a scenario's values; 2 on a bad scenario."""
    if args.scenario is not None:
        if args.write is not None:
            print("uav-land config: error: --write writes the reference; it takes no SCENARIO",
                  file=sys.stderr)
            return 2
        try:
            text = resolved_config_yaml(args.scenario)
        except (ValueError, TypeError) as error:
            print(f"uav-land config: error: {' '.join(str(error).split())}", file=sys.stderr)
            return 2
        print(text, end="")
        return 0
    text = config_reference_markdown()
    if args.write is None:
        print(text, end="")
        return 0
    try:
        path = check_output_file(args.write, "--write")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except (ValueError, OSError) as error:
        print(f"uav-land config: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry with the semantics of ``uav-land config``."""
    parser = argparse.ArgumentParser(
        prog="uav-land config",
        description="Print the configuration reference, or a scenario's resolved values.")
    return run_config(add_config_arguments(parser).parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
