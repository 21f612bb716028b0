"""The one exception a bad scene file raises, carrying every problem found."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SceneProblem:
    """One problem of a scene file: where (file and key path) and what was expected."""

    file: str
    path: str      # e.g. "particles[1].radius_m"; "" for the file as a whole
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: {self.path}" if self.path else self.file
        return f"{where}: {self.message}"


class SceneError(ValueError):
    """A scene file that cannot be run; ``problems`` lists all that were found."""

    def __init__(self, problems: list[SceneProblem]):
        self.problems = list(problems)
        count = len(self.problems)
        head = f"{count} problem{'s' if count != 1 else ''} in the scene file"
        super().__init__(head + ":\n" + "\n".join(f"  {p}" for p in self.problems))
