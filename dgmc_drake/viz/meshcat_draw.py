"""Drawing trajectories of group elements in Drake's Meshcat, and writing static HTML replays.

Every Meshcat server the project starts comes from `start_meshcat` and listens on loopback only
(``localhost``). To open the page from another machine, set ``DGMC_MESHCAT_HOST`` to the interface to
listen on, e.g. ``DGMC_MESHCAT_HOST=0.0.0.0 dgmc run helicopter-canyon --meshcat`` (all interfaces:
anyone who can reach the port sees and can drive the page).
"""

import ipaddress
import os
import re
import socket
import sys

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, Rgba

from dgmc_drake.lie import to_rigid_transform
from dgmc_drake.results import write_text_atomic

_AXIS_COLOURS = (Rgba(0.85, 0.1, 0.1, 1), Rgba(0.1, 0.7, 0.1, 1), Rgba(0.1, 0.2, 0.85, 1))


HOST_VARIABLE = "DGMC_MESHCAT_HOST"
"""The environment variable that widens Meshcat's bind (default: loopback only, see `meshcat_host`)."""

_WILDCARDS = ("*", "0.0.0.0", "::")
_HOSTNAME = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)(\.(?!-)[A-Za-z0-9-]{1,63}(?<!-))*\.?")


def meshcat_host():
    """The interface Meshcat listens on: ``localhost`` (loopback only) unless ``DGMC_MESHCAT_HOST`` names
    another, e.g. ``0.0.0.0`` or ``*`` (all interfaces: other machines can open the page), an IP address
    or a host name. Unset or empty means ``localhost``; anything else raises ValueError."""
    value = os.environ.get(HOST_VARIABLE, "").strip()
    if not value:
        return "localhost"
    if value in _WILDCARDS:
        return value
    try:
        ipaddress.ip_address(value)
        return _bindable(value)
    except ValueError as error:
        if str(error).startswith(HOST_VARIABLE):
            raise
    if not (len(value) <= 253 and _HOSTNAME.fullmatch(value)):
        raise ValueError(
            f"{HOST_VARIABLE}: must be localhost, an IP address, a host name or * (all interfaces), got {value[:80]!r}"
        )
    return _bindable(value)


def _bindable(host):
    """``host`` if this machine can listen on it (resolved now, bound on a spare port and released), so
    that a name that does not resolve or an address of another machine is refused before any work,
    not by Meshcat after it (where a name that does not resolve can also stall for minutes)."""
    try:
        addresses = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM, flags=socket.AI_NUMERICHOST)
    except socket.gaierror:  # a name: resolve it, but only if it names this machine's own interfaces
        try:
            addresses = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
        except (socket.gaierror, UnicodeError) as error:
            raise ValueError(f"{HOST_VARIABLE}: {host!r} does not resolve ({error})") from None
    family, _, _, _, address = addresses[0]
    try:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.bind((address[0], 0))
    except OSError as error:
        raise ValueError(
            f"{HOST_VARIABLE}: this machine cannot listen on {host!r} ({error.strerror or type(error).__name__})"
        ) from None
    return host


def start_meshcat():
    """Drake's Meshcat server, listening on `meshcat_host()` (loopback unless ``DGMC_MESHCAT_HOST`` says
    otherwise); Drake logs its URL. A wider bind is announced on stderr."""
    host = meshcat_host()
    shown = "localhost" if host in _WILDCARDS else f"[{host}]" if ":" in host else host
    try:
        meshcat = Meshcat(MeshcatParams(host=host, web_url_pattern=f"http://{shown}:{{port}}"))
    except RuntimeError as error:
        if host == "localhost":
            raise
        raise ValueError(f"{HOST_VARIABLE}: Meshcat cannot listen on {host!r} ({error})") from None
    if not _loopback(host):
        where = "all interfaces" if host in _WILDCARDS else host
        print(
            f"Meshcat listens on {where} ({HOST_VARIABLE}={host}): other machines can open port {meshcat.port()}",
            file=sys.stderr,
        )
    return meshcat


def _loopback(host):
    try:
        return host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def poses(configurations):
    """(positions (N, 3), rotations (N, 3, 3)) of SO(3), SE(2) or SE(3) configurations.

    SO(3) trajectories are laid out along x (one unit per knot) so the frames can be told apart.
    """
    g = np.asarray(configurations, dtype=float)
    if g.shape[-2:] == (3, 3) and np.allclose(g[:, 2, :], [0, 0, 1]):
        transforms = to_rigid_transform(g)
        return (np.array([X.translation() for X in transforms]), np.array([X.rotation().matrix() for X in transforms]))
    if g.shape[-2:] == (4, 4):
        return g[:, :3, 3].copy(), g[:, :3, :3].copy()
    if g.shape[-2:] == (3, 3):
        return np.stack([np.arange(len(g)), np.zeros(len(g)), np.zeros(len(g))], -1) * 1.0, g.copy()
    raise ValueError(f"configurations must have shape (N, 3, 3) or (N, 4, 4), got shape {g.shape}")


def draw_trajectory(meshcat, path, configurations, frame_length=None, rgba=Rgba(0.2, 0.2, 0.2, 1), camera=True):
    """The path as a polyline and a body frame (red x, green y, blue z) at every knot; with ``camera``
    the camera looks at the middle of the path from far enough to see all of it (interactive redraws
    pass False, so the user's view stays put)."""
    positions, rotations = poses(configurations)
    extent = np.ptp(positions, axis=0).max() if len(positions) > 1 else 1.0
    length = frame_length if frame_length is not None else max(0.05 * extent, 1e-3)
    meshcat.SetLine(f"{path}/line", positions.T.copy(), 2.0, rgba)
    centre = (positions.min(axis=0) + positions.max(axis=0)) / 2
    if camera:
        meshcat.SetCameraPose(centre + max(extent, 1.0) * np.array([0.9, -1.4, 0.8]), centre)
    for axis, colour in enumerate(_AXIS_COLOURS):
        ends = positions + length * rotations[:, :, axis]
        meshcat.SetLineSegments(f"{path}/axis_{axis}", positions.T.copy(), ends.T.copy(), 2.0, colour)


def hold(meshcat):
    """Keeps a live Meshcat open until the user presses Enter (returns at once without a terminal)."""
    if sys.stdin is not None and sys.stdin.isatty():
        input(f"Meshcat is at {meshcat.web_url()}; press Enter to exit. ")


def write_html(meshcat, path):
    """Meshcat's self-contained `StaticHtml` replay, written atomically."""
    write_text_atomic(path, meshcat.StaticHtml())


def publish(meshcat, html=None, wait=False):
    """Prints the live page's URL, writes the `StaticHtml` replay to ``html`` (if given), and with
    ``wait`` keeps the server up until Enter (`hold`): the end of every program's Meshcat view."""
    print(f"  Meshcat: {meshcat.web_url()}")
    if html:
        write_html(meshcat, html)
        print(f"wrote {html}")
    if wait:
        hold(meshcat)
