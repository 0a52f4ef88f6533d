"""`autopilot keygen`: a MAVLink 2 signing key, and what each ground station needs to use it.

The key is the SHA-256 of a random passphrase, because that is how MAVProxy (``signing setup
PASSPHRASE`` / ``signing key PASSPHRASE``, ``mavproxy_signing.passphrase_to_key``) and
QGroundControl's MAVLink 2 signing key setting (per its own unit test; docs/security.md) turn
what a user types into the 32 bytes.
The file holds the 32 raw bytes, owner-only (0600); the passphrase is printed once.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autopilot.gcs.signing import new_passphrase, passphrase_to_key
from autopilot.gcs.signing_files import write_key_file

DEFAULT_KEY_FILE = "~/.config/autopilot/signing.key"


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    kg = sub.add_parser(
        "keygen",
        help="write a MAVLink 2 signing key (0600) and print the passphrase ground stations need",
        description="Write a 32-byte MAVLink 2 signing key, the SHA-256 of a random passphrase, "
        "readable by its owner only, and print the passphrase and the hex key in the forms "
        "MAVProxy and QGroundControl accept. Give the file to the vehicle with --signing-key FILE "
        "or autopilot.gcs.signing.key_file (docs/security.md).",
    )
    kg.add_argument(
        "--out", default=DEFAULT_KEY_FILE, metavar="FILE", help=f"key file (default {DEFAULT_KEY_FILE})"
    )
    kg.add_argument("--force", action="store_true", help="replace an existing key file")


def cmd_keygen(args: argparse.Namespace) -> int:
    path = Path(args.out).expanduser()
    passphrase = new_passphrase()
    key = passphrase_to_key(passphrase)
    try:
        if not path.parent.exists():
            path.parent.mkdir(parents=True, mode=0o700)
        write_key_file(path, key, overwrite=args.force)
    except FileExistsError:
        print(
            f"autopilot: error: --out {path}: expected a new file, it exists (--force replaces it)",
            file=sys.stderr,
        )
        return 2
    except OSError as exc:
        print(
            f"autopilot: error: --out {path}: expected a writable file ({exc.strerror or exc})",
            file=sys.stderr,
        )
        return 2
    print(f"wrote a {len(key)}-byte signing key to {path} (mode 0600)")
    print(f"passphrase:      {passphrase}")
    print(f"key (hex):       {key.hex()}")
    print(f"MAVProxy:        signing key {passphrase}")
    print("                 (`signing setup` works too: the vehicle drops its unsigned offer)")
    print("QGroundControl:  Application Settings > MAVLink > MAVLink 2 Signing: the passphrase")
    print(f"vehicle:         autopilot run --signing-key {path}   (or autopilot.gcs.signing.key_file)")
    print("Keep the passphrase secret: anyone who has it can command the vehicle.")
    return 0
