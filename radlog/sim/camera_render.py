"""The simulator's camera: renders the 3D world through a pinhole camera with lens distortion.

Pure numpy/OpenCV, no file I/O.  World frame ``world`` (x east, y north, z up, ground z = 0); the
camera pose is ``T_camera_world`` (p_camera = R p_world + t, camera frame = OpenCV optical frame);
pixels (u, v) have their origin at the centre of the top-left pixel (DESIGN.md).

How an image is made (see :class:`CameraRenderer`):

- **Static background, once per camera pose**: every pixel is undistorted to its exact viewing ray
  (``cv2.undistortPoints`` run to convergence, or :func:`radlog.vision.camera.normalize_pixels` for
  models OpenCV's point undistortion lacks), which is intersected with the ground plane or
  looks into the sky.  The ground gets a multi-octave asphalt texture, tar patches, painted
  markings (parking bays or lane lines) box-filtered over the pixel's ground footprint (so far
  lines fade instead of aliasing), Lambert lighting and aerial haze; the sky a zenith-horizon
  gradient, a sun glow and clouds; a distant tree/building line sits on the horizon.  Static
  clutter (parked cars, poles, kerbs) is drawn into it with a per-pixel depth and instance id.
- **Per frame**: a copy of the background; each moving object's :func:`radlog.sim.bodies.body_parts`
  are meshed (boxes, polygonal cylinders, UV spheres), back-face culled, Lambert shaded from the
  scene lighting (cabin sides get darker window panes, car bodies lights and number plates, wheels
  rims; bicycle wheels are tyre rings), their polygon edges subdivided and every vertex projected
  through the lens distortion (so straight edges bend as the lens bends them; faces that cross the
  near plane or leave a guard frustum are clipped in 3D first), and filled with ``cv2.fillPoly`` in
  a painter's order between convex parts found from separating planes.  Sun shadows are cast on
  the ground.  Against static clutter a depth test decides per pixel.  Sensor noise comes from a
  precomputed noise tile at a random offset.
- The instance buffer (object_id per pixel, -1 for background) is drawn with the same polygons:
  ground truth for labels (visibility), never seen by calibrate-side stages.  fillPoly covers
  every pixel a polygon's edge touches, so silhouettes are up to half a pixel fatter than the
  exact geometric coverage.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray

from radlog.errors import ConfigError, OutputError
from radlog.sim.textures import (
    box_coverage,
    interval_coverage,
    periodic_noise_1d,
    periodic_noise_tile,
    sample_tile,
    smoothstep,
)
from radlog.vision.camera import distort_normalized, normalize_pixels

if TYPE_CHECKING:
    from radlog.sim.bodies import BodyPart
    from radlog.sim.world import Lighting, ObjectState, SceneSnapshot
    from radlog.vision.intrinsics import CameraIntrinsics

Array = NDArray[Any]
"""Any numpy array (shapes and units are in the docstrings)."""

#: Object classes rendered once into the static background (when they do not move).
STATIC_CLASSES: frozenset[str] = frozenset({"parked_car", "pole", "kerb"})

_SHIFT = 4  # fillPoly sub-pixel bits
_CYL_SIDES = 12  # sides of the polygonal cylinders
_SCALE = float(1 << _SHIFT)


@dataclass(frozen=True)
class RenderStyle:
    """Appearance options of the simulated camera (one per renderer)."""

    markings: str = "parking"
    """Ground markings: "parking" (rows of parking bays laid out from the ground seed), "street" (a
    two-lane road with a dashed centre line, edge lines and pavements) or "none"."""
    road_heading_deg: float = 0.0
    """Street markings: direction of the road from world +x, counter-clockwise (degrees)."""
    road_center_m: tuple[float, float] = (0.0, 0.0)
    """Street markings: a world (x, y) point on the road's centre line (m)."""
    lane_width_m: float = 3.5
    """Street markings: width of one lane (m); the kerbs are at +-lane_width_m from the centre line."""
    pavement_width_m: float = 3.5
    """Street markings: width of the concrete pavement beyond each kerb (asphalt lies beyond it) (m)."""
    lot_half_extent_m: float = 45.0
    """Parking markings: half side of the square marked area around the world origin (m)."""
    noise_sigma_dn: float = 2.0
    """Standard deviation of the additive sensor noise (8-bit digital numbers)."""
    antialias: bool = True
    """Anti-aliased polygon edges in the colour image (the instance buffer is never anti-aliased)."""
    max_edge_px: float = 48.0
    """Polygon edges longer than this on the image are subdivided before distortion (px)."""
    haze_distance_m: float = 350.0
    """Aerial perspective: distance over which the ground fades 63 % towards the horizon colour (m)."""
    vignetting: float = 0.18
    """Relative brightness loss in the image corners."""
    shadows: bool = True
    """Cast sun shadows of moving objects on the ground."""
    skyline: bool = True
    """Draw a distant tree/building line on the horizon."""
    near_m: float = 0.05
    """Near clipping distance along the optical axis (m)."""


@dataclass(frozen=True)
class RenderResult:
    """One rendered camera image with its ground-truth instance buffer."""

    image_bgr: NDArray[np.uint8]
    """[H, W, 3] the image, BGR (OpenCV order), 8 bit."""
    instance_ids: NDArray[np.int32]
    """[H, W] object_id of the nearest surface per pixel, -1 for ground and sky."""
    visible_px: Mapping[int, int]
    """object_id → number of pixels where the object is the nearest surface (in the image)."""
    unoccluded_px: Mapping[int, int]
    """object_id → number of pixels the object would cover with nothing in front (in the image)."""
    silhouette_bbox_px: Mapping[int, tuple[int, int, int, int]]
    """object_id → (u_min, v_min, u_max, v_max), inclusive pixel bounds of its unoccluded silhouette."""

    def visible_fraction(self, object_id: int) -> float:
        """Visible / unoccluded pixels of an object (0 when it covers no pixel of the image)."""
        total = self.unoccluded_px.get(object_id, 0)
        return self.visible_px.get(object_id, 0) / total if total > 0 else 0.0


def default_intrinsics(width: int = 1280, height: int = 720) -> CameraIntrinsics:
    """A USB-webcam-like camera: ~70 deg horizontal field of view, mild barrel distortion (plumb_bob).

    fx = fy = 0.72 * width px; principal point a few pixels off the image centre;
    D = (k1, k2, p1, p2, k3) = (-0.11, 0.06, 0.0005, -0.0003, -0.01).
    """
    from radlog.vision.intrinsics import CameraIntrinsics

    f = 0.72 * width
    return CameraIntrinsics.pinhole(
        width, height, f, f, (width - 1) / 2 + 0.004 * width, (height - 1) / 2 - 0.003 * height,
        distortion_model="plumb_bob", D=[-0.11, 0.06, 0.0005, -0.0003, -0.01],
    )  # fmt: skip


# --------------------------------------------------------------------------------------------------
# meshes of the unit primitives
# --------------------------------------------------------------------------------------------------
class _Mesh(NamedTuple):
    """Convex planar polygons of a unit primitive, with each polygon's boundary subdivided."""

    points: Array  # [P, 3] all boundary points, face after face (unit coordinates)
    starts: Array  # [F+1] start index of each face in `points`
    normals: Array  # [F, 3] outward unit normals (unit coordinates)
    centroids: Array  # [F, 3]


