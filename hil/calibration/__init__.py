"""Motor-limit calibration: the emulated dynamometer bench, the sweep over CAN, the fit."""
