"""A :class:`Character`'s skinned meshes and materials authored in a USD stage, with pxr's APIs.

Each mesh becomes a UsdGeomMesh under the SkelRoot (a static one where it stands), bound to the Skeleton (UsdSkelBindingAPI:
joint indices and weights as constant-size vertex primvars, an identity geomBindTransform, the
Skeleton's bindTransforms the character's bind matrices), with normals and ``st`` UVs. Each
material becomes a UsdPreviewSurface network: base colour, metallic, roughness, emissive and
opacity, each from its texture (UsdUVTexture, scaled by the factor) where there is one, and the
normal map; the images are written into ``texture_dir`` and referenced relative to the layer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tweenkit.formats.character import (
    Character,
    Material,
    SkinnedMesh,
    Texture,
    fan_triangles,
    flip_v,
    mime_of,
    normalised,
    placed,
    placed_normals,
)


def author_character(stage, character: Character, root: str, skeleton_path, texture_dir: Path, texture_ref: str) -> None:
    from pxr import Tf, UsdShade

    names: set[str] = set()
    materials = [
        _material(stage, f"{root}/Materials/{_unique(Tf.MakeValidIdentifier(m.name), names)}", m, texture_dir, texture_ref)
        for m in character.materials
    ]
    for mesh in character.meshes:
        prim = _author_mesh(stage, f"{root}/{_unique(Tf.MakeValidIdentifier(mesh.name), names)}", mesh, skeleton_path)
        if mesh.material is not None:
            UsdShade.MaterialBindingAPI.Apply(prim).Bind(materials[mesh.material])


def _unique(name: str, taken: set[str]) -> str:
    out, k = name, 1
    while out in taken:
        out, k = f"{name}_{k}", k + 1
    taken.add(out)
    return out


def _author_mesh(stage, path: str, mesh: SkinnedMesh, skeleton_path):
    from pxr import Gf, Sdf, UsdGeom, UsdSkel, Vt

    geom = UsdGeom.Mesh.Define(stage, path)
    points = mesh.points.astype(np.float32)
    geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    geom.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*points.min(axis=0).tolist()), Gf.Vec3f(*points.max(axis=0).tolist())]))
    geom.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.faces), 3, dtype=np.int32)))
    geom.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.faces.reshape(-1).astype(np.int32)))
    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if mesh.normals is not None:
        geom.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(mesh.normals.astype(np.float32)))
        geom.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    if mesh.uvs is not None:
        st = UsdGeom.PrimvarsAPI(geom).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        flipped = flip_v(mesh.uvs).astype(np.float32)  # glTF's v runs down
        st.Set(Vt.Vec2fArray.FromNumpy(flipped))
    if mesh.static:  # placed in the SkelRoot's space, bound to nothing
        return geom.GetPrim()
    binding = UsdSkel.BindingAPI.Apply(geom.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton_path])
    k = mesh.joints.shape[1]
    binding.CreateJointIndicesPrimvar(False, k).Set(Vt.IntArray.FromNumpy(mesh.joints.reshape(-1).astype(np.int32)))
    binding.CreateJointWeightsPrimvar(False, k).Set(Vt.FloatArray.FromNumpy(mesh.weights.reshape(-1).astype(np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    return geom.GetPrim()


def _material(stage, path: str, m: Material, texture_dir: Path, texture_ref: str):
    from pxr import Sdf, UsdShade

    material = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    surface.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    reader = None

    def texture(slot: str, scale, raw: bool = False, bias=(0.0, 0.0, 0.0, 0.0)):
        nonlocal reader
        tex = m.textures.get(slot)
        if tex is None:
            return None
        if reader is None:
            reader = UsdShade.Shader.Define(stage, f"{path}/uv")
            reader.CreateIdAttr("UsdPrimvarReader_float2")
            reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
            reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
        texture_dir.mkdir(parents=True, exist_ok=True)
        (texture_dir / tex.name).write_bytes(tex.data)
        shader = UsdShade.Shader.Define(stage, f"{path}/{slot}")
        shader.CreateIdAttr("UsdUVTexture")
        shader.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(f"{texture_ref}/{tex.name}")
        shader.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
        shader.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
        shader.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
        shader.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("raw" if raw else "sRGB")
        shader.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(tuple(float(v) for v in scale))
        shader.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(tuple(float(v) for v in bias))
        return shader

    def connect(name: str, kind, shader, output: str, out_kind) -> None:
        surface.CreateInput(name, kind).ConnectToSource(shader.ConnectableAPI(), output)
        shader.CreateOutput(output, out_kind)

    colour = texture("base_color", m.base_color)
    if colour is not None:
        connect("diffuseColor", Sdf.ValueTypeNames.Color3f, colour, "rgb", Sdf.ValueTypeNames.Float3)
    else:
        surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(tuple(m.base_color[:3]))
    if m.alpha_mode != "OPAQUE":
        if colour is not None:
            connect("opacity", Sdf.ValueTypeNames.Float, colour, "a", Sdf.ValueTypeNames.Float)
        else:
            surface.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(m.base_color[3]))
        if m.alpha_mode == "MASK":
            surface.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(float(m.alpha_cutoff))
    mr = texture("metallic_roughness", (1.0, m.roughness, m.metallic, 1.0), raw=True)
    if mr is not None:
        connect("roughness", Sdf.ValueTypeNames.Float, mr, "g", Sdf.ValueTypeNames.Float)
        connect("metallic", Sdf.ValueTypeNames.Float, mr, "b", Sdf.ValueTypeNames.Float)
    else:
        surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(m.roughness))
        surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(float(m.metallic))
    normal = texture("normal", (2.0, 2.0, 2.0, 1.0), raw=True, bias=(-1.0, -1.0, -1.0, 0.0))
    if normal is not None:
        connect("normal", Sdf.ValueTypeNames.Normal3f, normal, "rgb", Sdf.ValueTypeNames.Float3)
    glow = texture("emissive", (*m.emissive, 1.0))
    if glow is not None:
        connect("emissiveColor", Sdf.ValueTypeNames.Color3f, glow, "rgb", Sdf.ValueTypeNames.Float3)
    else:
        surface.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(tuple(m.emissive))
    return material


# --- reading --------------------------------------------------------------------------------


def read_character(path: Path, skeleton_path: str, joints: list[str], clip_frame0: np.ndarray, to_clip: np.ndarray, code: float):
    """The meshes a Skeleton skins in the stage at ``path``, as a :class:`Character` in the clip's space.

    ``joints``: the Skeleton's joint order (the clip's); ``clip_frame0``: (J, 4, 4) the clip's joint
    world matrices at the first sample, time code ``code``; ``to_clip``: the 4x4 taking skeleton space
    to the clip's (the stage's up axis and units). None when no mesh is bound to it."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton_path))
    root = UsdSkel.Root.Find(skel.GetPrim())
    if not root:
        return None
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    binding = next(
        (b for b in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate) if b.GetSkeleton().GetPrim() == skel.GetPrim()),
        None,
    )
    if binding is None or not binding.GetSkinningTargets():
        return None
    query = cache.GetSkelQuery(skel)
    world = np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(code)), dtype=np.float64).transpose(0, 2, 1)
    binds = np.array(skel.GetBindTransformsAttr().Get(), dtype=np.float64).transpose(0, 2, 1)
    back = np.linalg.inv(to_clip)
    bind = np.stack(
        [
            np.linalg.inv(np.linalg.inv(clip_frame0[j]) @ to_clip @ world[j] @ np.linalg.inv(binds[j]) @ back)
            for j in range(len(joints))
        ]
    )
    index = {name: j for j, name in enumerate(joints)}
    meshes, materials, dropped, seen = [], [], [], {}
    for target in binding.GetSkinningTargets():
        mesh, why = _skinned_mesh(target, index, to_clip, code)
        if mesh is None:
            dropped.append(f"mesh {target.GetPrim().GetName()} ({why})")
            continue
        _add_material(mesh, target.GetPrim(), path, materials, seen)
        meshes.append(mesh)
    bound = {t.GetPrim().GetPath() for t in binding.GetSkinningTargets()}
    skel_to_world = np.array(
        UsdGeom.Xformable(skel.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode(code)), dtype=np.float64
    ).T
    for prim in Usd.PrimRange(root.GetPrim()):
        if prim.IsA(UsdGeom.Mesh) and prim.GetPath() not in bound:  # a static mesh beside the skeleton
            mesh_to_world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(code)), dtype=np.float64).T
            mesh, why = _read_mesh(UsdGeom.Mesh(prim), to_clip @ np.linalg.inv(skel_to_world) @ mesh_to_world, code, None)
            if mesh is None:
                dropped.append(f"mesh {prim.GetName()} ({why})")
                continue
            _add_material(mesh, prim, path, materials, seen)
            meshes.append(mesh)
    for mesh in list(meshes):
        why = mesh.problem(len(joints))
        if why:
            meshes.remove(mesh)
            dropped.append(f"mesh {mesh.name} ({why})")
    return Character(meshes, bind, materials, dropped) if meshes or dropped else None