def _box_polys() -> tuple[list[Array], list[Array]]:
    polys, normals = [], []
    for j in range(3):
        a, b = (j + 1) % 3, (j + 2) % 3
        for s in (1.0, -1.0):
            corners = []
            for ca, cb in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[j], p[a], p[b] = s, ca, cb
                corners.append(p)
            n = np.zeros(3)
            n[j] = s
            polys.append(np.array(corners))
            normals.append(n)
    return polys, normals


def _cylinder_polys(sides: int = _CYL_SIDES) -> tuple[list[Array], list[Array]]:
    ang = np.arange(sides + 1) * (2 * np.pi / sides)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    polys, normals = [], []
    for i in range(sides):
        (x0, y0), (x1, y1) = ring[i], ring[i + 1]
        polys.append(np.array([[x0, y0, -1.0], [x1, y1, -1.0], [x1, y1, 1.0], [x0, y0, 1.0]]))
        am = (ang[i] + ang[i + 1]) / 2
        normals.append(np.array([np.cos(am), np.sin(am), 0.0]))
    for s in (1.0, -1.0):
        polys.append(np.column_stack([ring[:-1], np.full(sides, s)]))
        normals.append(np.array([0.0, 0.0, s]))
    return polys, normals


def _sphere_polys(n_lon: int = 10, n_lat: int = 6) -> tuple[list[Array], list[Array]]:
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    lon = np.arange(n_lon + 1) * (2 * np.pi / n_lon)

    def pt(la: float, lo: float) -> Array:
        return np.array([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)])

    polys, normals = [], []
    for i in range(n_lat):
        for j in range(n_lon):
            quad = [pt(lat[i], lon[j]), pt(lat[i], lon[j + 1]), pt(lat[i + 1], lon[j + 1]), pt(lat[i + 1], lon[j])]
            if i == 0:
                quad = quad[1:]
            elif i == n_lat - 1:
                quad = quad[:3]
            poly = np.array(quad)
            c = poly.mean(axis=0)
            polys.append(poly)
            normals.append(c / np.linalg.norm(c))
    return polys, normals


@functools.lru_cache(maxsize=64)
def _unit_mesh(kind: str, subdiv: int) -> _Mesh:
    """Unit primitive ("box": [-1,1]^3; "cylinder": radius 1, z in [-1,1]; "sphere": radius 1)
    with each polygon edge split into `subdiv` segments."""
    if kind == "box":
        polys, normals = _box_polys()
    elif kind == "cylinder":
        polys, normals = _cylinder_polys()
    elif kind == "sphere":
        polys, normals = _sphere_polys()
    else:
        raise ConfigError(f"camera renderer: unknown body part kind {kind!r} (box, cylinder, sphere)")
    t = np.arange(subdiv) / subdiv
    pts, starts, cents = [], [0], []
    for poly in polys:
        nxt = np.roll(poly, -1, axis=0)
        edge_pts = poly[:, None, :] + t[None, :, None] * (nxt - poly)[:, None, :]
        boundary = edge_pts.reshape(-1, 3)
        pts.append(boundary)
        starts.append(starts[-1] + len(boundary))
        cents.append(poly.mean(axis=0))
    return _Mesh(np.concatenate(pts), np.array(starts), np.array(normals), np.array(cents))


# --------------------------------------------------------------------------------------------------
# geometry helpers
# --------------------------------------------------------------------------------------------------
def _clip_polygon(poly: Array, planes: Array) -> Array:
    """Sutherland-Hodgman clip of a planar polygon [M,3] to {p : n·p + d >= 0} for each plane (n, d) [K,4]."""
    out = poly
    for n0, n1, n2, d in planes:
        if len(out) == 0:
            break
        s = out @ np.array([n0, n1, n2]) + d
        inside = s >= 0
        if inside.all():
            continue
        nxt_s = np.roll(s, -1)
        nxt = np.roll(out, -1, axis=0)
        new = []
        for i in range(len(out)):
            if inside[i]:
                new.append(out[i])
            if inside[i] != (nxt_s[i] >= 0):
                t = s[i] / (s[i] - nxt_s[i])
                new.append(out[i] + t * (nxt[i] - out[i]))
        out = np.array(new) if new else np.zeros((0, 3))
    return out


def _painter_order(centers: Array, axes: Array, halves: Array, cam_w: Array, bboxes: Array | None = None) -> list[int]:
    """Back-to-front drawing order of convex parts (oriented boxes).

    `centers` [P,3], `axes` [P,3,3] (columns = local axes), `halves` [P,3] half extents, `cam_w` [3]
    the camera centre (world, m); `bboxes` [P,4] optional image boxes (u0, v0, u1, v1): only parts
    whose boxes overlap need an order between them.  Where a face plane of one box separates it
    from another, the box on the camera's side is drawn later; other pairs are ordered by centre
    distance (far first).
    """
    n_parts = len(centers)
    dist = np.linalg.norm(centers - cam_w, axis=1)
    if n_parts <= 1:
        return list(range(n_parts))
    if bboxes is None:
        overlap = np.ones((n_parts, n_parts), dtype=bool)
    else:
        b = np.asarray(bboxes)
        overlap = (b[:, None, 0] <= b[None, :, 2]) & (b[None, :, 0] <= b[:, None, 2])
        overlap &= (b[:, None, 1] <= b[None, :, 3]) & (b[None, :, 1] <= b[:, None, 3])
    pi, qi = np.nonzero(np.triu(overlap, 1))
    after = np.zeros((n_parts, n_parts), dtype=bool)  # after[p, q]: draw q after p
    if pi.size:
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        corners = centers[:, None, :] + np.matmul(signs[None, :, :] * halves[:, None, :], axes.transpose(0, 2, 1))
        # planes [P, 6]: normal ±axis j, offset n·c + h_j
        normals = np.concatenate([axes.transpose(0, 2, 1), -axes.transpose(0, 2, 1)], axis=1)  # [P,6,3]
        offs = np.sum(normals * centers[:, None, :], axis=2) + np.concatenate([halves, halves], axis=1)
        cam = (normals @ cam_w - offs) > 0  # [P,6]: the camera is outside face f of p
        tol = 1e-6 + 1e-3 * float(np.max(halves))
        for a, b_ in ((pi, qi), (qi, pi)):
            side = np.matmul(corners[b_], normals[a].transpose(0, 2, 1)) - offs[a][:, None, :]  # [K,8,6]
            sep = np.all(side >= -tol, axis=1)  # [K,6]: b entirely outside face f of a
            b_front = (sep & cam[a]).any(axis=1)  # b is on the camera's side: draw it after a
            a_front = (sep & ~cam[a]).any(axis=1)
            after[a[b_front], b_[b_front]] = True
            after[b_[a_front], a[a_front]] = True
        conflict = after & after.T
        after &= ~conflict
    indeg = after.sum(axis=0).astype(np.int64)
    remaining = np.ones(n_parts, dtype=bool)
    order: list[int] = []
    for _ in range(n_parts):
        ready = remaining & (indeg == 0)
        cand = np.flatnonzero(ready if ready.any() else remaining)
        i = int(cand[np.argmax(dist[cand])])
        order.append(i)
        remaining[i] = False
        indeg -= after[i]
    return order


def _lum(normals_w: Array, lighting: Lighting) -> Array:
    """Lambert + sky fill luminance factor per face for world normals [F,3]."""
    sun = np.asarray(lighting.sun_dir_world, dtype=np.float64)
    direct = lighting.sun_intensity * np.clip(normals_w @ sun, 0.0, None) * (sun[2] > 0)
    sky = lighting.ambient * (0.8 + 0.2 * normals_w[:, 2])
    out: Array = direct + sky
    return out


