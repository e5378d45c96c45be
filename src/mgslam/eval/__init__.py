"""L7: evaluation on files and arrays — trajectory (ATE, RPE), rendering (PSNR, SSIM, depth L1, LPIPS).

Every result is reported with the pinned protocol of :mod:`mgslam.eval.protocol`.
"""
