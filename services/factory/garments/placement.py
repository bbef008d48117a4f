"""Initial 3D placement of the flat panels around the T-posed body, before sewing.

Each panel is wrapped around an ellipse fitted to the body part it covers: torso panels
around the torso (front from +Z, back from -Z), trouser legs around each leg, sleeves
around the horizontal arms. Seams then start a few centimetres apart and the cloth
simulation only has to close them. The placement need not preserve lengths: the cloth's
rest shape is the flat pattern itself.
"""

import numpy as np
from scipy.spatial import cKDTree

from services.factory.avatar.measure import ARM_BONES, HEAD_BONES, Section, dominant_bones, section
from services.factory.garments.mesher import PatternMesh
from services.pipeline.avatar import Avatar

MARGIN = 0.012


def ellipse_point(sec: Section, scale: float, theta0: float, u: np.ndarray) -> np.ndarray:
    """Points ``(k, 2)`` (x, z) at signed arc length ``u (k,)`` from angle ``theta0``.

    Angles run from +Z (0) towards +X (pi/2); the ellipse is ``sec`` scaled by ``scale``.
    """
    a, b = sec.half_width * scale, sec.half_depth * scale
    theta = theta0 + np.linspace(-2 * np.pi, 2 * np.pi, 4097)
    x, z = a * np.sin(theta), b * np.cos(theta)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(z)))])
    s -= np.interp(theta0, theta, s)
    t = np.interp(u, s, theta)
    return np.stack([sec.center_x + a * np.sin(t), sec.center_z + b * np.cos(t)], axis=1)


def quarter(sec: Section) -> float:
    return sec.perimeter / 4.0


def _wrap_rows(points2d: np.ndarray, sections, half_widths, centers, theta0: float) -> np.ndarray:
    out = np.empty((len(points2d), 3))
    for i, ((x, y), sec, hw, xc) in enumerate(zip(points2d, sections, half_widths, centers, strict=True)):
        scale = max(hw / quarter(sec), 1.0 + MARGIN / min(sec.half_width, sec.half_depth))
        xz = ellipse_point(sec, scale, theta0, np.array([x - xc]))[0]
        out[i] = (xz[0], y, xz[1])
    return out


def push_out(points: np.ndarray, body: np.ndarray, normals: np.ndarray, margin: float = MARGIN) -> np.ndarray:
    """Move points that are closer than ``margin`` to the body surface out along its normal."""
    tree = cKDTree(body)
    points = points.copy()
    for _ in range(3):
        _, idx = tree.query(points)
        depth = np.einsum("ij,ij->i", points - body[idx], normals[idx])
        close = depth < margin
        points[close] += (margin - depth[close])[:, None] * normals[idx[close]]
    return points


def place_tshirt(mesh: PatternMesh, avatar: Avatar, body: np.ndarray, bones: np.ndarray) -> np.ndarray:
    """Initial positions ``(n, 3)`` of the T-shirt around the T-posed ``body``."""
    m = mesh.pattern.measurements
    dom = dominant_bones(avatar.bone_names, avatar.joints, avatar.weights)
    torso = body[~np.array([d.startswith(ARM_BONES + HEAD_BONES) for d in dom])]
    ya = m["armpit_y"]
    # Without sleeves, nothing holds the shoulders down while the seams close over them: the
    # rows above the armpit are wrapped around the body at their own height, so that the
    # shoulder seams start close (around the chest, they lift the panels as they close).
    sleeveless = not any(p.name.startswith("sleeve") for p in mesh.pattern.panels)
    top = m["shoulder_y"] - 0.02 if sleeveless else ya - 0.02
    out = np.empty((len(mesh.points), 3))
    cache: dict[float, Section] = {}

    def sec_at(y: float) -> Section:
        key = round(float(np.clip(y, m["hem_y"], top)), 2)
        if key not in cache:
            cache[key] = section(torso, key, band=0.015)
        return cache[key]

    for pid, panel in enumerate(mesh.pattern.panels):
        sel = np.flatnonzero(mesh.vertex_panel == pid)
        pts = mesh.points[sel]
        if panel.name.startswith("sleeve"):
            out[sel] = _place_sleeve(pts, panel.name[-1], m, avatar, bones)
            continue
        theta0 = 0.0 if panel.facing == "front" else np.pi
        secs = [sec_at(y) for y in pts[:, 1]]
        hws = [panel.extent(y if sleeveless else min(y, ya))[1] for y in pts[:, 1]]
        out[sel] = _wrap_rows(pts, secs, hws, np.zeros(len(pts)), theta0)
    return out


