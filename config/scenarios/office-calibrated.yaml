# The office world with a calibrated radio (no hardware phase offsets): isolates the back end.
extends: office
name: office-calibrated
description: the office world with a calibrated radio (no phase offsets), to isolate the back end
radio:
  hardware_seed: null
