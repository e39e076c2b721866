"""Soak tests, bounded in count and time: memory stays flat over long runs, and the
viewer keeps answering under many updates from several clients.

* 10^6 compiled control steps (``plan_step`` in a numba loop) and a 10^5-step
  recorded simulation, repeated: resident memory (RSS) and Python allocations
  (tracemalloc) stay within 5 % of their level after the first round.
* ``redundancy view panda`` on loopback, driven by 4 concurrent websocket clients
  that speak the viewer page's own protocol (the slider updates a browser sends):
  2,000 updates, no exception in the server, and ``/`` still answered within 200 ms.
"""

from __future__ import annotations

import asyncio
import gc
import os
import random
import socket
import subprocess
import sys
import time
import tracemalloc
import urllib.request
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest

import redundancy as rd
from redundancy.control.plan import plan_step
from redundancy.control.registry import make_controller
from redundancy.simulation import simulate
from redundancy.simulation.trajectory import Hold

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
PAGE = os.sysconf("SC_PAGE_SIZE")
Q0_PANDA = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])


def rss() -> int:
    """Resident memory of this process [bytes] (Linux /proc)."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * PAGE


@numba.njit(cache=True)
def _run_plan(q, pose, v, floats, ints, scratch, law, qdot, steps, dt):  # type: ignore[no-untyped-def]
    acc = 0.0
    for _ in range(steps):
        plan_step(q, pose, v, floats, ints, scratch, law, qdot)
        for i in range(q.shape[0]):
            q[i] += dt * qdot[i]
        acc += qdot[0]
    return acc


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="10^6 steps need the compiled kernels")
def test_a_million_compiled_steps_keep_memory_flat() -> None:
    panda = rd.get_model("panda")
    ctrl = make_controller("manipulability", panda, k1=0.5)
    plan = ctrl.plan
    assert plan is not None
    q = Q0_PANDA.copy()
    pose = rd.tool_pose(panda, q).copy()
    v = np.zeros(6)
    qdot = np.zeros(panda.n)
    _run_plan(q, pose, v, plan.floats, plan.ints, plan.scratch, plan.law, qdot, 1000, 1e-3)
    gc.collect()
    base = rss()
    samples = []
    for _ in range(10):  # 10 x 10^5 = 10^6 steps
        _run_plan(q, pose, v, plan.floats, plan.ints, plan.scratch, plan.law, qdot, 100_000, 1e-3)
        samples.append(rss())
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(plan.info))
    # the null-space motion held the tool (a real run, not a no-op)
    assert np.linalg.norm(rd.tool_pose(panda, q)[:3, 3] - pose[:3, 3]) < 1e-3
    print(f"10^6 steps: RSS {base / 2**20:.1f} MiB before, {max(samples) / 2**20:.1f} MiB at most")
    assert max(samples) <= 1.05 * base, (base, samples)


def test_a_long_recorded_simulation_keeps_memory_flat() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    ctrl = make_controller("manipulability", arm, k1=1.0)
    q0 = np.radians([-90.0, 175.0, 0.0])

    def run() -> rd.simulation.Result:
        return simulate(ctrl, Hold(), q0, duration=1000.0, dt=0.01)  # 10^5 steps

    run()  # compile and warm up
    gc.collect()
    tracemalloc.start()
    try:
        peaks, current, resident = [], [], []
        for _ in range(4):
            tracemalloc.reset_peak()
            result = run()
            assert len(result) == 100_001 and result.completed
            assert np.all(np.isfinite(result.w)) and result.w[-1] >= result.w[0]
            del result
            gc.collect()
            cur, peak = tracemalloc.get_traced_memory()
            peaks.append(peak)
            current.append(cur)
            resident.append(rss())
    finally:
        tracemalloc.stop()
    print(f"10^5-step runs: tracemalloc peaks {[p // 2**10 for p in peaks]} KiB, "
          f"RSS {[r // 2**20 for r in resident]} MiB")  # fmt: skip
    # every round allocates the same (the recorded series) and keeps nothing
    assert max(peaks) <= 1.05 * peaks[0], peaks
    assert max(current) <= current[0] + 0.05 * peaks[0], current
    assert max(resident) <= 1.05 * resident[0], resident


# -- the viewer under load --------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _get_ms(url: str) -> float:
    t0 = time.perf_counter()
    with urllib.request.urlopen(url, timeout=5) as resp:
        assert resp.status == 200
        resp.read()
    return 1000 * (time.perf_counter() - t0)


def _decode(raw: bytes) -> list[dict[str, Any]]:
    """The messages of one frame of the viewer's wire format (zstd msgpack + buffers)."""
    import msgspec
    import zstandard

    n = int.from_bytes(raw[:8], "little")
    c = int.from_bytes(raw[8:16], "little")
    inner = msgspec.msgpack.decode(
        zstandard.ZstdDecompressor().decompress(raw[16 : 16 + c], max_output_size=n)
    )
    return list(inner["messages"])


