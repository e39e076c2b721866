"""The web viewer in a real headless Chromium (system package) driven by Playwright.

The browser tests drive the page as a person would: the mouse drags the target
gizmo (its pixel position projected with the camera the page reports), the
keyboard moves sliders, screenshots are read pixel by pixel.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import redundancy as rd

pytest.importorskip("viser")
sync_api = pytest.importorskip("playwright.sync_api")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    if os.environ.get("CI"):
        raise RuntimeError("CI must install chromium (see .ci/run)")
    pytest.skip("no system chromium", allow_module_level=True)

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--use-gl=swiftshader", "--enable-unsafe-swiftshader"]  # fmt: skip
VIEWPORT = {"width": 1280, "height": 800}
PANDA_Q0 = [0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4]
ROOT = Path(__file__).resolve().parents[1]


def _wait(cond: Callable[[], Any], timeout: float = 60.0, what: str = "condition") -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"{what} not met in {timeout} s")
        time.sleep(0.05)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _open(browser: Any, viewer: Any) -> Any:
    """A page on the viewer, once the panel shows and the camera has been reported."""
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(viewer.url)
    page.get_by_text("condition number").first.wait_for(timeout=60_000)
    _wait(lambda: len(viewer.server.get_clients()) > 0, what="client connected")
    client = next(iter(viewer.server.get_clients().values()))
    _wait(lambda: client.camera.update_timestamp > 0, what="camera reported")
    # meshes, plots and the follow law's kernels (compiled on a cold numba cache)
    assert viewer.wait_ready(timeout=600), "the viewer's background preparation did not end"
    # the scene fades in: wait until two screenshots a moment apart agree
    last = b""
    for _ in range(40):
        page.wait_for_timeout(300)
        now = page.screenshot()
        if now == last:
            break
        last = now
    return page


def _camera(viewer: Any) -> Any:
    return next(iter(viewer.server.get_clients().values())).camera


def _project(viewer: Any, p: Any) -> np.ndarray:
    """Pixel (x, y) of world point p in the page's canvas (OpenCV camera frame of viser)."""
    from viser import transforms as tf

    cam = _camera(viewer)
    R = tf.SO3(np.asarray(cam.wxyz)).as_matrix()
    pc = R.T @ (np.asarray(p, float) - np.asarray(cam.position))
    H, W = cam.image_height, cam.image_width
    f = 0.5 * H / np.tan(0.5 * cam.fov)
    return np.array([W / 2 + f * pc[0] / pc[2], H / 2 + f * pc[1] / pc[2]])


def _drag(page: Any, start: np.ndarray, end: np.ndarray, steps: int = 25) -> None:
    page.mouse.move(float(start[0]), float(start[1]))
    page.mouse.down()
    for k in range(1, steps + 1):
        p = start + (end - start) * k / steps
        page.mouse.move(float(p[0]), float(p[1]))
        page.wait_for_timeout(40)
    page.mouse.up()


def _drag_gizmo(page: Any, viewer: Any, axis: int, pixels: float) -> np.ndarray:
    """Drag the gizmo's arrow along world axis ``axis`` by ``pixels`` on the screen (towards
    the arrow's tip); the target's new position."""
    before = np.asarray(viewer.target.position, float).copy()
    e = np.eye(3)[axis]
    grab = _project(viewer, before + 0.6 * viewer.target.scale * e)
    tip = _project(viewer, before + 0.9 * viewer.target.scale * e)
    d = (tip - grab) / np.linalg.norm(tip - grab)
    _drag(page, grab, grab + pixels * d)
    _wait(lambda: np.linalg.norm(np.asarray(viewer.target.position) - before) > 1e-3,
          what="the gizmo moved")  # fmt: skip
    return np.asarray(viewer.target.position, float).copy()


def _room(viewer: Any, axis: int) -> float:
    """Pixels from the gizmo's arrow to the window's edge along the arrow's direction."""
    p = np.asarray(viewer.target.position, float)
    e = np.eye(3)[axis]
    grab = _project(viewer, p + 0.6 * viewer.target.scale * e)
    tip = _project(viewer, p + 0.9 * viewer.target.scale * e)
    d = (tip - grab) / np.linalg.norm(tip - grab)
    size = np.array([VIEWPORT["width"] - 340, VIEWPORT["height"]])  # left of the panel
    t = [((size[i] - 10 - grab[i]) if d[i] > 0 else (grab[i] - 10)) / abs(d[i])
         for i in range(2) if abs(d[i]) > 1e-9]  # fmt: skip
    return float(min(t))


def _within_limits(robot: Any, trace: Any) -> bool:
    Q = np.array(list(trace))
    return bool(np.all(robot.lower <= Q) and np.all(robot.upper >= Q))


def _image_of(page: Any, alt_text: str) -> np.ndarray:
    """The pixels of the panel image whose row label is ``alt_text``."""
    from io import BytesIO

    from PIL import Image

    img = page.locator(f"xpath=//*[normalize-space(text())='{alt_text}']/following::img[1]")
    return np.asarray(Image.open(BytesIO(img.screenshot())).convert("RGB"), dtype=np.int16)


def _shot(page: Any, path: Path) -> np.ndarray:
    from PIL import Image

    page.screenshot(path=str(path))
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


# -- drag-follow ------------------------------------------------------------------
@pytest.mark.slow
def test_drag_follows_within_limits(browser: Any, tmp_path: Path) -> None:
    """A mouse drag of the Panda's gizmo: the tool reaches the target to 1 mm, joints
    inside their limits at every step; the README's picture is this page."""
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    try:
        page = _open(browser, viewer)
        start = viewer.tool_position
        target = _drag_gizmo(page, viewer, 2, 70)  # up
        assert 0.03 < np.linalg.norm(target - start) < 0.3  # a real move, a reachable one
        _wait(lambda: viewer.follow_status is not None
              and viewer.follow_status.state != "moving", what="the follow ended")  # fmt: skip
        status = viewer.follow_status
        assert status is not None and status.state == "arrived", status
        assert np.linalg.norm(viewer.tool_position - target) < 1e-3
        assert len(viewer.follow_trace) > 5 and _within_limits(panda, viewer.follow_trace)
        page.get_by_text("target reached").first.wait_for(timeout=10_000)
        # the gizmo is where the tool is, the read-outs are the new posture's
        page.wait_for_timeout(800)
        w = rd.manipulability(panda, viewer.q)
        page.get_by_text(f"w = {w:.4g}").first.wait_for(timeout=10_000)
        close = page.locator(".mantine-Notification-closeButton")  # the software-WebGL notice
        for i in range(close.count()):
            close.nth(i).click()
        page.wait_for_timeout(500)
        shot = _shot(page, tmp_path / "viewer.png")
        assert shot.std() > 10.0
        if os.environ.get("REDUNDANCY_README_SHOT"):
            (ROOT / "docs" / "images").mkdir(parents=True, exist_ok=True)
            shutil.copy(tmp_path / "viewer.png", ROOT / "docs" / "images" / "viewer.png")
        page.close()
    finally:
        viewer.close()


@pytest.mark.slow
def test_drag_beyond_reach_stops_at_the_closest_point_within_limits(
    browser: Any,
) -> None:
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    try:
        page = _open(browser, viewer)
        tool = viewer.tool_position
        shoulder = rd.forward_kinematics(panda, viewer.q)[1, :3, 3]
        # away from the base along y to the window's edge, then up to the top edge
        _drag_gizmo(page, viewer, 1, _room(viewer, 1))
        target = _drag_gizmo(page, viewer, 2, _room(viewer, 2))
        # beyond reach: the tool is at most 0.86 m from the shoulder (200,000 random postures)
        assert np.linalg.norm(target - shoulder) > 0.92
        _wait(lambda: viewer.follow_status is not None
              and viewer.follow_status.state != "moving", timeout=90,
              what="the follow ended")  # fmt: skip
        status = viewer.follow_status
        assert status is not None and status.state == "out of reach", status
        assert _within_limits(panda, viewer.follow_trace)
        page.get_by_text("target out of reach").first.wait_for(timeout=10_000)
        # the tool got as close as it could: much closer than where it started
        assert status.position_error < np.linalg.norm(target - tool) - 0.2
        page.close()
    finally:
        viewer.close()


