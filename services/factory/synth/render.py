"""Photo renderer for synthetic catalog samples (moderngl on EGL, headless).

One pass writes three targets: the shaded colour, a class id per pixel (the design's
segmentation classes) and, for garment pixels, the atlas coordinate that the pixel shows.
Soft shadows come from a shadow map of the key light, filtered with PCF; garment textures
are mip-mapped. The camera looks down -Z of its own frame (OpenGL), the world is glTF's.
"""

from dataclasses import dataclass

import cv2
import moderngl
import numpy as np

from services.factory.geometry import look_at, vertex_normals

_VERTEX = """
#version 330
uniform mat4 mvp; uniform mat4 light_mvp;
in vec3 in_pos; in vec3 in_normal; in vec2 in_uv;
out vec3 v_normal; out vec2 v_uv; out vec4 v_light; out vec3 v_pos;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_light = light_mvp * vec4(in_pos, 1.0);
    v_normal = in_normal; v_uv = in_uv; v_pos = in_pos;
}
"""
_FRAGMENT = """
#version 330
uniform sampler2D tex; uniform sampler2DShadow shadow;
uniform bool textured; uniform vec3 albedo; uniform int class_id; uniform int garment_id;
uniform vec3 key_dir; uniform vec3 key_color; uniform vec3 fill_dir; uniform vec3 fill_color;
uniform vec3 ambient; uniform vec3 eye; uniform float shadow_texel; uniform float gloss; uniform float wrap;
in vec3 v_normal; in vec2 v_uv; in vec4 v_light; in vec3 v_pos;
layout(location = 0) out vec4 frag;
layout(location = 1) out uvec4 frag_label;  // u, v (x 65535), garment id, class id
void main() {
    vec3 n = normalize(v_normal);
    vec3 view = normalize(eye - v_pos);
    if (dot(n, view) < 0.0) n = -n;
    vec3 base = textured ? pow(texture(tex, v_uv).rgb, vec3(2.2)) : albedo;  // sRGB texture to linear
    vec3 p = v_light.xyz / v_light.w * 0.5 + 0.5;
    float lit = 0.0;
    for (int i = -2; i <= 2; ++i)
        for (int j = -2; j <= 2; ++j)
            lit += texture(shadow, vec3(p.xy + vec2(i, j) * shadow_texel, p.z - 0.002));
    lit /= 25.0;
    // Wrap lighting lets light reach past the terminator, as light scattered under skin does.
    float key = max((dot(n, key_dir) + wrap) / (1.0 + wrap), 0.0) * lit;
    float fill = max((dot(n, fill_dir) + wrap) / (1.0 + wrap), 0.0);
    float spec = pow(max(dot(reflect(-key_dir, n), view), 0.0), 24.0) * gloss * lit;
    vec3 color = base * (ambient + key * key_color + fill * fill_color) + spec * key_color;
    frag = vec4(pow(clamp(color, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
    frag_label = uvec4(uvec2(clamp(v_uv, 0.0, 1.0) * 65535.0 + 0.5), uint(garment_id), uint(class_id));
}
"""
_SHADOW_VERTEX = """
#version 330
uniform mat4 light_mvp; in vec3 in_pos;
void main() { gl_Position = light_mvp * vec4(in_pos, 1.0); }
"""
_SHADOW_FRAGMENT = """
#version 330
void main() {}
"""
_BACKGROUND_VERTEX = """
#version 330
in vec2 in_xy; out vec2 v_xy;
void main() { gl_Position = vec4(in_xy, 0.999, 1.0); v_xy = in_xy * 0.5 + 0.5; }
"""
_BACKGROUND_FRAGMENT = """
#version 330
uniform sampler2D tex; in vec2 v_xy;
layout(location = 0) out vec4 frag;
layout(location = 1) out uvec4 frag_label;
void main() { frag = vec4(texture(tex, vec2(v_xy.x, 1.0 - v_xy.y)).rgb, 1.0); frag_label = uvec4(0u); }
"""


@dataclass
class Mesh:
    vertices: np.ndarray  # (n, 3) float
    faces: np.ndarray  # (m, 3) int
    class_id: int
    albedo: tuple[float, float, float] = (0.8, 0.8, 0.8)  # linear RGB
    uv: np.ndarray | None = None  # (n, 2), glTF convention
    texture: np.ndarray | None = None  # (h, w, 3) uint8, sRGB
    garment_id: int = 0  # 1-based id written to the UV target for garment pixels
    gloss: float = 0.05
    wrap: float = 0.0  # wrap lighting, 0 (cloth) to about 0.5 (skin)


