"""Texture bank of the simulated room: real photographs and procedural multi-scale patterns.

Every texture is a ``512 x 512`` float32 grayscale image in ``[0.05, 0.95]`` with a full mipmap
chain; ``TextureBank.sample`` does trilinear (mipmapped) filtering with mirrored repeat, the
prefilter that keeps distant and oblique surfaces free of aliasing.

Conventions
- Texture coordinates ``(u, v)`` are in texture widths: ``u = 1`` is one full image width;
  ``u`` runs along image columns, ``v`` along rows. Outside ``[0, 1)`` the image repeats mirrored.
- ``lod`` is the mip level: ``log2`` of the pixel footprint in level-0 texels.
"""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
import numpy as np
import torch

from src.utils.errors import InputNotFoundError, UserError

__all__ = [
    "MAX_PHOTOS",
    "PHOTOS",
    "TEXTURE_SIZE",
    "TextureBank",
    "photo_bank",
    "photo_files",
    "photo_texture",
    "texture_bank",
]

TEXTURE_SIZE = 512
PHOTOS = (
    "brick", "grass", "gravel", "camera", "astronaut", "coffee", "chelsea", "rocket", "moon",
    "coins", "page", "text", "clock", "immunohistochemistry", "retina", "cell",
)  # fmt: skip
_PROCEDURAL_SEED = 20260101
MAX_PHOTOS = 8
"""Photographs of a ``photos=`` folder used as textures (evenly spaced in name order)."""
_PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png")


def _normalise(img: np.ndarray) -> np.ndarray:
    lo, hi = np.percentile(img, [1.0, 99.0])
    out = (img.astype(np.float64) - lo) / max(hi - lo, 1e-6)
    return np.clip(0.05 + 0.9 * out, 0.05, 0.95).astype(np.float32)


def _square(img: np.ndarray) -> np.ndarray:
    """The centre square of a grey image, resized to ``TEXTURE_SIZE``, normalised."""
    h, w = img.shape
    s = min(h, w)
    img = img[(h - s) // 2 : (h - s) // 2 + s, (w - s) // 2 : (w - s) // 2 + s]
    img = cv2.resize(
        img.astype(np.float32), (TEXTURE_SIZE, TEXTURE_SIZE), interpolation=cv2.INTER_AREA
    )
    return _normalise(img)


def _photo(name: str) -> np.ndarray:
    import skimage.data

    img = getattr(skimage.data, name)()
    if img.ndim == 3:
        img = cv2.cvtColor(img[..., :3], cv2.COLOR_RGB2GRAY)
    return _square(img)


def photo_files(path: str | Path) -> list[Path]:
    """The photographs of ``photos=``: the file itself, or up to :data:`MAX_PHOTOS` of a
    folder's ``.jpg`` / ``.jpeg`` / ``.png`` files, evenly spaced in name order.

    Raises:
        InputNotFoundError: nothing there, or a folder without such files.
    """
    p = Path(path).expanduser()
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise InputNotFoundError(f"photos={p}: not found")
    files = sorted(f for f in p.iterdir() if f.suffix.lower() in _PHOTO_SUFFIXES)
    if not files:
        raise InputNotFoundError(f"photos={p}: no {'/'.join(_PHOTO_SUFFIXES)} files in the folder")
    pick = np.unique(np.linspace(0, len(files) - 1, min(MAX_PHOTOS, len(files))).round())
    return [files[int(i)] for i in pick]


def photo_texture(path: Path) -> np.ndarray:
    """A photograph as a ``TEXTURE_SIZE`` square uint8 texture (grey, centre square, normalised
    to ``[0.05, 0.95]`` of 255).

    Raises:
        UserError: the file is no readable image, or its shorter side is under
            ``TEXTURE_SIZE`` pixels (it would be blown up: a blurred texture).
    """
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise UserError(f"photos: {path}: not a readable image")
    if min(img.shape) < TEXTURE_SIZE:
        raise UserError(
            f"photos: {path}: {img.shape[1]} x {img.shape[0]} is too small for a texture of the "
            f"simulated camera's scene (the shorter side must be >= {TEXTURE_SIZE} px)"
        )
    return np.round(_square(img) * 255.0).astype(np.uint8)


def photo_bank(textures: list[np.ndarray], names: list[str]) -> TextureBank:
    """The bank of uint8 photo textures (:func:`photo_texture`): what a recording textured with
    photographs renders with, and what its truth (``sim/textures/``) reads back."""
    return TextureBank([t.astype(np.float32) / 255.0 for t in textures], names)


def _fractal(rng: np.random.Generator, beta: float) -> np.ndarray:
    """Tileable 1/f^beta noise (power spectrum ~ |k|^-2beta)."""
    n = TEXTURE_SIZE
    k = np.fft.fftfreq(n)
    kk = np.sqrt(k[:, None] ** 2 + k[None, :] ** 2)
    kk[0, 0] = 1.0
    spec = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) / kk**beta
    spec[0, 0] = 0.0
    return np.fft.ifft2(spec).real


