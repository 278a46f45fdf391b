"""``graspkit assemble SPEC.yaml --out DIR``: the assembly subcommand (wired in by sim_eval.cli)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from assembly.errors import AssemblyError
from assembly.spec import assemble

__all__ = ["add_arguments", "run"]

logger = logging.getLogger(__name__)

DEFAULT_OUT = Path("out") / "assemble"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``assemble`` arguments: ``spec``, ``--out``, ``--force``, ``--quiet``."""
    parser.add_argument("spec", type=Path, help="assembly spec YAML (components and sensors)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output folder for the merged URDF and its meshes (default {DEFAULT_OUT})")
    parser.add_argument("--force", action="store_true",
                        help="rebuild even if the signature says the output is up to date")
    try:
        parser.add_argument("--quiet", action="store_true", help="print nothing on success")
    except argparse.ArgumentError:
        pass  # the parent parser already has --quiet


def run(args: argparse.Namespace) -> int:
    """Run ``assemble``; return the exit code (0 ok, 1 the assembly failed)."""
    try:
        out_path = assemble(args.spec, args.out, use_signature_check=not args.force)
    except AssemblyError as exc:
        logger.error("assemble failed: %s", exc)
        return 1
    if not getattr(args, "quiet", False):
        print(out_path)
    return 0