def _place_sleeve(pts: np.ndarray, side: str, m: dict, avatar: Avatar, bones: np.ndarray) -> np.ndarray:
    """Sleeve points around the upper arm's axis; a long sleeve (``elbow_along`` in its
    measurements) turns at the elbow to follow the forearm, which the T-pose bends forward."""
    bone = bones[avatar.bone_index[f"upperarm01.{side.upper()}"]]
    joint, axis = bone[:3, 3], bone[:3, 1] / np.linalg.norm(bone[:3, 1])
    up = np.array([0.0, 1.0, 0.0])
    up = up - axis * (axis @ up)
    up /= np.linalg.norm(up)
    # Left sleeve: pattern +x runs to the back (-Z); right sleeve: to the front (+Z).
    back = np.array([0.0, 0.0, -1.0])
    back -= axis * (axis @ back) + up * (up @ back)
    back /= np.linalg.norm(back)
    around = back if side == "l" else -back
    top = m["sleeve_length"] + m["cap_height"]
    start = abs(m["shoulder_x"] - abs(joint[0]))
    elbow_at = m.get("elbow_along", np.inf) + start
    if np.isfinite(elbow_at):
        elbow = joint + elbow_at * axis
        wrist = bones[avatar.bone_index[f"wrist.{side.upper()}"], :3, 3]
        turn = _rotation(axis, (wrist - elbow) / np.linalg.norm(wrist - elbow))
    out = np.empty((len(pts), 3))
    for i, (x, y) in enumerate(pts):
        width = m["cuff_width"] + (m["sleeve_width"] - m["cuff_width"]) * min(y / m["sleeve_length"], 1.0)
        r = width / (2 * np.pi) + 0.004
        phi = x / r
        along = start + (top - y)
        ring = r * (np.cos(phi) * up + np.sin(phi) * around)
        if along <= elbow_at:
            out[i] = joint + along * axis + ring
        else:
            out[i] = elbow + turn @ ((along - elbow_at) * axis + ring)
    return out


def _rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation ``(3, 3)`` that turns unit vector ``a`` onto unit vector ``b`` (Rodrigues)."""
    v, c = np.cross(a, b), float(a @ b)
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def place_trousers(mesh: PatternMesh, avatar: Avatar, body: np.ndarray, bones: np.ndarray) -> np.ndarray:
    """Initial positions ``(n, 3)`` of the trousers around the legs of ``body``."""
    m = mesh.pattern.measurements
    dom = dominant_bones(avatar.bone_names, avatar.joints, avatar.weights)
    lower = body[~np.array([d.startswith(ARM_BONES) for d in dom])]
    ycr = m["crotch_y"]
    cache: dict[tuple, Section] = {}

    def sec_at(part: str, y: float) -> Section:
        if part == "torso":
            key = (part, round(float(np.clip(y, ycr + 0.04, m["waist_y"])), 2))
            pts = lower
        else:
            key = (part, round(float(np.clip(y, m["hem_y"] + 0.02, ycr - 0.03)), 2))
            pts = lower[lower[:, 0] > 0.005] if part == "l" else lower[lower[:, 0] < -0.005]
        if key not in cache:
            cache[key] = section(pts, key[1], band=0.015)
        return cache[key]

    out = np.empty((len(mesh.points), 3))
    for pid, panel in enumerate(mesh.pattern.panels):
        sel = np.flatnonzero(mesh.vertex_panel == pid)
        pts = mesh.points[sel]
        side = panel.name[-1]
        theta0 = 0.0 if panel.facing == "front" else np.pi
        ext = [panel.extent(y) for y in pts[:, 1]]
        # Panels drawn with the outseam at -x (front_r, back_l) measure widths from there.
        outseam_plus = panel.name in ("front_l", "back_r")
        torso_hw = [e[1] if outseam_plus else -e[0] for e in ext]
        torso = _wrap_rows(pts, [sec_at("torso", y) for y in pts[:, 1]], torso_hw, np.zeros(len(pts)), theta0)
        leg = _wrap_rows(
            pts,
            [sec_at(side, y) for y in pts[:, 1]],
            [(e[1] - e[0]) / 2 for e in ext],
            [(e[1] + e[0]) / 2 for e in ext],
            theta0,
        )
        w = np.clip((pts[:, 1] - (ycr - 0.02)) / 0.1, 0.0, 1.0)
        w = w * w * (3 - 2 * w)
        out[sel] = (1 - w)[:, None] * leg + w[:, None] * torso
    return out
