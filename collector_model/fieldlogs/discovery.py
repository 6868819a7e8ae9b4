"""Finding the logs of an archive (directories, ``**`` patterns, files) and matching their paths to a template.

Directories are searched following symlinks, each directory once (by device and inode), so a
symlink loop ends the search of that branch instead of repeating it without end. Patterns and
path templates are matched one path component at a time, with ``**`` spans tried from memoised
positions: time grows with (template components) x (path components)², never exponentially with the
number of ``**``.
"""

from __future__ import annotations

import contextlib
import fnmatch
import os
import re
from pathlib import Path

from collector_model.errors import InputError
from collector_model.fieldlogs.layout import LOG_FORMATS

#: Stands for a ``**`` component in a compiled pattern.
ANY_DEPTH = None


def _is_glob(text):
    return any(ch in text for ch in "*?[")


def _match_parts(patterns, parts, hidden_ok=True, starts=(0,)):
    """Group names matched by ``patterns`` (regexes, or ANY_DEPTH) against ``parts[s:]`` from the first
    start ``s`` of ``starts`` that fits, or None.

    ``**`` takes as many components as it can (as a greedy regular expression would); failed
    positions are remembered, so each (pattern, component) pair is tried once.
    """
    n, m = len(patterns), len(parts)
    failed = set()

    def fits(i, j):
        if i == n:
            return {} if j == m else None
        if (i, j) in failed:
            return None
        pattern = patterns[i]
        if pattern is ANY_DEPTH:
            stop = j
            while stop < m and (hidden_ok or not parts[stop].startswith(".")):
                stop += 1
            for k in range(stop, j - 1, -1):
                found = fits(i + 1, k)
                if found is not None:
                    return found
        elif j < m:
            hit = pattern.fullmatch(parts[j])
            if hit is not None:
                found = fits(i + 1, j + 1)
                if found is not None:
                    return {**hit.groupdict(), **found}
        failed.add((i, j))
        return None

    for start in starts:
        found = fits(0, start)
        if found is not None:
            return found
    return None


def _walk(root, skip=frozenset(), depth=None, prune_hidden=True):
    """``(path, parts below root)`` of every entry that is not a directory, in ``os.walk`` order.

    Symlinked directories are followed, each directory searched once; directories in ``skip``
    (resolved paths) and, with ``prune_hidden``, hidden ones are not entered; ``depth`` limits the
    number of components below ``root``.
    """
    visited = set()
    stack = [(Path(root), ())]
    while stack:
        directory, rel = stack.pop()
        try:
            st = os.stat(directory)
            entries = sorted(os.scandir(directory), key=lambda e: e.name)
        except OSError:  # unreadable or vanished: nothing to find there
            continue
        if (st.st_dev, st.st_ino) in visited:  # a symlink loop, or a directory reached twice
            continue
        visited.add((st.st_dev, st.st_ino))
        subdirs = []
        for entry in entries:
            is_dir = False
            with contextlib.suppress(OSError):
                is_dir = entry.is_dir()
            if not is_dir:
                yield Path(directory, entry.name), (*rel, entry.name)
            elif not (prune_hidden and entry.name.startswith(".")) and (depth is None or len(rel) + 1 < depth):
                if Path(entry.path).resolve() not in skip:
                    subdirs.append((Path(directory, entry.name), (*rel, entry.name)))
        stack.extend(reversed(subdirs))


def _glob_root(pattern):
    parts = Path(pattern).parts
    n = next(i for i, part in enumerate(parts) if _is_glob(part))
    return Path(*parts[:n]) if n else Path(".")


def glob_logs(pattern, skip=frozenset()):
    """Paths matching a glob pattern (``**`` any number of directories), sorted, as :func:`glob.glob` gives them.

    As in :mod:`glob`, wildcards do not match names starting with ``.`` unless the pattern's
    component does; unlike it, a symlink loop is searched once.
    """
    root = _glob_root(pattern)
    rest = Path(pattern).parts[len(root.parts):]
    # a wildcard component matches a hidden name only when it starts with '.' itself, as in glob
    compiled = [ANY_DEPTH if p == "**" else re.compile(("" if p.startswith(".") else r"(?!\.)") + fnmatch.translate(p))
                for p in rest]
    depth = None if ANY_DEPTH in compiled else len(compiled)
    hidden_named = any(p.startswith(".") for p in rest)
    found = [path for path, rel in _walk(root, skip, depth, prune_hidden=not hidden_named)
             if _match_parts(compiled, rel, hidden_ok=False) is not None]
    return sorted(found, key=str)


