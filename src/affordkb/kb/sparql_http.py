"""A client of the SPARQL 1.1 protocol (queries at /query, updates at /update), as `oxigraph serve` answers it.

The standard library's http.client, one keep-alive connection per thread: the store is asked a few times per
request (a scene's version before each query), so a new TCP connection each time would cost more than the
question. The URL is the operator's (`affordkb serve --store-url`), never one a client of the service names.
"""

from __future__ import annotations

import http.client
import json
import threading
from dataclasses import dataclass
from urllib.parse import urlsplit

from affordkb.kb.errors import KBError, StoreUnavailable

LOOPBACK_NAMES = {"localhost", "ip6-localhost", "ip6-loopback"}


@dataclass(frozen=True)
class Endpoint:
    """Where a SPARQL server answers: scheme, host, port and the path its /query and /update hang under."""

    scheme: str
    host: str
    port: int
    path: str

    @classmethod
    def parse(cls, url: str) -> Endpoint:
        """The endpoint of an http:// or https:// URL such as http://127.0.0.1:7878 (ValueError naming the fault)."""
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https"):
            raise ValueError(f"{url!r}: the store URL must start with http:// or https:// (e.g. http://127.0.0.1:7878)")
        if not parts.hostname:
            raise ValueError(f"{url!r}: the store URL names no host (e.g. http://127.0.0.1:7878)")
        if parts.query or parts.fragment or parts.username or parts.password:
            raise ValueError(f"{url!r}: the store URL takes a scheme, host, port and path only")
        try:
            port = parts.port or (443 if parts.scheme == "https" else 80)
        except ValueError as e:
            raise ValueError(f"{url!r}: {e}") from None
        return cls(parts.scheme, parts.hostname, port, parts.path.rstrip("/"))

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}://{host}:{self.port}{self.path}"

    def is_loopback(self) -> bool:
        """Whether the host is this machine only (127.0.0.0/8, ::1, localhost)."""
        import ipaddress

        if self.host.lower() in LOOPBACK_NAMES:
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False


class SparqlClient:
    """Queries and updates to one SPARQL server; every failure to reach it is StoreUnavailable.

    Args:
        url: the server, e.g. http://127.0.0.1:7878 (`oxigraph serve --bind 127.0.0.1:7878`).
        timeout_s: seconds to wait for a connection or an answer.
        retry_after_s: what StoreUnavailable tells a client to wait.
    """

    def __init__(self, url: str, timeout_s: float = 30.0, retry_after_s: int = 1) -> None:
        self.endpoint = Endpoint.parse(url)
        self.timeout_s, self.retry_after_s = timeout_s, retry_after_s
        self._local = threading.local()

    def _connection(self) -> http.client.HTTPConnection:
        conn = getattr(self._local, "conn", None)
        if conn is None:
            kind = http.client.HTTPSConnection if self.endpoint.scheme == "https" else http.client.HTTPConnection
            conn = self._local.conn = kind(self.endpoint.host, self.endpoint.port, timeout=self.timeout_s)
        return conn

    def _post(self, path: str, body: str, content_type: str, accept: str | None = None) -> tuple[int, bytes]:
        headers = {"Content-Type": content_type}
        if accept:
            headers["Accept"] = accept
        # Twice at most: a kept-alive connection the server closed meanwhile fails on first use. Sending an update
        # again is safe here: RemoteStore's updates are conditional on the version they replace, and it reads the
        # version back to learn whether its update landed.
        for attempt in (1, 2):
            conn = self._connection()
            try:
                conn.request("POST", self.endpoint.path + path, body=body.encode("utf-8"), headers=headers)
                reply = conn.getresponse()
                return reply.status, reply.read()
            except (OSError, http.client.HTTPException) as e:
                conn.close()
                self._local.conn = None
                if attempt == 2:
                    raise StoreUnavailable(f"the shared store at {self.endpoint.url} did not answer: "
                                           f"{type(e).__name__}: {e}", self.retry_after_s) from None
        raise AssertionError("unreachable")

    def _checked(self, status: int, data: bytes, what: str) -> bytes:
        if status >= 500:
            raise StoreUnavailable(f"the shared store at {self.endpoint.url} failed on {what} ({status}): "
                                   f"{data[:300].decode('utf-8', 'replace')}", self.retry_after_s)
        if status >= 300:
            raise KBError(f"the shared store at {self.endpoint.url} refused {what} ({status}): "
                          f"{data[:300].decode('utf-8', 'replace')}")
        return data

    def select(self, query: str) -> list[dict[str, dict[str, str]]]:
        """The bindings of a SELECT, as SPARQL's JSON results give them ({"v": {"type", "value", ...}})."""
        status, data = self._post("/query", query, "application/sparql-query", "application/sparql-results+json")
        return json.loads(self._checked(status, data, "a query"))["results"]["bindings"]

    def construct(self, query: str) -> bytes:
        """The N-Triples of a CONSTRUCT."""
        status, data = self._post("/query", query, "application/sparql-query", "application/n-triples")
        return self._checked(status, data, "a query")

    def update(self, update: str) -> None:
        """Run a SPARQL update (Oxigraph runs one as one transaction)."""
        status, data = self._post("/update", update, "application/sparql-update")
        self._checked(status, data, "an update")

    def ping(self) -> None:
        """Raise StoreUnavailable unless the server answers a query."""
        status, data = self._post("/query", "ASK {}", "application/sparql-query", "application/sparql-results+json")
        self._checked(status, data, "a query")

    def close(self) -> None:
        """Close this thread's connection (the others close as their threads end)."""
        conn = getattr(self._local, "conn", None)
        if conn is not None:
            conn.close()
            self._local.conn = None
