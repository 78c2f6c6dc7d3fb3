"""A :class:`Character`'s skinned meshes and materials authored in a USD stage, with pxr's APIs.

Each mesh becomes a UsdGeomMesh under the SkelRoot bound to the Skeleton (UsdSkelBindingAPI:
joint indices and weights as constant-size vertex primvars, an identity geomBindTransform, the
Skeleton's bindTransforms the character's bind matrices), with normals and ``st`` UVs. Each
material becomes a UsdPreviewSurface network: base colour, metallic, roughness, emissive and
opacity, each from its texture (UsdUVTexture, scaled by the factor) where there is one, and the
normal map; the images are written into ``texture_dir`` and referenced relative to the layer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tweenkit.formats.character import Character, Material, SkinnedMesh


def author_character(stage, character: Character, root: str, skeleton_path, texture_dir: Path, texture_ref: str) -> None:
    from pxr import Tf, UsdShade

    names: set[str] = set()
    materials = [
        _material(stage, f"{root}/Materials/{_unique(Tf.MakeValidIdentifier(m.name), names)}", m, texture_dir, texture_ref)
        for m in character.materials
    ]
    for mesh in character.meshes:
        prim = _mesh(stage, f"{root}/{_unique(Tf.MakeValidIdentifier(mesh.name), names)}", mesh, skeleton_path)
        if mesh.material is not None:
            UsdShade.MaterialBindingAPI.Apply(prim).Bind(materials[mesh.material])


def _unique(name: str, taken: set[str]) -> str:
    out, k = name, 1
    while out in taken:
        out, k = f"{name}_{k}", k + 1
    taken.add(out)
    return out


def _mesh(stage, path: str, mesh: SkinnedMesh, skeleton_path):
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
        flipped = np.stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]], axis=1).astype(np.float32)  # glTF's v runs down
        st.Set(Vt.Vec2fArray.FromNumpy(flipped))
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
            reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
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
