"""A closed-loop HTTP/1.1 load generator: ``connections`` keep-alive connections, each sending
one request, reading the whole answer, and sending the next, for ``duration_s``.

Written on asyncio streams with the request bytes made once and only the status line and
``Content-Length`` parsed, so that one core of client drives far more requests than one
gateway process can answer (httpx spends several times more CPU per request): the gateway,
not the client, is what gets measured. The client's own CPU use is reported so that this can
be checked.
"""

import asyncio
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class LoadResult:
    """Latencies (seconds) of the requests answered inside the measured window."""

    duration_s: float
    connections: int
    latencies: list[float] = field(default_factory=list)
    statuses: Counter[int] = field(default_factory=Counter)
    client_cpu_s: float = 0.0  # this process's CPU time over the measured window
    probed: float = 0.0  # how much the probe's value grew over the measured window

    @property
    def requests_per_s(self) -> float:
        return len(self.latencies) / self.duration_s

    def percentile_ms(self, q: float) -> float:
        """The ``q``-th percentile (0-100) of the latencies, nearest rank, in milliseconds."""
        ordered = sorted(self.latencies)
        return ordered[max(0, math.ceil(q / 100 * len(ordered)) - 1)] * 1e3


def request_bytes(host: str, port: int, path: str, headers: dict[str, str]) -> bytes:
    lines = [f"GET {path} HTTP/1.1", f"Host: {host}:{port}", *(f"{k}: {v}" for k, v in headers.items())]
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1")


async def _read_response(reader: asyncio.StreamReader) -> int:
    """Read one response with a ``Content-Length`` body; returns its status."""
    head = await reader.readuntil(b"\r\n\r\n")
    status = int(head[9:12])
    length = 0
    for line in head.split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == b"content-length":
            length = int(value)
    if length:
        await reader.readexactly(length)
    return status


async def _connection(host: str, port: int, request: bytes, start: float, stop: float, result: LoadResult) -> None:
    reader, writer = await asyncio.open_connection(host, port)
    try:
        while True:
            sent = time.perf_counter()
            if sent >= stop:
                break
            writer.write(request)
            status = await _read_response(reader)
            answered = time.perf_counter()
            if sent >= start:  # requests of the warm-up are not counted
                result.latencies.append(answered - sent)
                result.statuses[status] += 1
    finally:
        writer.close()
        await writer.wait_closed()


async def _window(start: float, stop: float, probe: Callable[[], float], result: LoadResult) -> None:
    """Read this process's CPU time and the probe when the window opens and when it closes."""
    await asyncio.sleep(start - time.perf_counter())
    cpu, value = time.process_time(), probe()
    await asyncio.sleep(stop - time.perf_counter())
    result.client_cpu_s, result.probed = time.process_time() - cpu, probe() - value


async def _run(
    host: str,
    port: int,
    request: bytes,
    connections: int,
    warmup_s: float,
    duration_s: float,
    probe: Callable[[], float],
) -> LoadResult:
    result = LoadResult(duration_s=duration_s, connections=connections)
    start = time.perf_counter() + warmup_s
    await asyncio.gather(
        _window(start, start + duration_s, probe, result),
        *(_connection(host, port, request, start, start + duration_s, result) for _ in range(connections)),
    )
    return result


def run_load(
    host: str,
    port: int,
    path: str,
    headers: dict[str, str],
    connections: int = 8,
    warmup_s: float = 1.0,
    duration_s: float = 10.0,
    probe: Callable[[], float] = lambda: 0.0,
) -> LoadResult:
    """GET ``path`` from ``connections`` connections for ``warmup_s`` + ``duration_s``; only the
    requests sent after the warm-up count. ``probe`` (the server's CPU time, say) is read when
    the measured window opens and closes."""
    request = request_bytes(host, port, path, headers)
    return asyncio.run(_run(host, port, request, connections, warmup_s, duration_s, probe))
