"""Typestores for reading and writing bags.

A typestore is rosbags' table of message definitions. Ours is the ROS 2 Jazzy store plus every
``.msg`` file of ``positioner_msgs`` (found through the ament index, else in the source tree),
and, when reading, the definitions embedded in a bag's own schemas.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from .errors import TypeDefinitionError

if TYPE_CHECKING:
    from rosbags.interfaces.typing import Typesdict
    from rosbags.typesys.store import Typestore

MSG_PACKAGES: tuple[str, ...] = ('positioner_msgs',)
_SEP = '=' * 80 + '\n'
_SRC_DIR = Path(__file__).resolve().parents[3]


def msg_dirs(packages: tuple[str, ...] = MSG_PACKAGES) -> list[Path]:
    """Return the ``msg`` directories of our message packages.

    Parameters
    ----------
    packages
        Package names to look up.

    Returns
    -------
    list[Path]
        Per package: ``<prefix>/share/<pkg>/msg`` of the first ``AMENT_PREFIX_PATH`` entry that
        has it, else ``<repo>/src/<pkg>/msg`` if that exists.
    """
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    found: list[Path] = []
    for pkg in packages:
        candidates = [Path(p) / 'share' / pkg / 'msg' for p in prefixes]
        candidates.append(_SRC_DIR / pkg / 'msg')
        found.extend(next(([c] for c in candidates if any(c.glob('*.msg'))), []))
    return found


def types_from_msg_dir(directory: Path) -> Typesdict:
    """Parse every ``.msg`` file of one package's ``msg`` directory.

    Parameters
    ----------
    directory
        ``.../<pkg>/msg``; the package name is the parent directory's name.

    Returns
    -------
    Typesdict
        Parsed definitions keyed by ``<pkg>/msg/<Name>``.

    Raises
    ------
    TypeDefinitionError
        A file does not parse.
    """
    pkg = directory.parent.name
    typs: Typesdict = {}
    for path in sorted(directory.glob('*.msg')):
        try:
            typs.update(get_types_from_msg(path.read_text('utf8'), f'{pkg}/msg/{path.stem}'))
        except Exception as exc:  # rosbags raises several unrelated types
            raise TypeDefinitionError(path, str(exc)) from exc
    return typs


def make_typestore(dirs: list[Path] | None = None) -> Typestore:
    """Return a fresh ROS 2 Jazzy typestore with our message packages registered.

    Parameters
    ----------
    dirs
        ``msg`` directories to register; default :func:`msg_dirs`.

    Returns
    -------
    Typestore
        A new store (safe to extend with more types).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    typs: Typesdict = {}
    for directory in msg_dirs() if dirs is None else dirs:
        typs.update(types_from_msg_dir(directory))
    if typs:
        store.register(typs)
    return store


def _service_event_text(msgtype: str, text: str) -> str | None:
    """Rebuild a ``<pkg>/srv/<Name>_Event`` definition from the ``.srv`` text rosbag2 embeds.

    rosbag2 (Jazzy) stores the service's request/response text as the schema of service
    events, which is not the event's layout. The event is ``ServiceEventInfo info``,
    ``Request[<=1] request``, ``Response[<=1] response``.
    """
    match = re.fullmatch(r'([^/]+)/srv/(.+)_Event', msgtype)
    if match is None or not re.search(r'^---\s*$', text, re.MULTILINE):
        return None
    pkg, name = match.groups()
    request, response = re.split(r'^---\s*$', text, maxsplit=1, flags=re.MULTILINE)
    return (
        f'service_msgs/ServiceEventInfo info\n{name}_Request[<=1] request\n'
        f'{name}_Response[<=1] response\n{_SEP}MSG: {pkg}/srv/{name}_Request\n{request.strip()}\n'
        f'{_SEP}MSG: {pkg}/srv/{name}_Response\n{response.strip()}\n'
    )


