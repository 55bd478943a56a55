"""The user's object library: meshes imported with ``binpick objects add``.

A folder (``BINPICK_OBJECTS``, default ``~/.local/share/binpick/objects``)
with one sub-folder per object (``object.yaml``: the ObjectSpec, its mesh
files named relative to the folder; the visual mesh; the convex collision
pieces) and ``manifest.json`` listing them. Objects are added whole or not at
all: written into a staging folder, then renamed into place, and the manifest
is replaced atomically. The scenario names them like library objects (in
``names`` or ``mix``), and the set ``user`` holds them all.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from dataclasses import replace
from pathlib import Path

from binpick.errors import ScenarioError
from binpick.io import write_text

ENV_VAR = "BINPICK_OBJECTS"
MANIFEST = "manifest.json"
OBJECT_FILE = "object.yaml"
USER_SET = "user"
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]{0,63}")

_CACHE: dict = {}


def library_folder() -> Path:
    """The user library's folder (it may not exist yet)."""
    value = os.environ.get(ENV_VAR)
    if value:
        return Path(value).expanduser()
    return Path("~/.local/share/binpick/objects").expanduser()


def manifest(folder: Path | None = None) -> dict[str, dict]:
    """name -> what the import recorded (source file, pieces, mass, volume, date)."""
    path = (folder or library_folder()) / MANIFEST
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (ValueError, OSError) as e:
        raise ScenarioError(f"the object library's {str(path)!r} is unreadable ({e}); "
                            f"set {ENV_VAR} to another folder or repair it") from None
    return dict(data.get("objects", {}))


def user_names(folder: Path | None = None) -> tuple[str, ...]:
    return tuple(sorted(manifest(folder)))


def user_objects(folder: Path | None = None) -> dict:
    """name -> ObjectSpec of every object in the library (read again when it changes)."""
    folder = folder or library_folder()
    path = folder / MANIFEST
    stamp = (str(folder), path.stat().st_mtime_ns if path.is_file() else 0)
    if _CACHE.get("stamp") != stamp:
        _CACHE.update(stamp=stamp, objects={n: _load(folder / n, n) for n in manifest(folder)})
    return _CACHE["objects"]


def _load(object_folder: Path, name: str):
    from binpick.loader import from_dict
    from binpick.models.objects import ObjectSpec
    from binpick.yamlfile import load_yaml

    path = object_folder / OBJECT_FILE
    try:
        data = load_yaml(path.read_text(), f"user object {name!r}")
    except OSError as e:
        raise ScenarioError(f"user object {name!r}: {str(path)!r} cannot be read: "
                            f"{e.strerror}") from None
    spec = from_dict(ObjectSpec, data, f"user object {name}")
    shapes = tuple(replace(s, mesh=str(object_folder / s.mesh)) for s in spec.collision)
    visual = spec.visual and replace(spec.visual,
                                     url=f"file://{object_folder / spec.visual.url}")
    return replace(spec, collision=shapes, visual=visual).validate(f"user object {name}")


def add_object(spec, files: dict[str, bytes], record: dict, folder: Path | None = None,
               overwrite: bool = False) -> Path:
    """Write ``spec`` (its mesh names relative to its folder) and ``files`` as the object
    ``spec.name``, whole or not at all; returns its folder."""
    from binpick.loader import to_dict

    folder = folder or library_folder()
    name = spec.name
    final = folder / name
    if final.exists() and not overwrite:
        raise ScenarioError(f"the object library already has {name!r} ({final}); pass "
                            "--replace to import it again, or choose another --name")
    folder.mkdir(parents=True, exist_ok=True)
    staging = folder / f".staging-{name}-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    import yaml

    try:
        staging.mkdir()
        for file_name, data in files.items():
            (staging / file_name).write_bytes(data)
        (staging / OBJECT_FILE).write_text(yaml.safe_dump(to_dict(spec), sort_keys=False))
        old = folder / f".old-{name}-{os.getpid()}"
        if final.exists():
            final.rename(old)
        staging.rename(final)
        shutil.rmtree(old, ignore_errors=True)
    except OSError as e:
        raise ScenarioError(f"cannot write {name!r} into the object library {str(folder)!r}: "
                            f"{e.strerror}") from None
    finally:  # nothing half-written stays behind, whatever stopped the import
        shutil.rmtree(staging, ignore_errors=True)
    entries = manifest(folder)
    entries[name] = {**record, "imported": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    write_text(folder / MANIFEST, json.dumps({"objects": entries}, indent=1))
    return final


def check_new_name(name: str, builtin: tuple[str, ...], folder: Path | None = None,
                   overwrite: bool = False) -> None:
    """ScenarioError unless ``name`` can name a new user object (``builtin``: the
    library's object and set names)."""
    if not NAME_PATTERN.fullmatch(name):
        raise ScenarioError(f"--name {name!r}; expected lower-case letters, digits and _, "
                            "starting with a letter (at most 64)")
    if name in builtin or name == USER_SET:
        raise ScenarioError(f"--name {name!r} is a library object or set; choose another")
    if name in manifest(folder) and not overwrite:
        raise ScenarioError(f"the object library already has {name!r}; pass --replace to "
                            "import it again, or choose another --name")
