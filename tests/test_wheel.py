"""The wheel carries the kernels: build it, install it apart, render from that install."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_install_renders(tmp_path):
    wheel_dir = tmp_path / "wheel"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(wheel_dir), str(ROOT)], check=True)
    wheels = list(wheel_dir.glob("clraster-*.whl"))
    assert len(wheels) == 1
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheels[0])], check=True)
    # Run outside the source tree, so only the installed copy can be imported.
    script = (
        "import clraster, sys\n"
        f"assert clraster.__file__.startswith({str(target)!r}), clraster.__file__\n"
        "from clraster.cli import main\n"
        f"sys.exit(main(['render', {str(ROOT / 'configs/scenes/spot.toml')!r}, '-o', "
        f"{str(tmp_path / 'out.png')!r}, '--resolution', '32x24']))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env,
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "out.png").stat().st_size > 0
