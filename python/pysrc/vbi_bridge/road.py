"""Road profiles: ISO 8608 random profiles (``generate``) and the
classification of a measured or generated profile (``classify``), as
``vbi road generate`` / ``vbi road classify``."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Optional, Sequence, Union

import numpy as np

from . import _native

_COHERENCE = {"identical": "identical", "independent": "independent", "exponential": "coherent"}


@dataclass
class Profile:
    """A road profile: stations ``x`` (m) and elevations ``left`` (and
    ``right`` for two tracks), m, up positive; the target spectrum's
    ``gd_n0`` (m³ at ``n0`` cycle/m) and ``rms_m``."""

    x: np.ndarray
    left: np.ndarray
    right: Optional[np.ndarray] = None
    gd_n0: float = float("nan")
    n0: float = float("nan")
    rms_m: float = float("nan")
    seed: Optional[int] = None
    csv: str = field(default="", repr=False)

    def write(self, path: Union[str, os.PathLike]) -> None:
        """Writes the profile as CSV ``x_m,left_m[,right_m]`` (what
        ``[road] profile = "file"`` reads)."""
        with open(path, "w") as f:
            f.write(self.csv)


def generate(
    class_: Optional[str] = None,
    *,
    gd_n0: Optional[float] = None,
    length: float = 200.0,
    dx: float = 0.05,
    seed: int = 0,
    harmonics: int = 2000,
    tracks: int = 1,
    coherence: str = "exponential",
    track_distance: float = 1.8,
    out: Optional[Union[str, os.PathLike]] = None,
) -> Profile:
    """A random ISO 8608 profile (harmonic superposition, ChaCha8 phases:
    the same seed gives the same bits everywhere) over ``[0, length]`` m at
    spacing ``dx`` m; ``class_`` is ``"A"``…``"H"`` or ``"very-good"`` …
    ``"poor"``, or give ``gd_n0`` (m³). Written to ``out`` if given."""
    if coherence not in _COHERENCE:
        raise ValueError(f"coherence {coherence!r}: expected identical | independent | exponential")
    if tracks not in (1, 2):
        raise ValueError(f"tracks {tracks}: expected 1 or 2")
    table = {
        "profile": "iso8608",
        "seed": int(seed),
        "harmonics": int(harmonics),
        "tracks": _COHERENCE[coherence],
        "track_distance": float(track_distance),
    }
    if class_ is not None:
        table["class"] = class_
    if gd_n0 is not None:
        table["gd_n0"] = float(gd_n0)
    text, g, n0, rms = _native.road_generate(json.dumps(table), float(length), float(dx), int(tracks))
    data = np.loadtxt(text.splitlines()[1:], delimiter=",", ndmin=2)
    p = Profile(
        x=data[:, 0],
        left=data[:, 1],
        right=data[:, 2] if tracks == 2 else None,
        gd_n0=g,
        n0=n0,
        rms_m=rms,
        seed=int(seed),
        csv=text,
    )
    if out is not None:
        p.write(out)
    return p


def classify(
    profile: Union[str, os.PathLike, Profile],
    *,
    track: str = "left",
    segment_length: float = 100.0,
    band: Sequence[float] = (0.011, 2.83),
    plot: Optional[Union[str, os.PathLike]] = None,
) -> dict:
    """Welch PSD fit of a profile (a CSV ``x_m,left_m[,right_m]`` or a
    :class:`Profile`): ``gd_n0`` at n₀ = 0.1 cycle/m, the ISO 8608
    ``class``, ``rms_m``, … as ``vbi road classify --json``; the PSD plot
    to ``plot`` (SVG, with its PNG)."""
    if track not in ("left", "right"):
        raise ValueError(f"track {track!r}: expected 'left' or 'right'")
    tmp = None
    if isinstance(profile, Profile):
        fd, tmp = tempfile.mkstemp(suffix=".csv", prefix="vbi-road-")
        os.close(fd)
        profile.write(tmp)
        path = tmp
    else:
        path = os.fspath(profile)
    try:
        text = _native.road_classify(
            path,
            0 if track == "left" else 1,
            float(segment_length),
            (float(band[0]), float(band[1])),
            None if plot is None else os.fspath(plot),
        )
    finally:
        if tmp is not None:
            os.unlink(tmp)
    return json.loads(text)