def _add_material(mesh: SkinnedMesh, prim, path: Path, materials: list, seen: dict) -> None:
    material = _bound_material(prim, path)
    if material is not None:
        if material.name not in seen:
            seen[material.name] = len(materials)
            materials.append(material)
        mesh.material = seen[material.name]


def _skinned_mesh(target, index: dict[str, int], to_clip: np.ndarray, code: float):
    """A mesh a Skeleton skins: its influences (in the Skeleton's joint order) and its points at the
    bind pose (geomBindTransform), in the clip's space."""
    from pxr import Usd, UsdGeom

    geom, time = UsdGeom.Mesh(target.GetPrim()), Usd.TimeCode(code)
    if not geom:
        return None, "not a mesh"
    influences = target.ComputeJointInfluences(time)
    if not influences:
        return None, "no joint influences"
    k = target.GetNumInfluencesPerComponent()
    joint_ix = np.array(influences[0], dtype=np.int64).reshape(-1, k)
    weights = np.array(influences[1], dtype=np.float64).reshape(-1, k)
    if target.IsRigidlyDeformed():
        count = len(geom.GetPointsAttr().Get(time) or [])
        joint_ix, weights = np.repeat(joint_ix, count, axis=0), np.repeat(weights, count, axis=0)
    order = target.GetJointOrder()
    if order:  # the mesh's own skel:joints: its indices into that list
        mapping = np.array([index.get(str(j), 0) for j in order], dtype=np.int64)
        joint_ix = mapping[np.clip(joint_ix, 0, len(mapping) - 1)]
    geom_bind = np.array(target.GetGeomBindTransform(time), dtype=np.float64).T
    return _read_mesh(geom, to_clip @ geom_bind, code, (joint_ix, weights))


