"""Geometry of the animated scene, as plain numpy arrays (no plotting here).

Every function places a body-fixed shape with a pose ``(c, R)``: centre ``c`` [m] and
rotation ``R`` body -> display frame, so a body point ``r`` is drawn at ``c + R r``
(equations.md §0: ``R`` maps body to the outer frame). Shapes:

* boxes for the bodies (:func:`box_corners`, :func:`box_faces`), sized from the port
  geometry (:func:`box_from_ports`) or from the mass properties (:func:`box_from_inertia`);
* body axes (:func:`body_axes`), port markers (:func:`port_ring`, :func:`port_axis`);
* the approach cone, apex at the target port and opening along its (rotating) axis
  (:func:`cone_surface`, :func:`cone_outline`), and the keep-out sphere
  (:func:`sphere_wireframe`);
* arrows (:func:`arrow_head`) for the thrust.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector, check_positive
from guidance.plant.ports import DockingPort

__all__ = [
    "BOX_FACES",
    "arrow_head",
    "body_axes",
    "box_corners",
    "box_faces",
    "box_from_inertia",
    "box_from_ports",
    "cone_outline",
    "cone_surface",
    "perpendicular_basis",
    "port_axis",
    "port_disc",
    "port_ring",
    "sphere_wireframe",
]


#: Unit-cube corner signs: corner ``i`` is at ``R (SIGNS[i] * size / 2)``.
_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                  dtype=float)
#: Corner indices of the six faces (-x, +x, -y, +y, -z, +z), each counter-clockwise seen
#: from outside.
BOX_FACES = np.array([
    [0, 1, 3, 2], [4, 6, 7, 5],
    [0, 4, 5, 1], [2, 3, 7, 6],
    [0, 2, 6, 4], [1, 5, 7, 3],
], dtype=np.intp)


def box_corners(center: Any, R: Any, size: Any) -> Arr:
    """The 8 corners ``c + R (s * size / 2)``, ``s`` in ``{-1, 1}^3``, of a box with edge
    lengths ``size`` [m] along its body axes: ``(8, 3)``, display frame."""
    c = as_vector(center, 3, "box center")
    Rm = np.asarray(R, dtype=float).reshape(3, 3)
    h = 0.5 * as_vector(size, 3, "box size")
    return c + (_SIGNS * h) @ Rm.T


def box_faces(center: Any, R: Any, size: Any) -> Arr:
    """The six faces of the box of :func:`box_corners` as quads: ``(6, 4, 3)`` (order -x,
    +x, -y, +y, -z, +z of the body axes)."""
    return box_corners(center, R, size)[BOX_FACES]


def box_from_inertia(mass_kg: float, inertia_kg_m2: Any) -> Arr:
    """Edge lengths [m] of the homogeneous box with the given mass and principal inertia.

    A solid box of edges ``(a, b, c)`` has ``J_x = m (b^2 + c^2) / 12`` (and cyclic), so
    ``a^2 = 6 (J_y + J_z - J_x) / m``. The triangle inequality of the inertia guarantees
    ``a^2 >= 0``; a flat axis (``a^2 = 0``) gets a tenth of the largest edge.
    """
    m = check_positive(mass_kg, "mass_kg", "kg")
    J = np.asarray(inertia_kg_m2, dtype=float)
    d = np.diag(J) if J.shape == (3, 3) else as_vector(J, 3, "inertia_kg_m2")
    if np.any(d <= 0.0):
        raise ModelParameterError(f"principal inertia {d} must be positive [kg m^2]")
    sq = 6.0 * (d.sum() - 2.0 * d) / m
    if np.any(sq < -1e-9 * d.sum() / m):
        raise ModelParameterError(
            f"principal inertia {d} violates the triangle inequality J_i <= J_j + J_k; "
            "no rigid body has it"
        )
    edges = np.sqrt(np.clip(sq, 0.0, None))
    return np.maximum(edges, 0.1 * float(np.max(edges)))


def box_from_ports(ports: Any, minimum_m: float = 0.5) -> Arr:
    """Edge lengths [m] of a body box whose faces carry its ports.

    Each port sits on the face its axis points through: along the body axis ``i`` of the
    port's largest axis component the half-edge is ``|r_i|`` (the port's distance from the
    centre of mass along it); the other half-edges are the largest such value, so the box
    is a cube for a single port on an axis. ``minimum_m`` bounds every edge from below.
    """
    lo = check_positive(minimum_m, "minimum_m", "m")
    half = np.zeros(3)
    for p in ports:
        if not isinstance(p, DockingPort):
            raise ModelParameterError(f"box_from_ports: {type(p).__name__} is not a DockingPort")
        a = np.asarray(p.axis)
        i = int(np.argmax(np.abs(a)))
        half[i] = max(half[i], abs(float(p.position_m[i])))
    top = float(np.max(half))
    half = np.where(half > 0.0, half, top)
    return np.maximum(2.0 * half, lo)


def body_axes(center: Any, R: Any, length_m: float) -> Arr:
    """Segments of the body axes x, y, z: ``(3, 2, 3)``; segment ``i`` runs from ``c`` to
    ``c + length R e_i`` (the ``i``-th column of ``R``)."""
    c = as_vector(center, 3, "axes center")
    Rm = np.asarray(R, dtype=float).reshape(3, 3)
    ends = c + length_m * Rm.T  # row i = c + L R e_i
    return np.stack([np.broadcast_to(c, (3, 3)), ends], axis=1)


def perpendicular_basis(axis: Any) -> tuple[Arr, Arr]:
    """Two unit vectors ``(u, w)`` with ``(u, w, axis)`` right-handed and orthonormal."""
    k = as_vector(axis, 3, "axis")
    k = k / np.linalg.norm(k)
    helper = np.eye(3)[int(np.argmin(np.abs(k)))]
    u = np.cross(k, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(k, u)


def port_ring(center: Any, R: Any, port: DockingPort, radius_m: float, n: int = 24) -> Arr:
    """A closed ring of ``n + 1`` points of radius ``radius_m`` [m] on the port face (the
    plane through the port centre normal to its axis), display frame ``(n + 1, 3)``; the
    first point lies along the port's roll reference (the marker on the face)."""
    c = as_vector(center, 3, "port center")
    Rm = np.asarray(R, dtype=float).reshape(3, 3)
    a = np.asarray(port.axis)
    e = np.asarray(port.roll_reference)
    f = np.cross(a, e)
    th = np.linspace(0.0, 2.0 * math.pi, n + 1)
    ring = np.asarray(port.position_m) + radius_m * (np.cos(th)[:, None] * e
                                                     + np.sin(th)[:, None] * f)
    return c + ring @ Rm.T


