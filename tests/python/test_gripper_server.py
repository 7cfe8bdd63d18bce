"""``trigrasp gripper serve``: the simulated Robotiq 3F driven over Modbus TCP on loopback.

A stock pymodbus client drives it through both address bases and several unit ids; the
request pattern of the industrial ROS driver's TCP node runs from activation to a closed
grasp in real time; raw sockets send what a well-behaved client never does; a soak of four
concurrent clients checks that memory and connections come back.
"""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest
from pymodbus.client import ModbusTcpClient

from trigrasp import TriGraspError, _native
from trigrasp.gripper import GripperServer, serve

TRIGRASP = str(Path(sys.executable).with_name("trigrasp"))

#: Simulated seconds per request of the stepped servers.
INTERVAL = 0.05


def _client(address: tuple[str, int]) -> ModbusTcpClient:
    client = ModbusTcpClient(address[0], port=address[1], timeout=10, retries=0)
    assert client.connect()
    return client


def _bytes(registers: list[int]) -> list[int]:
    """The 16 bytes of 8 registers, byte 0 the high byte of register 0."""
    return [b for r in registers for b in (r >> 8, r & 0xFF)]


def _registers(data: list[int]) -> list[int]:
    """Bytes to registers the way the ROS driver packs them (padded to an even count)."""
    data = data + [0] * (len(data) % 2)
    return [(data[2 * i] << 8) + data[2 * i + 1] for i in range(len(data) // 2)]


def _status(client: ModbusTcpClient, address: int = 0, unit: int = 0, fc: int = 4) -> list[int]:
    read = client.read_input_registers if fc == 4 else client.read_holding_registers
    response = read(address, count=8, device_id=unit)
    assert not response.isError(), response
    return _bytes(response.registers)


def _command(client: ModbusTcpClient, data: list[int], address: int = 0, unit: int = 0) -> None:
    response = client.write_registers(address, _registers(data), device_id=unit)
    assert not response.isError(), response


def _until(read, done, seconds: float):
    """Polls ``read()`` (one stepped request each) until ``done(status)``."""
    for _ in range(int(seconds / INTERVAL)):
        status = read()
        if done(status):
            return status
    pytest.fail(f"not reached in {seconds} s: {read()}")


GIMC = lambda s: (s[0] >> 4) & 0x03  # noqa: E731
GSTA = lambda s: (s[0] >> 6) & 0x03  # noqa: E731
GDT = lambda s: [(s[1] >> (2 * k)) & 0x03 for k in range(4)]  # noqa: E731


@pytest.mark.parametrize(
    ("command_base", "status_base", "fc", "unit"),
    [(0, 0, 4, 0), (0x03E8, 0x07D0, 3, 9), (0, 0x07D0, 4, 1), (0x03E8, 0, 3, 255)],
)
def test_pymodbus_activates_closes_on_a_cube_and_opens(command_base, status_base, fc, unit):
    with serve(port=0, object="cube_60", mode="stepped", interval=INTERVAL) as address:
        client = _client(address)

        def read() -> list[int]:
            return _status(client, status_base, unit, fc)

        def send(data: list[int]) -> None:
            _command(client, data, command_base, unit)

        assert read()[0] & 0x01 == 0, "in reset after power-on"
        send([0x01, 0, 0])  # rACT, the manual's three-register activation
        assert _until(read, lambda s: GIMC(s) == 1, 1.0)[0] & 0x01 == 1
        _until(read, lambda s: GIMC(s) == 3, 6.0)
        # rACT + rGTO; A, B, C follow A's request: close at full speed, force 150.
        send([0x09, 0, 0, 255, 255, 150] + [0] * 9)
        status = read()
        assert status[3] == 255, "gPRA echoes the request"
        status = _until(read, lambda s: GSTA(s) != 0, 4.0)
        assert GSTA(status) == 2, "all fingers stopped before the request"
        assert GDT(status)[:3] == [2, 2, 2], "contact while closing on A, B, C"
        positions = status[4], status[7], status[10]
        assert all(30 < p < 200 for p in positions), positions
        assert status[5] > 0, "gCUA: holding current"
        send([0x09, 0, 0, 0, 255, 150] + [0] * 9)
        status = _until(read, lambda s: GSTA(s) == 3, 4.0)
        assert GDT(status)[:3] == [3, 3, 3]
        assert (status[4], status[7], status[10]) == (0, 0, 0)
        client.close()


class RosTcpNode:
    """The industrial ROS driver's Robotiq 3F TCP node, as far as the wire sees it.

    Its main loop reads 8 input registers at 0, sleeps 50 ms, writes its command as 8
    registers at 0 and sleeps 50 ms again; its simple controller's commands are byte lists
    (rACT, rMOD, rGTO, rATR in byte 0; rPRA, rSPA, rFRA; ...) packed two to a register.
    """

    def __init__(self, address: tuple[str, int]) -> None:
        self.client = _client(address)
        self.command = [0] * 15

    def get_status(self) -> list[int]:
        return _status(self.client, 0, 0, 4)

    def send_command(self) -> None:
        _command(self.client, self.command, 0, 0)

    def cycle(self) -> list[int]:
        status = self.get_status()
        time.sleep(0.05)
        self.send_command()
        time.sleep(0.05)
        return status


def test_the_ros_tcp_node_pattern_activates_and_closes_in_real_time():
    with GripperServer(port=0, object="cube_60", mode="realtime") as server:
        node = RosTcpNode(server.address)
        # The simple controller's activation: rACT, rGTO, rSPA 255, rFRA 150.
        node.command = [0x09, 0, 0, 0, 255, 150] + [0] * 9
        started = time.monotonic()
        status = node.cycle()
        while not (GIMC(status) == 3 and GSTA(status) == 3):
            assert time.monotonic() - started < 15, status
            if GIMC(status) != 3:
                assert status[2] in (0x00, 0x05), "action delayed while activating"
            status = node.cycle()
        assert status[0] == 0xF9 and status[2] == 0, "gACT gGTO gIMC=3 gSTA=3, no fault"
        activation = time.monotonic() - started
        node.command[3] = 255  # rPRA: close
        while GSTA(status) == 3 or GSTA(status) == 0:
            assert time.monotonic() - started < 25, status
            status = node.cycle()
        assert GDT(status)[:3] == [2, 2, 2], status
        assert GSTA(status) == 2
        stats = server.stats()
        node.client.close()
    assert 2.5 < activation < 10.0, "the device's 3 s activation, in wall-clock time"
    assert stats["realtime_factor"] > 0.8, stats
    assert stats["exceptions"] == 0 and stats["answered_by_guard"] == 0


def _raw(sock: socket.socket, transaction: int, pdu: bytes, unit: int = 9) -> bytes:
    sock.sendall(struct.pack(">HHHB", transaction, 0, len(pdu) + 1, unit) + pdu)
    header = _recv(sock, 7)
    tid, protocol, length, got_unit = struct.unpack(">HHHB", header)
    assert (tid, protocol, got_unit) == (transaction, 0, unit)
    return _recv(sock, length - 1)


def _recv(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        assert chunk, "the server closed the connection"
        data += chunk
    return data


def test_bad_frames_and_unknown_functions_get_exceptions_on_the_same_connection():
    with serve(port=0, mode="stepped", interval=INTERVAL) as address:
        sock = socket.create_connection(address, timeout=10)
        cases = [
            (bytes([0x01, 0, 0, 0, 8]), 0x81, 0x01),  # read coils
            (bytes([0x06, 0, 0, 0, 1]), 0x86, 0x01),  # write single register
            (bytes([0x2B, 0x0E, 0x01, 0x00]), 0xAB, 0x01),  # device identification
            (bytes([0x42]), 0xC2, 0x01),  # no such function
            (bytes([0x10, 0, 0, 0, 2, 2, 0, 0]), 0x90, 0x03),  # byte count != 2 x quantity
            (bytes([0x10, 0, 0, 0, 1, 2, 0]), 0x90, 0x03),  # fewer data bytes than counted
            (bytes([0x04, 0, 0, 0, 0]), 0x84, 0x03),  # quantity 0
            (bytes([0x04, 0, 0, 0, 9]), 0x84, 0x02),  # past the status block
            (bytes([0x03, 0x07, 0xD8, 0, 1]), 0x83, 0x02),  # past the RTU status block
            (bytes([0x10, 0x07, 0xD0, 0, 1, 2, 0, 0]), 0x90, 0x02),  # write to status
            (bytes([0x10, 0, 0, 0, 1, 2, 0x80, 0]), 0x90, 0x03),  # reserved bit set
        ]
        for n, (pdu, function, code) in enumerate(cases, start=1):
            assert _raw(sock, n, pdu) == bytes([function, code]), pdu.hex()
        # Still serving on the same connection, a frame split in three pieces included.
        frame = struct.pack(">HHHB", 99, 0, 6, 9) + bytes([0x04, 0, 0, 0, 8])
        for piece in (frame[:3], frame[3:8], frame[8:]):
            sock.sendall(piece)
            time.sleep(0.05)
        assert _recv(sock, 7 + 18)[7:9] == bytes([0x04, 16])
        sock.close()
        # A frame that is not Modbus TCP closes only its own connection.
        bad = socket.create_connection(address, timeout=10)
        bad.sendall(struct.pack(">HHHB", 1, 5, 6, 9) + bytes([0x04, 0, 0, 0, 8]))
        assert bad.recv(16) == b""
        bad.close()
        client = _client(address)
        assert len(_status(client)) == 16
        client.close()


def _soak(address: tuple[str, int], requests: int, clients: int = 4) -> None:
    """``clients`` threads, one writing commands between its reads, sharing ``requests``."""
    errors: list[str] = []

    def run(k: int) -> None:
        client = _client(address)
        try:
            for i in range(requests // clients):
                if k == 0 and i % 4 == 0:
                    position = 255 if (i // 40) % 2 else 0
                    _command(client, [0x09, 0, 0, position, 255, 100] + [0] * 9)
                else:
                    _status(client, [0, 0x07D0][i % 2], unit=k, fc=[3, 4][i % 2])
        except Exception as e:  # noqa: BLE001 - reported below with the client
            errors.append(f"client {k}: {e!r}")
        finally:
            client.close()

    threads = [threading.Thread(target=run, args=(k,)) for k in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not errors, errors


def _soak_leaks_nothing(requests: int) -> dict[str, float]:
    process = psutil.Process()
    with GripperServer(port=0, object="cube_60", mode="realtime") as server:
        client = _client(server.address)
        _command(client, [0x01] + [0] * 14)
        client.close()
        _soak(server.address, 400)  # warm-up: allocator pools, pymodbus, the runtime
        before = process.memory_info().rss
        _soak(server.address, requests)
        after = process.memory_info().rss
        for _ in range(100):
            if server.stats()["connections_open"] == 0:
                break
            time.sleep(0.02)
        stats = server.stats()
    assert stats["connections_open"] == 0, stats
    assert stats["requests"] >= requests
    assert stats["exceptions"] == 0 and stats["closed_timed_out"] == 0, stats
    growth = (after - before) / 2**20
    assert growth < 8.0, f"RSS grew {growth:.1f} MiB over {requests} requests"
    return {"before_mib": before / 2**20, "after_mib": after / 2**20}


def test_a_short_soak_of_four_clients_leaks_nothing():
    _soak_leaks_nothing(2_000)


@pytest.mark.slow
def test_the_10000_request_soak_leaks_nothing():
    memory = _soak_leaks_nothing(10_000)
    print(f"soak RSS: {memory['before_mib']:.1f} MiB before, {memory['after_mib']:.1f} after")


def test_the_context_manager_gives_the_bound_port_and_frees_it():
    with serve(port=0, mode="stepped", interval=INTERVAL) as (host, port):
        assert host == "127.0.0.1" and port > 0
        socket.create_connection((host, port), timeout=5).close()
    with pytest.raises(OSError):
        socket.create_connection((host, port), timeout=5)
    server = GripperServer(port=0, mode="stepped", interval=INTERVAL)
    assert server.close() is not None and server.closed
    assert server.close() is None
    with pytest.raises(TriGraspError, match="closed"):
        server.stats()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mode": "stepped", "interval": 0.003}, "interval"),
        ({"mode": "warp"}, "mode"),
        ({"object": "no_such_object"}, "object"),
        ({"host": "256.1.1.1"}, "256.1.1.1"),
        ({"max_connections": 0}, "max_connections"),
    ],
)
def test_bad_settings_name_the_setting(kwargs, match):
    with pytest.raises(TriGraspError, match=match):
        GripperServer(port=0, **kwargs)


def test_a_taken_port_is_an_error_naming_the_address():
    with serve(port=0, mode="stepped", interval=INTERVAL) as (_, port):
        with pytest.raises(_native.GripperServerError, match=f"127.0.0.1:{port}"):
            GripperServer(port=port)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_the_command_serves_until_a_signal_and_records(tmp_path, sig):
    log = tmp_path / "session.mcap"
    proc = subprocess.Popen(
        [TRIGRASP, "gripper", "serve", "--port", "0", "--object", "cube_60"]
        + ["--mode", "stepped", "--interval", "0.02", "--record", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert "serving the simulated Robotiq 3F on 127.0.0.1:" in line, line
        port = int(line.split("127.0.0.1:")[1].split()[0])
        client = _client(("127.0.0.1", port))
        _command(client, [0x01] + [0] * 14)
        for _ in range(20):
            _status(client)
        client.close()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert f"stopped by {signal.Signals(sig).name}: 21 requests from 1 connections" in out
    summary = _native.mcap_summary(str(log))
    topics = {c["topic"]: c["messages"] for c in summary["channels"]}
    assert topics["/gripper/command"] == 1
    assert topics["/gripper/status"] == topics["/gripper/joints"] > 10


def test_the_command_refuses_two_objects(tmp_path):
    mesh = tmp_path / "m.obj"
    mesh.write_text("v 0 0 0\n")
    done = subprocess.run(
        [TRIGRASP, "gripper", "serve", "--object", "cube_60", "--object-mesh", str(mesh)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "exclude each other" in done.stderr


def _cube_obj(path: Path, edge: float) -> Path:
    """A closed cube mesh of ``edge`` metres resting on z = 0, as an OBJ file."""
    h = edge / 2
    vertices = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (0.0, edge)]
    faces = [
        (1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6),
    ]  # fmt: skip
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    for a, b, c, d in faces:
        lines += [f"f {a} {b} {c}", f"f {a} {c} {d}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_mesh_object_is_closed_on_like_a_built_in(tmp_path, monkeypatch):
    monkeypatch.setenv("TRIGRASP_CACHE_DIR", str(tmp_path / "cache"))
    mesh = _cube_obj(tmp_path / "block.obj", 0.06)
    with serve(port=0, object_mesh=mesh, mode="stepped", interval=INTERVAL) as address:
        client = _client(address)

        def read() -> list[int]:
            return _status(client)

        _command(client, [0x01] + [0] * 14)
        _until(read, lambda s: GIMC(s) == 3, 6.0)
        _command(client, [0x09, 0, 0, 255, 255, 100] + [0] * 9)
        status = _until(read, lambda s: GSTA(s) != 0, 4.0)
        assert GDT(status)[:3] == [2, 2, 2], status
        client.close()
