"""Resolving ``package://drake_models/...`` URLs, offline or online.

Offline, the folder named by ``BINPICK_DRAKE_MODELS`` stands in for the
package. Online (variable unset), Drake's own remote package download is used.
Either way a failure becomes a ModelError naming the variable and the URL.
"""

from __future__ import annotations

import os
from pathlib import Path

from pydrake.multibody.parsing import PackageMap, Parser

from binpick.errors import ModelError

ENV_VAR = "BINPICK_DRAKE_MODELS"
PACKAGE = "drake_models"

# Files the project reads from drake_models; a folder without them is broken.
REQUIRED_FILES = (
    "package.xml",
    "wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf",
    "iiwa_description/sdf/iiwa7_with_box_collision.sdf",
    "ycb/meshes/003_cracker_box_textured.gltf",
)


def drake_models_folder() -> Path | None:
    """The offline drake_models folder from the environment, validated; None if unset."""
    value = os.environ.get(ENV_VAR)
    if not value:
        return None
    folder = Path(value).expanduser().resolve()
    if not folder.is_dir():
        raise ModelError(
            f"{ENV_VAR}={value!r} is not a folder; expected a copy of the drake_models package "
            f"(see ../shared/drake_models/SOURCE.md), or unset it to download online"
        )
    missing = [f for f in REQUIRED_FILES if not (folder / f).is_file()]
    if missing:
        raise ModelError(
            f"{ENV_VAR}={value!r} is broken: missing {', '.join(missing)} "
            f"(needed for package://{PACKAGE}/{missing[0]})"
        )
    return folder


def configure_package_map(package_map: PackageMap) -> None:
    """Point ``drake_models`` at the offline folder when the variable is set."""
    folder = drake_models_folder()
    if folder is None:
        return
    if package_map.Contains(PACKAGE):
        package_map.Remove(PACKAGE)
    package_map.Add(PACKAGE, str(folder))


def make_parser(plant, scene_graph=None) -> Parser:
    """A Parser whose package map resolves drake_models as configured here."""
    parser = Parser(plant, scene_graph) if scene_graph is not None else Parser(plant)
    configure_package_map(parser.package_map())
    return parser


def resolve_url(url: str) -> Path:
    """The local file for a ``package://`` URL, raising ModelError if unavailable."""
    package_map = PackageMap()
    configure_package_map(package_map)
    try:
        path = Path(package_map.ResolveUrl(url))
    except Exception as e:  # Drake raises RuntimeError for download or lookup failures
        raise ModelError(_failure_message(url, e)) from None
    if not path.is_file():
        raise ModelError(_failure_message(url, FileNotFoundError(str(path))))
    return path


def _failure_message(url: str, error: Exception) -> str:
    first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    if os.environ.get(ENV_VAR):
        return (
            f"cannot resolve {url} from {ENV_VAR}={os.environ[ENV_VAR]!r}: {first_line}"
        )
    return (
        f"cannot resolve {url}: Drake's online download of {PACKAGE} failed ({first_line}). "
        f"Offline, set {ENV_VAR} to a local copy of the drake_models package"
    )
