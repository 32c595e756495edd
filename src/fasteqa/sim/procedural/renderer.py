"""Rasterise a procedural ``House`` with moderngl (headless EGL): RGB, z-depth and label images.

One draw pass writes five attachments (RGB, instance id, semantic id, room id + 1, camera z-depth)
that are read straight into the returned arrays. The projection matches the intrinsics K exactly
with the OpenCV pixel convention (pixel (u, v) has its centre at integer coordinates, u right,
v down), so a world point X lands at ``K @ (R^T (X - t))`` after division by depth. Lighting is
Lambert (a sun from above and a head light) plus ambient, per vertex; lit lamps and TV screens are
emissive.

Static geometry is baked once per house (house_mesh.py). Each frame draws only what can be seen:
the rooms reached from the camera's room through doorways inside the view frustum (their floors,
ceilings and wall faces), and the furniture of those rooms whose box is inside the frustum.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from fasteqa.config import CameraConfig, check_choice
from fasteqa.errors import ConfigError, RenderError
from fasteqa.sim.procedural.assets import load_model, primitive_mesh
from fasteqa.sim.procedural.gl import ProcessLocalContext
from fasteqa.sim.procedural.house_mesh import HouseMeshBuilder
from fasteqa.sim.procedural.scene import House

TIERS = ("furnished", "primitive")
NEAR_M = 0.03

_VERTEX_SHADER = """
#version 330
uniform mat4 u_cam_from_world;
uniform mat4 u_proj;
uniform vec3 u_cam_pos;
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec3 in_color;
in vec4 in_tile;
in float in_emissive;
in ivec3 in_ids;
out vec3 v_shade;
out vec3 v_color;
out vec2 v_uv;
flat out vec4 v_tile;
flat out ivec3 v_ids;
out float v_z;
const vec3 SUN = normalize(vec3(0.35, 0.55, 0.76));
void main() {
    vec4 p_cam = u_cam_from_world * vec4(in_pos, 1.0);
    vec3 to_cam = u_cam_pos - in_pos;
    float dist = length(to_cam);
    to_cam /= max(dist, 1e-6);
    vec3 n = normalize(in_normal);
    if (dot(n, to_cam) < 0.0) n = -n;  // two-sided lighting: models have mixed winding
    // Lambert (a sun from above and a head light) + ambient, dimmed a little with distance
    float light = (0.36 + 0.36 * max(dot(n, SUN), 0.0) + 0.32 * max(dot(n, to_cam), 0.0))
                * (1.0 - 0.2 * clamp(dist / 10.0, 0.0, 1.0));
    v_shade = vec3(mix(light, 1.0, in_emissive));
    v_color = in_color;
    v_uv = in_uv;
    v_tile = in_tile;
    v_ids = ivec3(in_ids.x, in_ids.y, in_ids.z + 1);
    v_z = p_cam.z;
    gl_Position = u_proj * p_cam;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform sampler2D u_atlas;
uniform vec2 u_texel;
uniform float u_max_depth;
in vec3 v_shade;
in vec3 v_color;
in vec2 v_uv;
flat in vec4 v_tile;
flat in ivec3 v_ids;
in float v_z;
layout(location = 0) out vec4 f_color;
layout(location = 1) out int f_instance;
layout(location = 2) out int f_semantic;
layout(location = 3) out int f_room;
layout(location = 4) out float f_depth;
void main() {
    vec3 base = v_color;
    if (v_tile.z > 0.0) {
        vec2 uv = v_tile.xy + 0.5 * u_texel + fract(v_uv) * (v_tile.zw - u_texel);
        base *= texture(u_atlas, uv).rgb;
    }
    f_color = vec4(clamp(base * v_shade, 0.0, 1.0), 1.0);
    f_instance = v_ids.x;
    f_semantic = v_ids.y;
    f_room = v_ids.z;  // room id + 1 so that the cleared value 0 reads back as -1 (outside)
    f_depth = v_z <= u_max_depth ? v_z : 0.0;
}
"""


def projection_from_K(K: np.ndarray, width: int, height: int, near_m: float, far_m: float) -> np.ndarray:
    """(4, 4) clip-from-camera matrix for OpenCV camera coordinates (x right, y down, z forward).

    Row v of the framebuffer (GL's bottom-up order) is image row v, so a read-back needs no flip.
    """
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * fx / width
    P[0, 2] = 2.0 * (cx + 0.5) / width - 1.0
    P[1, 1] = 2.0 * fy / height
    P[1, 2] = 2.0 * (cy + 0.5) / height - 1.0
    P[2, 2] = (far_m + near_m) / (far_m - near_m)
    P[2, 3] = -2.0 * far_m * near_m / (far_m - near_m)
    P[3, 2] = 1.0
    return P


def _default_palette() -> Mapping[str, tuple[float, float, float]]:
    from fasteqa.sim.procedural.palette import PALETTE

    return PALETTE


class HouseRenderer:
    """Renders RGB, depth and label images of a ``House`` from camera poses.

    house: the scene. camera: image size, field of view and max depth. assets: "furnished" draws
    the asset model named by each object's ``model`` (primitive shapes when None), "primitive"
    always draws boxes and cylinders. palette: colour name -> RGB 0..1 (the simulator's palette
    by default). The GL context is created on the first ``render`` in the calling process and
    released by ``close``.
    """

    def __init__(
        self,
        house: House,
        camera: CameraConfig,
        assets: str = "furnished",
        palette: Mapping[str, tuple[float, float, float]] | None = None,
    ):
        check_choice("assets", assets, TIERS)
        self.house = house
        self.camera = camera
        self.assets = assets
        self.K = camera.intrinsics.K
        colors = palette if palette is not None else _default_palette()
        self.geometry = HouseMeshBuilder(house, colors, self._mesh_for).build()
        size = np.asarray(house.bounds, np.float64)
        diag = float(np.linalg.norm(size[:, 1] - size[:, 0]))
        self.far_m = max(camera.max_depth_m, diag) + 1.0
        self._P = projection_from_K(self.K, camera.width, camera.height, NEAR_M, self.far_m)
        self._gl = ProcessLocalContext()
        self._res: dict | None = None

    def _mesh_for(self, obj):
        """The model drawn for an object: its asset in the furnished tier, else a primitive."""
        if self.assets == "furnished" and obj.model is not None:
            return load_model(obj.model)
        return primitive_mesh(obj.category)

    # ------------------------------------------------------------------ GL resources

    def _resources(self) -> dict:
        if self._res is not None:
            self._gl.get()  # refuses use after fork
            return self._res
        ctx = self._gl.get()
        g = self.geometry
        try:
            prog = ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
            vbo = ctx.buffer(g.vertices.tobytes())
            ibo = ctx.buffer(g.indices.tobytes())
            vao = ctx.vertex_array(
                prog,
                [
                    (
                        vbo,
                        "3f 3f 2f 3f 4f 1f 3i",
                        "in_pos",
                        "in_normal",
                        "in_uv",
                        "in_color",
                        "in_tile",
                        "in_emissive",
                        "in_ids",
                    )
                ],
                index_buffer=ibo,
                index_element_size=4,
            )
            atlas = ctx.texture((g.atlas.shape[1], g.atlas.shape[0]), 3, g.atlas.tobytes())
            atlas.filter = (ctx.LINEAR, ctx.LINEAR)
            atlas.repeat_x = atlas.repeat_y = False
            size = (self.camera.width, self.camera.height)
            color = ctx.renderbuffer(size, 4)
            labels = [ctx.renderbuffer(size, 1, dtype="i4") for _ in range(3)]
            zdepth = ctx.renderbuffer(size, 1, dtype="f4")
            depth = ctx.depth_renderbuffer(size)
            fbo = ctx.framebuffer(color_attachments=[color, *labels, zdepth], depth_attachment=depth)
        except Exception as e:  # moderngl raises plain Error objects for GL failures
            raise RenderError(f"cannot set up the OpenGL pipeline: {e}") from e
        prog["u_atlas"].value = 0
        prog["u_texel"].value = (1.0 / g.atlas.shape[1], 1.0 / g.atlas.shape[0])
        prog["u_proj"].write(self._P.T.astype("f4").tobytes())
        prog["u_max_depth"].value = float(self.camera.max_depth_m)
        self._res = {
            "ctx": ctx,
            "prog": prog,
            "vao": vao,
            "fbo": fbo,
            "atlas": atlas,
            "objects": [fbo, vao, prog, vbo, ibo, atlas, color, *labels, zdepth, depth],
        }
        return self._res

    # ------------------------------------------------------------------ visibility

    def boxes_in_frustum(self, lo: np.ndarray, hi: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
        """(K,) bool: conservative test of world boxes lo, hi (K, 3) against the view frustum."""
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        sel = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], bool)  # (8, 3) corner picks
        corners = np.where(sel[None], hi[:, None, :], lo[:, None, :])  # (K, 8, 3)
        R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
        p = (corners - t) @ R  # world -> camera: R^T (X - t)
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        W, H = self.camera.width, self.camera.height
        planes = (
            z - NEAR_M,
            fx * x + (cx + 0.5) * z,
            (W - cx - 0.5) * z - fx * x,
            fy * y + (cy + 0.5) * z,
            (H - cy - 0.5) * z - fy * y,
            self.far_m - z,
        )
        outside = np.zeros(len(lo), bool)
        for v in planes:
            outside |= np.all(v < 0, axis=1)
        return ~outside

    def visible_rooms(self, T_world_camera: np.ndarray) -> set[int] | None:
        """Rooms that can be seen: the camera's room and the rooms reached from it through doorways
        inside the view frustum (None = all: the camera is outside every room)."""
        g = self.geometry
        start = g.room_at(float(T_world_camera[0, 3]), float(T_world_camera[1, 3]))
        if start is None:
            return None
        seen, stack = {start}, [start]
        while stack:
            r = stack.pop()
            for door_lo, door_hi, other in g.portals.get(r, ()):
                if other in seen or other < 0:
                    continue
                if self.boxes_in_frustum(door_lo, door_hi, T_world_camera)[0]:
                    seen.add(other)
                    stack.append(other)
        return seen

    def visible_objects(self, T_world_camera: np.ndarray) -> np.ndarray | None:
        """(K,) bool: objects in a visible room whose box is inside the view frustum."""
        g = self.geometry
        mask = self.boxes_in_frustum(g.object_lo, g.object_hi, T_world_camera)
        rooms = self.visible_rooms(T_world_camera)
        if rooms is not None:
            mask &= np.isin(g.object_rooms, list(rooms)) | (g.object_rooms == -2)
        return mask

    def draw_ranges(self, T_world_camera: np.ndarray) -> list[tuple[int, int]]:
        """Index ranges drawn for a pose: visible objects and the structure of visible rooms."""
        objects = self.visible_objects(T_world_camera)
        if objects is None:
            return self.geometry.draw_ranges(None, None)
        rooms = self.visible_rooms(T_world_camera)
        if rooms is None:
            return self.geometry.draw_ranges(objects, None)
        here = self.geometry.room_at(float(T_world_camera[0, 3]), float(T_world_camera[1, 3]))
        return self.geometry.draw_ranges(objects, sorted(rooms, key=lambda r: (r != here, r)))

    # ------------------------------------------------------------------ rendering

    def render(self, T_world_camera: np.ndarray):
        """Render one frame from ``T_world_camera`` ((4, 4) camera-to-world, OpenCV convention).

        Returns (rgb (H, W, 3) uint8, depth (H, W) float32 z-depth in metres with 0 = no hit or
        beyond ``camera.max_depth_m``, instance (H, W) int32 object id with 0 = structure,
        semantic (H, W) int32 index into ``house.categories``, room (H, W) int32 with -1 = outside).
        """
        T = np.asarray(T_world_camera, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"T_world_camera must be a finite (4, 4) matrix, got shape {T.shape}")
        res = self._resources()
        cam_from_world = np.linalg.inv(T)
        ranges = self.draw_ranges(T)
        res["fbo"].use()
        res["ctx"].enable(res["ctx"].DEPTH_TEST)
        res["ctx"].disable(res["ctx"].CULL_FACE)
        res["fbo"].clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        prog = res["prog"]
        prog["u_cam_from_world"].write(cam_from_world.T.astype("f4").tobytes())
        prog["u_cam_pos"].value = tuple(float(v) for v in T[:3, 3])
        res["atlas"].use(0)
        for first, count in ranges:
            res["vao"].render(res["ctx"].TRIANGLES, vertices=count, first=first)
        W, H = self.camera.width, self.camera.height
        fbo = res["fbo"]
        rgb = np.empty((H, W, 3), np.uint8)  # read straight into fresh arrays: no copies
        fbo.read_into(rgb, components=3, attachment=0, alignment=1)
        instance, semantic, room = (np.empty((H, W), np.int32) for _ in range(3))
        for k, out in enumerate((instance, semantic, room), start=1):
            fbo.read_into(out, components=1, attachment=k, dtype="i4")
        room -= 1
        depth = np.empty((H, W), np.float32)
        fbo.read_into(depth, components=1, attachment=4, dtype="f4")
        return rgb, depth, instance, semantic, room

    def close(self) -> None:
        """Release the GL objects and the context (safe to call twice; in a forked child it only
        drops the references, the parent's context is not touched)."""
        if self._res is not None and self._gl.owned:
            for obj in self._res["objects"]:
                obj.release()
        self._res = None
        self._gl.release()

    def __enter__(self) -> HouseRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_res", None) is not None:
            self.close()
