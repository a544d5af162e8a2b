"""Errors as RFC 9457 problem details (``application/problem+json``).

Every error the service returns is a JSON object with ``type``
(``"about:blank"``: the ``title`` is the HTTP status phrase), ``title``,
``status``, ``detail`` (what was wrong, naming the input) and the extension
members ``code`` (a stable machine-readable slug: ``invalid-input``,
``malformed-json``, ``unknown-map``, ``no-route``, ``body-too-large``,
``unauthorized``, ``not-found``, ``method-not-allowed``,
``route-failed-verification``, ``internal-error``) and, for input errors,
``errors``: a list of ``{"field": ..., "message": ...}``, one per problem.
No response ever carries a traceback.
"""

from __future__ import annotations

import http
import json
import logging
from collections.abc import Sequence
from typing import Any

__all__ = ["PROBLEM_JSON", "FieldProblem", "ServiceProblem", "problem_body", "problem_bytes"]

log = logging.getLogger(__name__)

PROBLEM_JSON = "application/problem+json"


class FieldProblem(tuple[str, str]):
    """One ``(field, message)`` pair of an input error (field as a dotted path, e.g. ``via.2``)."""

    __slots__ = ()

    def __new__(cls, field: str, message: str) -> FieldProblem:
        return super().__new__(cls, (field, message))


class ServiceProblem(Exception):
    """An error to return as a problem-details response.

    Parameters
    ----------
    status
        HTTP status code.
    code
        Stable slug (see the module docstring).
    detail
        Human-readable explanation naming the bad input.
    errors
        ``(field, message)`` pairs for input errors.
    headers
        Extra response headers (e.g. ``WWW-Authenticate``).
    members
        Extension members of the problem object (RFC 9457 section 3.2), e.g. ``conflicts``.
    """

    def __init__(
        self,
        status: int,
        code: str,
        detail: str,
        *,
        errors: Sequence[tuple[str, str]] = (),
        headers: dict[str, str] | None = None,
        members: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(detail)
        self.members = dict(members or {})
        self.status = int(status)
        self.code = code
        self.detail = detail
        self.errors = [FieldProblem(f, m) for f, m in errors]
        self.headers = dict(headers or {})


def problem_body(
    status: int,
    code: str,
    detail: str,
    *,
    errors: Sequence[tuple[str, str]] = (),
    instance: str | None = None,
) -> dict[str, Any]:
    """The problem-details object for one error.

    Examples
    --------
    >>> problem_body(409, "no-route", "no chain of free cells joins them")["title"]
    'Conflict'
    """
    try:
        title = http.HTTPStatus(status).phrase
    except ValueError:
        title = "Error"
    body: dict[str, Any] = {"type": "about:blank", "title": title, "status": status, "detail": detail,
                            "code": code}  # fmt: skip
    if instance:
        body["instance"] = instance
    if errors:
        body["errors"] = [{"field": f, "message": m} for f, m in errors]
    return body


def problem_bytes(body: dict[str, Any]) -> bytes:
    """Serialise a problem object (UTF-8 JSON)."""
    return json.dumps(body, ensure_ascii=False, allow_nan=False, default=str).encode("utf-8")
