"""Table-top scenes rendered headless: cameras, depth, segmentation (:mod:`.cameras`)."""
