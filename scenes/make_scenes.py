"""Write the shipped scene library: procedural USD assets, nothing downloaded.

Run from the repository root: ``python -m scenes.make_scenes`` (deterministic).

Every scene is ``scenes/NAME/NAME.usda`` with the default prim ``/Scene`` holding
``Model`` (what the arcball turns, centred on the origin, about 1 m across) and
``Environment`` (ground plane, camera and lights, which stay put). Materials are
``UsdPreviewSurface``.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

HERE = Path(__file__).parent
Array = np.ndarray


# --- geometry -------------------------------------------------------------------------------


def grid_faces(rows: int, cols: int, wrap_cols: bool) -> Array:
    """Quads of a (rows+1) × (cols[+1]) vertex grid, counter-clockwise seen from outside."""
    width = cols if wrap_cols else cols + 1
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = r * width + c
    b = r * width + (c + 1) % width if wrap_cols else a + 1
    return np.stack([a, a + width, b + width, b], axis=-1).reshape(-1, 4)


def uv_sphere(radius: float, rows: int = 24, cols: int = 48) -> tuple[Array, Array, Array, Array]:
    """Points, quads, normals and st (per vertex, with a seam column) of a latitude–longitude sphere."""
    theta = np.linspace(0, np.pi, rows + 1)  # from the north pole (+y)
    phi = np.linspace(0, 2 * np.pi, cols + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    # Longitude 0 faces +z (the default camera), east toward +x.
    normals = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], axis=-1).reshape(
        -1, 3
    )
    st = np.stack([p / (2 * np.pi), 1 - t / np.pi], axis=-1).reshape(-1, 2)
    faces = grid_faces(rows, cols, wrap_cols=False)
    return radius * normals, faces, normals, st


def tube(path: Array, radius: float, sides: int, closed: bool) -> tuple[Array, Array, Array]:
    """A tube along a polyline with parallel-transported frames: points, quads, normals."""
    tangents = np.gradient(path, axis=0)
    if closed:
        tangents = np.roll(path, -1, axis=0) - np.roll(path, 1, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    helper = np.array([0.0, 0.0, 1.0]) if abs(tangents[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(tangents[0], helper)
    normal /= np.linalg.norm(normal)
    normals = [normal]
    for t in tangents[1:]:
        normal = normal - (normal @ t) * t
        normal /= np.linalg.norm(normal)
        normals.append(normal)
    n = np.array(normals)
    b = np.cross(tangents, n)
    angle = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = np.cos(angle)[None, :, None] * n[:, None] + np.sin(angle)[None, :, None] * b[:, None]
    points = (path[:, None] + radius * ring).reshape(-1, 3)
    faces = grid_faces(len(path) - (0 if closed else 1), sides, wrap_cols=True)
    if closed:
        faces = faces % len(points)
    # Along the path, then around it, winds clockwise seen from outside: reverse each quad.
    return points, faces[:, ::-1], ring.reshape(-1, 3)


def arrow(
    axis: int, length: float, shaft: float, head: float, sides: int = 24
) -> tuple[Array, Array]:
    """An arrow from the origin along a coordinate axis: a capped cylinder and a cone."""
    a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    circle = np.stack([np.cos(a), np.sin(a)], axis=1)
    shaft_end = length - 2.5 * head
    rings = [(0.0, shaft), (shaft_end, shaft), (shaft_end, head)]
    pts = [np.column_stack([r * circle, np.full(sides, z)]) for z, r in rings]
    points = np.concatenate([*pts, [[0, 0, 0], [0, 0, length]]])
    base, tip = 3 * sides, 3 * sides + 1
    i = np.arange(sides)
    j = (i + 1) % sides
    faces: list[list[int]] = []
    faces += [[base, j[k], i[k]] for k in range(sides)]  # bottom cap, facing −z
    faces += [[i[k], j[k], sides + j[k], sides + i[k]] for k in range(sides)]  # shaft
    faces += [
        [sides + i[k], sides + j[k], 2 * sides + j[k], 2 * sides + i[k]] for k in range(sides)
    ]  # head base
    faces += [[2 * sides + i[k], 2 * sides + j[k], tip] for k in range(sides)]  # cone
    # The arrow was built along +z; turn +z onto the requested axis with a cyclic permutation.
    order = {0: [2, 0, 1], 1: [1, 2, 0], 2: [0, 1, 2]}[axis]
    return points[:, order], np.array(faces, dtype=object)


# --- USD authoring --------------------------------------------------------------------------


def material(
    stage: Usd.Stage,
    path: str,
    color: tuple[float, float, float],
    roughness: float = 0.5,
    metallic: float = 0.0,
    texture: str | None = None,
) -> UsdShade.Material:
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
    diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    if texture is None:
        diffuse.Set(Gf.Vec3f(*color))
    else:
        reader = UsdShade.Shader.Define(stage, f"{path}/St")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        image = UsdShade.Shader.Define(stage, f"{path}/Texture")
        image.CreateIdAttr("UsdUVTexture")
        image.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(texture)
        image.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        image.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
        image.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
        image.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result"
        )
        diffuse.ConnectToSource(image.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def mesh(
    stage: Usd.Stage,
    path: str,
    points: Array,
    faces: Array,
    mat: UsdShade.Material,
    normals: Array | None = None,
    st: Array | None = None,
) -> UsdGeom.Mesh:
    m = UsdGeom.Mesh.Define(stage, path)
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, dtype=np.float32)))
    faces_list = [list(map(int, f)) for f in faces]
    m.CreateFaceVertexCountsAttr([len(f) for f in faces_list])
    m.CreateFaceVertexIndicesAttr([i for f in faces_list for i in f])
    m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    m.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    if normals is not None:
        m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(normals, dtype=np.float32)))
        m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    if st is not None:
        primvar = UsdGeom.PrimvarsAPI(m).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
        )
        primvar.Set(Vt.Vec2fArray.FromNumpy(np.asarray(st, dtype=np.float32)))
    extent = UsdGeom.PointBased.ComputeExtent(m.GetPointsAttr().Get())
    m.CreateExtentAttr(extent)
    UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(mat)
    return m


ORIGIN = (0.0, 0.0, 0.0)
UP = (0.0, 1.0, 0.0)


def look_at(
    eye: Array, target: tuple[float, float, float] = ORIGIN, up: tuple[float, float, float] = UP
) -> Gf.Matrix4d:
    """USD (row-vector) camera-to-world matrix of a camera at ``eye`` looking at ``target``."""
    back = eye - np.asarray(target)
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3], m[3, :3] = right, true_up, back, eye
    return Gf.Matrix4d(m.tolist())


def environment(
    stage: Usd.Stage, ground_y: float, eye: tuple[float, float, float], fov_deg: float = 30.0
) -> None:
    UsdGeom.Xform.Define(stage, "/Scene/Environment")
    ground = material(stage, "/Scene/Environment/Looks/Ground", (0.55, 0.55, 0.52), roughness=0.8)
    size = 12.0
    quad = np.array(
        [
            [-size, ground_y, -size],
            [-size, ground_y, size],
            [size, ground_y, size],
            [size, ground_y, -size],
        ]
    )
    mesh(
        stage,
        "/Scene/Environment/Ground",
        quad,
        np.array([[0, 1, 2, 3]]),
        ground,
        normals=np.tile([0.0, 1.0, 0.0], (4, 1)),
    )
    camera = UsdGeom.Camera.Define(stage, "/Scene/Environment/Camera")
    camera.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    aperture = 24.0  # mm, square frame
    camera.CreateHorizontalApertureAttr(aperture)
    camera.CreateVerticalApertureAttr(aperture)
    camera.CreateFocalLengthAttr(aperture / (2 * math.tan(math.radians(fov_deg) / 2)))
    camera.CreateClippingRangeAttr(Gf.Vec2f(0.05, 100.0))
    camera.AddTransformOp().Set(look_at(np.array(eye, dtype=float)))
    key = UsdLux.DistantLight.Define(stage, "/Scene/Environment/Key")
    key.CreateIntensityAttr(2.0)
    key.CreateAngleAttr(2.0)
    key.AddTransformOp().Set(look_at(np.array([2.0, 4.0, 3.0])))
    fill = UsdLux.SphereLight.Define(stage, "/Scene/Environment/Fill")
    fill.CreateIntensityAttr(3.0)
    fill.CreateRadiusAttr(0.5)
    fill.CreateColorAttr(Gf.Vec3f(0.85, 0.9, 1.0))
    fill.AddTranslateOp().Set(Gf.Vec3d(-3.0, 1.5, 2.0))
    sky = UsdLux.DomeLight.Define(stage, "/Scene/Environment/Sky")
    sky.CreateIntensityAttr(0.35)
    sky.CreateColorAttr(Gf.Vec3f(0.8, 0.87, 1.0))


def new_scene(name: str, description: str) -> Usd.Stage:
    folder = HERE / name
    folder.mkdir(exist_ok=True)
    stage = Usd.Stage.CreateNew(str(folder / f"{name}.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Scene")
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root).SetKind(Kind.Tokens.assembly)
    model = UsdGeom.Xform.Define(stage, "/Scene/Model")
    Usd.ModelAPI(model).SetKind(Kind.Tokens.component)
    stage.GetRootLayer().customLayerData = {"arcball": {"description": description}}
    stage.GetRootLayer().documentation = (
        f"arcball-render scene '{name}', written by scenes/make_scenes.py"
    )
    return stage


# --- the scenes -----------------------------------------------------------------------------


def gnomon() -> Usd.Stage:
    stage = new_scene(
        "gnomon", "Three arrows along X (red), Y (green) and Z (blue) from a small sphere"
    )
    colors = [(0.8, 0.06, 0.05), (0.07, 0.6, 0.1), (0.05, 0.15, 0.85)]
    for axis, (name, color) in enumerate(zip("XYZ", colors, strict=True)):
        look = material(stage, f"/Scene/Model/Looks/{name}", color, roughness=0.35)
        points, faces = arrow(axis, length=0.9, shaft=0.035, head=0.08)
        mesh(stage, f"/Scene/Model/Arrow{name}", points, faces, look)
    hub = material(stage, "/Scene/Model/Looks/Hub", (0.85, 0.85, 0.82), roughness=0.3)
    points, faces, normals, _ = uv_sphere(0.11, 12, 24)
    mesh(stage, "/Scene/Model/Hub", points, faces, hub, normals=normals)
    environment(stage, ground_y=-1.0, eye=(2.6, 1.9, 3.6))
    return stage


def die() -> Usd.Stage:
    stage = new_scene(
        "die", "A die with pips: 1 on +Z, 2 on +Y, 3 on +X; opposite faces sum to seven"
    )
    body = material(stage, "/Scene/Model/Looks/Ivory", (0.9, 0.86, 0.76), roughness=0.35)
    pip_look = material(stage, "/Scene/Model/Looks/Pip", (0.05, 0.05, 0.06), roughness=0.5)
    h = 0.5
    cube = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    quads = np.array(
        [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    )
    mesh(stage, "/Scene/Model/Body", cube, quads, body)
    layouts = {
        1: [(0, 0)],
        2: [(-1, -1), (1, 1)],
        3: [(-1, -1), (0, 0), (1, 1)],
        4: [(-1, -1), (-1, 1), (1, -1), (1, 1)],
        5: [(-1, -1), (-1, 1), (0, 0), (1, -1), (1, 1)],
        6: [(-1, -1), (-1, 0), (-1, 1), (1, -1), (1, 0), (1, 1)],
    }
    # face value → (outward normal, in-face u, in-face v), right-handed so discs face outward
    faces = {
        1: ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
        6: ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
        2: ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
        5: ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
        3: ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
        4: ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    }
    sides, r, spacing = 20, 0.075, 0.25
    a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    points, polys = [], []
    for value, (n, u, v) in faces.items():
        n, u, v = (np.array(x, dtype=float) for x in (n, u, v))
        for du, dv in layouts[value]:
            centre = (h + 0.002) * n + spacing * (du * u + dv * v)
            start = len(points)
            points += list(centre + r * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v))
            polys.append(list(range(start, start + sides)))
    mesh(stage, "/Scene/Model/Pips", np.array(points), np.array(polys, dtype=object), pip_look)
    environment(stage, ground_y=-0.95, eye=(2.2, 1.8, 3.0))
    return stage


def knot() -> Usd.Stage:
    stage = new_scene("knot", "A (2, 3) torus knot tube: asymmetric, glossy, for path-traced light")
    look = material(
        stage, "/Scene/Model/Looks/Copper", (0.9, 0.45, 0.25), roughness=0.25, metallic=0.8
    )
    s = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    p, q = 2, 3
    radius = 0.45 + 0.18 * np.cos(q * s)
    path = np.stack(
        [radius * np.cos(p * s), 0.18 * np.sin(q * s) + 0.06 * np.sin(s), radius * np.sin(p * s)],
        axis=1,
    )
    points, faces, normals = tube(path, 0.09, 16, closed=True)
    mesh(stage, "/Scene/Model/Knot", points, faces, look, normals=normals)
    environment(stage, ground_y=-0.9, eye=(2.0, 1.6, 2.8))
    return stage


def write_png(path: Path, rgb: Array) -> None:
    """A plain 8-bit RGB PNG: the scenes need one texture and no image library for it."""
    height, width, _ = rgb.shape
    raw = b"".join(b"\x00" + row.tobytes() for row in rgb.astype(np.uint8))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 9))
        + chunk(b"IEND", b"")
    )


def globe_texture(width: int = 512, height: int = 256) -> Array:
    """Latitude bands, a graticule every 30°, a red prime meridian and a yellow equator."""
    lon = (np.arange(width) + 0.5) / width * 360.0
    lat = 90.0 - (np.arange(height) + 0.5) / height * 180.0
    lon_g, lat_g = np.meshgrid(lon, lat)
    ocean = np.array([30, 80, 160])
    land = np.array([70, 140, 70])
    ice = np.array([235, 240, 245])
    blobs = np.sin(np.radians(lon_g) * 3) * np.cos(np.radians(lat_g) * 2) + 0.5 * np.sin(
        np.radians(lon_g) * 7 + 1
    )
    img = np.where((blobs > 0.55)[..., None], land, ocean)
    img = np.where((np.abs(lat_g) > 72)[..., None], ice, img)
    near = lambda values, step, width_deg: np.abs((values + step / 2) % step - step / 2) < width_deg  # noqa: E731
    img = np.where(
        (near(lon_g, 30, 0.8) | near(lat_g, 30, 0.8))[..., None], np.array([220, 220, 220]), img
    )
    img = np.where((np.abs(lat_g) < 1.2)[..., None], np.array([240, 200, 40]), img)
    img = np.where(((lon_g < 1.6) | (lon_g > 358.4))[..., None], np.array([210, 30, 30]), img)
    return img


def globe() -> Usd.Stage:
    stage = new_scene(
        "globe", "A textured globe: graticule, red prime meridian facing +Z, yellow equator"
    )
    texture = HERE / "globe" / "globe.png"
    write_png(texture, globe_texture())
    look = material(
        stage, "/Scene/Model/Looks/Earth", (1, 1, 1), roughness=0.6, texture="./globe.png"
    )
    points, faces, normals, st = uv_sphere(0.6, 48, 96)
    mesh(stage, "/Scene/Model/Earth", points, faces, look, normals=normals, st=st)
    environment(stage, ground_y=-0.85, eye=(0.9, 1.0, 3.3))
    return stage


def granite_texture(width: int = 512, height: int = 256, seed: int = 7) -> Array:
    """Mottled stone with pebbles: value noise over four octaves, and some fifteen hundred
    pebbles of their own colours, a few pixels to a dozen across once rendered, so that every
    patch is unlike its neighbours (what feature matching needs)."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:height, 0:width] / np.array([height, width])[:, None, None]
    tone = np.zeros((height, width))
    for octave in range(4):
        cells = 3 * 2**octave
        grid = rng.random((cells + 1, 2 * cells + 1))
        grid[:, -1] = grid[:, 0]  # wraps in longitude
        y, x = rows * cells, cols * 2 * cells
        y0, x0 = y.astype(int), x.astype(int)
        fy, fx = (y - y0) ** 2 * (3 - 2 * (y - y0)), (x - x0) ** 2 * (3 - 2 * (x - x0))
        top = grid[y0, x0] * (1 - fx) + grid[y0, x0 + 1] * fx
        bottom = grid[y0 + 1, x0] * (1 - fx) + grid[y0 + 1, x0 + 1] * fx
        tone += (top * (1 - fy) + bottom * fy) / 1.6**octave
    tone = (tone - tone.min()) / np.ptp(tone)
    warm, cool = np.array([190, 130, 90]), np.array([70, 95, 130])
    img = warm * tone[..., None] + cool * (1 - tone[..., None])
    pixels_y, pixels_x = np.mgrid[0:height, 0:width]
    for _ in range(1500):
        # Uniform over the sphere, round on it: wider in longitude toward the poles.
        cy = np.degrees(np.arccos(rng.uniform(-0.97, 0.97))) / 180.0 * height
        cx, r = rng.uniform(0, width), rng.uniform(1.5, 4.0)
        stretch = 1.0 / max(np.sin(np.pi * cy / height), 0.2)
        dx = np.minimum(np.abs(pixels_x - cx), width - np.abs(pixels_x - cx)) / stretch
        inside = (pixels_y - cy) ** 2 + dx**2 < r * r
        img[inside] = rng.integers(20, 245, 3)
    return np.clip(img, 0, 255)


