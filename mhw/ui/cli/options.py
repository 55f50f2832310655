"""The command line's options: the parser, the flags of the tasks' parameters, the other flags' values.

Every value is checked when it is parsed, in its flag's own words (argparse prefixes each
message with "argument --flag:"; :class:`Parser` prints it as one line). A task's parameters
become flags through :func:`add_params`, read by their :class:`mhw.apps.params.Kind`, and come
back as the task's Python values through :func:`param_values`.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Iterable
from typing import NoReturn

from mhw._sizes import parse_size
from mhw.apps.params import POSITIVE, Kind
from mhw.apps.tasks import PARAMS, Param

__all__ = ["Parser", "join_option_values", "add_params", "param_values", "camera_options", "force_option",
           "cache_options", "operator_options", "positive", "count", "subdivisions", "axis", "memory",
           "MAX_SUBDIVISIONS"]


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``mhw: error: ...`` and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"mhw: error: {message} (see {self.prog} --help)\n")


def _type(kind: Kind, name: str) -> Callable[[str], object]:
    """``kind.parse`` as argparse's type: its message in the flag's words."""

    def read(text: str) -> object:
        try:
            return kind.parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    read.__name__ = name
    return read


def _integer(text: str, low: int, what: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}") from None
    if n < low:
        raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}")
    return n


positive = _type(POSITIVE, "positive")
positive_int = _type(PARAMS["k"].kind, "positive integer")


def count(text: str) -> int:
    return _integer(text, 0, "an integer >= 0")


#: The demo's finest icosphere: 163,842 vertices (each subdivision has 4x the vertices of the last).
MAX_SUBDIVISIONS = 7


def subdivisions(text: str) -> int:
    what = (f"an integer >= 2 and <= {MAX_SUBDIVISIONS} (2: 162 vertices, the demo's 49 eigenpairs need them; "
            f"{MAX_SUBDIVISIONS}: {10 * 4 ** MAX_SUBDIVISIONS + 2:,}; each step 4x as many)")
    n = _integer(text, 2, what)
    if n > MAX_SUBDIVISIONS:
        raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}")
    return n


def axis(text: str) -> str:
    name = text.strip().lower()
    if name.lstrip("+-") not in ("x", "y", "z") or len(name) - len(name.lstrip("+-")) > 1:
        raise argparse.ArgumentTypeError(f"takes an axis: x, y or z with an optional sign (-y, +z), got {text!r}")
    return name


def memory(text: str) -> str:
    if text.strip().lower() == "auto":
        return "auto"
    try:  # the one reader of sizes (mhw._sizes.parse_size), with a unit: "4" is a slip
        value = parse_size(text, "it", unit=True, error=argparse.ArgumentTypeError)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"takes a size with a unit, e.g. 4GB, 512MB or 2GiB; got {text!r}") \
            from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"takes a size > 0, e.g. 4GB; got {text!r}")
    return text.strip()


#: A value that argparse would take for an option: a negative number (-10,40 or -.5) or a signed axis.
_LOOKS_LIKE_A_VALUE = r"-(?:\d|\.\d|inf|nan|[xyz]$)"


def join_option_values(argv: list[str], parser: argparse.ArgumentParser) -> list[str]:
    """``--scales -10,40`` as ``--scales=-10,40``, ``--front -y`` as ``--front=-y``.

    argparse reads a word that starts with '-' after an option as another option ("expected
    one argument"), so a value written as README writes it would never reach its check.
    """
    takes_value: set[str] = set()
    parsers = [parser]
    while parsers:
        p = parsers.pop()
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                parsers.extend(action.choices.values())
            elif action.option_strings and action.nargs is None and action.const is None:
                takes_value.update(action.option_strings)
    out = []
    i = 0
    while i < len(argv):
        word = argv[i]
        if word in takes_value and i + 1 < len(argv) and re.match(_LOOKS_LIKE_A_VALUE, argv[i + 1], re.I):
            out.append(f"{word}={argv[i + 1]}")
            i += 2
            continue
        out.append(word)
        i += 1
    return out


# -- the tasks' parameters as flags ------------------------------------------------------


def cache_options(s: argparse._ActionsContainer) -> None:
    s.add_argument("--no-cache", action="store_true", help="do not use the spectral cache")
    s.add_argument("--cache-dir", help="cache folder (default: MHW_CACHE_DIR or the user cache)")


def _add(s: argparse._ActionsContainer, p: Param, help: str | None = None) -> None:
    text = p.help if help is None else help
    if p.cli == "switch":
        s.add_argument(p.option, dest=p.name, action="store_true", help=text)
    elif p.cli == "float32":
        s.add_argument("--float32", action="store_true", help=text)
    elif p.cli == "cache":
        cache_options(s)
    elif p.kind.choices:
        s.add_argument(p.option, dest=p.name, default=p.default, choices=p.kind.choices, help=text)
    else:
        s.add_argument(p.option, dest=p.name, type=_type(p.kind, p.name), default=p.default,
                       metavar=p.kind.metavar, help=text)


def add_params(s: argparse.ArgumentParser, names: Iterable[str], helps: dict[str, str] | None = None) -> None:
    """The flags of the parameters ``names`` (of :data:`mhw.apps.tasks.PARAMS`); a group of which
    exactly one is given (the filters) as mutually exclusive flags. ``helps`` overrides help texts."""
    helps = helps or {}
    groups: dict[str, argparse._MutuallyExclusiveGroup] = {}
    for name in names:
        p = PARAMS[name]
        where: argparse._ActionsContainer = s
        if p.group is not None:
            if p.group not in groups:
                groups[p.group] = s.add_argument_group(f"{p.group}s (choose one)").add_mutually_exclusive_group()
            where = groups[p.group]
        _add(where, p, helps.get(name))


def param_values(args: argparse.Namespace, names: Iterable[str]) -> dict[str, object]:
    """The Python values of the parameters ``names`` as the command line was given them."""
    values: dict[str, object] = {}
    for name in names:
        p = PARAMS[name]
        if p.cli == "float32":
            values[name] = "float32" if args.float32 else "float64"
        elif p.cli == "cache":
            values[name] = False if args.no_cache else (args.cache_dir or True)
        else:
            values[name] = getattr(args, name)
    return values


def operator_options(s: argparse.ArgumentParser) -> None:
    add_params(s, ("laplacian", "clean"))


def camera_options(s: argparse.ArgumentParser) -> None:
    s.add_argument("--up", type=axis, default=None,
                   help="the axis that points up on screen: x, y, z, -z, ... (default: y, or z when "
                        "--front is along y)")
    s.add_argument("--front", type=axis, default=None,
                   help="the axis that faces the viewer, not along --up (default: the side across --up "
                        "that shows the most of the shape)")


def force_option(s: argparse.ArgumentParser) -> None:
    s.add_argument("--force", action="store_true",
                   help="replace output files that exist (an input file is never replaced)")
