"""Transient drops in MuJoCo: release scenarios, the drop loop, lunar-rotation detection, and Rerun
recordings (written and read back)."""
