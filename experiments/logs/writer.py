"""Writing a run log through foxglove-sdk: one ``log.mcap`` per run.

foxglove-sdk's Rust core frames, indexes, compresses (zstd) and checksums the MCAP
file; :class:`~ptlum.experiments.logs.channels.RunChannels` turns the run's arrays into
its messages. This module adds the metadata record and the attachments, and writes the
file under a temporary name that is renamed onto ``log.mcap`` only once complete.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import platform
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import foxglove
import numpy as np

from ptlum.atomic import atomic_path
from ptlum.plant import PlantParams, System

from .channels import RunChannels
from .topics import LOG_FORMAT, METADATA_NAME

__all__ = ["RunLogWriter", "write_run_log", "run_info"]


@functools.cache
def _installed_version(distribution: str) -> str:
    from importlib import metadata
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return "not installed"


def _version_of(distribution: str, module: str) -> str:
    loaded = sys.modules.get(module)
    version = getattr(loaded, "__version__", None)
    # importlib.metadata scans sys.path (several ms): once per process is enough.
    return version if isinstance(version, str) else _installed_version(distribution)


def _metadata_text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def run_info(params: PlantParams, *, target: Sequence[float] | None = None,
             tf: float | None = None, system: System | None = None,
             visual_rate_hz: float = 100.0, scene_rate_hz: float = 1.0,
             metadata: Mapping[str, Any] | None = None) -> dict[str, str]:
    """The ``ptlum`` metadata record of a run (:data:`~.topics.METADATA_KEYS`).

    Raises
    ------
    ValueError
        A caller's key that contradicts what the writer records itself.
    """
    from ptlum import __version__

    info = {"log_format": LOG_FORMAT, "params": json.dumps(params.as_dict()),
            "visual_rate_hz": repr(float(visual_rate_hz)),
            "scene_rate_hz": repr(float(scene_rate_hz))}
    if target is not None:
        info["target"] = json.dumps([float(target[0]), float(target[1])])
    if tf is not None:
        info["tf"] = repr(float(tf))
    if system is not None:
        info["system"] = system.value
    for key, value in (metadata or {}).items():
        if key in info and _metadata_text(value) != info[key]:
            raise ValueError(f"metadata[{key!r}] = {value!r} contradicts {info[key]!r}")
        info[str(key)] = _metadata_text(value)
    defaults = {"ptlum_version": __version__, "python_version": platform.python_version(),
                "numpy_version": np.__version__,
                "foxglove_sdk_version": _version_of("foxglove-sdk", "foxglove"),
                "mcap_version": _version_of("mcap", "mcap"),
                "fmpy_version": _version_of("fmpy", "fmpy"),
                "control_version": _version_of("control", "control")}
    for key, value in defaults.items():
        info.setdefault(key, value)
    return info


class RunLogWriter:
    """A run's ``log.mcap`` being written: channels, metadata, attachments, atomic rename.

    The file is written under a temporary name and renamed onto ``path`` by
    :meth:`close`; :meth:`abort`, or an exception inside a ``with`` block, removes
    it, so an interrupted run leaves no ``log.mcap``.

    Parameters
    ----------
    path : path-like
        Destination, normally ``<run folder>/log.mcap``.
    params, target, system, visual_rate_hz, scene_rate_hz
        As for :class:`RunChannels`.
    tf : float, optional
        Planned motion time (s): metadata ``tf``.
    planner_history : iterable of (iteration, best_h, evaluations), optional
        The planner's progress for the plan the run used: ``/ptlum/planner``.
    metadata : mapping, optional
        More keys for the ``ptlum`` record; non-string values are stored as JSON.
    attachments : mapping of name to (media_type, bytes), optional
        E.g. ``{"config.toml": ("application/toml", b"...")}``.
    context : foxglove.Context, optional
        Log into this context (shared with a live server); default a new one, so
        that logs written at once from several threads stay apart.

    Attributes
    ----------
    channels : RunChannels
    context : foxglove.Context

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from ptlum.plant import PlantParams
    >>> from ptlum.experiments.logs import CONTROL_FIELDS, REFERENCE_FIELDS
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "log.mcap"
    >>> t = np.array([0.0, 0.001]); zeros = np.zeros(2)
    >>> with RunLogWriter(path, params=PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)) as log:
    ...     log.channels.log_steps(t, np.zeros((2, 4)), dict.fromkeys(CONTROL_FIELDS, zeros),
    ...                            dict.fromkeys(REFERENCE_FIELDS, zeros))
    >>> path.exists()
    True
    """

    def __init__(self, path: str | os.PathLike, *, params: PlantParams,
                 target: Sequence[float] | None = None, tf: float | None = None,
                 system: System | str | None = None,
                 planner_history: Iterable[Sequence[float]] | None = None,
                 metadata: Mapping[str, Any] | None = None,
                 attachments: Mapping[str, tuple[str, bytes]] | None = None,
                 visual_rate_hz: float = 100.0, scene_rate_hz: float = 1.0,
                 context: foxglove.Context | None = None):
        self.path = Path(path)
        system = System.parse(system) if isinstance(system, str) else system
        self._info = run_info(params, target=target, tf=tf, system=system,
                              visual_rate_hz=visual_rate_hz, scene_rate_hz=scene_rate_hz,
                              metadata=metadata)
        self._attachments = {
            str(name): (str(media_type), data.encode() if isinstance(data, str) else bytes(data))
            for name, (media_type, data) in (attachments or {}).items()}
        self._closed = False
        self._stack = contextlib.ExitStack()
        try:
            tmp = self._stack.enter_context(atomic_path(self.path))
            # Held for the writer's life: a context that is garbage collected closes its
            # channels.
            self.context = context if context is not None else foxglove.Context()
            self._mcap = foxglove.open_mcap(tmp, allow_overwrite=True, context=self.context)
            self._stack.callback(self._mcap.close)
            self.channels = RunChannels(self.context, params=params, system=system, target=target,
                                        visual_rate_hz=visual_rate_hz,
                                        scene_rate_hz=scene_rate_hz)
            self._stack.callback(self.channels.close)
            if planner_history is not None:
                self.channels.log_planner(planner_history)
        except BaseException:
            # Unwind with the exception so that atomic_path removes the temporary file.
            self._stack.__exit__(*sys.exc_info())
            raise

    def close(self) -> Path:
        """Write the metadata and attachments, finish the file, rename it into place."""
        if self._closed:
            return self.path
        try:
            self._mcap.write_metadata(METADATA_NAME, dict(self._info))
            for name, (media_type, data) in self._attachments.items():
                self._mcap.attach(log_time=0, create_time=0, name=name, media_type=media_type,
                                  data=data)
        except BaseException:
            self.abort()
            raise
        self._closed = True
        self._stack.close()        # channels, then the MCAP writer, then the rename
        return self.path

    def abort(self) -> None:
        """Drop the log: remove the temporary file; ``path`` is left as it was."""
        if self._closed:
            return
        self._closed = True
        self._stack.__exit__(RuntimeError, RuntimeError("log aborted"), None)

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_run_log(path: str | os.PathLike, *, time, state, control: Mapping[str, Any],
                  reference: Mapping[str, Any], params: PlantParams,
                  target: Sequence[float] | None = None, tf: float | None = None,
                  system: System | str | None = None,
                  planner_history: Iterable[Sequence[float]] | None = None,
                  metadata: Mapping[str, Any] | None = None,
                  attachments: Mapping[str, tuple[str, bytes]] | None = None,
                  visual_rate_hz: float = 100.0, scene_rate_hz: float = 1.0) -> Path:
    """Write a finished run's arrays to ``path`` (normally ``log.mcap``), atomically.

    Parameters
    ----------
    path : path-like
        Destination; written under a temporary name, then renamed.
    time : array_like, shape (T,)
        Simulation time of each communication step (s), non-decreasing, >= 0.
    state : array_like, shape (T, 4)
        [q1, q2, dq1, dq2] at each step.
    control : mapping of str to array_like (T,)
        Exactly the keys tau1, tau2, S, e, de.
    reference : mapping of str to array_like (T,)
        Exactly the keys q_a_ref, dq_a_ref, ddq_a_ref, q_p, dq_p.
    params : PlantParams
    target, tf, system, planner_history, metadata, attachments, visual_rate_hz, scene_rate_hz
        As for :class:`RunLogWriter`.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        On arrays of the wrong shape or keys, or times that decrease; no file is left.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from ptlum.plant import PlantParams
    >>> from ptlum.experiments.logs import CONTROL_FIELDS, REFERENCE_FIELDS, read_run_log
    >>> t = np.linspace(0.0, 0.01, 11); x = np.zeros((11, 4)); x[:, :2] = (2.8, 1.9)
    >>> zeros = np.zeros(11)
    >>> path = write_run_log(pathlib.Path(tempfile.mkdtemp()) / "log.mcap", time=t, state=x,
    ...                      control=dict.fromkeys(CONTROL_FIELDS, zeros),
    ...                      reference=dict.fromkeys(REFERENCE_FIELDS, zeros),
    ...                      params=PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267),
    ...                      target=(2.01, 0.94), tf=3.0, system="pendubot")
    >>> log = read_run_log(path)
    >>> bool(np.array_equal(log.state, x)), log.target, log.system.value
    (True, (2.01, 0.94), 'pendubot')
    """
    with RunLogWriter(path, params=params, target=target, tf=tf, system=system,
                      planner_history=planner_history, metadata=metadata,
                      attachments=attachments, visual_rate_hz=visual_rate_hz,
                      scene_rate_hz=scene_rate_hz) as writer:
        writer.channels.log_steps(time, state, control, reference, final=True)
    return Path(path)

