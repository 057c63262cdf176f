"""`python -m posebench serve MODULE:CLASS [--tcp PORT]`: serves a Predictor class (constructed
without arguments) over the protocol; `python -m posebench version` prints the SDK and protocol
versions."""

from __future__ import annotations

import argparse
import importlib
import sys

from . import PROTOCOL, __version__
from .protocol import Predictor, serve


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m posebench")
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("serve", help="serve MODULE:CLASS, a posebench.Predictor constructed without arguments")
    s.add_argument("target", metavar="MODULE:CLASS")
    s.add_argument("--tcp", type=int, metavar="PORT", help="serve over TCP on PORT (0: a free one, printed)")
    s.add_argument("--host", default="127.0.0.1")
    sub.add_parser("version", help="print the SDK and protocol versions")
    a = parser.parse_args(argv)
    if a.command == "version":
        print(f"posebench SDK {__version__}, protocol {PROTOCOL}")
        return 0
    module_name, _, class_name = a.target.partition(":")
    if not module_name or not class_name:
        parser.error(f"{a.target!r}: expected MODULE:CLASS, e.g. my_model:MyPredictor")
    sys.path.insert(0, "")
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as e:
        print(f"python -m posebench serve {a.target}: {e}", file=sys.stderr)
        return 2
    predictor = cls()
    if not isinstance(predictor, Predictor):
        print(f"python -m posebench serve {a.target}: {class_name} is not a posebench.Predictor", file=sys.stderr)
        return 2
    serve(predictor, tcp=a.tcp, host=a.host)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
