"""Headless Meshcat recording -> one self-contained HTML replay."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest

from leglab.diagrams.recording import make_meshcat
from leglab.training.tasks.cartpole import make_env

# Links the Meshcat viewer carries in its code and comments; the webxr profile is fetched only in VR.
KNOWN_URLS = ("https://cdn.jsdelivr.net/npm/@webxr-input-profiles/", "https://immersiveweb.dev/",
              "http://www.w3.org/", "https://developer.mozilla.org/", "https://beej.us/")


# A linear balance controller: action = K [x, phi, xdot, phidot] (found by a small grid search).
BALANCE_GAINS = np.array([1.0, -20.0, 1.0, -3.0]) / 5.0


def _commands(html: str) -> list[bytes]:
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [base64.b64decode(b) for b in blobs]


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "cartpole.html"
    env = make_env(meshcat=make_meshcat(), episode_time_sec=0.5)
    obs, _ = env.reset(seed=0)
    env.start_recording()
    steps = 0
    while True:
        action = np.clip(BALANCE_GAINS @ obs, -1, 1).astype(np.float32)[None]
        obs, r, term, trunc, info = env.step(action)
        steps += 1
        if term or trunc:
            break
    assert steps == 50 and info["reason"] == "time_limit"
    assert env.save_recording(str(path)) == str(path)
    return path.read_text()


def test_html_is_self_contained(html):
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:2000].lower()
    assert not re.search(r'<script[^>]+src=["\']https?:', html)
    assert not re.search(r'<link[^>]+href=["\']https?:', html)
    assert not re.search(r'import[^;]{0,200}from\s*["\']https?:', html)
    urls = set(re.findall(r'https?://[^\s"\'<>)`]+', html))
    assert all(u.startswith(KNOWN_URLS) for u in urls), sorted(u for u in urls if not u.startswith(KNOWN_URLS))


def test_html_contains_the_recorded_animation(html):
    animations = [c for c in _commands(html) if b"set_animation" in c]
    assert len(animations) == 1
    anim = animations[0]
    assert b"/drake/visualizer/CartPole/Cart" in anim and b"/drake/visualizer/CartPole/Pole" in anim
    # 0.5 s at 32 frames/s: keyframes 0..16 for each track.
    assert anim.count(b"\xa4time") >= 4 * 16
    # The geometry itself is embedded too (set_object commands).
    assert sum(b"set_object" in c for c in _commands(html)) >= 3
