"""Scene keys declared on dataclass fields: :func:`key` makes a field's metadata (its
YAML name, the check that reads it, how it is written back, its export name), and the
helpers here iterate over those declarations, so parse, dump and export never spell a key
twice, and read a section by them. The lowest module of the scene model: every
section's dataclass uses it. Plain Python only: the scene list reads its sections
without the numerical stack.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from app.scene import checks

_T = TypeVar("_T")


def _plain(v: Any) -> Any:
    """A model value as YAML writes it (tuples become lists)."""
    return [_plain(x) for x in v] if isinstance(v, (tuple, list)) else v


def key(
    yaml: str,
    check: checks.Check | None = None,
    *,
    dump: Callable[[Any], Any] = _plain,
    export: str | None = None,
) -> dict[str, Any]:
    """The metadata of a field: its YAML key, the check that reads a document value
    into it (None: the section's own rule reads it, as for a key holding several fields),
    how it is written back, and its name in the trajectory export (None: not shown)."""
    return {"yaml": yaml, "check": check, "dump": dump, "export": export}


def yaml_fields(cls: type) -> list[dataclasses.Field[Any]]:
    """The fields of a model dataclass that a scene file holds, in declaration order."""
    return [f for f in dataclasses.fields(cls) if "yaml" in f.metadata]


def yaml_keys(cls: type, under: str = "") -> tuple[str, ...]:
    """The keys a mapping of ``cls`` may have (``under``: inside that key), in order."""
    out: list[str] = []
    for f in yaml_fields(cls):
        parts = f.metadata["yaml"].split(".")
        if under:
            if len(parts) < 2 or parts[0] != under:
                continue
            parts = parts[1:]
        if parts[0] and parts[0] not in out:
            out.append(parts[0])
    return tuple(out)


def exported(obj: object) -> dict[str, Any]:
    """The fields of ``obj`` the trajectory export shows, by their export names."""
    return {
        f.metadata["export"]: _plain(getattr(obj, f.name))
        for f in yaml_fields(type(obj))
        if f.metadata["export"] is not None
    }


def read_fields(cls: type[_T], m: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The values of ``cls``'s checked fields that ``m`` gives (absent: the default)."""
    out = {}
    for f in yaml_fields(cls):
        name, check = f.metadata["yaml"], f.metadata["check"]
        if check is not None and name in m:
            out[f.name] = check(m[name], f"{where}.{name}" if where else name)
    return out


def section_keys(cls: type) -> tuple[str, ...]:
    """The keys of a section: its plain (checked) keys in order, then the keys its own
    rule reads (as the dump writes them)."""
    plain = [f.metadata["yaml"] for f in yaml_fields(cls) if f.metadata["check"] is not None]
    return (*plain, *(k for k in yaml_keys(cls) if k not in plain))


def read_section(doc: Mapping[str, Any], where: str, cls: type[_T]) -> _T:
    """A section of plain keys (search, trajectory), read field by field."""
    m = checks.mapping(doc.get(where, {}), where)
    checks.check_keys(m, section_keys(cls), where)
    return cls(**read_fields(cls, m, where))
