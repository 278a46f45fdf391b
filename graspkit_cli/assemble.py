"""``graspkit assemble SPEC.yaml``: merge component URDFs into one robot URDF."""
from __future__ import annotations

from pathlib import Path

from .common import sentence, Formatter, add_common, check_out

HELP = "merge component URDFs from a spec file into one robot URDF"


def add_parser(sub) -> None:
    p = sub.add_parser("assemble", help=HELP, formatter_class=Formatter,
                       epilog="exit codes: 0 written (or up to date); 2 bad arguments, a bad spec or a component URDF "
                              "that cannot be merged (the message says which and why)",
                       description=f"{sentence(HELP)}: OUT/<robot>.urdf and its meshes under OUT/meshes/ "
                                   "(the spec format is in assembly/spec.py and docs/design.md).")
    p.add_argument("spec", type=Path, help="assembly spec YAML (components and sensors)")
    p.add_argument("--out", type=Path, default=Path("out") / "assemble", help="output folder")
    p.add_argument("--force", action="store_true", help="rebuild even if the signature says the output is up to date")
    add_common(p, progress=False)


def run(args) -> int:
    check_out(args.out)
    from graspkit.paths import require_file

    require_file(args.spec, "assembly spec")
    from assembly.spec import assemble

    out_path = assemble(args.spec, args.out, use_signature_check=not args.force)
    if not getattr(args, "quiet", False):
        print(out_path)
    return 0
