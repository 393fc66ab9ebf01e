"""Reading scene files (TOML) into a :class:`~newtonapf.scene.build.Scene`."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from newtonapf.errors import InputError
from newtonapf.scene.build import Scene, scene_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Parse a TOML file.

    Raises:
        InputError: If the file cannot be read or is not valid TOML; the message is one
            line with the file name and the parser's message.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(str(path), "no such scene file") from None
    except IsADirectoryError:
        raise InputError(str(path), "is a directory, not a scene file") from None
    except OSError as e:
        raise InputError(str(path), f"cannot read: {e.strerror or e}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise InputError(str(path), f"not UTF-8 text ({e.reason} at byte {e.start})") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(str(path), f"invalid TOML: {e}") from None


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read, validate and build a scene file.

    Args:
        path: A ``.toml`` scene file.

    Returns:
        The scene, its start configuration checked clear of every forbidden zone.

    Raises:
        InputError: On a missing or unreadable file, a TOML syntax error, or an invalid
            key or value (one line naming the dotted key and what is valid).
        CollisionAtStartError: When the start is inside a forbidden zone.
    """
    path = Path(path)
    return scene_from_dict(read_toml(path), source=str(path), path=path)
