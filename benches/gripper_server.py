"""Figures of ``trigrasp gripper serve`` on loopback (docs/benchmarks.md).

1. Request latency: one client, raw sockets (no client library in the timing), FC04 reads of
   the 8 status registers and FC16 writes of the 8 command registers, sequential, against a
   real-time server holding the cube; median and 99th percentile of the round trip.
2. Real-time factor while serving a closing grasp: the gripper activated, then closed on the
   cube (and left squeezing it, 2 s in all) while one client polls the status at 100 Hz and
   three more read as fast as they can; simulated over wall-clock time across those 2 s,
   with the mean compute time of a physics step (the 2 ms timestep over it is the headroom)
   and the largest lag behind the wall clock.
3. Soak: ``trigrasp gripper serve`` in its own process; four concurrent clients share 10,000
   requests (one of them writing every fourth); the server process's RSS before and after,
   and its connection count after (from its stop line).

Run from the repository root with the project's venv::

    .venv/bin/python benches/gripper_server.py --out benches/results/gripper_server.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import statistics
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import psutil

from trigrasp.gripper import GripperServer

TRIGRASP = str(Path(sys.executable).with_name("trigrasp"))
READ = bytes([0x04, 0x00, 0x00, 0x00, 0x08])


def _write_pdu(registers: list[int]) -> bytes:
    return bytes([0x10, 0, 0, 0, len(registers), 2 * len(registers)]) + b"".join(
        struct.pack(">H", r) for r in registers
    )


class RawClient:
    """One Modbus TCP connection: a request out, its whole response in."""

    def __init__(self, address: tuple[str, int]) -> None:
        self.sock = socket.create_connection(address, timeout=10)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.tid = 0

    def call(self, pdu: bytes) -> bytes:
        """Sends ``pdu``, returns the response PDU."""
        self.tid = (self.tid + 1) & 0xFFFF
        self.sock.sendall(struct.pack(">HHHB", self.tid, 0, len(pdu) + 1, 0) + pdu)
        data = b""
        while len(data) < 7 or len(data) < 6 + struct.unpack(">H", data[4:6])[0]:
            chunk = self.sock.recv(512)
            if not chunk:
                raise ConnectionError("the server closed the connection")
            data += chunk
        return data[7:]

    def status(self) -> bytes:
        """The 16 status bytes (FC04 at 0)."""
        answer = self.call(READ)
        return answer[2:]

    def close(self) -> None:
        """Closes the connection."""
        self.sock.close()


def _percentiles(samples_ns: list[int]) -> dict[str, float]:
    ordered = sorted(samples_ns)
    p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
    return {
        "median_us": statistics.median(ordered) / 1e3,
        "p99_us": p99 / 1e3,
        "max_us": ordered[-1] / 1e3,
        "requests": len(ordered),
    }


def latency(requests: int) -> dict[str, Any]:
    """Round trips of FC04 reads and FC16 writes, one client, real time, cube in the hand."""
    with GripperServer(port=0, object="cube_60", mode="realtime") as server:
        client = RawClient(server.address)
        for _ in range(200):
            client.status()
        out: dict[str, Any] = {}
        for name, pdu in [("read_fc04", READ), ("write_fc16", _write_pdu([0x0100] + [0] * 7))]:
            samples = []
            for _ in range(requests):
                start = time.perf_counter_ns()
                client.call(pdu)
                samples.append(time.perf_counter_ns() - start)
            out[name] = _percentiles(samples)
        client.close()
        out["server"] = server.stats()
    return out


def closing_grasp() -> dict[str, Any]:
    """The real-time factor kept across a close on the cube, under four polling clients."""
    with GripperServer(port=0, object="cube_60", mode="realtime") as server:
        driver = RawClient(server.address)
        driver.call(_write_pdu([0x0100] + [0] * 7))
        while (driver.status()[0] >> 4) & 0x03 != 3:
            time.sleep(0.01)
        stop = threading.Event()
        counts = [0, 0, 0]

        def hammer(k: int) -> None:
            c = RawClient(server.address)
            while not stop.is_set():
                c.status()
                counts[k] += 1
            c.close()

        threads = [threading.Thread(target=hammer, args=(k,)) for k in range(3)]
        for t in threads:
            t.start()
        time.sleep(0.2)
        before = server.stats()
        wall0 = time.monotonic()
        driver.call(_write_pdu([0x0900, 0x00FF, 0xFF96, 0, 0, 0, 0, 0]))
        polls = 0
        closed_after = None
        while time.monotonic() - wall0 < 2.0:
            status = driver.status()
            polls += 1
            if closed_after is None and polls > 10 and (status[0] >> 6) & 0x03 != 0:
                closed_after = time.monotonic() - wall0
            time.sleep(0.01)
        after = server.stats()
        stop.set()
        for t in threads:
            t.join()
        driver.close()
    sim = after["sim_time_s"] - before["sim_time_s"]
    wall = after["wall_time_s"] - before["wall_time_s"]
    return {
        "fingers_stopped_after_s": closed_after,
        "closing_sim_s": sim,
        "closing_wall_s": wall,
        "realtime_factor": sim / wall,
        "step_work_us": after["step_work_s"] * 1e6,
        "headroom": 0.002 / after["step_work_s"],
        "max_lag_ms": after["max_lag_s"] * 1e3,
        "clock_resets": after["clock_resets"],
        "driver_polls": polls,
        "reads_of_the_other_three": sum(counts),
        "final_status_hex": status.hex(),
    }


def soak(requests: int, clients: int = 4) -> dict[str, Any]:
    """The server in its own process; its RSS before and after ``requests`` shared requests."""
    proc = subprocess.Popen(
        [TRIGRASP, "gripper", "serve", "--port", "0", "--object", "cube_60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    port = int(line.split("127.0.0.1:")[1].split()[0])
    address = ("127.0.0.1", port)
    server = psutil.Process(proc.pid)

    def run(n: int, k: int) -> None:
        c = RawClient(address)
        for i in range(n):
            if k == 0 and i % 4 == 0:
                position = 0xFF if (i // 40) % 2 else 0x00
                c.call(_write_pdu([0x0900, position, 0xFF64, 0, 0, 0, 0, 0]))
            else:
                c.status()
        c.close()

    def round_of(n: int) -> float:
        threads = [threading.Thread(target=run, args=(n // clients, k)) for k in range(clients)]
        start = time.monotonic()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        return time.monotonic() - start

    round_of(400)  # warm-up: the runtime's and the allocator's first buffers
    time.sleep(0.5)
    before = server.memory_info().rss
    seconds = round_of(requests)
    time.sleep(0.5)
    after = server.memory_info().rss
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    return {
        "requests": requests,
        "clients": clients,
        "seconds": seconds,
        "rss_before_mib": before / 2**20,
        "rss_after_mib": after / 2**20,
        "stop_line": out.strip().splitlines()[-1],
    }


def main() -> None:
    """Measures, prints and writes the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=5000, help="latency requests per kind")
    parser.add_argument("--soak", type=int, default=10_000, help="soak requests")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    result = {
        "machine": f"{platform.processor() or platform.machine()}, {psutil.cpu_count()} cores",
        "load_average_1min": os.getloadavg()[0],
        "latency": latency(args.requests),
        "closing_grasp": closing_grasp(),
        "soak": soak(args.soak),
    }
    print(f"load average {result['load_average_1min']:.1f} on {result['machine']}")
    lat = result["latency"]
    for name in ("read_fc04", "write_fc16"):
        r = lat[name]
        print(f"{name}: median {r['median_us']:.0f} us, p99 {r['p99_us']:.0f} us")
    g = result["closing_grasp"]
    print(
        f"closing grasp: real-time factor {g['realtime_factor']:.3f} over"
        f" {g['closing_wall_s']:.2f} s (fingers stopped on the cube after"
        f" {g['fingers_stopped_after_s']:.2f} s), {g['step_work_us']:.0f} us per 2 ms step"
        f" (headroom {g['headroom']:.1f}x), max lag {g['max_lag_ms']:.1f} ms"
    )
    s = result["soak"]
    print(
        f"soak: {s['requests']} requests, {s['clients']} clients, {s['seconds']:.1f} s; server RSS"
        f" {s['rss_before_mib']:.1f} -> {s['rss_after_mib']:.1f} MiB; {s['stop_line']}"
    )
    if args.out:
        args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