@dataclass
class Camera:
    eye: np.ndarray
    target: np.ndarray
    fov_deg: float
    roll_deg: float = 0.0

    def matrix(self, aspect: float) -> np.ndarray:
        """View-projection ``(4, 4)``, roll applied about the viewing axis."""
        vp = look_at(self.eye, self.target, self.fov_deg, aspect)
        if self.roll_deg:
            c, s = np.cos(np.radians(self.roll_deg)), np.sin(np.radians(self.roll_deg))
            roll = np.eye(4)
            roll[:2, :2] = [[c, -s], [s, c]]
            vp = roll @ vp
        return vp


@dataclass
class Lighting:
    key_dir: np.ndarray  # (3,) unit, towards the light
    key_color: np.ndarray  # (3,) linear RGB intensity
    fill_dir: np.ndarray
    fill_color: np.ndarray
    ambient: np.ndarray


@dataclass
class Frame:
    color: np.ndarray  # (h, w, 3) uint8
    classes: np.ndarray  # (h, w) uint8
    uv: np.ndarray  # (h, w, 2) uint16, atlas coordinate x 65535 of garment pixels
    garment: np.ndarray  # (h, w) uint8, 1-based garment id, 0 elsewhere
    mvp: np.ndarray  # (4, 4) the camera's view-projection
    _fbo: moderngl.Framebuffer

    def depth_at(self, x: int, y: int, radius: int = 1) -> np.ndarray:
        """Window depth in [0, 1] of the pixels within ``radius`` of (x, y) (image rows down).

        Read on demand: landmarks need a few pixels, not the whole buffer.
        """
        width, height = self._fbo.size
        x0, x1 = max(x - radius, 0), min(x + radius + 1, width)
        y0, y1 = max(y - radius, 0), min(y + radius + 1, height)
        gl_y = height - y1  # OpenGL rows run upwards
        data = self._fbo.read(viewport=(x0, gl_y, x1 - x0, y1 - y0), components=1, attachment=-1, dtype="f4")
        return np.frombuffer(data, np.float32)


