#pragma once
/// \file image_metrics.h
/// Image comparison metrics for the preview-vs-render report: RMSE and PSNR of linear RGB,
/// SSIM (Wang et al. 2004) of display luma, and IoU of thresholded alpha masks.

#include "tornado/core/image.h"

namespace tornado::preview {

/// Root-mean-square difference over every channel of two equally sized images (CHECKed).
double rmse(const ImageF& a, const ImageF& b);
/// Peak signal-to-noise ratio in dB for peak value `peak`: 20 log10(peak / rmse); +inf for rmse 0.
double psnr(double rmse, double peak = 1.0);
/// Mean SSIM of two equally sized single-channel images with an 11x11 Gaussian window
/// (sigma 1.5), K1 = 0.01, K2 = 0.03 and dynamic range `range`. 1 for identical images.
double ssim(const ImageF& a, const ImageF& b, double range = 1.0);
/// Mask of `alpha` (one channel) > threshold.
Mask alphaMask(const ImageF& alpha, float threshold);
/// sRGB-encoded (clamped) luma of linear RGB: what SSIM compares, as a viewer sees the images.
ImageF displayLuma(const ImageF& linearRgb);

}  // namespace tornado::preview
