"""``garment-digitize PHOTO --garment auto|<category>|<type> [--back PHOTO] --out DIR``

Writes atlas.png, garment.glb, outfit.glb, landmarks.json, segmentation.png, overlay.png
and result.json (timings and quality figures) into DIR; exits 2 with a message on bad input.
"""

import argparse
import json
import sys
from pathlib import Path

from api_schemas.garments import Category, GarmentType
from services.pipeline.digitize import INPAINT_METHODS, MODELS, DigitizeError, DigitizeOptions, Digitizer
from services.pipeline.imageio import ImageError, decode_image
from services.pipeline.transfer import TransferOptions
from services.settings import Settings


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="garment-digitize", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("photo", type=Path)
    parser.add_argument("--garment", default="auto", choices=["auto", *Category, *GarmentType])
    parser.add_argument("--back", type=Path, help="a photo of the back")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--inpaint", default="auto", choices=list(INPAINT_METHODS))
    parser.add_argument(
        "--back-strategy",
        default="plain",
        choices=["plain", "mirror", "copy", "tile", "inpaint"],
        help="facing-away texels without a back photo",
    )
    parser.add_argument("--no-outline", action="store_true", help="TPS on the landmarks only")
    parser.add_argument(
        "--no-dense", action="store_true", help="no dense correspondence in the TPS (landmarks and outline)"
    )
    parser.add_argument("--albedo", action="store_true", help="divide the photo's smooth shading out of the atlas")
    parser.add_argument("--atlas-size", type=int, default=1024)
    parser.add_argument("--body", default="default", help="avatar body preset of outfit.glb")
    parser.add_argument("--model", type=Path, default=MODELS / "landmarks.onnx")
    parser.add_argument("--threads", type=int, default=2)
    defaults = Settings.model_fields  # the service's image limits, so both refuse the same photos
    parser.add_argument("--max-pixels", type=int, default=defaults["max_pixels"].default)
    parser.add_argument("--min-side", type=int, default=defaults["min_side"].default)
    args = parser.parse_args(argv)
    try:
        limits = {"max_pixels": args.max_pixels, "min_side": args.min_side}
        image = decode_image(args.photo.read_bytes(), **limits)
        back = decode_image(args.back.read_bytes(), **limits) if args.back else None
        digitizer = Digitizer(args.model, threads=args.threads)
        options = DigitizeOptions(
            transfer=TransferOptions(
                outline=not args.no_outline, dense=not args.no_dense, back=args.back_strategy, albedo=args.albedo
            ),
            inpaint=args.inpaint,
            atlas_size=args.atlas_size,
            body=args.body,
        )
        result = digitizer.digitize(image, args.garment, back, options)
    except (OSError, ImageError, DigitizeError) as exc:
        print(f"garment-digitize: {exc}", file=sys.stderr)
        return 2
    result.write(args.out)
    print(json.dumps(result.result_json()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