class Renderer:
    """Reusable offscreen renderer; create one per process."""

    def __init__(self, width: int, height: int, shadow_size: int = 1024) -> None:
        self.size = (width, height)
        self.ctx = moderngl.create_context(standalone=True, backend="egl")
        self.program = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self.shadow_program = self.ctx.program(vertex_shader=_SHADOW_VERTEX, fragment_shader=_SHADOW_FRAGMENT)
        self.bg_program = self.ctx.program(vertex_shader=_BACKGROUND_VERTEX, fragment_shader=_BACKGROUND_FRAGMENT)
        self.color = self.ctx.texture((width, height), 4)
        self.labels = self.ctx.texture((width, height), 4, dtype="u2")
        self.depth = self.ctx.depth_texture((width, height))
        self.fbo = self.ctx.framebuffer([self.color, self.labels], self.depth)
        self.shadow_map = self.ctx.depth_texture((shadow_size, shadow_size))
        self.shadow_map.compare_func = "<="
        self.shadow_map.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_fbo = self.ctx.framebuffer(depth_attachment=self.shadow_map)
        self.shadow_texel = 1.0 / shadow_size
        quad = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], "f4")
        self._pool: dict[tuple, moderngl.Texture] = {}
        self.bg_vao = self.ctx.vertex_array(self.bg_program, [(self.ctx.buffer(quad.tobytes()), "2f", "in_xy")])

    def _texture(self, slot: int, image: np.ndarray) -> moderngl.Texture:
        """A mip-mapped texture from a pool reused across frames (allocation is slow)."""
        key = (slot, image.shape)
        if key not in self._pool:
            tex = self.ctx.texture((image.shape[1], image.shape[0]), 3)
            tex.build_mipmaps()  # allocates the levels once
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.anisotropy = 8.0
            self._pool[key] = tex
        tex = self._pool[key]
        _write_mipmapped(tex, image)
        return tex

    def _light_matrix(self, lighting: Lighting, center: np.ndarray, radius: float) -> np.ndarray:
        eye = center + lighting.key_dir * 4.0
        f = center - eye
        f /= np.linalg.norm(f)
        up = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.95 else np.array([0.0, 0.0, 1.0])
        r = np.cross(f, up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        view = np.eye(4)
        view[0, :3], view[1, :3], view[2, :3] = r, u, -f
        view[:3, 3] = -view[:3, :3] @ eye
        ortho = np.diag([1 / radius, 1 / radius, -2 / 8.0, 1.0])
        ortho[2, 3] = -(8.0 + 0.1) / 8.0
        return ortho @ view

    def render(self, meshes: list[Mesh], camera: Camera, lighting: Lighting, background: np.ndarray) -> Frame:
        width, height = self.size
        ctx = self.ctx
        buffers = []
        try:
            vaos = []
            for m in meshes:
                normals = vertex_normals(m.vertices.astype(np.float64), m.faces)
                uv = m.uv if m.uv is not None else np.zeros((len(m.vertices), 2))
                data = np.hstack([m.vertices, normals, uv]).astype("f4")
                vbo, ibo = ctx.buffer(data.tobytes()), ctx.buffer(m.faces.astype("i4").tobytes())
                buffers += [vbo, ibo]
                vaos.append(
                    (
                        ctx.vertex_array(self.program, [(vbo, "3f 3f 2f", "in_pos", "in_normal", "in_uv")], ibo),
                        ctx.vertex_array(self.shadow_program, [(vbo, "3f 12x 8x", "in_pos")], ibo),
                    )
                )
            allv = np.concatenate([m.vertices for m in meshes])
            center = (allv.min(axis=0) + allv.max(axis=0)) / 2
            radius = float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0)) / 2) * 1.05
            light_mvp = self._light_matrix(lighting, center, radius)
            mvp = camera.matrix(width / height)

            ctx.enable(moderngl.DEPTH_TEST)
            self.shadow_fbo.use()
            self.shadow_fbo.clear(depth=1.0)
            self.shadow_program["light_mvp"].write(light_mvp.T.astype("f4").tobytes())
            for _, shadow_vao in vaos:
                shadow_vao.render(moderngl.TRIANGLES)

            self.fbo.use()
            self.fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
            bg = ctx.texture((background.shape[1], background.shape[0]), 3, np.ascontiguousarray(background).tobytes())
            buffers.append(bg)
            bg.use(0)
            self.bg_program["tex"].value = 0
            ctx.disable(moderngl.DEPTH_TEST)
            self.bg_vao.render(moderngl.TRIANGLE_STRIP)
            ctx.enable(moderngl.DEPTH_TEST)

            prog = self.program
            prog["mvp"].write(mvp.T.astype("f4").tobytes())
            prog["light_mvp"].write(light_mvp.T.astype("f4").tobytes())
            for name in ("key_dir", "key_color", "fill_dir", "fill_color", "ambient"):
                prog[name].value = tuple(float(v) for v in getattr(lighting, name))
            prog["eye"].value = tuple(float(v) for v in camera.eye)
            prog["shadow_texel"].value = self.shadow_texel
            self.shadow_map.use(1)
            prog["shadow"].value = 1
            slot = 0
            for m, (vao, _) in zip(meshes, vaos, strict=True):
                prog["textured"].value = m.texture is not None
                prog["albedo"].value = tuple(float(v) for v in m.albedo)
                prog["class_id"].value = m.class_id
                prog["garment_id"].value = m.garment_id
                prog["gloss"].value = m.gloss
                prog["wrap"].value = m.wrap
                if m.texture is not None:
                    tex = self._texture(slot, m.texture)
                    slot += 1
                    tex.use(0)
                    prog["tex"].value = 0
                vao.render(moderngl.TRIANGLES)
            color = np.frombuffer(self.color.read(), np.uint8).reshape(height, width, 4)[::-1, :, :3]
            labels = np.frombuffer(self.labels.read(), np.uint16).reshape(height, width, 4)[::-1]
            return Frame(
                color=color.copy(),
                classes=labels[..., 3].astype(np.uint8),
                uv=labels[..., :2].copy(),
                garment=labels[..., 2].astype(np.uint8),
                mvp=mvp,
                _fbo=self.fbo,
            )
        finally:
            for vao_pair in locals().get("vaos", []):
                for v in vao_pair:
                    v.release()
            for b in buffers:
                b.release()


def _write_mipmapped(tex: moderngl.Texture, image: np.ndarray) -> None:
    """Upload an image and its mip chain made by ``cv2.pyrDown`` (cheaper than llvmpipe's)."""
    level = np.ascontiguousarray(image)
    tex.write(level.tobytes())
    for k in range(1, int(np.log2(min(image.shape[:2]))) + 1):
        level = cv2.pyrDown(level)
        tex.write(np.ascontiguousarray(level).tobytes(), level=k)


def project(points: np.ndarray, mvp: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel positions ``(n, 2)`` (x right, y down, pixel centres at +0.5) and window depth ``(n,)``."""
    h = np.hstack([points, np.ones((len(points), 1))]) @ mvp.T
    ndc = h[:, :3] / h[:, 3:4]
    x = (ndc[:, 0] * 0.5 + 0.5) * width
    y = (1.0 - (ndc[:, 1] * 0.5 + 0.5)) * height
    return np.stack([x, y], axis=1), ndc[:, 2] * 0.5 + 0.5