class _Poly(NamedTuple):
    pts: Array  # [M,2] int32 fixed-point (shift _SHIFT) pixel coordinates
    color_bgr: tuple[float, float, float]
    hole: Array | None = None  # [K,2] an inner contour cut out of the polygon (a bicycle tyre ring)

    def contours(self, off: Array | None = None) -> list[Array]:
        """The contour list for cv2.fillPoly (even-odd: the hole stays empty), shifted by -`off`."""
        cs = [self.pts] if self.hole is None else [self.pts, self.hole]
        return cs if off is None else [q - off for q in cs]


class _DrawPart(NamedTuple):
    object_id: int
    depth_m: float
    polys: list[_Poly]  # the faces, then decals lying on them (windows, lights, rims)
    n_faces: int  # polys[:n_faces] are the faces: they alone make the silhouette, ids and depth
    bbox: tuple[int, int, int, int]  # u0, v0, u1, v1 inclusive, unclipped (may lie outside the image)


# --------------------------------------------------------------------------------------------------
# the renderer
# --------------------------------------------------------------------------------------------------
class CameraRenderer:
    """Renders :class:`~radlog.sim.world.SceneSnapshot` images for one camera.

    `intr`: the camera's :class:`~radlog.vision.intrinsics.CameraIntrinsics` (image size, K,
    distortion model and coefficients); `T_camera_world` [4,4]: p_camera = T p_world; `lighting`:
    the scene's lighting; `seed`: seed of the renderer's own randomness (texture details, noise);
    `style`: appearance options; `parts_fn`: object → body parts (defaults to
    :func:`radlog.sim.bodies.body_parts` without part velocities, the geometry the radar also uses).

    The static background is computed once per camera pose (:meth:`set_pose` re-renders it when
    the pose changes) and again only when the static clutter changes.  :meth:`render` depends only
    on the snapshot (its time seeds the frame's noise), so the same seed and snapshot always give
    the same pixels.
    """

    def __init__(
        self,
        intr: CameraIntrinsics,
        T_camera_world: Array,  # noqa: N803 - frame-naming convention
        lighting: Lighting,
        seed: int,
        *,
        style: RenderStyle | None = None,
        parts_fn: Callable[[ObjectState], Sequence[BodyPart]] | None = None,
    ) -> None:
        self.intr = intr
        self.lighting = lighting
        self.seed = int(seed)
        self.style = style if style is not None else RenderStyle()
        if self.style.markings not in ("parking", "street", "none"):
            raise ConfigError(f"camera renderer: unknown markings {self.style.markings!r} (parking, street, none)")
        if parts_fn is None:
            from radlog.sim.bodies import body_parts

            parts_fn = functools.partial(body_parts, with_velocity=False)  # the camera needs no velocities
        self._parts_fn = parts_fn
        self.width, self.height = int(intr.width), int(intr.height)
        self._K = np.asarray(intr.K, dtype=np.float64)
        self._model = intr.distortion_model
        self._D = np.asarray(intr.D, dtype=np.float64)
        self._distorted = self._model != "none" and bool(np.any(self._D != 0))
        self._pixel_rays()
        self._guard_planes()
        rng = np.random.default_rng([self.seed, 0x6E015E])
        pad = 32
        noise = rng.normal(0.0, self.style.noise_sigma_dn, (self.height + pad, self.width + pad, 3))
        self._noise_pos = np.clip(np.rint(noise), 0, 255).astype(np.uint8)
        self._noise_neg = np.clip(np.rint(-noise), 0, 255).astype(np.uint8)
        self._noise_pad = pad
        self._pose: Array | None = None
        self._static_key: tuple[Any, ...] | None = None
        self.set_pose(T_camera_world)

    # ---- lens ------------------------------------------------------------------------------------
    def _pixel_rays(self) -> None:
        """Exact undistorted normalised coordinates (x/z, y/z) of every pixel centre, float64 [H,W]."""
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        uv = np.stack([u.ravel(), v.ravel()], axis=1)
        if self._model in ("plumb_bob", "rational_polynomial"):
            # OpenCV's iterative undistortion (same model as distort_normalized), run to convergence
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-9)
            xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), self._K, self._D, criteria=crit).reshape(-1, 2)
            xy = xy.astype(np.float64)
        else:
            xy = normalize_pixels(uv, self.intr)
        # pixels outside the lens model's invertible field: flag (re-distortion does not return them)
        back = self._normalized_to_px(xy)
        err = np.hypot(back[:, 0] - uv[:, 0], back[:, 1] - uv[:, 1])
        self._ray_valid = (err < 0.05).reshape(self.height, self.width)
        self._ray_x = xy[:, 0].reshape(self.height, self.width)
        self._ray_y = xy[:, 1].reshape(self.height, self.width)

    def _normalized_to_px(self, xy: Array) -> Array:
        """Ideal normalised coordinates [N,2] → distorted pixels [N,2]."""
        d = distort_normalized(xy, self._model, self._D)
        k = self._K
        return np.stack([k[0, 0] * d[:, 0] + k[0, 1] * d[:, 1] + k[0, 2], k[1, 1] * d[:, 1] + k[1, 2]], axis=1)

    def _guard_planes(self) -> None:
        """Clipping planes in the camera frame: near plane and a frustum a little wider than the image,
        kept inside the field where the distortion map is monotonic (so nothing folds back in)."""
        valid = self._ray_valid
        xs, ys = np.abs(self._ray_x[valid]), np.abs(self._ray_y[valid])
        gx, gy = 1.3 * float(xs.max()), 1.3 * float(ys.max())
        if self._distorted:
            r = np.linspace(1e-4, 4.0, 4000)
            rd = distort_normalized(np.stack([r, np.zeros_like(r)], axis=1), self._model, self._D)[:, 0]
            bad = np.flatnonzero(np.diff(rd) <= 0)
            r_max = float(r[bad[0]]) if bad.size else 4.0
            lim = 0.97 * r_max
            g = math.hypot(gx, gy)
            if g > lim:
                scale = max(lim / g, max(float(xs.max()) / gx, float(ys.max()) / gy))
                gx, gy = gx * scale, gy * scale
        near = self.style.near_m
        self._clip = np.array(
            [[0, 0, 1, -near], [-1, 0, gx, 0], [1, 0, gx, 0], [0, -1, gy, 0], [0, 1, gy, 0]], dtype=np.float64
        )
        self._gx, self._gy = gx, gy

    # ---- pose and background ---------------------------------------------------------------------
    def set_pose(self, T_camera_world: Array) -> None:  # noqa: N803
        """Set the camera pose [4,4] (p_camera = T p_world); re-renders the background if it changed."""
        tf = np.asarray(T_camera_world, dtype=np.float64)
        if tf.shape != (4, 4) or not np.all(np.isfinite(tf)):
            raise ConfigError(f"camera renderer: T_camera_world must be a finite 4x4 matrix, got shape {tf.shape}")
        if self._pose is not None and np.array_equal(tf, self._pose):
            return
        rot = tf[:3, :3]
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise ConfigError("camera renderer: T_camera_world's rotation is not a proper rotation matrix")
        self._pose = tf.copy()
        self._R_cw = rot.copy()
        self._t_cw = tf[:3, 3].copy()
        self._cam_w = -rot.T @ tf[:3, 3]
        if self._cam_w[2] <= 0:
            raise ConfigError(
                f"camera renderer: the camera is at height {self._cam_w[2]:.3f} m; it must be above the ground"
            )
        self._base_bgr, self._ground_mask = _render_background(self)
        self._static_key = None
        self._bake_static(())

    def _bake_static(self, statics: Sequence[ObjectState]) -> None:
        """Draw the static clutter into the background, with per-pixel depth and ids."""
        img = self._base_bgr.copy()
        ids = np.full((self.height, self.width), -1, dtype=np.int32)
        depth = np.full((self.height, self.width), np.inf, dtype=np.float32)
        static_parts = self._object_parts(statics)
        draw = self._geometry(static_parts)
        self._static_unocc, self._static_bbox = self._silhouettes(draw)
        if self.style.shadows:  # the clutter's own shadows, on the ground under it
            self._draw_shadows(img, static_parts, (self._ground_mask * 255).astype(np.uint8))
        _draw_parts(img, ids, depth, draw, (0, 0), self.style.antialias)
        self._bg_bgr, self._bg_ids, self._bg_depth = img, ids, depth
        free = np.isinf(depth)
        self._ground_free = ((free & self._ground_mask) * 255).astype(np.uint8)  # ground without clutter
        self._static_integral = cv2.integral((~free).astype(np.uint8))
        self._static_visible = {
            oid: int(np.count_nonzero(ids[b[1] : b[3] + 1, b[0] : b[2] + 1] == oid))
            for oid, b in self._static_bbox.items()
        }

    # ---- per-frame -------------------------------------------------------------------------------
    def render(self, snapshot: SceneSnapshot) -> RenderResult:
        """Render one image of `snapshot` (see the class docstring)."""
        statics = [o for o in snapshot.objects if o.cls in STATIC_CLASSES and not np.any(o.velocity_world_mps)]
        moving = [o for o in snapshot.objects if not (o.cls in STATIC_CLASSES and not np.any(o.velocity_world_mps))]
        key = tuple(
            (o.object_id, o.cls, tuple(np.round(o.position_world_m, 6)), round(o.yaw_rad, 9), tuple(o.size_m),
             o.color_rgb, o.appearance_seed)
            for o in statics
        )  # fmt: skip
        if key != self._static_key:
            self._bake_static(statics)
            self._static_key = key
        img = self._bg_bgr.copy()
        ids = self._bg_ids.copy()
        moving_parts = self._object_parts(moving)
        draw = self._geometry(moving_parts)
        visible: dict[int, int] = {}
        roi = _union_bbox([d.bbox for d in draw], self.width, self.height)
        if roi is not None:
            if self.style.shadows:
                self._draw_shadows(img, moving_parts, self._ground_free)
            u0, v0, u1, v1 = roi
            ii = self._static_integral
            n_static = int(ii[v1 + 1, u1 + 1] - ii[v0, u1 + 1] - ii[v1 + 1, u0] + ii[v0, u0])
            if n_static == 0:
                # no static clutter under the moving objects: ids there hold the moving objects alone
                _draw_parts(img, ids, None, draw, (0, 0), self.style.antialias)
                unocc, bbox = self._silhouettes(draw, ids)
            else:
                moving_ids = self._draw_over_static(img, ids, draw, roi)
                unocc, bbox = self._silhouettes(draw, moving_ids, (u0, v0))
        else:
            unocc, bbox = {}, {}
        if roi is not None:
            for oid, b in bbox.items():
                visible[oid] = int(np.count_nonzero(ids[b[1] : b[3] + 1, b[0] : b[2] + 1] == oid))
        for oid, b in self._static_bbox.items():
            if roi is not None and _overlap(b, roi):
                visible[oid] = int(np.count_nonzero(ids[b[1] : b[3] + 1, b[0] : b[2] + 1] == oid))
            else:
                visible[oid] = self._static_visible[oid]
        unocc.update(self._static_unocc)
        bbox.update(self._static_bbox)
        self._add_noise(img, snapshot.t_s)
        return RenderResult(img, ids, visible, unocc, bbox)

    def _add_noise(self, img: NDArray[np.uint8], t_s: float) -> None:
        if self.style.noise_sigma_dn <= 0:
            return
        t_us = round(t_s * 1e6) % (1 << 62)
        rng = np.random.default_rng([self.seed, 0x401E, t_us])
        dy, dx = (int(a) for a in rng.integers(0, self._noise_pad + 1, size=2))
        dy2, dx2 = (int(a) for a in rng.integers(0, self._noise_pad + 1, size=2))
        h, w = self.height, self.width
        cv2.add(img, self._noise_pos[dy : dy + h, dx : dx + w], dst=img)
        cv2.subtract(img, self._noise_neg[dy2 : dy2 + h, dx2 : dx2 + w], dst=img)

    @staticmethod
    def encode_jpeg(image: NDArray[np.uint8], quality: int = 90) -> bytes:
        """JPEG bytes of a BGR uint8 image (libjpeg via cv2.imencode, baseline, 4:2:0)."""
        if not 1 <= int(quality) <= 100:
            raise ConfigError(f"camera renderer: JPEG quality must be 1..100, got {quality}")
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise OutputError(f"camera renderer: JPEG encoding of a {image.shape} image failed")
        return buf.tobytes()

    # ---- geometry --------------------------------------------------------------------------------
    def _object_parts(self, objects: Sequence[ObjectState]) -> list[tuple[int, BodyPart]]:
        """(object_id, part) for every part of every object."""
        parts: list[tuple[int, BodyPart]] = []
        for obj in objects:
            parts.extend((obj.object_id, p) for p in self._parts_fn(obj))
        return parts

    def _geometry(self, parts: Sequence[tuple[int, BodyPart]]) -> list[_DrawPart]:
        """Project parts to shaded, clipped, fixed-point polygons in drawing order.

        Vectorised over all parts that share a unit mesh (kind and subdivision); only parts that
        cross the near plane or the guard frustum are clipped face by face.
        """
        if not parts:
            return []
        rot, t, cam = self._R_cw, self._t_cw, self._cam_w
        centers = np.array([p.center_world_m for _, p in parts], dtype=np.float64)
        axes = np.array([p.axes_world for _, p in parts], dtype=np.float64)
        halves = np.maximum(np.array([p.half_size_m for _, p in parts], dtype=np.float64), 1e-6)
        c_cam = centers @ rot.T + t
        radius = np.linalg.norm(halves, axis=1)
        if self._distorted:
            size_px = 2.0 * radius * self._K[0, 0] / np.maximum(c_cam[:, 2] - radius, self.style.near_m)
            need = np.clip(size_px / self.style.max_edge_px, 1.0, 32.0)
            subdiv = (2 ** np.ceil(np.log2(need) - 1e-9)).astype(int)  # 1, 2, 4, .. 32: few distinct meshes
        else:
            subdiv = np.ones(len(parts), dtype=int)
        # one subdivision per object and kind (the finest its parts need): fewer, larger batches
        finest: dict[tuple[int, str], int] = {}
        for i, (oid, part) in enumerate(parts):
            key = (oid, part.kind)
            finest[key] = max(finest.get(key, 1), int(subdiv[i]))
        subdiv = np.array([finest[(oid, part.kind)] for oid, part in parts])
        groups: dict[tuple[str, int], list[int]] = {}
        for i, (_, part) in enumerate(parts):
            if c_cam[i, 2] < -radius[i]:
                continue  # entirely behind the camera
            groups.setdefault((part.kind, 1 if part.kind == "sphere" else int(subdiv[i])), []).append(i)
        built: dict[int, _DrawPart] = {}
        for (kind, k), idx in groups.items():
            self._build_group(kind, k, idx, parts, centers, axes, halves, built)
        keys = sorted(built)
        if not keys:
            return []
        sel = np.array(keys)
        boxes = np.array([built[i].bbox for i in keys])
        order = _painter_order(centers[sel], axes[sel], halves[sel], cam, boxes)
        return [built[keys[j]] for j in order]

    def _build_group(
        self,
        kind: str,
        k: int,
        idx: list[int],
        parts: Sequence[tuple[int, BodyPart]],
        centers: Array,
        axes: Array,
        halves: Array,
        built: dict[int, _DrawPart],
    ) -> None:
        rot, t, cam = self._R_cw, self._t_cw, self._cam_w
        mesh = _unit_mesh(kind, k)
        ii = np.asarray(idx)
        c = centers[ii]  # [G,3]
        ax = axes[ii]  # [G,3,3]
        h = halves[ii]  # [G,3]
        m_uw = ax * h[:, None, :]  # unit → world, [G,3,3]
        n_w = np.matmul(mesh.normals[None, :, :] / h[:, None, :], ax.transpose(0, 2, 1))
        n_w /= np.sqrt(np.sum(n_w * n_w, axis=2, keepdims=True))
        m_t = m_uw.transpose(0, 2, 1)
        cent_w = np.matmul(mesh.centroids, m_t) + c[:, None, :]
        facing = np.sum(n_w * (cent_w - cam), axis=2) < 0  # [G,F]
        pts_w = np.matmul(mesh.points, m_t) + c[:, None, :]  # [G,P,3]
        pts_cam = pts_w @ rot.T + t
        # signed distances to the clipping planes (near plane, guard frustum): [G,P,5]
        side = pts_cam @ self._clip[:, :3].T + self._clip[:, 3]
        pin = np.all(side >= 0, axis=2)  # [G,P] point inside every plane
        beyond = np.all(side < 0, axis=1).any(axis=1)  # [G] all points outside one plane: invisible
        fixed_all = np.zeros((*pts_cam.shape[:2], 2), dtype=np.int32)
        if pin.any():
            fixed_all[pin] = _fixed(self._project_cam(pts_cam[pin]))
        starts = mesh.starts
        face_in = np.logical_and.reduceat(pin, starts[:-1], axis=1)  # [G,F] face needs no clipping
        lum = _lum(n_w.reshape(-1, 3), self.lighting).reshape(n_w.shape[:2])  # [G,F]
        pending: list[tuple[int, Array, tuple[float, float, float]]] = []
        rgbs = np.array([parts[i][1].color_rgb for i in idx], dtype=np.float64)[:, ::-1]  # BGR
        cols_all = np.clip(lum[:, :, None] * rgbs[:, None, :], 0, 255).tolist()  # [G][F] -> BGR
        lum_l = lum.tolist()
        starts_l = starts.tolist()
        face_in_l = face_in.tolist()
        # image boxes of whole parts (all their points), for parts that need no clipping
        px_lo = (fixed_all.min(axis=1) >> _SHIFT).tolist()
        px_hi = ((fixed_all.max(axis=1) >> _SHIFT) + 1).tolist()
        all_in = pin.all(axis=1).tolist()
        dist_l = np.linalg.norm(c - cam, axis=1).tolist()
        for g, i in enumerate(idx):
            if beyond[g] or not facing[g].any():
                continue
            oid, part = parts[i]
            cols = cols_all[g]
            is_cabin = "cabin" in part.name or "window" in part.name
            is_body = kind == "box" and part.name == "body"
            is_wheel = kind == "cylinder" and part.name.startswith("wheel")
            thin_wheel = is_wheel and h[g, 2] < 0.25 * h[g, 0]
            polys: list[_Poly] = []
            for f in np.flatnonzero(facing[g]).tolist():
                a, b = starts_l[f], starts_l[f + 1]
                hole = None
                if thin_wheel and f >= _CYL_SIDES:
                    # a bicycle wheel: only the tyre ring is solid, the background shows through the spokes
                    hole = self._world_poly_px(_inset(pts_w[g, a:b], cent_w[g, f], 0.86, 0.86))
                if face_in_l[g][f]:
                    polys.append(_Poly(fixed_all[g, a:b], tuple(cols[f]), hole))
                else:
                    if np.all(side[g, a:b] < 0, axis=0).any():
                        continue  # entirely outside one plane
                    poly = _clip_polygon(pts_cam[g, a:b], self._clip)
                    if len(poly) < 3:
                        continue
                    polys.append(_Poly(_fixed(self._project_cam(poly)), tuple(cols[f]), hole))
                if thin_wheel:
                    continue
                # decals, drawn after all faces (a convex part's visible faces never overlap)
                lf = lum_l[g][f]
                if is_cabin and abs(n_w[g, f, 2]) < 0.5:
                    pending.append((i, _inset(pts_w[g, a:b], cent_w[g, f], 0.82, 0.72), self._glass_color(lf)))
                elif is_body and f < 2:
                    # lights and number plate on the front (+x, f = 0) and back (-x, f = 1) faces
                    k_dec = 0.35 + 0.65 * lf
                    for quad, (dr, dg, db) in _CAR_DECALS[f]:
                        col = (min(db * k_dec, 255.0), min(dg * k_dec, 255.0), min(dr * k_dec, 255.0))
                        pending.append((i, quad @ m_uw[g].T + c[g], col))
                elif is_wheel and f >= _CYL_SIDES:
                    rim = (min(155.0 * lf, 255.0), min(152.0 * lf, 255.0), min(150.0 * lf, 255.0))
                    pending.append((i, _inset(pts_w[g, a:b], cent_w[g, f], 0.62, 0.62), rim))
            if not polys:
                continue
            if all_in[g]:
                bbox = (px_lo[g][0], px_lo[g][1], px_hi[g][0], px_hi[g][1])
            else:
                allpts = np.concatenate([p.pts for p in polys])
                lo = allpts.min(axis=0) >> _SHIFT
                hi = (allpts.max(axis=0) >> _SHIFT) + 1
                bbox = (int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))
            built[i] = _DrawPart(oid, dist_l[g], polys, len(polys), bbox)
        # the decals of the whole group in one projection; appended after their part's faces
        for (i, _, col), px in zip(pending, self._world_polys_px([pw for _, pw, _ in pending]), strict=True):
            if px is not None:
                built[i].polys.append(_Poly(px, col))

    def _world_polys_px(self, polys_w: list[Array]) -> list[Array | None]:
        """Fixed-point pixels of planar world polygons [M,3] (one projection for all that need no clipping)."""
        if not polys_w:
            return []
        allw = np.concatenate(polys_w)
        cam_pts = allw @ self._R_cw.T + self._t_cw
        z = cam_pts[:, 2]
        ok = (z > self.style.near_m) & (np.abs(cam_pts[:, 0]) < self._gx * z) & (np.abs(cam_pts[:, 1]) < self._gy * z)
        if ok.all():
            fixed = _fixed(self._project_cam(cam_pts))
            splits = np.cumsum([len(p) for p in polys_w])[:-1]
            return list(np.split(fixed, splits))
        return [self._world_poly_px(p) for p in polys_w]

    def _world_poly_px(self, poly_w: Array) -> Array | None:
        """Fixed-point pixels of a planar world polygon [M,3] (clipped where needed); None if invisible."""
        pane_cam = poly_w @ self._R_cw.T + self._t_cw
        z = pane_cam[:, 2]
        if not np.all(
            (z > self.style.near_m) & (np.abs(pane_cam[:, 0]) < self._gx * z) & (np.abs(pane_cam[:, 1]) < self._gy * z)
        ):
            pane_cam = _clip_polygon(pane_cam, self._clip)
            if len(pane_cam) < 3:
                return None
        return _fixed(self._project_cam(pane_cam))

    def _glass_color(self, lum: float) -> tuple[float, float, float]:
        """BGR of a window pane: dark glass lit by `lum`, plus a sky reflection."""
        amb = self.lighting.ambient
        sr, sg, sb = self.lighting.sky_horizon_rgb
        k = 0.7 * (0.5 + lum)
        return (min(42.0 * k + 0.25 * sb * amb, 255.0), min(33.0 * k + 0.25 * sg * amb, 255.0),
                min(28.0 * k + 0.25 * sr * amb, 255.0))  # fmt: skip

    def _project_cam(self, pts_cam: Array) -> Array:
        """Camera-frame points [N,3] with z > 0 → distorted pixels [N,2]."""
        xy = pts_cam[:, :2] / pts_cam[:, 2:3]
        return self._normalized_to_px(xy)

    def _silhouettes(
        self, draw: Sequence[_DrawPart], ids: Array | None = None, origin: tuple[int, int] = (0, 0)
    ) -> tuple[dict[int, int], dict[int, tuple[int, int, int, int]]]:
        """Per object: pixels covered alone (in the image) and the inclusive bbox of that silhouette.

        `ids`: an instance buffer holding `draw` drawn over nothing else (its pixel (0, 0) is image
        pixel `origin`); an object whose image box overlaps no other object's box there is read
        from it (nothing in `draw` can hide it); the others are drawn alone into a mask.
        """
        by_obj: dict[int, list[_DrawPart]] = {}
        for d in draw:
            by_obj.setdefault(d.object_id, []).append(d)
        rois = {oid: _union_bbox([d.bbox for d in dps], self.width, self.height) for oid, dps in by_obj.items()}
        counts: dict[int, int] = {}
        boxes: dict[int, tuple[int, int, int, int]] = {}
        ou, ov = origin
        for oid, dps in by_obj.items():
            roi = rois[oid]
            if roi is None:
                continue
            u0, v0, u1, v1 = roi
            isolated = ids is not None and not any(
                _overlap(roi, other) for k, other in rois.items() if k != oid and other is not None
            )
            if isolated and ids is not None:
                mask = (ids[v0 - ov : v1 + 1 - ov, u0 - ou : u1 + 1 - ou] == oid).view(np.uint8)
            else:
                mask = np.zeros((v1 - v0 + 1, u1 - u0 + 1), dtype=np.uint8)
                off = np.array([u0, v0], dtype=np.int32) << _SHIFT
                for d in dps:
                    for p in d.polys[: d.n_faces]:
                        cv2.fillPoly(mask, p.contours(off), 255, cv2.LINE_8, _SHIFT)
            n = cv2.countNonZero(mask)
            if n == 0:
                continue
            x, y, w, h = cv2.boundingRect(mask)
            counts[oid] = int(n)
            boxes[oid] = (u0 + x, v0 + y, u0 + x + w - 1, v0 + y + h - 1)
        return counts, boxes

    def _draw_over_static(
        self, img: Array, ids: Array, draw: Sequence[_DrawPart], roi: tuple[int, int, int, int]
    ) -> Array:
        """Draw moving parts into ROI layers, then keep them where they are nearer than static clutter.

        Returns the ROI's instance layer of the moving objects alone (static clutter ignored).
        """
        u0, v0, u1, v1 = roi
        sl = (slice(v0, v1 + 1), slice(u0, u1 + 1))
        col = img[sl].copy()
        lid = np.full((v1 - v0 + 1, u1 - u0 + 1), -1, dtype=np.int32)
        ldepth = np.full(lid.shape, np.inf, dtype=np.float32)
        _draw_parts(col, lid, ldepth, draw, (u0, v0), self.style.antialias)
        sdepth = self._bg_depth[sl]
        core = cv2.compare(ldepth, sdepth, cv2.CMP_LT)
        fringe = cv2.compare(cv2.erode(ldepth, np.ones((3, 3), np.uint8)), sdepth, cv2.CMP_LT)
        cv2.copyTo(col, fringe, img[sl])
        cv2.copyTo(lid, core, ids[sl])
        return lid

    def _draw_shadows(self, img: Array, parts: Sequence[tuple[int, BodyPart]], receiver: Array) -> None:
        """Darken `receiver` pixels (uint8 mask [H,W], 255 = ground that takes shadows) where the parts
        block the sun (each part as its box, projected along the sun onto the ground)."""
        sun = np.asarray(self.lighting.sun_dir_world, dtype=np.float64)
        if sun[2] < 0.05 or self.lighting.sun_intensity <= 0:
            return
        strength = (
            0.75
            * self.lighting.sun_intensity
            * sun[2]
            / (self.lighting.sun_intensity * sun[2] + self.lighting.ambient + 1e-9)
        )
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        if not parts:
            return
        centers = np.array([p.center_world_m for _, p in parts], dtype=np.float64)
        axes = np.array([p.axes_world for _, p in parts], dtype=np.float64)
        halves = np.array([p.half_size_m for _, p in parts], dtype=np.float64)
        corners = centers[:, None, :] + np.einsum("pij,pvj->pvi", axes, signs[None, :, :] * halves[:, None, :])
        g = corners - np.clip(corners[..., 2:3], 0, None) / sun[2] * sun  # [P,8,3] on the ground
        g_cam = g @ self._R_cw.T + self._t_cw
        z = g_cam[..., 2]
        ok = np.all(
            (z > self.style.near_m) & (np.abs(g_cam[..., 0]) < self._gx * z) & (np.abs(g_cam[..., 1]) < self._gy * z),
            axis=1,
        )
        if not ok.any():
            return
        uv = _fixed(self._project_cam(g_cam[ok].reshape(-1, 3))).reshape(-1, 8, 2)
        hulls = [cv2.convexHull(q) for q in uv]
        if not hulls:
            return
        allpts = np.right_shift(np.concatenate(hulls).reshape(-1, 2).astype(np.int32), _SHIFT)
        roi = _union_bbox([(int(allpts[:, 0].min()), int(allpts[:, 1].min()), int(allpts[:, 0].max()) + 1,
                            int(allpts[:, 1].max()) + 1)], self.width, self.height)  # fmt: skip
        if roi is None:
            return
        u0, v0, u1, v1 = roi
        sl = (slice(v0, v1 + 1), slice(u0, u1 + 1))
        mask = np.zeros((v1 - v0 + 1, u1 - u0 + 1), dtype=np.uint8)
        off = np.array([u0, v0], dtype=np.int32) << _SHIFT
        for hull in hulls:
            cv2.fillConvexPoly(mask, hull - off, 255, cv2.LINE_8, _SHIFT)
        cv2.bitwise_and(mask, receiver[sl], dst=mask)
        dark = cv2.convertScaleAbs(img[sl], alpha=1.0 - strength)
        cv2.copyTo(dark, mask, img[sl])


