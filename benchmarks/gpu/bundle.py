"""Pack wheels into parts small enough to travel to the GPU machine, and unpack them there.

The GPU machine reaches no package index and each call to it carries at most 64 MiB, the project's
own files included. So ``pack`` unzips the wheels into one ``site-packages`` tree (as ``pip install
--target`` would, no installer needed on the other side), drops what a CUDA run never loads (Warp's
CPU compiler ``warp-clang.so``, Warp's examples and their assets), compresses it with xz and cuts
it into parts of at most ``--part-mib``. Each part lands in its own folder ``call_<k>`` with the
manifest, so each call carries one folder. ``unpack`` checks the parts' SHA-256 against the
manifest, joins them and extracts the tree.

    python benchmarks/gpu/bundle.py pack --wheels .gpu/wheels --out .gpu --part-mib 40
    python benchmarks/gpu/bundle.py unpack --parts /tmp/vmts_gpu/parts --site /tmp/vmts_gpu/site
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import lzma
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

MANIFEST = "bundle.json"
DROP = ("warp/bin/warp-clang.so", "warp/examples/")
"""Paths inside the wheels that a CUDA run never loads (Warp without warp-clang runs on CUDA only)."""


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def build_site_tar(wheels: list[Path]) -> tuple[bytes, list[str]]:
    """An uncompressed tar of the wheels' files (``DROP`` left out), and the wheels' names.

    Raises:
        SystemExit: a file is not a wheel, or two wheels hold different files at the same path.
    """
    buf, seen = io.BytesIO(), {}
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for wheel in sorted(wheels):
            if not zipfile.is_zipfile(wheel):
                raise SystemExit(f"{wheel} is not a wheel (zip) file")
            with zipfile.ZipFile(wheel) as z:
                for info in z.infolist():
                    name = info.filename
                    top, _, rest = name.partition("/")
                    if top.endswith(".data"):  # <dist>.data/purelib|platlib/...: into the site, the rest unused
                        kind, _, inner = rest.partition("/")
                        if kind not in ("purelib", "platlib"):
                            continue
                        name = inner
                    if info.is_dir() or any(name == d or name.startswith(d) for d in DROP):
                        continue
                    data = z.read(info)
                    if name in seen:  # a meta-package may ship its core's files, byte for byte (mujoco)
                        if seen[name][1] == _sha256(data):
                            continue
                        raise SystemExit(f"{name} differs between {seen[name][0]} and {wheel.name}: keep one version")
                    seen[name] = (wheel.name, _sha256(data))
                    ti = tarfile.TarInfo(name)
                    ti.size, ti.mtime = len(data), 0
                    ti.mode = 0o755 if (info.external_attr >> 16) & 0o111 or name.endswith(".so") else 0o644
                    tar.addfile(ti, io.BytesIO(data))
    return buf.getvalue(), [w.name for w in sorted(wheels)]


def pack(wheels_dir: Path, out: Path, part_mib: float, preset: int = 6) -> dict:
    """Write ``out/call_<k>/part_<k>`` and the manifest into each; returns the manifest.

    Raises:
        SystemExit: no wheels, or a part size under 1 MiB.
    """
    if not part_mib > 0:
        raise SystemExit(f"--part-mib is {part_mib}, expected a size > 0 (MiB)")
    wheels = sorted(wheels_dir.glob("*.whl"))
    if not wheels:
        raise SystemExit(f"no .whl files in {wheels_dir}")
    tar, names = build_site_tar(wheels)
    blob = lzma.compress(tar, preset=preset)
    size = int(part_mib * 2**20)
    parts = [blob[i : i + size] for i in range(0, len(blob), size)]
    for old in out.glob("call_*"):
        shutil.rmtree(old)
    manifest = {
        "wheels": names,
        "dropped": list(DROP),
        "tar_bytes": len(tar),
        "xz_bytes": len(blob),
        "xz_sha256": _sha256(blob),
        "parts": [{"name": f"part_{k + 1}", "bytes": len(p), "sha256": _sha256(p)} for k, p in enumerate(parts)],
    }
    for k, p in enumerate(parts):
        folder = out / f"call_{k + 1}"
        folder.mkdir(parents=True)
        (folder / f"part_{k + 1}").write_bytes(p)
        (folder / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def unpack(parts_dir: Path, site: Path) -> dict:
    """Check, join and extract the parts gathered in ``parts_dir`` into ``site``; returns the manifest.

    Raises:
        SystemExit: the manifest or a part is missing, or a checksum differs (the part named).
    """
    manifest_path = parts_dir / MANIFEST
    if not manifest_path.is_file():
        raise SystemExit(f"no {MANIFEST} in {parts_dir}: no part has arrived yet")
    manifest = json.loads(manifest_path.read_text())
    missing = [p["name"] for p in manifest["parts"] if not (parts_dir / p["name"]).is_file()]
    if missing:
        raise SystemExit(f"parts {missing} have not arrived in {parts_dir} (of {len(manifest['parts'])})")
    chunks = []
    for p in manifest["parts"]:
        data = (parts_dir / p["name"]).read_bytes()
        if _sha256(data) != p["sha256"]:
            raise SystemExit(f"{p['name']} is damaged: its SHA-256 differs from the manifest's; send it again")
        chunks.append(data)
    blob = b"".join(chunks)
    if _sha256(blob) != manifest["xz_sha256"]:
        raise SystemExit("the joined parts differ from the packed bundle (SHA-256); pack and send them again")
    site.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(lzma.decompress(blob)), mode="r") as tar:
        tar.extractall(site, filter="data")
    return manifest


def travelling_tree(root: Path) -> tuple[int, dict[str, int]]:
    """Bytes of what a call to the GPU machine carries from ``root`` (tracked and untracked-not-ignored
    files), and the bytes under each top folder."""
    out = subprocess.run(
        ["git", "-C", str(root), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        capture_output=True,
        check=True,
    ).stdout.decode()
    total, folders = 0, {}
    for name in filter(None, out.split("\0")):
        path = root / name
        if path.is_file() and not path.is_symlink():
            size = path.stat().st_size
            total += size
            top = name.split("/")[0] if "/" in name else "."
            folders[top] = folders.get(top, 0) + size
    return total, dict(sorted(folders.items(), key=lambda kv: -kv[1]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("pack", help="wheels -> xz parts, one folder per call")
    p.add_argument("--wheels", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--part-mib", type=float, required=True)
    p.add_argument("--preset", type=int, default=6, help="xz preset 0-9")
    u = sub.add_parser("unpack", help="parts -> site-packages tree")
    u.add_argument("--parts", type=Path, required=True)
    u.add_argument("--site", type=Path, required=True)
    t = sub.add_parser("tree", help="MiB that a call carries from this checkout, and the part size left")
    t.add_argument("--limit-mib", type=float, default=64.0)
    t.add_argument("--margin-mib", type=float, default=1.0)
    args = ap.parse_args(argv)
    if args.cmd == "tree":
        total, folders = travelling_tree(Path.cwd())
        left = args.limit_mib - args.margin_mib - total / 2**20
        biggest = ", ".join(f"{k} {v / 2**20:.1f}" for k, v in list(folders.items())[:4])
        print(f"{left:.1f}")
        print(
            f"the checkout carries {total / 2**20:.1f} MiB ({biggest} MiB); {left:.1f} MiB left for a part",
            file=sys.stderr,
        )
        return 0
    if args.cmd == "pack":
        m = pack(args.wheels, args.out, args.part_mib, args.preset)
        print(
            f"packed {len(m['wheels'])} wheels: tar {m['tar_bytes'] / 2**20:.1f} MiB -> xz {m['xz_bytes'] / 2**20:.1f} "
            f"MiB in {len(m['parts'])} parts of at most {args.part_mib:g} MiB"
        )
    else:
        m = unpack(args.parts, args.site)
        print(f"unpacked {len(m['wheels'])} wheels into {args.site}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
