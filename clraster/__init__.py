"""clraster: an OpenCL tiled rasterizer with flat, Gouraud and Phong shading."""

from importlib.metadata import PackageNotFoundError, version

from .context import Context, list_devices
from .frame.interpolate import interpolate
from .frame.raster import Fragments, rasterize
from .frame.render import Batch, Frame, render, render_batch
from .frame.sample import sample
from .frame.variant import VariantKey
from .options import RenderOptions
from .scene import meshes, textures
from .scene.gltf import load_gltf
from .scene.mapping import Mapping
from .scene.meshes import MeshData, load_mesh
from .scene.model import Camera, Light, Material, Mesh, Scene
from .scene.normals import VertexNormals, vertex_normals
from .scene.textures import Texture
from .scene.toml import load_scene

try:
    __version__ = version("clraster")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "unknown"

__all__ = [
    "Batch", "Camera", "Context", "Fragments", "Frame", "Light", "Mapping", "Material", "Mesh",
    "MeshData", "RenderOptions", "Scene", "Texture", "VariantKey", "VertexNormals", "interpolate",
    "list_devices", "load_gltf", "load_mesh", "load_scene", "meshes", "rasterize", "render",
    "render_batch", "sample", "textures", "vertex_normals",
]