def _inset(face_w: Array, centroid_w: Array, scale_h: float, scale_v: float) -> Array:
    """A face polygon [M,3] shrunk towards its centroid: by `scale_h` horizontally, `scale_v` in z."""
    out: Array = centroid_w + scale_h * (face_w - centroid_w)
    out[:, 2] = centroid_w[2] + scale_v * (face_w[:, 2] - centroid_w[2])
    return out


def _quad(x: float, y0: float, y1: float, z0: float, z1: float) -> Array:
    """A unit-box face-plane rectangle at local x, spanning local y in [y0, y1] and z in [z0, z1]."""
    return np.array([[x, y0, z0], [x, y1, z0], [x, y1, z1], [x, y0, z1]])


#: Decals on a car body's front (face 0, +x) and back (face 1, -x), in unit-box coordinates, RGB.
_CAR_DECALS: tuple[tuple[tuple[Array, tuple[int, int, int]], ...], ...] = (
    (
        (_quad(1.001, 0.55, 0.88, 0.15, 0.65), (235, 235, 225)),
        (_quad(1.001, -0.88, -0.55, 0.15, 0.65), (235, 235, 225)),
        (_quad(1.002, -0.22, 0.22, -0.55, -0.1), (230, 230, 230)),
        (_quad(1.001, -0.45, 0.45, 0.2, 0.6), (30, 32, 36)),
    ),
    (
        (_quad(-1.001, 0.6, 0.9, 0.1, 0.7), (170, 20, 22)),
        (_quad(-1.001, -0.9, -0.6, 0.1, 0.7), (170, 20, 22)),
        (_quad(-1.002, -0.22, 0.22, -0.45, 0.0), (230, 230, 230)),
    ),
)


