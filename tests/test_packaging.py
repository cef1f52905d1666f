"""The wheel installs one namespace, touchstack.*, and nothing under bare names owned by other PyPI projects."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_has_only_the_touchstack_namespace(tmp_path: Path) -> None:
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(tmp_path), str(ROOT)], check=True)
    (wheel,) = tmp_path.glob("touchstack-*.whl")
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert tops == {"touchstack", next(t for t in tops if t.endswith(".dist-info"))}
    names = zipfile.ZipFile(wheel).namelist()
    for layer in ("drivers", "emulators", "control", "perception", "apps"):
        assert f"touchstack/{layer}/__init__.py" in names
    assert not any(n.startswith(("control/", "drivers/", "perception/", "apps/", "emulators/")) for n in names)


def test_import_drivers_loads_no_hardware_library() -> None:
    code = ("import sys, touchstack.drivers, touchstack.control; "
            "bad = [m for m in ('pyrealsense2', 'smbus2', 'spidev', 'pybullet', 'zenoh') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_mypy_strict_drivers() -> None:
    out = subprocess.run([sys.executable, "-m", "mypy", "--strict", "drivers/"], cwd=ROOT, capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stdout
