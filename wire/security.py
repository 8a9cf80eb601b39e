"""Identities, roles and the zenoh TLS + access-control settings of a secure robot link.

A keys directory (made by ``salamander keys init``) holds ``ca.crt`` and, per identity, a
certificate ``<name>.crt`` (and, where that identity runs, its key ``<name>.key``). The name is
the certificate's common name and starts with its role: ``robot-<id>``, ``planner-<id>``,
``operator[-<who>]``, ``observer[-<who>]``, ``router[-<who>]``. The certificates present in the
directory are the roster from which every process builds the same zenoh ACL.

In a secure session every sample is published on its protocol key followed by one more chunk,
the sender's name (``salamander/<id>/cmd/planner-<id>``), and the ACL lets each identity put only
on keys ending in its own name. The key a sample arrives on therefore names its authenticated
sender: this is how the onboard binds the command lease to an identity and accepts RESET and ARM
from operators only. Pure: the only I/O is listing the directory. docs/security.md.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wire.protocol.keys import PREFIX, validate_name

#: Roles in the order of the role table in docs/security.md.
ROLES = ("robot", "planner", "operator", "observer", "router")
#: Roles whose name carries the robot id they belong to (``robot-<id>``, ``planner-<id>``).
ROBOT_ROLES = ("robot", "planner")
CA_CERT = "ca.crt"
CA_KEY = "ca.key"


class SecurityError(ValueError):
    """A keys directory, an identity or an endpoint that cannot make a secure link."""


@dataclass(frozen=True)
class SecurityConfig:
    """``link.security``: the keys directory (null: plaintext), the identity to use (null: the
    command's own role), and ``insecure`` (the onboard may listen off loopback in plaintext)."""

    dir: str | None = None
    identity: str | None = None
    insecure: bool = False


def common_name(role: str, who: str | None = None) -> str:
    """The certificate name of ``role`` (for robot/planner ``who`` is the robot id)."""
    if role not in ROLES:
        raise SecurityError(f"unknown role {role!r}: use one of {', '.join(ROLES)}")
    if role in ROBOT_ROLES and not who:
        raise SecurityError(f"role {role!r} needs a robot id (its name is {role}-<robot id>)")
    if who is None or who == role or who.startswith(role + "-"):
        name = who or role
    else:
        name = f"{role}-{who}"
    return validate_name(name, "identity name")


def role_of(name: str) -> str:
    """The role a certificate name starts with; SecurityError if it starts with none."""
    head = name.split("-", 1)[0]
    if head not in ROLES or (head in ROBOT_ROLES and "-" not in name):
        raise SecurityError(
            f"identity {name!r} does not name its role: use robot-<id>, planner-<id>, "
            "operator[-<who>], observer[-<who>] or router[-<who>]"
        )
    return head


def robot_of(name: str) -> str | None:
    """The robot id of a ``robot-<id>`` or ``planner-<id>`` name (None for other roles)."""
    return name.split("-", 1)[1] if role_of(name) in ROBOT_ROLES else None


def may_command(name: str, robot_id: str) -> bool:
    """True if ``name`` may send commands to ``robot_id`` (its planner, or an operator)."""
    role = role_of(name)
    return role == "operator" or (role == "planner" and robot_of(name) == robot_id)


def is_operator(name: str) -> bool:
    """True if ``name`` has the operator role (RESET and ARM are accepted from it only)."""
    return role_of(name) == "operator"


def roster(directory: str | Path) -> list[str]:
    """The identity names of the certificates in ``directory`` (sorted), checked by role."""
    d = Path(directory)
    if not (d / CA_CERT).is_file():
        raise SecurityError(
            f"{d}: no {CA_CERT}; create the keys with `salamander keys init {d} --robot-id ID`"
        )
    names = sorted(p.stem for p in d.glob("*.crt") if p.name != CA_CERT)
    for name in names:
        role_of(name)
    return names


def identity_files(directory: str | Path, name: str) -> tuple[Path, Path, Path]:
    """(ca.crt, <name>.crt, <name>.key) of ``name`` in ``directory``; SecurityError naming the
    missing file and how to make it."""
    d = Path(directory)
    roster(d)
    files = (d / CA_CERT, d / f"{name}.crt", d / f"{name}.key")
    for f in files:
        if not f.is_file():
            raise SecurityError(
                f"{f} is missing: identity {name!r} needs its certificate and key in {d} "
                f"(`salamander keys add {name} --role {role_of(name)} --dir DIR` on the machine "
                "with the CA, then copy them)"
            )
    return files


def sender_key(key: str, name: str) -> str:
    """The key ``name`` publishes ``key`` on in a secure session."""
    return f"{key}/{name}"


def split_sender(key: str) -> tuple[str, str]:
    """(protocol key, sender name) of a key published in a secure session."""
    base, _, name = key.rpartition("/")
    return base, name


def is_loopback(endpoint: str) -> bool:
    """True if ``endpoint`` (``proto/host:port``) is on the loopback interface only."""
    _proto, _, rest = endpoint.partition("/")
    host = rest.rpartition(":")[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def tls_endpoints(endpoints: list[str], what: str) -> list[str]:
    """``endpoints`` for a secure session: ``tcp/`` becomes ``tls/``; other protocols refused."""
    out = []
    for ep in endpoints:
        proto, _, rest = ep.partition("/")
        if proto == "tcp":
            out.append(f"tls/{rest}")
        elif proto == "tls":
            out.append(ep)
        else:
            raise SecurityError(
                f"{what} endpoint {ep!r}: a secure link uses tls/<host>:<port> (or tcp/, which "
                "becomes tls/)"
            )
    return out


def tls_settings(directory: str | Path, name: str) -> dict[str, Any]:
    """zenoh config entries (path -> value) for mutual TLS as identity ``name``."""
    ca, cert, key = (str(p.resolve()) for p in identity_files(directory, name))
    tls = "transport/link/tls"
    return {
        f"{tls}/root_ca_certificate": ca,
        f"{tls}/listen_certificate": cert,
        f"{tls}/listen_private_key": key,
        f"{tls}/connect_certificate": cert,
        f"{tls}/connect_private_key": key,
        # One switch for both sides: listeners demand a client certificate, clients send theirs.
        f"{tls}/enable_mtls": True,
        f"{tls}/verify_name_on_connect": True,
    }


def _rule(rule_id: str, flow: str, messages: list[str], keys: list[str]) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": "allow",
        "flows": [flow],
        "messages": messages,
        "key_exprs": keys,
    }


def _grants(name: str) -> tuple[list[str], list[str]]:
    """(keys ``name`` may put, keys it may receive and subscribe to)."""
    role = role_of(name)
    root = f"{PREFIX}/{robot_of(name)}" if role in ROBOT_ROLES else f"{PREFIX}/*"
    if role == "robot":
        puts = [f"{root}/state/{name}", f"{root}/heartbeat/onboard/{name}"]
        puts.append(f"{root}/mocap/*/{name}")
    elif role == "planner":
        puts = [f"{root}/cmd/{name}", f"{root}/heartbeat/offboard/{name}"]
    elif role == "operator":
        # Operators stop, reset and arm any robot, and drive one by hand (teleop) under the lease.
        puts = [f"{root}/estop/{name}", f"{root}/heartbeat/offboard/{name}", f"{root}/cmd/{name}"]
    elif role == "observer":
        puts = []
    else:  # router: forwards for everyone, so it is trusted with everything
        puts = [f"{PREFIX}/**"]
    return puts, [f"{root}/**"]


def acl_config(names: list[str]) -> dict[str, Any]:
    """zenoh ``access_control`` for the roster ``names``: default deny, one policy per name.

    Each identity may put only on its own keys (ingress), receive its robot's keys (egress, for
    operators, observers and routers every robot's) and declare subscribers on what it receives
    in both directions (publishers must learn of a subscriber or they never send).
    """
    rules, subjects, policies = [], [], []
    for name in names:
        puts, reads = _grants(name)
        ids = [f"{name}/subscribe-in", f"{name}/subscribe-out", f"{name}/receive"]
        rules.append(_rule(ids[0], "ingress", ["declare_subscriber"], reads))
        rules.append(_rule(ids[1], "egress", ["declare_subscriber"], reads))
        rules.append(_rule(ids[2], "egress", ["put"], reads))
        if puts:
            ids.append(f"{name}/put")
            rules.append(_rule(ids[3], "ingress", ["put"], puts))
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"id": name, "rules": ids, "subjects": [name]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
