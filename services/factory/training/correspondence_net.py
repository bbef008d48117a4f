"""The dense-correspondence network: where on the garment every photo pixel is, in torch.

For every pixel of the photo it predicts the position on the avatar-space garment that the
pixel shows (X, Y in metres on the default avatar in its A-pose: the frame every template's
canonical view is a projection of, so one output serves every type), how sure it is (the
log-scale of a Laplace distribution over that position) and whether the point is on the side
of the garment that faces the camera in the canonical front view (a logit). Which pixels are
garment, and of which category, comes from the landmark network's parse.

Inputs: ``image (b, 3, 256, 192)`` RGB in [0, 1] (as the landmark network's, normalised
inside) and ``heatmaps (b, 22, 64, 48)``, the landmark network's on the same input. Output
``dense (b, 4, 64, 48)``: X, Y in ``COORD_SCALE`` units about ``COORD_CENTER``, the log-scale
in those units, the front logit.
"""

import torch
from torch import nn
from torch.nn import functional as F

from services.factory.training.landmark_net import INPUT_HW, LANDMARKS, MEAN, STD, conv_bn, stage
from services.pipeline.correspondence import COORD_CENTER, COORD_SCALE

STRIDE = 4
OUTPUTS = 4  # X, Y, log-scale, front logit
__all__ = ["COORD_CENTER", "COORD_SCALE", "INPUT_HW", "OUTPUTS", "STRIDE", "CorrespondenceNet"]


class CorrespondenceNet(nn.Module):
    def __init__(self, width: int = 16, guides: int = LANDMARKS) -> None:
        super().__init__()
        w = width
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1))
        self.stem = conv_bn(3, w, 3, 2)  # /2
        self.s4 = stage(w, 2 * w, 2, 2)  # /4
        # The landmark network's heatmaps join at /4: where the landmarks are is most of where
        # every other point is; the image says how the cloth runs between them.
        self.s8 = stage(2 * w + guides, 3 * w, 3, 2)  # /8
        self.s16 = stage(3 * w, 4 * w, 3, 2)  # /16
        # Where a pixel is on the garment depends on the whole body: a wide view at /16.
        self.context = stage(4 * w, 6 * w, 3, 1, dilation=2)
        self.context2 = stage(6 * w, 6 * w, 2, 1, dilation=4)
        self.fuse8 = conv_bn(6 * w + 3 * w, 3 * w, 3)
        self.fuse4 = conv_bn(3 * w + 2 * w + guides, 2 * w, 3)
        self.head = nn.Sequential(conv_bn(2 * w, 2 * w, 3), nn.Conv2d(2 * w, OUTPUTS, 1))

    def forward(self, image: torch.Tensor, heatmaps: torch.Tensor) -> torch.Tensor:
        x = (image - self.mean) / self.std
        f4 = torch.cat([self.s4(self.stem(x)), heatmaps], 1)
        f8 = self.s8(f4)
        f16 = self.context2(self.context(self.s16(f8)))

        def up(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
            return torch.cat([F.interpolate(a, size=b.shape[-2:], mode="bilinear", align_corners=False), b], 1)

        u = self.fuse8(up(f16, f8))
        u = self.fuse4(up(u, f4))
        return self.head(u)
