"""A local Ray cluster that stays local (``hydra/launcher=ray`` without an address).

Ray's core processes (GCS, raylet, workers) run gRPC servers that bind to every interface of
their network namespace, whatever ``_node_ip_address`` says; ``ray.init`` also writes a
token into ``~/.ray/auth_token`` on Ray 2.61 and later. So before it starts a cluster of its
own, the multirun process moves into a new network namespace that has only the loopback
interface (Linux ``unshare(CLONE_NEWNET)``, inside a new user namespace when not root): every
listener of the cluster is then on 127.0.0.1, unreachable from other machines (tested), and
the cluster's processes, all children of this one, share it. The token is a fresh one in the
environment (``RAY_AUTH_TOKEN``), unless the user set one. The dashboard stays off unless
``hydra.launcher.ray.init.include_dashboard=true``. Ray still writes its session logs and
sockets under ``/tmp/ray`` (``hydra.launcher.ray.init._temp_dir`` moves them).

Where the kernel refuses the namespaces (no user namespaces for this user), the cluster
starts as Ray starts it, with one line saying that it listens on every interface.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import fcntl
import os
import secrets
import socket
import struct
import sys

CLONE_NEWUSER = 0x10000000
CLONE_NEWNET = 0x40000000
SIOCGIFFLAGS, SIOCSIFFLAGS, IFF_UP = 0x8913, 0x8914, 0x1

_ISOLATED: list[bool] = []


def _unshare(flags: int) -> None:
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if libc.unshare(flags) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err))


def _write(path: str, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)


def _loopback_up() -> None:
    """Bring up ``lo`` in this (new) network namespace, where it starts down."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        request = struct.pack("16sH", b"lo", 0)
        flags = struct.unpack("16sH", fcntl.ioctl(s, SIOCGIFFLAGS, request)[:18])[1]
        fcntl.ioctl(s, SIOCSIFFLAGS, struct.pack("16sH", b"lo", flags | IFF_UP))


def isolate_network() -> str | None:
    """Move this process into a network namespace of its own with only loopback (once).
    Returns None on success, else the reason it could not."""
    if _ISOLATED:
        return None
    if not sys.platform.startswith("linux"):
        return f"network namespaces need Linux (this is {sys.platform})"
    uid, gid = os.geteuid(), os.getegid()
    try:
        if uid == 0:
            _unshare(CLONE_NEWNET)
        else:
            _unshare(CLONE_NEWUSER | CLONE_NEWNET)
            _write("/proc/self/setgroups", "deny")
            _write("/proc/self/uid_map", f"{uid} {uid} 1")
            _write("/proc/self/gid_map", f"{gid} {gid} 1")
        _loopback_up()
    except OSError as e:
        reason = os.strerror(e.errno) if e.errno else str(e)
        if e.errno == errno.EINVAL:
            reason += " (a process with threads cannot enter a new user namespace)"
        return f"unshare: {reason}"
    _ISOLATED.append(True)
    return None


def prepare(init) -> list[str]:
    """Settings for a local cluster in ``init`` (``hydra.launcher.ray.init``, a DictConfig
    open for writing); returns lines to print (what could not be kept local)."""
    notes = []
    if init.get("include_dashboard") is None:
        init["include_dashboard"] = False
    if not any(os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")) and \
            not os.path.exists(os.path.expanduser("~/.ray/auth_token")):
        os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)  # not written to the home folder
    why = isolate_network()
    if why is None:
        init.setdefault("_node_ip_address", "127.0.0.1")
    else:
        notes.append(f"esnsweep: the local Ray cluster could not get a network namespace of its "
                     f"own ({why}): Ray's processes listen on every interface of this machine, "
                     f"behind Ray's token authentication")
    return notes
