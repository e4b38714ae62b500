"""``armd http-token``: the token web clients must show when the page is served on a non-loopback address."""

from __future__ import annotations

import argparse
import sys

from armd.cli.common import EXIT_FAILURE, EXIT_OK, add_verb
from armd.rpc.tokens import ensure_token, token_path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the http-token verb."""
    add_verb(
        subparsers,
        "http-token",
        run_http_token,
        summary="print the web API's token (creating it in the state directory if there is none)",
        description="Print the token web clients must show when the page is served on a non-loopback address, "
        "creating it in the state directory if there is none.",
    )


def run_http_token(args: argparse.Namespace) -> int:
    """Print the token on stdout (and, on stderr, where it lives and whether it is new)."""
    try:
        token, created = ensure_token()
    except OSError as exc:
        sys.stderr.write(f"armd: cannot create the web token at {token_path()}: {exc}\n")
        return EXIT_FAILURE
    print(token)
    sys.stderr.write(f"armd: {'created' if created else 'existing'} token in {token_path()}; "
                     "open the page as http://HOST:PORT/#token=<token>\n")
    return EXIT_OK
