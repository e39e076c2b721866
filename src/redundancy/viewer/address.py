"""The address the viewer listens on: normalised once, checked as the server binds it.

``--host`` arrives as typed: ``[::1]`` (an IPv6 address in URL brackets),
``localhost `` (a stray blank), ``::ffff:127.0.0.1`` (an IPv4 address written as
IPv6). :func:`listen_host` turns it into the one string that is then checked,
served and shown; :func:`check_listen_host` binds a socket to it the way the
server does (asyncio's ``create_server``: every address the name resolves to,
IPv6 sockets IPv6-only), so that an address that cannot be served is refused in
one line instead of the server trying port after port and never listening.
"""

from __future__ import annotations

import ipaddress
import socket

from ..errors import InputError

__all__ = ["check_listen_host", "is_loopback_host", "listen_host", "url_host"]

_BLANKS = " \t\r\n"


def listen_host(host: str) -> str:
    """``host`` as the server is given it: blanks and URL brackets removed, an IP
    address in its canonical form, an IPv4-mapped IPv6 address (``::ffff:a.b.c.d``)
    as the IPv4 address it stands for, a name in lower case.

    Raises:
        InputError: an empty host, or brackets around something that is no IPv6 address.
    """
    if not isinstance(host, str):
        raise InputError(f"the host must be text, got {type(host).__name__}")
    text = host.strip(_BLANKS)
    bracketed = text.startswith("[") and text.endswith("]")
    if bracketed:
        text = text[1:-1].strip(_BLANKS)
    if not text:
        raise InputError("the host is empty: give an address of this machine (default 127.0.0.1)")
    try:
        address = ipaddress.ip_address(text)
    except ValueError:
        if bracketed:
            raise InputError(f"host {host!r}: brackets hold an IPv6 address only") from None
        return text.lower()
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        return str(address.ipv4_mapped)
    return str(address)


def is_loopback_host(host: str) -> bool:
    """Whether ``host`` (normalised by :func:`listen_host`) names this machine's loopback
    interface only."""
    try:
        text = listen_host(host)
    except InputError:
        return False
    if text == "localhost":
        return True
    try:
        return ipaddress.ip_address(text).is_loopback
    except ValueError:
        return False


def url_host(host: str) -> str:
    """``host`` as it is written in a URL (an IPv6 address in brackets)."""
    return f"[{host}]" if ":" in host else host


def check_listen_host(host: str) -> None:
    """Bind a socket to every address ``host`` resolves to, as the server will
    (``socket.AI_PASSIVE``, ``SO_REUSEADDR``, IPv6 sockets IPv6-only), on a port the
    system picks; close them again.

    Raises:
        InputError: the name does not resolve, or an address cannot be bound (not an
            address of this machine, or not one a server can listen on); one line
            naming ``--host`` and the system's reason.
    """
    try:
        infos = socket.getaddrinfo(
            host, 0, socket.AF_UNSPEC, socket.SOCK_STREAM, 0, socket.AI_PASSIVE
        )
        if not infos:
            raise OSError("no address")
        for family, kind, proto, _, address in infos:
            with socket.socket(family, kind, proto) as s:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                if family == socket.AF_INET6 and hasattr(socket, "IPPROTO_IPV6"):
                    s.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
                s.bind(address)
    except (OSError, UnicodeError, ValueError) as exc:  # ValueError: a NUL in the name
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise InputError(
            f"cannot listen on --host {host}: {reason}; give an address of this machine "
            "(default 127.0.0.1)"
        ) from None