# -- the planar ellipse, the plots ------------------------------------------------
@pytest.mark.slow
def test_planar_ellipse_colour_is_around_the_tool(browser: Any, tmp_path: Path) -> None:
    from redundancy.viewer import RobotViewer, free_port
    from redundancy.viewer.ellipsoids import KINDS

    robot = rd.get_model("yoshikawa-fig3")
    viewer = RobotViewer(robot, port=free_port())
    try:
        page = _open(browser, viewer)
        img = _shot(page, tmp_path / "fig3.png")
        x, y = _project(viewer, viewer.tool_position).round().astype(int)
        box = img[max(y - 60, 0) : y + 60, max(x - 60, 0) : x + 60].reshape(-1, 3)
        r, g, _ = KINDS["velocity"].color
        # the fill over the white plane: its hue, lit and blended (orange: R > G > B)
        near = ((np.abs(box[:, 0] - r) < 45) & (np.abs(box[:, 1] - g) < 60)
                & (box[:, 2] < 110))  # fmt: skip
        assert near.sum() > 60, f"{near.sum()} ellipse-coloured pixels near the tool"
        # and not everywhere: the far corner of the plane has none
        corner = img[700:790, 120:300].reshape(-1, 3)
        assert ((np.abs(corner[:, 0] - r) < 45) & (np.abs(corner[:, 1] - g) < 60)
                & (corner[:, 2] < 110)).sum() == 0  # fmt: skip
        page.close()
    finally:
        viewer.close()


@pytest.mark.slow
def test_self_motion_plot_marker_moves_with_the_slider(browser: Any) -> None:
    from redundancy.viewer import RobotViewer, free_port

    robot = rd.get_model("yoshikawa-fig3")
    viewer = RobotViewer(robot, port=free_port())
    try:
        page = _open(browser, viewer)
        _wait(lambda: viewer.self_motion_plot is not None, what="self-motion plot")
        page.wait_for_timeout(500)
        before = _image_of(page, "w along the self-motion")
        q0, tool = viewer.q.copy(), viewer.tool_position
        thumb = page.get_by_role("slider", name="self-motion")
        thumb.focus()
        for _ in range(10):
            page.keyboard.press("ArrowRight")
            page.wait_for_timeout(40)
        _wait(lambda: abs(viewer.null_slider.value - 0.2) < 1e-9, what="slider at 0.2")
        page.wait_for_timeout(800)
        after = _image_of(page, "w along the self-motion")
        assert np.abs(viewer.q - q0).max() > 0.1  # the arm moved
        np.testing.assert_allclose(viewer.tool_position, tool, atol=1e-5)  # the tool stayed
        assert before.shape == after.shape and np.abs(after - before).max() > 100
        # the marker is a red column at slider value 0.2 of the plot's x axis
        plot = viewer.self_motion_plot
        col = plot.column(0.2)
        served = plot.with_cursor(0.2)
        assert np.all(served[plot.rows[0] + 2, col] == [214, 39, 40])
        page.close()
    finally:
        viewer.close()


