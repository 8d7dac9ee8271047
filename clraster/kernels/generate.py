"""Write kernels/modes.h from clraster/modes.py: `python -m clraster.kernels.generate`."""

from pathlib import Path

from clraster.modes import header

HEADER_PATH = Path(__file__).resolve().parent / "modes.h"

if __name__ == "__main__":
    HEADER_PATH.write_text(header())
    print(f"wrote {HEADER_PATH}")
