"""SynTouch BioTac multimodal fingertips over SPI (Cheetah, spidev, or the emulator's SPI link).

``codec`` is the pure wire codec shared with the emulator; ``driver`` the ``biotac`` device type.
"""
