"""Drivers of real devices: the stages (Velmex VXM, Zaber), the SCC1300-D02 gyro and its
transports (spidev, FTDI, a microcontroller bridge), the acquisition thread and the hardware rig."""