def _procedural(rng: np.random.Generator) -> list[np.ndarray]:
    n = TEXTURE_SIZE
    y, x = np.mgrid[0:n, 0:n].astype(np.float64) / n
    out = [_normalise(_fractal(rng, 1.0)), _normalise(_fractal(rng, 1.4))]
    # checkers at two scales, modulated by fine noise
    c1 = ((np.floor(x * 8) + np.floor(y * 8)) % 2) * 2 - 1
    c2 = ((np.floor(x * 64) + np.floor(y * 64)) % 2) * 2 - 1
    out.append(_normalise(c1 + 0.35 * c2 + 0.5 * _normalise(_fractal(rng, 0.8))))
    # tiles / bricks with random grey levels, mortar lines and grain
    rows, cols = 16, 8
    r = np.floor(y * rows)
    shift = (r % 2) * 0.5 / cols
    cidx = np.floor((x + shift) * cols) % cols
    grey = rng.uniform(0.2, 1.0, size=(rows, cols))[r.astype(int), cidx.astype(int)]
    mortar = (np.minimum((y * rows) % 1, ((x + shift) * cols) % 1) < 0.08).astype(np.float64)
    out.append(_normalise(grey * (1 - 0.8 * mortar) + 0.15 * _fractal(rng, 0.9)))
    # wood-like grain: warped stripes
    warp = _fractal(rng, 1.6)
    warp /= np.abs(warp).max()
    out.append(_normalise(np.sin(2 * np.pi * (12 * x + 3 * warp)) + 0.3 * _fractal(rng, 0.7)))
    # dots of several sizes on a noisy background
    img = 0.3 * _fractal(rng, 1.2)
    for period, rad in ((4, 0.3), (16, 0.25), (48, 0.2)):
        fx, fy = (x * period) % 1 - 0.5, (y * period) % 1 - 0.5
        img = img + ((fx**2 + fy**2) < rad**2)
    out.append(_normalise(img))
    return out