def boulder() -> Usd.Stage:
    stage = new_scene(
        "boulder",
        "A speckled granite boulder, lumpy and richly textured: views of it register in "
        "structure from motion",
    )
    texture = HERE / "boulder" / "granite.png"
    write_png(texture, granite_texture())
    look = material(stage, "/Scene/Model/Looks/Granite", (1, 1, 1), roughness=0.85,
                    texture="./granite.png")  # fmt: skip
    points, faces, _, st = uv_sphere(1.0, 32, 64)
    rng = np.random.default_rng(3)
    lumps = rng.normal(size=(6, 3))
    lumps /= np.linalg.norm(lumps, axis=1, keepdims=True)
    bumps = np.exp(4.0 * (points @ lumps.T - 1.0)) @ rng.uniform(0.08, 0.18, 6)
    lumpy = points * (0.5 * (1.0 + bumps))[:, None] * np.array([1.0, 0.8, 0.9])
    mesh(stage, "/Scene/Model/Boulder", lumpy, faces, look, st=st)
    environment(stage, ground_y=-0.55, eye=(0.9, 1.0, 3.3))
    return stage


def sky(kind: str, width: int = 128, height: int = 64) -> Array:
    """A latitude–longitude sky, linear RGB: ``studio`` (a soft top light and two softboxes
    over a grey floor) or ``sunset`` (a warm horizon, a blue zenith and a low sun)."""
    lon = (np.arange(width) + 0.5) / width * 2 * np.pi
    lat = np.pi / 2 - (np.arange(height) + 0.5) / height * np.pi
    lon_g, lat_g = np.meshgrid(lon, lat)
    up = np.sin(lat_g)[..., None]
    if kind == "studio":
        img = 0.25 + 0.5 * np.clip(up, 0, 1) ** 2 * np.ones(3)
        img = np.where(up < 0, 0.12, img)
        for centre in (0.8, 3.9):
            box = (np.abs(np.angle(np.exp(1j * (lon_g - centre)))) < 0.35) & (
                np.abs(lat_g - 0.5) < 0.3
            )
            img = np.where(box[..., None], 4.0, img)
        return img * np.ones((1, 1, 3))
    zenith, horizon = np.array([0.3, 0.35, 0.55]), np.array([1.6, 0.75, 0.3])
    blend = np.clip(up, 0, 1) ** 0.5
    img = horizon * (1 - blend) + zenith * blend
    img = np.where(up < 0, np.array([0.08, 0.06, 0.05]), img)
    sun = np.arccos(
        np.clip(
            np.cos(lat_g) * np.cos(0.08) * np.cos(lon_g - 1.2) + np.sin(lat_g) * np.sin(0.08), -1, 1
        )
    )
    return np.where((sun < 0.05)[..., None], np.array([80.0, 50.0, 25.0]), img)


def write_skies() -> None:
    import OpenImageIO as oiio

    folder = HERE / "skies"
    folder.mkdir(exist_ok=True)
    for kind in ("studio", "sunset"):
        pixels = sky(kind).astype(np.float32)
        spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.HALF)
        spec.attribute("compression", "zip")
        out = oiio.ImageOutput.create(str(folder / f"{kind}.exr"))
        out.open(str(folder / f"{kind}.exr"), spec)
        out.write_image(pixels)
        out.close()


SCENES: dict[str, Callable[[], Usd.Stage]] = {
    "gnomon": gnomon,
    "die": die,
    "knot": knot,
    "globe": globe,
    "boulder": boulder,
}


def main() -> None:
    write_skies()
    for build in SCENES.values():
        stage = build()  # the stage must outlive the save: it owns the layer
        stage.GetRootLayer().Save()


if __name__ == "__main__":
    main()
