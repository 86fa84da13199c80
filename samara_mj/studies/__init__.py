"""Studies on top of the two engines: the three-way comparison, design, sweeps, the paper's
figures, the validation page and dispersion; and the reports in the user's units."""
