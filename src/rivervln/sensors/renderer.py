"""The headless renderer: moderngl on EGL (Mesa llvmpipe on a CPU, the GPU where there is one).

One ``Renderer`` per process, no global state: ``load_world`` uploads a world's static geometry
once (one vertex buffer for ground, water and every object; one for the bridge-opening apertures),
``render(pose)`` costs the world's draw calls (objects, ground, hills, then the water with its own
program), a sky pass, an aperture draw call where an opening is in view, and the readbacks.
Outputs per frame: RGB (H, W, 3) uint8, pixel ids (H, W) int32 (object index + 1, 0 = none), the
aperture ids of bridge openings, and the grounding boxes of everything visible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rivervln.errors import CallOrderError, ConfigError, RendererUnavailable
from rivervln.sensors.appearance import Appearance
from rivervln.sensors.boxes import GroundingBox, grounding_boxes
from rivervln.sensors.camera import CameraModel
from rivervln.sensors.mesh import MeshBuilder
from rivervln.sensors.models import aperture_quads, build_object
from rivervln.sensors.shaders import (
    APERTURE_FRAGMENT,
    APERTURE_VERTEX,
    LAND_FRAGMENT,
    SKY_FRAGMENT,
    SKY_VERTEX,
    WATER_FRAGMENT,
    WORLD_VERTEX,
)
from rivervln.sensors.terrain import Terrain
from rivervln.sensors.tiles import TileSet, in_view, tile_order
from rivervln.world import World
from rivervln.world.validation import COORD_LIMIT

POSE_LIMIT = COORD_LIMIT  # m from the world's origin (no world reaches further), and rad of heading

DEBIAN_PACKAGES = "libegl1 libgl1-mesa-dri libgl1"


@dataclass(frozen=True)
class Frame:
    """One rendered frame. ``ids`` and ``apertures`` hold pixel ids (object index + 1)."""

    rgb: np.ndarray
    ids: np.ndarray
    apertures: np.ndarray
    boxes: list[GroundingBox]
    pose: tuple[float, float, float]


def create_context():
    """A headless OpenGL 3.3+ context on EGL; raises :class:`RendererUnavailable` with the fix."""
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - moderngl is a dependency
        raise RendererUnavailable(f"moderngl is not installed ({exc}); pip install moderngl") from exc
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:
        raise RendererUnavailable(
            f"could not start a headless EGL OpenGL context ({exc}). Install the Debian packages "
            f"`{DEBIAN_PACKAGES}` (apt-get install {DEBIAN_PACKAGES}) or run scripts/setup.sh."
        ) from exc
    return ctx


class Renderer:
    """Renders RGB + instance ids + grounding boxes for a world from vessel poses."""

    def __init__(self, camera: CameraModel | None = None, ctx=None):
        self.camera = camera or CameraModel.network()
        self.ctx = ctx or create_context()
        self._own_ctx = ctx is None
        c = self.ctx
        size = (self.camera.width, self.camera.height)
        self.world_prog = c.program(vertex_shader=WORLD_VERTEX, fragment_shader=LAND_FRAGMENT)
        self.water_prog = c.program(vertex_shader=WORLD_VERTEX, fragment_shader=WATER_FRAGMENT)
        self.sky_prog = c.program(vertex_shader=SKY_VERTEX, fragment_shader=SKY_FRAGMENT)
        self.aperture_prog = c.program(vertex_shader=APERTURE_VERTEX, fragment_shader=APERTURE_FRAGMENT)
        self.color_tex = c.texture(size, 4, dtype="f1")
        self.id_tex = c.texture(size, 1, dtype="i4")
        self.aperture_tex = c.texture(size, 1, dtype="i4")
        self.depth = c.depth_renderbuffer(size)
        self.fbo = c.framebuffer(color_attachments=[self.color_tex, self.id_tex], depth_attachment=self.depth)
        self.aperture_fbo = c.framebuffer(color_attachments=[self.aperture_tex], depth_attachment=self.depth)
        tri = np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]], np.float32)
        self.sky_vao = c.vertex_array(self.sky_prog, [(c.buffer(tri.tobytes()), "2f", "in_ndc")])
        self.world: World | None = None
        self._vao = None
        self._ground_vao = None
        self._far_vao = None
        self._water_vao = None
        self._aperture_vao = None
        self._buffers: list = []
        self._jitter_tex = None
        self.terrain: Terrain | None = None
        self.appearance = Appearance()
        self.triangle_count = 0

    # --- world ----------------------------------------------------------------------------
    def load_world(self, world: World, appearance: Appearance | None = None, seed: int = 0) -> None:
        """Upload ``world``'s static geometry (replacing any previous world) and set its look."""
        with self._current():
            self._load_world(world, appearance, seed)

    def _load_world(self, world: World, appearance: Appearance | None, seed: int) -> None:
        self._release_world()
        self.world = world
        self.terrain = Terrain(world)
        rng = np.random.default_rng([world.seed, 17])
        mb = MeshBuilder()
        for index, obj in enumerate(world.objects):
            build_object(mb, obj, index + 1, self.terrain.height_at, rng)
        far, water = MeshBuilder(), MeshBuilder()
        self.terrain.build_hills(far)  # the hills and the water plane are drawn last: near surfaces hide them early
        self.terrain.build_water(water)
        far_floats, far_ids = far.arrays()
        water_floats, water_ids = water.arrays()
        verts, ids, tris = mb.indexed_arrays()
        txy = verts[:, :2][tris]
        order, keys = tile_order(txy.mean(1))
        tris, txy = tris[order], txy[order]
        self._tiles = TileSet(keys, txy.min(1), txy.max(1))
        ground, ground_index = self.terrain.ground_mesh()
        gtri = ground_index.reshape(-1, 3)
        gxy = ground[:, :2][gtri]
        order, keys = tile_order(gxy.mean(1))
        gtri, gxy = gtri[order], gxy[order]
        self._ground_tiles = TileSet(keys, gxy.min(1), gxy.max(1))
        self.triangle_count = len(tris) + len(gtri) + (len(far_floats) + len(water_floats)) // 3
        c = self.ctx
        fmt = ("3f 3f 3f 1f", "in_pos", "in_normal", "in_color", "in_material")
        vbo, ibo = c.buffer(verts.tobytes()), c.buffer(ids.astype(np.int32).tobytes())
        oidx = c.buffer(tris.astype(np.uint32).tobytes())
        self._vao = c.vertex_array(self.world_prog, [(vbo, *fmt), (ibo, "1i", "in_id")], index_buffer=oidx,
                                   index_element_size=4)
        gvbo, gids = c.buffer(ground.tobytes()), c.buffer(np.zeros(len(ground), np.int32).tobytes())
        gidx = c.buffer(gtri.astype(np.uint32).tobytes())
        self._ground_vao = c.vertex_array(self.world_prog, [(gvbo, *fmt), (gids, "1i", "in_id")],
                                          index_buffer=gidx, index_element_size=4)
        fvbo, fids = c.buffer(far_floats.tobytes()), c.buffer(far_ids.astype(np.int32).tobytes())
        self._far_vao = c.vertex_array(self.world_prog, [(fvbo, *fmt), (fids, "1i", "in_id")])
        wvbo, wids = c.buffer(water_floats.tobytes()), c.buffer(water_ids.astype(np.int32).tobytes())
        # the water program reads only the position of the vertex layout (normal, colour, material skipped)
        self._water_vao = c.vertex_array(self.water_prog, [(wvbo, "3f 28x", "in_pos"), (wids, "1i", "in_id")])
        self._indirect = c.buffer(reserve=max(1, len(self._tiles)) * 20)
        self._ground_indirect = c.buffer(reserve=max(1, len(self._ground_tiles)) * 20)
        quads, quad_ids = [], []
        for index, obj in enumerate(world.objects):
            if obj.category == "bridge_opening":
                q = aperture_quads(obj)
                quads.append(q[[0, 1, 2, 0, 2, 3]])
                quad_ids.append(np.full(6, index + 1, np.int32))
        self._aperture_circles = np.array([[q[:, 0].mean(), q[:, 1].mean(), np.ptp(q[:, :2], 0).max()]
                                           for q in quads]).reshape(-1, 3)
        self._buffers = [vbo, ibo, oidx, gvbo, gids, gidx, fvbo, fids, wvbo, wids, self._indirect,
                         self._ground_indirect]
        if quads:
            avbo = c.buffer(np.concatenate(quads).astype(np.float32).tobytes())
            aibo = c.buffer(np.concatenate(quad_ids).tobytes())
            self._aperture_vao = c.vertex_array(self.aperture_prog, [(avbo, "3f", "in_pos"), (aibo, "1i", "in_id")])
            self._buffers += [avbo, aibo]
        self._jitter_tex = c.texture((len(world.objects) + 1, 1), 3, dtype="f4")
        self._set_appearance(appearance or Appearance(), seed)

    def set_appearance(self, appearance: Appearance, seed: int = 0) -> None:
        """Set the episode's look; ``seed`` drives the per-object colour jitter."""
        self._check_open()
        if self.world is None:
            raise CallOrderError("load_world(world) first: the renderer has no world loaded")
        with self._current():
            self._set_appearance(appearance, seed)

    def _set_appearance(self, appearance: Appearance, seed: int) -> None:
        self.appearance = appearance
        table = appearance.jitter_table(len(self.world.objects) + 1, np.random.default_rng([seed, 31]))
        self._jitter_tex.write(table.tobytes())
        a = appearance
        for prog in (self.world_prog, self.water_prog, self.sky_prog):
            _set(prog, "u_sun_dir", tuple(a.sun_direction.tolist()))
            _set(prog, "u_sun_color", a.sun_color)
            _set(prog, "u_sky_zenith", a.sky_zenith)
            _set(prog, "u_sky_horizon", a.sky_horizon)
            _set(prog, "u_exposure", a.exposure)
        for prog in (self.world_prog, self.water_prog):
            _set(prog, "u_water_color", a.water_color)
            _set(prog, "u_fog", a.fog_density)
            _set(prog, "u_wave_phase", a.wave_phase)
            _set(prog, "u_wave_amp", a.wave_amplitude)

    def randomize(self, seed: int) -> Appearance:
        """Draw and set a random appearance for an episode (domain randomisation)."""
        app = Appearance.sample(np.random.default_rng([seed, 101]))
        self.set_appearance(app, seed)
        return app

    # --- frames ---------------------------------------------------------------------------
    def render(self, pose_world, boxes: bool = True) -> Frame:
        """Render the camera view from vessel pose ``(x, y, yaw)`` (world frame): three finite numbers,
        within ``POSE_LIMIT`` (:class:`ConfigError` otherwise: a view from 1e300 m is NaN in float32)."""
        self._check_open()  # a closed renderer has no world either: say which it is
        pose = np.asarray(pose_world, float) if not isinstance(pose_world, str) else np.array([])
        if pose.shape != (3,) or not np.isfinite(pose).all() or (np.abs(pose) > POSE_LIMIT).any():
            raise ConfigError(f"a pose is three finite numbers x, y (m) and yaw (rad) within ±{POSE_LIMIT:g}; got "
                              f"{pose_world!r:.80}")
        if self.world is None or self._vao is None:
            raise CallOrderError("render() before load_world(): load a world first")
        with self._current():
            return self._render(pose_world, boxes)

    def _render(self, pose_world, boxes: bool) -> Frame:
        cam = self.camera
        view = cam.view_matrix(pose_world)
        proj = cam.projection_matrix()
        proj[1] *= -1.0  # render upside down so GL's bottom-up rows read back top-down, with no copy
        viewproj = proj @ view
        viewproj_bytes = viewproj.T.astype(np.float32).tobytes()
        pos, _ = cam.camera_pose(pose_world)
        cam_pos = tuple(pos.tolist())
        pose = tuple(float(v) for v in np.asarray(pose_world, float).reshape(3))
        c = self.ctx
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        c.enable(c.DEPTH_TEST)
        c.depth_func = "<"
        self._jitter_tex.use(0)
        for prog in (self.world_prog, self.water_prog):
            prog["u_viewproj"].write(viewproj_bytes)
            prog["u_cam"].value = cam_pos
        self._draw_visible(pos[:2], pose[2])
        self._far_vao.render()
        self._water_vao.render()
        c.depth_func = "<="
        self.sky_prog["u_inv_viewproj"].write(np.linalg.inv(viewproj).T.astype(np.float32).tobytes())
        self.sky_prog["u_cam"].value = cam_pos
        self.sky_vao.render()
        c.depth_func = "<"
        w, h = cam.width, cam.height
        rgb = np.empty((h, w, 3), np.uint8)
        ids = np.empty((h, w), np.int32)
        self.fbo.read_into(rgb, components=3, attachment=0)
        self.fbo.read_into(ids, components=1, attachment=1, dtype="i4")
        if self._apertures_in_view(pos[:2], pose[2]):
            self.aperture_fbo.use()
            self.aperture_fbo.clear(0.0, 0.0, 0.0, 0.0)
            self.aperture_fbo.depth_mask = False
            self.aperture_prog["u_viewproj"].write(viewproj_bytes)
            self._aperture_vao.render()
            self.aperture_fbo.depth_mask = True
            aps = np.empty((h, w), np.int32)
            self.aperture_fbo.read_into(aps, components=1, attachment=0, dtype="i4")
        else:
            aps = np.zeros((h, w), np.int32)
        found = grounding_boxes(self.world, cam, pose, ids, aps) if boxes else []
        return Frame(rgb, ids, aps, found, pose)

    def _half_fov(self) -> float:
        return float(np.radians(self.camera.hfov_deg) / 2 + 0.05)

    def _apertures_in_view(self, cam_xy: np.ndarray, yaw: float) -> bool:
        if self._aperture_vao is None:
            return False
        c = self._aperture_circles
        return bool(in_view(c[:, :2], c[:, 2], cam_xy, yaw, self._half_fov()).any())

    def _draw_visible(self, cam_xy: np.ndarray, yaw: float) -> None:
        """One indirect multi-draw per buffer over the tiles inside the horizontal view wedge."""
        half_fov = self._half_fov()
        for tiles, vao, buf in ((self._tiles, self._vao, self._indirect),
                                (self._ground_tiles, self._ground_vao, self._ground_indirect)):
            cmd = tiles.commands(tiles.visible(cam_xy, yaw, half_fov), 3)
            if len(cmd):
                buf.write(cmd.tobytes())
                vao.render_indirect(buf, count=len(cmd))

    # --- lifetime -------------------------------------------------------------------------
    def _release_world(self) -> None:
        for obj in [self._vao, self._ground_vao, self._far_vao, self._water_vao, self._aperture_vao, self._jitter_tex,
                    *self._buffers]:
            if obj is not None:
                obj.release()
        self._vao = self._ground_vao = self._far_vao = self._water_vao = self._aperture_vao = self._jitter_tex = None
        self._buffers = []
        self.world = None

    @property
    def device(self) -> str:
        """The OpenGL renderer string (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)" on a CPU)."""
        with self._current():
            return str(self.ctx.info.get("GL_RENDERER", "unknown"))

    def _current(self):
        """Make this renderer's context current for a block (several renderers may share a process)."""
        self._check_open()
        return self.ctx

    def _check_open(self) -> None:
        if self.ctx is None:
            raise CallOrderError("this renderer is closed (close() released it); make a new Renderer()")

    def close(self) -> None:
        """Release every GPU object (and the context, if this renderer made it)."""
        if self.ctx is None:
            return
        with self.ctx:
            self._release_world()
            for obj in (self.sky_vao, self.fbo, self.aperture_fbo, self.color_tex, self.id_tex, self.aperture_tex,
                        self.depth, self.world_prog, self.water_prog, self.sky_prog, self.aperture_prog):
                obj.release()
        if self._own_ctx:
            self.ctx.release()
        self.ctx = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _set(prog, name: str, value) -> None:
    if name in prog:
        prog[name].value = value
