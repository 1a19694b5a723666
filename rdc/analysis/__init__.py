"""Floor 5: the analyses built on runs (frequency response, Bode and tuning, calibration,
captures, datasheet, the paper's claims, the AD2S1210 model, CORDIC table, ranges, bench)."""
