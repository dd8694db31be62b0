"""Findings: things a checker or a tolerant parser reports without failing."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

ERROR = "error"  # the game crashes, aborts or reads garbage
WARNING = "warning"  # the game plays it wrongly
INFO = "info"

SEVERITIES = (ERROR, WARNING, INFO)


@dataclass
class Finding:
    code: str
    severity: str
    message: str
    file: str | None = None
    line: int | None = None
    offset: int | None = None
    objects: list[str] = field(default_factory=list)
    animation: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        loc = self.file or ""
        if self.line is not None:
            loc += f":{self.line}"
        elif self.offset is not None:
            loc += f":{self.offset:#x}"
        return f"{loc}: {self.severity} {self.code}: {self.message}"
