"""Errors raised by the bag tools.

Every message names the file concerned and says what to do about it.
"""

from __future__ import annotations

from pathlib import Path


class BagError(Exception):
    """Base class of every error raised by ``positioner_bag``."""


class BagNotFoundError(BagError):
    """The given path does not exist or holds no bag files."""

    def __init__(self, path: Path | str, detail: str = '') -> None:
        text = f'no bag at {path}'
        if detail:
            text += f': {detail}'
        text += '; check the path (a bag directory, or a single .mcap file)'
        super().__init__(text)
        self.path = Path(path)


class BagCorruptError(BagError):
    """A bag file is unreadable (bad magic, broken metadata.yaml, ...)."""

    def __init__(self, path: Path | str, detail: str, hint: str = '') -> None:
        text = f'corrupt bag file {path}: {detail}'
        text += f'; {hint}' if hint else '; the file cannot be read, re-record or restore it'
        super().__init__(text)
        self.path = Path(path)


class UndecodableTopicError(BagError):
    """Messages of a topic cannot be decoded to Python objects."""

    def __init__(self, path: Path | str, topic: str, msgtype: str, detail: str) -> None:
        super().__init__(
            f'cannot decode topic {topic} ({msgtype}) in {path}: {detail}; read it raw '
            f'(decode=False) or register the type definition'
        )
        self.path = Path(path)
        self.topic = topic
        self.msgtype = msgtype


class UnknownTopicError(BagError):
    """A requested topic is not in the bag."""

    def __init__(self, path: Path | str, topic: str, available: list[str]) -> None:
        super().__init__(
            f'topic {topic} is not in bag {path}; it has: {", ".join(sorted(available)) or "none"}'
        )
        self.path = Path(path)
        self.topic = topic


class BagWriteError(BagError):
    """Writing a bag failed (path exists, unknown type, topic not added, ...)."""

    def __init__(self, path: Path | str, detail: str, hint: str) -> None:
        super().__init__(f'cannot write bag {path}: {detail}; {hint}')
        self.path = Path(path)


class TypeDefinitionError(BagError):
    """A message definition (.msg file or embedded schema) cannot be parsed."""

    def __init__(self, source: Path | str, detail: str) -> None:
        super().__init__(f'cannot parse message definition {source}: {detail}; fix the .msg text')
        self.source = str(source)
