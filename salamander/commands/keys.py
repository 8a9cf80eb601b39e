"""`salamander keys`: the CA and the identity certificates of a secure robot link.

``keys init DIR --robot-id ID [...]`` makes a CA and, for each robot, ``robot-<id>`` and
``planner-<id>``, plus ``operator``, ``observer`` and ``router``; ``keys add NAME --role ROLE``
signs one more (or replaces one: a rotation). Keys are 0600; an existing DIR is never overwritten
without ``--force``. Copy to each machine ``ca.crt``, every ``*.crt`` (the roster from which the
access control is built) and only its own ``<name>.key``; ``ca.key`` stays on the machine that
signs. docs/security.md has the steps. Exit codes: 0 done, 2 bad flags or directory.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from salamander.common import UsageError

ROLES = ("robot", "planner", "operator", "observer", "router")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander keys init` and `salamander keys add`."""
    sub = parser.add_subparsers(dest="keys_command", metavar="ACTION", required=True)
    init = sub.add_parser(
        "init",
        help="create a CA and the identities of one or more robots",
        description="Create DIR with a CA and, per --robot-id, robot-<id> and planner-<id>, "
        "plus operator, observer and router.",
    )
    init.add_argument("dir", metavar="DIR", help="directory to create (must be new or empty)")
    init.add_argument(
        "--robot-id",
        action="append",
        required=True,
        metavar="ID",
        help="robot id (repeatable; one robot-<id> and planner-<id> each)",
    )
    init.add_argument(
        "--force", action="store_true", help="replace every key and certificate in DIR"
    )
    add = sub.add_parser(
        "add",
        help="sign one more identity (or replace one: key rotation)",
        description="Sign a new key pair for NAME with the CA in --dir. The name gets the role "
        "as prefix: `keys add alice --role operator` makes operator-alice; `keys add B --role "
        "robot` makes robot-B.",
    )
    add.add_argument("name", metavar="NAME", help="who the identity is for (or its full name)")
    add.add_argument("--role", required=True, choices=ROLES, help="the identity's role")
    add.add_argument("--dir", required=True, metavar="DIR", help="the keys directory with the CA")
    for p in (init, add):
        p.add_argument(
            "--host",
            action="append",
            default=[],
            metavar="HOST",
            help="address or DNS name the identity listens on, besides localhost and "
            "127.0.0.1 (repeatable; clients check it: give the robot's and the router's)",
        )
        p.add_argument(
            "--days", type=int, default=365, help="certificate validity in days (default 365)"
        )


def run(args: argparse.Namespace) -> int:
    """Create the keys; print what was made."""
    from wire.keystore import add_identity, init_keys
    from wire.security import SecurityError, common_name

    if not 1 <= args.days <= 36500:
        raise UsageError(f"--days {args.days}: use 1..36500")
    hosts = tuple(args.host)
    try:
        if args.keys_command == "init":
            directory = Path(args.dir)
            names = init_keys(directory, args.robot_id, hosts, args.force, args.days)
            print(f"keys in {directory}: ca.crt, ca.key (keep it off the robots)")
            for name in names:
                print(f"  {name}.crt {name}.key")
            return 0
        name = common_name(args.role, args.name)
        cert, key = add_identity(Path(args.dir), name, hosts, args.days)
    except (SecurityError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    print(f"{name}: {cert} {key}; copy {cert.name} to every machine (the roster) and restart them")
    return 0
