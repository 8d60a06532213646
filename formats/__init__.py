"""Flexible-body file and exporters (see the formats issue); empty for now."""
