"""Headless Meshcat recordings saved as one self-contained HTML file.

Usage::

    meshcat, visualizer = add_meshcat(builder, scene_graph)   # before builder.Build()
    ...build, simulate with the visualizer recording (start_recording(visualizer))...
    save_recording(meshcat, visualizer, "out/run.html")

``Meshcat()`` serves on localhost only and needs no browser; ``StaticHtml()`` inlines the viewer
and the meshes (base64), so the file opens offline (its only external reference is a VR-controller
profile used in VR mode).
"""

from __future__ import annotations

import os

from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role


def make_meshcat() -> Meshcat:
    """A headless Meshcat server (localhost, any free port)."""
    return Meshcat()


def add_meshcat(builder, scene_graph, meshcat: Meshcat | None = None, *, publish_period_sec: float = 1 / 32,
                role: Role = Role.kIllustration) -> tuple[Meshcat, MeshcatVisualizer]:
    """Adds a MeshcatVisualizer of ``scene_graph`` to ``builder``; returns (meshcat, visualizer).

    ``publish_period_sec`` sets the frame rate of the recording [s].
    """
    meshcat = meshcat if meshcat is not None else make_meshcat()
    params = MeshcatVisualizerParams()
    params.publish_period = publish_period_sec
    params.role = role
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
    return meshcat, visualizer


def start_recording(visualizer: MeshcatVisualizer) -> None:
    """Drops any previous recording and starts a new one (transforms are also set live)."""
    visualizer.DeleteRecording()
    visualizer.StartRecording(set_transforms_while_recording=False)


def save_recording(meshcat: Meshcat, visualizer: MeshcatVisualizer, path: str) -> str:
    """Stops and publishes the recording, then writes the self-contained HTML to ``path``.

    The file is written atomically (temporary file + ``os.replace``) with the user's umask like any other
    output. Returns ``path``.
    """
    visualizer.StopRecording()
    visualizer.PublishRecording()
    html = meshcat.StaticHtml()
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = os.path.join(folder, f".tmp-{os.getpid()}-{os.path.basename(path)}")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(html)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
