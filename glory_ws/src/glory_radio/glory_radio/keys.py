"""Pre-shared link keys of protocol v2: reading, checking and (for simulation) generating them.

A key file holds one 128-bit key as 32 hexadecimal digits on one line (docs/radio_protocol.md,
"Keys"). The key itself never leaves this module's callers as text: :class:`LinkKey` has no
readable ``repr``/``str``, so a log line, a parameter dump or a diagnostics value that
formats it shows ``LinkKey(<hidden>, id=...)`` and a short public fingerprint, never the key.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path
import secrets
import stat

KEY_BYTES = 16
KEY_HEX_DIGITS = 2 * KEY_BYTES


class KeyFileError(ValueError):
    """A key file that cannot be used (the text is one line: file, problem, what to do)."""


class LinkKey:
    """A 128-bit link key. ``fingerprint`` is public (a hash prefix); the key is not printable."""

    __slots__ = ('_key', 'fingerprint')

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f'a link key has {KEY_BYTES} bytes, got {len(key)}')
        self._key = bytes(key)
        # A different hash (not the MAC) of the key: safe to show, tells two keys apart.
        self.fingerprint = hashlib.sha256(b'glory key id' + self._key).hexdigest()[:8]

    @property
    def secret(self) -> bytes:
        """The raw key, for the MAC only."""
        return self._key

    def __repr__(self) -> str:
        return f'LinkKey(<hidden>, id={self.fingerprint})'

    __str__ = __repr__

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LinkKey) and secrets.compare_digest(self._key, other._key)

    def __hash__(self) -> int:
        return hash(self.fingerprint)


def parse_key_text(text: str, where: str = 'key') -> LinkKey:
    """The key in ``text`` (32 hex digits, surrounding whitespace allowed)."""
    lines = [ln.strip() for ln in text.strip().splitlines()]
    digits = lines[0] if len(lines) == 1 else ''
    if len(digits) != KEY_HEX_DIGITS or any(c not in '0123456789abcdefABCDEF' for c in digits):
        raise KeyFileError(
            f'{where}: not a link key (need exactly {KEY_HEX_DIGITS} hexadecimal digits on '
            f'one line; got {len(lines)} line(s), {len(digits)} characters); '
            'generate one with: python3 -c "import secrets; print(secrets.token_hex(16))"'
        )
    return LinkKey(bytes.fromhex(digits))


def others_can_read(path: str | Path) -> bool:
    """True when the group or others may read the file (its key is then not secret)."""
    return bool(os.stat(path).st_mode & (stat.S_IRGRP | stat.S_IROTH))


def load_key_file(path: str | Path) -> LinkKey:
    """Read a key file; KeyFileError (one line, without the key) if missing or malformed."""
    path = Path(path).expanduser()
    try:
        text = path.read_text(encoding='ascii')
    except FileNotFoundError:
        raise KeyFileError(
            f"key_file '{path}' does not exist: provision the robot's key there "
            '(docs/radio_protocol.md, "Keys"), or set -p key_file:=PATH'
        ) from None
    except (OSError, UnicodeDecodeError) as err:
        raise KeyFileError(f"key_file '{path}' cannot be read: {err.__class__.__name__}") from None
    return parse_key_text(text, f"key_file '{path}'")


def ensure_key_file(path: str | Path) -> Path:
    """Create ``path`` with a fresh random key (mode 0600) unless it exists; returns the path.

    For simulated profiles only: a throwaway key that both the bridge and the emulator read.
    Safe against a concurrent caller (the file appears atomically with its full content, and
    an existing file is never replaced). A real robot's key is provisioned, never generated
    here.
    """
    path = Path(path).expanduser()
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp')
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, 'w', encoding='ascii') as f:
            f.write(secrets.token_hex(KEY_BYTES) + '\n')
            f.flush()
            os.fsync(f.fileno())
        with contextlib.suppress(FileExistsError):
            os.link(tmp, path)  # fails if another process created it first: keep theirs
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return path
