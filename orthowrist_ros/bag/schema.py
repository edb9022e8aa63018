"""Message definitions in rosbag2's `ros2msg` layout, and RIHS01 type hashes.

The definitions come from the installed interface files `<prefix>/share/<pkg>/msg/<Type>.msg`,
the prefixes being those of AMENT_PREFIX_PATH followed by `sys.prefix`. The layout is the one of
rosbag2's LocalMessageDefinitionSource: the root .msg text, then for each dependency (sorted by
name, each only once, recursively depth first) a newline, a line of 80 `=`, a line
`MSG: pkg/Type` and that dependency's text.
"""

import functools
import importlib
import json
import os
import re
import sys
from pathlib import Path
from typing import Any, List, Optional, Tuple

from ..errors import InputError, OrthowristError

DELIMITER = '=' * 80

PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring',
})

# rosbag2's MSG_FIELD_TYPE_REGEX: the type token at the start of a field line.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$')
_MAX_DEPTH = 50


class DefinitionNotFoundError(OrthowristError, LookupError):
    """No interface file for a type was found under any prefix."""


def split_type_name(type_name: str) -> Tuple[str, str, str]:
    """Split 'pkg/msg/Type' or 'pkg/Type' into (pkg, 'msg', Type)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise InputError(f'not a ROS interface type name: {type_name!r}')
    return match.group(1), match.group(2) or 'msg', match.group(3)


def share_dirs() -> List[Path]:
    """Return the `share` directories searched for interface files, in priority order."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    dirs: List[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / 'share'
        if share not in dirs:
            dirs.append(share)
    return dirs


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, ns, name = split_type_name(type_name)
    for share in share_dirs():
        candidate = share / pkg / ns / (name + suffix)
        if candidate.is_file():
            return candidate
    raise DefinitionNotFoundError(
        f'no {ns}/{name}{suffix} for {type_name} under '
        + ', '.join(str(d / pkg) for d in share_dirs()))


@functools.lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """Return the verbatim text of the .msg file of `type_name`."""
    return _interface_file(type_name, '.msg').read_text(encoding='utf-8')


def msg_dependencies(text: str, package: str) -> List[str]:
    """Return the non-primitive field types of a .msg text as sorted 'pkg/Type' names."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        token = match.group(1)
        if token in PRIMITIVE_TYPES:
            continue
        deps.add(token if '/' in token else f'{package}/{token}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """Return the complete `ros2msg` definition of `type_name` in rosbag2's layout."""
    seen = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f'definition of {type_name} nests too deeply')
        pkg, _, _ = split_type_name(name)
        text = msg_text(name)
        for dep in msg_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                text += f'\n{DELIMITER}\nMSG: {dep}\n' + append(dep, depth - 1)
        return text

    return append(type_name, _MAX_DEPTH)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """Return the RIHS01 hash of `type_name` from its installed .json description, or ''."""
    pkg, ns, name = split_type_name(type_name)
    try:
        path = _interface_file(type_name, '.json')
    except DefinitionNotFoundError:
        return ''
    data = json.loads(path.read_text(encoding='utf-8'))
    full = f'{pkg}/{ns}/{name}'
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return str(entry.get('hash_string', ''))
    return ''


@functools.lru_cache(maxsize=None)
def has_header_first(type_name: str) -> bool:
    """Whether the first field of the type is a std_msgs/Header (its stamp leads the CDR)."""
    for line in msg_text(type_name).splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        return line.split()[0] in ('std_msgs/Header', 'Header')
    return False


def header_stamp_ns(cdr: bytes) -> Optional[int]:
    """Return header.stamp in ns from a CDR message whose first field is a Header, or None."""
    if len(cdr) < 12:
        return None
    order = 'little' if cdr[1] & 1 else 'big'
    sec = int.from_bytes(cdr[4:8], order, signed=True)
    nsec = int.from_bytes(cdr[8:12], order, signed=False)
    return sec * 1_000_000_000 + nsec


def message_class(type_name: str) -> Any:
    """Import the generated Python class of 'pkg/msg/Type' (needs the type's Python package)."""
    pkg, ns, name = split_type_name(type_name)
    return getattr(importlib.import_module(f'{pkg}.{ns}'), name)
