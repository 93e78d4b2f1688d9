"""Who is in the class: every connected browser, its role, whether it follows the lecturer.

Thread-safe (viser's callbacks run in a thread pool). A browser is a member
from its connection to its disconnection; the lecturer is the member whose
browser typed the token.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from app.lab.limits import RateLimit  # the class's hand-in and claim limits

__all__ = ["Roster", "RateLimit"]


@dataclass
class _Member:
    following: bool = True
    lecturer: bool = False


class Roster:
    """client id -> role and following; counts for the lecturer's panel."""

    def __init__(self):
        self._lock = threading.Lock()
        self._members: dict[int, _Member] = {}

    def join(self, client_id: int) -> None:
        with self._lock:
            self._members[client_id] = _Member()

    def leave(self, client_id: int) -> None:
        with self._lock:
            self._members.pop(client_id, None)

    def set_following(self, client_id: int, flag: bool) -> None:
        with self._lock:
            member = self._members.get(client_id)
            if member is not None and not member.lecturer:
                member.following = bool(flag)

    def make_lecturer(self, client_id: int) -> None:
        with self._lock:
            member = self._members.get(client_id)
            if member is not None:
                member.lecturer, member.following = True, False

    def make_student(self, client_id: int) -> None:
        """A page that led and no longer does: a student exploring on its own (its setting kept)."""
        with self._lock:
            member = self._members.get(client_id)
            if member is not None:
                member.lecturer, member.following = False, False

    def is_lecturer(self, client_id: int) -> bool:
        with self._lock:
            member = self._members.get(client_id)
            return bool(member and member.lecturer)

    def is_following(self, client_id: int) -> bool:
        with self._lock:
            member = self._members.get(client_id)
            return bool(member and member.following and not member.lecturer)

    def followers(self) -> list[int]:
        with self._lock:
            return [k for k, m in self._members.items() if m.following and not m.lecturer]

    def students(self) -> list[int]:
        with self._lock:
            return [k for k, m in self._members.items() if not m.lecturer]

    def counts(self) -> tuple[int, int]:
        """(students connected, students following)."""
        with self._lock:
            students = [m for m in self._members.values() if not m.lecturer]
            return len(students), sum(m.following for m in students)
