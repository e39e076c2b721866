"""The web viewer in a real headless Chromium (system package) driven by Playwright."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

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


def _wait(cond, timeout: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError("condition not met in time")
        time.sleep(0.1)


@pytest.mark.slow
def test_viewer_page_self_motion_and_screenshot(tmp_path: Path) -> None:
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), q0=[0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    try:
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(viewer.url)
            _wait(lambda: len(viewer.server.get_clients()) > 0)
            page.get_by_text("self-motion").first.wait_for(timeout=30_000)
            # the scene holds the robot and the ellipsoid (nodes the page was sent)
            names = set(viewer.server.scene._handle_from_node_name)
            assert any(n.startswith("/robot/link") for n in names) and "/ellipsoid" in names
            q_before = viewer.q.copy()
            tool_before = viewer.tool_position
            # move the self-motion slider with the keyboard, as a person would
            sliders = page.get_by_role("slider")
            labels = [
                page.get_by_role("slider").nth(i).get_attribute("aria-label")
                for i in range(sliders.count())
            ]
            del labels
            thumb = page.locator("div", has_text="self-motion").get_by_role("slider").first
            thumb.focus()
            for _ in range(8):
                page.keyboard.press("ArrowRight")
                time.sleep(0.05)
            _wait(lambda: np.abs(viewer.q - q_before).max() > 1e-3)
            time.sleep(0.5)
            assert np.abs(viewer.q - q_before).max() > 1e-3  # the joints moved
            assert np.linalg.norm(viewer.tool_position - tool_before) < 1e-4  # the tool stayed
            shot = tmp_path / "viewer.png"
            page.wait_for_timeout(1500)
            page.screenshot(path=str(shot))
            browser.close()
        from PIL import Image

        img = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
        assert img.std() > 10.0  # not blank
        assert shot.stat().st_size > 20_000
    finally:
        viewer.close()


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


def test_urdf_visual_meshes_follow_their_frames() -> None:
    from redundancy.models import load_urdf
    from redundancy.viewer import RobotViewer, free_port
    from robot_data import erd_urdf

    robot = load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
    assert {v.name for v in robot.visuals} >= {f"panda_link{i}" for i in range(8)}
    viewer = RobotViewer(robot, port=free_port())
    try:
        assert len(viewer._visual_handles) == len(robot.visuals)
        q = np.array([0.3, -0.4, 0.2, -1.8, 0.1, 1.5, 0.2])
        viewer.set_q(q)
        frames = rd.forward_kinematics(robot, q)
        for vm, handle in viewer._visual_handles:
            F = np.asarray(robot.base) if vm.frame < 0 else frames[vm.frame]
            np.testing.assert_allclose(handle.position, F[:3, 3], atol=1e-6)
    finally:
        viewer.close()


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
        viewer.server.stop()
