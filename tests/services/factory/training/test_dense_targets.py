import numpy as np

from api_schemas.garments import GARMENT_CLASS, GarmentType
from services.factory.training.dense_targets import FRONT, VALID, X, Y, dense_targets
from services.pipeline.correspondence import COORD_CENTER, COORD_SCALE
from services.pipeline.views import canonical_views


def test_targets_cover_the_visible_garments_and_land_on_their_silhouettes(photos):
    for i in range(len(photos)):
        sample = photos[i]
        targets = dense_targets(sample)
        valid = targets[..., VALID] > 0
        for g in map(GarmentType, sample["landmarks"]):
            garment = sample["segmentation"] == GARMENT_CLASS[g]
            assert valid[garment].mean() > 0.95  # the UV map has a texel under nearly every pixel
            views = canonical_views(g, 256)
            metres = np.asarray(COORD_CENTER) + COORD_SCALE * targets[garment & valid][:, [X, Y]]
            px = np.floor(views.canonical_of(metres)).astype(int)
            assert views.silhouette[px[:, 1], px[:, 0]].mean() > 0.98
            # A front photo shows the front: the back panels only at the collar and the hems.
            assert (targets[garment & valid][:, FRONT] == 1).mean() > 0.9
        assert not valid[
            ~np.isin(sample["segmentation"], [GARMENT_CLASS[GarmentType(g)] for g in sample["landmarks"]])
        ].any()
