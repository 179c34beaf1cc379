"""Emulators that speak the real devices' wire protocols, for tests and for trying the drivers
without hardware: the VXM and Zaber controllers on a pseudo-terminal (driven through pyserial like
a real port), the SCC1300-D02 at the SPI-frame level, and the microcontroller bridge."""
