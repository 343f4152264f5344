"""Command line: ``python -m ftdsc_blocks reproduce --out DIR``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="ftdsc-blocks", description="Finite-time dynamic surface control blocks."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's Section IV: Figures 1-6, metrics, claims"
    )
    rep.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    rep.add_argument("--horizon41", type=float, default=5.0, help="Example 4.1 horizon (s)")
    rep.add_argument("--horizon42", type=float, default=15.0, help="Example 4.2 horizon (s)")
    args = parser.parse_args(argv)
    for name in ("horizon41", "horizon42"):
        if getattr(args, name) <= 0:
            parser.error(f"--{name} must be positive")

    from .reproduce import reproduce

    result = reproduce(args.out, args.horizon41, args.horizon42)
    for row in result["metrics"]:
        print(f"{row['run']}: {row['nfev']} RHS evaluations, {row['wall_time']:.2f} s")
    for claim in result["claims"]:
        print(f"[{claim['verdict']}] {claim['run']}")
    print(
        f"wrote {len(result['figures'])} figures and 2 tables to {args.out}/ "
        f"in {result['wall_time']:.1f} s"
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
