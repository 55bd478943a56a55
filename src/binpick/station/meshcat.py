"""Meshcat in a station diagram: a viewer bound to loopback by default, the
illustration and contact visualizers, and HTML recordings."""

from __future__ import annotations

import socket
import threading
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams

from binpick.errors import ScenarioError
from binpick.io import write_text

# Drake's default host '*' listens on every interface; the viewer stays local unless asked.
DEFAULT_HOST = "127.0.0.1"


# s: a host name that does not resolve within this is refused (DNS can hang for minutes).
RESOLVE_TIMEOUT = 5.0


def make_meshcat(host: str = DEFAULT_HOST, port: int | None = None) -> Meshcat:
    """A Meshcat server listening on ``host`` (loopback unless the user says otherwise).
    ScenarioError, within seconds, for a host that does not resolve or cannot be bound,
    or a port that is taken or out of range."""
    if port is not None and not 1 <= port <= 65535:
        raise ScenarioError(f"--meshcat-port {port}; expected a port from 1 to 65535")
    address = _resolve(host)
    if port is not None:
        with socket.socket(address[0], socket.SOCK_STREAM) as probe:
            try:
                probe.bind((address[1], port))
            except OSError as e:
                raise ScenarioError(f"--meshcat-port {port} on {host}: {e.strerror} (in use "
                                    f"by another program?)") from None
    try:
        return Meshcat(MeshcatParams(host=host, port=port, show_stats_plot=False))
    except RuntimeError as e:
        raise ScenarioError(f"Meshcat cannot listen on {host}"
                            + (f":{port}" if port else "") + f": {str(e)[:200]}") from None


def _resolve(host: str) -> tuple[int, str]:
    """(address family, address) of ``host``, or ScenarioError after RESOLVE_TIMEOUT."""
    if host in ("*", ""):  # Drake's "every interface"
        return socket.AF_INET, "0.0.0.0"
    found: list = []

    def lookup() -> None:
        try:
            found.append(socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)[0])
        except OSError as e:
            found.append(e)

    worker = threading.Thread(target=lookup, daemon=True)
    worker.start()
    worker.join(RESOLVE_TIMEOUT)
    if not found:
        raise ScenarioError(f"--meshcat-host {host!r} did not resolve within "
                            f"{RESOLVE_TIMEOUT:g} s")
    if isinstance(found[0], OSError):
        raise ScenarioError(f"--meshcat-host {host!r} does not resolve: {found[0]}")
    family, _, _, _, sockaddr = found[0]
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((sockaddr[0], 0))
        except OSError as e:
            raise ScenarioError(f"--meshcat-host {host!r} ({sockaddr[0]}) is not an address "
                                f"of this machine: {e.strerror}") from None
    return family, sockaddr[0]


def look_into_bin(meshcat: Meshcat, bin_) -> None:
    """Point the Meshcat camera into ``bin_`` (a BinGeometry) from above and to one side."""
    target = np.array(bin_.p_WB) + np.array([0.0, 0.0, 0.1])
    meshcat.SetCameraPose(target + np.array([0.55, 0.45, 0.6]), target)


def look_at_station(meshcat: Meshcat) -> None:
    """Point the Meshcat camera at the two-bin cell from outside its corner between the bins."""
    target = np.array([0.3, -0.3, 0.15])
    meshcat.SetCameraPose(np.array([1.45, -1.45, 1.1]), target)


def add_visualizer(builder, scene_graph, meshcat: Meshcat) -> MeshcatVisualizer:
    """Illustration-role visualizer on ``meshcat``; recordable."""
    return MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)


def add_contact_visualizer(builder, plant, meshcat, *, newtons_per_meter: float = 10.0):
    """Drake's ContactVisualizer on ``plant``: point contacts as force arrows, hydroelastic
    contacts as force and moment arrows at the patch centroid. Call before builder.Build()."""
    params = ContactVisualizerParams()
    params.newtons_per_meter = newtons_per_meter
    params.force_threshold = 1e-3
    return ContactVisualizer.AddToBuilder(builder, plant, meshcat, params)


def _visualizers(diagram) -> list[MeshcatVisualizer]:
    return [s for s in diagram.GetSystems() if isinstance(s, MeshcatVisualizer)]


def start_recording(diagram) -> None:
    """Start recording every MeshcatVisualizer in ``diagram``."""
    for v in _visualizers(diagram):
        v.StartRecording(set_transforms_while_recording=True)


def save_recording(diagram, meshcat: Meshcat, path: str | Path) -> Path:
    """Publish the recording of ``diagram``'s visualizers and write a self-contained HTML file."""
    for v in _visualizers(diagram):
        v.StopRecording()
        v.PublishRecording()
    return write_text(path, meshcat.StaticHtml())
