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

from glory_common.params import set_hint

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


def key_file_problem(path: str | Path) -> str | None:
    """Why ``path`` may not be trusted as a key file, or None: a symlink (it is not followed),
    not a regular file, not owned by this user (or root), readable or writable by group or
    others, or in a directory that group or others may write (not sticky)."""
    path = Path(path).expanduser()
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        return 'is a symbolic link (not followed: point key_file at the file itself)'
    if not stat.S_ISREG(st.st_mode):
        return 'is not a regular file'
    if st.st_uid not in (os.geteuid(), 0):
        return f'is owned by uid {st.st_uid}, not by this user'
    if st.st_mode & 0o066:
        mode = st.st_mode & 0o777
        return f'is readable or writable by group or others (mode {mode:04o}): chmod 600 it'
    d = os.stat(path.parent)
    if d.st_mode & 0o022 and not d.st_mode & stat.S_ISVTX:
        return f"is in '{path.parent}', which group or others may write: chmod go-w it"
    return None


def load_key_file(path: str | Path, insecure_ok: bool = False) -> LinkKey:
    """Read a key file; KeyFileError (one line, without the key) if missing, malformed or not
    safe (:func:`key_file_problem`; ``insecure_ok`` skips that check, the caller logs it)."""
    path = Path(path).expanduser()
    try:
        problem = None if insecure_ok else key_file_problem(path)
        if problem:
            raise KeyFileError(
                f"key_file '{path}' {problem}; or set "
                f'{set_hint("allow_insecure_key_file", "true")} (logged)'
            )
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
        with os.fdopen(fd, encoding='ascii') as f:
            text = f.read()
    except FileNotFoundError:
        raise KeyFileError(
            f"key_file '{path}' does not exist: provision the robot's key there "
            f'(docs/radio_protocol.md, "Keys"), or set {set_hint("key_file", "PATH")}'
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
