# 2D instance masks lifted with depth and pose, associated across frames by 3D overlap, labels from each
# object's class histogram. The renderer's masks are degraded as a real 2D segmenter's would be: a fifth
# missed, edges eroded by 2 px, one label in ten confused, masks under 200 px dropped.
# Masks come from detector.mask_provider: the renderer's, degraded, by default (degraded_renderer, DetectorConfig);
# learned runs the bundled 2D segmenter on the frames' RGB-D (no masks needed); a scene without masks names its
# own (the TUM cabinet's scene file sets tum_yolo), and the command line still wins.
name: lift2d
masks:
  miss_rate: 0.2
  erode_px: 2
  confusion_rate: 0.1
  min_pixels: 200