def port_axis(center: Any, R: Any, port: DockingPort, length_m: float) -> Arr:
    """Segment from the port centre ``c + R r`` out along its axis ``R a`` by ``length_m``
    [m]: ``(2, 3)``, display frame."""
    c = as_vector(center, 3, "port center")
    Rm = np.asarray(R, dtype=float).reshape(3, 3)
    p = c + Rm @ np.asarray(port.position_m)
    return np.stack([p, p + length_m * (Rm @ np.asarray(port.axis))])


def cone_surface(apex: Any, axis: Any, half_angle_rad: float, length_m: float,
                 n_theta: int = 33, n_len: int = 2) -> tuple[Arr, Arr, Arr]:
    """Grid ``(X, Y, Z)``, each ``(n_len, n_theta)``, of the cone surface with apex
    ``apex`` [m], unit ``axis`` and half-angle ``alpha``, from the apex to the slant height
    whose axial extent is ``length_m`` [m]: the point ``(i, j)`` is
    ``apex + s_i (axis + tan(alpha) (cos th_j u + sin th_j w))`` with ``s_i`` in
    ``[0, length]`` (row 0 is the apex, the last row the rim)."""
    c = as_vector(apex, 3, "cone apex")
    k = as_vector(axis, 3, "cone axis")
    k = k / np.linalg.norm(k)
    a = check_positive(half_angle_rad, "half_angle_rad", "rad")
    u, w = perpendicular_basis(k)
    th = np.linspace(0.0, 2.0 * math.pi, n_theta)
    s = np.linspace(0.0, length_m, n_len)
    dirs = k + math.tan(min(a, math.radians(89.0))) * (np.cos(th)[:, None] * u
                                                       + np.sin(th)[:, None] * w)
    pts = c + s[:, None, None] * dirs[None, :, :]
    return pts[..., 0], pts[..., 1], pts[..., 2]


