"""Rotating flexible-body multibody solver (see the mbs issue); empty for now."""
