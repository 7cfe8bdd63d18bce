"""The simulated Robotiq 3-Finger gripper as a Modbus TCP device.

The native server (crate ``grasp-gripper-server``) answers the requests a real 3F answers,
over the gripper on a fixed mount above a table (optionally with an object under it, which the
fingers close on through real contacts): FC16 writes of the command registers at 0 or 0x03E8,
FC03/FC04 reads of the status registers at 0 or 0x07D0, any unit id, Modbus exceptions for
everything else. It runs on native threads of its own; Python only starts and stops it.

>>> from pymodbus.client import ModbusTcpClient  # doctest: +SKIP
>>> with serve(port=0, object="cube_60", mode="stepped") as (host, port):  # doctest: +SKIP
...     client = ModbusTcpClient(host, port=port)
...     client.connect()
...     client.write_registers(0, [0x0100, 0, 0])  # rACT
...     status = client.read_input_registers(0, count=8).registers
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from types import TracebackType
from typing import TYPE_CHECKING, Literal, NamedTuple

from trigrasp import _native

if TYPE_CHECKING:
    from trigrasp._native import GripperServerStats

__all__ = ["GripperServer", "ServerAddress", "serve"]

Mode = Literal["realtime", "stepped"]


class ServerAddress(NamedTuple):
    """Where a server listens."""

    host: str
    port: int


class GripperServer:
    """A running Modbus TCP server of the simulated gripper; a context manager closing it.

    Args:
        host: Address to listen on.
        port: TCP port; 0 picks a free one (see :attr:`address`).
        object: A built-in object under the palm (``trigrasp objects list``).
        object_mesh: An OBJ or STL file under the palm instead (decomposed and cached).
        mode: ``"realtime"`` advances the simulation with the wall clock; ``"stepped"``
            advances ``interval`` simulated seconds per request (deterministic).
        interval: Simulated seconds per request in stepped mode (a whole number of 2 ms
            physics steps).
        record: MCAP file the session is recorded to (commands, status, joint states).
        max_connections: Most connections at once; one more is closed at accept.
        idle_timeout: Seconds a connection may stay without a request before it is closed.
        activation_time: The device's activation routine, s (default: the model's 3 s).

    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 5020,
        *,
        object: str | None = None,
        object_mesh: str | os.PathLike[str] | None = None,
        mode: Mode = "realtime",
        interval: float = 0.01,
        record: str | os.PathLike[str] | None = None,
        max_connections: int = 32,
        idle_timeout: float = 60.0,
        activation_time: float | None = None,
    ) -> None:
        self._server = _native.GripperServer(
            host,
            port,
            object,
            None if object_mesh is None else os.fspath(object_mesh),
            mode,
            interval,
            None if record is None else os.fspath(record),
            max_connections,
            idle_timeout,
            activation_time,
        )

    @property
    def address(self) -> ServerAddress:
        """The bound address (with the port the system picked for port 0)."""
        host, port = self._server.address
        return ServerAddress(host, port)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._server.closed

    def stats(self) -> GripperServerStats:
        """The counters now: connections, requests, exceptions, closes, clocks."""
        return self._server.stats()

    def fault(self) -> str | None:
        """Why the simulation stopped (requests then get exception 4), or None."""
        return self._server.fault()

    def close(self) -> GripperServerStats | None:
        """Closes every connection, stops the simulation, finishes the recording.

        Returns the final counters, or None when the server was already closed.
        """
        return self._server.close()

    def __enter__(self) -> GripperServer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


@contextlib.contextmanager
def serve(
    host: str = "127.0.0.1",
    port: int = 5020,
    *,
    object: str | None = None,
    object_mesh: str | os.PathLike[str] | None = None,
    mode: Mode = "realtime",
    interval: float = 0.01,
    record: str | os.PathLike[str] | None = None,
    activation_time: float | None = None,
) -> Iterator[ServerAddress]:
    """Serves the simulated gripper for the ``with`` block; yields the bound address.

    The arguments are those of :class:`GripperServer`; ``port=0`` picks a free port.
    """
    with GripperServer(
        host,
        port,
        object=object,
        object_mesh=object_mesh,
        mode=mode,
        interval=interval,
        record=record,
        activation_time=activation_time,
    ) as server:
        yield server.address
