"""A batch's results as CSV: fixed columns, quality figures as columns, formulas defused."""

import csv
import io

from api_schemas.batches import BatchResult
from services.gateway.exports import to_csv


def test_rows_become_csv_with_a_column_per_quality_figure_and_no_formulas():
    rows = [
        BatchResult(
            sku='=HYPERLINK("http://evil")',
            job_id="J1",
            status="succeeded",
            garments=["tshirt", "shorts"],
            warnings=["tshirt: low light", "shorts: cropped"],
            artifacts={"atlas.png": "https://api.example.com/v1/jobs/J1/artifacts/atlas.png"},
            quality={"tshirt": {"texture_front": 0.8}, "shorts": {"landmarks_visible": 8.0, "offset": -0.5}},
        ),
        BatchResult(sku="S-2", status="rejected", error_code="rejected", error_detail="image_url: refused"),
    ]
    table = list(csv.DictReader(io.StringIO(to_csv(rows))))
    assert list(table[0])[:10] == [
        "sku",
        "job_id",
        "status",
        "garments",
        "error_code",
        "error_detail",
        "warnings",
        "atlas",
        "garment_glb",
        "outfit_glb",
    ]
    assert list(table[0])[10:] == ["shorts.landmarks_visible", "shorts.offset", "tshirt.texture_front"]
    first, second = table
    assert first["sku"] == '\'=HYPERLINK("http://evil")' and first["garments"] == "tshirt shorts"
    assert first["warnings"] == "tshirt: low light | shorts: cropped" and first["atlas"].endswith("/atlas.png")
    assert first["shorts.offset"] == "-0.5" and first["tshirt.texture_front"] == "0.8" and first["garment_glb"] == ""
    assert second["status"] == "rejected" and second["error_detail"] == "image_url: refused"
    assert second["tshirt.texture_front"] == "" and second["job_id"] == ""
