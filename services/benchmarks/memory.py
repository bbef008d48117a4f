"""``make bench-memory``: what the worst accepted upload costs a worker, above idle.

Builds the largest photos the gateway accepts (``Settings.max_pixels``): the demo photo
upscaled to the limit as an 8-bit PNG and as a 16-bit PNG (a few MB: PNG compresses the smooth
upscale), and digitizes each in a fresh process as a worker does (decode, then ``auto``),
reporting the peak resident memory above the process's idle size with the models loaded.
Writes ``reports/bench-memory.json``.
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from services.settings import ROOT, get_settings

PROBE = """
import json, resource, sys
from pathlib import Path
from services.pipeline.digitize import Digitizer
from services.pipeline.imageio import decode_image
from services.settings import get_settings
settings = get_settings()
digitizer = Digitizer(threads=1)
# The resident size now, not the peak so far: loading the models peaks higher than it settles.
idle = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmRSS:"))
photo = decode_image(Path(sys.argv[1]).read_bytes(), max_pixels=settings.max_pixels, min_side=settings.min_side)
result = digitizer.digitize(photo, "auto")
result.artifacts()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"idle_mb": idle / 1024, "above_idle_mb": (peak - idle) / 1024, "shape": list(photo.shape)}))
"""


def worst_inputs(folder: Path, max_pixels: int) -> dict[str, Path]:
    """The demo photo at the pixel limit, as 8-bit and 16-bit PNG files in ``folder``."""
    photo = cv2.imread(str(ROOT / "services" / "demo" / "photo.jpg"))
    h, w = photo.shape[:2]
    k = (max_pixels / (h * w)) ** 0.5 * 0.999
    big = cv2.resize(photo, (int(w * k), int(h * k)), interpolation=cv2.INTER_CUBIC)
    paths = {"png8": folder / "limit-8bit.png", "png16": folder / "limit-16bit.png"}
    cv2.imwrite(str(paths["png8"]), big)
    cv2.imwrite(str(paths["png16"]), big.astype(np.uint16) * 257)
    return paths


def main() -> None:
    settings = get_settings()
    report = {"max_pixels": settings.max_pixels}
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in worst_inputs(Path(tmp), settings.max_pixels).items():
            out = subprocess.run(
                [sys.executable, "-c", PROBE, str(path)], cwd=ROOT, capture_output=True, text=True, check=True
            )
            figures = json.loads(out.stdout.strip().splitlines()[-1])
            report[name] = {"bytes": path.stat().st_size, **figures}
            print(
                f"{name}: {figures['shape'][1]}x{figures['shape'][0]}, {path.stat().st_size / 1e6:.1f} MB file, "
                f"{figures['above_idle_mb']:.0f} MB above an idle {figures['idle_mb']:.0f} MB"
            )
    out_path = ROOT / "reports" / "bench-memory.json"
    out_path.parent.mkdir(exist_ok=True)
    out_path.write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {out_path}")


if __name__ == "__main__":
    main()