@pytest.mark.slow
def test_replay_plots_change_and_the_panel_fits(browser: Any) -> None:
    """During a replay the run's w against time and the self-motion plot are redrawn,
    and the whole panel fits a 1280 x 800 window."""
    from redundancy.viewer import RobotViewer, free_port

    sc = rd.get_scenario("yoshikawa-fig3")
    # 12 s, so that the replay does not wrap round to t = 0 before the pause is clicked:
    # on this loaded machine that click took 3.4-5.3 s while the page redraws each frame
    run = sc.run("manipulability", duration=12.0)
    viewer = RobotViewer(sc.robot(), port=free_port(), q0=sc.q0)
    try:
        viewer.replay(run)
        page = _open(browser, viewer)
        _wait(lambda: viewer.self_motion_plot is not None, what="self-motion plot")
        page.wait_for_timeout(500)
        time_before = _image_of(page, "w against time")
        motion_before = _image_of(page, "w along the self-motion")
        page.get_by_role("button", name="play").click()
        # play until half a second of the run has been shown (however loaded the machine)
        _wait(lambda: viewer.replay_slider.value > 0.5, what="replay past t = 0.5 s")
        page.get_by_role("button", name="pause").click()
        _wait(lambda: viewer.self_motion_plot is not None, what="self-motion plot")
        page.wait_for_timeout(800)
        assert viewer.replay_slider.value > 0.5
        assert np.abs(_image_of(page, "w against time") - time_before).max() > 100
        assert np.abs(_image_of(page, "w along the self-motion") - motion_before).max() > 100
        # the self-motion curve is the replayed posture's, not the start's
        k = int(np.searchsorted(run.t, viewer.replay_slider.value))
        np.testing.assert_allclose(viewer.q, run.q[min(k, len(run.t) - 1)])
        plot = viewer.self_motion_plot
        assert plot is not None
        assert plot.y[len(plot.y) // 2] == pytest.approx(rd.manipulability(sc.robot(), viewer.q))
        # the panel fits the window: its last element ends above the bottom edge
        bottom = page.locator("img").last.bounding_box()
        assert bottom is not None and bottom["y"] + bottom["height"] <= VIEWPORT["height"]
        page.close()
    finally:
        viewer.close()


# -- labels, keys, boxes ----------------------------------------------------------------
@pytest.mark.slow
def test_sliders_have_names_keys_move_only_the_slider_boxes_fit(browser: Any) -> None:
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    try:
        page = _open(browser, viewer)
        sliders = page.get_by_role("slider")
        names = [sliders.nth(i).get_attribute("aria-label") for i in range(sliders.count())]
        assert names == ["self-motion"] + [j.name for j in panda.joints]
        cam = _camera(viewer)
        before = np.asarray(cam.position).copy()
        q0 = viewer.q.copy()
        page.get_by_role("slider", name="panda_joint1").focus()
        for _ in range(5):
            page.keyboard.press("ArrowRight")
            page.wait_for_timeout(60)
        _wait(lambda: abs(viewer.q[0] - q0[0] - 0.005) < 1e-6, what="joint 1 moved by 5 steps")
        page.wait_for_timeout(800)
        np.testing.assert_allclose(np.asarray(_camera(viewer).position), before, atol=1e-9)
        # values such as 2.55395 fit their boxes
        q = viewer.q.copy()
        q[2], q[5] = -2.55395, 2.55395
        viewer.set_q(q)
        boxes = "() => [...document.querySelectorAll('input')].map(e => [e.value, e.scrollWidth, e.clientWidth])"
        _wait(lambda: any(v[0].startswith("2.55") for v in page.evaluate(boxes)), what="shown")
        shown = page.evaluate(boxes)
        values = [v[0] for v in shown]
        assert any(v.startswith("-2.55") for v in values) and any(
            v.startswith("2.55") for v in values
        )
        assert all(v[1] <= v[2] for v in shown), shown
        page.close()
    finally:
        viewer.close()


def _number_box(page: Any, joint: str) -> Any:
    """The number box next to the slider named ``joint``."""
    return page.locator(f'xpath=//*[@role="slider" and @aria-label="{joint}"]'
                        '/ancestor::*[.//input[@type="text"]][1]//input[@type="text"]').first  # fmt: skip


@pytest.mark.slow
def test_typed_value_is_clamped(browser: Any, tmp_path: Path) -> None:
    """Before: 5, 0.5 and -9 typed into the Panda's boxes for joints 1, 4 and 2 were drawn
    and measured (RobotViewer.q held them, the arm went through the floor). Now each is
    clamped to its limit before it is drawn, the box shows the value applied, the w
    read-out is that posture's, and the joints at a limit are marked on the arm."""
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    try:
        page = _open(browser, viewer)
        typed = {0: 5.0, 3: 0.5, 1: -9.0}
        for i, value in typed.items():
            box = _number_box(page, panda.joints[i].name)
            box.click()
            box.fill(str(value))
            box.press("Enter")
            page.wait_for_timeout(300)
        expect = np.array(PANDA_Q0)
        for i, value in typed.items():
            expect[i] = np.clip(value, panda.lower[i], panda.upper[i])
        _wait(lambda: np.allclose(viewer.q, expect, atol=1e-9), timeout=20,
              what=f"q at the clamped values {expect}, got {viewer.q}")  # fmt: skip
        assert np.all(viewer.q >= panda.lower) and np.all(viewer.q <= panda.upper)
        for i in typed:  # each box shows the value applied
            shown = float(_number_box(page, panda.joints[i].name).input_value())
            assert shown == pytest.approx(expect[i], abs=1e-4)
        w = rd.manipulability(panda, viewer.q)
        page.get_by_text(f"w = {w:.4g}").first.wait_for(timeout=10_000)
        # the three joints at a limit are marked (red spheres on the arm, named in the panel)
        assert list(np.flatnonzero(viewer.scene.near_limits)) == sorted(typed)
        page.get_by_text("near a limit").first.wait_for(timeout=10_000)
        close = page.locator(".mantine-Notification-closeButton")  # the software-WebGL notice
        for k in range(close.count()):
            close.nth(k).click()
        page.wait_for_timeout(800)
        shot = _shot(page, tmp_path / "limits.png")
        red = (shot[..., 0] > 170) & (shot[..., 1] < 110) & (shot[..., 2] < 100)
        assert red[:, : VIEWPORT["width"] - 340].sum() > 50, "no red mark on the arm"
        if os.environ.get("REDUNDANCY_README_SHOT"):
            shutil.copy(tmp_path / "limits.png", ROOT / "docs" / "images" / "viewer-limits.png")
        # the posture folder: "copy q" shows the posture applied, ready to copy
        page.get_by_text("posture", exact=True).first.click()
        page.get_by_role("button", name="copy q").click()
        _wait(lambda: viewer.copied.value.startswith("q = ["), timeout=10, what="q copied")
        line = viewer.copied.value
        page.wait_for_function(
            "t => [...document.querySelectorAll('input')].some(e => e.value === t)", arg=line
        )
        page.get_by_role("button", name="home").scroll_into_view_if_needed()
        page.wait_for_timeout(500)
        _shot(page, tmp_path / "posture.png")
        if os.environ.get("REDUNDANCY_README_SHOT"):
            shutil.copy(tmp_path / "posture.png", ROOT / "docs" / "images" / "viewer-posture.png")
        page.close()
    finally:
        viewer.close()


@pytest.mark.slow
def test_preparing_message(browser: Any) -> None:
    """Before: on an empty numba cache the drag was dead for about 25 s and the panel said
    "drag the gizmo at the tool"; the self-motion slot was empty. Now, until the follow
    law is ready (held back here as a slow compile would), the panel says "preparing
    drag-follow…", the self-motion slot says what it computes, and a drag made meanwhile
    is applied once the law is ready."""
    import threading

    from redundancy.viewer import RobotViewer, free_port
    from redundancy.viewer.app import COMPUTING_CURVE

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    follower = viewer._follower
    gate = threading.Event()
    warm = follower.warm

    def slow_warm(q: Any) -> None:
        gate.wait(120)
        warm(q)

    follower.warm = slow_warm  # type: ignore[method-assign]
    try:
        assert viewer.self_motion_note.content == COMPUTING_CURVE
        assert viewer.self_motion_note.visible
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(viewer.url)
        page.get_by_text("condition number").first.wait_for(timeout=60_000)
        page.get_by_text("preparing drag-follow").first.wait_for(timeout=10_000)
        assert not viewer.follow_ready
        tool, q = viewer.tool_position, viewer.q.copy()
        target = tool + np.array([0.0, 0.0, 0.05])
        _drag_to(viewer, target.tolist())
        time.sleep(1.0)
        np.testing.assert_array_equal(viewer.q, q)  # not yet: the law is not ready
        page.get_by_text("preparing drag-follow").first.wait_for(timeout=10_000)
        _wait(lambda: viewer.self_motion_plot is not None, what="self-motion plot")
        assert not viewer.self_motion_note.visible  # the plot took the note's place
        gate.set()
        _wait(lambda: viewer.follow_status is not None and viewer.follow_status.state == "arrived",
              what="the early drag applied")  # fmt: skip
        assert viewer.follow_ready
        np.testing.assert_allclose(viewer.tool_position, target, atol=1e-3)
        page.get_by_text("target reached").first.wait_for(timeout=10_000)
        assert page.get_by_text("preparing drag-follow").count() == 0
        page.close()
    finally:
        gate.set()
        viewer.close()


def _time_view_command(browser: Any, env: dict[str, str]) -> tuple[float, float, str]:
    """(address line, panel shown) [s] from the spawn of ``view panda`` with ``env``, and the
    command's "page ready" line; the command is then stopped with SIGTERM, as a clean stop.
    Its debug log shows the start-up in its order: panel, the page's report, scene."""
    from redundancy.viewer import free_port

    port = free_port()
    page = browser.new_page(viewport=VIEWPORT)
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "redundancy", "--debug", "view", "panda", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        line = ""
        while "viewer for" not in line:
            line = proc.stdout.readline() if proc.stdout else ""
            assert line or proc.poll() is None, "the viewer command ended"
        t_line = time.monotonic() - t0
        page.goto(f"http://127.0.0.1:{port}")
        page.get_by_text("condition number").first.wait_for(timeout=60_000)
        t_panel = time.monotonic() - t0
        ready = proc.stdout.readline().strip() if proc.stdout else ""
        log = []  # until the scene is sent (at the page's report, else DRAWN_WAIT s later)
        while not log or ("scene sent" not in log[-1] and log[-1]):
            log.append(proc.stderr.readline() if proc.stderr else "")
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
        page.close()
    assert proc.returncode == 0 and "viewer stopped" in err, err
    stages = ["listening at", "panel queued", "a browser has painted the panel", "scene sent"]
    lines = log
    at = [next((i for i, line in enumerate(lines) if stage in line), -1) for stage in stages]
    assert -1 not in at and at == sorted(at), "".join(log)
    return t_line, t_panel, ready


@pytest.mark.slow
def test_first_render_time_from_the_command(browser: Any, tmp_path: Path) -> None:
    """Command start to a usable page (the panel's read-out in the browser), printed, on
    an empty numba cache (the kernels the panel needs are compiled) and then on the cache
    that first run filled (what every later start sees)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "REDUNDANCY_CACHE_DIR": str(tmp_path)}
    runs = [_time_view_command(browser, env) for _ in ("cold", "warm")]
    for (t_line, t_panel, ready), kind in zip(
        runs, ("empty numba cache", "cache filled"), strict=True
    ):
        print(f"\nviewer start ({kind}): address line {t_line:.2f} s, panel shown {t_panel:.2f} s "
              f"after the command started; the command said: {ready!r}")  # fmt: skip
        assert "page ready" in ready


# -- without a browser ------------------------------------------------------------------
@pytest.mark.slow
def test_view_command_stopped_by_sigterm_keeps_its_compiled_kernels(tmp_path: Path) -> None:
    """SIGTERM stops the viewer as Ctrl-C does: exit 0, and the kernels it compiled are in
    the shared numba cache for the next start (they were lost when SIGTERM killed it)."""
    from redundancy.viewer import free_port

    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "REDUNDANCY_CACHE_DIR": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "redundancy", "view", "yoshikawa-fig3", "--port",
                             str(free_port())], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)  # fmt: skip
    try:
        line = ""
        while "page ready" not in line:
            line = proc.stdout.readline() if proc.stdout else ""
            assert line or proc.poll() is None, "the viewer command ended"
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and err.strip().endswith("viewer stopped"), err
    kept = list(tmp_path.glob("*/shared/**/*.nbi"))
    assert kept, f"no kernel kept in the shared cache: {sorted(tmp_path.rglob('*'))[:20]}"


def test_view_command_run_from_a_thread_still_fails_in_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The stop-signal handlers are installed only in the main thread (signal.signal raises
    elsewhere): main() from another thread gives the usual one-line error."""
    import threading

    from redundancy.cli.main import main

    codes: list[int] = []
    th = threading.Thread(target=lambda: codes.append(main(["view", "nope", "--port", "0"])))
    th.start()
    th.join(timeout=60)
    assert codes == [2]
    assert capsys.readouterr().err.startswith("redundancy: error: unknown model 'nope'")


@pytest.mark.slow
def test_viewer_command_fails_like_the_others_for_a_bad_model() -> None:
    proc = subprocess.run([sys.executable, "-m", "redundancy", "view", "nope"], capture_output=True,
                          text=True, timeout=60, check=False)  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("redundancy: error: unknown model 'nope'")
    assert proc.stderr.count("\n") == 1


@pytest.mark.slow
def test_viewer_says_it_listens_on_loopback() -> None:
    from redundancy.viewer import free_port

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "redundancy", "view", "yoshikawa-fig3", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        line = ""
        t0 = time.monotonic()
        while "viewer for" not in line and time.monotonic() - t0 < 60:
            line = proc.stdout.readline() if proc.stdout else ""
        assert f"http://127.0.0.1:{port}" in line and "loopback only" in line
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_a_port_in_use_gives_the_address_really_served() -> None:
    import socket
    import urllib.request

    from redundancy.viewer import RobotViewer

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        said: list[str] = []
        viewer = RobotViewer(rd.get_model("yoshikawa-fig3"), port=taken, on_listening=said.append)
        try:
            assert viewer.port != taken and said == [viewer.url]
            with urllib.request.urlopen(viewer.url, timeout=10) as page:
                assert page.status == 200 and b"<html" in page.read(2000).lower()
        finally:
            viewer.close()


@pytest.mark.slow
def test_urdf_visual_meshes_follow_their_frames() -> None:
    from redundancy.models import load_urdf
    from redundancy.viewer import RobotViewer, free_port
    from robot_data import erd_urdf

    robot = load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
    assert {v.name for v in robot.visuals} >= {f"panda_link{i}" for i in range(8)}
    viewer = RobotViewer(robot, port=free_port())
    try:
        viewer.wait_ready()
        handles = viewer.scene.visual_handles
        assert len(handles) == len(robot.visuals)
        q = np.array([0.3, -0.4, 0.2, -1.8, 0.1, 1.5, 0.2])
        viewer.set_q(q)
        frames = rd.forward_kinematics(robot, q)
        for vm, handle in handles:
            F = np.asarray(robot.base) if vm.frame < 0 else frames[vm.frame]
            np.testing.assert_allclose(handle.position, F[:3, 3], atol=1e-6)
        # issue 25: the meshes' own colours (the Panda's white shells, dark joint caps),
        # and no pedestal slab over link 0, whose own mesh is drawn
        colours = {c for parts in viewer.scene.visual_colors for c in parts}
        assert {(255, 255, 255), (64, 64, 64)} <= colours
        assert viewer.scene.pedestals == []
    finally:
        viewer.close()


def test_urdf_material_colours() -> None:
    """A URDF's <material> colours (TIAGo dual's, given by name) are read with its visuals,
    and the viewer draws each visual in its own (the wheels dark, the base white)."""
    from redundancy.models import load_urdf
    from redundancy.viewer.scene import coloured_parts
    from robot_data import erd_urdf

    robot = load_urdf(erd_urdf("tiago_description/robots/tiago_dual.urdf"))
    by_name = {vm.name: vm for vm in robot.visuals}
    assert by_name["wheel_left_link"].rgba == (0.1, 0.1, 0.1, 1.0)
    assert by_name["base_link"].rgba == (1.0, 1.0, 1.0, 1.0)
    parts = coloured_parts(by_name["wheel_left_link"])
    assert parts and {p[2] for p in parts} == {(26, 26, 26)}
    verts = parts[0][0]
    assert verts.shape[1] == 3 and np.all(np.isfinite(verts))


def test_replay_follows_the_time_slider() -> None:
    from redundancy.viewer import RobotViewer, free_port

    sc = rd.get_scenario("yoshikawa-fig3")
    run = sc.run("manipulability", duration=2.0)
    viewer = RobotViewer(sc.robot(), port=free_port(), q0=sc.q0)
    try:
        viewer.replay(run)
        np.testing.assert_allclose(viewer.q, run.q[0])
        viewer.show_time(1.5)
        np.testing.assert_allclose(viewer.q, run.q[150])
        assert viewer.replay_slider.max == pytest.approx(2.0)
        # the gizmo is at the replayed tool, the run's own w curve is plotted
        np.testing.assert_allclose(viewer.target.position, viewer.tool_position, atol=1e-6)
        np.testing.assert_allclose(viewer.replay_plot.y, run.w)
    finally:
        viewer.close()


def test_every_posture_change_moves_the_gizmo_and_redraws() -> None:
    from redundancy.viewer import RobotViewer, free_port

    robot = rd.get_model("yoshikawa-fig3")
    viewer = RobotViewer(robot, port=free_port())
    try:
        viewer.joint_sliders[1].value = 0.9  # what the page sends when the slider moves
        viewer._on_joint(1, 0.9)
        assert viewer.q[1] == pytest.approx(0.9)
        np.testing.assert_allclose(viewer.target.position, viewer.tool_position, atol=1e-6)
        w = rd.manipulability(robot, viewer.q)
        assert f"w = {w:.4g}" in viewer.readout.content
        _wait(lambda: viewer.self_motion_plot is not None, what="self-motion plot")
        plot = viewer.self_motion_plot
        assert plot.y[len(plot.y) // 2] == pytest.approx(w)  # the curve through this posture
        viewer.null_slider.value = 0.1
        viewer._on_null(0.1)
        np.testing.assert_allclose(viewer.target.position, viewer.tool_position, atol=1e-6)
        assert viewer.self_motion_plot is plot  # same self-motion, same curve; marker moved
    finally:
        viewer.close()


def test_legend_names_each_ellipsoid_in_its_colour() -> None:
    from redundancy.viewer import RobotViewer, free_port
    from redundancy.viewer.ellipsoids import KINDS

    viewer = RobotViewer(rd.get_model("panda"), port=free_port(), q0=PANDA_Q0)
    try:
        colours = set()
        for kind, unit in (("velocity", "m per m/s"), ("force", "m per N"),
                           ("rotational", "m per rad/s")):  # fmt: skip
            viewer.ellipsoid.value = kind
            viewer._redraw(None)
            text = viewer.legend.content
            assert KINDS[kind].label in text and unit in text
            assert "per unit of velocity" not in text
            r, g, b = KINDS[kind].color
            assert f"rgb({r},{g},{b})" in text
            assert viewer.scene.ellipsoid_color == KINDS[kind].color
            colours.add(KINDS[kind].color)
        assert len(colours) == 3
    finally:
        viewer.close()


def test_dynamic_ellipsoid_only_for_a_model_with_inertia() -> None:
    from redundancy.dynamics import mass_matrix
    from redundancy.models import load_urdf
    from redundancy.viewer import RobotViewer, free_port
    from robot_data import erd_urdf

    catalog = RobotViewer(rd.get_model("iiwa14"), port=free_port(), q0=PANDA_Q0)
    try:
        assert "dynamic" not in catalog.ellipsoid.options
    finally:
        catalog.close()
    robot = load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
    viewer = RobotViewer(robot, port=free_port(), q0=PANDA_Q0)
    try:
        assert "dynamic" in viewer.ellipsoid.options
        viewer.ellipsoid.value = "dynamic"
        viewer._redraw(None)
        assert "m per m/s²" in viewer.legend.content
        # the semi-axes drawn are the singular values of J_t M^-1 (Yoshikawa 1985)
        J = rd.jacobian(robot, viewer.q, full=True)[:3]
        A = J @ np.linalg.inv(mass_matrix(robot, viewer.q))
        s = np.linalg.svd(A, compute_uv=False)
        assert ", ".join(f"{v:.3g}" for v in s) in viewer.legend.content
    finally:
        viewer.close()


def test_follow_law_steps_stay_within_limits_without_a_browser() -> None:
    """The follower alone: a reachable goal is reached to 1 mm; one beyond reach ends
    "out of reach" with every step inside the limits."""
    from redundancy.viewer.follow import Follower

    panda = rd.get_model("panda")
    q = np.array(PANDA_Q0)
    T = rd.tool_pose(panda, q)
    for dz, expect in ((0.08, "arrived"), (1.2, "out of reach")):
        f = Follower(panda)
        goal = T.copy()
        goal[2, 3] += dz
        f.set_goal(goal)
        x, trace, state = q.copy(), [], "moving"
        for _ in range(2000):
            x, status = f.advance(x, trace=trace)
            state = status.state
            if state != "moving":
                break
        assert state == expect
        assert np.all(np.array(trace) >= panda.lower) and np.all(np.array(trace) <= panda.upper)
        if expect == "arrived":
            assert np.linalg.norm(rd.tool_pose(panda, x)[:3, 3] - goal[:3, 3]) < 1e-3


#: the viewer's default Panda posture when issue 25 was filed (the middle of each range
#: plus 0.3 rad, clipped): its tool 0.76 m from the shoulder
ISSUE_25_Q0 = [0.3, 0.3, 0.3, -1.2708, 0.3, 2.1675, 0.3]


def _follow_to_end(f: Any, q: np.ndarray, trace: list[np.ndarray]) -> tuple[np.ndarray, Any]:
    x, status = q.copy(), None
    for _ in range(5000):
        x, status = f.advance(x, trace=trace)
        if status.state != "moving":
            break
    return x, status


def _goal_above(robot: Any, q: Any, d: Any) -> np.ndarray:
    T = rd.tool_pose(robot, np.asarray(q, float)).copy()
    T[:3, 3] += np.asarray(d, float)
    return T


def test_follow_reports_stall() -> None:
    """Before: a pseudoinverse follow that stopped short of a reachable target, a joint
    at its limit, said "the tool holds the closest point it can within the joint
    limits". Now it says "stalled at D mm", names the joints at their limits, says that a
    bounded IK search reaches the target, and keeps the best posture reached."""
    from redundancy.viewer.follow import Follower, bounded_ik

    panda = rd.get_model("panda")
    q = np.array(ISSUE_25_Q0)
    for dz, reachable in ((-0.8, True), (-1.0, False)):
        f = Follower(panda, "pseudoinverse")
        goal = _goal_above(panda, q, [0.0, 0.0, dz])
        f.set_goal(goal)
        trace: list[np.ndarray] = [q.copy()]
        x, status = _follow_to_end(f, q, trace)
        text = status.describe()
        assert status.state == "stalled", text
        assert "stalled at" in text and "closest point" not in text
        assert status.at_limits and all(name in text for name in status.at_limits)
        lo, hi = panda.lower + 1e-3, panda.upper - 1e-3
        at = [
            j.name for j, v, a, b in zip(panda.joints, x, lo, hi, strict=True) if v <= a or v >= b
        ]
        assert list(status.at_limits) == at
        assert status.ik_reaches is reachable
        _, ik_err = bounded_ik(panda, [x, q], goal)  # from the best posture and the start
        assert (ik_err < f.settings.tolerance) is reachable
        # the best posture reached, not the last: no posture of the trace was closer
        dist = [np.linalg.norm(rd.tool_pose(panda, p)[:3, 3] - goal[:3, 3]) for p in trace]
        assert status.position_error <= min(dist) + 2e-3


@pytest.mark.slow
def test_pseudoinverse_drag_down_ends_truthfully(browser: Any) -> None:
    """Before: from the then default posture, an 80 px downward drag of the gizmo under
    pseudoinverse ended with all seven joints at their limits, 683 mm from the target, and
    the panel said "the tool holds the closest point it can within the joint limits". Now
    the same drag (in this page, 80 px moves the target about 13 cm down) ends at the
    target within 1 mm, within the limits at every step, and the panel says so; a follow
    that does stop short says "stalled at D mm" (test_follow_reports_stall)."""
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=ISSUE_25_Q0, law="pseudoinverse")
    try:
        page = _open(browser, viewer)
        start = viewer.tool_position
        target = _drag_gizmo(page, viewer, 2, -80)  # down
        assert target[2] < start[2] - 0.05 and np.linalg.norm((target - start)[:2]) < 1e-6
        _wait(lambda: viewer.follow_status is not None
              and viewer.follow_status.state != "moving", timeout=90,
              what="the follow ended")  # fmt: skip
        status = viewer.follow_status
        assert status is not None and status.state == "arrived", status
        assert status.position_error < 1e-3
        assert np.linalg.norm(viewer.tool_position - target) < 1e-3
        assert _within_limits(panda, viewer.follow_trace)
        page.get_by_text("target reached").first.wait_for(timeout=10_000)
        assert page.get_by_text("closest point").count() == 0
        page.close()
    finally:
        viewer.close()


def test_follow_reaches_what_ik_reaches() -> None:
    """Before: under qp-manipulability the 80 mm upward goal from the default posture
    ended "out of reach" 2.57 mm short (pseudoinverse got there). Now the follow ends at
    the target to 1 mm, within the limits; and so does every seeded goal that a bounded
    least-squares search from the start reaches to 1 mm."""
    from redundancy.viewer.follow import Follower, bounded_ik

    panda = rd.get_model("panda")
    q = np.array(ISSUE_25_Q0)
    rng = np.random.default_rng(25)
    offsets = [np.array([0.0, 0.0, 0.08])]
    offsets += [d / np.linalg.norm(d) * rng.uniform(0.03, 0.12) for d in rng.normal(size=(11, 3))]
    checked = 0
    for d in offsets:
        goal = _goal_above(panda, q, d)
        x_ik, _ = bounded_ik(panda, [q], goal)
        if np.linalg.norm(rd.tool_pose(panda, x_ik)[:3, 3] - goal[:3, 3]) >= 1e-3:
            continue  # beyond what the search reaches: not a case of this property
        checked += 1
        f = Follower(panda)
        f.set_goal(goal)
        trace: list[np.ndarray] = []
        x, status = _follow_to_end(f, q, trace)
        assert status.state == "arrived", (d, status.describe())
        assert np.linalg.norm(rd.tool_pose(panda, x)[:3, 3] - goal[:3, 3]) < 1e-3
        assert "target reached" in status.describe()
        assert _within_limits(panda, trace)
    assert checked >= 4


def test_default_panda_posture_has_margin() -> None:
    """Before: the viewer started the Panda with its tool 0.76 m from the shoulder (reach
    about 0.86 m), and a first 80 mm move up ended "out of reach". Now it starts at
    Franka's ready posture, from which the drag-follow reaches a 15 cm move in each of 26
    directions (the orientation held) to 1 mm, within the limits."""
    import itertools

    from redundancy.viewer import RobotViewer, free_port
    from redundancy.viewer.follow import Follower

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port())
    try:
        q = viewer.q.copy()
    finally:
        viewer.close()
    shoulder = rd.forward_kinematics(panda, q)[1, :3, 3]
    assert np.linalg.norm(rd.tool_pose(panda, q)[:3, 3] - shoulder) < 0.6
    old = np.array(ISSUE_25_Q0)
    assert np.linalg.norm(rd.tool_pose(panda, old)[:3, 3] - shoulder) > 0.7
    for d in itertools.product((-1.0, 0.0, 1.0), repeat=3):
        if not any(d):
            continue
        move = 0.15 * np.array(d) / np.linalg.norm(d)
        goal = _goal_above(panda, q, move)
        f = Follower(panda)
        f.set_goal(goal)
        trace: list[np.ndarray] = []
        x, status = _follow_to_end(f, q, trace)
        assert status.state == "arrived", (d, status.describe())
        assert np.linalg.norm(rd.tool_pose(panda, x)[:3, 3] - goal[:3, 3]) < 1e-3
        assert _within_limits(panda, trace)


