"""Fetch TSID's C++ library for the benchmark (`make bench`), without touching the environment.

The `libtsid` 1.10.0 wheel on PyPI is a plain C++ payload (headers, libtsid.so, CMake config). It
is published only with a CPython 3.14 tag, although nothing in it depends on the interpreter, and
it was built against `libpinocchio` 4.0.0: against the 4.1.0 that `pin` brings here its
Model/Data layouts differ and it corrupts the heap (the same abort the Python `tsid` bindings show).
So this downloads both wheels by name, checks that libtsid.so links no libpython, and unpacks the
two prefixes into one folder DEST (default build/tsid/prefix). Everything else TSID needs (boost,
coal, urdfdom, eiquadprog, Eigen) comes from the environment's cmeel prefix. The benchmark
program is a separate process, so this Pinocchio never meets the one the package runs with.

usage: python fetch_libtsid.py [DEST]
"""
from __future__ import annotations

import pathlib
import shutil
import subprocess
import sys
import tempfile
import zipfile

WHEELS = {"libtsid": "1.10.0", "libpinocchio": "4.0.0"}


def main() -> int:
    dest = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "build/tsid/prefix").resolve()
    stamp = dest / ".fetched"
    wanted = " ".join(f"{k}=={v}" for k, v in WHEELS.items())
    if stamp.exists() and stamp.read_text() == wanted:
        print(f"{wanted}: {dest}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        staging = pathlib.Path(tmp) / "prefix"
        for name, version in WHEELS.items():
            cmd = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
                   "--python-version", "3.14", "--platform", "manylinux_2_28_x86_64", f"{name}=={version}",
                   "-d", tmp]
            if subprocess.run(cmd, stderr=subprocess.DEVNULL).returncode != 0:
                print(f"fetch_libtsid: could not download {name}=={version} from the package index", file=sys.stderr)
                return 2
            wheel = next(pathlib.Path(tmp).glob(f"{name}-{version}-*.whl"))
            unpacked = pathlib.Path(tmp) / name
            with zipfile.ZipFile(wheel) as z:
                z.extractall(unpacked)
            shutil.copytree(unpacked / "cmeel.prefix", staging, dirs_exist_ok=True)
        needed = subprocess.run(["readelf", "-d", str(staging / "lib" / "libtsid.so")], capture_output=True,
                                text=True).stdout
        if "libpython" in needed:
            print("fetch_libtsid: this libtsid.so depends on libpython; it cannot be used here", file=sys.stderr)
            return 2
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(dest, ignore_errors=True)
        shutil.move(str(staging), str(dest))
        stamp.write_text(wanted)
    print(f"{wanted}: {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