def _read_mesh(geom, where: np.ndarray, code: float, influences: tuple[np.ndarray, np.ndarray] | None):
    """A UsdGeomMesh as a SkinnedMesh: points placed by ``where``, polygons as triangles, and one vertex
    per face corner where its normals or UVs are face-varying. ``influences``: (V, K) joint indices and
    weights, or None for a static mesh."""
    from pxr import Usd

    time = Usd.TimeCode(code)
    points = np.array(geom.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.array(geom.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    corners = np.array(geom.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if not len(points) or not len(counts) or counts.sum() != len(corners):
        return None, "no points or faces"
    joint_ix, weights = (
        influences if influences is not None else (np.zeros((len(points), 0), dtype=np.int64), np.zeros((len(points), 0)))
    )
    if len(joint_ix) != len(points):
        return None, f"{len(joint_ix)} joint influences for {len(points)} points"
    points = placed(points, where)
    normals = _per_vertex(geom, "normals", len(points), len(corners), time)
    normals = None if normals is None else placed_normals(normals, where[:3, :3])
    uvs = _per_vertex(geom, "st", len(points), len(corners), time)
    uvs = None if uvs is None else flip_v(uvs)  # to glTF's convention, v down
    if any(a is not None and len(a) == len(corners) != len(points) for a in (normals, uvs)):  # one vertex per corner
        points, joint_ix, weights = points[corners], joint_ix[corners], weights[corners]
        normals = normals if normals is None or len(normals) == len(corners) else normals[corners]
        uvs = uvs if uvs is None or len(uvs) == len(corners) else uvs[corners]
        corners = np.arange(len(corners))
    weights = normalised(weights) if weights.shape[1] else weights
    return SkinnedMesh(geom.GetPrim().GetName(), points, fan_triangles(counts, corners), joint_ix, weights, normals, uvs), None


def _per_vertex(geom, name: str, vertices: int, corners: int, time):
    """A primvar (``normals``: the mesh's own attribute where no primvar) flattened, with one value
    per vertex or per face corner; None where it has another interpolation."""
    from pxr import UsdGeom

    primvar = UsdGeom.PrimvarsAPI(geom).GetPrimvar(name)
    if primvar and primvar.HasValue():
        values = primvar.ComputeFlattened(time)
    elif name == "normals" and geom.GetNormalsAttr().HasValue():
        values = geom.GetNormalsAttr().Get(time)
    else:
        return None
    out = np.array(values, dtype=np.float64)
    return out if out.ndim == 2 and len(out) in (vertices, corners) else None


def _bound_material(prim, path: Path) -> Material | None:
    """The UsdPreviewSurface a mesh is bound to, as a :class:`Material` (textures read from the package or beside it)."""
    from pxr import Usd, UsdShade

    material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
    if not material:
        return None
    out = Material(material.GetPrim().GetName(), metallic=0.0, roughness=0.5)
    surface = next(
        (
            UsdShade.Shader(p)
            for p in Usd.PrimRange(material.GetPrim())
            if UsdShade.Shader(p) and UsdShade.Shader(p).GetIdAttr().Get() == "UsdPreviewSurface"
        ),
        None,
    )
    if surface is None:
        return out
    for name, slot in (
        ("diffuseColor", "base_color"),
        ("metallic", None),
        ("roughness", None),
        ("emissiveColor", "emissive"),
        ("normal", "normal"),
        ("opacity", None),
    ):
        value, texture = _input(surface.GetInput(name), path)
        if texture is not None and slot:
            out.textures[slot] = texture
        elif value is not None:
            if name == "diffuseColor":
                out.base_color = (*map(float, value), out.base_color[3])
            elif name == "emissiveColor":
                out.emissive = tuple(map(float, value))
            elif name == "opacity" and float(value) < 1.0:
                out.base_color, out.alpha_mode = (*out.base_color[:3], float(value)), "BLEND"
            elif name in ("metallic", "roughness"):
                setattr(out, name, float(value))
    return out


def _input(shader_input, path: Path):
    """(value, None) of an unconnected input, or (None, Texture) of one a UsdUVTexture feeds."""
    if not shader_input:
        return None, None
    source = shader_input.GetConnectedSource()
    if not source:
        return shader_input.Get(), None
    from pxr import UsdShade

    texture_shader = UsdShade.Shader(source[0].GetPrim())
    file_input = texture_shader.GetInput("file") if texture_shader else None
    asset = file_input.Get() if file_input else None
    if asset is None:
        return None, None
    data = _asset_bytes(asset.resolvedPath or "", path)
    if data is None:
        return None, None
    name = Path(str(asset.path)).name
    return None, Texture(name, data, mime_of(name))


def _asset_bytes(resolved: str, path: Path) -> bytes | None:
    """An asset's bytes: a file, or a member of a .usdz package (``package.usdz[member]``)."""
    import zipfile

    if "[" in resolved and resolved.endswith("]"):
        package, member = resolved[:-1].split("[", 1)
        try:
            with zipfile.ZipFile(package) as z:
                return z.read(member)
        except (OSError, KeyError, zipfile.BadZipFile):
            return None
    file = Path(resolved)
    return file.read_bytes() if resolved and file.is_file() else None
