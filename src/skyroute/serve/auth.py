"""Bearer-token auth of the USS interfaces: RS256 JWTs and InterUSS scopes.

A :class:`TokenVerifier` holds the public key of the token issuer (``skyroute serve
--auth-public-key PEM``) and checks each ``Authorization: Bearer <JWT>``: signature (RS256
only), expiry (``exp``, required) and, when configured, the audience (``aud``). Scopes are read
from the ``scope`` claim (space-separated, OAuth 2.0) or ``scp`` (a list), as InterUSS's
auth servers issue them. Missing or invalid token: 401 with ``WWW-Authenticate: Bearer``;
a valid token without the scope: 403.

Without a verifier the USS routes are open; ``skyroute serve`` then serves them only when
bound to a loopback address, and logs that (:mod:`skyroute.cli.serve`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError, MissingDependencyError
from skyroute.serve.problem import ServiceProblem

try:
    from fastapi import Request
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["SCOPE_DIRECT_AUTOMATED_TEST", "SCOPE_PLAN", "Principal", "TokenVerifier", "require_scope"]

log = logging.getLogger(__name__)

SCOPE_PLAN = "interuss.flight_planning.plan"
"""Plan, update and close flight plans; read status and user notifications."""
SCOPE_DIRECT_AUTOMATED_TEST = "interuss.flight_planning.direct_automated_test"
"""Clear an area of every flight plan (test drivers only)."""


def _jwt() -> Any:
    try:
        import jwt
    except ImportError as exc:
        raise MissingDependencyError("pyjwt", "uss", "bearer-token auth (--auth-public-key)") from exc
    return jwt


@dataclass(frozen=True)
class Principal:
    """Who made a request: the token's subject and scopes (``anonymous`` without auth)."""

    subject: str
    scopes: frozenset[str]


class TokenVerifier:
    """Verifies RS256 bearer tokens with one public key.

    Parameters
    ----------
    public_key_pem
        The issuer's public key (PEM text).
    audience
        If given, tokens must carry it in ``aud``.

    Raises
    ------
    InvalidInputError
        If the key is not an RSA public key in PEM.
    """

    def __init__(self, public_key_pem: str, *, audience: str | None = None) -> None:
        jwt = _jwt()
        try:
            from cryptography.hazmat.primitives.asymmetric.rsa import RSAPublicKey
            from cryptography.hazmat.primitives.serialization import load_pem_public_key

            key = load_pem_public_key(public_key_pem.encode())
        except (ValueError, TypeError) as exc:
            raise InvalidInputError(f"--auth-public-key: not a PEM public key: {exc}") from exc
        if not isinstance(key, RSAPublicKey):
            raise InvalidInputError(
                f"--auth-public-key: an RSA key expected (RS256), got {type(key).__name__}"
            )
        self._key, self._jwt, self.audience = key, jwt, audience

    @classmethod
    def from_file(cls, path: str | Path, *, audience: str | None = None) -> TokenVerifier:
        """The verifier of the PEM file ``path``."""
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise InvalidInputError(f"--auth-public-key: cannot read {str(path)!r}: {exc.strerror}") from exc
        return cls(text, audience=audience)

    def verify(self, authorization: str | None) -> Principal:
        """The principal of an ``Authorization`` header value; a 401 problem if it is not valid."""
        if not authorization or not authorization.lower().startswith("bearer "):
            raise _unauthorized("missing bearer token (Authorization: Bearer <JWT>)")
        token = authorization[7:].strip()
        options = {"require": ["exp"], "verify_aud": self.audience is not None}
        try:
            claims = self._jwt.decode(
                token, self._key, algorithms=["RS256"], audience=self.audience, options=options
            )
        except self._jwt.PyJWTError as exc:
            raise _unauthorized(f"invalid bearer token: {exc}") from exc
        scope = claims.get("scope", "")
        scopes = set(scope.split()) if isinstance(scope, str) else set()
        scp = claims.get("scp")
        if isinstance(scp, list):
            scopes.update(str(s) for s in scp)
        return Principal(str(claims.get("sub", "")), frozenset(scopes))


def _unauthorized(detail: str) -> ServiceProblem:
    return ServiceProblem(
        401, "unauthorized", detail, headers={"WWW-Authenticate": 'Bearer realm="skyroute"'}
    )


def require_scope(*scopes: str) -> Callable[[Request], Coroutine[Any, Any, Principal]]:
    """A FastAPI dependency: the request's :class:`Principal`, holding one of ``scopes`` (else 403)."""

    async def dependency(request: Request) -> Principal:
        verifier: TokenVerifier | None = request.app.state.service.auth
        if verifier is None:
            return Principal("anonymous", frozenset(scopes))
        who = verifier.verify(request.headers.get("authorization"))
        if not who.scopes & set(scopes):
            raise ServiceProblem(
                403, "forbidden", f"the token lacks the scope {' or '.join(scopes)} this request needs"
            )
        return who

    return dependency
