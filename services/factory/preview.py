"""Headless preview renders (moderngl on EGL): shaded meshes, textured or vertex-coloured."""

from dataclasses import dataclass

import moderngl
import numpy as np

from services.factory.geometry import look_at, vertex_normals

_VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_pos; in vec3 in_normal; in vec3 in_color; in vec2 in_uv;
out vec3 v_normal; out vec3 v_color; out vec2 v_uv;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_normal = in_normal; v_color = in_color; v_uv = in_uv;
}
"""
_FRAGMENT = """
#version 330
uniform sampler2D tex; uniform bool textured; uniform vec3 light;
in vec3 v_normal; in vec3 v_color; in vec2 v_uv;
out vec4 frag;
void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 base = textured ? texture(tex, v_uv).rgb : v_color;
    float diffuse = max(dot(n, normalize(light)), 0.0);
    frag = vec4(base * (0.35 + 0.65 * diffuse), 1.0);
}
"""


@dataclass
class Drawable:
    vertices: np.ndarray  # (n, 3) float
    faces: np.ndarray  # (m, 3) int
    color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    uv: np.ndarray | None = None  # (n, 2), glTF convention (v down)
    texture: np.ndarray | None = None  # (h, w, 3) uint8


def render(
    drawables: list[Drawable],
    eye: np.ndarray,
    target: np.ndarray,
    size: tuple[int, int] = (512, 768),
    fov_deg: float = 30.0,
    background: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> np.ndarray:
    """Render to an RGB image ``(h, w, 3) uint8``."""
    width, height = size
    ctx = moderngl.create_context(standalone=True, backend="egl")
    try:
        program = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        fbo = ctx.simple_framebuffer((width, height), samples=4)
        resolved = ctx.simple_framebuffer((width, height))
        fbo.use()
        fbo.clear(*background, 1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        mvp = look_at(np.asarray(eye, float), np.asarray(target, float), fov_deg, width / height)
        program["mvp"].write(mvp.T.astype("f4").tobytes())
        program["light"].value = tuple((np.asarray(eye, float) - target + [0.5, 1.5, 0.0]).tolist())
        for d in drawables:
            n = len(d.vertices)
            normals = vertex_normals(d.vertices.astype(np.float64), d.faces)
            colors = np.tile(np.asarray(d.color, "f4"), (n, 1))
            uv = d.uv if d.uv is not None else np.zeros((n, 2))
            data = np.hstack([d.vertices, normals, colors, uv]).astype("f4")
            vbo = ctx.buffer(data.tobytes())
            ibo = ctx.buffer(d.faces.astype("i4").tobytes())
            vao = ctx.vertex_array(program, [(vbo, "3f 3f 3f 2f", "in_pos", "in_normal", "in_color", "in_uv")], ibo)
            program["textured"].value = d.texture is not None
            if d.texture is not None:
                tex = ctx.texture(
                    (d.texture.shape[1], d.texture.shape[0]), 3, np.ascontiguousarray(d.texture).tobytes()
                )
                tex.build_mipmaps()
                tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
                tex.use(0)
                program["tex"].value = 0
            vao.render(moderngl.TRIANGLES)
        ctx.copy_framebuffer(resolved, fbo)
        image = np.frombuffer(resolved.read(components=3), dtype=np.uint8).reshape(height, width, 3)
        return image[::-1].copy()
    finally:
        ctx.release()
