"""The panel-slot registry: which garment panel plays which role (slot) for NSM.

A *slot* is a panel role with a fixed number of slot edges, so that PCA sees the same
`l × m × 2` layout every time; a *basic panel group* is a set of slots that appear
together. The data lives in `assets/panel_groups.json`; this module only reads it.
A slot edge may be a run of consecutive panel edges (a skirt side cut at the hip, a
flared leg, a hood neckline split): the registry lists the vertex id where each slot
edge starts.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .assets import REGISTRY_PATH
from .errors import ModelFileError, UnsupportedPanelError
from .lru import LRU
from .pattern.model import SewingPattern


@dataclass(frozen=True)
class SlotInfo:
    """One slot: its group, its number of slot edges and its left/right partner (if any)."""

    name: str
    group: str
    n_edges: int
    mirror: str | None = None


@dataclass(frozen=True)
class SlotAssignment:
    """A pattern panel mapped to a slot; `runs[j]` are the panel edges of slot edge j."""

    panel: str
    slot: str
    group: str
    runs: tuple[tuple[int, ...], ...]


@dataclass(frozen=True)
class Registry:
    """The whole registry: groups (ordered), slots (ordered), and per-type panel maps."""

    groups: dict[str, tuple[str, ...]]
    group_titles: dict[str, str]
    group_regions: dict[str, str]
    slots: dict[str, SlotInfo]
    types: dict[str, dict[str, dict]]
    aliases: dict[str, str]

    @property
    def group_names(self) -> list[str]:
        """Group names in embedding order."""
        return list(self.groups)

    @property
    def slot_names(self) -> list[str]:
        """Slot names in a fixed order (group by group)."""
        return list(self.slots)

    def resolve_type(self, name: str) -> str | None:
        """The registry type for a garment type or alias name, else None."""
        name = self.aliases.get(name, name)
        return name if name in self.types else None

    def type_groups(self, garment_type: str) -> list[str]:
        """Groups present in a registry type, in group order."""
        slots = {d["slot"] for d in self.types[garment_type].values()}
        return [g for g, ss in self.groups.items() if slots & set(ss)]


@lru_cache(maxsize=4)
def load_registry(path: str | None = None) -> Registry:
    """Read the registry JSON (default: the shipped `assets/panel_groups.json`)."""
    p = Path(path) if path else REGISTRY_PATH
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        groups = {g: tuple(d["slots"]) for g, d in data["groups"].items()}
        titles = {g: d.get("title", g) for g, d in data["groups"].items()}
        regions = {g: d.get("region", g) for g, d in data["groups"].items()}
        slots = {s: SlotInfo(s, d["group"], int(d["edges"]), d.get("mirror"))
                 for s, d in data["slots"].items()}
        types = data["types"]
        aliases = data.get("aliases", {})
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ModelFileError(p, f"cannot read the panel-slot registry ({exc})") from None
    return Registry(groups, titles, regions, slots, types, aliases)


def _runs_for(entry: dict, panel_edges: list, n_slot_edges: int) -> tuple | None:
    """Panel edge indices of each slot edge, from the registry's vertex-id `starts`.

    Vertex ids survive the loop rotation that dataset files apply ("normalized edge
    loops" start at the lowest-left vertex), edge indices do not.
    """
    starts = entry.get("starts")
    if starts is None or len(starts) != n_slot_edges:
        return None
    return slot_runs(starts, panel_edges)


def slot_runs(starts: list[int] | tuple[int, ...], panel_edges: list) -> tuple | None:
    """Panel edge indices of each slot edge of a loop whose slot edges start at vertex ids
    `starts` (in loop order), or None when the loop does not run through them in order."""
    first = {e.start: i for i, e in enumerate(panel_edges)}
    if len(first) != len(panel_edges) or not all(v in first for v in starts):
        return None
    n = len(panel_edges)
    runs = []
    for j, v in enumerate(starts):
        stop = first[starts[(j + 1) % len(starts)]]
        i, run = first[v], []
        while True:
            run.append(i)
            i = (i + 1) % n
            if i == stop or len(run) > n:
                break
        runs.append(tuple(run))
    if sorted(e for r in runs for e in r) != list(range(n)):
        return None
    return tuple(runs)


def _type_candidates(reg: Registry, pattern: SewingPattern) -> list[str]:
    """Registry types to try, most likely first: declared type, then name prefix, then all."""
    out: list[str | None] = [reg.resolve_type(pattern.garment_type)] if pattern.garment_type else []
    prefixed = sorted((t for t in list(reg.types) + list(reg.aliases)
                       if pattern.name == t or pattern.name.startswith(t + "_")),
                      key=len, reverse=True)
    out += [reg.resolve_type(t) for t in prefixed]
    out += list(reg.types)
    return list(dict.fromkeys(t for t in out if t))


def match_type(pattern: SewingPattern, reg: Registry | None = None) -> str | None:
    """The registry type whose panels (names and edge counts) the pattern has exactly."""
    reg = reg or load_registry()
    for t in _type_candidates(reg, pattern):
        entries = reg.types[t]
        if set(entries) != set(pattern.panels):
            continue
        if all(_runs_for(d, pattern.panels[p].edges, reg.slots[d["slot"]].n_edges)
               for p, d in entries.items()):
            return t
    return None


_SLOTS: LRU[dict | UnsupportedPanelError] = LRU(128)


def slots_of(pattern: SewingPattern, reg: Registry | None = None) -> dict[str, SlotAssignment]:
    """Map every panel to its slot, or raise UnsupportedPanelError naming each panel that fits none.

    Memoised on what the answer depends on (names, type, each panel's edge loop), since
    every stage of the pipeline asks it for the same pattern.
    """
    reg = reg or load_registry()
    key = (id(reg), pattern.name, pattern.garment_type,
           tuple((n, tuple((e.start, e.end) for e in p.edges))
                 for n, p in pattern.panels.items()))

    def compute() -> dict | UnsupportedPanelError:
        try:
            return _slots_of(pattern, reg)
        except UnsupportedPanelError as exc:
            return exc

    out = _SLOTS.get(key, compute)
    if isinstance(out, UnsupportedPanelError):
        raise UnsupportedPanelError(out.panels, out.reason) from None
    return dict(out)


def _slots_of(pattern: SewingPattern, reg: Registry) -> dict[str, SlotAssignment]:
    """The uncached `slots_of`.

    A pattern of a known type maps through that type. Otherwise each panel is matched on
    its own (name and edge count as in some known type); a panel whose group is then
    incomplete is unsupported too, since PCA needs every slot of a group.
    """
    t = match_type(pattern, reg)
    if t is not None:
        # match_type checked every panel's runs, so none is None here.
        return {p: SlotAssignment(p, d["slot"], reg.slots[d["slot"]].group,
                                  _runs_for(d, pattern.panels[p].edges,
                                            reg.slots[d["slot"]].n_edges) or ())
                for p, d in reg.types[t].items()}
    found: dict[str, SlotAssignment] = {}

    def fits(tname: str, name: str) -> SlotAssignment | None:
        d = reg.types[tname].get(name)
        if d is None:
            return None
        runs = _runs_for(d, pattern.panels[name].edges, reg.slots[d["slot"]].n_edges)
        return SlotAssignment(name, d["slot"], reg.slots[d["slot"]].group, runs) if runs else None

    # The known type sharing most panels decides the ambiguous names ("front" is a tee
    # front, a skirt front or a skirt-8 front); leftovers must then fit a single slot.
    candidates = _type_candidates(reg, pattern)
    best = max(candidates, key=lambda t: sum(fits(t, n) is not None for n in pattern.panels))
    for name in pattern.panels:
        a = fits(best, name)
        if a is not None:
            found[name] = a
    bad: list[str] = []
    taken = {a.slot for a in found.values()}
    for name in pattern.panels:
        if name in found:
            continue
        options = {(a.slot, a.runs) for t in candidates if (a := fits(t, name)) is not None
                   and a.slot not in taken}
        if len({s for s, _ in options}) == 1:
            slot, runs = sorted(options)[0]
            found[name] = SlotAssignment(name, slot, reg.slots[slot].group, runs)
            taken.add(slot)
        else:
            bad.append(name)
    used = [a.slot for a in found.values()]
    dupes = {s for s in used if used.count(s) > 1}
    bad += [a.panel for a in found.values() if a.slot in dupes]
    present = {a.slot for a in found.values() if a.slot not in dupes}
    reasons = []
    for a in list(found.values()):
        if a.slot in dupes:
            continue
        missing = [s for s in reg.groups[a.group] if s not in present]
        if missing:
            bad.append(a.panel)
            reasons.append(f"group '{a.group}' lacks " + ", ".join(
                _missing_slot(reg, pattern, s, candidates) for s in missing))
    if bad:
        raise UnsupportedPanelError(sorted(set(bad), key=list(pattern.panels).index),
                                    "; ".join(sorted(set(reasons))))
    return found


def _missing_slot(reg: Registry, pattern: SewingPattern, slot: str, types: list[str]) -> str:
    """A missing slot, and why when the file has a panel named for it that does not fit."""
    for t in types:
        for name, d in reg.types[t].items():
            if d["slot"] == slot and name in pattern.panels:
                n = len(pattern.panels[name].edges)
                return (f"{slot} (panel '{name}' is there, but its {n} edges do not run "
                        f"between the slot's vertex ids {d.get('starts')} as in '{t}')")
    return slot


def groups_of(pattern: SewingPattern, reg: Registry | None = None) -> list[str]:
    """The basic panel groups present in the pattern, in registry order."""
    reg = reg or load_registry()
    present = {a.group for a in slots_of(pattern, reg).values()}
    return [g for g in reg.groups if g in present]


def supported_panels(pattern: SewingPattern, reg: Registry | None = None
                     ) -> tuple[dict[str, SlotAssignment], list[str]]:
    """(assignments, unsupported panel names): like slots_of, but never raises."""
    try:
        return slots_of(pattern, reg), []
    except UnsupportedPanelError as exc:
        return {}, exc.panels