def discover_logs(inputs, exclude=(), roots=False):
    """Log files of files, directories (recursive) and glob patterns (``**`` recursive), in order, once each.

    Parameters
    ----------
    inputs : sequence of str or pathlib.Path
        Files are taken as given (a missing, unknown or not regular file is refused later, with its
        reason); directories give every entry under them whose name ends in a log format
        (:data:`~collector_model.fieldlogs.layout.LOG_FORMATS`), hidden ones excepted;
        patterns give the matching log files. Symlinked directories are followed, each once.
    exclude : sequence of path
        Directories never searched (the cache directory).
    roots : bool, default False
        Also return the root of each path: the directory given, a pattern's directory part, or
        a file's directory.

    Returns
    -------
    list of str, or list of (str, str)
        Paths as found (relative when the input was), sorted within each input.

    Raises
    ------
    InputError
        When a directory or pattern yields no log file, or nothing is given.
    """
    skip = frozenset(Path(p).resolve() for p in exclude if p)
    out, seen = [], set()
    is_log = lambda p: Path(p).suffix.lower() in LOG_FORMATS  # noqa: E731
    for item in inputs:
        text = str(item)
        if _is_glob(text):
            paths = [p for p in glob_logs(text, skip) if is_log(p)]
            what, root = f"no log file matches '{text}'", _glob_root(text)
        elif Path(text).is_dir():
            paths = [p for p, rel in _walk(text, skip) if not rel[-1].startswith(".") and is_log(p)]
            what, root = f"no log file under the directory '{text}'", Path(text)
        else:
            paths, what, root = [Path(text)], "", Path(text).parent
        if not paths:
            raise InputError(what, expected=f"files ending in {', '.join(LOG_FORMATS)}")
        for p in paths:
            key = p.resolve()
            if key not in seen:
                seen.add(key)
                out.append((str(p), str(root)) if roots else str(p))
    if not out:
        raise InputError("no log given", expected="log files, directories or glob patterns")
    return out


class PathTemplate:
    """Group names taken from a log's path: ``{machine}/{date}/*.csv`` matches ``.../M1/2024-06-01/a.csv``.

    ``{name}`` is one path component or part of one (it becomes the column ``name``; ``field``
    replaces the field label), ``*`` and ``?`` match within a component, a ``**`` component any
    number of components. The template matches the path below its root (the directory searched)
    or, failing that, the end of the path. Matching takes time proportional to the template's
    components times the square of the path's, whatever the number of ``**``.

    Parameters
    ----------
    template : str
        The template, ``/``-separated.
    """

    def __init__(self, template):
        self.template = str(template)
        names, patterns = [], []
        for component in (c for c in self.template.replace("\\", "/").split("/") if c):
            if component == "**":
                patterns.append(ANY_DEPTH)
                continue
            body = []
            for token in re.split(r"(\{[^{}]*\}|\*+|\?)", component):
                if token.startswith("{"):
                    name = token[1:-1]
                    if not name.isidentifier() or name in names:
                        raise InputError(f"--group-by-path {self.template!r}: '{token}' is not a new group name",
                                         expected="{machine}, {field}, {date} or another name, each once")
                    names.append(name)
                    body.append(f"(?P<{name}>.+)")
                elif token.startswith("*"):
                    body.append(".*")
                else:
                    body.append("." if token == "?" else re.escape(token))
            patterns.append(re.compile("".join(body), re.DOTALL))
        if not names:
            raise InputError(f"--group-by-path {self.template!r} names no group",
                             expected="a template such as '{machine}/{date}/*.csv'")
        self.names = tuple(names)
        self._patterns = patterns

    def match(self, path, root=None):
        """``{name: text}`` of a path (below ``root`` when given), or None when it does not fit the template."""
        path = Path(str(path))
        if root is not None:
            with contextlib.suppress(ValueError):
                found = _match_parts(self._patterns, _components(path.relative_to(root)))
                if found is not None:
                    return found
        parts = _components(path)
        return _match_parts(self._patterns, parts, starts=range(len(parts) + 1))


def _components(path):
    return [c for c in Path(path).as_posix().split("/") if c and c != "."]
