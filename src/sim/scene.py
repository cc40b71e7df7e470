"""The simulated scenes: a textured room (inside of a box) with boxes and thin panels in it, or a
corridor with floor-to-ceiling pillars and doors along its walls (``scene=corridor``: long straight
vertical edges, the single-image cue of a camera's yaw during a rolling-shutter readout).

Every primitive is an oriented box ``{x : |R^T (x - c)| <= h}``; the room is seen from inside (rays
hit its far side), objects from outside. Ray casting is analytic (slab method), vectorised over
rays, with a Python loop over the handful of primitives and a conservative bounding-sphere cull.

Conventions
- ``R`` maps box-local coordinates into the world (``x_world = R x_local + c``).
- Faces are numbered ``2 * axis + side``: ``0: -x, 1: +x, 2: -y, 3: +y, 4: -z, 5: +z`` (local).
- Texture coordinates of a point on a face with normal axis ``a``: the local coordinates
  ``(y, -z)`` for ``a = 0``, ``(x, -z)`` for ``a = 1`` and ``(x, y)`` for ``a = 2``, shifted by
  ``h`` so they start at 0, divided by the face's ``scale`` (metres per texture width), plus the
  face's ``offset``. Vertical faces thus have the texture upright (world z up).
- World z is up; the floor is ``z = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from src.geometry import axis_angle_to_matrix

__all__ = [
    "SCENES",
    "Box",
    "Scene",
    "generate_corridor",
    "generate_scene",
    "sample_corridor",
    "sample_room",
]

# the scene generators of SimConfig.scene
SCENES = ("room", "corridor")

_EPS_T = 1e-6
_ARRAY_FIELDS = (
    "center", "rotation", "half", "face_tex", "face_scale", "face_offset", "face_gain",
)  # fmt: skip
_U_AXIS = (1, 0, 0)
_V_AXIS = (2, 2, 1)
_V_SIGN = (-1.0, -1.0, 1.0)


@dataclass(frozen=True)
class Box:
    """One oriented box with per-face texturing (see module conventions).

    Attributes:
        center: ``(3,)`` m. rotation: ``(3, 3)`` world <- local. half: ``(3,)`` half extents (m).
        inside: ``True`` for the room (rays start inside and hit its far faces).
        face_tex: ``(6,)`` texture index per face. face_scale: ``(6,)`` m per texture width.
        face_offset: ``(6, 2)`` texture offsets. face_gain: ``(6,)`` brightness factor.
        kind: ``"room"``, ``"box"`` or ``"panel"``.
    """

    center: np.ndarray
    rotation: np.ndarray
    half: np.ndarray
    inside: bool
    face_tex: np.ndarray
    face_scale: np.ndarray
    face_offset: np.ndarray
    face_gain: np.ndarray
    kind: str = "box"

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "inside": bool(self.inside),
            **{k: np.asarray(getattr(self, k)).tolist() for k in _ARRAY_FIELDS},
        }

    @classmethod
    def from_dict(cls, d: dict) -> Box:
        return cls(
            center=np.asarray(d["center"], dtype=np.float64),
            rotation=np.asarray(d["rotation"], dtype=np.float64),
            half=np.asarray(d["half"], dtype=np.float64),
            inside=bool(d["inside"]),
            face_tex=np.asarray(d["face_tex"], dtype=np.int64),
            face_scale=np.asarray(d["face_scale"], dtype=np.float64),
            face_offset=np.asarray(d["face_offset"], dtype=np.float64),
            face_gain=np.asarray(d["face_gain"], dtype=np.float64),
            kind=str(d["kind"]),
        )


@dataclass
class Scene:
    """Primitive 0 is the room; the others are objects inside it.

    ``cast`` and ``surface`` take torch tensors of one float dtype (float32 for rendering,
    float64 for the truth API).
    """

    boxes: list[Box]
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if not self.boxes or not self.boxes[0].inside or any(b.inside for b in self.boxes[1:]):
            raise ValueError("Scene: primitive 0 must be the room (inside=True), and only it")

    def to_dict(self) -> dict:
        return {"version": 1, "boxes": [b.to_dict() for b in self.boxes]}

    @classmethod
    def from_dict(cls, d: dict) -> Scene:
        if d.get("version") != 1:
            raise ValueError(f"scene version must be 1, got {d.get('version')!r}")
        return cls([Box.from_dict(b) for b in d["boxes"]])

    def _tensors(self, dtype: torch.dtype) -> dict[str, torch.Tensor]:
        if dtype not in self._cache:
            b = self.boxes
            self._cache[dtype] = {
                "c": torch.tensor(np.stack([x.center for x in b]), dtype=dtype),
                "R": torch.tensor(np.stack([x.rotation for x in b]), dtype=dtype),
                "h": torch.tensor(np.stack([x.half for x in b]), dtype=dtype),
                "radius": [float(np.linalg.norm(x.half)) for x in b],
                "tex": torch.tensor(np.concatenate([x.face_tex for x in b]), dtype=torch.int64),
                "scale": torch.tensor(np.concatenate([x.face_scale for x in b]), dtype=dtype),
                "off": torch.tensor(np.concatenate([x.face_offset for x in b]), dtype=dtype),
                "gain": torch.tensor(np.concatenate([x.face_gain for x in b]), dtype=dtype),
            }
        return self._cache[dtype]

    @staticmethod
    def _origin_rows(o_l: torch.Tensor, group, idx: torch.Tensor | None) -> torch.Tensor:
        """Per-origin local coordinates ``(K, 3)`` -> ``(3, M)`` for the rays ``idx`` (all rays
        when ``None``; with an int ``group`` as a ``(3, K, 1)`` view broadcasting against
        ``(3, K, group)``)."""
        if isinstance(group, torch.Tensor):
            rows = group if idx is None else group.index_select(0, idx)
        elif idx is None:
            return o_l.T[:, :, None]
        else:
            rows = idx if group == 1 else torch.div(idx, group, rounding_mode="floor")
        return o_l.index_select(0, rows).T

    def cast_soa(
        self,
        origins: torch.Tensor,
        dirs_t: torch.Tensor,
        group: int | torch.Tensor = 1,
        tiles: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
    ):
        """First hit of each ray (structure-of-arrays layout, the fast path of the renderer).

        Args:
            origins: ``(3,)`` one origin for all rays, or ``(K, 3)``: ray ``i`` starts at
                ``origins[i // group]`` (``K * group == N``), or at ``origins[group[i]]`` when
                ``group`` is an ``(N,)`` int64 tensor. World points inside the room.
            dirs_t: ``(3, N)`` unit directions (world), contiguous.
            group: consecutive rays sharing an origin (an image row of ``W`` rays), or the
                origin index of every ray.
            tiles: optional ``(axes (T, 3), half_angles (T,), rays (T, P))``: every ray lies
                within ``half_angles[i]`` of the unit direction ``axes[i]`` for the rays
                ``rays[i]`` (indices) of tile ``i``; the objects are then culled per tile.

        Returns:
            ``(t, prim, face)``: ``(N,)`` distance along the (unit) ray to the first surface,
            ``(N,)`` int64 primitive index, ``(N,)`` int64 face index (module conventions).
        """
        P = self._tensors(dirs_t.dtype)
        c, R, h = P["c"], P["R"], P["h"]
        n = dirs_t.shape[1]
        single = origins.ndim == 1
        indexed = isinstance(group, torch.Tensor)
        if not single and not indexed and origins.shape[0] * group != n:
            raise ValueError(
                f"cast: {origins.shape[0]} origins x group {group} do not match {n} rays"
            )
        shape = (3, n) if single or indexed else (3, origins.shape[0], group)
        # room: exit distance from inside, axis by axis
        d_l = (R[0].T @ dirs_t).view(shape)
        o_l = (origins - c[0]) @ R[0]
        o_l = o_l[:, None] if single else self._origin_rows(o_l, group, None)
        hb = h[0].view(3, *([1] * (len(shape) - 1)))
        t_far = torch.maximum((-hb - o_l) / d_l, (hb - o_l) / d_l).reshape(3, n)
        t_best, axis = t_far.min(0)
        d_l = d_l.reshape(3, n)
        face = 2 * axis + (torch.gather(d_l, 0, axis[None])[0] > 0).long()
        prim = torch.zeros(n, dtype=torch.int64)
        if single:
            o_ref, spread = origins, 0.0
        else:
            o_ref = origins.mean(0)
            spread = float((origins - o_ref).norm(dim=-1).max())
        for k in range(1, len(self.boxes)):
            w = c[k] - o_ref
            dist = float(w.norm())
            r = P["radius"][k] + spread
            if dist <= r:
                idx = torch.arange(n)
            elif tiles is not None:  # tiles whose cone meets the bounding sphere's cone
                axes, half, rays = tiles
                reach = (math.asin(r / dist) + half).clamp(max=math.pi)
                cand = ((axes @ (w / dist)) >= torch.cos(reach)).nonzero()[:, 0]
                idx = rays.index_select(0, cand).reshape(-1)
            else:  # conservative cone around the bounding sphere (inflated by the spread)
                cos_a = (1.0 - (r / dist) ** 2) ** 0.5
                idx = (((w / dist) @ dirs_t) >= cos_a).nonzero()[:, 0]
            if idx.numel() == 0:
                continue
            d_sub = R[k].T @ dirs_t.index_select(1, idx)  # (3, M) local directions
            o_k = (origins - c[k]) @ R[k]
            o_sub = o_k[:, None] if single else self._origin_rows(o_k, group, idx)
            hk = h[k][:, None]
            t1 = (-hk - o_sub) / d_sub  # 1/0 = inf gives the right slab bounds
            t2 = (hk - o_sub) / d_sub
            t_near, ax = torch.minimum(t1, t2).max(0)
            hit = (t_near <= torch.maximum(t1, t2).min(0).values) & (t_near > _EPS_T)
            better = hit & (t_near < t_best.index_select(0, idx))
            j = idx[better]
            t_best.index_copy_(0, j, t_near[better])
            prim.index_fill_(0, j, k)
            ax_b = ax[better]
            neg = torch.gather(d_sub[:, better], 0, ax_b[None])[0] < 0
            face.index_copy_(0, j, 2 * ax_b + neg.long())
        return t_best, prim, face

    def cast(self, origins: torch.Tensor, dirs: torch.Tensor):
        """First hit of each ray: ``origins`` ``(3,)`` or ``(N, 3)``, ``dirs`` ``(N, 3)`` unit.

        Returns ``(t, prim, face)`` as ``cast_soa``.
        """
        return self.cast_soa(origins, dirs.T.contiguous(), 1)

    def _face_table(self, dtype: torch.dtype) -> torch.Tensor:
        """``(12, P * 6)`` per (primitive, face): rows ``U (3), u0, V (3), v0, normal (3), gain``
        with ``u = p . U + u0``, ``v = p . V + v0`` for a world point ``p`` on the face."""
        key = ("faces", dtype)
        if key not in self._cache:
            rows = []
            for b in self.boxes:
                for f in range(6):
                    a = f // 2
                    ua, va, sv = _U_AXIS[a], _V_AXIS[a], _V_SIGN[a]
                    s = b.face_scale[f]
                    U = b.rotation[:, ua] / s
                    V = sv * b.rotation[:, va] / s
                    u0 = (b.half[ua] - b.center @ b.rotation[:, ua]) / s + b.face_offset[f, 0]
                    v0 = (b.half[va] - sv * (b.center @ b.rotation[:, va])) / s + b.face_offset[
                        f, 1
                    ]
                    rows.append([*U, u0, *V, v0, *b.rotation[:, a], b.face_gain[f]])
            self._cache[key] = torch.tensor(rows, dtype=dtype).T.contiguous()
        return self._cache[key]

    def surface_soa(
        self,
        origins: torch.Tensor,
        dirs_t: torch.Tensor,
        t: torch.Tensor,
        prim: torch.Tensor,
        face: torch.Tensor,
        group: int | torch.Tensor = 1,
    ):
        """Texture lookup parameters of the hit points found by ``cast_soa`` (same arguments).

        Returns:
            ``(tex, u, v, gain, cos_inc, scale)``, each ``(N,)``: texture index, texture
            coordinates, face gain, ``|cos|`` of the incidence angle, metres per texture width.
        """
        P = self._tensors(dirs_t.dtype)
        pf = prim * 6 + face
        tab = self._face_table(dirs_t.dtype)
        col = [tab[i].take(pf) for i in range(12)]
        if origins.ndim == 1:
            p = [origins[a] + t * dirs_t[a] for a in range(3)]
        elif isinstance(group, torch.Tensor):
            o = origins.index_select(0, group)
            p = [o[:, a] + t * dirs_t[a] for a in range(3)]
        else:
            k = origins.shape[0]
            p = [
                (origins[:, a : a + 1] + (t * dirs_t[a]).view(k, group)).reshape(-1)
                for a in range(3)
            ]
        u = p[0] * col[0] + p[1] * col[1] + p[2] * col[2] + col[3]
        v = p[0] * col[4] + p[1] * col[5] + p[2] * col[6] + col[7]
        cos_inc = (dirs_t[0] * col[8] + dirs_t[1] * col[9] + dirs_t[2] * col[10]).abs()
        return P["tex"].take(pf), u, v, col[11], cos_inc, P["scale"].take(pf)


def _yaw(angle: float) -> np.ndarray:
    aa = torch.tensor([0.0, 0.0, angle], dtype=torch.float64)
    return axis_angle_to_matrix(aa).numpy()


def _faces(rng: np.random.Generator, n_tex: int, scale_range: tuple[float, float]):
    lo, hi = np.log(scale_range[0]), np.log(scale_range[1])
    return dict(
        face_tex=rng.integers(0, n_tex, size=6),
        face_scale=np.exp(rng.uniform(lo, hi, size=6)),
        face_offset=rng.uniform(0.0, 1.0, size=(6, 2)),
        face_gain=rng.uniform(0.55, 1.0, size=6),
    )


def sample_room(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """Room half extents ``(3,)`` (floor at z = 0), mean IMU position ``p0`` and view yaw."""
    half = np.array([rng.uniform(3.0, 4.6), rng.uniform(2.5, 3.8), rng.uniform(1.3, 1.6)])
    p0 = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.4, 0.4), rng.uniform(1.2, 1.6)])
    yaw = float(rng.uniform(0.0, 2.0 * np.pi))
    return half, p0, yaw


def generate_scene(
    rng: np.random.Generator,
    room_half: np.ndarray,
    p0: np.ndarray,
    yaw: float,
    keepout: float,
    n_textures: int,
    n_boxes: int = 7,
    n_panels: int = 4,
) -> Scene:
    """A room with ``n_boxes`` boxes and ``n_panels`` thin panels, mostly in the viewing direction.

    Objects stay ``keepout`` metres (bounding sphere) away from ``p0``, so a camera within that
    radius never enters one; the first panel is placed close (0.15-0.5 m beyond ``keepout``) so
    every sequence has near depth, the others spread to ~4.5 m.
    """
    room = Box(
        center=np.array([0.0, 0.0, room_half[2]]),
        rotation=np.eye(3),
        half=np.asarray(room_half, dtype=np.float64),
        inside=True,
        kind="room",
        **_faces(rng, n_textures, (0.8, 3.0)),
    )
    boxes = [room]
    kinds = ["panel"] * n_panels + ["box"] * n_boxes
    for i, kind in enumerate(kinds):
        for _ in range(200):
            if kind == "panel":
                half = np.array([rng.uniform(0.2, 0.7), 0.01, rng.uniform(0.15, 0.6)])
                near = (0.15, 0.5) if i == 0 else (0.3, 3.5)
            else:
                half = rng.uniform(0.1, 0.5, size=3)
                near = (0.3, 4.0)
            radius = float(np.linalg.norm(half))
            rng_dist = keepout + radius + rng.uniform(*near)
            az = yaw + rng.uniform(-0.9, 0.9)
            on_floor = kind == "box" and rng.uniform() < 0.5
            z = half[2] if on_floor else p0[2] + rng.uniform(-0.8, 0.7)
            horiz = np.sqrt(max(rng_dist**2 - (z - p0[2]) ** 2, 0.0))
            center = np.array([p0[0] + horiz * np.cos(az), p0[1] + horiz * np.sin(az), z])
            # facing roughly back towards p0 (panel normal = local y)
            face_yaw = az + np.pi / 2 + rng.uniform(-0.6, 0.6)
            rot = _yaw(face_yaw)
            if kind == "panel":
                tilt = torch.tensor([rng.uniform(-0.25, 0.25), 0.0, 0.0], dtype=torch.float64)
                rot = rot @ axis_angle_to_matrix(tilt).numpy()
            corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * half
            world = corners @ rot.T + center
            inside_room = (
                (np.abs(world[:, :2]) < room_half[:2] - 0.02).all()
                and (world[:, 2] > -1e-9).all()
                and (world[:, 2] < 2 * room_half[2] - 0.05).all()
            )
            if inside_room and np.linalg.norm(center - p0) - radius >= keepout:
                break
        else:
            continue
        scale = (0.25, 1.2) if kind == "panel" else (0.3, 1.5)
        boxes.append(
            Box(
                center=center,
                rotation=rot,
                half=half,
                inside=False,
                kind=kind,
                **_faces(rng, n_textures, scale),
            )
        )
    return Scene(boxes)


def sample_corridor(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """Corridor half extents ``(3,)`` (long along x, floor at z = 0), mean IMU position ``p0``
    near its centre line at eye height, and the view yaw: along the corridor (either way)."""
    half = np.array([rng.uniform(6.0, 8.0), rng.uniform(1.1, 1.4), rng.uniform(1.3, 1.5)])
    p0 = np.array([rng.uniform(-2.0, 2.0), rng.uniform(-0.15, 0.15), rng.uniform(1.3, 1.6)])
    yaw = float(rng.integers(0, 2) * np.pi + rng.uniform(-0.15, 0.15))
    return half, p0, yaw


def _named_faces(
    rng: np.random.Generator, tex: int | tuple[int, ...], scale_range: tuple[float, float]
) -> dict[str, np.ndarray]:
    """Per-face texturing with the texture (or one of the textures) ``tex``."""
    faces = _faces(rng, 1, scale_range)
    choices = np.atleast_1d(np.asarray(tex, dtype=np.int64))
    faces["face_tex"] = rng.choice(choices, size=6)
    return faces


def generate_corridor(
    rng: np.random.Generator,
    half: np.ndarray,
    p0: np.ndarray,
    keepout: float,
    textures: dict[str, int],
) -> Scene:
    """A corridor (``half`` from :func:`sample_corridor`) with pillars and doors along both walls.

    Pillars (square, 0.16-0.3 m, floor to ceiling) stand against the walls every 1.0-1.8 m;
    between them doors (thin panels 0.8-1.0 m wide, 1.9-2.1 m high) are set into the walls. Every
    object stays ``keepout`` metres (horizontally) from ``p0``. ``textures`` names the texture
    indices used: ``walls``, ``floor``, ``ceiling``, ``pillars``, ``doors`` (the bank's
    straight-edged patterns: tiles, checkers, stripes).
    """
    room_faces = _named_faces(rng, textures["walls"], (1.0, 2.0))
    # faces 4 / 5: floor (-z) and ceiling (+z) of the room box
    room_faces["face_tex"][4], room_faces["face_tex"][5] = textures["floor"], textures["ceiling"]
    room = Box(
        center=np.array([0.0, 0.0, half[2]]), rotation=np.eye(3),
        half=np.asarray(half, dtype=np.float64), inside=True, kind="room", **room_faces,
    )  # fmt: skip
    boxes = [room]

    def clear(center: np.ndarray, box_half: np.ndarray) -> bool:
        # horizontal distance from p0 to the axis-aligned footprint
        d = np.maximum(np.abs(center[:2] - p0[:2]) - box_half[:2], 0.0)
        return float(np.linalg.norm(d)) >= keepout

    for side in (-1.0, 1.0):
        x = -half[0] + rng.uniform(0.2, 1.0)
        while x < half[0] - 0.3:
            w = rng.uniform(0.08, 0.15)
            ph = np.array([w, w, half[2] - 1e-3])
            c = np.array([x, side * (half[1] - w - 0.01), half[2]])
            if clear(c, ph):
                faces = _named_faces(rng, textures["pillars"], (0.3, 0.8))
                boxes.append(Box(c, np.eye(3), ph, inside=False, kind="box", **faces))
            gap = rng.uniform(1.0, 1.8)
            if rng.uniform() < 0.6 and x + gap < half[0] - 0.6:  # a door between two pillars
                dh = np.array([rng.uniform(0.4, 0.5), 0.01, rng.uniform(0.95, 1.05)])
                dc = np.array([x + gap / 2, side * (half[1] - 0.012), dh[2]])
                if clear(dc, dh):
                    faces = _named_faces(rng, textures["doors"], (0.4, 1.0))
                    boxes.append(Box(dc, np.eye(3), dh, inside=False, kind="panel", **faces))
            x += gap
    return Scene(boxes)
