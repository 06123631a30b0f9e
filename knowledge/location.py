"""Where the knowledge base lives: ``--kb`` / ``KNOWEXEC_KB`` parsed strictly.

A location is ``:memory:`` (an in-memory Oxigraph store), an ``http(s)://`` URL of a SPARQL
1.1 endpoint (the scheme case-insensitive; a malformed URL is an error, never a folder), or
a folder for the embedded store (created if missing). Any other URL scheme is an error
naming the choices. Without a location: ``KNOWEXEC_KB``, else the user data folder.
"""
from __future__ import annotations

import os
import re
import urllib.parse
from pathlib import Path

from .backends import Backend, OxigraphBackend, SparqlEndpointBackend
from .errors import KnowledgeError


URL_SCHEMES = ("http", "https")
_SCHEME = re.compile(r"([A-Za-z][A-Za-z0-9+.\-]+):(//)?")
_LOCATION_HINT = ("--kb / KNOWEXEC_KB take a folder (the embedded store), :memory:, or a SPARQL 1.1"
                  " endpoint's URL such as http://127.0.0.1:7878")


def endpoint_url(location: str) -> str | None:
    """The SPARQL endpoint URL ``location`` names (scheme in lower case), or None if it is a
    path. A URL of another scheme or a malformed one is a KnowledgeError."""
    m = _SCHEME.match(location)
    if m is None or (m.group(2) is None and m.group(1).lower() not in URL_SCHEMES):
        return None                          # a path (names with a colon, C:\..., ...)
    scheme = m.group(1).lower()
    if scheme not in URL_SCHEMES:
        raise KnowledgeError(
            f"the knowledge base location {location!r} is a URL of the scheme {scheme!r}; knowexec reaches SPARQL"
            f" endpoints over {' or '.join(s + '://' for s in URL_SCHEMES)} only", hint=_LOCATION_HINT)
    return _checked_url(location, scheme)


def _checked_url(location: str, scheme: str) -> str:
    def bad(why: str) -> KnowledgeError:
        return KnowledgeError(f"the knowledge base location {location!r} is not a valid URL: {why}",
                              hint=_LOCATION_HINT)
    if any(c.isspace() or not c.isprintable() for c in location):
        raise bad("it holds spaces or control characters")
    try:
        parts = urllib.parse.urlsplit(location)
        parts.port                            # noqa: B018 - raises for a port that is no number
    except ValueError as exc:
        raise bad(str(exc)) from None
    if not parts.hostname:
        raise bad("it names no host (e.g. http://127.0.0.1:7878)")
    return urllib.parse.urlunsplit((scheme, parts.netloc, parts.path, parts.query, parts.fragment))


def default_location() -> str | Path:
    """``KNOWEXEC_KB`` if set, else the user data folder ``<user_data_dir>/knowexec/kb``."""
    env = os.environ.get("KNOWEXEC_KB")
    if env:
        return env
    import platformdirs
    return Path(platformdirs.user_data_dir("knowexec")) / "kb"


def open_backend(text: str, lock_wait: float, if_locked: str) -> tuple[Backend, str]:
    if text == ":memory:":
        return OxigraphBackend(None), text
    if not text.strip():
        raise KnowledgeError("the knowledge base location is empty", hint=_LOCATION_HINT)
    url = endpoint_url(text)
    if url is not None:
        return SparqlEndpointBackend(url), url
    path = Path(text).expanduser()
    return OxigraphBackend(path, lock_wait=lock_wait, if_locked=if_locked), str(path)