def _renamed(value: Any, renames: dict[str, str]) -> Any:
    """Replace type names anywhere in a nested fielddef tuple."""
    if isinstance(value, str):
        return renames.get(value, value)
    if isinstance(value, tuple):
        return tuple(_renamed(v, renames) for v in value)
    if isinstance(value, list):
        return [_renamed(v, renames) for v in value]
    return value


def types_from_schema(msgtype: str, encoding: str, text: str) -> Typesdict:
    """Parse a schema embedded in a bag (MCAP ``ros2msg`` or ``ros2idl``).

    Parameters
    ----------
    msgtype
        Type name of the schema, e.g. ``std_msgs/msg/String``.
    encoding
        ``ros2msg`` or ``ros2idl``.
    text
        Schema data.

    Returns
    -------
    Typesdict
        The type and every dependency defined in the text.

    Raises
    ------
    TypeDefinitionError
        Unknown encoding or a text that does not parse.
    """
    source = f'embedded schema {msgtype} ({encoding})'
    try:
        if encoding == 'ros2msg':
            event = _service_event_text(msgtype, text)
            if event is None:
                return get_types_from_msg(text, msgtype)
            # rosbags files srv types under <pkg>/srv/msg/; parse as msg, then rename.
            alias = msgtype.replace('/srv/', '/msg/')
            renames = {
                alias[: -len('Event')] + s: msgtype[: -len('Event')] + s
                for s in ('Event', 'Request', 'Response')
            }
            aliased = get_types_from_msg(event.replace('/srv/', '/msg/'), alias)
            return {renames.get(k, k): _renamed(v, renames) for k, v in aliased.items()}
        if encoding == 'ros2idl':
            typs: Typesdict = {}
            parts = text.split(_SEP)[1:] if text.startswith(f'{_SEP}IDL: ') else [text]
            for part in parts:
                typs.update(
                    get_types_from_idl(part.split('\n', 1)[1] if parts[0] != text else part)
                )
            return typs
    except Exception as exc:  # rosbags raises several unrelated types
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise TypeDefinitionError(source, first[:200]) from exc
    raise TypeDefinitionError(source, f'unsupported schema encoding {encoding!r}')


def _same(store: Typestore, name: str, typs: Typesdict) -> bool:
    have = store.fielddefs.get(name)
    if have is None:
        return True
    return [(f[0].lower(), f[1]) for f in have[1]] == [(f[0].lower(), f[1]) for f in typs[name][1]]


@dataclass
class TypeResolver:
    """Chooses the typestore that decodes each schema of a bag.

    Schemas whose types agree with the shared store extend it; a schema that redefines a
    known type differently (e.g. a bag from an older distro) gets a store of its own, so the
    bytes are always decoded with the definition they were written with.
    """

    store: Typestore = field(default_factory=make_typestore)
    _by_schema: dict[tuple[str, str, str], Typestore] = field(default_factory=dict)

    def for_schema(self, msgtype: str, encoding: str, text: str) -> Typestore:
        """Return the store that decodes ``msgtype`` as defined by this schema.

        Parameters
        ----------
        msgtype, encoding, text
            The schema; an empty ``text`` means "use the shared store's definition".

        Returns
        -------
        Typestore
            A store that knows ``msgtype``.

        Raises
        ------
        TypeDefinitionError
            The schema does not parse, or there is none and the type is unknown.
        """
        key = (msgtype, encoding, text)
        if key in self._by_schema:
            return self._by_schema[key]
        if not text.strip():
            if msgtype not in self.store.fielddefs:
                raise TypeDefinitionError(msgtype, 'the bag has no schema and the type is unknown')
            self._by_schema[key] = self.store
            return self.store
        typs = types_from_schema(msgtype, encoding, text)
        if all(_same(self.store, name, typs) for name in typs):
            new = {k: v for k, v in typs.items() if k not in self.store.fielddefs}
            target = self.store
        else:
            target = get_typestore(Stores.EMPTY)
            new = typs
        try:
            if new:
                target.register(new)
        except Exception as exc:  # rosbags raises several unrelated types
            raise TypeDefinitionError(f'embedded schema {msgtype}', str(exc)[:200]) from exc
        self._by_schema[key] = target
        return target
