"""Rotating flexible-body multibody solver. Reads only the flexible-body file (``formats``);
never imports ``fe`` or ``reduction``."""
