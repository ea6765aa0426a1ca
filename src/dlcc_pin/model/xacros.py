"""A xacro description expanded to URDF text, with its arguments and the ROS packages it names.

The processor is ROS's own ``xacro`` (PyPI ``xacro``, one dependency: PyYAML). Outside ROS its
``$(find pkg)`` needs ament; :class:`packages.Packages` answers it instead, for the length of one
expansion. Every ``package://pkg/...`` path of a package found is written out as the file's
absolute path (a package's folder need not be named after it), the others are kept for
``package_dirs``.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import itertools
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from xml.parsers.expat import ExpatError

import xacro
from xacro import substitution_args

from ..errors import RobotFileError
from . import bounded
from .packages import Packages

SUFFIXES = (".xacro",)  # robot.urdf.xacro, robot.xacro
DECLARED = re.compile(r"<xacro:arg\s[^>]*name\s*=\s*[\"']([^\"']+)[\"']")
OLD_PROPERTY = re.compile(r"<property\s")
OLD_TAGS = ("property", "macro", "include", "arg")  # xacro's tags once read without "xacro:"
MAX_EXPANDED_CHARS = 64 * 2**20  # as a URDF file (urdf.MAX_URDF_BYTES): the largest are a few MB
EXPANSION_CPU_SECONDS = 10  # the bounds of an expansion (:mod:`bounded`): a published xacro
EXPANSION_MEMORY = 2 * 2**30  # expands in well under a second and a few MB (bytes)
EXPANSION_WALL_SECONDS = 60  # an include that blocks (a FIFO) or a loaded machine
EXPANSIONS_KEPT = 8
_KEPT: dict = {}  # (path, arguments, package folders) -> (_stamps, what _processed returns,
# the path as its caller named it)
SOURCES_READ = 500  # xacro files searched for <xacro:arg> s and the old <property> tag
PACKAGE_URI = re.compile(r"package://([^/\"'\s<>]+)/")


def is_xacro(path: Path) -> bool:
    return path.suffix in SUFFIXES


def expand(path: Path, args: Mapping[str, object] | None, packages: Packages) -> str:
    """The URDF text of the xacro file ``path`` with ``args`` (name -> value: str, number or
    bool) for its ``<xacro:arg>`` s, ``$(find pkg)`` from ``packages``; expanded in a child
    process with the bounds of :mod:`bounded` (EXPANSION_CPU_SECONDS, EXPANSION_MEMORY,
    EXPANSION_WALL_SECONDS), its text at most MAX_EXPANDED_CHARS.

    Raises RobotFileError naming the file, the problem and the fix (an argument it does not
    declare, a package not found, the old ``<property>`` tag, invalid XML, a bound passed, any
    xacro error).
    """
    done = _processed(path, {str(k): _text(v) for k, v in (args or {}).items()}, packages)
    lines = [line.strip() for line in done["said"].splitlines() if line.strip()]
    if lines:
        warnings.warn(f"{path}: xacro says: {'; '.join(lines)}", UserWarning, stacklevel=3)
    return done["text"]


def included(path: Path, args: Mapping[str, object] | None, packages: Packages) -> list[Path]:
    """The files the expansion of ``path`` reads besides it (its includes, as xacro lists
    them), absolute."""
    done = _processed(path, {str(k): _text(v) for k, v in (args or {}).items()}, packages)
    return [Path(f).resolve() for f in done["files"]]


def _processed(path: Path, mappings: dict, packages: Packages) -> dict:
    """{"text": the URDF text, "said": what xacro printed, "files": the files it included} of
    ``path``, expanded in a bounded child process (the last EXPANSIONS_KEPT kept while the files
    it read hold what they held: a command reads its xacro more than once); raises RobotFileError."""
    key = (str(path.resolve()), tuple(sorted(mappings.items())), *(tuple(map(str, where)) for
                                                                    where in (packages.dirs,
                                                                              packages.ros_path)),
           str(packages.near))
    kept = _KEPT.get(key)
    if kept is None or kept[0] != _stamps(path, kept[1]):
        try:
            done = bounded.run(lambda: _expanded(path, mappings, packages),
                               EXPANSION_CPU_SECONDS, EXPANSION_MEMORY, EXPANSION_WALL_SECONDS)
        except bounded.Unfinished as exc:
            done = {"refused": f"{path}: xacro could not expand it: {exc} (the bound on a "
                    "xacro's expansion; are its expressions meant to compute that much?)"}
        _KEPT.pop(key, None)
        _KEPT[key] = kept = (_stamps(path, done), done, str(path))
        while len(_KEPT) > EXPANSIONS_KEPT:
            _KEPT.pop(next(iter(_KEPT)))
    _, done, named = kept
    if "refused" in done:  # named as this caller names the file
        raise RobotFileError(done["refused"].replace(named, str(path)))
    return done


def _stamps(path: Path, done: dict) -> tuple | None:
    """A digest of the contents of ``path`` and of each file ``done`` included (None: one is
    gone)."""
    try:
        return tuple(hashlib.sha256(Path(f).read_bytes()).digest() for f in [path, *done.get(
            "files", [])])
    except OSError:
        return None


def _expanded(path: Path, mappings: dict, packages: Packages) -> dict:
    """What :func:`_processed` returns, or {"refused": why}: run in the child process."""
    said = io.StringIO()
    saved = substitution_args._eval_find
    substitution_args._eval_find = lambda name: str(packages.find(name))
    try:
        with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
            doc = xacro.process_file(str(path), mappings=mappings)
        _check_args(path, mappings, _sources(path, packages))
        _check_old_tags(path, doc)
    except RobotFileError as exc:
        return {"refused": str(exc)}
    except Exception as exc:  # xacro raises XacroException, RuntimeError, ExpatError, NameError
        return {"refused": _explained(path, exc, _sources(path, packages), said.getvalue())}
    finally:
        substitution_args._eval_find = saved
    for node in list(doc.childNodes):  # xacro's banner names the path as it was given
        if node.nodeType == node.COMMENT_NODE:
            doc.removeChild(node)
    text = _packages_resolved(doc.toxml(), packages)
    if len(text) > MAX_EXPANDED_CHARS:
        return {"refused": f"{path}: its expansion is {len(text):,} characters, past the bound of "
                f"{MAX_EXPANDED_CHARS:,} ({MAX_EXPANDED_CHARS / 2**20:g} Mi, more than any URDF); "
                "are its properties or macros meant to grow so?"}
    return {"text": text, "said": said.getvalue(),
            "files": list(dict.fromkeys(xacro.all_includes))}


def _check_old_tags(path: Path, doc) -> None:
    """Refuse xacro's old tags without the namespace (``<property>``, ``<macro>``,
    ``<include>``, ``<arg>``; not inside ``<gazebo>``): current xacro leaves them in the URDF as
    they are, unread."""
    for tag in OLD_TAGS:
        found = [e for e in doc.getElementsByTagName(tag) if not _in_gazebo(e)]
        if found:
            name = found[0].getAttribute("name") or found[0].getAttribute("filename")
            raise RobotFileError(
                f"{path}: <{tag}{f' {name!r}' if name else ''}> is xacro's old tag, which "
                f"current xacro no longer reads (it would be left in the URDF, unread); rename "
                f"each <{tag} ...> to <xacro:{tag} ...>")


def _in_gazebo(element) -> bool:
    """Inside a <gazebo> element (a simulator's own settings, any tag names)."""
    node = element.parentNode
    while node is not None and node.nodeType == node.ELEMENT_NODE:
        if node.tagName == "gazebo":
            return True
        node = node.parentNode
    return False


def _text(value: object) -> str:
    """A xacro argument's text (TOML's true -> "true", as xacro's boolean tests read it)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _check_args(path: Path, given: Mapping[str, str], files: list[Path]) -> None:
    """Each given argument is one a ``<xacro:arg>`` of ``files`` declares (xacro ignores the
    others: a misspelt name would change nothing, silently)."""
    declared = set()
    for file in files:
        with contextlib.suppress(OSError):
            declared |= set(DECLARED.findall(file.read_text(errors="replace")))
    unknown = sorted(set(given) - declared)
    if unknown:
        raise RobotFileError(f"{path}: xacro argument '{unknown[0]}' is not one it declares "
                             f"(<xacro:arg>: {', '.join(sorted(declared)) or 'none'}); give one "
                             "of those")


def _sources(path: Path, packages: Packages) -> list[Path]:
    """The xacro files an expansion may have read (xacro keeps no list of its includes):
    ``path``, those beside it, those in the packages found (at most SOURCES_READ)."""
    found = [path, *sorted(path.parent.glob("*.xacro")),
             *(f for folder in packages.found.values()
               for f in itertools.islice(folder.rglob("*.xacro"), SOURCES_READ))]
    return list(dict.fromkeys(found))[:SOURCES_READ]


def _explained(path: Path, exc: Exception, includes: list[Path], said: str) -> str:
    """The refusal of a xacro file that would not expand: what went wrong, and the fix."""
    if isinstance(getattr(exc, "exc", None), RobotFileError):  # a package not found
        return f"{path}: {exc.exc}"
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, ExpatError):
        stack = [f for f in (xacro.filestack or []) if f is not None]
        inner = stack[-1] if stack and Path(stack[-1]).resolve() != path.resolve() else None
        return (f"{path}: the file it includes, {inner}, is not valid XML: {text}" if inner else
                f"{path} is not valid XML: {text}")
    old = [f for f in includes if _has_old_property(f)] if "is not defined" in text else []
    if old:  # a property the old tag defines is read as an unknown name
        return (f"{path}: xacro could not expand it ({text}): {old[0]} uses the old <property> "
                "tag, which current xacro no longer reads; rename each <property ...> to "
                "<xacro:property ...> in that file")
    if "Undefined substitution argument" in text:
        return (f"{path}: xacro could not expand it ({text}): an argument without a default "
                "needs a value; give it in xacro_args = { name = value }")
    where = said.strip().splitlines()
    return (f"{path}: xacro could not expand it: {text}"
            + (f" ({'; '.join(where[-2:])})" if where else ""))


def _has_old_property(file: Path) -> bool:
    try:
        return bool(OLD_PROPERTY.search(file.read_text(errors="replace")))
    except OSError:
        return False


def _packages_resolved(text: str, packages: Packages) -> str:
    """``package://pkg/`` written as the found package's folder (kept when not found)."""

    def resolved(match: re.Match) -> str:
        try:
            return f"{packages.find(match.group(1)).as_posix()}/"
        except RobotFileError:
            return match.group(0)

    return PACKAGE_URI.sub(resolved, text)
