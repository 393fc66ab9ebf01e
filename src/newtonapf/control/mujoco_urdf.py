"""A URDF made ready for MuJoCo: its collision meshes resolved, or replaced by capsules.

MuJoCo reads URDF itself, but not ``package://`` paths, and only some mesh formats
(STL, OBJ, MSH). :func:`prepare_urdf` rewrites the file's text before MuJoCo parses it:

- ``<visual>`` elements are dropped (the physics check renders nothing, and a visual
  mesh MuJoCo cannot read must not stop the run);
- each collision mesh is resolved as pinocchio resolves it (``package://pkg/rest``
  under the robot's ``package_dirs``, then ``ROS_PACKAGE_PATH``; a relative path from
  the URDF's folder) and handed to MuJoCo as an in-memory asset, so nothing is
  downloaded and no path is rewritten on disk;
- a collision mesh MuJoCo cannot load (missing, or a format it has no decoder for) is
  removed, and the caller puts the capsule newtonapf itself uses for that geometry in
  its place (:class:`Fallback`): the arm then collides in MuJoCo as it does in the
  controller's own check, not not at all.

Cylinders, boxes and spheres are left as they are: MuJoCo collides them exactly (a
cylinder lies inside the capsule newtonapf reads from it).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

try:  # MuJoCo is the optional ``physics`` extra.
    import mujoco
except ImportError as exc:  # pragma: no cover - exercised in a subprocess without it
    raise ImportError(
        "newtonapf's MuJoCo plant needs mujoco: pip install 'newtonapf[physics]'"
    ) from exc

__all__ = ["MESH_FORMATS", "Fallback", "PreparedUrdf", "prepare_urdf", "resolve_mesh"]

MESH_FORMATS = (".stl", ".obj", ".msh")
"""Mesh file suffixes MuJoCo decodes (compared in lower case)."""


@dataclass(frozen=True)
class Fallback:
    """A collision mesh MuJoCo could not load, to be replaced by newtonapf's capsule.

    Attributes:
        link: The URDF link that carried it.
        index: Its rank among the link's ``<collision>`` elements (pinocchio names the
            geometry ``f"{link}_{index}"``).
        filename: The mesh's ``filename`` as the URDF writes it.
        cause: Why it could not load, one line.
    """

    link: str
    index: int
    filename: str
    cause: str

    @property
    def geometry(self) -> str:
        """The name of the robot's capsule for it (``robot.link_names``)."""
        return f"{self.link}_{self.index}"


@dataclass(frozen=True)
class PreparedUrdf:
    """A URDF's text for :func:`mujoco.MjSpec.from_string`, with its mesh assets.

    Attributes:
        xml: The rewritten URDF.
        assets: Mesh asset name -> file bytes.
        meshes: (link, index) of each collision mesh MuJoCo loads.
        fallbacks: The collision meshes replaced by capsules.
    """

    xml: str
    assets: dict[str, bytes]
    meshes: tuple[tuple[str, int], ...]
    fallbacks: tuple[Fallback, ...]


def resolve_mesh(filename: str, urdf_dir: str, package_dirs: Sequence[str]) -> Path | None:
    """The file a URDF mesh ``filename`` names, or None when none exists.

    Args:
        filename: ``package://pkg/rest``, ``file:///abs``, an absolute or a relative path.
        urdf_dir: The URDF's folder (relative paths start there).
        package_dirs: Folders holding packages (``dir/pkg/rest``), or packages themselves
            (``dir/rest`` when ``dir`` is named ``pkg``); ``ROS_PACKAGE_PATH`` is searched
            after them.
    """
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://"):].partition("/")
        roots = [*package_dirs, *filter(None, os.environ.get("ROS_PACKAGE_PATH", "")
                                          .split(os.pathsep))]
        for root in roots:
            for cand in (Path(root) / pkg / rest,
                         Path(root) / rest if Path(root).name == pkg else None):
                if cand is not None and cand.is_file():
                    return cand
        return None
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    path = Path(filename)
    path = path if path.is_absolute() else Path(urdf_dir) / path
    return path if path.is_file() else None


def _mujoco_loads(name: str, data: bytes) -> str | None:
    """None when MuJoCo compiles a mesh from ``data``, else its error's first line."""
    spec = mujoco.MjSpec()
    spec.assets = {name: data}
    spec.add_mesh(name="m", file=name)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="m")
    try:
        spec.compile()
    except Exception as e:  # MuJoCo raises ValueError; any failure means "cannot load"
        return (str(e).strip().splitlines() or [type(e).__name__])[0]
    return None


def prepare_urdf(path: str, package_dirs: Sequence[str] = ()) -> PreparedUrdf:
    """The URDF at ``path`` rewritten for MuJoCo (see the module's docstring).

    Args:
        path: The URDF file.
        package_dirs: Where ``package://`` meshes are (the robot's ``package_dirs``).

    Returns:
        The rewritten text, its assets, and which collision meshes fell back to capsules.

    Raises:
        ET.ParseError: When the file is not XML (the robot loader has read it already,
            so this does not happen for a loaded robot).
    """
    tree = ET.parse(path)
    root = tree.getroot()
    urdf_dir = os.path.dirname(os.path.abspath(path))
    assets: dict[str, bytes] = {}
    meshes: list[tuple[str, int]] = []
    fallbacks: list[Fallback] = []
    names: set[str] = set()
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        name = link.get("name", "")
        for index, collision in enumerate(link.findall("collision")):
            # MuJoCo names each geom after its collision element; the plant pairs geoms
            # by name, so each needs a unique one (pinocchio's, when the URDF has none).
            if not collision.get("name") or collision.get("name") in names:
                collision.set("name", f"{name}_{index}")
            names.add(collision.get("name", ""))
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue
            filename = mesh.get("filename", "")
            file = resolve_mesh(filename, urdf_dir, package_dirs)
            cause: str | None
            if file is None:
                cause = "file not found"
            elif file.suffix.lower() not in MESH_FORMATS:
                cause = f"MuJoCo decodes {', '.join(MESH_FORMATS)}, not {file.suffix}"
            else:
                asset = f"newtonapf_mesh_{len(assets)}{file.suffix.lower()}"
                data = file.read_bytes()
                cause = _mujoco_loads(asset, data)
                if cause is None:
                    assets[asset] = data
                    mesh.set("filename", asset)
                    meshes.append((name, index))
                    continue
            link.remove(collision)
            fallbacks.append(Fallback(name, index, filename, cause))
    return PreparedUrdf(ET.tostring(root, encoding="unicode"), assets, tuple(meshes),
                        tuple(fallbacks))
