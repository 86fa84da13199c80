"""The physics core: units, configuration, parameters, geometry, section data, in-flow, strip
loads, cords and the kinematics of lunar rotation, in SI and radians, with no MuJoCo; and the
plumbing every layer shares (atomic files, progress)."""
