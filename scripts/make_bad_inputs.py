"""Write the bad-input corpus of the tests: small files that graspkit must refuse with a typed,
explained error, or handle safely.

    python scripts/make_bad_inputs.py --out DIR      # writes DIR/<case>.<ext>, prints the list

``make_corpus(folder)`` returns ``{case: path}``; tests/test_bad_inputs.py runs each case through
the CLI and the API.  Every file is made here from a few bytes (nothing is copied in).
"""
from __future__ import annotations

import argparse
import os
import struct
from pathlib import Path

BOX_OBJ = """v -0.025 -0.04 0
v 0.025 -0.04 0
v 0.025 0.04 0
v -0.025 0.04 0
v -0.025 -0.04 0.12
v 0.025 -0.04 0.12
v 0.025 0.04 0.12
v -0.025 0.04 0.12
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
"""


def _box_scaled(k: float) -> str:
    out = []
    for line in BOX_OBJ.splitlines():
        if line.startswith("v "):
            x, y, z = (float(t) * k for t in line.split()[1:])
            out.append(f"v {x:.6f} {y:.6f} {z:.6f}")
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def make_corpus(folder: str | os.PathLike) -> dict[str, Path]:
    """Write every case into ``folder``; returns ``{case: path}``."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    files: dict[str, tuple[str, bytes]] = {  # case: (file name, bytes)
        # meshes
        "garbage_bytes": ("garbage_bytes.obj", bytes((i * 73 + 41) % 256 for i in range(3000))),
        "garbage_stl": ("garbage_stl.stl", bytes((i * 151 + 7) % 256 for i in range(3000))),
        "points_only": ("points_only.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                               b"property float z\nend_header\n0 0 0\n0.1 0 0\n0 0.1 0\n"),
        "empty": ("empty.obj", b""),
        "nan_vertex": ("nan_vertex.obj", BOX_OBJ.replace("v 0.025 0.04 0.12", "v nan 0.04 0.12").encode()),
        "index_out_of_range": ("index_out_of_range.obj", (BOX_OBJ + "f 1 2 99\n").encode()),
        "degenerate_only": ("degenerate_only.obj", b"v 0 0 0\nv 0.01 0 0\nv 0.02 0 0\nf 1 2 3\n"),
        "single_triangle": ("single_triangle.obj", b"v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"),
        "millimetres": ("millimetres.obj", _box_scaled(1000.0).encode()),
        "box": ("box.obj", BOX_OBJ.encode()),
        # names that must not leave --out or collide with the batch's files
        "dots": ("...obj", BOX_OBJ.encode()),
        "summary_csv": ("summary.csv.obj", BOX_OBJ.encode()),
        "batch_json": ("batch.json.obj", BOX_OBJ.encode()),
        "space name": ("space name.obj", BOX_OBJ.encode()),
        # side files
        "scales_binary": ("scales_binary.csv", b"\x00\x01\xff\xfeobject,scale\n\x89PNG"),
        "scales_bad_column": ("scales_bad_column.csv", b"object,size\nbox,1\n"),
        "scales_bad_value": ("scales_bad_value.csv", b"object,scale\nbox,-1\n"),
        "gripper_malformed": ("gripper_malformed.yaml", b"name: broken\nurdf: [unclosed\n  root_link: : :\n"),
        "gripper_binary": ("gripper_binary.yaml", b"\x89PNG\r\n\x1a\n\x00\x00\xff"),
        "spec_garbage": ("spec_garbage.yaml", bytes((i * 97 + 3) % 256 for i in range(500))),
        "spec_malformed": ("spec_malformed.yaml", b"components: [\n  - type: arm\n"),
        "spec_not_mapping": ("spec_not_mapping.yaml", b"- just\n- a list\n"),
    }
    out: dict[str, Path] = {}
    for case, (fname, data) in files.items():
        (d / fname).write_bytes(data)
        out[case] = d / fname
    # a binary STL with NaN coordinates (one triangle)
    stl = bytearray(80) + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, float("nan"), 0, 0, 0, 1, 0, 0)
    (d / "nan.stl").write_bytes(bytes(stl))
    out["nan_stl"] = d / "nan.stl"
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="folder for the corpus")
    args = ap.parse_args()
    for case, path in make_corpus(args.out).items():
        print(f"{case:22s} {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
