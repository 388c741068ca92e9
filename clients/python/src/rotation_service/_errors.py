"""The service's RFC 9457 problems as one exception."""

from __future__ import annotations

from typing import Any


class ProblemError(Exception):
    """An ``application/problem+json`` answer (api.md "Errors"), or a failed item of a list.

    ``errors`` holds the ``(pointer, message)`` pairs of the problem, each pointer a JSON Pointer
    into the request as the service saw it (``/a/quaternions/17``, ``/problems/2/weights/3``).
    An answer that is not problem+json (a proxy's HTML page, say) is turned into one too, with
    ``type`` ``"about:blank"``, the HTTP reason as ``title`` and the start of the body as
    ``detail``.
    """

    status: int
    type: str
    title: str
    detail: str
    errors: list[tuple[str, str]]

    def __init__(
        self,
        status: int,
        type: str = "about:blank",
        title: str = "",
        detail: str = "",
        errors: list[tuple[str, str]] | None = None,
        problem: dict[str, Any] | None = None,
    ) -> None:
        self.status = status
        self.type = type
        self.title = title
        self.detail = detail
        self.errors = list(errors or [])
        #: The problem object as the service sent it (extension members included).
        self.problem: dict[str, Any] = dict(problem or {})
        super().__init__(f"{status} {title}: {detail}" if detail else f"{status} {title}")

    @classmethod
    def from_json(cls, problem: Any, status: int | None = None) -> ProblemError:
        """A ProblemError from a decoded problem object (tolerant of missing members)."""
        if not isinstance(problem, dict):
            return cls(status or 0, detail=str(problem)[:500])
        pairs = [
            (str(e.get("pointer", "")), str(e.get("message", "")))
            for e in problem.get("errors") or []
            if isinstance(e, dict)
        ]
        code = problem.get("status")
        return cls(
            status=code if isinstance(code, int) else (status or 0),
            type=str(problem.get("type", "about:blank")),
            title=str(problem.get("title", "")),
            detail=str(problem.get("detail", "")),
            errors=pairs,
            problem=problem,
        )

    def __repr__(self) -> str:
        return (
            f"ProblemError(status={self.status!r}, type={self.type!r}, title={self.title!r}, "
            f"detail={self.detail!r}, errors={self.errors!r})"
        )