class TextureBank:
    """All textures with their mipmaps packed in one 2-D float32 atlas.

    Level ``l`` of texture ``i`` is a tile of ``S_l + 2`` pixels (``S_l = TEXTURE_SIZE >> l``,
    a 1-texel edge-replicated border) at column ``i * (S_l + 2)`` of level ``l``'s band of rows;
    one ``grid_sample`` call then filters any mixture of textures and levels.

    Attributes:
        names: texture names (photos first, then ``procedural_<i>``).
        levels: the mip chain, ``levels[l]`` is ``(T, S_l, S_l)`` float32.
        n_levels: mip levels.
    """

    def __init__(self, images: list[np.ndarray], names: list[str]):
        self.names = list(names)
        levels = []
        stack = np.stack(images).astype(np.float32)  # (T, S, S)
        while True:
            levels.append(stack)
            if stack.shape[-1] == 1:
                break
            s = stack.shape[-1] // 2
            stack = stack.reshape(stack.shape[0], s, 2, s, 2).mean(axis=(2, 4))
        self.levels = levels
        self.n_levels = len(levels)
        n = len(images)
        pads = [lv.shape[-1] + 2 for lv in levels]
        atlas = np.zeros((sum(pads), n * pads[0]), dtype=np.float32)
        band = np.concatenate([[0], np.cumsum(pads)[:-1]])
        for lv, p, y in zip(levels, pads, band, strict=True):
            tiles = np.pad(lv, ((0, 0), (1, 1), (1, 1)), mode="edge")  # (T, p, p)
            atlas[y : y + p, : n * p] = tiles.transpose(1, 0, 2).reshape(p, n * p)
        self._atlas = torch.from_numpy(atlas)[None, None]  # (1, 1, H_atlas, W_atlas)
        self._size = torch.tensor([lv.shape[-1] for lv in levels], dtype=torch.float64)
        self._pad = torch.tensor(pads, dtype=torch.float64)
        self._band = torch.tensor(band, dtype=torch.float64)

    def __len__(self) -> int:
        return len(self.names)

    @staticmethod
    def _mirror(u: torch.Tensor) -> torch.Tensor:
        """Mirrored repeat folded into ``[0, 1]`` (period 2)."""
        w = torch.remainder(u, 2.0)
        return torch.where(w > 1.0, 2.0 - w, w)

    def _bilinear(self, tex, um, vm, level) -> torch.Tensor:
        # after folding into [0, 1], mirrored repeat == clamp-to-edge == the tile's border
        size = self._size.to(um.dtype).take(level)
        x = tex * self._pad.to(um.dtype).take(level) + 0.5 + um * size
        y = self._band.to(um.dtype).take(level) + 0.5 + vm * size
        h, w = self._atlas.shape[-2:]
        grid = torch.stack([x * (2.0 / (w - 1)) - 1.0, y * (2.0 / (h - 1)) - 1.0], dim=-1)
        out = torch.nn.functional.grid_sample(
            self._atlas,
            grid.to(torch.float32).view(1, 1, -1, 2),
            mode="bilinear",
            padding_mode="border",
            align_corners=True,
        )
        return out.view(-1).to(um.dtype)

    def sample(
        self, tex: torch.Tensor, u: torch.Tensor, v: torch.Tensor, lod: torch.Tensor
    ) -> torch.Tensor:
        """Trilinear lookup.

        Args:
            tex: ``(N,)`` int64 texture indices.
            u, v: ``(N,)`` texture coordinates (texture widths).
            lod: ``(N,)`` mip level (clamped to ``[0, n_levels - 1]``).

        Returns:
            ``(N,)`` intensities in ``[0.05, 0.95]``, dtype of ``u`` (filtered in float32).
        """
        lod = lod.clamp(0.0, self.n_levels - 1.0)
        l0 = torch.floor(lod).long()
        frac = lod - l0.to(lod.dtype)
        l1 = torch.clamp(l0 + 1, max=self.n_levels - 1)
        um, vm = self._mirror(u), self._mirror(v)
        texf = tex.to(u.dtype)
        a = self._bilinear(texf, um, vm, l0)
        b = self._bilinear(texf, um, vm, l1)
        return a + frac * (b - a)


@functools.cache
def texture_bank() -> TextureBank:
    """The fixed bank (photos of ``skimage.data`` + procedural patterns of a fixed seed)."""
    images = [_photo(n) for n in PHOTOS]
    procedural = _procedural(np.random.default_rng(_PROCEDURAL_SEED))
    names = list(PHOTOS) + [f"procedural_{i}" for i in range(len(procedural))]
    return TextureBank(images + procedural, names)
