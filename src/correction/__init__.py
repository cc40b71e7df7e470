"""Turning a forward RS -> GS flow into a corrected image (used for GS1 here and by evaluation)."""

from src.correction.inverse_warp import correct_image
from src.correction.sampling import inside_image, sample_bilinear

__all__ = ["correct_image", "inside_image", "sample_bilinear"]
