"""The landmark + parsing network (JPPNet-style, sized for the CPU), in torch.

One network for both garment types: a shared encoder (inverted-residual blocks), a
decoder to stride 4, a parsing head (the design's 6 classes), a first landmark heatmap
head (14 T-shirt + 8 trousers channels), and a refinement stage that sees the decoder
features, the first heatmaps and the parse, so the parse guides the landmarks. Why one
network: catalog photos often show both garments, the parse is needed for both anyway,
and ``auto`` garment detection falls out of it; two networks would double the time.

A type head sees the decoder features, the parse and the refined heatmaps (where the cuffs
and hems are against the shoulders and waist is what tells a long sleeve from a T-shirt) and
gives each category's type logits, and beside them whether the photo holds a supported garment of
each category at all (a dress's bodice or a skirt looks like a top or a bottom to the parse and
the heatmaps, not to a head that sees the whole garment).

Input ``(b, 3, 256, 192)`` RGB in [0, 1] normalised inside the network; outputs
``heatmaps (b, 22, 64, 48)`` (refined), ``parse (b, 6, 64, 48)`` logits and ``types (b, 5)``
logits (the top's types, then the bottom's: ``CATEGORY_TYPES``; a softmax within each) and
``present (b, 2)`` logits (a sigmoid each: a supported top, a supported bottom in the photo).
"""

import torch
from torch import nn
from torch.nn import functional as F

from api_schemas.garments import CATEGORY_TYPES, SegmentationClass

INPUT_HW = (256, 192)
STRIDE = 4
LANDMARKS = 22  # tshirt 14, then trousers 8
CLASSES = len(SegmentationClass)  # the parsing head's channels
TYPES = sum(len(t) for t in CATEGORY_TYPES.values())  # type logits, category by category
MEAN = (0.5, 0.5, 0.5)
STD = (0.25, 0.25, 0.25)


def conv_bn(
    cin: int, cout: int, k: int = 3, s: int = 1, groups: int = 1, act: bool = True, dilation: int = 1
) -> nn.Sequential:
    layers = [
        nn.Conv2d(cin, cout, k, s, dilation * (k // 2), dilation=dilation, groups=groups, bias=False),
        nn.BatchNorm2d(cout),
    ]
    if act:
        layers.append(nn.ReLU6(inplace=True))
    return nn.Sequential(*layers)


class InvertedResidual(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int, expand: int = 4, dilation: int = 1) -> None:
        super().__init__()
        mid = cin * expand
        self.use_res = stride == 1 and cin == cout
        self.block = nn.Sequential(
            conv_bn(cin, mid, 1),
            conv_bn(mid, mid, 3, stride, groups=mid, dilation=dilation),
            conv_bn(mid, cout, 1, act=False),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.block(x)
        return x + y if self.use_res else y


def stage(cin: int, cout: int, n: int, stride: int, dilation: int = 1) -> nn.Sequential:
    blocks = [InvertedResidual(cin, cout, stride, dilation=dilation)]
    blocks += [InvertedResidual(cout, cout, 1, dilation=dilation) for _ in range(n - 1)]
    return nn.Sequential(*blocks)


def pooled(x: torch.Tensor) -> torch.Tensor:
    """``(b, c, h, w)`` -> ``(b, 2c)``: the mean and the maximum of each channel."""
    return torch.cat([x.mean((2, 3)), x.amax((2, 3))], 1)


def type_branch(feat: int) -> nn.Sequential:
    """Decoder features, refined heatmaps and parse probabilities down to stride 32 (``2 * feat``
    channels), to be pooled by a head that looks at the whole garment."""
    return nn.Sequential(
        conv_bn(feat + LANDMARKS + CLASSES, feat, 3, 2),  # /8
        conv_bn(feat, 2 * feat, 3, 2),  # /16
        conv_bn(2 * feat, 2 * feat, 3, 2),  # /32
    )


class LandmarkNet(nn.Module):
    def __init__(self, width: int = 32) -> None:
        super().__init__()
        w = width
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1))
        self.stem = conv_bn(3, w, 3, 2)  # /2
        self.s4 = stage(w, w, 2, 2)  # /4
        self.s8 = stage(w, 2 * w, 3, 2)  # /8
        self.s16 = stage(2 * w, 3 * w, 4, 2)  # /16
        self.context = stage(3 * w, 4 * w, 3, 1, dilation=2)  # /16, wider view
        self.up16 = conv_bn(4 * w, 2 * w, 1)
        self.fuse8 = conv_bn(4 * w, 2 * w, 3)
        self.fuse4 = conv_bn(3 * w, 2 * w, 3)
        feat = 2 * w
        self.parse = nn.Sequential(conv_bn(feat, feat, 3), nn.Conv2d(feat, CLASSES, 1))
        self.heat1 = nn.Sequential(conv_bn(feat, feat, 3), nn.Conv2d(feat, LANDMARKS, 1))
        self.refine = nn.Sequential(
            conv_bn(feat + LANDMARKS + CLASSES, feat, 3),
            conv_bn(feat, feat, 3, dilation=2),
            conv_bn(feat, feat, 3),
            nn.Conv2d(feat, LANDMARKS, 1),
        )
        self.type_features = type_branch(feat)
        self.type_logits = nn.Linear(4 * feat, TYPES)
        self.present_features = type_branch(feat)  # its own: the type head's features stay the types'
        self.present_logits = nn.Linear(4 * feat, len(CATEGORY_TYPES))

    def forward(self, image: torch.Tensor, intermediate: bool = False):
        x = (image - self.mean) / self.std
        f4 = self.s4(self.stem(x))
        f8 = self.s8(f4)
        f16 = self.context(self.s16(f8))
        u = F.interpolate(self.up16(f16), size=f8.shape[-2:], mode="bilinear", align_corners=False)
        u = self.fuse8(torch.cat([u, f8], 1))
        u = F.interpolate(u, size=f4.shape[-2:], mode="bilinear", align_corners=False)
        feat = self.fuse4(torch.cat([u, f4], 1))
        parse = self.parse(feat)
        heat1 = self.heat1(feat)
        probs = torch.softmax(parse, 1)
        heat2 = heat1 + self.refine(torch.cat([feat, heat1, probs], 1))
        seen = torch.cat([feat, heat2, probs], 1)
        types = self.type_logits(pooled(self.type_features(seen)))
        present = self.present_logits(pooled(self.present_features(seen)))
        if intermediate:
            return heat1, heat2, parse, types, present
        return heat2, parse, types, present
