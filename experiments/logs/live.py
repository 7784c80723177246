"""The live view: a run's channels served over Foxglove's WebSocket protocol as it runs.

:class:`LiveServer` binds foxglove-sdk's WebSocket server (loopback by default) to a
foxglove ``Context``; a :class:`~ptlum.experiments.logs.writer.RunLogWriter` made in
that context sends every message both to the log file and to the connected Foxglove
apps. :meth:`LiveServer.drive` starts serving, then runs the co-simulation in slices
of simulated time, logs each slice and waits, so that the arm moves at ``speed`` times
real time.

The port is held from construction (so a taken port is refused before any work), but
the server only starts listening once the run's channels exist. foxglove-sdk queues a
channel's advertisement to a connected client before it records the channel for that
client, so a client that subscribes at once to a channel created while it is connected
can be refused ("unknown channel"); a client that connects after the channels exist
receives them while it registers, before any of its requests are read.
Open it in Foxglove with *Open connection* -> *Foxglove WebSocket* ->
``ws://127.0.0.1:8765`` (or the port given).
"""

from __future__ import annotations

import socket
import time as wallclock

import foxglove

from ptlum.errors import UsageError

from .channels import RunChannels

__all__ = ["LiveServer", "DEFAULT_PORT"]

#: Foxglove's default WebSocket port.
DEFAULT_PORT = 8765
#: Simulated time per slice (s): the view moves in steps of at most 20 ms.
_SLICE = 0.02


class LiveServer:
    """A Foxglove WebSocket server for one run, paced against the wall clock.

    Parameters
    ----------
    port : int, default 8765
        The TCP port; 0 picks a free one (see :attr:`port`).
    speed : float, default 1
        Simulated seconds per wall-clock second.
    host : str, default "127.0.0.1"
        The interface to bind; loopback unless another is asked for.

    Raises
    ------
    UsageError
        The port is taken (or cannot be bound): one line naming it. Raised here, and
        by :meth:`start` should another program take the port in between.

    Examples
    --------
    >>> with LiveServer(port=0, speed=10.0) as live:
    ...     live.port > 0
    True
    """

    def __init__(self, port: int = DEFAULT_PORT, speed: float = 1.0, host: str = "127.0.0.1"):
        if not (speed > 0 and speed < float("inf")):
            raise ValueError(f"speed must be a finite number > 0, got {speed!r}")
        self.speed = float(speed)
        self.host = host
        self.context = foxglove.Context()
        self._server = None
        # A bound socket (not listening) holds the port, and picks one for port 0, until
        # start(). SO_REUSEADDR as on the server's own (tokio) listener, so both judge a
        # port the same way; a port another program listens on is refused either way.
        self._hold = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._hold.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._hold.bind((host, int(port)))
        except OSError as exc:
            self._hold.close()
            raise self._refused(port, exc.strerror or str(exc)) from None
        self.port = self._hold.getsockname()[1]

    def _refused(self, port: int, reason: str) -> UsageError:
        return UsageError(f"--port {port}: cannot serve the live view on {self.host}:{port} "
                          f"({reason}); choose another port")

    def start(self) -> None:
        """Start listening on :attr:`port` (once; :meth:`drive` calls it).

        Call it once the run's channels exist in :attr:`context` (see the module's
        docstring for why).
        """
        if self._server is not None:
            return
        self._hold.close()
        try:
            self._server = foxglove.start_server(name="ptlum", host=self.host,
                                                 port=self.port, context=self.context)
        except RuntimeError as exc:
            raise self._refused(self.port, str(exc).split("Failed to bind port: ")[-1]) \
                from None

    @property
    def url(self) -> str:
        """The address to open in Foxglove."""
        return f"ws://{self.host}:{self.port}"

    def drive(self, loop, channels: RunChannels) -> None:
        """Run ``loop`` (a :class:`~ptlum.experiments.cosim.CoSimulation`) to the end in
        slices, pacing each to :attr:`speed` and then logging it on ``channels``.

        Serving starts here (:meth:`start`). A slice is sent once the wall clock has
        reached its last step's time (divided by :attr:`speed`), never before. When the
        simulation falls behind (a slow plant, a high speed), the schedule moves with it
        instead of catching up in a burst.
        """
        self.start()
        per_slice = max(1, round(_SLICE / loop.step))
        started = wallclock.perf_counter() - float(loop.time[loop.done]) / self.speed
        while not loop.finished:
            first = loop.done
            last = loop.advance(first + per_slice)
            wait = started + float(loop.time[last - 1]) / self.speed - wallclock.perf_counter()
            if wait > 0:
                wallclock.sleep(wait)
            else:
                started -= wait          # behind: the later slices keep their spacing
            piece = loop.result(first)
            channels.log_steps(piece.time, piece.state, piece.control, piece.reference,
                               final=loop.finished)

    def stop(self) -> None:
        """Stop serving (connected apps see the connection close) and free the port."""
        if self._server is not None:
            self._server.stop()
        self._hold.close()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