async def _client(url: str, updates: int, seed: int, counts: dict[str, int]) -> None:
    """One page: wait for the sliders, then move them ``updates`` times."""
    import msgspec
    import viser
    import websockets

    rng = random.Random(seed)
    async with websockets.connect(
        url, subprotocols=[websockets.Subprotocol(f"viser-v{viser.__version__}")], max_size=None
    ) as ws:
        sliders: dict[str, dict[str, Any]] = {}

        async def receive() -> None:
            async for raw in ws:
                assert isinstance(raw, bytes)
                for m in _decode(raw):
                    counts["received"] += 1
                    if m["type"] == "GuiSliderMessage":
                        sliders[m["uuid"]] = m["props"]

        reader = asyncio.create_task(receive())
        t0 = time.monotonic()
        while len(sliders) < 8:  # 7 joints and the self-motion slider
            assert time.monotonic() - t0 < 30, "the page's sliders did not arrive"
            await asyncio.sleep(0.05)
        ids = sorted(sliders)
        for _ in range(updates):
            uid = rng.choice(ids)
            lo, hi = float(sliders[uid]["min"]), float(sliders[uid]["max"])
            value = rng.uniform(lo, hi)
            msg = {"type": "GuiUpdateMessage", "uuid": uid, "updates": {"value": value}}
            await ws.send(msgspec.msgpack.encode(msg))
            counts["sent"] += 1
            await asyncio.sleep(0.004)
        await asyncio.sleep(1.0)  # let the server's answers arrive
        reader.cancel()


def test_viewer_answers_under_2000_updates_from_4_clients(tmp_path: Path) -> None:
    pytest.importorskip("viser")
    pytest.importorskip("websockets")
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    err = tmp_path / "viewer.err"
    with err.open("w") as ferr:
        proc = subprocess.Popen(
            [sys.executable, "-m", "redundancy", "view", "panda", "--port", str(port)],
            stdout=subprocess.PIPE, stderr=ferr, text=True, env=env, cwd=tmp_path,
        )  # fmt: skip
        try:
            assert proc.stdout is not None
            t0 = time.monotonic()
            for line in proc.stdout:
                if line.startswith("viewer for"):
                    break
                assert time.monotonic() - t0 < 120, "the viewer did not start"
            url = f"http://127.0.0.1:{port}/"
            idle = min(_get_ms(url) for _ in range(3))
            counts = {"sent": 0, "received": 0}

            async def load() -> list[float]:
                clients = [
                    _client(f"ws://127.0.0.1:{port}", 500, seed, counts) for seed in range(4)
                ]
                tasks = [asyncio.create_task(c) for c in clients]
                during = []
                while not all(t.done() for t in tasks):
                    during.append(await asyncio.to_thread(_get_ms, url))
                    await asyncio.sleep(0.5)
                await asyncio.gather(*tasks)
                return during

            during = asyncio.run(load())
            after = [_get_ms(url) for _ in range(5)]
            assert proc.poll() is None, "the viewer died"
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    log = err.read_text()
    assert counts["sent"] == 2000
    # the server answered the moves with scene updates (it did the work); how many messages
    # that makes depends on how busy the loop is, since viser sends a client's queued updates
    # together (1970-3100 for the 2000 moves in runs on this 2-core machine), so the bound
    # is half the moves, not one message per move
    assert counts["received"] > counts["sent"] // 2
    assert "Traceback" not in log and "Error" not in log, log[-2000:]
    print(f"GET / idle {idle:.1f} ms, during load max {max(during):.1f} ms, after {after}")
    assert min(after) < 200.0 and sorted(after)[2] < 200.0, (during, after)
