"""A fingerprint of breakdem's results, to show that a change leaves them bit for bit.

Runs every bundled scene's ``--small`` form headless and the settle benchmark
state (``benchmarks/bench_settle.py``'s set-up, N = 8³, 1500 steps) on the
CPU backend, and writes one SHA-256 per result: each CSV table of a run
folder, each array of its last checkpoint (engine, breakage state, fines)
and the settle state's arrays.  Files that hold wall-clock times or dates
(``run.json``, ``status.json``, the VTK snapshots' headers) are left out.

    python scripts/fingerprint.py --out runs/fingerprint_before.json
    python scripts/fingerprint.py --out runs/fingerprint_after.json --compare runs/fingerprint_before.json

``--compare`` lists every entry that differs and exits 1 if any does.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TABLES = ("mass.csv", "energy.csv", "striker.csv", "breakage_events.csv", "size_distribution.csv")


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _array_digests(prefix, arrays) -> dict[str, str]:
    out = {}
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        out[f"{prefix}:{name}"] = _digest(str((a.dtype.str, a.shape)).encode() + a.tobytes())
    return out


def scene_fingerprint(scene: Path, folder: Path) -> dict[str, str]:
    """Run ``scene``'s small form into ``folder``; the digests of its tables and last checkpoint."""
    cli = "import sys; from breakdem.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [sys.executable, "-c", cli, "run", str(scene), "--small", "--arch", "cpu",
           "--out", str(folder), "--quiet"]
    subprocess.run(cmd, check=True, cwd=ROOT)
    out = {}
    for name in TABLES:
        path = folder / name
        if path.exists():
            out[f"{scene.stem}/{name}"] = _digest(path.read_bytes())
    checkpoints = sorted(folder.rglob("*.npz"))
    for path in checkpoints:
        with np.load(path, allow_pickle=False) as data:
            out.update(_array_digests(f"{scene.stem}/{path.relative_to(folder)}", dict(data)))
    return out


def settle_fingerprint(nside=8, steps=1500) -> dict[str, str]:
    """The settle benchmark's state after ``steps`` steps from its SPEC initial state (CPU, f64)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_settle

    sim = bench_settle.build_simulation(nside, arch="cpu", precision="f64")
    sim.step(steps)
    arrays = dict(sim.particles())
    return _array_digests(f"settle_n{nside ** 3}_{steps}", arrays)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="where to write the fingerprint (JSON)")
    parser.add_argument("--compare", type=Path, help="a fingerprint to compare with")
    parser.add_argument("--scenes", nargs="*", type=Path,
                        default=sorted((ROOT / "scenes").glob("*.toml")), help="scene files (default: all bundled)")
    args = parser.parse_args(argv)
    digests: dict[str, str] = {}
    with tempfile.TemporaryDirectory(prefix="breakdem_fingerprint_") as tmp:
        for scene in args.scenes:
            print(f"running {scene.name} --small", flush=True)
            digests.update(scene_fingerprint(scene, Path(tmp) / scene.stem))
    print("running the settle state", flush=True)
    digests.update(settle_fingerprint())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")
    print(f"{len(digests)} digests written to {args.out}")
    if args.compare is None:
        return 0
    before = json.loads(args.compare.read_text())
    differ = sorted(k for k in before.keys() | digests.keys() if before.get(k) != digests.get(k))
    for key in differ:
        print(f"differs: {key} ({'missing' if key not in digests else 'new' if key not in before else 'changed'})")
    print(f"{len(differ)} of {len(before.keys() | digests.keys())} entries differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