def cone_outline(apex: Any, axis: Any, half_angle_rad: float, length_m: float,
                 n_theta: int = 48, n_generators: int = 4) -> tuple[Arr, Arr]:
    """The cone's rim circle ``(n_theta, 3)`` and ``n_generators`` generator segments
    ``(n_generators, 2, 3)`` from the apex to the rim (same cone as
    :func:`cone_surface`)."""
    X, Y, Z = cone_surface(apex, axis, half_angle_rad, length_m, n_theta, 2)
    rim = np.stack([X[-1], Y[-1], Z[-1]], axis=1)
    apex_pt = np.array([X[0, 0], Y[0, 0], Z[0, 0]])
    step = max(1, (n_theta - 1) // max(n_generators, 1))
    gens = np.stack([np.stack([apex_pt, rim[j]]) for j in range(0, n_theta - 1, step)])
    return rim, gens[:n_generators]


def sphere_wireframe(radius_m: float, center: Any = (0.0, 0.0, 0.0), n_lat: int = 5,
                     n_lon: int = 8, n: int = 49, pole: str = "z") -> list[Arr]:
    """Polylines of a sphere of radius ``radius_m`` [m]: ``n_lat`` parallels (the equator
    included when odd) about the ``pole`` axis (``"x"``, ``"y"`` or ``"z"``) and ``n_lon``
    meridians through it, each ``(n, 3)``."""
    r = check_positive(radius_m, "radius_m", "m")
    c = as_vector(center, 3, "sphere center")
    if pole not in ("x", "y", "z"):
        raise ModelParameterError(f"pole = {pole!r} must be 'x', 'y' or 'z'")
    roll = ("x", "y", "z").index(pole) - 2  # cyclic permutation taking z to the pole axis
    th = np.linspace(0.0, 2.0 * math.pi, n)
    lines: list[Arr] = []
    for lat in np.linspace(-math.pi / 2, math.pi / 2, n_lat + 2)[1:-1]:
        z = r * math.sin(lat) * np.ones(n)
        rr = r * math.cos(lat)
        lines.append(np.stack([rr * np.cos(th), rr * np.sin(th), z], axis=1))
    ph = np.linspace(0.0, math.pi, n)
    for lon in np.linspace(0.0, math.pi, n_lon, endpoint=False):
        lines.append(r * np.stack([np.sin(ph) * math.cos(lon), np.sin(ph) * math.sin(lon),
                                   np.cos(ph)], axis=1))
    return [c + np.roll(ln, roll, axis=1) for ln in lines]


def port_disc(center: Any, R: Any, port: DockingPort, radius_m: float, lift_m: float,
              n: int = 16) -> tuple[Arr, Arr]:
    """A filled port disc and its roll marker, as polygons: the disc ``(n, 3)`` of radius
    ``radius_m`` on the port face lifted ``lift_m`` [m] out along the port axis (so that
    depth sorting puts it in front of its face), and a triangle ``(3, 3)`` from the centre
    towards the roll reference, lifted twice as much; display frame."""
    c = as_vector(center, 3, "port center")
    Rm = np.asarray(R, dtype=float).reshape(3, 3)
    a = np.asarray(port.axis)
    e = np.asarray(port.roll_reference)
    f = np.cross(a, e)
    p = np.asarray(port.position_m)
    th = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    disc = p + lift_m * a + radius_m * (np.cos(th)[:, None] * e + np.sin(th)[:, None] * f)
    tip = p + 2 * lift_m * a
    tri = np.stack([tip + 0.95 * radius_m * e, tip + 0.25 * radius_m * f,
                    tip - 0.25 * radius_m * f])
    return c + disc @ Rm.T, c + tri @ Rm.T


def arrow_head(tip: Any, direction: Any, length_m: float, n: int = 8) -> Arr:
    """Triangles ``(n, 3, 3)`` of a conical arrow head of length ``length_m`` [m] (base
    radius a third of it) ending at ``tip`` and pointing along ``direction``."""
    p = as_vector(tip, 3, "arrow tip")
    d = as_vector(direction, 3, "arrow direction")
    nd = float(np.linalg.norm(d))
    if nd == 0.0:
        raise ModelParameterError("arrow_head: the direction is the zero vector")
    d = d / nd
    u, w = perpendicular_basis(d)
    th = np.linspace(0.0, 2.0 * math.pi, n + 1)
    base = p - length_m * d + (length_m / 3.0) * (np.cos(th)[:, None] * u
                                                  + np.sin(th)[:, None] * w)
    return np.stack([np.broadcast_to(p, (n, 3)), base[:-1], base[1:]], axis=1)
