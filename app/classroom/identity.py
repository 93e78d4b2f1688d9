"""Who hands in: a name claimed once per class, held by a code only its student has.

A student types a name; the first claim of it in the class gets a safe id
(``s-`` and 10 hex digits: the hand-ins' file names, never the typed name)
and a short code shown in that page only (``K7QX-2MPA``). The page holds the
claim from then on; after a reload, or on another device, the name and the
code resume it. A second claim of a taken name without its code is refused.
Names are compared as :func:`name_key` makes them: NFKC and casefold, spaces
collapsed, so "Anna", "ANNA" and "Ａｎｎａ" are one name.

The codes are kept as SHA-256 digests and compared in constant time. With a
class folder the claims are in ``claims.json`` (written whole or not at all),
so a restarted server knows every name and code.

>>> c = Claims(None)
>>> anna, code = c.claim("Anna")
>>> c.claim("ANNA")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
calib.errors.CalibError: the name 'ANNA' is taken in this class: ...
>>> c.claim(" anna ", code.lower())[0].student_id == anna.student_id
True
"""

from __future__ import annotations

import hashlib
import hmac
import json
import secrets
import threading
import unicodedata
from dataclasses import dataclass
from pathlib import Path

from calib.errors import CalibError

__all__ = ["Claim", "Claims", "name_key", "MAX_CLAIMS"]

MAX_CLAIMS = 2000  # names in one class: many classes' worth; a script claiming more is refused
_CODE_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I: read off a screen
_CODE_CHARS = 8  # 40 bits: and each page may try a code only a few times a minute


def name_key(name: str) -> str:
    """The name as the class compares it: NFKC, casefolded, NFKC again, spaces collapsed."""
    text = unicodedata.normalize("NFKC", " ".join(str(name).split()))
    return unicodedata.normalize("NFKC", text.casefold())


def _new_code() -> str:
    raw = "".join(secrets.choice(_CODE_ALPHABET) for _ in range(_CODE_CHARS))
    return f"{raw[:4]}-{raw[4:]}"


def _digest(code: str) -> str:
    typed = "".join(str(code).split()).replace("-", "").upper()
    return hashlib.sha256(typed.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Claim:
    """A claimed name: as first typed (shown), its safe id (file names), its code's digest."""

    name: str
    student_id: str
    code_digest: str


class Claims:
    """The class's claimed names; ``directory`` keeps them across a restart (None: memory only)."""

    def __init__(self, directory: Path | None):
        self._path = None if directory is None else Path(directory) / "claims.json"
        self._lock = threading.Lock()
        self._by_key: dict[str, Claim] = {}
        self._restore()

    def claim(self, name: str, code: str = "") -> tuple[Claim, str | None]:
        """Claim ``name`` or resume it with its ``code``: the claim, its new code (None: resumed).

        Raises
        ------
        CalibError
            The name is taken and ``code`` is not its code; or the class is full.
        """
        key = name_key(name)
        with self._lock:
            held = self._by_key.get(key)
            if held is not None:
                if code and hmac.compare_digest(_digest(code), held.code_digest):
                    return held, None
                if code:
                    raise CalibError(f"that is not the code of the name {name!r}: type it as "
                                     "it was shown (letters and digits; the dash does not matter)")
                raise CalibError(f"the name {name!r} is taken in this class: if it is yours, "
                                 "type the code you were given with it; if not, add your "
                                 "surname or an initial")
            if len(self._by_key) >= MAX_CLAIMS:
                raise CalibError(f"this class has {MAX_CLAIMS} names already: ask the lecturer")
            new = _new_code()
            taken = {c.student_id for c in self._by_key.values()}
            student_id = f"s-{secrets.token_hex(5)}"
            while student_id in taken:
                student_id = f"s-{secrets.token_hex(5)}"
            claim = Claim(" ".join(str(name).split()), student_id, _digest(new))
            self._save({**self._by_key, key: claim})  # on disk first: a failed write claims nothing
            self._by_key[key] = claim
        return claim, new

    def __len__(self) -> int:
        with self._lock:
            return len(self._by_key)

    def names(self) -> list[str]:
        """The claimed names, as first typed."""
        with self._lock:
            return [c.name for c in self._by_key.values()]

    # -- the class folder -------------------------------------------------------------------
    def _restore(self) -> None:
        if self._path is None or not self._path.is_file():
            return
        try:
            data = json.loads(self._path.read_text(encoding="utf-8"))
            claims = [Claim(str(d["name"]), str(d["student_id"]), str(d["code_digest"]))
                      for d in data]
        except (OSError, ValueError, TypeError, KeyError):
            return  # an unreadable file: names are claimed afresh (the hand-ins are still graded)
        self._by_key = {name_key(c.name): c for c in claims}

    def _save(self, claims: dict[str, Claim]) -> None:  # holds self._lock
        if self._path is None:
            return
        data = [{"name": c.name, "student_id": c.student_id, "code_digest": c.code_digest}
                for c in claims.values()]
        tmp = self._path.with_name(f".{self._path.name}.tmp")
        try:
            tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
            tmp.replace(self._path)
        except OSError as exc:
            raise CalibError(f"the class folder cannot be written ({exc.strerror})") from None
