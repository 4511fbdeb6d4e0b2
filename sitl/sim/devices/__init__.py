"""The MINAVE I's devices, emulated for SITL: each speaks its own protocol, driven from the
JSBSim truth, so the daemon's ``hal/linux`` drivers fly unmodified.

The seam: an emulator takes what the driver wrote (``feed``) and the current sensor readings
(``emit``), and gives back what the device would send; the rig (``rig.DeviceRig``) owns the
pseudo-terminals, the sysfs-shaped file trees and the I2C socket, and pumps every emulator
once a frame. Sans-IO emulators, I/O in the rig.
"""
