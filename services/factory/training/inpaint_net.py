"""The mask-aware inpainting network (gated convolutions, sized for the CPU), in torch.

A U-Net of gated convolutions (each layer learns a soft mask of which inputs to trust, so
holes do not leak their placeholder colour): encoder to 1/8 resolution, dilated gated
convolutions there for a wide view, a light decoder with skip connections. Most of the work
happens at 1/4 and 1/8 resolution so that a 512x512 input runs in a few hundred ms.

It does not paint the holes from nothing: it is given complete candidate fills
(``services.pipeline.candidates.fill_candidates``: the classical ``offset`` fill,
Navier-Stokes and the copies along the offsets under which the panel's texture repeats best)
with the evidence of how each does near every texel and how far its colours come from, and
learns which to trust where (a copy is right on stripes and checks
when its offset is the texture's period there, wrong where a print or shading gets copied;
diffusion the other way round). It only chooses: where a copy is exact it can return it
exactly (a correction term added noise to the many texels that a fill already gets right).

Input ``(b, 5n + 1, h, w)`` for ``n`` candidates: their RGB in [0, 1], then their evidence,
then their source distances, then the hole mask (1 = hole), as
``services.pipeline.candidates.network_input`` lays it out; ``h`` and ``w`` multiples of 8.
Output ``weights (b, n, h, w)``, a softmax over the candidates; :func:`blend` makes the fill
from it.
"""

import torch
from torch import nn
from torch.nn import functional as F


class GatedConv(nn.Module):
    def __init__(self, cin: int, cout: int, k: int = 3, stride: int = 1, dilation: int = 1) -> None:
        super().__init__()
        self.conv = nn.Conv2d(cin, 2 * cout, k, stride, dilation * (k // 2), dilation=dilation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        feature, gate = self.conv(x).chunk(2, dim=1)
        return F.elu(feature) * torch.sigmoid(gate)


class InpaintNet(nn.Module):
    def __init__(self, width: int = 24, candidates: int = 6) -> None:
        super().__init__()
        w = width
        self.e0 = GatedConv(5 * candidates + 1, w)  # 1
        self.e1 = GatedConv(w, 2 * w, stride=2)  # 1/2
        self.e2 = GatedConv(2 * w, 3 * w, stride=2)  # 1/4
        self.e3 = GatedConv(3 * w, 4 * w, stride=2)  # 1/8
        self.context = nn.Sequential(*[GatedConv(4 * w, 4 * w, dilation=d) for d in (2, 4, 8, 2)])
        self.d2 = GatedConv(4 * w + 3 * w, 3 * w)  # 1/4
        self.d1 = GatedConv(3 * w + 2 * w, 2 * w)  # 1/2
        self.d0 = nn.Sequential(nn.Conv2d(2 * w + w, w, 1), nn.ELU(), nn.Conv2d(w, candidates, 3, padding=1))  # 1
        # An untrained network returns the mean of the candidates.
        nn.init.zeros_(self.d0[-1].weight)
        nn.init.zeros_(self.d0[-1].bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f0 = self.e0(x)
        f1 = self.e1(f0)
        f2 = self.e2(f1)
        f3 = self.context(self.e3(f2))
        u = self.d2(torch.cat([F.interpolate(f3, size=f2.shape[-2:], mode="nearest"), f2], 1))
        u = self.d1(torch.cat([F.interpolate(u, size=f1.shape[-2:], mode="nearest"), f1], 1))
        u = self.d0(torch.cat([F.interpolate(u, size=f0.shape[-2:], mode="bilinear", align_corners=False), f0], 1))
        # the softmax by hand: ONNX Runtime's Softmax over the channel axis costs a seventh of the network
        e = torch.exp(u - u.amax(dim=1, keepdim=True))
        return e / e.sum(dim=1, keepdim=True)


def blend(x: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """The fill ``(b, 3, h, w)`` in [0, 1] from the network's input and its ``weights (b, n,
    h, w)``; the known texels (the same in every candidate) come back unchanged."""
    n = weights.shape[1]
    fills = x[:, : 3 * n].unflatten(1, (n, 3))
    hole = x[:, -1:]
    return (weights.unsqueeze(2) * fills).sum(1) * hole + fills[:, 0] * (1 - hole)