def test_posture_tools_and_hints(
    capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    """The posture folder: "copy q" and "copy tool pose" print a line that reads back as
    the posture and the pose; "paste q" applies n numbers within the limits (a copied line
    works; a wrong count is dropped); "home" goes back to the start. The law menu's hint
    is the registry's description of the law chosen."""
    import ast

    from redundancy.control.registry import CONTROLLERS
    from redundancy.viewer import RobotViewer, free_port
    from redundancy.viewer.app import SELF_MOTION_HINT

    caplog.set_level(logging.WARNING, logger="redundancy")
    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    try:
        line = viewer.copy_q()
        assert line in capsys.readouterr().out and viewer.copied.value == line
        np.testing.assert_allclose(ast.literal_eval(line.split("=", 1)[1].strip()), PANDA_Q0)
        line = viewer.copy_tool_pose()
        assert line in capsys.readouterr().out
        T = np.array(ast.literal_eval(line.split("=", 1)[1].strip()))
        np.testing.assert_allclose(T, rd.tool_pose(panda, viewer.q), atol=1e-5)
        other = [5.0, 0.1, -0.2, -1.5, 0.3, 1.2, 0.0]  # joint 1 beyond its limit
        viewer.paste.value = "q = [" + ", ".join(map(str, other)) + "]"
        expect = np.clip(other, panda.lower, panda.upper)
        np.testing.assert_allclose(viewer.q, expect)
        viewer.paste.value = "0.1 0.2"
        assert any("paste q" in r.getMessage() for r in caplog.records)
        np.testing.assert_allclose(viewer.q, expect)
        viewer.home()
        np.testing.assert_allclose(viewer.q, PANDA_Q0)
        law = viewer._follower.law
        assert CONTROLLERS[law] in viewer.law.hint
        assert viewer.null_slider.hint == SELF_MOTION_HINT
        assert "singularity" in viewer.hints.content
    finally:
        viewer.close()


def test_self_motion_with_several_redundant_degrees_follows_w() -> None:
    """Panda, position task (4 redundant degrees): the slider's path is the one along
    which w rises (a fixed null vector can be joint 7 alone, where w does not change)."""
    from redundancy.viewer import RobotViewer, free_port

    robot = rd.get_model("panda", task="position")
    q0 = [-0.6, 0.3, 0.0, -1.9, 0.0, 2.2, 0.8]
    viewer = RobotViewer(robot, port=free_port(), q0=q0)
    try:
        s, w = viewer.self_motion_curve(samples=21, span=0.5)
        mid = len(s) // 2
        assert np.all(np.isfinite(w)) and w.max() - w.min() > 1e-3
        assert w[mid + 1] > w[mid] > w[mid - 1]  # rising through the current posture
        tool = viewer.tool_position
        viewer.null_slider.value = 0.02  # what a small drag does (0.02 pi rad)
        viewer._on_null(0.02)
        assert not np.allclose(viewer.q, q0)
        np.testing.assert_allclose(viewer.tool_position, tool, atol=1e-6)
        assert rd.manipulability(robot, viewer.q) > rd.manipulability(robot, np.array(q0))
    finally:
        viewer.close()


# -- messages a browser may send: checked before they change anything (issue 26) ----------


def _from_browser(viewer: Any, message: dict[str, Any]) -> None:
    """Deliver ``message`` as a browser's websocket frame: msgpack bytes, decoded by viser
    and dispatched by its server to the handlers (the drag callbacks among them)."""
    import asyncio

    import msgspec
    from viser import _messages

    decoded = _messages.Message.deserialize(msgspec.msgpack.encode(message))
    server = viewer.server
    asyncio.run_coroutine_threadsafe(
        server._websock_server._handle_incoming_message(0, decoded), server._event_loop
    ).result(timeout=30)


def _drag_to(viewer: Any, position: Any) -> Any:
    """Drag the gizmo to ``position``; the follow status before it."""
    before = viewer.follow_status
    _from_browser(viewer, {"type": "TransformControlsUpdateMessage", "name": "/target",
                           "wxyz": [1.0, 0.0, 0.0, 0.0], "position": position, "owner": ""})  # fmt: skip
    return before


def _follow_done(viewer: Any, before: Any, timeout: float = 60.0) -> Any:
    """The status of the follow that started after ``before`` (a status), once it ended."""
    _wait(lambda: viewer.follow_status is not before and viewer.follow_status.state != "moving",
          timeout, "the follow to end")  # fmt: skip
    return viewer.follow_status


def _dropped(caplog: pytest.LogCaptureFixture) -> list[str]:
    lines = [r.getMessage() for r in caplog.records if "viewer: " in r.getMessage()]
    caplog.clear()
    return lines


@pytest.mark.filterwarnings("ignore:.*does not match annotation")
def test_bad_messages_are_dropped_and_the_viewer_goes_on(caplog: pytest.LogCaptureFixture) -> None:
    """Before: a target at [nan, 0, 0.5] killed the drag-follow thread (no scene update
    after it); a NaN self-motion value was stored and every later move failed with
    "cannot convert float NaN to integer". Now each bad value is dropped with one log line,
    nothing changes, and the next good message works."""
    from redundancy.viewer import RobotViewer, free_port

    caplog.set_level(logging.WARNING, logger="redundancy")
    robot = rd.get_model("panda")
    viewer = RobotViewer(robot, port=free_port(), q0=PANDA_Q0)
    follow_thread = viewer._threads[1]
    try:
        viewer.wait_ready()
        q = viewer.q.copy()
        far = viewer.target_bound() * 1.01
        for position in ([math.nan, 0.0, 0.5], [math.inf, 0, 0], [0, -math.inf, 0], [1e300, 0, 0],
                         [far, 0, 0], [0.3, 0.2], [0.3, 0.2, 0.5, 1.0], []):  # fmt: skip
            _drag_to(viewer, position)
            time.sleep(0.3)
            assert len(_dropped(caplog)) == 1, position
            assert follow_thread.is_alive(), position
            np.testing.assert_array_equal(viewer.q, q)
            assert np.asarray(viewer.target.position).shape == (3,)
            assert np.all(np.isfinite(viewer.target.position))
        # the follow still works: the arm reaches a target 5 cm above the tool
        tool = viewer.tool_position
        steps = len(viewer.follow_trace)
        before = _drag_to(viewer, (tool + np.array([0.0, 0.0, 0.05])).tolist())
        assert _follow_done(viewer, before).state == "arrived"
        assert len(viewer.follow_trace) > steps
        np.testing.assert_allclose(viewer.tool_position, tool + np.array([0, 0, 0.05]), atol=1e-3)
        np.testing.assert_allclose(viewer.target.position, tool + np.array([0, 0, 0.05]), atol=1e-9)

        # the self-motion slider: what the page sends, through the slider's callback
        q = viewer.q.copy()
        for value in (math.nan, math.inf, -math.inf, 1e300, 5.0, -1.5):
            viewer.null_slider.value = value
            assert len(_dropped(caplog)) == 1, value
            assert viewer._null_value == 0.0 and viewer.null_slider.value == 0.0
            np.testing.assert_array_equal(viewer.q, q)
        tool = viewer.tool_position
        viewer.null_slider.value = 0.05
        assert not _dropped(caplog) and viewer._null_value == 0.05
        assert not np.allclose(viewer.q, q)
        np.testing.assert_allclose(viewer.tool_position, tool, atol=1e-6)

        # a joint slider: a value off its range or not finite changes nothing
        q = viewer.q.copy()
        slider = viewer.joint_sliders[0]
        for value in (math.nan, math.inf):
            slider.value = value
            assert len(_dropped(caplog)) == 1, value
            np.testing.assert_array_equal(viewer.q, q)
            assert slider.value == pytest.approx(round(q[0], 4))
        # a finite value beyond the range is applied at the limit (issue 25)
        for value, limit in ((slider.max + 1.0, robot.upper[0]), (-1e300, robot.lower[0])):
            slider.value = value
            assert not _dropped(caplog) and viewer.q[0] == limit
            assert slider.value == pytest.approx(round(limit, 4))
        slider.value = 0.25
        assert viewer.q[0] == 0.25 and not _dropped(caplog)

        # the menus: a choice they do not offer is dropped, the last good one kept
        viewer.ellipsoid.value = "force"
        viewer.ellipsoid.value = "bogus"
        assert len(_dropped(caplog)) == 1 and viewer.ellipsoid.value == "force"
        assert "force" in viewer.legend.content.lower()
        viewer.ellipsoid.value = "velocity"
        assert viewer.scene.ellipsoid_color != (0, 0, 0) and not _dropped(caplog)
        law = viewer._follower.law
        viewer.law.value = "no-such-law"
        assert len(_dropped(caplog)) == 1
        assert viewer._follower.law == law and viewer.law.value == law
    finally:
        viewer.close()


def test_the_follow_thread_outlives_any_exception(caplog: pytest.LogCaptureFixture) -> None:
    from redundancy.viewer import RobotViewer, free_port

    caplog.set_level(logging.WARNING, logger="redundancy")
    viewer = RobotViewer(rd.get_model("panda"), port=free_port(), q0=PANDA_Q0)
    follower = viewer._follower
    advance = follower.advance
    try:
        viewer.wait_ready()

        def broken(*args: Any, **kwargs: Any) -> Any:
            raise RuntimeError("a step that fails")

        follower.advance = broken  # type: ignore[method-assign]
        tool = viewer.tool_position
        before = _drag_to(viewer, (tool + np.array([0.0, 0.04, 0.0])).tolist())
        assert _follow_done(viewer, before).state == "failed"
        lines = _dropped(caplog)
        assert len(lines) == 1 and "RuntimeError: a step that fails" in lines[0]
        assert viewer._threads[1].is_alive()
        follower.advance = advance  # type: ignore[method-assign]
        before = _drag_to(viewer, (tool + np.array([0.0, 0.04, 0.0001])).tolist())
        assert _follow_done(viewer, before).state == "arrived"
        np.testing.assert_allclose(
            viewer.tool_position, tool + np.array([0, 0.04, 0.0001]), atol=1e-3
        )
    finally:
        viewer.close()


def test_a_bad_replay_time_is_dropped(caplog: pytest.LogCaptureFixture) -> None:
    from redundancy.viewer import RobotViewer, free_port

    caplog.set_level(logging.WARNING, logger="redundancy")
    sc = rd.get_scenario("yoshikawa-fig3")
    run = sc.run("manipulability", duration=1.0)
    viewer = RobotViewer(sc.robot(), port=free_port(), q0=sc.q0)
    try:
        viewer.replay(run)
        viewer.replay_slider.value = 0.5
        q = viewer.q.copy()
        for t in (math.nan, math.inf, -1.0, 1e300):
            viewer.replay_slider.value = t
            assert len(_dropped(caplog)) == 1, t
            np.testing.assert_array_equal(viewer.q, q)
            assert viewer.replay_slider.value == 0.5
        viewer.show_time(0.9)
        np.testing.assert_allclose(viewer.q, run.q[90])
    finally:
        viewer.close()


def test_follower_refuses_a_goal_that_is_not_a_pose() -> None:
    from redundancy.viewer.follow import Follower

    panda = rd.get_model("panda")
    f = Follower(panda)
    T = rd.tool_pose(panda, np.array(PANDA_Q0))
    f.set_goal(T)
    for bad in (np.full((4, 4), np.nan), T[:3], "x", [[1, 2], [3]]):
        with pytest.raises(rd.InputError, match="goal"):
            f.set_goal(bad)
        np.testing.assert_array_equal(f.goal, T)  # the follow goes on as it was


# -- two tabs -------------------------------------------------------------------------
@pytest.mark.slow
def test_two_tabs_agree(browser: Any) -> None:
    """Before: two tabs pressing arrow keys on the same slider at once drifted apart
    (0.304 against 0.302) and stayed apart, as each tab kept the value it sent last while
    the server had taken the other's. Now the server's state wins: after both tabs pressed,
    every tab's box shows the joint value the viewer holds, and so do the other controls."""
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    try:
        a = _open(browser, viewer)
        b = browser.new_page(viewport=VIEWPORT)
        b.goto(viewer.url)
        b.get_by_text("condition number").first.wait_for(timeout=60_000)
        name = panda.joints[0].name
        for page in (a, b):
            page.get_by_role("slider", name=name).focus()
        for k in range(30):  # both tabs at once: no wait between the two key presses
            a.keyboard.press("ArrowRight")
            b.keyboard.press("ArrowRight" if k % 3 else "ArrowLeft")
        a.wait_for_timeout(1500)

        def shown(page: Any) -> float:
            return float(_number_box(page, name).input_value())

        try:
            _wait(lambda: abs(shown(a) - shown(b)) < 1e-9 and abs(shown(a) - viewer.q[0]) < 1e-4,
                  timeout=20, what="both tabs at the viewer's value")  # fmt: skip
        except TimeoutError as exc:
            raise AssertionError(f"{exc}: tab a {shown(a)!r}, tab b {shown(b)!r}, viewer "
                                 f"{viewer.q[0]!r}, slider {viewer.joint_sliders[0].value!r}") from exc  # fmt: skip
        assert abs(viewer.q[0] - PANDA_Q0[0]) > 0.005  # the keys moved the joint
        assert viewer.joint_sliders[0].value == pytest.approx(viewer.q[0], abs=1e-4)
        a.close()
        b.close()
    finally:
        viewer.close()


def _overlap(a: Any, b: Any) -> bool:
    """Whether two bounding boxes (playwright's dicts) overlap."""
    return bool(a["x"] < b["x"] + b["width"] and b["x"] < a["x"] + a["width"]
                and a["y"] < b["y"] + b["height"] and b["y"] < a["y"] + a["height"])  # fmt: skip


@pytest.mark.slow
def test_hints_cover_no_control(browser: Any, tmp_path: Path) -> None:
    """Before: the law menu's hint covered the follow checkbox above it, and the
    self-motion slider's bubble the ellipsoid menu. Now a hint shows beside the panel,
    level with its control, and a dragged slider draws no bubble (its box has the value)."""
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    try:
        page = _open(browser, viewer)
        close = page.locator(".mantine-Notification-closeButton")  # the software-WebGL notice
        for k in range(close.count()):
            close.nth(k).click()
        panel = page.get_by_text("condition number").first.bounding_box()
        checkbox = page.get_by_text("follow the target").first.bounding_box()
        menu = page.get_by_text("ellipsoid", exact=True).first.bounding_box()
        tip = page.locator(".mantine-Tooltip-tooltip")
        law = page.get_by_text("law", exact=True).first
        law_row = law.locator("xpath=ancestor::*[.//input][1]").first
        law_row.hover()
        tip.first.wait_for(state="visible", timeout=10_000)
        box = tip.first.bounding_box()
        assert box is not None and checkbox is not None and panel is not None
        assert not _overlap(box, checkbox), (box, checkbox)
        assert box["x"] + box["width"] <= panel["x"]  # beside the panel, over the 3-D view
        row = law_row.bounding_box()
        assert box["y"] < row["y"] + row["height"] and row["y"] < box["y"] + box["height"]
        assert box["y"] + box["height"] <= VIEWPORT["height"]  # level with its row, in view
        page.wait_for_timeout(300)
        _shot(page, tmp_path / "hint.png")
        if os.environ.get("REDUNDANCY_README_SHOT"):
            shutil.copy(tmp_path / "hint.png", ROOT / "docs" / "images" / "viewer-hint.png")
        page.mouse.move(300, 300)
        tip.first.wait_for(state="hidden", timeout=10_000)
        # the self-motion slider: its hint on hover, then its thumb dragged
        thumb = page.get_by_role("slider", name="self-motion")
        thumb.hover()
        tip.first.wait_for(state="visible", timeout=10_000)
        box = tip.first.bounding_box()
        assert box is not None and menu is not None and not _overlap(box, menu), (box, menu)
        t = thumb.bounding_box()
        page.mouse.move(t["x"] + t["width"] / 2, t["y"] + t["height"] / 2)
        page.mouse.down()
        page.mouse.move(t["x"] + t["width"] / 2 + 20, t["y"] + t["height"] / 2, steps=5)
        bubbles = page.locator(".mantine-Slider-label")
        assert all(not bubbles.nth(i).is_visible() for i in range(bubbles.count()))
        page.mouse.up()
        page.close()
    finally:
        viewer.close()


@pytest.mark.filterwarnings("ignore:.*does not match annotation")
def test_collision_geometry_toggle(caplog: pytest.LogCaptureFixture) -> None:
    """The *collision* folder shows the robot's collision geometry: the capsules
    (robot.geometry) or, from a URDF, its own shapes (here the Panda's mesh hulls and the
    fingers' boxes), each following its link; "off" hides them; a choice the menu does
    not offer is dropped."""
    from redundancy.models import load_urdf
    from redundancy.viewer import RobotViewer, free_port
    from robot_data import erd_urdf

    caplog.set_level(logging.WARNING, logger="redundancy")
    catalog = RobotViewer(rd.get_model("panda"), port=free_port(), q0=PANDA_Q0)
    try:
        assert tuple(catalog.collision.options) == ("off", "capsules")
    finally:
        catalog.close()
    robot = load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
    viewer = RobotViewer(robot, port=free_port())
    try:
        viewer.wait_ready()
        assert tuple(viewer.collision.options) == ("off", "capsules", "exact")
        assert viewer.scene.collision_nodes("capsules") == []  # made when first shown
        viewer.collision.value = "capsules"
        caps = viewer.scene.collision_nodes("capsules")
        assert len(caps) == len(robot.geometry) and all(node.visible for _, node in caps)
        q = np.array([0.3, -0.4, 0.2, -1.8, 0.1, 1.5, 0.2])
        viewer.set_q(q)
        frames = rd.forward_kinematics(robot, q)
        for frame, node in caps:
            F = np.asarray(robot.base) if frame < 0 else frames[frame]
            np.testing.assert_allclose(node.position, F[:3, 3], atol=1e-6)
        viewer.collision.value = "exact"
        exact = viewer.scene.collision_nodes("exact")
        assert len(exact) == sum(g.exact is not None for g in robot.geometry) > 8
        assert all(node.visible for _, node in exact) and not any(n.visible for _, n in caps)
        viewer.collision.value = "bogus"
        assert any("collision menu" in r.getMessage() for r in caplog.records)
        assert viewer.collision.value == "exact" and viewer.scene.collision_mode == "exact"
        viewer.collision.value = "off"
        assert not any(n.visible for _, n in exact + caps)
    finally:
        viewer.close()


@pytest.mark.slow
def test_each_named_frame_of_a_tree_has_a_target() -> None:
    """Issue 21 item 6: on TIAGo dual each hand (robot.tips) has its own gizmo. Dragging
    one moves that hand to its target (to 1 mm) while the other holds its pose (to 1 mm),
    solved by redundancy.tasks (a frame task per hand, joint position and velocity
    limits) in the follow thread, within the limits; then the other hand is dragged and
    the first holds where it went."""
    from redundancy.models import example_urdf, load_urdf
    from redundancy.viewer import RobotViewer, free_port

    left, right = "arm_left_tool_link", "arm_right_tool_link"
    robot = load_urdf(example_urdf("tiago_description/robots/tiago_dual.urdf"), tips=[left, right])
    viewer = RobotViewer(robot, port=free_port())
    try:
        assert viewer.wait_ready(timeout=600)
        assert set(viewer.targets) == {left, right} and viewer.target is viewer.targets[left]
        for name, handle in viewer.targets.items():  # each gizmo at its frame
            np.testing.assert_allclose(handle.position, rd.frame_pose(robot, viewer.q, name)[:3, 3],
                                       atol=1e-9)  # fmt: skip
        for moved, held, d in (
            (right, left, [0.05, -0.04, 0.06]),
            (left, right, [0.04, 0.05, -0.05]),
        ):
            start = {f: rd.frame_pose(robot, viewer.q, f) for f in (left, right)}
            goal = start[moved][:3, 3] + np.array(d)
            steps = len(viewer.follow_trace)
            before = viewer.follow_status
            viewer.set_frame_target(moved, goal)
            status = _follow_done(viewer, before, timeout=120)
            assert status.state == "arrived", status.describe()
            assert "target reached" in status.describe() and held in status.describe()
            now = {f: rd.frame_pose(robot, viewer.q, f) for f in (left, right)}
            assert np.linalg.norm(now[moved][:3, 3] - goal) < 1e-3
            assert np.linalg.norm(now[held][:3, 3] - start[held][:3, 3]) < 1e-3
            R = now[held][:3, :3] @ start[held][:3, :3].T
            assert math.acos(min(1.0, 0.5 * (np.trace(R) - 1.0))) < 2e-3  # its orientation too
            trace = list(viewer.follow_trace)[steps:]
            assert len(trace) > 3 and _within_limits(robot, trace)
            np.testing.assert_allclose(viewer.targets[moved].position, goal, atol=1e-9)
        # a bad target is dropped and the gizmo put back on its goal
        q = viewer.q.copy()
        viewer.set_frame_target(right, [math.nan, 0.0, 0.0])
        time.sleep(0.5)
        np.testing.assert_array_equal(viewer.q, q)
        assert np.all(np.isfinite(viewer.targets[right].position))
        with pytest.raises(rd.InputError, match="no target for frame"):
            viewer.set_frame_target("base_link", [0.0, 0.0, 1.0])
    finally:
        viewer.close()


@pytest.mark.slow
def test_copy_buttons_fill_the_clipboard(browser: Any) -> None:
    """Before: "copy q" and "copy tool pose" only printed the line and showed it in a box
    (viser 1.1.1, the newest on PyPI, gives the server no clipboard). Now the page's script
    puts the line the server shows into the page's clipboard, each time (the same line
    twice too)."""
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=PANDA_Q0)
    context = browser.new_context(viewport=VIEWPORT,
                                  permissions=["clipboard-read", "clipboard-write"])  # fmt: skip
    try:
        page = context.new_page()
        page.goto(viewer.url)
        page.get_by_text("condition number").first.wait_for(timeout=60_000)
        page.get_by_text("posture", exact=True).first.click()
        clipboard = "() => navigator.clipboard.readText()"
        for button, prefix in (
            ("copy q", "q = ["),
            ("copy tool pose", "T = ["),
            ("copy q", "q = ["),
        ):
            page.evaluate("() => navigator.clipboard.writeText('')")
            page.get_by_role("button", name=button).click()
            _wait(lambda prefix=prefix: page.evaluate(clipboard).startswith(prefix), timeout=15,
                  what=f"{button} in the clipboard")  # fmt: skip
            assert page.evaluate(clipboard) == viewer.copied.value
        line = page.evaluate(clipboard)
        np.testing.assert_allclose(
            [float(v) for v in line.split("[", 1)[1].rstrip("]").split(",")], PANDA_Q0
        )
        page.close()
    finally:
        context.close()
        viewer.close()
