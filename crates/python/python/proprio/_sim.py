"""The simulator beyond :func:`proprio.simulate`: replaying recordings and drawing episodes."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from . import _proprio

_REPLAY_FIELDS = ("angles", "torques", "actions", "targets", "pose", "tips", "time")
_READ_FIELDS = ("episode", "label", "groups", "format", "order")


def _names(v):
    if v is None:
        return None
    if isinstance(v, str):
        return [s.strip() for s in v.split(",") if s.strip()]
    return [str(s) for s in v]


def replay(recording, *, objects="all", steps=100, seed=0, noise=True, config=None, **columns):
    """Replays every episode of a recording on the simulated hand (``proprio simulate
    --replay``): the object placed at its recorded first pose, grasped to the recorded first
    loads, the actuators driven with the recorded targets. Returns a :class:`Dataset` in the
    recording's channels, units, ids and labels (with ``end_reason``, ``failed_grasps`` and
    ``source`` metadata); its ``summary`` attribute holds ``episodes``, ``drops`` and
    ``no_grasp`` (ids of episodes left out).

    ``recording``: a file (read with the columns below) or a :class:`Dataset` holding those
    channels. ``columns`` default to the OpenHand recordings': ``angles``, ``torques``,
    ``actions`` (none or two), ``targets``, ``pose`` (x, y, yaw), ``tips`` (or ``None``),
    ``time``; for a file also ``episode``, ``label``, ``groups``, ``format``. ``objects``: the
    objects the labels name (as for :func:`simulate`; default all built-in ones); ``steps``:
    recorded steps replayed per episode at most.
    """
    from . import Dataset, read

    unknown = set(columns) - set(_REPLAY_FIELDS) - set(_READ_FIELDS)
    if unknown:
        raise TypeError(f"replay() got unexpected columns: {', '.join(sorted(unknown))}")
    cols = dict(_proprio.openhand_replay_columns())
    cols.update(columns)
    rc = {k: _names(cols[k]) for k in ("angles", "torques", "actions", "targets", "pose")}
    rc["tips"] = _names(cols["tips"])
    rc["time"] = cols["time"]
    if not isinstance(recording, Dataset):
        truth = rc["targets"] + [rc["time"]] + rc["pose"] + (rc["tips"] or [])
        recording = read(
            recording,
            episode=cols["episode"],
            label=cols["label"],
            groups=cols["groups"],
            angles=rc["angles"],
            torques=rc["torques"],
            actions=rc["actions"],
            truth=truth,
            **{k: cols[k] for k in ("format", "order") if k in cols},
        )
    inner, summary = _proprio.replay(
        recording._inner,
        objects=objects,
        steps=steps,
        seed=seed,
        noise=noise,
        config=config,
        **rc,
    )
    out = Dataset(inner)
    out.summary = summary
    return out


def render(dataset, episode=0, path=None, *, frames=6, objects=None, config=None, format="png"):
    """Draws an episode of a simulated dataset (it stores the ground truth drawn): the hand,
    its tendons and the object over a strip of ``frames`` evenly spaced frames, as
    ``proprio render``.

    ``episode``: an id or an index. Without ``path``, returns the picture's bytes (``format``
    ``"png"`` or ``"svg"``); with one (``.png`` or ``.svg``), writes it there and returns
    ``None``. ``objects``: outlines of objects that are not built in (a JSON file); ``config``:
    the simulator parameters (TOML) the data was simulated with.
    """
    if path is not None:
        format = Path(path).suffix.lstrip(".").lower()
    if format not in ("png", "svg"):
        raise ValueError(f"unsupported picture format `{format}`: expected png or svg")
    with tempfile.TemporaryDirectory(prefix="proprio-render-") as tmp:
        out = os.path.join(tmp, f"episode.{format}")
        _proprio.render(
            dataset._inner,
            str(episode),
            out,
            frames=int(frames),
            objects=objects,
            config=config,
        )
        data = Path(out).read_bytes()
    if path is None:
        return data
    Path(path).write_bytes(data)
    return None