def _fixed(uv: Array) -> Array:
    """Pixel coordinates [N,2] → int32 fixed point for cv2.fillPoly (shift _SHIFT), clamped to a safe range."""
    out: Array = np.rint(np.clip(uv, -1e5, 1e5) * _SCALE).astype(np.int32)
    return out


def _union_bbox(
    boxes: Sequence[tuple[int, int, int, int]], width: int, height: int
) -> tuple[int, int, int, int] | None:
    """Union of inclusive boxes, clipped to the image; None when empty or outside."""
    if not boxes:
        return None
    b = np.array(boxes)
    u0, v0 = max(int(b[:, 0].min()), 0), max(int(b[:, 1].min()), 0)
    u1, v1 = min(int(b[:, 2].max()), width - 1), min(int(b[:, 3].max()), height - 1)
    if u0 > u1 or v0 > v1:
        return None
    return (u0, v0, u1, v1)


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def _draw_parts(
    img: Array,
    ids: Array,
    depth: Array | None,
    draw: Sequence[_DrawPart],
    origin: tuple[int, int],
    antialias: bool,
) -> None:
    """Fill the parts' polygons in order into colour, id and (optional) depth buffers whose pixel
    (0, 0) is image pixel `origin`."""
    off = np.array(origin, dtype=np.int32) << _SHIFT
    line = cv2.LINE_AA if antialias else cv2.LINE_8
    shift_needed = bool(origin[0] or origin[1])
    for d in draw:
        polys = [p.contours(off if shift_needed else None) for p in d.polys]
        # one call per polygon: a multi-polygon fillPoly fills overlaps even-odd (holes)
        oid, dep = int(d.object_id), float(d.depth_m)
        for cs, p in zip(polys, d.polys, strict=True):
            cv2.fillPoly(img, cs, p.color_bgr, line, _SHIFT)
        for cs in polys[: d.n_faces]:
            cv2.fillPoly(ids, cs, oid, cv2.LINE_8, _SHIFT)
            if depth is not None:
                cv2.fillPoly(depth, cs, dep, cv2.LINE_8, _SHIFT)


