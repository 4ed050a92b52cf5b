"""Errors the knowledge base raises; each names what was wrong so a user can fix it."""

from __future__ import annotations

from dataclasses import dataclass, field


class KBError(Exception):
    """Base of every affordkb knowledge-base error."""


class LoadError(KBError):
    """A file or text could not be parsed; the message names the file and line."""


@dataclass
class Violation:
    """One broken constraint: the focus node, the property path, the value and what was expected."""

    focus: str
    path: str | None
    value: str | None
    message: str
    shape: str = ""

    def __str__(self) -> str:
        where = self.focus + (f" {self.path}" if self.path else "")
        val = f" = {self.value}" if self.value is not None else ""
        return f"{where}{val}: {self.message}"


@dataclass
class ValidationError(KBError):
    """A write broke the shapes or used unknown vocabulary; nothing was committed."""

    violations: list[Violation] = field(default_factory=list)
    source: str = ""

    def __str__(self) -> str:
        head = f"{self.source}: " if self.source else ""
        lines = [f"{head}{len(self.violations)} violation(s), nothing was written:"]
        lines += [f"  - {v}" for v in self.violations[:20]]
        if len(self.violations) > 20:
            lines.append(f"  ... and {len(self.violations) - 20} more")
        return "\n".join(lines)


class QueryError(KBError):
    """A Prolog goal could not be read or run (syntax, unknown predicate, time or inference limit)."""

    def __init__(self, kind: str, message: str, **details: object) -> None:
        super().__init__(message)
        self.kind = kind
        self.message = message
        self.details = details

    def __str__(self) -> str:
        return f"{self.kind}: {self.message}"


class EngineBusy(KBError):
    """The engine's queue already holds as many waiting jobs as a caller allowed; nothing was queued."""

    def __init__(self, waiting: int, limit: int) -> None:
        super().__init__(f"the Prolog engine has {waiting} job(s) waiting, at most {limit} are queued for this caller")
        self.waiting, self.limit = waiting, limit


class SceneExists(KBError):
    """A write that must create its scene found one of that id (in a store shared by several processes)."""

    def __init__(self, scene: str) -> None:
        super().__init__(f"a scene {scene!r} exists already")
        self.scene = scene


class SceneMissing(KBError):
    """A write to an existing scene found none of that id: another process deleted it first."""

    def __init__(self, scene: str) -> None:
        super().__init__(f"there is no scene {scene!r}")
        self.scene = scene


class StoreUnavailable(KBError):
    """The shared store (a SPARQL server) did not answer; nothing was acknowledged, try again later."""

    def __init__(self, message: str, retry_after_s: int = 1) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s


class WriteConflict(KBError):
    """A write lost its scene to other writers as many times as it may try; nothing was written."""

    def __init__(self, message: str, retry_after_s: int = 1) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s
