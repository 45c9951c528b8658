"""Normal-reconstructor calibration from ball presses of known radius."""