# --------------------------------------------------------------------------------------------------
# static background
# --------------------------------------------------------------------------------------------------
def _render_background(r: CameraRenderer) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """Ground, markings, sky and skyline for the renderer's pose: BGR uint8 [H,W,3] and the ground mask [H,W]."""
    height, width = r.height, r.width
    lighting, style = r.lighting, r.style
    r_wc = r._R_cw.T
    cam = r._cam_w
    dx = r_wc[0, 0] * r._ray_x + r_wc[0, 1] * r._ray_y + r_wc[0, 2]
    dy = r_wc[1, 0] * r._ray_x + r_wc[1, 1] * r._ray_y + r_wc[1, 2]
    dz = r_wc[2, 0] * r._ray_x + r_wc[2, 1] * r._ray_y + r_wc[2, 2]
    dn = np.sqrt(dx * dx + dy * dy + dz * dz)
    dx, dy, dz = dx / dn, dy / dn, dz / dn
    ground = (dz < -1e-4) & r._ray_valid
    s = np.where(ground, -cam[2] / np.where(ground, dz, -1.0), 0.0)
    gx = (cam[0] + s * dx).astype(np.float32)
    gy = (cam[1] + s * dy).astype(np.float32)
    dist = s.astype(np.float32)
    # ground footprint of a pixel: length of the ground-point derivatives across the pixel grid
    gxu, gxv = np.gradient(gx)
    gyu, gyv = np.gradient(gy)
    fp = np.sqrt(np.maximum(gxu * gxu + gyu * gyu, gxv * gxv + gyv * gyv)).astype(np.float32)
    fp_floor = (dist * 1.0 / float(r._K[0, 0])).astype(np.float32)
    fp = np.where(ground, np.maximum(fp, fp_floor), 1.0).astype(np.float32)
    fp = np.minimum(fp, 50.0)

    # --- asphalt texture: octaves of periodic noise, faded where the footprint exceeds the feature
    trng = np.random.default_rng([int(lighting.ground_seed), 0xA5F])
    albedo = np.ones((height, width), dtype=np.float32)
    for feature_m, amp in ((8.0, 0.07), (1.5, 0.04), (0.3, 0.03), (0.06, 0.05), (0.012, 0.09)):
        tile = periodic_noise_tile(trng, 256, 3.0 if feature_m > 0.05 else 1.2)
        texel = feature_m / (3.0 if feature_m > 0.05 else 1.2)
        rot = float(trng.uniform(0, 2 * np.pi))  # each octave turned, so the tiles' periods do not line up
        cr, sr = math.cos(rot), math.sin(rot)
        n = sample_tile(tile, (cr * gx - sr * gy) / texel, (sr * gx + cr * gy) / texel)
        fade = np.clip(feature_m / (2.0 * fp), 0.0, 1.0)
        albedo += amp * fade * n
    patches = sample_tile(periodic_noise_tile(trng, 128, 3.0), gx / 1.7 + 31.0, gy / 1.7 + 17.0)
    albedo *= 1.0 - 0.18 * smoothstep(1.3, 1.8, patches)
    wear = 0.65 + 0.35 * smoothstep(-1.0, 1.0, sample_tile(periodic_noise_tile(trng, 128, 2.0), gx / 0.15, gy / 0.15))
    base = np.asarray(lighting.ground_rgb, dtype=np.float32)[::-1]  # BGR
    ground_bgr = albedo[..., None] * base[None, None, :]

    paint_cov, paint_bgr = _markings(style, trng, gx, gy, fp)
    if paint_cov is not None:
        cov = (paint_cov * wear)[..., None]
        ground_bgr = ground_bgr * (1 - cov) + cov * paint_bgr[None, None, :]
    if style.markings == "street":
        ground_bgr = _street_pavement(style, ground_bgr, gx, gy, fp, albedo)

    sun = np.asarray(lighting.sun_dir_world, dtype=np.float64)
    g_lum = lighting.ambient + lighting.sun_intensity * max(float(sun[2]), 0.0)
    ground_bgr *= g_lum
    horizon = np.asarray(lighting.sky_horizon_rgb, dtype=np.float32)[::-1]
    haze = (1.0 - np.exp(-dist / style.haze_distance_m))[..., None]
    ground_bgr = ground_bgr * (1 - haze) + haze * horizon[None, None, :]

    # --- sky
    top = np.asarray(lighting.sky_top_rgb, dtype=np.float32)[::-1]
    elev = np.arcsin(np.clip(dz, -1, 1)).astype(np.float32)
    ts = np.clip(elev / (np.pi / 2), 0.0, 1.0) ** 0.55
    sky = horizon[None, None, :] * (1 - ts[..., None]) + top[None, None, :] * ts[..., None]
    cosang = (dx * sun[0] + dy * sun[1] + dz * sun[2]).astype(np.float32)
    glow = lighting.sun_intensity * (180.0 * np.exp((cosang - 1.0) / 0.0004) + 40.0 * np.exp((cosang - 1.0) / 0.03))
    sky = sky + glow[..., None]
    up = np.maximum(dz, 0.02).astype(np.float32)
    cx_, cy_ = (dx / up * 800.0).astype(np.float32), (dy / up * 800.0).astype(np.float32)
    crng = np.random.default_rng([r.seed, 0xC10D])
    cloud = np.zeros((height, width), dtype=np.float32)
    for feature_m, amp in ((900.0, 0.6), (300.0, 0.3), (90.0, 0.15)):
        cloud += amp * sample_tile(periodic_noise_tile(crng, 256, 3.0), cx_ / (feature_m / 3), cy_ / (feature_m / 3))
    cover = float(crng.uniform(-0.3, 0.9))
    cloud_a = smoothstep(cover, cover + 0.6, cloud) * np.clip(elev / 0.08, 0, 1) * 0.85
    cloud_col = np.full(3, 235.0, dtype=np.float32) * (
        0.55 + 0.45 * min(1.0, lighting.ambient + lighting.sun_intensity)
    )
    sky = sky * (1 - cloud_a[..., None]) + cloud_a[..., None] * cloud_col[None, None, :]

    img = np.where(ground[..., None], ground_bgr, sky)

    # --- distant tree/building line on the horizon (azimuth-dependent height)
    if style.skyline:
        srng = np.random.default_rng([r.seed, 0x5C1])
        az = np.arctan2(dy, dx).astype(np.float32)
        n_az = 4096
        trees = periodic_noise_1d(srng, n_az, 6.0) * 0.3 + periodic_noise_1d(srng, n_az, 1.5) * 0.12
        # buildings: piecewise-constant blocks of random width and height, gaps between them
        blocks = np.zeros(n_az)
        i = 0
        while i < n_az:
            w = int(srng.integers(20, 160))
            if srng.uniform() < 0.45:
                blocks[i : i + w] = srng.uniform(0.6, 2.2)
            i += w + int(srng.integers(0, 60))
        line = np.deg2rad(0.9 + np.maximum(trees + 0.3, blocks)).astype(np.float32)[None, :]
        h_az = sample_tile(line, (az / (2 * np.pi) * 4096.0).astype(np.float32), np.zeros_like(az))
        d_sky = 600.0
        base_el = -math.atan2(cam[2], d_sky)
        band = (elev < h_az) & (elev > base_el) & ~(ground & (dist < d_sky)) & r._ray_valid
        tree = np.array(srng.choice([[52, 78, 60], [60, 70, 58], [85, 88, 92]]), dtype=np.float32)
        tex = sample_tile(periodic_noise_tile(srng, 256, 1.5), az * 2000.0, elev * 2000.0)
        tcol = tree[None, None, :] * (1.0 + 0.12 * tex[..., None]) * (lighting.ambient + 0.6 * lighting.sun_intensity)
        hz = 0.55
        tcol = tcol * (1 - hz) + hz * horizon[None, None, :]
        img = np.where(band[..., None], tcol, img)

    # --- vignetting; invalid (beyond the lens field) pixels black
    rr = (r._ray_x**2 + r._ray_y**2) / max(float(np.max((r._ray_x**2 + r._ray_y**2)[r._ray_valid])), 1e-9)
    img = img * (1.0 - style.vignetting * rr)[..., None]
    img = np.where(r._ray_valid[..., None], img, 0.0)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), ground


