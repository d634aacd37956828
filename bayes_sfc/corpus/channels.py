"""Channel maps: which motion channel belongs to which face group.

A *channel map* assigns the channel names of a motion file to groups:

``head``
    head rotations (degrees, unbounded);
``gaze``
    eye direction (blendshapes such as ARKit ``eyeLook*``);
``eyelids``
    the blink channels (ARKit ``eyeBlinkLeft``/``eyeBlinkRight``) -- kept out of
    ``upper`` because blinks are detected, removed and re-inserted separately;
``upper``
    the rest of the upper face (brows, squint, eye widening, cheek raiser);
``lower``
    the lower face (jaw, mouth, lips, smile, nose wrinkle ...).

A map may define further groups (the FACEGOOD map has ``interior``: tongue and
teeth controls).  Every channel is in at most one group.  Each group has a valid
range (``[0, 1]`` for blendshape weights; ``(-inf, inf)`` for head rotations).

Shipped maps live in ``bayes_sfc/data/channel_maps/<name>.json``: ``arkit``
(the embedded corpus's ARKit names) and ``facegood`` (the 116 FACEGOOD rig
controls).  A user map is a JSON file of the same schema::

    {"schema": "bayes_sfc.channel_map", "schema_version": 1, "name": "mine",
     "groups": {"head": [...], "gaze": [...], "eyelids": [...], "upper": [...], "lower": [...]},
     "ranges": {"head": [null, null], "upper": [0, 1], ...},
     "notes": ["free text", ...]}

``null`` in a range means unbounded; a group without a range gets ``[0, 1]``
unless it is ``head`` (unbounded).  ``schema`` and ``notes``, ``units``,
``description``, ``source`` are optional.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import NamedTuple

from ..errors import InputError

__all__ = ["SCHEMA", "SCHEMA_VERSION", "STANDARD_GROUPS", "SHIPPED_MAPS", "ChannelMap", "load_channel_map",
           "channel_map_from_dict", "assign", "detect_channel_map", "coverage"]

SCHEMA = "bayes_sfc.channel_map"
SCHEMA_VERSION = 1
#: Groups every map has (possibly empty), in this order.
STANDARD_GROUPS = ("head", "gaze", "eyelids", "upper", "lower")
#: Names of the maps shipped in ``bayes_sfc/data/channel_maps``.
SHIPPED_MAPS = ("arkit", "facegood")
#: How many unknown names an error message lists.
_SHOW = 5


class ChannelMap(NamedTuple):
    """A channel map (see the module docstring).

    Attributes
    ----------
    name : str
    groups : dict[str, tuple[str, ...]]
        group -> channel names; the :data:`STANDARD_GROUPS` first (present even when empty).
    ranges : dict[str, tuple[float, float]]
        group -> (low, high) valid range; ``-inf``/``inf`` when unbounded.
    notes : tuple[str, ...]
        Free-text remarks (e.g. ambiguous classifications).
    source : str
        Where the map came from (``"shipped:<name>"`` or the file path).
    """

    name: str
    groups: dict
    ranges: dict
    notes: tuple = ()
    source: str = ""

    def group_of(self) -> dict[str, str]:
        """channel -> group."""
        return {c: g for g, chans in self.groups.items() for c in chans}

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(c for chans in self.groups.values() for c in chans)


def _bad(path, problem: str):
    return InputError(path, f"malformed channel map: {problem}")


def channel_map_from_dict(d: dict, *, path=None, source: str = "") -> ChannelMap:
    """Validate a parsed channel-map JSON object and build a :class:`ChannelMap`.

    Raises
    ------
    InputError
        Naming ``path`` and what is wrong (wrong schema or version, missing or
        non-list groups, non-string or duplicate channels, bad ranges).
    """
    if not isinstance(d, dict):
        raise _bad(path, f"top level must be a JSON object, found {type(d).__name__}")
    if "schema" in d and d["schema"] != SCHEMA:
        raise _bad(path, f"schema is {d['schema']!r}, expected {SCHEMA!r}")
    if "schema_version" not in d:
        raise _bad(path, "no 'schema_version' field")
    if d["schema_version"] != SCHEMA_VERSION:
        raise _bad(path, f"schema_version {d['schema_version']!r} is not supported (this version reads "
                         f"{SCHEMA_VERSION})")
    name = d.get("name", Path(path).stem if path is not None else "unnamed")
    if not isinstance(name, str) or not name:
        raise _bad(path, "'name' must be a non-empty string")
    groups_in = d.get("groups")
    if not isinstance(groups_in, dict) or not groups_in:
        raise _bad(path, "'groups' must be an object mapping group names to lists of channel names")
    groups = _checked_groups(groups_in, path)
    ranges_in = d.get("ranges", {})
    ranges = _checked_ranges(ranges_in, groups, path)
    unknown_ranges = sorted(set(ranges_in) - set(groups))
    if unknown_ranges:
        raise _bad(path, f"ranges given for groups that do not exist: {', '.join(unknown_ranges)}")
    notes = d.get("notes", [])
    if isinstance(notes, str):
        notes = [notes]
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise _bad(path, "'notes' must be a string or a list of strings")
    return ChannelMap(name=name, groups=groups, ranges=ranges, notes=tuple(notes),
                      source=source or (str(path) if path is not None else ""))


def _checked_groups(groups_in: dict, path) -> dict[str, tuple]:
    """Group -> channel names (the standard groups first, empty unless given); each channel in one group."""
    seen: dict[str, str] = {}
    groups: dict[str, tuple] = {g: () for g in STANDARD_GROUPS}
    for g, chans in groups_in.items():
        if not isinstance(chans, list):
            raise _bad(path, f"group {g!r} must be a list of channel names")
        for c in chans:
            if not isinstance(c, str) or not c:
                raise _bad(path, f"group {g!r} holds a channel name that is not a non-empty string: {c!r}")
            if c in seen:
                raise _bad(path, f"channel {c!r} is in two groups ({seen[c]!r} and {g!r})"
                           if seen[c] != g else f"channel {c!r} is listed twice in group {g!r}")
            seen[c] = g
        groups[g] = tuple(chans)
    return groups


def _checked_ranges(ranges_in, groups: dict, path) -> dict[str, tuple]:
    """Group -> (low, high) value range (head: unbounded, others [0, 1] unless given)."""
    if not isinstance(ranges_in, dict):
        raise _bad(path, "'ranges' must be an object mapping group names to [low, high]")
    ranges: dict[str, tuple] = {}
    for g in groups:
        r = ranges_in.get(g, [None, None] if g == "head" else [0.0, 1.0])
        if not (isinstance(r, list) and len(r) == 2
                and all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in r)):
            raise _bad(path, f"range of group {g!r} must be [low, high] with numbers or null, found {r!r}")
        lo = -math.inf if r[0] is None else float(r[0])
        hi = math.inf if r[1] is None else float(r[1])
        if not lo < hi:
            raise _bad(path, f"range of group {g!r} is empty ({lo} .. {hi})")
        ranges[g] = (lo, hi)
    return ranges


def _shipped_text(name: str) -> str:
    return resources.files("bayes_sfc").joinpath("data", "channel_maps", f"{name}.json").read_text(encoding="utf-8")


_CACHE: dict[str, ChannelMap] = {}


def load_channel_map(name_or_path) -> ChannelMap:
    """A shipped map by name (``"arkit"``, ``"facegood"``) or a user JSON file.

    A :class:`ChannelMap` passes through unchanged.  A string that is a shipped
    name wins over a file of that name in the working folder; anything else is
    read as a path.

    Raises
    ------
    InputError
        The file does not exist, is not JSON, or does not follow the schema.
    """
    if isinstance(name_or_path, ChannelMap):
        return name_or_path
    if isinstance(name_or_path, str) and name_or_path in SHIPPED_MAPS:
        if name_or_path not in _CACHE:
            d = json.loads(_shipped_text(name_or_path))
            _CACHE[name_or_path] = channel_map_from_dict(d, path=f"<shipped {name_or_path}.json>",
                                                         source=f"shipped:{name_or_path}")
        return _CACHE[name_or_path]
    path = Path(name_or_path)
    if not path.is_file():
        raise InputError(path, f"channel map not found (shipped maps: {', '.join(SHIPPED_MAPS)})")
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise InputError(path, f"channel map is not UTF-8 text (byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise InputError(path, f"channel map is not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
    return channel_map_from_dict(d, path=path)


def _unknown_message(unknown: list[str], cmap: ChannelMap) -> str:
    shown = ", ".join(repr(u) for u in unknown[:_SHOW])
    more = f", ... ({len(unknown)} in all)" if len(unknown) > _SHOW else ""
    return f"unknown channel names: {shown}{more} (not in channel map {cmap.name!r})"


def assign(channels, cmap, *, strict: bool = True, path=None) -> dict[str, list[int]]:
    """Indices of ``channels`` per group of ``cmap``.

    Parameters
    ----------
    channels : sequence of str
        Channel names in file order (without ``time``).
    cmap : ChannelMap or str or path
        The map (anything :func:`load_channel_map` accepts).
    strict : bool
        True (default): a channel that the map does not know raises.  False:
        unknown channels are ignored (they belong to no group).
    path : path, optional
        The file the channels come from, named in the error.

    Returns
    -------
    dict[str, list[int]]
        Every group of the map (standard groups included, possibly empty) ->
        column indices into ``channels``, in file order.

    Raises
    ------
    InputError
        ``path``: ``unknown channel names: 'a', 'b', ...`` (first few, and the count).
    """
    cmap = load_channel_map(cmap)
    where = cmap.group_of()
    out: dict[str, list[int]] = {g: [] for g in cmap.groups}
    unknown = []
    for i, c in enumerate(channels):
        g = where.get(c)
        if g is None:
            unknown.append(str(c))
        else:
            out[g].append(i)
    if unknown and strict:
        raise InputError(path, _unknown_message(unknown, cmap))
    return out


def coverage(channels, cmap) -> float:
    """Fraction of ``channels`` that ``cmap`` knows (0 for no channels)."""
    channels = list(channels)
    if not channels:
        return 0.0
    where = load_channel_map(cmap).group_of()
    return sum(c in where for c in channels) / len(channels)


def detect_channel_map(channels, *, path=None) -> ChannelMap:
    """The shipped map that knows the most of ``channels`` (ties: the first of :data:`SHIPPED_MAPS`).

    Raises
    ------
    InputError
        No shipped map knows any of the names.
    """
    channels = list(channels)
    best, best_n = None, 0
    for name in SHIPPED_MAPS:
        cm = load_channel_map(name)
        where = cm.group_of()
        n = sum(c in where for c in channels)
        if n > best_n:
            best, best_n = cm, n
    if best is None:
        shown = ", ".join(repr(c) for c in channels[:_SHOW])
        raise InputError(path, f"no shipped channel map ({', '.join(SHIPPED_MAPS)}) knows any of the channel "
                               f"names ({shown}{', ...' if len(channels) > _SHOW else ''}); pass a channel map file")
    return best
