"""The bearer token: where it comes from, and how each request is checked against it.

The token comes from ``--token-file FILE`` (its first line), else the environment variable
``KB_EXPECT_TOKEN``, else one is made (:func:`secrets.token_urlsafe`, 32 bytes) and written
with mode 0600 into the state folder as ``token``, where the command says it is. A token
given either way is *explicit*: only an explicit token lets the service bind to anything
but a loopback address (:func:`check_binding`).

Every route except ``GET /health`` and the dashboard's static files depends on
:func:`token_checker`'s function: the ``Authorization: Bearer <token>`` header, compared
in constant time (:func:`hmac.compare_digest`). A token in the query string
(``?token=...``, ``?access_token=...``) is refused, with a 401 that says why: URLs end up
in logs and browser histories. There is no CORS: no ``Access-Control-*`` header is ever
sent, so a page of another origin cannot read the answers.
"""

from __future__ import annotations

import hmac
import os
import secrets
from collections.abc import Callable, Mapping
from pathlib import Path

from kb_expect.errors import InputError, KbExpectError

__all__ = ["Unauthorized", "load_token", "check_binding", "token_checker", "TOKEN_ENV",
           "TOKEN_FILE", "QUERY_NAMES"]

TOKEN_ENV = "KB_EXPECT_TOKEN"
"""The environment variable a token may come from."""

TOKEN_FILE = "token"
"""The file name, in the state folder, of a token the service made."""

QUERY_NAMES = frozenset({"token", "access_token", "auth", "authorization", "bearer"})
"""Query parameters that look like a token: a request carrying one is refused."""


class Unauthorized(KbExpectError):
    """Raised for a request without the right bearer token (answered 401).

    Parameters
    ----------
    message:
        What was wrong, naming the field (``authorization: ...``).
    """

    def __init__(self, message: str) -> None:
        self.message = message
        super().__init__(message)


def load_token(state: Path, token_file: Path | None = None,
               environ: Mapping[str, str] | None = None) -> tuple[str, bool, Path | None]:
    """Find or make the service's token.

    Parameters
    ----------
    state:
        The state folder (made if missing), where a made token is written.
    token_file:
        ``--token-file``: the token is its first line, without surrounding white space.
    environ:
        The environment (default :data:`os.environ`), for ``KB_EXPECT_TOKEN``.

    Returns
    -------
    tuple
        ``(token, explicit, written)``: the token, whether it was given (file or
        environment), and the file it was written to when it was made (else ``None``).

    Raises
    ------
    InputError
        An unreadable or empty token file, or an empty ``KB_EXPECT_TOKEN``.

    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> load_token(folder, environ={"KB_EXPECT_TOKEN": "s3cret"})
    ('s3cret', True, None)
    >>> token, explicit, written = load_token(folder, environ={})
    >>> explicit, written.name, oct(written.stat().st_mode & 0o777), len(token) >= 32
    (False, 'token', '0o600', True)
    >>> load_token(folder, environ={})[0] == token  # made once, then read again
    True
    """
    env = os.environ if environ is None else environ
    if token_file is not None:
        try:
            text = Path(token_file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read {token_file}: {exc}", field="--token-file") from None
        token = (text.splitlines() or [""])[0].strip()
        if not token:
            raise InputError(f"{token_file} holds no token", field="--token-file")
        return token, True, None
    if TOKEN_ENV in env:
        token = env[TOKEN_ENV].strip()
        if not token:
            raise InputError("is set but empty", field=TOKEN_ENV)
        return token, True, None
    state.mkdir(parents=True, exist_ok=True)
    path = state / TOKEN_FILE
    if path.exists():  # made by an earlier run with this state: clients keep working
        token = path.read_text(encoding="utf-8").strip()
        if token:
            os.chmod(path, 0o600)
            return token, False, path
    token = secrets.token_urlsafe(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        out.write(token + "\n")
    os.chmod(path, 0o600)  # O_CREAT's mode is masked by the umask, and ignores a file there
    return token, False, path


def check_binding(host: str, explicit: bool) -> None:
    """Refuse to bind beyond the local machine without a token given explicitly.

    >>> check_binding("127.0.0.1", explicit=False)
    >>> check_binding("0.0.0.0", explicit=False)
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: --host: binding to 0.0.0.0 (not a loopback address) needs \
a token given explicitly: --token-file FILE or KB_EXPECT_TOKEN
    """
    from kb_expect.service.config import is_loopback

    if not explicit and not is_loopback(host):
        raise InputError(f"binding to {host} (not a loopback address) needs a token given "
                         f"explicitly: --token-file FILE or {TOKEN_ENV}", field="--host")


def token_checker(token: str) -> Callable[[str | None, Mapping[str, str]], None]:
    """The check of one request against ``token``: a function of the ``Authorization``
    header (or ``None``) and the query parameters that raises :class:`Unauthorized` or
    returns.

    >>> check = token_checker("s3cret")
    >>> check("Bearer s3cret", {})
    >>> check("Bearer wrong", {})
    Traceback (most recent call last):
    ...
    kb_expect.service.auth.Unauthorized: authorization: wrong token
    >>> check("Bearer s3cret", {"token": "s3cret"})
    Traceback (most recent call last):
    ...
    kb_expect.service.auth.Unauthorized: token: a token in the query string is refused \
(URLs are logged); send the header Authorization: Bearer <token>
    """
    expected = token.encode("utf-8")

    def check(header: str | None, query: Mapping[str, str]) -> None:
        named = sorted(k for k in query if k.lower() in QUERY_NAMES)
        if named:
            raise Unauthorized(f"{named[0]}: a token in the query string is refused (URLs "
                               f"are logged); send the header Authorization: Bearer <token>")
        if header is None:
            raise Unauthorized("authorization: missing; send the header "
                               "Authorization: Bearer <token>")
        scheme, _, given = header.partition(" ")
        if scheme.lower() != "bearer" or not given.strip():
            raise Unauthorized("authorization: expected 'Bearer <token>'")
        if not hmac.compare_digest(given.strip().encode("utf-8"), expected):
            raise Unauthorized("authorization: wrong token")

    return check