def _markings(
    style: RenderStyle, rng: np.random.Generator, gx: Array, gy: Array, fp: Array
) -> tuple[Array | None, Array]:
    """Coverage [H,W] of painted lines on the ground and their BGR colour."""
    if style.markings == "none":
        return None, np.zeros(3, dtype=np.float32)
    if style.markings == "parking":
        theta = float(rng.uniform(0, np.pi))
        ea = np.array([math.cos(theta), math.sin(theta)])
        a0, b0 = rng.uniform(0, 2.5), rng.uniform(0, 16.5)
        a = (gx * ea[0] + gy * ea[1] - a0).astype(np.float32)
        b = (-gx * ea[1] + gy * ea[0] - b0).astype(np.float32)
        bay_w, bay_d, aisle = 2.5, 5.0, 6.5
        period_b = 2 * bay_d + aisle
        bm = np.mod(b, period_b)
        a_rel = np.mod(a + bay_w / 2, bay_w) - bay_w / 2
        hw = 0.06
        stalls = box_coverage(np.abs(a_rel), hw, fp) * interval_coverage(bm, 0.0, 2 * bay_d, fp)
        centre = box_coverage(np.abs(bm - bay_d), hw, fp)
        cov = np.clip(stalls + centre, 0, 1)
        ext = style.lot_half_extent_m
        inside = interval_coverage(gx, -ext, ext, fp) * interval_coverage(gy, -ext, ext, fp)
        color = np.array([225.0, 228.0, 230.0] if rng.uniform() < 0.7 else [40.0, 200.0, 235.0], dtype=np.float32)
        return (cov * inside).astype(np.float32), color
    # street
    th = math.radians(style.road_heading_deg)
    ea = np.array([math.cos(th), math.sin(th)])
    cx, cy = style.road_center_m
    a = ((gx - cx) * ea[0] + (gy - cy) * ea[1]).astype(np.float32)
    b = (-(gx - cx) * ea[1] + (gy - cy) * ea[0]).astype(np.float32)
    lw = style.lane_width_m
    dash = interval_coverage(np.mod(a, 9.0), 0.0, 3.0, fp)
    centre = box_coverage(np.abs(b), 0.06, fp) * dash
    edges = box_coverage(np.abs(np.abs(b) - (lw - 0.35)), 0.075, fp)
    color = np.array([225.0, 228.0, 230.0], dtype=np.float32)
    return np.clip(centre + edges, 0, 1).astype(np.float32), color


def _street_pavement(style: RenderStyle, ground_bgr: Array, gx: Array, gy: Array, fp: Array, albedo: Array) -> Array:
    """Lighter concrete pavements with slab joints beyond the road edges."""
    th = math.radians(style.road_heading_deg)
    cx, cy = style.road_center_m
    a = ((gx - cx) * math.cos(th) + (gy - cy) * math.sin(th)).astype(np.float32)
    b = (-(gx - cx) * math.sin(th) + (gy - cy) * math.cos(th)).astype(np.float32)
    road_half = style.lane_width_m
    outer = road_half + style.pavement_width_m
    pave = interval_coverage(np.abs(b), road_half, outer, fp)
    joints = box_coverage(np.abs(np.mod(a + 0.75, 1.5) - 0.75), 0.01, fp)
    concrete = np.array([150.0, 155.0, 158.0], dtype=np.float32) * (albedo[..., None] * 0.6 + 0.4)
    concrete = concrete * (1 - 0.35 * joints[..., None])
    p = pave[..., None]
    return ground_bgr * (1 - p) + p * concrete
