"""The MuJoCo layer: the model builder, the passive-force callback that applies the aerodynamic
kernel, the mapping between the paper's 11 unknowns (and the reduced coordinates of lunar
rotation) and a MuJoCo state, and the stepping that drops and stability share."""
