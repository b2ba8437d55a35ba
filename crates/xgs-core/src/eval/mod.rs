//! Evaluation: trajectory error (ATE, RPE) and image metrics (PSNR, SSIM).
