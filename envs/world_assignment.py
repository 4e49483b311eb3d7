"""Per-world names (footwear, surfaces, terrains): validation of names and {name: share} mixes, and the
deterministic assignment of names to worlds.

A config field is either a tuple of names (cycled over the worlds) or a {name: share} mix (split in proportion).
"""

from __future__ import annotations

import math

import numpy as np


def validate_names(names, field_name: str, known) -> None:
    """A non-empty tuple of known names, else ValueError naming ``field_name`` and listing the known names."""
    if isinstance(names, str) or not isinstance(names, (tuple, list)) or not names:
        raise ValueError(f"{field_name}: expected a non-empty tuple of names, got {names!r}")
    unknown = [n for n in names if not isinstance(n, str) or n not in known]
    if unknown:
        raise ValueError(f"{field_name}: unknown names {unknown}; known: {sorted(known)}")


def validate_mix(mix, field_name: str, known) -> None:
    """A {name: share} dict of known names with finite shares >= 0 and a positive sum, else ValueError."""
    if not isinstance(mix, dict) or not mix:
        raise ValueError(f"{field_name}: expected a non-empty {{name: share}} dict, got {mix!r}")
    validate_names(tuple(mix), field_name, known)
    for name, share in mix.items():
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not math.isfinite(share) or share < 0:
            raise ValueError(f"{field_name}[{name!r}]: share must be a finite number >= 0, got {share!r}")
    if sum(mix.values()) <= 0:
        raise ValueError(f"{field_name}: shares must not all be 0")


def assign_mix(mix: dict[str, float], n: int) -> list[str]:
    """Split ``n`` worlds over ``mix`` {name: share}: counts by largest remainder (ties in dict order), names
    interleaved so that every run of worlds holds about the same proportions (deterministic, no RNG)."""
    names, shares = list(mix), np.asarray([float(v) for v in mix.values()])
    quota = shares / shares.sum() * n
    counts = np.floor(quota).astype(int)
    order = sorted(range(len(names)), key=lambda i: (-(quota[i] - counts[i]), i))
    for i in order[: n - counts.sum()]:
        counts[i] += 1
    out, given = [], np.zeros(len(names))
    for w in range(n):  # stride scheduling: the name furthest behind its quota goes next
        i = int(np.argmax(np.where(given < counts, counts * (w + 1) / n - given, -np.inf)))
        out.append(names[i])
        given[i] += 1
    return out


def assign_per_world(spec, n: int) -> list[str]:
    """Names of ``n`` worlds from a tuple of names (cycled) or a {name: share} mix (:func:`assign_mix`)."""
    if isinstance(spec, dict):
        return assign_mix(spec, n)
    return [spec[i % len(spec)] for i in range(n)]
